//! `/policies`: checkpoints loaded in the policy service, and acting with them.

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::policy::v1 as pb;
use actuate_proto::policy::v1::load_policy_request::Source;

use super::types::{EnvSpec, Observation};
use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::ApiJson;

/// Which checkpoint to load: exactly one of the three.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoadPolicy {
    /// A checkpoint of the store (its hash is checked).
    pub checkpoint_id: Option<i64>,
    /// A checkpoint directory on the policy service's machine.
    pub path: Option<String>,
    /// The newest checkpoint of this run (replacing a policy loaded for it).
    pub latest_of_run: Option<i64>,
}

/// A loaded policy.
#[derive(Debug, Serialize, ToSchema)]
pub struct PolicyInfo {
    /// Id to act with.
    pub policy_id: String,
    /// Store checkpoint (0 when loaded by path).
    pub checkpoint_id: i64,
    /// Its run (0 when loaded by path).
    pub run_id: i64,
    /// Its directory.
    pub path: String,
    /// sha256 of its files.
    pub sha256: String,
    /// Training step.
    pub step: u64,
    /// `ppo` or `sac`.
    pub algorithm: String,
    /// `mlp`, `residual`, `msvf`.
    pub structure: String,
    /// Its spaces.
    pub spec: Option<EnvSpec>,
}

impl From<pb::PolicyInfo> for PolicyInfo {
    fn from(p: pb::PolicyInfo) -> Self {
        Self {
            policy_id: p.policy_id,
            checkpoint_id: p.checkpoint_id,
            run_id: p.run_id,
            path: p.path,
            sha256: p.sha256,
            step: p.step,
            algorithm: p.algorithm,
            structure: p.structure,
            spec: p.spec.map(EnvSpec::from),
        }
    }
}

/// Loaded policies.
#[derive(Debug, Serialize, ToSchema)]
pub struct Policies {
    /// By id.
    pub policies: Vec<PolicyInfo>,
}

/// Observations to act on.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ActRequest {
    /// One or more observations of the policy's space (at most 4096).
    #[schema(min_items = 1, max_items = 4096)]
    pub observations: Vec<Observation>,
}

/// The deterministic policy's actions, one per observation.
#[derive(Debug, Serialize, ToSchema)]
pub struct Actions {
    /// In the action space's order.
    pub actions: Vec<Vec<f32>>,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(load_policy, list_policies))
        .routes(routes!(act))
        .routes(routes!(unload_policy))
}

/// Loads a checkpoint into the policy service.
#[utoipa::path(post, path = "/policies", tag = "policies", request_body = LoadPolicy,
    responses((status = 201, body = PolicyInfo), (status = 400, body = crate::error::ErrorBody),
              (status = 404, body = crate::error::ErrorBody), (status = 409, body = crate::error::ErrorBody),
              (status = 429, description = "As many policies are loaded as the service allows; unload one first.", body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn load_policy(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<LoadPolicy>,
) -> ApiResult<impl IntoResponse> {
    let source = match (r.checkpoint_id, r.path, r.latest_of_run) {
        (Some(id), None, None) => Source::CheckpointId(id),
        (None, Some(path), None) => Source::Path(path),
        (None, None, Some(run)) => Source::LatestOfRun(run),
        (None, None, None) => {
            return Err(AppError::bad_request(
                "checkpoint_id",
                "give one of checkpoint_id, path and latest_of_run",
            ));
        }
        // More than one: the last of them is the one too many.
        (_, _, latest) => {
            let field = if latest.is_some() {
                "latest_of_run"
            } else {
                "path"
            };
            return Err(AppError::bad_request(
                field,
                "give only one of checkpoint_id, path and latest_of_run",
            ));
        }
    };
    let reply = state
        .peers
        .policy
        .clone()
        .load_policy(pb::LoadPolicyRequest {
            source: Some(source),
        })
        .await?
        .into_inner();
    let info = reply.policy.ok_or_else(|| {
        AppError::new(
            actuate_proto::ServiceErrorCode::Internal,
            "no policy returned",
        )
    })?;
    Ok((StatusCode::CREATED, Json(PolicyInfo::from(info))))
}

/// The loaded policies.
#[utoipa::path(get, path = "/policies", tag = "policies", responses((status = 200, body = Policies)))]
async fn list_policies(State(state): State<AppState>) -> ApiResult<Json<Policies>> {
    let reply = state
        .peers
        .policy
        .clone()
        .list_policies(pb::ListPoliciesRequest {})
        .await?;
    Ok(Json(Policies {
        policies: reply
            .into_inner()
            .policies
            .into_iter()
            .map(PolicyInfo::from)
            .collect(),
    }))
}

/// Actions for a batch of observations.
#[utoipa::path(post, path = "/policies/{policy_id}/act", tag = "policies", request_body = ActRequest,
    params(("policy_id" = String, Path, description = "policy id")),
    responses((status = 200, body = Actions), (status = 400, body = crate::error::ErrorBody),
              (status = 404, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn act(
    State(state): State<AppState>,
    Path(policy_id): Path<String>,
    ApiJson(r): ApiJson<ActRequest>,
) -> ApiResult<Json<Actions>> {
    let reply = state
        .peers
        .policy
        .clone()
        .act(pb::ActRequest {
            policy_id,
            observations: r.observations.into_iter().map(Into::into).collect(),
        })
        .await?
        .into_inner();
    Ok(Json(Actions {
        actions: reply.actions.into_iter().map(|a| a.values).collect(),
    }))
}

/// Unloads a policy.
#[utoipa::path(delete, path = "/policies/{policy_id}", tag = "policies",
    params(("policy_id" = String, Path, description = "policy id")),
    responses((status = 204), (status = 404, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn unload_policy(
    State(state): State<AppState>,
    Path(policy_id): Path<String>,
) -> ApiResult<StatusCode> {
    state
        .peers
        .policy
        .clone()
        .unload_policy(pb::UnloadPolicyRequest { policy_id })
        .await?;
    Ok(StatusCode::NO_CONTENT)
}
