//! `/compare?runs=…&groups=…`: runs and seed groups side by side. A group is drawn as its
//! mean across seeds with a 95 % band (Student's t, with n, the seeds that reached the
//! step), its seeds on a toggle; a single run as its own curve. Tables give every run's and
//! group's final and best values and their last evaluation with intervals (Student's t for
//! means, Wilson's score interval for rates): the estimators of `actuate eval`
//! ([`actuate_tasks::stats`]), so the CLI and the pages agree.

use std::collections::{BTreeMap, BTreeSet};

use actuate_tasks::stats::Estimate;
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use crate::api::{Api, ApiFailure, query};
use crate::run::{ChartGroup, Evaluations, Metrics, Series, chart_groups};
use crate::runs::{ApiRun, TaskMetric, Tasks};
use crate::{Layout, format, render};

/// Runs on one page at most (over all groups and runs named).
pub const MAX_RUNS: usize = 100;
/// Points of the common step grid a group's band is computed on.
pub const GRID_POINTS: usize = 400;
/// Points per series asked of the API (the grid interpolates between them).
const FETCH_POINTS: u32 = 800;
/// Rows of each chart's data table.
const TABLE_ROWS: usize = 50;

#[derive(Debug, Default, Deserialize)]
pub(crate) struct CompareQuery {
    #[serde(default)]
    runs: String,
    #[serde(default)]
    groups: String,
    /// `1`: individual seeds drawn under the bands.
    #[serde(default)]
    seeds: String,
}

/// What is compared: a seed group (its runs) or one run.
struct Member {
    label: String,
    group: bool,
    runs: Vec<ApiRun>,
}

/// One line of a comparison chart, as the script draws it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Line {
    pub label: String,
    pub xs: Vec<f64>,
    pub ys: Vec<Option<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lo: Option<Vec<Option<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hi: Option<Vec<Option<f64>>>,
    /// Seeds behind each point (groups only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<Vec<u32>>,
    /// One seed of a group: drawn only with the seeds toggle.
    pub seed: bool,
}

#[derive(Debug, Serialize)]
struct ChartData {
    #[serde(flatten)]
    group: ChartGroup,
    lines: Vec<Line>,
}

/// A group's band on `grid`: at each step, the seeds' values interpolated linearly between
/// their recorded points (none outside a seed's first and last point), their mean and its
/// 95 % interval over the seeds there (Student's t; zero width for one seed).
pub fn band(seeds: &[&Series], grid: &[f64]) -> Band {
    let mut out = Band::default();
    let mut cursor = vec![0usize; seeds.len()];
    for &x in grid {
        let values: Vec<f64> = seeds
            .iter()
            .zip(cursor.iter_mut())
            .filter_map(|(s, at)| interpolate(s, x, at))
            .collect();
        if values.is_empty() {
            out.mean.push(None);
            out.low.push(None);
            out.high.push(None);
        } else {
            let e = Estimate::of(&values);
            out.mean.push(Some(e.mean));
            out.low.push(Some(e.mean - e.ci95));
            out.high.push(Some(e.mean + e.ci95));
        }
        out.n.push(values.len() as u32);
    }
    out
}

/// A group's mean and 95 % interval at each grid step ([`band`]), with the seeds there.
#[derive(Debug, Default)]
pub struct Band {
    pub mean: Vec<Option<f64>>,
    pub low: Vec<Option<f64>>,
    pub high: Vec<Option<f64>>,
    pub n: Vec<u32>,
}

