//! `/evaluations`: the seed papers' tables of a task filled from the recorded evaluations,
//! and `/baselines`: a baseline controller evaluated on the episodes a column's policies were.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::training::v1 as pb;

use super::types::MetricSummary;
use crate::AppState;
use crate::error::{ApiResult, ErrorBody};
use crate::extract::{ApiJson, ApiQuery};

/// Which task's tables.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct TablesQuery {
    /// A task of the registry.
    pub task: String,
}

/// A task's tables.
#[derive(Debug, Serialize, ToSchema)]
pub struct PaperTables {
    /// The task.
    pub task: String,
    /// Its paper's tables (none for a task without a paper).
    pub tables: Vec<PaperTable>,
}

/// One table of a seed paper.
#[derive(Debug, Serialize, ToSchema)]
pub struct PaperTable {
    /// Its key.
    pub id: String,
    /// Its title.
    pub title: String,
    /// Where in the seed it is.
    pub source: String,
    /// The metrics of its cells, in order (the first picks a policy's best evaluation).
    pub metrics: Vec<String>,
    /// Its columns, a scenario each.
    pub columns: Vec<PaperColumn>,
    /// The policies (labelled as the papers name them), then the baseline controllers.
    pub rows: Vec<PaperRow>,
    /// The numbers the paper prints in it, to read the rows against.
    pub reported: Vec<ReportedRow>,
}

/// One metric of one method as the paper reports it.
#[derive(Debug, Serialize, ToSchema)]
pub struct ReportedRow {
    /// The method, as the paper names it.
    pub label: String,
    /// The metric (one of the table's).
    pub metric: String,
    /// One per column; null where the paper gives none.
    pub values: Vec<Option<f64>>,
}

/// A column of a table.
#[derive(Debug, Serialize, ToSchema)]
pub struct PaperColumn {
    /// Its heading.
    pub label: String,
    /// The scenario, as `POST /baselines` and `POST /checkpoints/{id}/evaluate` take it.
    pub scenario: String,
    /// The episodes its baselines run (those of its policy cell with the most; else 20).
    pub episodes: u32,
    /// Their first seed.
    pub seed: u64,
}

/// A row: a policy or a baseline controller.
#[derive(Debug, Serialize, ToSchema)]
pub struct PaperRow {
    /// The policy's label (`S3-SAC`) or the controller's name.
    pub label: String,
    /// Set for a baseline: the controller.
    pub controller: Option<String>,
    /// One per column; null where nothing was evaluated (a baseline: not on the column's
    /// episodes).
    pub cells: Vec<Option<PaperCell>>,
}

/// An evaluation in a table.
#[derive(Debug, Serialize, ToSchema)]
pub struct PaperCell {
    /// The evaluation (a policy's), see `/checkpoints/{id}/evaluations`.
    pub evaluation_id: Option<i64>,
    /// The controller evaluation (a baseline's).
    pub baseline_id: Option<i64>,
    /// The run of the checkpoint evaluated.
    pub run_id: Option<i64>,
    /// The checkpoint evaluated.
    pub checkpoint_id: Option<i64>,
    /// Episodes.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// The table's metrics, where reported, in its order.
    pub metrics: Vec<MetricSummary>,
    /// How many of the policy's runs have an evaluation on this scenario (the cell is the
    /// best of them).
    pub runs: u32,
}

/// A baseline controller to evaluate.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BaselineRequest {
    /// The task.
    pub task: String,
    /// One of the task's controllers (`/tasks` lists them).
    #[schema(min_length = 1)]
    pub controller: String,
    /// A scenario name or TOML (a table column's `scenario`); empty: the task's default.
    #[serde(default)]
    pub scenario: String,
    /// Episodes, 1 to 1000.
    #[schema(minimum = 1, maximum = 1000)]
    pub episodes: u32,
    /// First episode seed.
    #[serde(default)]
    pub seed: u64,
}

/// A recorded controller evaluation.
#[derive(Debug, Serialize, ToSchema)]
pub struct Baseline {
    /// Id.
    pub baseline_id: i64,
    /// The task.
    pub task: String,
    /// The controller.
    pub controller: String,
    /// The scenario as asked for.
    pub scenario: String,
    /// Episodes.
    pub episodes: u32,
    /// First episode seed.
    pub seed: u64,
    /// Every metric.
    pub metrics: Vec<MetricSummary>,
    /// Unix ms.
    pub created_ms: i64,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(paper_tables))
        .routes(routes!(evaluate_baseline))
}

