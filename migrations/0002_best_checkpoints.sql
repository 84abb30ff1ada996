-- The checkpoint of each run's best in-training evaluation so far: what the trainer's
-- best.json names (the rule is the job config's eval.best_by). One row per run, replaced
-- as the run improves.
CREATE TABLE best_checkpoints (
    run_id         INTEGER PRIMARY KEY REFERENCES runs (id) ON DELETE CASCADE,
    checkpoint_id  INTEGER NOT NULL REFERENCES checkpoints (id) ON DELETE CASCADE
);