/// `s` at step `x` (linear between its points), with `at` the index to search from (the
/// grid rises, so each series is walked once).
fn interpolate(s: &Series, x: f64, at: &mut usize) -> Option<f64> {
    let steps = &s.steps;
    let (first, last) = (*steps.first()? as f64, *steps.last()? as f64);
    if x < first || x > last {
        return None;
    }
    while *at + 1 < steps.len() && (steps[*at + 1] as f64) < x {
        *at += 1;
    }
    let (x0, y0) = (steps[*at] as f64, s.values[*at]);
    let Some(&x1) = steps.get(*at + 1) else {
        return Some(y0);
    };
    let (x1, y1) = (x1 as f64, s.values[*at + 1]);
    if x1 <= x0 || x <= x0 {
        return Some(y0);
    }
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// `n` steps evenly from `lo` to `hi`.
fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi <= lo || n < 2 {
        return vec![lo];
    }
    (0..n)
        .map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64).round())
        .collect()
}

/// A cell of the summary tables.
struct Cell {
    text: String,
}

struct SummaryRow {
    label: String,
    href: String,
    n: String,
    cells: Vec<Cell>,
}

struct TableData {
    caption: String,
    rows: Vec<[String; 4]>,
}

struct ChartView {
    group: ChartGroup,
    tables: Vec<TableData>,
}

#[derive(Template)]
#[template(path = "compare.html")]
struct ComparePage {
    layout: Layout,
    runs_field: String,
    groups_field: String,
    seeds: bool,
    members: Vec<(String, String)>,
    charts: Vec<ChartView>,
    charts_json: String,
    headline: Vec<String>,
    summary: Vec<SummaryRow>,
    eval_columns: Vec<String>,
    evaluations: Vec<SummaryRow>,
    notices: Vec<String>,
}

fn invalid(field: &str, message: impl Into<String>) -> ApiFailure {
    ApiFailure {
        status: StatusCode::BAD_REQUEST,
        code: "invalid_argument".into(),
        message: message.into(),
        field: Some(field.into()),
    }
}

/// The comma-separated items of a query field, trimmed, empty ones dropped.
fn items(field: &str) -> Vec<&str> {
    field
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect()
}

async fn members(api: &Api, q: &CompareQuery) -> Result<Vec<Member>, ApiFailure> {
    let mut members = Vec::new();
    let mut total = 0;
    for group in items(&q.groups) {
        let mut runs = Vec::new();
        let mut token = String::new();
        loop {
            let path = format!(
                "/runs{}",
                query(&[
                    ("group", group),
                    ("page_size", "1000"),
                    ("page_token", &token)
                ])
            );
            let page: crate::runs::RunPage = api.get(&path).await?;
            runs.extend(page.runs);
            match page.next_page_token {
                Some(t) if runs.len() <= MAX_RUNS => token = t,
                _ => break,
            }
        }
        runs.sort_by_key(|r| r.seed);
        total += runs.len();
        members.push(Member {
            label: format!("group {group}"),
            group: true,
            runs,
        });
    }
    for id in items(&q.runs) {
        let id: i64 = id.parse().ok().filter(|&n: &i64| n > 0).ok_or_else(|| {
            invalid(
                "runs",
                format!("{id:?} is not a run id (a positive integer)"),
            )
        })?;
        let run: ApiRun = api.get(&format!("/runs/{id}")).await?;
        total += 1;
        members.push(Member {
            label: format!("run {id}"),
            group: false,
            runs: vec![run],
        });
    }
    if total > MAX_RUNS {
        return Err(invalid(
            if q.groups.is_empty() {
                "runs"
            } else {
                "groups"
            },
            format!("{total} runs: at most {MAX_RUNS} compare on one page"),
        ));
    }
    Ok(members)
}

