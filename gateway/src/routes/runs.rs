//! `/runs`: training jobs — submit, list (paged, filtered), get, cancel, follow over SSE —
//! and their metrics (downsampled on the server), checkpoints and evaluations.

use std::collections::BTreeMap;
use std::convert::Infallible;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::response::sse::{Event, KeepAlive, Sse};
use serde::{Deserialize, Serialize};
use tokio_stream::{Stream, StreamExt};
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::common::v1::PageRequest;
use actuate_proto::training::v1 as pb;

use super::checkpoints::{Checkpoints, Evaluations, checkpoint_page, evaluations};
use super::parse_id;
use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::{ApiJson, ApiQuery};

/// A job to submit: a training config as `actuate train --config` reads it.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SubmitRun {
    /// The training config, TOML (see `configs/`); its `env.scenario` names a file of the
    /// server's scenarios directory.
    pub config_toml: String,
    /// Display name (default: the config's).
    #[serde(default)]
    pub name: String,
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Overrides the config's step budget (≥ 1).
    pub total_steps: Option<u64>,
    /// Insertion environment override.
    #[serde(default)]
    pub env: String,
    /// Insertion start region override (`T`, `G`).
    #[serde(default)]
    pub region: String,
    /// Group label.
    #[serde(default)]
    pub group: String,
}

/// A run (a training job).
#[derive(Debug, Serialize, ToSchema)]
pub struct Run {
    /// Id.
    pub run_id: i64,
    /// Name.
    pub name: String,
    /// Task.
    pub task: String,
    /// `ppo` or `sac`.
    pub algorithm: String,
    /// Seed.
    pub seed: u64,
    /// Group label.
    pub group: String,
    /// `queued`, `running`, `succeeded`, `failed` or `cancelled`.
    pub status: String,
    /// Step budget.
    pub total_steps: u64,
    /// Newest recorded step.
    pub step: u64,
    /// Unix ms.
    pub created_ms: i64,
    /// Unix ms, when started.
    pub started_ms: Option<i64>,
    /// Unix ms, when finished.
    pub finished_ms: Option<i64>,
    /// Why it failed.
    pub error: Option<String>,
}

fn status_name(status: i32) -> &'static str {
    match pb::JobStatus::try_from(status) {
        Ok(pb::JobStatus::Queued) => "queued",
        Ok(pb::JobStatus::Running) => "running",
        Ok(pb::JobStatus::Succeeded) => "succeeded",
        Ok(pb::JobStatus::Failed) => "failed",
        Ok(pb::JobStatus::Cancelled) => "cancelled",
        _ => "unknown",
    }
}

impl From<pb::Job> for Run {
    fn from(j: pb::Job) -> Self {
        let some = |t: i64| (t > 0).then_some(t);
        Self {
            run_id: j.run_id,
            name: j.name,
            task: j.task,
            algorithm: j.algorithm,
            seed: j.seed,
            group: j.group,
            status: status_name(j.status).into(),
            total_steps: j.total_steps,
            step: j.step,
            created_ms: j.created_ms,
            started_ms: some(j.started_ms),
            finished_ms: some(j.finished_ms),
            error: (!j.error.is_empty()).then_some(j.error),
        }
    }
}

/// Filters and paging of the run list.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
pub struct RunQuery {
    /// Only this status.
    pub status: Option<String>,
    /// Only this task.
    pub task: Option<String>,
    /// Only this algorithm.
    pub algorithm: Option<String>,
    /// Only this group.
    pub group: Option<String>,
    /// Runs per page (default 50, at most 1000).
    pub page_size: Option<u32>,
    /// `next_page_token` of the previous page.
    pub page_token: Option<String>,
}

/// A page of runs, newest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct RunPage {
    /// The runs.
    pub runs: Vec<Run>,
    /// Pass as `page_token` for the next page; absent on the last.
    pub next_page_token: Option<String>,
    /// Runs matching the filters in all.
    pub total: u64,
}

/// Which series and how many points.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
pub struct MetricsQuery {
    /// Comma-separated keys (default: all).
    pub keys: Option<String>,
    /// Points per series at most, downsampled on the server (default 500; 0: all).
    pub max_points: Option<u32>,
}

