//! `/runs`: training jobs — submit, list (paged, filtered), get, cancel, follow over SSE —
//! and their metrics (downsampled on the server), checkpoints and evaluations.

use std::collections::BTreeMap;
use std::convert::Infallible;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::IntoResponse;
use axum::response::sse::{Event, KeepAlive, Sse};
use serde::{Deserialize, Serialize};
use tokio_stream::StreamExt;
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::training::v1 as pb;

use super::checkpoints::{Checkpoints, Evaluations, checkpoint_page, evaluations};
use super::types::MetricSummary;
use super::{next_page, page, page_error, parse_id};
use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::{ApiJson, ApiQuery};

/// A job to submit: a training config as `actuate train --config` reads it.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SubmitRun {
    /// The training config, TOML (see `configs/`); its `env.scenario` names a file of the
    /// server's scenarios directory.
    #[schema(min_length = 1, max_length = 262144)]
    pub config_toml: String,
    /// Display name (default: the config's).
    #[serde(default)]
    pub name: String,
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Overrides the config's step budget.
    #[schema(minimum = 1, maximum = 1_000_000_000)]
    pub total_steps: Option<u64>,
    /// Group label.
    #[serde(default)]
    pub group: String,
    /// `KEY=VALUE` overrides of the config's keys, as `actuate train --set` takes them
    /// (`ppo.learning_rate=1e-4`; `scenario.KEY` sets the scenario's: `scenario.region=G`).
    /// Checked by name before anything is recorded.
    #[serde(default)]
    #[schema(max_items = 64)]
    pub overrides: Vec<String>,
    /// Stops the run (with a checkpoint and an evaluation, as at its end) at the first
    /// progress point after this many minutes; counted again from a resume.
    #[schema(exclusive_minimum = 0.0, maximum = 10080.0)]
    pub max_minutes: Option<f64>,
}

impl From<SubmitRun> for pb::JobSpec {
    fn from(r: SubmitRun) -> Self {
        Self {
            name: r.name,
            config_toml: r.config_toml,
            seed: r.seed,
            total_steps: r.total_steps,
            group: r.group,
            overrides: r.overrides,
            max_minutes: r.max_minutes,
        }
    }
}

/// What a job would train, checked as a submission is; nothing recorded.
#[derive(Debug, Serialize, ToSchema)]
pub struct ValidatedRun {
    /// The config as it would train, overrides applied and every default written out
    /// (what `actuate train --print-config` prints; `actuate train --config` reads it).
    pub config_toml: String,
    /// The scenario it would train on, overrides applied.
    pub scenario_toml: String,
    /// The run's name.
    pub name: String,
    /// Task.
    pub task: String,
    /// `ppo` or `sac`.
    pub algorithm: String,
    /// Seed.
    pub seed: u64,
    /// Step budget.
    pub total_steps: u64,
}

/// A group of runs of one job, one per seed, submitted all or none.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SubmitGroup {
    /// The job; its `seed` is replaced by each of `seeds`, its `group` (when empty) made
    /// from its name and the time.
    pub run: SubmitRun,
    /// 1 to 64 distinct seeds (`uniqueItems` is written into the document).
    #[schema(min_items = 1, max_items = 64)]
    pub seeds: Vec<u64>,
}

/// The runs of a group.
#[derive(Debug, Serialize, ToSchema)]
pub struct RunGroup {
    /// Its label (`group` of each run).
    pub group: String,
    /// One per seed, in their order.
    pub runs: Vec<Run>,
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
    /// The checkpoint of its best in-training evaluation so far (what the run's `best.json`
    /// names; the config's `eval.best_by` is the rule), when there is one.
    pub best_checkpoint_id: Option<i64>,
    /// That checkpoint's first evaluation (the one training chose it by): every metric,
    /// by name; empty while there is none.
    pub best_metrics: Vec<MetricSummary>,
    /// The job as submitted (`config_toml` and the overrides): in `GET /runs/{run_id}`
    /// only, so that a run can be read back or submitted again.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub spec: Option<serde_json::Value>,
}

