//! `/tasks`: what can be simulated.

use axum::Json;
use axum::extract::State;
use serde::Serialize;
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::sim::v1::ListTasksRequest;

use super::types::EnvSpec;
use crate::AppState;
use crate::error::ApiResult;

/// A task with its spaces under the default scenario.
#[derive(Debug, Serialize, ToSchema)]
pub struct Task {
    /// Name.
    pub name: String,
    /// Spaces under the default scenario.
    pub spec: Option<EnvSpec>,
    /// Baseline controllers.
    pub controllers: Vec<String>,
    /// Named scenarios.
    pub scenarios: Vec<String>,
}

/// The tasks.
#[derive(Debug, Serialize, ToSchema)]
pub struct Tasks {
    /// Every task.
    pub tasks: Vec<Task>,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(list_tasks))
}

/// The tasks, their spaces, controllers and named scenarios.
#[utoipa::path(get, path = "/tasks", tag = "tasks", responses((status = 200, body = Tasks)))]
async fn list_tasks(State(state): State<AppState>) -> ApiResult<Json<Tasks>> {
    let reply = state
        .peers
        .simulation
        .clone()
        .list_tasks(ListTasksRequest {})
        .await?;
    Ok(Json(Tasks {
        tasks: reply
            .into_inner()
            .tasks
            .into_iter()
            .map(|t| Task {
                name: t.name,
                spec: t.spec.map(EnvSpec::from),
                controllers: t.controllers,
                scenarios: t.scenarios,
            })
            .collect(),
    }))
}
