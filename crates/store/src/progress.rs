//! A training run's progress point recorded as one transaction: its metric values, and the
//! checkpoint (with the evaluation of it) saved at that point. A crash leaves either all of
//! it or none, so a run resuming from its last recorded checkpoint replays exactly what is
//! missing.

use std::collections::BTreeMap;

use crate::checkpoints::{check_checkpoint, insert_checkpoint};
use crate::evaluations::{check_evaluation, insert_evaluation};
use crate::metrics::{check_metrics, insert_metrics};
use crate::{
    Checkpoint, Evaluation, MetricSummary, NewCheckpoint, NewEvaluation, Store, StoreError,
};

/// An evaluation of the checkpoint saved at the same point.
#[derive(Debug, Clone, PartialEq)]
pub struct PointEvaluation {
    /// The scenario evaluated on.
    pub scenario: String,
    /// Episodes.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric; must hold `mean_return`.
    pub metrics: BTreeMap<String, MetricSummary>,
}

/// One progress point of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressPoint<'a> {
    /// Env step.
    pub step: u64,
    /// When, Unix ms.
    pub wall_ms: i64,
    /// The values.
    pub values: &'a [(&'a str, f64)],
    /// The checkpoint saved at this point (its `run_id` must be the run's).
    pub checkpoint: Option<NewCheckpoint>,
    /// The evaluation of that checkpoint (refused without one).
    pub evaluation: Option<PointEvaluation>,
    /// That checkpoint is now the run's best ([`Store::best_checkpoint`]; refused without
    /// one).
    pub best: bool,
}

impl Store {
    /// Records `point` of run `run_id`, all or nothing.
    pub async fn record_progress(
        &self,
        run_id: i64,
        point: &ProgressPoint<'_>,
    ) -> Result<(Option<Checkpoint>, Option<Evaluation>), StoreError> {
        check_metrics(point.step, point.values)?;
        if let Some(c) = &point.checkpoint {
            check_checkpoint(c)?;
            if c.run_id != run_id || c.step != point.step {
                return Err(StoreError::invalid(
                    "checkpoint",
                    "must be of this run and this step",
                ));
            }
        }
        if point.best && point.checkpoint.is_none() {
            return Err(StoreError::invalid(
                "best",
                "the run's best is a checkpoint: record it at the same point",
            ));
        }
        let evaluation = match (&point.checkpoint, &point.evaluation) {
            (None, Some(_)) => {
                return Err(StoreError::invalid(
                    "evaluation",
                    "an evaluation is recorded with the checkpoint it evaluated",
                ));
            }
            (_, Some(e)) => {
                let new = NewEvaluation {
                    checkpoint_id: 0,
                    scenario: e.scenario.clone(),
                    episodes: e.episodes,
                    seed: e.seed,
                    metrics: e.metrics.clone(),
                };
                check_evaluation(&new)?;
                Some(new)
            }
            (_, None) => None,
        };
        let mut tx = self.pool.begin().await?;
        insert_metrics(&mut tx, run_id, point.step, point.wall_ms, point.values).await?;
        let mut recorded = (None, None);
        if let Some(c) = &point.checkpoint {
            let checkpoint = insert_checkpoint(&mut tx, c).await?;
            if point.best {
                sqlx::query!(
                    r#"INSERT INTO best_checkpoints (run_id, checkpoint_id) VALUES (?, ?)
                       ON CONFLICT (run_id) DO UPDATE SET checkpoint_id = excluded.checkpoint_id"#,
                    run_id,
                    checkpoint.id
                )
                .execute(&mut *tx)
                .await?;
            }
            if let Some(mut e) = evaluation {
                e.checkpoint_id = checkpoint.id;
                recorded.1 = Some(insert_evaluation(&mut tx, &e).await?);
            }
            recorded.0 = Some(checkpoint);
        }
        tx.commit().await?;
        Ok(recorded)
    }
}
