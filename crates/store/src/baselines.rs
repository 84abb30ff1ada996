//! Baseline controllers evaluated like checkpoints (the same episodes, the same estimators)
//! for the papers' tables: a controller has no checkpoint, so its evaluations are rows of
//! their own, one per controller, scenario, episodes and seed.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::evaluations::{MetricSummary, check_summaries};
use crate::{Store, StoreError, from_db, now_ms, to_db};

/// A controller's evaluation to record.
#[derive(Debug, Clone, PartialEq)]
pub struct NewBaseline {
    /// The task.
    pub task: String,
    /// The controller (`greedy`, `scripted`, ...).
    pub controller: String,
    /// The scenario as the request named it.
    pub scenario: String,
    /// Episodes run (> 0).
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric by name; must hold `mean_return`.
    pub metrics: BTreeMap<String, MetricSummary>,
}

/// A recorded controller evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Baseline {
    /// Row id.
    pub id: i64,
    /// The task.
    pub task: String,
    /// The controller.
    pub controller: String,
    /// The scenario.
    pub scenario: String,
    /// Episodes run.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric by name.
    pub metrics: BTreeMap<String, MetricSummary>,
    /// When recorded (or last replaced), Unix ms.
    pub created_ms: i64,
}

struct BaselineRow {
    id: i64,
    task: String,
    controller: String,
    scenario: String,
    episodes: i64,
    seed: i64,
    metrics_json: String,
    created_ms: i64,
}

impl TryFrom<BaselineRow> for Baseline {
    type Error = StoreError;

    fn try_from(row: BaselineRow) -> Result<Self, StoreError> {
        let metrics = serde_json::from_str(&row.metrics_json).map_err(|e| {
            StoreError::invalid("metrics_json", format!("baseline {}: {e}", row.id))
        })?;
        Ok(Self {
            id: row.id,
            task: row.task,
            controller: row.controller,
            scenario: row.scenario,
            episodes: u32::try_from(row.episodes).unwrap_or(u32::MAX),
            seed: from_db(row.seed),
            metrics,
            created_ms: row.created_ms,
        })
    }
}

impl Store {
    /// Records a controller's evaluation, replacing the one of the same controller, scenario,
    /// episodes and seed; refused by field when a name is empty, `episodes` is 0 or a metric
    /// is missing or not finite.
    pub async fn record_baseline(&self, new: &NewBaseline) -> Result<Baseline, StoreError> {
        for (field, value) in [("task", &new.task), ("controller", &new.controller)] {
            if value.trim().is_empty() {
                return Err(StoreError::invalid(field, "must not be empty"));
            }
        }
        check_summaries(new.episodes, &new.metrics)?;
        let metrics_json = serde_json::to_string(&new.metrics)
            .map_err(|e| StoreError::invalid("metrics", e.to_string()))?;
        let (episodes, seed, now) = (i64::from(new.episodes), to_db(new.seed), now_ms());
        sqlx::query_as!(
            BaselineRow,
            r#"INSERT INTO baseline_evaluations
                   (task, controller, scenario, episodes, seed, metrics_json, created_ms)
               VALUES (?, ?, ?, ?, ?, ?, ?)
               ON CONFLICT (task, controller, scenario, episodes, seed) DO UPDATE
                   SET metrics_json = excluded.metrics_json, created_ms = excluded.created_ms
               RETURNING id AS "id!", task, controller, scenario, episodes, seed, metrics_json,
                         created_ms"#,
            new.task,
            new.controller,
            new.scenario,
            episodes,
            seed,
            metrics_json,
            now
        )
        .fetch_one(&self.pool)
        .await?
        .try_into()
    }

    /// The controller evaluations of `task`, oldest first.
    pub async fn baselines_of_task(&self, task: &str) -> Result<Vec<Baseline>, StoreError> {
        sqlx::query_as!(
            BaselineRow,
            r#"SELECT id, task, controller, scenario, episodes, seed, metrics_json, created_ms
               FROM baseline_evaluations WHERE task = ? ORDER BY id"#,
            task
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Baseline::try_from)
        .collect()
    }
}