/// The longest text a run list is searched for.
const MAX_TEXT: usize = 200;

/// The run statuses' names in the API.
pub(crate) const STATUS_NAMES: [&str; 5] =
    ["queued", "running", "succeeded", "failed", "cancelled"];

/// A job status and its name in the API, both ways.
const STATUSES: [(pb::JobStatus, &str); 5] = [
    (pb::JobStatus::Queued, "queued"),
    (pb::JobStatus::Running, "running"),
    (pb::JobStatus::Succeeded, "succeeded"),
    (pb::JobStatus::Failed, "failed"),
    (pb::JobStatus::Cancelled, "cancelled"),
];

fn status_name(status: i32) -> &'static str {
    STATUSES
        .iter()
        .find(|(s, _)| *s as i32 == status)
        .map_or("unknown", |(_, name)| name)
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
            best_checkpoint_id: some(j.best_checkpoint_id),
            best_metrics: j
                .best_metrics
                .into_iter()
                .map(MetricSummary::from)
                .collect(),
            spec: None,
        }
    }
}

/// Filters and paging of the run list.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct RunQuery {
    /// Only this status.
    pub status: Option<String>,
    /// Only this task.
    pub task: Option<String>,
    /// Only this algorithm.
    pub algorithm: Option<String>,
    /// Only this group.
    pub group: Option<String>,
    /// Only runs whose name or group contains this (ASCII letters in either case), or whose
    /// id it is.
    #[param(max_length = 200)]
    pub text: Option<String>,
    /// `newest` first (the default), `oldest` first, `name` (A to Z) or `best` (the best
    /// checkpoint's evaluation of the task's main metric, highest first; runs without one
    /// last).
    pub order: Option<String>,
    /// Runs per page (default 50, at most 1000).
    #[param(minimum = 1, maximum = 1000)]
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
#[into_params(parameter_in = Query)]
pub struct MetricsQuery {
    /// Comma-separated keys (default: all).
    pub keys: Option<String>,
    /// Points per series at most (default 500; 0: all): a longer range is cut into this
    /// many equal step buckets, each its mean with its `min` and `max`, so spikes survive.
    pub max_points: Option<u32>,
    /// Only points at or after this step (a zoomed view).
    pub from_step: Option<u64>,
    /// Only points at or before this step.
    pub to_step: Option<u64>,
}

/// A metric's series.
#[derive(Debug, Serialize, ToSchema)]
pub struct Series {
    /// Key.
    pub key: String,
    /// Env steps.
    pub steps: Vec<u64>,
    /// Values (a bucket's mean where downsampled).
    pub values: Vec<f64>,
    /// Each point's smallest value (its bucket's; the value itself where not downsampled).
    pub min: Vec<f64>,
    /// Each point's largest value.
    pub max: Vec<f64>,
    /// When each was measured, Unix ms (a bucket's mean).
    pub wall_ms: Vec<i64>,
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
        .routes(routes!(validate_run))
        .routes(routes!(submit_group))
        .routes(routes!(get_run))
        .routes(routes!(cancel_run))
        .routes(routes!(run_events))
        .routes(routes!(run_metrics))
        .routes(routes!(run_metrics_csv))
        .routes(routes!(run_metric_keys))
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
    let spec = pb::JobSpec::from(r);
    let reply = state
        .peers
        .training
        .clone()
        .submit_job(pb::SubmitJobRequest { spec: Some(spec) })
        .await
        // The body is the gRPC `spec`: `spec.config_toml.env.task` → `config_toml.env.task`.
        .map_err(|s| AppError::from(s).rename_field("spec.", ""))?
        .into_inner();
    let job = reply.job.ok_or_else(|| {
        AppError::new(actuate_proto::ServiceErrorCode::Internal, "no job returned")
    })?;
    Ok((StatusCode::CREATED, Json(Run::from(job))))
}