/// The task's paper tables from the recorded evaluations: a row per policy (its best
/// evaluation on each column's scenario, with its run and checkpoint) and per baseline.
#[utoipa::path(get, path = "/evaluations", tag = "evaluations", params(TablesQuery),
    responses((status = 200, body = PaperTables), (status = 400, body = ErrorBody)))]
async fn paper_tables(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<TablesQuery>,
) -> ApiResult<Json<PaperTables>> {
    let reply = state
        .peers
        .training
        .clone()
        .get_paper_tables(pb::GetPaperTablesRequest {
            task: q.task.clone(),
        })
        .await?
        .into_inner();
    let registry = actuate_tasks::TaskKind::from_name(&q.task)
        .map(|t| t.tables())
        .unwrap_or_default();
    let tables = reply
        .tables
        .into_iter()
        .map(|t| {
            let reported = registry
                .iter()
                .find(|r| r.id == t.id)
                .map(|r| r.reported)
                .unwrap_or_default();
            table(t, reported)
        })
        .collect();
    Ok(Json(PaperTables {
        task: q.task,
        tables,
    }))
}

fn table(t: pb::PaperTable, reported: &[actuate_tasks::Reported]) -> PaperTable {
    PaperTable {
        reported: reported
            .iter()
            .map(|r| ReportedRow {
                label: r.label.into(),
                metric: r.metric.into(),
                values: r.values.to_vec(),
            })
            .collect(),
        id: t.id,
        title: t.title,
        source: t.source,
        metrics: t.metrics,
        columns: t
            .columns
            .into_iter()
            .map(|c| PaperColumn {
                label: c.label,
                scenario: c.scenario,
                episodes: c.episodes,
                seed: c.seed,
            })
            .collect(),
        rows: t
            .rows
            .into_iter()
            .map(|r| {
                let baseline = !r.controller.is_empty();
                PaperRow {
                    label: r.label,
                    controller: baseline.then_some(r.controller),
                    cells: r
                        .cells
                        .into_iter()
                        .map(|c| (c.evaluation_id != 0).then(|| cell(c, baseline)))
                        .collect(),
                }
            })
            .collect(),
    }
}

fn cell(c: pb::PaperCell, baseline: bool) -> PaperCell {
    let id = Some(c.evaluation_id);
    PaperCell {
        evaluation_id: if baseline { None } else { id },
        baseline_id: if baseline { id } else { None },
        run_id: (c.run_id != 0).then_some(c.run_id),
        checkpoint_id: (c.checkpoint_id != 0).then_some(c.checkpoint_id),
        episodes: c.episodes,
        seed: c.seed,
        metrics: c.metrics.into_iter().map(MetricSummary::from).collect(),
        runs: c.runs,
    }
}

/// Evaluates a baseline controller on a scenario's episodes (the same seeds a checkpoint's
/// evaluation runs) and records it, replacing one of the same controller, scenario,
/// episodes and seed.
#[utoipa::path(post, path = "/baselines", tag = "evaluations", request_body = BaselineRequest,
    responses((status = 201, body = Baseline), (status = 400, body = ErrorBody)),
    security(("bearer" = [])))]
async fn evaluate_baseline(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<BaselineRequest>,
) -> ApiResult<impl IntoResponse> {
    let b = state
        .peers
        .training
        .clone()
        .evaluate_controller(pb::EvaluateControllerRequest {
            task: r.task,
            controller: r.controller,
            scenario: r.scenario,
            episodes: r.episodes,
            seed: r.seed,
        })
        .await?
        .into_inner();
    let baseline = Baseline {
        baseline_id: b.baseline_id,
        task: b.task,
        controller: b.controller,
        scenario: b.scenario,
        episodes: b.episodes,
        seed: b.seed,
        metrics: b.metrics.into_iter().map(MetricSummary::from).collect(),
        created_ms: b.created_ms,
    };
    Ok((StatusCode::CREATED, Json(baseline)))
}
