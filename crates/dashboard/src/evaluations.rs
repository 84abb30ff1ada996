//! `/evaluations`: the seed papers' tables of a task from the recorded evaluations
//! (`GET /api/v1/evaluations?task=`): a row per policy, its best evaluation on each column's
//! scenario linked to the run and checkpoint it came from, and a row per baseline controller,
//! evaluated on demand on the same episodes (`POST /api/v1/baselines`, from the page).
//! Rates carry Wilson's interval over the evaluation's episodes, other means their t interval
//! as recorded; the task is in the URL.

use askama::Template;
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

use crate::api::{Api, query};
use crate::run::Summary;
use crate::runs::{Choice, TaskMetric, Tasks, choices};
use crate::{Layout, format, render};

#[derive(Debug, Default, Deserialize)]
pub(crate) struct EvaluationsQuery {
    #[serde(default)]
    task: String,
}

#[derive(Debug, Deserialize)]
struct PaperTables {
    tables: Vec<PaperTable>,
}

#[derive(Debug, Deserialize)]
struct PaperTable {
    id: String,
    title: String,
    source: String,
    metrics: Vec<String>,
    columns: Vec<PaperColumn>,
    rows: Vec<PaperRow>,
    #[serde(default)]
    reported: Vec<ReportedRow>,
}

#[derive(Debug, Deserialize)]
struct ReportedRow {
    label: String,
    metric: String,
    values: Vec<Option<f64>>,
}

#[derive(Debug, Deserialize)]
struct PaperColumn {
    label: String,
    scenario: String,
    episodes: u32,
    seed: u64,
}

#[derive(Debug, Deserialize)]
struct PaperRow {
    label: String,
    controller: Option<String>,
    cells: Vec<Option<PaperCell>>,
}

#[derive(Debug, Deserialize)]
struct PaperCell {
    run_id: Option<i64>,
    checkpoint_id: Option<i64>,
    episodes: u32,
    seed: u64,
    metrics: Vec<Summary>,
    runs: u32,
}

/// A table as drawn.
struct TableView {
    id: String,
    title: String,
    source: String,
    /// Metric headings (name and unit), repeated under every column.
    metrics: Vec<(String, String)>,
    columns: Vec<PaperColumn>,
    rows: Vec<RowView>,
    /// The paper's own numbers: a method, then per column a value per metric ("" where the
    /// paper gives none).
    reported: Vec<(String, Vec<Vec<String>>)>,
    /// No policy has an evaluation on any column's scenario.
    empty: bool,
}

struct RowView {
    label: String,
    controller: Option<String>,
    /// A policy's checkpoint to evaluate where its cells are empty: the one of its best cell.
    checkpoint: Option<i64>,
    /// One per column: a value per metric, or nothing evaluated there.
    cells: Vec<Option<CellView>>,
}

struct CellView {
    values: Vec<String>,
    /// Where it came from (a policy's): `/runs/{run}` and its checkpoint.
    run_id: Option<i64>,
    checkpoint_id: Option<i64>,
    /// Episodes and seed, and for a policy how many runs were evaluated there.
    note: String,
}

#[derive(Template)]
#[template(path = "evaluations.html")]
struct EvaluationsPage {
    layout: Layout,
    tasks: Vec<Choice>,
    task: String,
    tables: Vec<TableView>,
    /// Why the tables could not be read (empty when they were).
    error: String,
}

/// A value with its interval: Wilson's over the episodes for a rate (unit `1`), else the
/// recorded 95 % half-width.
fn interval(m: &Summary, unit: &str) -> String {
    format::estimate(m.mean, m.ci95, m.n.into(), unit == "1")
}

