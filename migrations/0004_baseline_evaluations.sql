-- Baseline controllers (greedy, heuristic, scripted, ...) evaluated on the episodes a policy
-- was: no checkpoint, so a table of their own, one row per controller, scenario, episodes
-- and seed (evaluating it again replaces the row: the same episodes give the same numbers).
CREATE TABLE baseline_evaluations (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    task          TEXT    NOT NULL,
    controller    TEXT    NOT NULL,
    -- As the request named it (a catalog name, or TOML text).
    scenario      TEXT    NOT NULL,
    episodes      INTEGER NOT NULL CHECK (episodes > 0),
    seed          INTEGER NOT NULL,
    metrics_json  TEXT    NOT NULL,
    created_ms    INTEGER NOT NULL,
    UNIQUE (task, controller, scenario, episodes, seed)
);
