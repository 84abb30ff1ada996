//! Wire ↔ domain for the training service.

use std::collections::BTreeMap;

use actuate_proto::ServiceError;
use actuate_proto::common::v1::MetricSummary as PbSummary;
use actuate_proto::training::v1 as pb;
use actuate_store::{Baseline, Checkpoint, Evaluation, MetricSummary, Run, RunStatus};
use actuate_tasks::TaskKind;

use crate::jobs::JobSpec;

/// A submitted spec, checked for presence.
pub fn job_spec(spec: Option<pb::JobSpec>) -> Result<JobSpec, ServiceError> {
    let spec = spec.ok_or_else(|| ServiceError::bad_request("spec", "missing"))?;
    if spec.config_toml.trim().is_empty() {
        return Err(ServiceError::bad_request("spec.config_toml", "missing"));
    }
    Ok(JobSpec {
        name: spec.name,
        config_toml: spec.config_toml,
        seed: spec.seed,
        total_steps: spec.total_steps,
        group: spec.group,
        overrides: spec.overrides,
        max_minutes: spec.max_minutes,
        env: None,
        region: None,
    })
}

/// A run's status on the wire.
pub fn status(status: RunStatus) -> pb::JobStatus {
    match status {
        RunStatus::Queued => pb::JobStatus::Queued,
        RunStatus::Running => pb::JobStatus::Running,
        RunStatus::Succeeded => pb::JobStatus::Succeeded,
        RunStatus::Failed => pb::JobStatus::Failed,
        RunStatus::Cancelled => pb::JobStatus::Cancelled,
    }
}

/// A status filter from the wire (`None` for unspecified).
pub fn status_filter(value: i32) -> Result<Option<RunStatus>, ServiceError> {
    match pb::JobStatus::try_from(value) {
        Ok(pb::JobStatus::Unspecified) => Ok(None),
        Ok(pb::JobStatus::Queued) => Ok(Some(RunStatus::Queued)),
        Ok(pb::JobStatus::Running) => Ok(Some(RunStatus::Running)),
        Ok(pb::JobStatus::Succeeded) => Ok(Some(RunStatus::Succeeded)),
        Ok(pb::JobStatus::Failed) => Ok(Some(RunStatus::Failed)),
        Ok(pb::JobStatus::Cancelled) => Ok(Some(RunStatus::Cancelled)),
        Err(_) => Err(ServiceError::bad_request(
            "status",
            format!("unknown status {value}"),
        )),
    }
}

/// A run as a job, with its newest recorded step, its best checkpoint (0: none yet) and
/// that checkpoint's first evaluation.
pub fn job(
    run: &Run,
    step: u64,
    best_checkpoint_id: i64,
    best_metrics: Option<&BTreeMap<String, MetricSummary>>,
) -> pb::Job {
    pb::Job {
        run_id: run.id,
        name: run.name.clone(),
        task: run.task.clone(),
        algorithm: run.algorithm.clone(),
        seed: run.seed,
        group: run.group.clone(),
        status: status(run.status) as i32,
        created_ms: run.created_ms,
        started_ms: run.started_ms.unwrap_or(0),
        finished_ms: run.finished_ms.unwrap_or(0),
        error: run.error.clone().unwrap_or_default(),
        total_steps: run.total_steps,
        step,
        spec_json: run.spec_json.clone(),
        best_checkpoint_id,
        best_metrics: best_metrics
            .into_iter()
            .flatten()
            .map(|(k, m)| summary(k, m))
            .collect(),
    }
}

/// A checkpoint on the wire; `best`: it is its run's best.
pub fn checkpoint(c: &Checkpoint, best: bool) -> pb::Checkpoint {
    pb::Checkpoint {
        checkpoint_id: c.id,
        run_id: c.run_id,
        step: c.step,
        path: c.path.clone(),
        sha256: c.sha256.clone(),
        bytes: c.bytes,
        created_ms: c.created_ms,
        best,
    }
}

fn summary(name: &str, m: &MetricSummary) -> PbSummary {
    PbSummary {
        name: name.into(),
        mean: m.mean,
        ci95: m.ci95,
        n: m.n,
    }
}

/// The main metric of an evaluation of `task`: the registry's main metric of the task where
/// the evaluation reports it, else the mean return.
pub fn main_metric(e: &Evaluation, task: Option<TaskKind>) -> Option<(&str, &MetricSummary)> {
    task.and_then(|t| t.main_metric())
        .and_then(|m| e.metrics.get_key_value(m.name))
        .or_else(|| e.metrics.get_key_value("mean_return"))
        .map(|(k, m)| (k.as_str(), m))
}

/// An evaluation of a checkpoint of a `task` run on the wire.
pub fn evaluation(e: &Evaluation, task: Option<TaskKind>) -> pb::Evaluation {
    pb::Evaluation {
        evaluation_id: e.id,
        checkpoint_id: e.checkpoint_id,
        scenario: e.scenario.clone(),
        episodes: e.episodes,
        seed: e.seed,
        main_metric: main_metric(e, task).map(|(k, m)| summary(k, m)),
        mean_return: e
            .metrics
            .get("mean_return")
            .map(|m| summary("mean_return", m)),
        metrics: e.metrics.iter().map(|(k, m)| summary(k, m)).collect(),
        created_ms: e.created_ms,
    }
}

/// An evaluation's metrics as recorded: each of the task's with `mean_return`, over
/// `episodes`.
pub fn summaries(
    report: &actuate_rl::eval::EvalReport,
    episodes: u32,
) -> BTreeMap<String, MetricSummary> {
    let summary = |m: &actuate_rl::eval::Estimate| MetricSummary {
        mean: m.mean,
        ci95: m.ci95,
        n: episodes,
    };
    let mut metrics: BTreeMap<String, MetricSummary> = report
        .metrics
        .iter()
        .map(|(k, m)| (k.clone(), summary(m)))
        .collect();
    metrics.insert("mean_return".into(), summary(&report.mean_return));
    metrics
}

/// A controller's evaluation on the wire.
pub fn baseline(b: &Baseline) -> pb::ControllerEvaluation {
    pb::ControllerEvaluation {
        baseline_id: b.id,
        task: b.task.clone(),
        controller: b.controller.clone(),
        scenario: b.scenario.clone(),
        episodes: b.episodes,
        seed: b.seed,
        metrics: b.metrics.iter().map(|(k, m)| summary(k, m)).collect(),
        created_ms: b.created_ms,
    }
}

/// A page token (the id to list below) from the wire.
pub fn page_token(token: &str) -> Result<Option<i64>, ServiceError> {
    if token.is_empty() {
        return Ok(None);
    }
    token
        .parse::<i64>()
        .map(Some)
        .map_err(|_| ServiceError::bad_request("page.page_token", "not a token this service gave"))
}
