//! Metric points: one value per (run, key, step).
//!
//! A resumed run replays the steps after its last checkpoint; recording a point that exists
//! overwrites it (the replay is deterministic, so with the same value), and
//! [`Store::discard_metrics_after`] drops what the crashed process wrote past the checkpoint,
//! so per run and key the steps stay strictly increasing with no duplicates.

use std::collections::HashMap;

use serde::Serialize;
use sqlx::SqliteConnection;

use crate::{Store, StoreError, from_db, to_db};

/// One recorded value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricPoint {
    /// Environment step.
    pub step: u64,
    /// `mean_return`, `steps_per_s`, `train/value_loss`, `eval/success_rate` ...
    pub key: String,
    /// The value (always finite).
    pub value: f64,
    /// When it was measured, Unix ms.
    pub wall_ms: i64,
}

/// Refuses non-finite values and empty or overlong keys, naming the key.
pub(crate) fn check_metrics(step: u64, values: &[(&str, f64)]) -> Result<(), StoreError> {
    if let Some((key, value)) = values.iter().find(|(_, v)| !v.is_finite()) {
        return Err(StoreError::invalid(
            &format!("metrics.{key}"),
            format!("{value} at step {step} is not finite"),
        ));
    }
    if let Some((key, _)) = values.iter().find(|(k, _)| k.is_empty() || k.len() > 200) {
        return Err(StoreError::invalid(
            "metrics",
            format!("key {key:?} must have 1 to 200 bytes"),
        ));
    }
    Ok(())
}

/// Upserts the points (checked by [`check_metrics`]) on `conn`.
pub(crate) async fn insert_metrics(
    conn: &mut SqliteConnection,
    run_id: i64,
    step: u64,
    wall_ms: i64,
    values: &[(&str, f64)],
) -> Result<(), StoreError> {
    let step = to_db(step);
    for &(key, value) in values {
        sqlx::query!(
            r#"INSERT INTO metric_points (run_id, key, step, value, wall_ms)
               VALUES (?, ?, ?, ?, ?)
               ON CONFLICT (run_id, key, step)
               DO UPDATE SET value = excluded.value, wall_ms = excluded.wall_ms"#,
            run_id,
            key,
            step,
            value,
            wall_ms
        )
        .execute(&mut *conn)
        .await
        .map_err(|e| StoreError::or_missing(e, "run", run_id))?;
    }
    Ok(())
}

/// One progress point's `(step, wall_ms, values)`, for [`Store::record_metrics_many`].
pub type PointValues<'a> = (u64, i64, Vec<(&'a str, f64)>);

