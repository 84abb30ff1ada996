//! `/envs`: live simulations (create, reset, step every copy, render, close).

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::common::v1::Action;
use actuate_proto::sim::v1 as pb;

use super::types::{EnvSpec, Observation};
use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::{ApiJson, ApiQuery, OptionalJson};

/// An env to create.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateEnv {
    /// A task of the registry (`singulation`, `sorting`, `insertion`, `pendulum`; the
    /// document lists them).
    pub task: String,
    /// A scenario name (see `/tasks`), its TOML text, or empty for the default.
    #[serde(default)]
    pub scenario: String,
    /// Seed of copy 0 (copy i: seed + i).
    #[serde(default)]
    pub seed: u64,
    /// Copies stepped together (default 1; 0 is the default too).
    #[serde(default)]
    #[schema(maximum = 256)]
    pub num_envs: u32,
    /// `KEY=VALUE` overrides of the scenario's keys (`actuate rollout --set`), e.g.
    /// insertion's `region=G` or `env=lshape2d`.
    #[serde(default)]
    #[schema(max_items = 64)]
    pub overrides: Vec<String>,
}

/// A created env.
#[derive(Debug, Serialize, ToSchema)]
pub struct Env {
    /// Its id.
    pub env_id: String,
    /// Copies.
    pub num_envs: u32,
    /// Spaces.
    pub spec: Option<EnvSpec>,
}

/// A reset (the body may be left out: seed 0).
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Reset {
    /// Seed of copy 0.
    #[serde(default)]
    pub seed: u64,
}

/// First observations, one per copy.
#[derive(Debug, Serialize, ToSchema)]
pub struct Observations {
    /// One per copy.
    pub observations: Vec<Observation>,
}

/// One step of every copy.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StepRequest {
    /// One action per copy, each the action space's values in order.
    #[schema(min_items = 1, max_items = 256)]
    pub actions: Vec<Vec<f32>>,
}

/// What a step returned, per copy.
#[derive(Debug, Serialize, ToSchema)]
pub struct StepResult {
    /// Observations after the step (the next episode's first after an auto-reset).
    pub observations: Vec<Observation>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Episode reached a terminal state.
    pub terminated: Vec<bool>,
    /// Episode cut at the time limit.
    pub truncated: Vec<bool>,
    /// Steps taken in each copy's episode.
    pub episode_steps: Vec<u32>,
    /// Where an episode ended (and the copy reset), the observation it ended on, for
    /// bootstrapping a truncated episode; `null` elsewhere.
    pub final_observations: Vec<Option<Observation>>,
}

/// Which copy to render, and how large.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct FrameQuery {
    /// Copy (default 0).
    #[serde(default)]
    #[param(maximum = 255)]
    pub index: u32,
    /// Width in pixels (default 640; each side defaults alone; 0: the default).
    #[serde(default)]
    #[param(maximum = 4096)]
    pub width: u32,
    /// Height in pixels (default 240; 0: the default).
    #[serde(default)]
    #[param(maximum = 4096)]
    pub height: u32,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(create_env))
        .routes(routes!(reset_env))
        .routes(routes!(step_env))
        .routes(routes!(render_env))
        .routes(routes!(close_env))
}

/// Creates an env of `num_envs` copies.
#[utoipa::path(post, path = "/envs", tag = "envs", request_body = CreateEnv,
    responses((status = 201, body = Env), (status = 400, body = crate::error::ErrorBody),
              (status = 429, description = "As many envs are live as the service allows; close one first.", body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn create_env(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<CreateEnv>,
) -> ApiResult<impl IntoResponse> {
    let reply = state
        .peers
        .simulation
        .clone()
        .create_env(pb::CreateEnvRequest {
            task: r.task,
            scenario: r.scenario,
            seed: r.seed,
            num_envs: r.num_envs,
            overrides: r.overrides,
        })
        .await?
        .into_inner();
    Ok((
        StatusCode::CREATED,
        Json(Env {
            env_id: reply.env_id,
            num_envs: reply.num_envs,
            spec: reply.spec.map(EnvSpec::from),
        }),
    ))
}

/// Resets every copy.
#[utoipa::path(post, path = "/envs/{env_id}/reset", tag = "envs", request_body = Option<Reset>,
    params(("env_id" = String, Path, description = "env id")),
    responses((status = 200, body = Observations), (status = 404, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn reset_env(
    State(state): State<AppState>,
    Path(env_id): Path<String>,
    OptionalJson(r): OptionalJson<Reset>,
) -> ApiResult<Json<Observations>> {
    let reply = state
        .peers
        .simulation
        .clone()
        .reset(pb::ResetRequest {
            env_id,
            seed: r.seed,
        })
        .await?
        .into_inner();
    Ok(Json(Observations {
        observations: reply
            .observations
            .into_iter()
            .map(Observation::from)
            .collect(),
    }))
}

/// Steps every copy with its action.
#[utoipa::path(post, path = "/envs/{env_id}/step", tag = "envs", request_body = StepRequest,
    params(("env_id" = String, Path, description = "env id")),
    responses((status = 200, body = StepResult), (status = 400, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn step_env(
    State(state): State<AppState>,
    Path(env_id): Path<String>,
    ApiJson(r): ApiJson<StepRequest>,
) -> ApiResult<Json<StepResult>> {
    let actions = r
        .actions
        .into_iter()
        .map(|values| Action { values })
        .collect();
    let reply = state
        .peers
        .simulation
        .clone()
        .step(pb::StepRequest { env_id, actions })
        .await
        // A REST action is the gRPC action's `values` itself: `actions[2].values[5]` is
        // `actions[2][5]` here.
        .map_err(|s| AppError::from(s).map_field(|f| f.replacen(".values", "", 1)))?
        .into_inner();
    let ended = reply.terminated.iter().zip(&reply.truncated);
    let final_observations = (reply.final_observations.into_iter().zip(ended))
        .map(|(o, (&term, &trunc))| (term || trunc).then(|| Observation::from(o)))
        .collect();
    Ok(Json(StepResult {
        observations: reply
            .observations
            .into_iter()
            .map(Observation::from)
            .collect(),
        rewards: reply.rewards,
        terminated: reply.terminated,
        truncated: reply.truncated,
        episode_steps: reply.infos.iter().map(|i| i.step).collect(),
        final_observations,
    }))
}

/// A PNG frame of one copy.
#[utoipa::path(get, path = "/envs/{env_id}/frame", tag = "envs",
    params(("env_id" = String, Path, description = "env id"), FrameQuery),
    responses((status = 200, content_type = "image/png", body = Vec<u8>), (status = 404, body = crate::error::ErrorBody)))]
async fn render_env(
    State(state): State<AppState>,
    Path(env_id): Path<String>,
    ApiQuery(q): ApiQuery<FrameQuery>,
) -> ApiResult<impl IntoResponse> {
    let reply = state
        .peers
        .simulation
        .clone()
        .render(pb::RenderRequest {
            env_id,
            index: q.index,
            width: q.width,
            height: q.height,
        })
        .await?
        .into_inner();
    Ok(([(header::CONTENT_TYPE, "image/png")], reply.png))
}

/// Closes the env.
#[utoipa::path(delete, path = "/envs/{env_id}", tag = "envs",
    params(("env_id" = String, Path, description = "env id")),
    responses((status = 204), (status = 404, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn close_env(
    State(state): State<AppState>,
    Path(env_id): Path<String>,
) -> ApiResult<StatusCode> {
    state
        .peers
        .simulation
        .clone()
        .close_env(pb::CloseEnvRequest { env_id })
        .await?;
    Ok(StatusCode::NO_CONTENT)
}
