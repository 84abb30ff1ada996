//! `/checkpoints`: every run's checkpoints, their evaluations, and evaluating one now.

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::training::v1 as pb;

use super::types::MetricSummary;
use super::{next_page, page, page_error, parse_id};
use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::{ApiJson, ApiQuery};

/// A saved checkpoint.
#[derive(Debug, Serialize, ToSchema)]
pub struct Checkpoint {
    /// Id.
    pub checkpoint_id: i64,
    /// Its run.
    pub run_id: i64,
    /// Training step.
    pub step: u64,
    /// Directory (relative to the data directory).
    pub path: String,
    /// sha256 of its files.
    pub sha256: String,
    /// Their size.
    pub bytes: u64,
    /// Unix ms.
    pub created_ms: i64,
    /// It is its run's best checkpoint (the run's `best_checkpoint_id`).
    pub best: bool,
}

impl From<pb::Checkpoint> for Checkpoint {
    fn from(c: pb::Checkpoint) -> Self {
        Self {
            checkpoint_id: c.checkpoint_id,
            run_id: c.run_id,
            step: c.step,
            path: c.path,
            sha256: c.sha256,
            bytes: c.bytes,
            created_ms: c.created_ms,
            best: c.best,
        }
    }
}

/// A page of checkpoints, newest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct Checkpoints {
    /// The checkpoints.
    pub checkpoints: Vec<Checkpoint>,
    /// Pass as `page_token` for the next page.
    pub next_page_token: Option<String>,
}

/// An evaluation of a checkpoint.
#[derive(Debug, Serialize, ToSchema)]
pub struct Evaluation {
    /// Id.
    pub evaluation_id: i64,
    /// The checkpoint.
    pub checkpoint_id: i64,
    /// Scenario (empty: the one trained on).
    pub scenario: String,
    /// Episodes.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// The task's main metric (the first of its list in `/tasks`), else the mean return.
    pub main_metric: Option<MetricSummary>,
    /// Every metric.
    pub metrics: Vec<MetricSummary>,
    /// Unix ms.
    pub created_ms: i64,
}

impl From<pb::Evaluation> for Evaluation {
    fn from(e: pb::Evaluation) -> Self {
        Self {
            evaluation_id: e.evaluation_id,
            checkpoint_id: e.checkpoint_id,
            scenario: e.scenario,
            episodes: e.episodes,
            seed: e.seed,
            main_metric: e.main_metric.map(MetricSummary::from),
            metrics: e.metrics.into_iter().map(MetricSummary::from).collect(),
            created_ms: e.created_ms,
        }
    }
}

/// Evaluations.
#[derive(Debug, Serialize, ToSchema)]
pub struct Evaluations {
    /// Oldest first.
    pub evaluations: Vec<Evaluation>,
}

/// What to evaluate on.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EvaluateRequest {
    /// Scenario name or TOML (default: the one trained on).
    #[serde(default)]
    pub scenario: String,
    /// Episodes, 1 to 1000.
    #[schema(minimum = 1, maximum = 1000)]
    pub episodes: u32,
    /// First episode seed.
    #[serde(default)]
    pub seed: u64,
}

/// Paging of the checkpoint list.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct CheckpointQuery {
    /// Only this run's.
    #[param(minimum = 1)]
    pub run_id: Option<i64>,
    /// Per page (default 50, at most 1000).
    #[param(minimum = 1, maximum = 1000)]
    pub page_size: Option<u32>,
    /// `next_page_token` of the previous page.
    pub page_token: Option<String>,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(list_checkpoints))
        .routes(routes!(evaluate_checkpoint))
        .routes(routes!(checkpoint_evaluations))
}

/// Checkpoints of every run (or one), newest first.
#[utoipa::path(get, path = "/checkpoints", tag = "checkpoints", params(CheckpointQuery),
    responses((status = 200, body = Checkpoints), (status = 400, body = crate::error::ErrorBody),
              (status = 404, description = "No run has the `run_id` asked for.", body = crate::error::ErrorBody)))]
async fn list_checkpoints(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<CheckpointQuery>,
) -> ApiResult<Json<Checkpoints>> {
    let run_id = match q.run_id {
        None => 0,
        Some(id) if id > 0 => id,
        Some(id) => {
            return Err(AppError::bad_request(
                "run_id",
                format!("`{id}` is not an id"),
            ));
        }
    };
    checkpoint_page(&state, run_id, q.page_size, q.page_token).await
}

/// Evaluates a checkpoint now and records the result.
#[utoipa::path(post, path = "/checkpoints/{checkpoint_id}/evaluate", tag = "checkpoints",
    params(("checkpoint_id" = i64, Path, description = "checkpoint id")), request_body = EvaluateRequest,
    responses((status = 201, body = Evaluation), (status = 400, body = crate::error::ErrorBody),
              (status = 404, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn evaluate_checkpoint(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiJson(r): ApiJson<EvaluateRequest>,
) -> ApiResult<impl IntoResponse> {
    let checkpoint_id = parse_id(&id, "checkpoint_id")?;
    let reply = state
        .peers
        .training
        .clone()
        .evaluate(pb::EvaluateRequest {
            checkpoint_id,
            scenario: r.scenario,
            episodes: r.episodes,
            seed: r.seed,
        })
        .await?
        .into_inner();
    Ok((StatusCode::CREATED, Json(Evaluation::from(reply))))
}

/// The checkpoint's evaluations, oldest first.
#[utoipa::path(get, path = "/checkpoints/{checkpoint_id}/evaluations", tag = "checkpoints",
    params(("checkpoint_id" = i64, Path, description = "checkpoint id")),
    responses((status = 200, body = Evaluations), (status = 404, body = crate::error::ErrorBody)))]
async fn checkpoint_evaluations(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Evaluations>> {
    evaluations(&state, 0, parse_id(&id, "checkpoint_id")?).await
}

/// The checkpoint page of run `run_id` (0: every run's).
pub(super) async fn checkpoint_page(
    state: &AppState,
    run_id: i64,
    page_size: Option<u32>,
    page_token: Option<String>,
) -> ApiResult<Json<Checkpoints>> {
    let page = page(&state.limits, page_size, page_token)?;
    let reply = state
        .peers
        .training
        .clone()
        .list_checkpoints(pb::ListCheckpointsRequest {
            run_id,
            page: Some(page),
        })
        .await
        .map_err(page_error)?
        .into_inner();
    Ok(Json(Checkpoints {
        checkpoints: reply
            .checkpoints
            .into_iter()
            .map(Checkpoint::from)
            .collect(),
        next_page_token: next_page(reply.next_page_token),
    }))
}

/// The evaluations of run `run_id` or of checkpoint `checkpoint_id` (the other 0).
pub(super) async fn evaluations(
    state: &AppState,
    run_id: i64,
    checkpoint_id: i64,
) -> ApiResult<Json<Evaluations>> {
    let reply = state
        .peers
        .training
        .clone()
        .list_evaluations(pb::ListEvaluationsRequest {
            run_id,
            checkpoint_id,
        })
        .await?
        .into_inner();
    Ok(Json(Evaluations {
        evaluations: reply
            .evaluations
            .into_iter()
            .map(Evaluation::from)
            .collect(),
    }))
}
