//! Episode metrics: what each task reports, named once in its registry entry
//! ([`MetricDef`], `Task::METRICS`), and the recorder that computes them from its steps
//! ([`EpisodeRecorder`], `Task::recorder`). The evaluation runner, the rollout command, the
//! records and the API all read the list from the registry.

use serde::Serialize;
use serde_json::{Map, Value, json};

use crate::env::Step;

/// How a metric is summarised over the episodes of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Aggregate {
    /// The mean of the episodes' values, with its 95 % interval.
    Mean,
    /// `numerator` summed over the episodes over `denominator` summed (both metrics of the
    /// task; 0 when the denominator is): the rate over all parcels of all episodes, where the
    /// mean weights every episode alike. Evaluations also report it as `of` (their `pooled`).
    Pooled {
        /// The per-episode rate this pools.
        of: &'static str,
        /// The summed count on top.
        numerator: &'static str,
        /// The summed count below.
        denominator: &'static str,
    },
}

/// One metric a task reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MetricDef {
    /// Its key (`pass_rate`), in evaluations, records and the API.
    pub name: &'static str,
    /// Its name for people (`Pass rate`).
    pub display: &'static str,
    /// Its unit (`1` for rates and fractions, `parcels/h`, `steps`, `parcels`).
    pub unit: &'static str,
    /// What it measures, with its source.
    pub description: &'static str,
    /// More is better, and `eval.best_by` may pick a run's best checkpoint by it.
    pub selectable: bool,
    /// How evaluations summarise it over episodes.
    pub aggregate: Aggregate,
}

impl MetricDef {
    /// A metric averaged over episodes.
    pub const fn mean(
        name: &'static str,
        display: &'static str,
        unit: &'static str,
        selectable: bool,
        description: &'static str,
    ) -> Self {
        Self {
            name,
            display,
            unit,
            description,
            selectable,
            aggregate: Aggregate::Mean,
        }
    }
}

/// Computes a task's metrics from the steps of its episodes.
pub trait EpisodeRecorder: Send {
    /// Counts one step (of one episode or of several one after another).
    fn record(&mut self, step: &Step);

    /// The task's [`Aggregate::Mean`] metrics over what was recorded, in the order of its
    /// list: for one episode, that episode's values.
    fn values(&self) -> Vec<(&'static str, f64)>;

    /// A rollout's report over everything recorded (`actuate rollout --json`): the metrics
    /// and the counts behind them, `episodes`, `steps` and `mean_return`.
    fn summary(&self) -> Map<String, Value>;
}

/// Episode returns and lengths, which every recorder keeps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Returns {
    /// Episodes finished.
    pub episodes: u64,
    /// Steps recorded.
    pub steps: u64,
    /// Sum of the finished episodes' returns.
    pub return_sum: f64,
    /// Return of the episode in progress.
    pub current: f64,
}

impl Returns {
    /// Counts one step.
    pub fn record(&mut self, step: &Step) {
        self.steps += 1;
        self.current += step.reward as f64;
        if step.done() {
            self.episodes += 1;
            self.return_sum += self.current;
            self.current = 0.0;
        }
    }

    /// Mean return of the finished episodes (0 without any).
    pub fn mean_return(&self) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            self.return_sum / self.episodes as f64
        }
    }
}

/// The recorder of a task without metrics of its own (Pendulum): returns and lengths only.
#[derive(Debug, Clone, Default)]
pub struct ReturnRecorder(Returns);

impl EpisodeRecorder for ReturnRecorder {
    fn record(&mut self, step: &Step) {
        self.0.record(step);
    }

    fn values(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }

    fn summary(&self) -> Map<String, Value> {
        let r = &self.0;
        let v = json!({"episodes": r.episodes, "steps": r.steps, "mean_return": r.mean_return()});
        v.as_object().cloned().unwrap_or_default()
    }
}
