//! Evaluations: a checkpoint run for N episodes from fixed seeds on a scenario. Every metric
//! is a row of `evaluation_metrics` (to sort and filter by; which metrics a task reports is
//! the task registry's business, not the schema's) and the whole in the JSON.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use sqlx::SqliteConnection;

use crate::{Store, StoreError, from_db, now_ms, to_db};

/// A metric over episodes: mean and the half-width of its 95 % confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    /// Mean.
    pub mean: f64,
    /// Half-width of the 95 % interval.
    pub ci95: f64,
    /// Samples.
    pub n: u32,
}

/// An evaluation to record.
#[derive(Debug, Clone, PartialEq)]
pub struct NewEvaluation {
    /// The checkpoint evaluated.
    pub checkpoint_id: i64,
    /// The scenario's name or path.
    pub scenario: String,
    /// Episodes run (> 0).
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric by name; must hold `mean_return`.
    pub metrics: BTreeMap<String, MetricSummary>,
}

/// A recorded evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Row id.
    pub id: i64,
    /// The checkpoint evaluated.
    pub checkpoint_id: i64,
    /// The scenario.
    pub scenario: String,
    /// Episodes run.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric by name.
    pub metrics: BTreeMap<String, MetricSummary>,
    /// When recorded, Unix ms.
    pub created_ms: i64,
}

struct EvaluationRow {
    id: i64,
    checkpoint_id: i64,
    scenario: String,
    episodes: i64,
    seed: i64,
    metrics_json: String,
    created_ms: i64,
}

impl TryFrom<EvaluationRow> for Evaluation {
    type Error = StoreError;

    fn try_from(row: EvaluationRow) -> Result<Self, StoreError> {
        let metrics = serde_json::from_str(&row.metrics_json).map_err(|e| {
            StoreError::invalid("metrics_json", format!("evaluation {}: {e}", row.id))
        })?;
        Ok(Self {
            id: row.id,
            checkpoint_id: row.checkpoint_id,
            scenario: row.scenario,
            episodes: u32::try_from(row.episodes).unwrap_or(u32::MAX),
            seed: from_db(row.seed),
            metrics,
            created_ms: row.created_ms,
        })
    }
}

/// Refuses zero episodes, a missing `mean_return` and non-finite values, naming the field.
pub(crate) fn check_evaluation(new: &NewEvaluation) -> Result<(), StoreError> {
    check_summaries(new.episodes, &new.metrics)
}

/// Refuses zero `episodes`, `metrics` without `mean_return` and non-finite values, naming
/// the field: what every evaluation, a checkpoint's or a controller's, must hold.
pub(crate) fn check_summaries(
    episodes: u32,
    metrics: &BTreeMap<String, MetricSummary>,
) -> Result<(), StoreError> {
    if episodes == 0 {
        return Err(StoreError::invalid("episodes", "must be at least 1"));
    }
    if !metrics.contains_key("mean_return") {
        return Err(StoreError::invalid("metrics", "must hold mean_return"));
    }
    if let Some((name, _)) = metrics
        .iter()
        .find(|(_, m)| !m.mean.is_finite() || !m.ci95.is_finite())
    {
        return Err(StoreError::invalid(
            &format!("metrics.{name}"),
            "is not finite",
        ));
    }
    Ok(())
}

/// Inserts the evaluation (checked by [`check_evaluation`]) on `conn`.
pub(crate) async fn insert_evaluation(
    conn: &mut SqliteConnection,
    new: &NewEvaluation,
) -> Result<Evaluation, StoreError> {
    let ret = new.metrics["mean_return"];
    let metrics_json = serde_json::to_string(&new.metrics)
        .map_err(|e| StoreError::invalid("metrics", e.to_string()))?;
    let (episodes, seed, now) = (i64::from(new.episodes), to_db(new.seed), now_ms());
    let row = sqlx::query_as!(
        EvaluationRow,
        r#"INSERT INTO evaluations (checkpoint_id, scenario, episodes, seed, mean_return,
               mean_return_ci95, metrics_json, created_ms)
           VALUES (?, ?, ?, ?, ?, ?, ?, ?)
           RETURNING id AS "id!", checkpoint_id, scenario, episodes, seed, metrics_json,
                     created_ms"#,
        new.checkpoint_id,
        new.scenario,
        episodes,
        seed,
        ret.mean,
        ret.ci95,
        metrics_json,
        now
    )
    .fetch_one(&mut *conn)
    .await
    .map_err(|e| StoreError::or_missing(e, "checkpoint", new.checkpoint_id))?;
    for (name, m) in &new.metrics {
        let n = i64::from(m.n);
        sqlx::query!(
            "INSERT INTO evaluation_metrics (evaluation_id, name, mean, ci95, n)
             VALUES (?, ?, ?, ?, ?)",
            row.id,
            name,
            m.mean,
            m.ci95,
            n
        )
        .execute(&mut *conn)
        .await?;
    }
    row.try_into()
}