/// Checks a job as `POST /runs` does (its config, overrides, envs and networks) and answers
/// what it would train; records nothing.
#[utoipa::path(post, path = "/runs/validate", tag = "runs", request_body = SubmitRun,
    responses((status = 200, body = ValidatedRun), (status = 400, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn validate_run(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<SubmitRun>,
) -> ApiResult<Json<ValidatedRun>> {
    let v = state
        .peers
        .training
        .clone()
        .validate_job(pb::SubmitJobRequest {
            spec: Some(r.into()),
        })
        .await
        .map_err(|s| AppError::from(s).rename_field("spec.", ""))?
        .into_inner();
    Ok(Json(ValidatedRun {
        config_toml: v.config_toml,
        scenario_toml: v.scenario_toml,
        name: v.name,
        task: v.task,
        algorithm: v.algorithm,
        seed: v.seed,
        total_steps: v.total_steps,
    }))
}

/// Submits one run of a job per seed in one group, all recorded or none.
#[utoipa::path(post, path = "/run-groups", tag = "runs", request_body = SubmitGroup,
    responses((status = 201, body = RunGroup), (status = 400, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn submit_group(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<SubmitGroup>,
) -> ApiResult<impl IntoResponse> {
    let reply = state
        .peers
        .training
        .clone()
        .submit_job_group(pb::SubmitJobGroupRequest {
            spec: Some(r.run.into()),
            seeds: r.seeds,
        })
        .await
        // The body's job is `run`: `spec.config_toml.env.task` → `run.config_toml.env.task`.
        .map_err(|s| AppError::from(s).rename_field("spec.", "run."))?
        .into_inner();
    Ok((
        StatusCode::CREATED,
        Json(RunGroup {
            group: reply.group,
            runs: reply.jobs.into_iter().map(Run::from).collect(),
        }),
    ))
}

/// Lists runs, newest first unless `order` says otherwise.
#[utoipa::path(get, path = "/runs", tag = "runs", params(RunQuery),
    responses((status = 200, body = RunPage), (status = 400, body = crate::error::ErrorBody)))]
async fn list_runs(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<RunQuery>,
) -> ApiResult<Json<RunPage>> {
    let status = match q.status.as_deref() {
        None | Some("") => pb::JobStatus::Unspecified,
        Some(name) => match STATUSES.iter().find(|(_, n)| *n == name) {
            Some((status, _)) => *status,
            None => {
                let names: Vec<&str> = STATUSES.iter().map(|(_, n)| *n).collect();
                return Err(AppError::bad_request(
                    "status",
                    format!("unknown status `{name}` ({})", names.join(", ")),
                ));
            }
        },
    };
    let text = q.text.unwrap_or_default();
    if text.chars().count() > MAX_TEXT {
        return Err(AppError::bad_request(
            "text",
            format!("more than {MAX_TEXT} characters"),
        ));
    }
    let page = page(&state.limits, q.page_size, q.page_token)?;
    let reply = state
        .peers
        .training
        .clone()
        .list_jobs(pb::ListJobsRequest {
            page: Some(page),
            status: status as i32,
            task: q.task.unwrap_or_default(),
            algorithm: q.algorithm.unwrap_or_default(),
            group: q.group.unwrap_or_default(),
            text,
            order: q.order.unwrap_or_default(),
        })
        .await
        .map_err(page_error)?
        .into_inner();
    Ok(Json(RunPage {
        runs: reply.jobs.into_iter().map(Run::from).collect(),
        next_page_token: next_page(reply.next_page_token),
        total: reply.total,
    }))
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
    let job = job(&state, &id).await?;
    let spec = serde_json::from_str(&job.spec_json).ok();
    Ok(Json(Run { spec, ..job.into() }))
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

/// Where a progress stream starts.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct EventsQuery {
    /// Only progress after this step (a reconnecting EventSource says the same with the
    /// `Last-Event-ID` header, which wins).
    pub after_step: Option<u64>,
}

/// The SSE id of the final `run` event; a reconnect that names it gets 204, which tells an
/// EventSource to stop reconnecting.
const END_EVENT_ID: &str = "end";

/// The run's progress as Server-Sent Events: `progress` events (recorded points first,
/// then live ones; the id of each is its step), then one `run` event with its final state
/// (id `end`); the stream then ends.
#[utoipa::path(get, path = "/runs/{run_id}/events", tag = "runs",
    params(("run_id" = i64, Path, description = "run id"), EventsQuery),
    responses((status = 200, content_type = "text/event-stream", body = ProgressEvent),
              (status = 204, description = "reconnected after the end"),
              (status = 400, body = crate::error::ErrorBody), (status = 404, body = crate::error::ErrorBody)))]
