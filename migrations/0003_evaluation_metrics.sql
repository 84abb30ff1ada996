-- Every metric of an evaluation as a row, to sort and filter by: the tasks' metrics are the
-- task registry's (crates/tasks), so they are names here, not columns, and a new task needs
-- no migration. metrics_json stays the evaluation as recorded.
CREATE TABLE evaluation_metrics (
    evaluation_id  INTEGER NOT NULL REFERENCES evaluations (id) ON DELETE CASCADE,
    name           TEXT    NOT NULL,
    mean           REAL    NOT NULL,
    ci95           REAL    NOT NULL,
    n              INTEGER NOT NULL CHECK (n >= 0),
    PRIMARY KEY (evaluation_id, name)
) WITHOUT ROWID;
CREATE INDEX evaluation_metrics_by_name ON evaluation_metrics (name, mean);

INSERT INTO evaluation_metrics (evaluation_id, name, mean, ci95, n)
SELECT e.id, m.key, json_extract(m.value, '$.mean'), json_extract(m.value, '$.ci95'),
       json_extract(m.value, '$.n')
FROM evaluations e, json_each(e.metrics_json) m;

ALTER TABLE evaluations DROP COLUMN pass_rate;
ALTER TABLE evaluations DROP COLUMN accuracy;
ALTER TABLE evaluations DROP COLUMN success_rate;
ALTER TABLE evaluations DROP COLUMN pph;