impl Store {
    /// Records an evaluation, whole or not at all.
    pub async fn record_evaluation(&self, new: &NewEvaluation) -> Result<Evaluation, StoreError> {
        check_evaluation(new)?;
        let mut tx = self.pool.begin().await?;
        let evaluation = insert_evaluation(&mut tx, new).await?;
        tx.commit().await?;
        Ok(evaluation)
    }

    /// The evaluations of the runs of `task` that report `metric`, best first (highest mean;
    /// ties to the newest), at most `limit`: e.g. the checkpoints with the highest pass rate.
    pub async fn best_evaluations(
        &self,
        task: &str,
        metric: &str,
        limit: u32,
    ) -> Result<Vec<Evaluation>, StoreError> {
        let limit = i64::from(limit.clamp(1, 1000));
        sqlx::query_as!(
            EvaluationRow,
            r#"SELECT e.id, e.checkpoint_id, e.scenario, e.episodes, e.seed, e.metrics_json,
                      e.created_ms
               FROM evaluation_metrics m
               JOIN evaluations e ON e.id = m.evaluation_id
               JOIN checkpoints c ON c.id = e.checkpoint_id
               JOIN runs r ON r.id = c.run_id
               WHERE m.name = ? AND r.task = ?
               ORDER BY m.mean DESC, e.id DESC LIMIT ?"#,
            metric,
            task,
            limit
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Evaluation::try_from)
        .collect()
    }

    /// Every evaluation of the checkpoints of `task`'s runs with the run it belongs to, oldest
    /// first: what the papers' tables are filled from.
    pub async fn evaluations_of_task(
        &self,
        task: &str,
    ) -> Result<Vec<(i64, Evaluation)>, StoreError> {
        let rows = sqlx::query!(
            r#"SELECT e.id AS "id!", e.checkpoint_id, e.scenario, e.episodes, e.seed,
                      e.metrics_json, e.created_ms, c.run_id
               FROM evaluations e
               JOIN checkpoints c ON c.id = e.checkpoint_id
               JOIN runs r ON r.id = c.run_id
               WHERE r.task = ? ORDER BY e.id"#,
            task
        )
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|r| {
                let evaluation = EvaluationRow {
                    id: r.id,
                    checkpoint_id: r.checkpoint_id,
                    scenario: r.scenario,
                    episodes: r.episodes,
                    seed: r.seed,
                    metrics_json: r.metrics_json,
                    created_ms: r.created_ms,
                };
                Ok((r.run_id, evaluation.try_into()?))
            })
            .collect()
    }

    /// The evaluations of checkpoint `checkpoint_id`, oldest first.
    pub async fn evaluations_of_checkpoint(
        &self,
        checkpoint_id: i64,
    ) -> Result<Vec<Evaluation>, StoreError> {
        sqlx::query_as!(
            EvaluationRow,
            r#"SELECT id, checkpoint_id, scenario, episodes, seed, metrics_json, created_ms
               FROM evaluations WHERE checkpoint_id = ? ORDER BY id"#,
            checkpoint_id
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Evaluation::try_from)
        .collect()
    }

    /// The evaluations of every checkpoint of run `run_id`, oldest first.
    pub async fn evaluations_of_run(&self, run_id: i64) -> Result<Vec<Evaluation>, StoreError> {
        sqlx::query_as!(
            EvaluationRow,
            r#"SELECT e.id, e.checkpoint_id, e.scenario, e.episodes, e.seed, e.metrics_json,
                      e.created_ms
               FROM evaluations e JOIN checkpoints c ON c.id = e.checkpoint_id
               WHERE c.run_id = ? ORDER BY e.id"#,
            run_id
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Evaluation::try_from)
        .collect()
    }
}