/// A metric's series.
#[derive(Debug, Serialize, ToSchema)]
pub struct Series {
    /// Key.
    pub key: String,
    /// Env steps.
    pub steps: Vec<u64>,
    /// Values.
    pub values: Vec<f64>,
}

/// The series of a run.
#[derive(Debug, Serialize, ToSchema)]
pub struct Metrics {
    /// One per key.
    pub series: Vec<Series>,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(submit_run, list_runs))
        .routes(routes!(get_run))
        .routes(routes!(cancel_run))
        .routes(routes!(run_events))
        .routes(routes!(run_metrics))
        .routes(routes!(run_checkpoints))
        .routes(routes!(run_evaluations))
}

/// Submits a training job.
#[utoipa::path(post, path = "/runs", tag = "runs", request_body = SubmitRun,
    responses((status = 201, body = Run), (status = 400, body = crate::error::ErrorBody),
              (status = 401, body = crate::error::ErrorBody), (status = 413, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn submit_run(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<SubmitRun>,
) -> ApiResult<impl IntoResponse> {
    let spec = pb::JobSpec {
        name: r.name,
        config_toml: r.config_toml,
        seed: r.seed,
        total_steps: r.total_steps,
        env: r.env,
        region: r.region,
        group: r.group,
    };
    let reply = state
        .peers
        .training
        .clone()
        .submit_job(pb::SubmitJobRequest { spec: Some(spec) })
        .await?
        .into_inner();
    let job = reply.job.ok_or_else(|| {
        AppError::new(actuate_proto::ServiceErrorCode::Internal, "no job returned")
    })?;
    Ok((StatusCode::CREATED, Json(Run::from(job))))
}

/// Lists runs, newest first.
#[utoipa::path(get, path = "/runs", tag = "runs", params(RunQuery),
    responses((status = 200, body = RunPage), (status = 400, body = crate::error::ErrorBody)))]
async fn list_runs(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<RunQuery>,
) -> ApiResult<Json<RunPage>> {
    let status = match q.status.as_deref() {
        None | Some("") => pb::JobStatus::Unspecified,
        Some("queued") => pb::JobStatus::Queued,
        Some("running") => pb::JobStatus::Running,
        Some("succeeded") => pb::JobStatus::Succeeded,
        Some("failed") => pb::JobStatus::Failed,
        Some("cancelled") => pb::JobStatus::Cancelled,
        Some(other) => {
            return Err(AppError::bad_request(
                "status",
                format!("unknown status `{other}` (queued, running, succeeded, failed, cancelled)"),
            ));
        }
    };
    let page_size = q.page_size.unwrap_or(50);
    if page_size == 0 || page_size > state.limits.max_page {
        return Err(AppError::bad_request(
            "page_size",
            format!("must be in 1..={}", state.limits.max_page),
        ));
    }
    let reply = state
        .peers
        .training
        .clone()
        .list_jobs(pb::ListJobsRequest {
            page: Some(PageRequest {
                page_size,
                page_token: q.page_token.unwrap_or_default(),
            }),
            status: status as i32,
            task: q.task.unwrap_or_default(),
            algorithm: q.algorithm.unwrap_or_default(),
            group: q.group.unwrap_or_default(),
        })
        .await
        .map_err(|s| rename_page_field(s.into()))?
        .into_inner();
    Ok(Json(RunPage {
        runs: reply.jobs.into_iter().map(Run::from).collect(),
        next_page_token: (!reply.next_page_token.is_empty()).then_some(reply.next_page_token),
        total: reply.total,
    }))
}

/// The gRPC field `page.page_token` is the query's `page_token`.
fn rename_page_field(mut e: AppError) -> AppError {
    if let Some(f) = e.0.field.as_deref().and_then(|f| f.strip_prefix("page.")) {
        e.0.field = Some(f.to_string());
    }
    e
}

async fn job(state: &AppState, id: &str) -> ApiResult<pb::Job> {
    let run_id = parse_id(id, "run_id")?;
    Ok(state
        .peers
        .training
        .clone()
        .get_job(pb::GetJobRequest { run_id })
        .await?
        .into_inner())
}

