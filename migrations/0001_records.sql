-- Actuate's records: runs (training jobs), their metric points, checkpoints and evaluations.
-- Types and SQL kept to what PostgreSQL also accepts where sqlite allows it (BIGINT ids,
-- times as Unix milliseconds, JSON as TEXT), so a move is a matter of a second migration set.

CREATE TABLE runs (
    id           INTEGER PRIMARY KEY AUTOINCREMENT,
    name         TEXT    NOT NULL,
    task         TEXT    NOT NULL,
    algorithm    TEXT    NOT NULL,
    -- The job spec as submitted (config TOML and overrides), JSON.
    spec_json    TEXT    NOT NULL,
    -- u64 seeds stored bit for bit in a signed 64-bit column.
    seed         INTEGER NOT NULL,
    run_group    TEXT    NOT NULL DEFAULT '',
    status       TEXT    NOT NULL
        CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    total_steps  INTEGER NOT NULL CHECK (total_steps > 0),
    created_ms   INTEGER NOT NULL,
    started_ms   INTEGER,
    finished_ms  INTEGER,
    error        TEXT
);
CREATE INDEX runs_by_status ON runs (status, id);
CREATE INDEX runs_by_task ON runs (task, id);
CREATE INDEX runs_by_group ON runs (run_group, id);

-- One value per (run, key, step): a resumed run that replays a step overwrites, never adds.
CREATE TABLE metric_points (
    run_id   INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    key      TEXT    NOT NULL,
    step     INTEGER NOT NULL CHECK (step >= 0),
    value    REAL    NOT NULL,
    wall_ms  INTEGER NOT NULL,
    PRIMARY KEY (run_id, key, step)
) WITHOUT ROWID;
CREATE INDEX metric_points_by_step ON metric_points (run_id, step);

CREATE TABLE checkpoints (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id      INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    step        INTEGER NOT NULL CHECK (step >= 0),
    -- Relative to the data directory where it lies under it.
    path        TEXT    NOT NULL,
    -- Over the checkpoint directory's files (crates/store: checkpoint_digest).
    sha256      TEXT    NOT NULL CHECK (length(sha256) = 64),
    bytes       INTEGER NOT NULL CHECK (bytes >= 0),
    created_ms  INTEGER NOT NULL,
    UNIQUE (run_id, step)
);

CREATE TABLE evaluations (
    id                INTEGER PRIMARY KEY AUTOINCREMENT,
    checkpoint_id     INTEGER NOT NULL REFERENCES checkpoints (id) ON DELETE CASCADE,
    scenario          TEXT    NOT NULL,
    episodes          INTEGER NOT NULL CHECK (episodes > 0),
    seed              INTEGER NOT NULL,
    mean_return       REAL    NOT NULL,
    mean_return_ci95  REAL    NOT NULL,
    -- The task's main metrics (NULL where the task has none of that name).
    pass_rate         REAL,
    accuracy          REAL,
    success_rate      REAL,
    pph               REAL,
    -- Every metric: {"name": {"mean": .., "ci95": .., "n": ..}}.
    metrics_json      TEXT    NOT NULL,
    created_ms        INTEGER NOT NULL
);
CREATE INDEX evaluations_by_checkpoint ON evaluations (checkpoint_id, id);