async fn run_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<EventsQuery>,
    headers: HeaderMap,
) -> ApiResult<axum::response::Response> {
    let run_id = parse_id(&id, "run_id")?;
    let last_id = headers
        .get("last-event-id")
        .map(|v| v.to_str().unwrap_or(""));
    let after_step = match last_id {
        Some(END_EVENT_ID) => return Ok(StatusCode::NO_CONTENT.into_response()),
        Some(id) => id.parse().map_err(|_| {
            AppError::bad_request(
                "Last-Event-ID",
                format!("`{id}` is neither a step nor `end`"),
            )
        })?,
        None => q.after_step.unwrap_or(0),
    };
    let stream = state
        .peers
        .training
        .clone()
        .watch_job(pb::WatchJobRequest { run_id, after_step })
        .await?
        .into_inner();
    let events = stream.map(|item| {
        let event = match item {
            Ok(pb::JobEvent {
                event: Some(pb::job_event::Event::Progress(p)),
            }) => Event::default()
                .event("progress")
                .id(p.step.to_string())
                .json_data(ProgressEvent {
                    step: p.step,
                    wall_ms: p.wall_ms,
                    values: p.values.into_iter().collect(),
                }),
            Ok(pb::JobEvent {
                event: Some(pb::job_event::Event::Job(j)),
            }) => Event::default()
                .event("run")
                .id(END_EVENT_ID)
                .json_data(Run::from(j)),
            Ok(pb::JobEvent { event: None }) => Ok(Event::default().comment("empty")),
            Err(status) => Event::default()
                .event("error")
                .json_data(crate::error::ErrorBody::from(AppError::from(status).0)),
        };
        Ok::<_, Infallible>(
            event.unwrap_or_else(|_| Event::default().comment("unserialisable event")),
        )
    });
    Ok(Sse::new(events)
        .keep_alive(KeepAlive::default())
        .into_response())
}

/// The run's metric series, downsampled on the server to min/max envelopes.
#[utoipa::path(get, path = "/runs/{run_id}/metrics", tag = "runs",
    params(("run_id" = i64, Path, description = "run id"), MetricsQuery),
    responses((status = 200, body = Metrics), (status = 404, body = crate::error::ErrorBody)))]
async fn run_metrics(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<MetricsQuery>,
) -> ApiResult<Json<Metrics>> {
    let run_id = parse_id(&id, "run_id")?;
    let max_points = q.max_points.unwrap_or(state.limits.default_max_points);
    let series =
        metric_series(&state, run_id, q.keys, max_points, (q.from_step, q.to_step)).await?;
    Ok(Json(Metrics { series }))
}

async fn metric_series(
    state: &AppState,
    run_id: i64,
    keys: Option<String>,
    max_points: u32,
    (from_step, to_step): (Option<u64>, Option<u64>),
) -> ApiResult<Vec<Series>> {
    let keys = keys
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
            max_points,
            from_step,
            to_step,
            keys_only: false,
        })
        .await?
        .into_inner();
    Ok(reply
        .series
        .into_iter()
        .map(|s| Series {
            key: s.key,
            steps: s.steps,
            values: s.values,
            min: s.min,
            max: s.max,
            wall_ms: s.wall_ms,
        })
        .collect())
}