/// One run.
#[utoipa::path(get, path = "/runs/{run_id}", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, body = Run), (status = 404, body = crate::error::ErrorBody)))]
async fn get_run(State(state): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Run>> {
    Ok(Json(job(&state, &id).await?.into()))
}

/// Cancels a run: a queued one at once, a running one at its next progress point.
#[utoipa::path(post, path = "/runs/{run_id}/cancel", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, body = Run), (status = 404, body = crate::error::ErrorBody),
              (status = 409, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn cancel_run(State(state): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Run>> {
    let run_id = parse_id(&id, "run_id")?;
    let reply = state
        .peers
        .training
        .clone()
        .cancel_job(pb::CancelJobRequest { run_id })
        .await?;
    Ok(Json(reply.into_inner().into()))
}

/// A progress point as an SSE `progress` event.
#[derive(Debug, Serialize, ToSchema)]
pub struct ProgressEvent {
    /// Env step.
    pub step: u64,
    /// Unix ms.
    pub wall_ms: i64,
    /// Values by key.
    pub values: BTreeMap<String, f64>,
}

/// The run's progress as Server-Sent Events: `progress` events (recorded points first,
/// then live ones), then one `run` event with its final state; the stream then ends.
#[utoipa::path(get, path = "/runs/{run_id}/events", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, content_type = "text/event-stream", body = ProgressEvent),
              (status = 404, body = crate::error::ErrorBody)))]
async fn run_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    let run_id = parse_id(&id, "run_id")?;
    let stream = state
        .peers
        .training
        .clone()
        .watch_job(pb::WatchJobRequest {
            run_id,
            after_step: 0,
        })
        .await?
        .into_inner();
    let events = stream.map(|item| {
        let event = match item {
            Ok(pb::JobEvent {
                event: Some(pb::job_event::Event::Progress(p)),
            }) => Event::default().event("progress").json_data(ProgressEvent {
                step: p.step,
                wall_ms: p.wall_ms,
                values: p.values.into_iter().collect(),
            }),
            Ok(pb::JobEvent {
                event: Some(pb::job_event::Event::Job(j)),
            }) => Event::default().event("run").json_data(Run::from(j)),
            Ok(pb::JobEvent { event: None }) => Ok(Event::default().comment("empty")),
            Err(status) => {
                let e = crate::error::AppError::from(status).0;
                Event::default()
                    .event("error")
                    .json_data(crate::error::ErrorBody {
                        code: e.code.as_str().into(),
                        message: e.message,
                        field: e.field,
                    })
            }
        };
        Ok(event.unwrap_or_else(|_| Event::default().comment("unserialisable event")))
    });
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}

/// The run's metric series, downsampled on the server.
#[utoipa::path(get, path = "/runs/{run_id}/metrics", tag = "runs",
    params(("run_id" = i64, Path, description = "run id"), MetricsQuery),
    responses((status = 200, body = Metrics), (status = 404, body = crate::error::ErrorBody)))]
async fn run_metrics(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<MetricsQuery>,
) -> ApiResult<Json<Metrics>> {
    let run_id = parse_id(&id, "run_id")?;
    let keys = q
        .keys
        .map(|k| {
            k.split(',')
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default();
    let reply = state
        .peers
        .training
        .clone()
        .get_metrics(pb::GetMetricsRequest {
            run_id,
            keys,
            max_points: q.max_points.unwrap_or(state.limits.default_max_points),
        })
        .await?
        .into_inner();
    Ok(Json(Metrics {
        series: reply
            .series
            .into_iter()
            .map(|s| Series {
                key: s.key,
                steps: s.steps,
                values: s.values,
            })
            .collect(),
    }))
}

/// The run's checkpoints, newest first.
#[utoipa::path(get, path = "/runs/{run_id}/checkpoints", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, body = Checkpoints), (status = 404, body = crate::error::ErrorBody)))]
async fn run_checkpoints(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Checkpoints>> {
    checkpoint_page(
        &state,
        parse_id(&id, "run_id")?,
        state.limits.max_page,
        String::new(),
    )
    .await
}

/// The evaluations of the run's checkpoints, oldest first.
#[utoipa::path(get, path = "/runs/{run_id}/evaluations", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, body = Evaluations), (status = 404, body = crate::error::ErrorBody)))]
async fn run_evaluations(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Evaluations>> {
    evaluations(&state, parse_id(&id, "run_id")?, 0).await
}
