//! `/configs`: the training configs of the server's configs directory, ready to submit.

use axum::Json;
use axum::extract::State;
use serde::Serialize;
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::training::v1 as pb;

use crate::AppState;
use crate::error::ApiResult;

/// A training config of the server.
#[derive(Debug, Serialize, ToSchema)]
pub struct TrainingConfig {
    /// The file's stem (`sorting-ppo` for `configs/sorting-ppo.toml`).
    pub name: String,
    /// Task.
    pub task: String,
    /// `ppo` or `sac`.
    pub algorithm: String,
    /// Its seed.
    pub seed: u64,
    /// Its step budget.
    pub total_steps: u64,
    /// The file's TOML with its `extends` chain resolved: what `POST /runs` takes as
    /// `config_toml`.
    pub config_toml: String,
}

/// The configs, by name.
#[derive(Debug, Serialize, ToSchema)]
pub struct TrainingConfigs {
    /// By name.
    pub configs: Vec<TrainingConfig>,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(list_configs))
}

/// The training configs of the server's configs directory (the `.toml` files that are
/// training configs; the others are scenarios), by name.
#[utoipa::path(get, path = "/configs", tag = "runs",
    responses((status = 200, body = TrainingConfigs)))]
async fn list_configs(State(state): State<AppState>) -> ApiResult<Json<TrainingConfigs>> {
    let reply = state
        .peers
        .training
        .clone()
        .list_configs(pb::ListConfigsRequest {})
        .await?
        .into_inner();
    Ok(Json(TrainingConfigs {
        configs: reply
            .configs
            .into_iter()
            .map(|c| TrainingConfig {
                name: c.name,
                task: c.task,
                algorithm: c.algorithm,
                seed: c.seed,
                total_steps: c.total_steps,
                config_toml: c.config_toml,
            })
            .collect(),
    }))
}