/// The keys a run has recorded.
#[derive(Debug, Serialize, ToSchema)]
pub struct MetricKeys {
    /// Sorted.
    pub keys: Vec<String>,
}

/// The keys of the run's metric series (`mean_return`, `train/…`, `eval/…`), sorted.
#[utoipa::path(get, path = "/runs/{run_id}/metric-keys", tag = "runs",
    params(("run_id" = i64, Path, description = "run id")),
    responses((status = 200, body = MetricKeys), (status = 404, body = crate::error::ErrorBody)))]
async fn run_metric_keys(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<MetricKeys>> {
    let run_id = parse_id(&id, "run_id")?;
    let reply = state
        .peers
        .training
        .clone()
        .get_metrics(pb::GetMetricsRequest {
            run_id,
            keys_only: true,
            ..Default::default()
        })
        .await?
        .into_inner();
    Ok(Json(MetricKeys {
        keys: reply.series.into_iter().map(|s| s.key).collect(),
    }))
}

/// Which series to export.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ExportQuery {
    /// Comma-separated keys (default: all).
    pub keys: Option<String>,
}

/// Every recorded point of the run's series (no downsampling) as CSV in long form, one
/// point per row: `step,wall_ms,key,value`, by key then step; a download (`run-{id}-metrics.csv`).
#[utoipa::path(get, path = "/runs/{run_id}/metrics.csv", tag = "runs",
    params(("run_id" = i64, Path, description = "run id"), ExportQuery),
    responses((status = 200, content_type = "text/csv", body = String),
              (status = 404, body = crate::error::ErrorBody)))]
async fn run_metrics_csv(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<ExportQuery>,
) -> ApiResult<impl IntoResponse> {
    use std::fmt::Write as _;
    let run_id = parse_id(&id, "run_id")?;
    let series = metric_series(&state, run_id, q.keys, 0, (None, None)).await?;
    let mut csv = String::from("step,wall_ms,key,value\n");
    for s in &series {
        // Keys are `[A-Za-z0-9_/.]` by convention; quote any that is not, as RFC 4180 says.
        let key = if s.key.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", s.key.replace('"', "\"\""))
        } else {
            s.key.clone()
        };
        for ((step, wall_ms), value) in s.steps.iter().zip(&s.wall_ms).zip(&s.values) {
            let _ = writeln!(csv, "{step},{wall_ms},{key},{value}");
        }
    }
    let disposition = format!("attachment; filename=\"run-{run_id}-metrics.csv\"");
    Ok((
        [
            (
                axum::http::header::CONTENT_TYPE,
                "text/csv; charset=utf-8".to_string(),
            ),
            (axum::http::header::CONTENT_DISPOSITION, disposition),
        ],
        csv,
    ))
}

/// A page of a list.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PageQuery {
    /// Per page (default 50, at most 1000).
    #[param(minimum = 1, maximum = 1000)]
    pub page_size: Option<u32>,
    /// `next_page_token` of the previous page.
    pub page_token: Option<String>,
}

/// The run's checkpoints, newest first.
#[utoipa::path(get, path = "/runs/{run_id}/checkpoints", tag = "runs",
    params(("run_id" = i64, Path, description = "run id"), PageQuery),
    responses((status = 200, body = Checkpoints), (status = 400, body = crate::error::ErrorBody),
              (status = 404, body = crate::error::ErrorBody)))]
async fn run_checkpoints(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<PageQuery>,
) -> ApiResult<Json<Checkpoints>> {
    let run_id = parse_id(&id, "run_id")?;
    checkpoint_page(&state, run_id, q.page_size, q.page_token).await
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