fn view(table: PaperTable, defs: &[TaskMetric]) -> TableView {
    let unit = |name: &str| {
        defs.iter()
            .find(|d| d.name == name)
            .map_or_else(String::new, |d| d.unit.clone())
    };
    let metrics: Vec<(String, String)> = table
        .metrics
        .iter()
        .map(|name| {
            let display = defs
                .iter()
                .find(|d| &d.name == name)
                .map_or_else(|| name.clone(), |d| d.display.clone());
            (display, unit(name))
        })
        .collect();
    let empty = !table
        .rows
        .iter()
        .any(|r| r.controller.is_none() && r.cells.iter().any(Option::is_some));
    let rows = table
        .rows
        .into_iter()
        .map(|row| RowView {
            checkpoint: best_checkpoint(&row, table.metrics.first()),
            cells: row
                .cells
                .into_iter()
                .map(|c| {
                    let c = c?;
                    let values = table
                        .metrics
                        .iter()
                        .map(|name| {
                            c.metrics
                                .iter()
                                .find(|m| &m.name == name)
                                .map_or_else(|| "–".into(), |m| interval(m, &unit(name)))
                        })
                        .collect();
                    let runs = match (row.controller.is_none(), c.runs) {
                        (true, n) if n > 1 => format!(", best of {n} runs"),
                        _ => String::new(),
                    };
                    Some(CellView {
                        values,
                        run_id: c.run_id,
                        checkpoint_id: c.checkpoint_id,
                        note: format!("{} episodes from seed {}{runs}", c.episodes, c.seed),
                    })
                })
                .collect(),
            label: row.label,
            controller: row.controller,
        })
        .collect();
    // The paper's rows, a method each, in the order it lists them.
    let mut reported: Vec<(String, Vec<Vec<String>>)> = Vec::new();
    for r in &table.reported {
        let Some(m) = table.metrics.iter().position(|name| name == &r.metric) else {
            continue;
        };
        let at = match reported.iter().position(|(label, _)| label == &r.label) {
            Some(at) => at,
            None => {
                let empty = vec![vec![String::new(); table.metrics.len()]; table.columns.len()];
                reported.push((r.label.clone(), empty));
                reported.len() - 1
            }
        };
        for (col, value) in r.values.iter().enumerate().take(table.columns.len()) {
            if let Some(v) = value {
                reported[at].1[col][m] = if unit(&r.metric) == "1" {
                    format!("{v:.3}")
                } else {
                    format::value(*v)
                };
            }
        }
    }
    TableView {
        reported,
        id: table.id,
        title: table.title,
        source: table.source,
        metrics,
        columns: table.columns,
        rows,
        empty,
    }
}

/// The checkpoint of `row`'s cell with the highest `main` metric (none for a baseline).
fn best_checkpoint(row: &PaperRow, main: Option<&String>) -> Option<i64> {
    if row.controller.is_some() {
        return None;
    }
    let score = |c: &PaperCell| {
        c.metrics
            .iter()
            .find(|m| Some(&m.name) == main)
            .map_or(f64::NEG_INFINITY, |m| m.mean)
    };
    row.cells
        .iter()
        .flatten()
        .filter(|c| c.checkpoint_id.is_some())
        .max_by(|a, b| score(a).total_cmp(&score(b)))
        .and_then(|c| c.checkpoint_id)
}