pub(crate) async fn page(State(api): State<Api>, Query(q): Query<CompareQuery>) -> Response {
    let members = match members(&api, &q).await {
        Ok(m) => m,
        Err(e) => return e.into_response(),
    };
    let mut notices = Vec::new();
    for m in members.iter().filter(|m| m.runs.is_empty()) {
        notices.push(format!("The {} has no runs.", m.label));
    }
    // Every run's series and evaluations, fetched side by side.
    let ids: BTreeSet<i64> = members
        .iter()
        .flat_map(|m| m.runs.iter().map(|r| r.run_id))
        .collect();
    let mut calls = tokio::task::JoinSet::new();
    for &id in &ids {
        let api = api.clone();
        calls.spawn(async move {
            let points = FETCH_POINTS.to_string();
            let metrics = api
                .get::<Metrics>(&format!(
                    "/runs/{id}/metrics{}",
                    query(&[("max_points", &points)])
                ))
                .await;
            let evaluations = api
                .get::<Evaluations>(&format!("/runs/{id}/evaluations"))
                .await;
            (id, metrics, evaluations)
        });
    }
    let tasks = api
        .get::<Tasks>("/tasks")
        .await
        .map(|t| t.tasks)
        .unwrap_or_default();
    let mut series: BTreeMap<i64, Vec<Series>> = BTreeMap::new();
    let mut evals: BTreeMap<i64, Evaluations> = BTreeMap::new();
    while let Some(done) = calls.join_next().await {
        let Ok((id, metrics, evaluations)) = done else {
            continue;
        };
        match metrics {
            Ok(m) => {
                series.insert(id, m.series);
            }
            Err(e) => notices.push(format!(
                "Run {id}'s metrics could not be read: {}",
                e.message
            )),
        }
        if let Ok(e) = evaluations {
            evals.insert(id, e);
        }
    }
    let task = members
        .iter()
        .flat_map(|m| &m.runs)
        .map(|r| r.task.as_str())
        .next();
    let metrics: Vec<TaskMetric> = tasks
        .into_iter()
        .find(|t| Some(t.name.as_str()) == task)
        .map(|t| t.metrics)
        .unwrap_or_default();
    if members
        .iter()
        .flat_map(|m| &m.runs)
        .any(|r| Some(r.task.as_str()) != task)
    {
        notices.push(
            "The runs are of different tasks: their metrics are compared where their keys agree."
                .into(),
        );
    }
    let keys: Vec<String> = series
        .values()
        .flat_map(|s| s.iter().map(|s| s.key.clone()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let groups = chart_groups(&keys, &metrics);
    let lookup = |id: i64, key: &str| {
        series
            .get(&id)
            .and_then(|s| s.iter().find(|s| s.key == key))
    };

    let mut charts = Vec::new();
    let mut views = Vec::new();
    for g in &groups {
        let mut lines = Vec::new();
        for (key, key_label) in g.keys.iter().zip(&g.labels) {
            for m in &members {
                let label = if g.keys.len() > 1 {
                    format!("{}: {key_label}", m.label)
                } else {
                    m.label.clone()
                };
                let runs: Vec<&Series> = m
                    .runs
                    .iter()
                    .filter_map(|r| lookup(r.run_id, key))
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                if !m.group {
                    let s = runs[0];
                    lines.push(Line {
                        label,
                        xs: s.steps.iter().map(|&x| x as f64).collect(),
                        ys: s.values.iter().copied().map(Some).collect(),
                        lo: None,
                        hi: None,
                        n: None,
                        seed: false,
                    });
                    continue;
                }
                let lo = runs
                    .iter()
                    .filter_map(|s| s.steps.first())
                    .min()
                    .copied()
                    .unwrap_or(0);
                let hi = runs
                    .iter()
                    .filter_map(|s| s.steps.last())
                    .max()
                    .copied()
                    .unwrap_or(0);
                let xs = grid(lo as f64, hi as f64, GRID_POINTS);
                let Band { mean, low, high, n } = band(&runs, &xs);
                let max_n = n.iter().copied().max().unwrap_or(0);
                lines.push(Line {
                    label: format!("{label} (mean ± 95 %, n ≤ {max_n})"),
                    xs,
                    ys: mean,
                    lo: Some(low),
                    hi: Some(high),
                    n: Some(n),
                    seed: false,
                });
                for (r, s) in m
                    .runs
                    .iter()
                    .filter_map(|r| Some((r, lookup(r.run_id, key)?)))
                {
                    lines.push(Line {
                        label: format!("{label}, seed {}", r.seed),
                        xs: s.steps.iter().map(|&x| x as f64).collect(),
                        ys: s.values.iter().copied().map(Some).collect(),
                        lo: None,
                        hi: None,
                        n: None,
                        seed: true,
                    });
                }
            }
        }
        views.push(ChartView {
            group: g.clone(),
            tables: lines.iter().filter(|l| !l.seed).map(table).collect(),
        });
        charts.push(ChartData {
            group: g.clone(),
            lines,
        });
    }

    // Final and best of the headline curves: returns and the task's more-is-better metrics.
    let mut headline: Vec<String> = ["mean_return", "eval/mean_return"]
        .into_iter()
        .map(String::from)
        .filter(|k| keys.contains(k))
        .collect();
    headline.extend(
        metrics
            .iter()
            .filter(|m| m.selectable)
            .map(|m| format!("eval/{}", m.name))
            .filter(|k| keys.contains(k)),
    );
    let summary = members
        .iter()
        .map(|m| {
            let cells = headline
                .iter()
                .flat_map(|key| {
                    let curves: Vec<&Series> = m
                        .runs
                        .iter()
                        .filter_map(|r| lookup(r.run_id, key))
                        .collect();
                    let finals: Vec<f64> = curves
                        .iter()
                        .filter_map(|s| s.values.last().copied())
                        .collect();
                    let bests: Vec<f64> = curves
                        .iter()
                        .filter_map(|s| s.max.iter().copied().reduce(f64::max))
                        .collect();
                    [finals, bests].map(|xs| Cell {
                        text: if xs.is_empty() {
                            "–".into()
                        } else if m.group {
                            let e = Estimate::of(&xs);
                            format!("{} ± {}", format::value(e.mean), format::value(e.ci95))
                        } else {
                            format::value(xs[0])
                        },
                    })
                })
                .collect();
            summary_row(m, cells)
        })
        .collect();

    // The last evaluation of each run: a group as the mean of its seeds' (t over seeds), a
    // run as recorded, rates with Wilson's interval over the evaluation's episodes.
    let rates: BTreeSet<&str> = metrics
        .iter()
        .filter(|m| m.unit == "1")
        .map(|m| m.name.as_str())
        .collect();
    let last_eval = |id: i64| {
        evals
            .get(&id)
            .and_then(|e| e.evaluations.iter().max_by_key(|e| e.evaluation_id))
    };
    let eval_columns: Vec<String> = members
        .iter()
        .flat_map(|m| &m.runs)
        .filter_map(|r| last_eval(r.run_id))
        .flat_map(|e| e.metrics.iter().map(|m| m.name.clone()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let evaluations = members
        .iter()
        .filter(|m| m.runs.iter().any(|r| last_eval(r.run_id).is_some()))
        .map(|m| {
            let cells = eval_columns
                .iter()
                .map(|name| {
                    let found: Vec<&crate::run::Summary> = m
                        .runs
                        .iter()
                        .filter_map(|r| {
                            last_eval(r.run_id)?
                                .metrics
                                .iter()
                                .find(|s| &s.name == name)
                        })
                        .collect();
                    let text = match found.as_slice() {
                        [] => "–".into(),
                        [one] if !m.group => format!(
                            "{} (n = {})",
                            format::estimate(
                                one.mean,
                                one.ci95,
                                one.n.into(),
                                rates.contains(name.as_str())
                            ),
                            one.n
                        ),
                        many => {
                            let e = Estimate::of(&many.iter().map(|s| s.mean).collect::<Vec<_>>());
                            format!(
                                "{} ± {} ({} seeds)",
                                format::value(e.mean),
                                format::value(e.ci95),
                                many.len()
                            )
                        }
                    };
                    Cell { text }
                })
                .collect();
            summary_row(m, cells)
        })
        .collect();

    let charts_json = serde_json::to_string(&charts)
        .unwrap_or_else(|_| "[]".into())
        .replace("</", "<\\/");
    render(ComparePage {
        layout: Layout::new("Compare runs", "compare"),
        runs_field: q.runs.clone(),
        groups_field: q.groups.clone(),
        seeds: q.seeds == "1",
        members: members.iter().map(|m| (m.label.clone(), href(m))).collect(),
        charts: views,
        charts_json,
        headline,
        summary,
        eval_columns,
        evaluations,
        notices,
    })
}

fn href(m: &Member) -> String {
    match (m.group, m.runs.first()) {
        (true, Some(r)) => format!("/runs{}", query(&[("group", &r.group)])),
        (false, Some(r)) => format!("/runs/{}", r.run_id),
        _ => String::new(),
    }
}

fn summary_row(m: &Member, cells: Vec<Cell>) -> SummaryRow {
    SummaryRow {
        label: m.label.clone(),
        href: href(m),
        n: if m.group {
            m.runs.len().to_string()
        } else {
            "1".into()
        },
        cells,
    }
}

/// A line's data table: every `len / TABLE_ROWS`-th point (step, value, band).
fn table(l: &Line) -> TableData {
    let every = l.xs.len().div_ceil(TABLE_ROWS).max(1);
    let show = |v: Option<f64>| v.map(format::value).unwrap_or_else(|| "–".into());
    let rows = (0..l.xs.len())
        .step_by(every)
        .map(|i| {
            [
                format::count(l.xs[i] as u64),
                show(l.ys[i]),
                l.lo.as_ref().map_or(String::new(), |lo| show(lo[i])),
                l.hi.as_ref().map_or(String::new(), |hi| show(hi[i])),
            ]
        })
        .collect();
    TableData {
        caption: l.label.clone(),
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(steps: &[u64], values: &[f64]) -> Series {
        Series {
            key: "k".into(),
            steps: steps.to_vec(),
            values: values.to_vec(),
            min: values.to_vec(),
            max: values.to_vec(),
        }
    }

    /// Seeds recorded at different steps meet on the grid by interpolation; the band is
    /// t·s/√n over the seeds present, and a step only one seed reached has n = 1.
    #[test]
    fn a_band_is_students_t_over_the_seeds_at_each_step() {
        let a = series(&[0, 100, 200], &[0.0, 1.0, 2.0]);
        let b = series(&[0, 50, 150], &[2.0, 3.0, 5.0]);
        let c = series(&[0, 100], &[1.0, 2.0]);
        let Band {
            mean,
            low: lo,
            high: hi,
            n,
        } = band(&[&a, &b, &c], &[0.0, 100.0, 200.0]);
        assert_eq!(n, [3, 3, 1]);
        // Step 0: 0, 2, 1 → mean 1, s = 1, t(2)/√3 = 2.4843.
        assert!((mean[0].unwrap() - 1.0).abs() < 1e-12);
        assert!((hi[0].unwrap() - 1.0 - 2.4843).abs() < 1e-3);
        // Step 100: a 1, b halfway 3 → 5 is 4, c 2 → mean 7/3.
        assert!((mean[1].unwrap() - 7.0 / 3.0).abs() < 1e-12);
        assert!(lo[1].unwrap() < mean[1].unwrap());
        // Step 200: only a.
        assert_eq!((mean[2], lo[2], hi[2]), (Some(2.0), Some(2.0), Some(2.0)));
        let Band { mean, n, .. } = band(&[&c], &[150.0]);
        assert_eq!((mean, n), (vec![None], vec![0]));
    }

    #[test]
    fn the_grid_spans_the_range_evenly() {
        assert_eq!(grid(0.0, 1000.0, 5), [0.0, 250.0, 500.0, 750.0, 1000.0]);
        assert_eq!(grid(7.0, 7.0, 5), [7.0]);
    }
}
