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

    /// The keys the run has points for, sorted.
    pub async fn metric_keys(&self, run_id: i64) -> Result<Vec<String>, StoreError> {
        Ok(sqlx::query_scalar!(
            "SELECT DISTINCT key FROM metric_points WHERE run_id = ? ORDER BY key",
            run_id
        )
        .fetch_all(&self.pool)
        .await?)
    }

    /// The run's `(step, value)` series for `key`, by step, thinned to `max_points` (all
    /// with 0) by [`downsample`].
    pub async fn metric_series(
        &self,
        run_id: i64,
        key: &str,
        max_points: usize,
    ) -> Result<Vec<(u64, f64)>, StoreError> {
        let rows = sqlx::query!(
            "SELECT step, value FROM metric_points WHERE run_id = ? AND key = ? ORDER BY step",
            run_id,
            key
        )
        .fetch_all(&self.pool)
        .await?;
        let series: Vec<(u64, f64)> = rows
            .into_iter()
            .map(|r| (from_db(r.step), r.value))
            .collect();
        Ok(if max_points == 0 {
            series
        } else {
            downsample(&series, max_points)
        })
    }
}

/// At most `max_points` of `series` (sorted by step) for plotting a long run: the series is
/// cut into `max_points` buckets of consecutive points and each bucket is represented by its
/// mean step and mean value, except that the first and last points are kept exactly (a curve
/// starts and ends where the run did). A series no longer than `max_points` comes back as is.
pub fn downsample(series: &[(u64, f64)], max_points: usize) -> Vec<(u64, f64)> {
    if series.len() <= max_points || max_points == 0 {
        return series.to_vec();
    }
    if max_points < 3 {
        let ends = [series[0], series[series.len() - 1]];
        return ends[..max_points.max(1)].to_vec();
    }
    let (first, last) = (series[0], series[series.len() - 1]);
    let inner = &series[1..series.len() - 1];
    let buckets = max_points - 2;
    let mut out = Vec::with_capacity(max_points);
    out.push(first);
    for b in 0..buckets {
        let (lo, hi) = (b * inner.len() / buckets, (b + 1) * inner.len() / buckets);
        let bucket = &inner[lo..hi];
        if bucket.is_empty() {
            continue;
        }
        let n = bucket.len() as f64;
        // Mean of steps in u128 so no sum overflows; strictly between its neighbours'.
        let step = bucket.iter().map(|p| u128::from(p.0)).sum::<u128>() / bucket.len() as u128;
        let value = bucket.iter().map(|p| p.1).sum::<f64>() / n;
        out.push((step as u64, value));
    }
    out.push(last);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_short_series_comes_back_whole_and_a_long_one_keeps_its_ends() {
        let series: Vec<(u64, f64)> = (0..10).map(|i| (i * 100, i as f64)).collect();
        assert_eq!(downsample(&series, 10), series);
        let thin = downsample(&series, 4);
        assert_eq!(thin.len(), 4);
        assert_eq!(thin[0], (0, 0.0));
        assert_eq!(thin[3], (900, 9.0));
        // Inner points 1..=8 in two buckets of four: means 250/2.5 and 650/6.5.
        assert_eq!(thin[1..3], [(250, 2.5), (650, 6.5)]);
    }

    proptest! {
        #[test]
        fn downsampled_series_are_short_increasing_and_within_the_range(
            len in 1usize..500,
            max in 1usize..50,
            gaps in proptest::collection::vec(1u64..1000, 500),
            values in proptest::collection::vec(-1e3f64..1e3, 500),
        ) {
            let mut step = 0;
            let series: Vec<(u64, f64)> = (0..len).map(|i| { step += gaps[i]; (step, values[i]) }).collect();
            let thin = downsample(&series, max);
            prop_assert!(thin.len() <= max.max(1));
            prop_assert!(thin.windows(2).all(|w| w[0].0 < w[1].0), "{thin:?}");
            prop_assert_eq!(thin[0], series[0]);
            let (lo, hi) = values[..len].iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            prop_assert!(thin.iter().all(|p| p.1 >= lo - 1e-9 && p.1 <= hi + 1e-9));
        }
    }
}