pub(crate) async fn page(State(api): State<Api>, Query(q): Query<EvaluationsQuery>) -> Response {
    let tasks = match api.get::<Tasks>("/tasks").await {
        Ok(t) => t.tasks,
        Err(e) => return e.into_response(),
    };
    // The tasks with a paper's tables, in the registry's order; the first is the default.
    let names: Vec<&str> = tasks
        .iter()
        .filter(|t| !t.tables.is_empty())
        .map(|t| t.name.as_str())
        .collect();
    let task = match (q.task.is_empty(), names.first()) {
        (true, Some(first)) => first.to_string(),
        _ => q.task.clone(),
    };
    let defs = tasks
        .iter()
        .find(|t| t.name == task)
        .map(|t| t.metrics.as_slice())
        .unwrap_or_default();
    let (tables, error, status) = match api
        .get::<PaperTables>(&format!("/evaluations{}", query(&[("task", &task)])))
        .await
    {
        Ok(t) => (
            t.tables.into_iter().map(|t| view(t, defs)).collect(),
            String::new(),
            None,
        ),
        // The form stays, with the API's refusal and its status.
        Err(e) => (Vec::new(), e.message, Some(e.status)),
    };
    let mut response = render(EvaluationsPage {
        layout: Layout::new(format!("Evaluations · {task}"), "evaluations"),
        tasks: choices(&names, &task),
        task,
        tables,
        error,
    });
    if let Some(status) = status {
        *response.status_mut() = status;
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(name: &str, mean: f64, ci95: f64, n: u32) -> Summary {
        Summary {
            name: name.into(),
            mean,
            ci95,
            n,
        }
    }

    #[test]
    fn rates_carry_wilsons_interval_and_other_means_their_recorded_one() {
        // 8 of 10: [0.4902, 0.9433] (actuate_tasks::stats::wilson).
        assert_eq!(
            interval(&summary("pass_rate", 0.8, 0.3, 10), "1"),
            "0.800 [0.490, 0.943]"
        );
        assert_eq!(
            interval(&summary("pph", 5234.0, 120.0, 10), "parcels/h"),
            "5,234 ± 120.0"
        );
    }

    #[test]
    fn a_table_shows_each_metric_per_column_and_says_when_no_policy_is_in_it() {
        let defs = vec![TaskMetric {
            name: "success_rate".into(),
            display: "Success rate".into(),
            unit: "1".into(),
            selectable: true,
        }];
        let column = |label: &str| PaperColumn {
            label: label.into(),
            scenario: "box2d".into(),
            episodes: 20,
            seed: 0,
        };
        let cell = |runs| PaperCell {
            run_id: Some(3),
            checkpoint_id: Some(9),
            episodes: 20,
            seed: 0,
            metrics: vec![summary("success_rate", 1.0, 0.0, 20)],
            runs,
        };
        let table = |rows| PaperTable {
            id: "t".into(),
            title: "T".into(),
            source: "s".into(),
            metrics: vec!["success_rate".into(), "steps_to_goal".into()],
            columns: vec![column("Box2D 𝒯"), column("Box2D 𝒢")],
            rows,
            reported: vec![ReportedRow {
                label: "MSVF".into(),
                metric: "success_rate".into(),
                values: vec![Some(1.0), Some(0.97)],
            }],
        };
        let baseline = PaperRow {
            label: "scripted".into(),
            controller: Some("scripted".into()),
            cells: vec![Some(cell(0)), None],
        };
        let v = view(table(vec![baseline]), &defs);
        assert!(v.empty, "a baseline alone is no policy");
        assert_eq!(v.rows[0].checkpoint, None, "a baseline has no checkpoint");
        assert_eq!(v.metrics[0], ("Success rate".into(), "1".into()));
        assert_eq!(
            v.metrics[1].0, "steps_to_goal",
            "unknown metrics keep their key"
        );
        let policy = PaperRow {
            label: "MSVF-PPO".into(),
            controller: None,
            cells: vec![None, Some(cell(3))],
        };
        let v = view(table(vec![policy]), &defs);
        assert!(!v.empty);
        let c = v.rows[0].cells[1].as_ref().unwrap();
        // 20 of 20 is not [1, 1]: Wilson's lower bound is 0.8389.
        assert_eq!(c.values, ["1.000 [0.839, 1.000]", "–"]);
        assert_eq!(c.note, "20 episodes from seed 0, best of 3 runs");
        assert_eq!((c.run_id, c.checkpoint_id), (Some(3), Some(9)));
        assert!(v.rows[0].cells[0].is_none());
        assert_eq!(
            v.reported,
            [(
                "MSVF".to_string(),
                vec![
                    vec!["1.000".to_string(), String::new()],
                    vec!["0.970".into(), String::new()]
                ]
            )]
        );
        assert_eq!(
            v.rows[0].checkpoint,
            Some(9),
            "the empty cell offers the best checkpoint"
        );
    }
}
