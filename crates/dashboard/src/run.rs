//! `/runs/{run_id}`: one run — its state, spec and config, checkpoints (the best marked),
//! evaluations, and its curves: one chart per group of series (returns, the task's metrics
//! from the registry, losses, entropy and α, throughput), each with a data table.
//!
//! The script draws the charts from `GET /api/v1/runs/{id}/metrics` (min/max envelopes
//! downsampled on the server, asked again on zoom) and follows the run over its SSE stream;
//! the tables are rendered here from the same call at a coarser resolution, so the page
//! reads the same without the script.

use askama::Template;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use crate::api::Api;
use crate::runs::{ApiRun, Row, TaskMetric, Tasks, active, now_ms};
use crate::{Layout, format, render};

/// Points per series in the page's data tables (the charts ask for their own width).
pub const TABLE_POINTS: u32 = 100;

#[derive(Debug, Deserialize)]
struct MetricKeys {
    keys: Vec<String>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct Metrics {
    pub series: Vec<Series>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct Series {
    pub key: String,
    pub steps: Vec<u64>,
    pub values: Vec<f64>,
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct Checkpoints {
    checkpoints: Vec<ApiCheckpoint>,
}

#[derive(Debug, Deserialize)]
struct ApiCheckpoint {
    checkpoint_id: i64,
    step: u64,
    bytes: u64,
    created_ms: i64,
    best: bool,
}

#[derive(Debug, Deserialize)]
pub(crate) struct Evaluations {
    pub evaluations: Vec<ApiEvaluation>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct ApiEvaluation {
    pub evaluation_id: i64,
    pub checkpoint_id: i64,
    pub scenario: String,
    pub episodes: u32,
    pub seed: u64,
    pub main_metric: Option<Summary>,
    pub metrics: Vec<Summary>,
    pub created_ms: i64,
}

#[derive(Debug, Clone, Deserialize)]
pub(crate) struct Summary {
    pub name: String,
    pub mean: f64,
    pub ci95: f64,
    pub n: u32,
}

/// Series drawn together: one chart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChartGroup {
    /// Its element id's suffix (`chart-{id}`).
    pub id: String,
    pub title: String,
    pub unit: String,
    pub keys: Vec<String>,
    /// A legend label per key.
    pub labels: Vec<String>,
}

/// Groups a run's metric keys into charts, in reading order: returns (training and
/// evaluation together), then the task's episode metrics in the registry's order and
/// with its names and units, losses, entropy and α, throughput, then any other key alone.
pub fn chart_groups(keys: &[String], metrics: &[TaskMetric]) -> Vec<ChartGroup> {
    let mut left: Vec<&str> = keys.iter().map(String::as_str).collect();
    let mut groups = Vec::new();
    let mut take = |want: &dyn Fn(&str) -> bool| -> Vec<String> {
        let (taken, kept): (Vec<&str>, Vec<&str>) = left.iter().partition(|k| want(k));
        left = kept;
        taken.into_iter().map(str::to_string).collect()
    };
    let mut push = |id: &str, title: &str, unit: &str, keys: Vec<String>, labels: Vec<String>| {
        if !keys.is_empty() {
            groups.push(ChartGroup {
                id: id.into(),
                title: title.into(),
                unit: unit.into(),
                keys,
                labels,
            });
        }
    };
    let returns = take(&|k| k == "mean_return" || k == "eval/mean_return");
    let labels = returns
        .iter()
        .map(|k| {
            if k == "mean_return" {
                "training"
            } else {
                "evaluation"
            }
            .to_string()
        })
        .collect();
    push("return", "Return", "", returns, labels);
    for m in metrics {
        let key = format!("eval/{}", m.name);
        let found = take(&|k| k == key);
        let id = format!("eval-{}", slug(&m.name));
        push(
            &id,
            &m.display,
            &m.unit,
            found,
            vec![format!("evaluation: {}", m.display)],
        );
    }
    let losses = take(&|k| k.starts_with("train/") && k.contains("loss"));
    let labels = losses.iter().map(|k| label(k)).collect();
    push("losses", "Losses", "", losses, labels);
    let exploration =
        take(&|k| k.starts_with("train/") && (k.contains("entropy") || k.contains("alpha")));
    let labels = exploration.iter().map(|k| label(k)).collect();
    push("exploration", "Entropy and α", "", exploration, labels);
    let speed = take(&|k| k == "steps_per_s");
    push(
        "speed",
        "Throughput",
        "steps/s",
        speed,
        vec!["env steps/s".into()],
    );
    for key in take(&|_| true) {
        let id = slug(&key);
        push(&id, &key, "", vec![key.clone()], vec![label(&key)]);
    }
    groups
}

/// `train/policy_loss` → `policy_loss`.
fn label(key: &str) -> String {
    key.rsplit('/').next().unwrap_or(key).to_string()
}

/// An id-safe form of `key`: `[a-z0-9-]`.
fn slug(key: &str) -> String {
    key.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}

/// A chart as the page renders it: its group, and its series as tables.
struct Chart {
    group: ChartGroup,
    tables: Vec<Table>,
}

struct Table {
    label: String,
    rows: Vec<[String; 4]>,
}

struct CheckpointRow {
    id: i64,
    step: String,
    size: String,
    created: String,
    best: bool,
}

struct EvaluationRow {
    id: i64,
    checkpoint_id: i64,
    scenario: String,
    episodes: u32,
    seed: u64,
    main: String,
    others: String,
    created: String,
}

/// The replay page for a run's checkpoints: its task, the scenario its config names (a file
/// of the server's catalog, by its stem; an inline scenario is left to the default) and its
/// `scenario.KEY=VALUE` overrides.
fn replay_link(task: &str, config_toml: &str, overrides: &[String]) -> String {
    let config: Option<toml::Table> = config_toml.parse().ok();
    let scenario = config
        .as_ref()
        .and_then(|c| c.get("env")?.get("scenario")?.as_str().map(str::to_string))
        .and_then(|s| {
            let stem = std::path::Path::new(&s).file_stem()?.to_str()?.to_string();
            Some(stem)
        })
        .unwrap_or_default();
    let scenario_overrides: Vec<&str> = overrides
        .iter()
        .filter_map(|o| o.strip_prefix("scenario."))
        .collect();
    format!(
        "/replay{}",
        crate::api::query(&[
            ("task", task),
            ("scenario", &scenario),
            ("overrides", &scenario_overrides.join(",")),
            ("driver", "checkpoint"),
        ])
    )
}

/// `mean ± half-width (n)`.
fn estimate(s: &Summary) -> String {
    format!(
        "{} ± {} (n = {})",
        format::value(s.mean),
        format::value(s.ci95),
        s.n
    )
}

#[derive(Template)]
#[template(path = "run.html")]
struct RunPage {
    layout: Layout,
    run: Row,
    live: bool,
    started: String,
    finished: String,
    config_toml: String,
    overrides: Vec<String>,
    /// `/replay?…` with the run's task, scenario and scenario overrides (a checkpoint's id
    /// is added per row).
    replay: String,
    charts: Vec<Chart>,
    groups_json: String,
    checkpoints: Vec<CheckpointRow>,
    evaluations: Vec<EvaluationRow>,
    notices: Vec<String>,
}

pub(crate) async fn page(State(api): State<Api>, Path(run_id): Path<String>) -> Response {
    let run = match api.get::<ApiRun>(&format!("/runs/{run_id}")).await {
        Ok(r) => r,
        Err(e) => return e.into_response(),
    };
    let id = run.run_id;
    let (keys, tasks, checkpoints, evaluations) = tokio::join!(
        api.get::<MetricKeys>(&format!("/runs/{id}/metric-keys")),
        api.get::<Tasks>("/tasks"),
        api.get::<Checkpoints>(&format!("/runs/{id}/checkpoints?page_size=1000")),
        api.get::<Evaluations>(&format!("/runs/{id}/evaluations")),
    );
    let mut notices = Vec::new();
    let mut ok = |what: &str, failure: crate::ApiFailure| {
        notices.push(format!("The {what} could not be read: {}", failure.message));
    };
    let keys = keys.map(|k| k.keys).unwrap_or_else(|e| {
        ok("metric keys", e);
        Vec::new()
    });
    let metrics = tasks
        .ok()
        .and_then(|t| t.tasks.into_iter().find(|t| t.name == run.task))
        .map(|t| t.metrics)
        .unwrap_or_default();
    let groups = chart_groups(&keys, &metrics);
    let series = if keys.is_empty() {
        Vec::new()
    } else {
        let points = TABLE_POINTS.to_string();
        let joined = keys.join(",");
        let q = crate::api::query(&[("keys", &joined), ("max_points", &points)]);
        let path = format!("/runs/{id}/metrics{q}");
        api.get::<Metrics>(&path)
            .await
            .map(|m| m.series)
            .unwrap_or_else(|e| {
                ok("metrics", e);
                Vec::new()
            })
    };
    let charts = groups
        .iter()
        .map(|g| Chart {
            group: g.clone(),
            tables: g
                .keys
                .iter()
                .zip(&g.labels)
                .filter_map(|(key, label)| {
                    let s = series.iter().find(|s| &s.key == key)?;
                    let rows = (0..s.steps.len())
                        .map(|i| {
                            [
                                format::count(s.steps[i]),
                                format::value(s.values[i]),
                                format::value(s.min[i]),
                                format::value(s.max[i]),
                            ]
                        })
                        .collect();
                    Some(Table {
                        label: label.clone(),
                        rows,
                    })
                })
                .collect(),
        })
        .collect();
    let checkpoints = checkpoints
        .map(|c| c.checkpoints)
        .unwrap_or_else(|e| {
            ok("checkpoints", e);
            Vec::new()
        })
        .into_iter()
        .map(|c| CheckpointRow {
            id: c.checkpoint_id,
            step: format::count(c.step),
            size: format::bytes(c.bytes),
            created: format::date(c.created_ms),
            best: c.best,
        })
        .collect();
    let evaluations = evaluations
        .map(|e| e.evaluations)
        .unwrap_or_else(|e| {
            ok("evaluations", e);
            Vec::new()
        })
        .into_iter()
        .map(|e| {
            let main = e.main_metric.as_ref().map(estimate).unwrap_or_default();
            let main_name = e.main_metric.as_ref().map(|m| m.name.as_str());
            let others = e
                .metrics
                .iter()
                .filter(|m| Some(m.name.as_str()) != main_name)
                .map(|m| format!("{} {}", m.name, estimate(m)))
                .collect::<Vec<_>>()
                .join("; ");
            let main = match main_name {
                Some(name) => format!("{name} {main}"),
                None => main,
            };
            EvaluationRow {
                id: e.evaluation_id,
                checkpoint_id: e.checkpoint_id,
                scenario: if e.scenario.is_empty() {
                    "as trained".into()
                } else {
                    e.scenario
                },
                episodes: e.episodes,
                seed: e.seed,
                main,
                others,
                created: format::date(e.created_ms),
            }
        })
        .collect();
    let spec = run.spec.clone().unwrap_or_default();
    let config_toml = spec["config_toml"].as_str().unwrap_or_default().to_string();
    let overrides: Vec<String> = spec["overrides"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    // In a <script type="application/json">: `</` may not appear in it.
    let groups_json = serde_json::to_string(&groups)
        .unwrap_or_else(|_| "[]".into())
        .replace("</", "<\\/");
    let replay = replay_link(&run.task, &config_toml, &overrides);
    let row = Row::new(&run, now_ms());
    render(RunPage {
        replay,
        layout: Layout::new(format!("Run {id}: {}", run.name), "runs"),
        live: active(&run.status),
        started: run.started_ms.map(format::date).unwrap_or_default(),
        finished: run.finished_ms.map(format::date).unwrap_or_default(),
        run: row,
        config_toml,
        overrides,
        charts,
        groups_json,
        checkpoints,
        evaluations,
        notices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_replay_link_names_the_runs_scenario_file_and_its_overrides() {
        let config = "algorithm = \"ppo\"\n[env]\ntask = \"insertion\"\nscenario = \"configs/insertion-3d.toml\"\n";
        let overrides = [
            "ppo.learning_rate=1e-4".to_string(),
            "scenario.region=G".to_string(),
        ];
        assert_eq!(
            replay_link("insertion", config, &overrides),
            "/replay?task=insertion&scenario=insertion-3d&overrides=region%3DG&driver=checkpoint"
        );
        assert_eq!(
            replay_link("sorting", "not toml [", &[]),
            "/replay?task=sorting&driver=checkpoint"
        );
    }

    fn keys(k: &[&str]) -> Vec<String> {
        k.iter().map(|s| s.to_string()).collect()
    }

    /// Returns come first and together, the task's metrics take the registry's names and
    /// units, losses share a chart, and nothing recorded is left undrawn.
    #[test]
    fn every_key_is_drawn_once_in_reading_order() {
        let recorded = keys(&[
            "episodes",
            "eval/mean_return",
            "eval/pass_rate",
            "mean_return",
            "steps_per_s",
            "train/alpha",
            "train/critic_loss",
            "train/actor_loss",
            "updates",
        ]);
        let metrics = [
            TaskMetric {
                name: "pass_rate".into(),
                display: "Pass rate".into(),
                unit: "1".into(),
                selectable: true,
            },
            TaskMetric {
                name: "pph".into(),
                display: "Parcels per hour".into(),
                unit: "1/h".into(),
                selectable: true,
            },
        ];
        let groups = chart_groups(&recorded, &metrics);
        let ids: Vec<&str> = groups.iter().map(|g| g.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "return",
                "eval-pass-rate",
                "losses",
                "exploration",
                "speed",
                "episodes",
                "updates"
            ]
        );
        assert_eq!(groups[0].keys, keys(&["eval/mean_return", "mean_return"]));
        assert_eq!(groups[0].labels, ["evaluation", "training"]);
        assert_eq!(
            (groups[1].title.as_str(), groups[1].unit.as_str()),
            ("Pass rate", "1")
        );
        assert_eq!(groups[2].labels, ["critic_loss", "actor_loss"]);
        let drawn: usize = groups.iter().map(|g| g.keys.len()).sum();
        assert_eq!(drawn, recorded.len());
        assert!(chart_groups(&[], &metrics).is_empty());
    }
}
