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

/// A task of the registry with its spaces under the default scenario.
#[derive(Debug, Serialize, ToSchema)]
pub struct Task {
    /// Name.
    pub name: String,
    /// What it is, in one line.
    pub summary: String,
    /// Model fidelities, the default first.
    pub fidelities: Vec<String>,
    /// Spaces under the default scenario.
    pub spec: Option<EnvSpec>,
    /// Baseline controllers.
    pub controllers: Vec<String>,
    /// Named scenarios.
    pub scenarios: Vec<String>,
    /// The metrics its evaluations report, the main one first.
    pub metrics: Vec<Metric>,
    /// Its paper's result tables by title (`GET /evaluations?task=` fills them).
    pub tables: Vec<String>,
}

/// A metric a task reports.
#[derive(Debug, Serialize, ToSchema)]
pub struct Metric {
    /// Its key in evaluations and run metrics (`eval/<name>`).
    pub name: String,
    /// Its name for people.
    pub display: String,
    /// Its unit (`1` for rates).
    pub unit: String,
    /// What it measures.
    pub description: String,
    /// More is better; a config's `eval.best_by` may pick by it.
    pub selectable: bool,
    /// `mean` over episodes or `pooled` (a count summed over episodes over another).
    pub aggregate: String,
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

/// The tasks of the registry: their spaces, controllers, named scenarios and metrics.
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
                tables: actuate_tasks::TaskKind::from_name(&t.name)
                    .map(|k| k.tables().iter().map(|t| t.title.to_string()).collect())
                    .unwrap_or_default(),
                name: t.name,
                summary: t.summary,
                fidelities: t.fidelities,
                spec: t.spec.map(EnvSpec::from),
                controllers: t.controllers,
                scenarios: t.scenarios,
                metrics: t
                    .metrics
                    .into_iter()
                    .map(|m| Metric {
                        name: m.name,
                        display: m.display,
                        unit: m.unit,
                        description: m.description,
                        selectable: m.selectable,
                        aggregate: m.aggregate,
                    })
                    .collect(),
            })
            .collect(),
    }))
}
