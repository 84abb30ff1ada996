//! `/runs`: the runs, a page at a time from `GET /api/v1/runs` (keyset pages: each as fast
//! as the first with thousands of runs), filtered by task, status, algorithm and group, with
//! live status and progress while any shown run is active.

use askama::Template;
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

use crate::api::{Api, query};
use crate::{Layout, format, render};

/// The page's state, all in its URL.
#[derive(Debug, Default, Deserialize)]
pub(crate) struct RunsQuery {
    #[serde(default)]
    task: String,
    #[serde(default)]
    status: String,
    #[serde(default)]
    algorithm: String,
    #[serde(default)]
    group: String,
    /// Part of a name or group, or a run id.
    #[serde(default)]
    text: String,
    /// `newest` (the default), `oldest`, `name` or `best`.
    #[serde(default)]
    order: String,
    #[serde(default)]
    page_token: String,
    #[serde(default)]
    page_size: String,
}

/// A run as `GET /api/v1/runs` gives it (the fields the pages use).
#[derive(Debug, Clone, Deserialize)]
pub(crate) struct ApiRun {
    pub run_id: i64,
    pub name: String,
    pub task: String,
    pub algorithm: String,
    pub seed: u64,
    pub group: String,
    pub status: String,
    pub total_steps: u64,
    pub step: u64,
    pub created_ms: i64,
    pub started_ms: Option<i64>,
    pub finished_ms: Option<i64>,
    pub error: Option<String>,
    pub best_checkpoint_id: Option<i64>,
    #[serde(default)]
    pub spec: Option<serde_json::Value>,
    /// The best checkpoint's first evaluation.
    #[serde(default)]
    pub best_metrics: Vec<crate::run::Summary>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RunPage {
    pub runs: Vec<ApiRun>,
    pub next_page_token: Option<String>,
    pub total: u64,
}

#[derive(Debug, Deserialize)]
pub(crate) struct Tasks {
    pub tasks: Vec<Task>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct Task {
    pub name: String,
    #[serde(default)]
    pub metrics: Vec<TaskMetric>,
    /// Its paper's tables, by title.
    #[serde(default)]
    pub tables: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
pub(crate) struct TaskMetric {
    pub name: String,
    pub display: String,
    #[serde(default)]
    pub unit: String,
    /// More is better (a run's best checkpoint may be chosen by it).
    #[serde(default)]
    pub selectable: bool,
}

/// The run statuses, as the API names them.
pub(crate) const STATUSES: [&str; 5] = ["queued", "running", "succeeded", "failed", "cancelled"];

/// Whether a run in `status` may still change.
pub(crate) fn active(status: &str) -> bool {
    matches!(status, "queued" | "running")
}

/// A run as a row shows it.
pub(crate) struct Row {
    pub id: i64,
    pub name: String,
    pub task: String,
    pub algorithm: String,
    pub group: String,
    pub seed: u64,
    pub status: String,
    pub step: u64,
    pub total: u64,
    pub progress: String,
    pub created: String,
    pub created_iso: String,
    pub duration: String,
    pub best_checkpoint: Option<i64>,
    /// The best checkpoint's main metric, `display mean ± ci95`, and that metric's name.
    pub best: String,
    pub best_metric: String,
    pub error: String,
}

/// The metric a runs list shows of a run's best checkpoint: the first of the task's
/// metrics (its main one) that the evaluation has, else the mean return.
fn best_of(r: &ApiRun, metrics: &[TaskMetric]) -> Option<(String, String)> {
    let found = metrics
        .iter()
        .find_map(|m| {
            let s = r.best_metrics.iter().find(|s| s.name == m.name)?;
            Some((m.display.clone(), s))
        })
        .or_else(|| {
            let s = r.best_metrics.iter().find(|s| s.name == "mean_return")?;
            Some(("return".to_string(), s))
        })?;
    let (name, s) = found;
    Some((
        format!("{} ± {}", format::value(s.mean), format::value(s.ci95)),
        name,
    ))
}

impl Row {
    pub fn new(r: &ApiRun, now_ms: i64) -> Self {
        let duration = match (r.started_ms, r.finished_ms) {
            (Some(s), Some(f)) => format::duration(f - s),
            (Some(s), None) => format::duration(now_ms - s),
            _ => String::new(),
        };
        Self {
            id: r.run_id,
            name: r.name.clone(),
            task: r.task.clone(),
            algorithm: r.algorithm.clone(),
            group: r.group.clone(),
            seed: r.seed,
            status: r.status.clone(),
            step: r.step.min(r.total_steps),
            total: r.total_steps,
            progress: format!(
                "{} / {}",
                format::count(r.step),
                format::count(r.total_steps)
            ),
            created: format::date(r.created_ms),
            created_iso: format::iso(r.created_ms),
            duration,
            best_checkpoint: r.best_checkpoint_id,
            best: String::new(),
            best_metric: String::new(),
            error: r.error.clone().unwrap_or_default(),
        }
    }
}

/// One choice of a `<select>`.
pub(crate) struct Choice {
    pub value: String,
    pub selected: bool,
}

/// The choices `values`, the one equal to `current` selected.
pub(crate) fn choices<S: AsRef<str>>(values: &[S], current: &str) -> Vec<Choice> {
    values
        .iter()
        .map(|v| Choice {
            value: v.as_ref().to_string(),
            selected: v.as_ref() == current,
        })
        .collect()
}

#[derive(Template)]
#[template(path = "runs.html")]
struct RunsPage {
    layout: Layout,
    q: RunsQuery,
    tasks: Vec<Choice>,
    statuses: Vec<Choice>,
    algorithms: Vec<Choice>,
    rows: Vec<Row>,
    total: String,
    /// The URL of this page (for the live refresh).
    here: String,
    next: Option<String>,
    first: Option<String>,
    live: bool,
    /// Any filter is set.
    filtered: bool,
    /// The orders (value, label, chosen), for the form.
    orders: Vec<(&'static str, &'static str, bool)>,
    /// What the caption says of the order chosen.
    order_caption: &'static str,
    /// This page's filters in the orders the column headings sort by (run: newest, name,
    /// best), each with its `aria-sort` when it is the one chosen.
    sorts: [(String, &'static str); 3],
}

/// The orders of `GET /api/v1/runs` (value, how the form says it, how the caption does).
const ORDERS: [(&str, &str, &str); 4] = [
    ("newest", "newest first", "Newest first"),
    ("oldest", "oldest first", "Oldest first"),
    ("name", "name, A to Z", "By name, A to Z"),
    (
        "best",
        "best first",
        "Best first (runs without an evaluated best checkpoint last)",
    ),
];

pub(crate) fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

pub(crate) async fn page(State(api): State<Api>, Query(q): Query<RunsQuery>) -> Response {
    let filters = [
        ("task", q.task.as_str()),
        ("status", q.status.as_str()),
        ("algorithm", q.algorithm.as_str()),
        ("group", q.group.as_str()),
        ("text", q.text.as_str()),
        ("order", q.order.as_str()),
    ];
    let mut api_query = filters.to_vec();
    api_query.extend([
        ("page_size", q.page_size.as_str()),
        ("page_token", q.page_token.as_str()),
    ]);
    let (runs, tasks) = tokio::join!(
        api.get::<RunPage>(&format!("/runs{}", query(&api_query))),
        api.get::<Tasks>("/tasks"),
    );
    let runs = match runs {
        Ok(r) => r,
        Err(e) => return e.into_response(),
    };
    let tasks = tasks.map(|t| t.tasks).unwrap_or_default();
    let now = now_ms();
    let rows: Vec<Row> = runs
        .runs
        .iter()
        .map(|r| {
            let mut row = Row::new(r, now);
            let metrics = tasks
                .iter()
                .find(|t| t.name == r.task)
                .map(|t| &t.metrics[..]);
            if let Some((best, metric)) = best_of(r, metrics.unwrap_or_default()) {
                row.best = best;
                row.best_metric = metric;
            }
            row
        })
        .collect();
    let tasks: Vec<String> = tasks.into_iter().map(|t| t.name).collect();
    let mut kept = filters.to_vec();
    kept.push(("page_size", q.page_size.as_str()));
    let next = runs.next_page_token.map(|t| {
        let mut pairs = kept.clone();
        pairs.push(("page_token", t.as_str()));
        format!("/runs{}", query(&pairs))
    });
    let first = (!q.page_token.is_empty()).then(|| format!("/runs{}", query(&kept)));
    let chosen = if q.order.is_empty() {
        "newest"
    } else {
        q.order.as_str()
    };
    let mut here = kept.clone();
    here.push(("page_token", q.page_token.as_str()));
    render(RunsPage {
        layout: Layout::new("Runs", "runs"),
        live: rows.iter().any(|r| active(&r.status)),
        here: format!("/runs{}", query(&here)),
        total: format::count(runs.total),
        tasks: choices(&tasks, &q.task),
        statuses: choices(&STATUSES, &q.status),
        filtered: filters[..5].iter().any(|(_, v)| !v.is_empty()),
        orders: ORDERS
            .iter()
            .map(|(value, label, _)| (*value, *label, *value == chosen))
            .collect(),
        order_caption: ORDERS
            .iter()
            .find(|(value, ..)| *value == chosen)
            .map_or("", |o| o.2),
        sorts: [
            ("newest", "descending"),
            ("name", "ascending"),
            ("best", "descending"),
        ]
        .map(|(order, direction)| {
            let mut pairs = filters[..5].to_vec();
            pairs.push(("order", order));
            pairs.push(("page_size", q.page_size.as_str()));
            let sort = if order == chosen { direction } else { "" };
            (format!("/runs{}", query(&pairs)), sort)
        }),
        algorithms: choices(&["ppo", "sac"], &q.algorithm),
        q,
        rows,
        next,
        first,
    })
}