impl Store {
    /// Records `values` at `step` for run `run_id`, all or none. Non-finite values are refused
    /// (the key named); nothing is written then.
    pub async fn record_metrics(
        &self,
        run_id: i64,
        step: u64,
        wall_ms: i64,
        values: &[(&str, f64)],
    ) -> Result<(), StoreError> {
        check_metrics(step, values)?;
        let mut tx = self.pool.begin().await?;
        insert_metrics(&mut tx, run_id, step, wall_ms, values).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Records many progress points of a run in one transaction (an import, a benchmark's
    /// history): all or none. Each is `(step, wall_ms, values)`, checked as
    /// [`Store::record_metrics`] checks one.
    pub async fn record_metrics_many(
        &self,
        run_id: i64,
        points: &[PointValues<'_>],
    ) -> Result<(), StoreError> {
        for (step, _, values) in points {
            check_metrics(*step, values)?;
        }
        let mut tx = self.pool.begin().await?;
        for (step, wall_ms, values) in points {
            insert_metrics(&mut tx, run_id, *step, *wall_ms, values).await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Deletes the run's points after `step` (a crashed run resuming from its checkpoint at
    /// `step`); returns how many went.
    pub async fn discard_metrics_after(&self, run_id: i64, step: u64) -> Result<u64, StoreError> {
        let step = to_db(step);
        let done = sqlx::query!(
            "DELETE FROM metric_points WHERE run_id = ? AND step > ?",
            run_id,
            step
        )
        .execute(&self.pool)
        .await?;
        Ok(done.rows_affected())
    }

    /// The run's points after `after_step` (all with `None`), by step then key.
    pub async fn metrics_after(
        &self,
        run_id: i64,
        after_step: Option<u64>,
    ) -> Result<Vec<MetricPoint>, StoreError> {
        let after = after_step.map_or(-1, to_db);
        let rows = sqlx::query!(
            r#"SELECT step, key, value, wall_ms FROM metric_points
               WHERE run_id = ? AND step > ? ORDER BY step, key"#,
            run_id,
            after
        )
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .into_iter()
            .map(|r| MetricPoint {
                step: from_db(r.step),
                key: r.key,
                value: r.value,
                wall_ms: r.wall_ms,
            })
            .collect())
    }

    /// The run's newest recorded step, if any.
    pub async fn latest_step(&self, run_id: i64) -> Result<Option<u64>, StoreError> {
        let step = sqlx::query_scalar!(
            r#"SELECT MAX(step) AS "step?: i64" FROM metric_points WHERE run_id = ?"#,
            run_id
        )
        .fetch_one(&self.pool)
        .await?;
        Ok(step.map(from_db))
    }

    /// The latest step with a point of each run in `run_ids` (a run without points is left
    /// out), in one query, so a page of runs costs one round trip rather than one per run.
    /// Each run's maximum is a lookup in the `(run_id, step)` index, not a scan of its points.
    pub async fn latest_steps(&self, run_ids: &[i64]) -> Result<HashMap<i64, u64>, StoreError> {
        let ids = crate::json_ids(run_ids);
        let rows = sqlx::query!(
            r#"SELECT id AS "run_id!: i64",
                      (SELECT MAX(step) FROM metric_points WHERE run_id = runs.id) AS "step?: i64"
               FROM runs WHERE id IN (SELECT value FROM json_each(?1))"#,
            ids
        )
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .into_iter()
            .filter_map(|r| Some((r.run_id, from_db(r.step?))))
            .collect())
    }

    /// The keys the run has points for, sorted: a seek in the primary key per key (a loose
    /// index scan), not a read of every point, so a run of millions of points answers at once.
    pub async fn metric_keys(&self, run_id: i64) -> Result<Vec<String>, StoreError> {
        Ok(sqlx::query_scalar!(
            r#"WITH RECURSIVE k(key) AS (
                   SELECT MIN(key) FROM metric_points WHERE run_id = ?1
                   UNION ALL
                   SELECT (SELECT MIN(key) FROM metric_points WHERE run_id = ?1 AND key > k.key)
                   FROM k WHERE k.key IS NOT NULL)
               SELECT key AS "key!: String" FROM k WHERE key IS NOT NULL"#,
            run_id
        )
        .fetch_all(&self.pool)
        .await?)
    }

    /// The run's series for `key` with `from ≤ step ≤ to` (either `None`: open), by step,
    /// at most `max_points` long (all points with 0): a longer range is cut into `max_points`
    /// buckets of equal step width, each given as its mean step, mean value, smallest and
    /// largest value and mean wall time, in one aggregate query (the points stay in sqlite).
    /// Where the mean hides a spike the envelope keeps it.
    pub async fn metric_envelope(
        &self,
        run_id: i64,
        key: &str,
        range: (Option<u64>, Option<u64>),
        max_points: usize,
    ) -> Result<Vec<Bucket>, StoreError> {
        let lo = range.0.map_or(0, to_db);
        let hi = range.1.map_or(i64::MAX, to_db);
        // The range's ends by the key's order, and whether it holds more than `max_points`
        // (counting no further): three index lookups, not a scan of the series.
        let span = sqlx::query!(
            r#"SELECT
                 (SELECT step FROM metric_points WHERE run_id = ?1 AND key = ?2
                    AND step BETWEEN ?3 AND ?4 ORDER BY step LIMIT 1) AS "lo?: i64",
                 (SELECT step FROM metric_points WHERE run_id = ?1 AND key = ?2
                    AND step BETWEEN ?3 AND ?4 ORDER BY step DESC LIMIT 1) AS "hi?: i64",
                 (SELECT COUNT(*) FROM (SELECT 1 FROM metric_points WHERE run_id = ?1
                    AND key = ?2 AND step BETWEEN ?3 AND ?4 LIMIT ?5)) AS "n!: i64""#,
            run_id,
            key,
            lo,
            hi,
            // One more than fits tells that it does not.
            max_points.saturating_add(1).min(i64::MAX as usize) as i64
        )
        .fetch_one(&self.pool)
        .await?;
        let (Some(first), Some(last)) = (span.lo, span.hi) else {
            return Ok(Vec::new());
        };
        if max_points == 0 || span.n as usize <= max_points {
            let rows = sqlx::query!(
                r#"SELECT step, value, wall_ms FROM metric_points
                   WHERE run_id = ? AND key = ? AND step BETWEEN ? AND ? ORDER BY step"#,
                run_id,
                key,
                first,
                last
            )
            .fetch_all(&self.pool)
            .await?;
            return Ok(rows
                .into_iter()
                .map(|r| Bucket {
                    step: from_db(r.step),
                    value: r.value,
                    min: r.value,
                    max: r.value,
                    wall_ms: r.wall_ms,
                })
                .collect());
        }
        // Bucket b holds the steps with ⌊(step − first)·n / (last − first + 1)⌋ = b: the
        // range [first + ⌈b·w/n⌉, first + ⌈(b + 1)·w/n⌉) for w = last − first + 1, so each is
        // one range of the primary key, aggregated where it lies (a GROUP BY over the bucket
        // number would sort every point first: 0.43 s against 0.30 s for 1,000,000 points).
        // The buckets are disjoint step ranges, so their mean steps increase strictly; empty
        // ones are left out.
        let buckets = max_points as i64;
        let rows = sqlx::query!(
            r#"WITH RECURSIVE b(i) AS (SELECT 0 UNION ALL SELECT i + 1 FROM b WHERE i + 1 < ?5)
               SELECT (
                 SELECT json_array(CAST(AVG(step) AS INTEGER), AVG(value), MIN(value),
                                   MAX(value), CAST(AVG(wall_ms) AS INTEGER))
                 FROM metric_points
                 WHERE run_id = ?1 AND key = ?2
                   AND step >= ?3 + (b.i * (?4 - ?3 + 1) + ?5 - 1) / ?5
                   AND step < ?3 + ((b.i + 1) * (?4 - ?3 + 1) + ?5 - 1) / ?5
               ) AS "bucket!: String"
               FROM b"#,
            run_id,
            key,
            first,
            last,
            buckets
        )
        .fetch_all(&self.pool)
        .await?;
        type Row = (
            Option<i64>,
            Option<f64>,
            Option<f64>,
            Option<f64>,
            Option<i64>,
        );
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let row: Row = serde_json::from_str(&r.bucket)
                .map_err(|e| StoreError::invalid("metric_points", e.to_string()))?;
            if let (Some(step), Some(value), Some(min), Some(max), Some(wall_ms)) = row {
                out.push(Bucket {
                    step: from_db(step),
                    value,
                    min,
                    max,
                    wall_ms,
                });
            }
        }
        Ok(out)
    }
}

/// A point of a plotted series: one recorded point, or the summary of a bucket of them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bucket {
    /// The step (a bucket's mean, rounded down).
    pub step: u64,
    /// The value (a bucket's mean).
    pub value: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// When measured, Unix ms (a bucket's mean).
    pub wall_ms: i64,
}
