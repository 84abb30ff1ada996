//! `actuate bench dashboard`: the dashboard's pages timed over loopback against a whole
//! platform started in this process, its store filled directly: `/runs` with 5,000 runs
//! (first page, a filtered one, a text search, ranked by the best evaluation; a tenth of them
//! evaluated), `/evaluations` of singulation over its evaluated runs, a run page whose series
//! hold 1,000,000 points each (the page, then the chart's call for ≤ 2,000 points per
//! series), `/compare` of 20 runs × 10 metrics (two seed groups of ten), and the bundle's
//! gzipped size.

use std::io::Write as _;
use std::time::Instant;

use actuate_platform::{PlatformOptions, start};
use actuate_store::{
    MetricSummary, NewCheckpoint, NewRun, PointEvaluation, PointValues, ProgressPoint,
};
use actuate_tasks::TaskKind;
use anyhow::Context;
use clap::Args;
use serde_json::{Value, json};

use crate::common::machine;

/// Flags of `actuate bench dashboard`.
#[derive(Args)]
pub struct DashboardArgs {
    /// Runs in the store for `/runs`.
    #[arg(long, default_value_t = 5000)]
    runs: usize,
    /// Points per series of the long run.
    #[arg(long, default_value_t = 1_000_000)]
    points: u64,
    /// Series of the long run.
    #[arg(long, default_value_t = 2)]
    series: usize,
    /// Timed requests per page.
    #[arg(long, default_value_t = 100)]
    calls: usize,
    /// Directory of the scenario files.
    #[arg(long, default_value = "configs")]
    scenarios: std::path::PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// p50, p99 and max of `ms`, in ms.
fn summary(mut ms: Vec<f64>) -> Value {
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() as f64 * q).ceil() as usize).clamp(1, ms.len()) - 1];
    json!({"n": ms.len(), "p50_ms": at(0.5), "p99_ms": at(0.99), "max_ms": at(1.0)})
}

/// `calls` sequential GETs of `url` (after one warm-up), each required to be 200.
async fn timed(http: &reqwest::Client, url: &str, calls: usize) -> anyhow::Result<Vec<f64>> {
    let mut ms = Vec::with_capacity(calls);
    for i in 0..=calls {
        let t = Instant::now();
        let r = http.get(url).send().await?;
        let status = r.status();
        let body = r.bytes().await?;
        anyhow::ensure!(
            status.is_success(),
            "GET {url}: {status}: {}",
            String::from_utf8_lossy(&body)
        );
        if i > 0 {
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(ms)
}

fn run_of(name: String, task: &str, seed: u64, group: &str) -> NewRun {
    NewRun {
        name,
        task: task.into(),
        algorithm: "ppo".into(),
        spec_json: "{}".into(),
        seed,
        group: group.into(),
        total_steps: 1_000_000,
    }
}

pub fn run(args: DashboardArgs) -> anyhow::Result<()> {
    tokio::runtime::Runtime::new()?.block_on(bench(args))
}

async fn bench(args: DashboardArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.calls >= 10, "--calls: at least 10");
    anyhow::ensure!(args.points >= 1, "--points: at least 1");
    anyhow::ensure!(args.series >= 1, "--series: at least 1");
    let data = std::env::temp_dir().join(format!("actuate-bench-dashboard-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let platform = start(&PlatformOptions {
        data: data.clone(),
        scenarios: args.scenarios.clone(),
        bind: "127.0.0.1:0".into(),
        token: None,
        limits: Default::default(),
    })
    .await?;
    let store = &platform.store;
    let http = reqwest::Client::new();
    let url = |path: &str| format!("{}{path}", platform.url);
    let progress = |what: &str| {
        if !args.json {
            eprint!("{what}… ");
            let _ = std::io::stderr().flush();
        }
    };

    // /runs over `runs` runs of three tasks.
    progress("recording runs");
    let tasks = TaskKind::ALL;
    // The singulation runs are of a real config, so `/evaluations` resolves them.
    let config = std::fs::read_to_string(args.scenarios.join("singulation-s3-sac.toml"))
        .context("configs/singulation-s3-sac.toml, for the singulation runs")?;
    let all: Vec<NewRun> = (0..args.runs)
        .map(|i| {
            let task = tasks[i % tasks.len()];
            let group = format!("g{}", i / 10);
            let mut run = run_of(format!("run-{i}"), task.name(), i as u64, &group);
            if task == TaskKind::Singulation {
                run.spec_json = json!({"name": run.name, "config_toml": config, "group": group,
                                       "seed": i})
                .to_string();
            }
            run
        })
        .collect();
    let mut created = Vec::with_capacity(all.len());
    for chunk in all.chunks(1000) {
        created.extend(store.create_runs(chunk).await?);
    }
    // Every tenth run has an evaluated best checkpoint, for the order by best.
    for (i, run) in created.iter().enumerate().step_by(10) {
        let metric = TaskKind::from_name(&run.task)?
            .main_metric()
            .map_or("mean_return", |m| m.name);
        let summary = |mean| MetricSummary {
            mean,
            ci95: 0.01,
            n: 10,
        };
        let point = ProgressPoint {
            step: 100,
            wall_ms: 1,
            values: &[("mean_return", 1.0)],
            checkpoint: Some(NewCheckpoint {
                run_id: run.id,
                step: 100,
                path: format!("checkpoints/{}/100", run.id),
                sha256: "0".repeat(64),
                bytes: 0,
            }),
            evaluation: Some(PointEvaluation {
                scenario: String::new(),
                episodes: 10,
                seed: 0,
                metrics: [
                    ("mean_return".to_string(), summary(1.0)),
                    (metric.to_string(), summary((i % 97) as f64 / 97.0)),
                ]
                .into(),
            }),
            best: true,
        };
        store.record_progress(run.id, &point).await?;
    }
    progress("timing /runs");
    let runs_page = timed(&http, &url("/runs"), args.calls).await?;
    let runs_filtered = timed(&http, &url("/runs?task=sorting&page_size=100"), args.calls).await?;
    // A search scans every name and group.
    let runs_text = timed(&http, &url("/runs?text=un-49&order=oldest"), args.calls).await?;
    // Ranking reads every run's best evaluation.
    let runs_best = timed(&http, &url("/runs?order=best"), args.calls).await?;
    // The papers' tables place every evaluation of the task's runs.
    let evaluated_singulation = created
        .iter()
        .step_by(10)
        .filter(|r| r.task == TaskKind::Singulation.name())
        .count();
    let evaluations = timed(&http, &url("/evaluations?task=singulation"), args.calls).await?;

    // A run whose series hold `points` points each.
    progress("recording the long run");
    let long = store
        .create_run(&run_of("long".into(), TaskKind::Sorting.name(), 0, ""))
        .await?;
    let keys: Vec<String> = (0..args.series)
        .map(|k| {
            if k == 0 {
                "mean_return".into()
            } else {
                format!("train/loss_{k}")
            }
        })
        .collect();
    let t = Instant::now();
    let batch = 50_000u64;
    let mut step = 1u64;
    while step <= args.points {
        let end = (step + batch).min(args.points + 1);
        let points: Vec<PointValues> = (step..end)
            .map(|s| {
                let v = (s as f64 * 1e-4).sin() + if s % 99_991 == 0 { 50.0 } else { 0.0 };
                (s, s as i64, keys.iter().map(|k| (k.as_str(), v)).collect())
            })
            .collect();
        store.record_metrics_many(long.id, &points).await?;
        step = end;
    }
    let record_s = t.elapsed().as_secs_f64();
    progress("timing the run page");
    let run_page = timed(
        &http,
        &url(&format!("/runs/{}", long.id)),
        args.calls.min(20),
    )
    .await?;
    let chart_call = url(&format!("/api/v1/runs/{}/metrics?max_points=2000", long.id));
    let chart = timed(&http, &chart_call, args.calls.min(20)).await?;
    let reply: Value = http.get(&chart_call).send().await?.json().await?;
    let drawn = reply["series"]
        .as_array()
        .context("the metrics reply")?
        .iter()
        .map(|s| s["steps"].as_array().map_or(0, Vec::len))
        .max()
        .unwrap_or(0);
    let served: Vec<f64> = run_page.iter().zip(&chart).map(|(a, b)| a + b).collect();

    // /compare of 20 runs × 10 metrics, 1,000 points each: two groups of ten seeds.
    progress("recording the compared runs");
    for g in ["cmp-a", "cmp-b"] {
        let made = store
            .create_runs(
                &(0..10)
                    .map(|s| run_of(format!("{g}-{s}"), TaskKind::Sorting.name(), s, g))
                    .collect::<Vec<_>>(),
            )
            .await?;
        for run in made {
            let names: Vec<String> = (0..10)
                .map(|k| {
                    if k == 0 {
                        "mean_return".into()
                    } else {
                        format!("train/metric_{k}")
                    }
                })
                .collect();
            let points: Vec<PointValues> = (1..=1000u64)
                .map(|s| {
                    let v = (s as f64 / 100.0).ln() + run.seed as f64 * 0.1;
                    (
                        s * 100,
                        s as i64,
                        names.iter().map(|k| (k.as_str(), v)).collect(),
                    )
                })
                .collect();
            store.record_metrics_many(run.id, &points).await?;
        }
    }
    progress("timing /compare");
    let compare = timed(
        &http,
        &url("/compare?groups=cmp-a,cmp-b"),
        args.calls.min(20),
    )
    .await?;

    // The bundle, gzipped as a server or proxy would send it.
    let mut gz = 0usize;
    let mut raw = 0usize;
    for a in actuate_dashboard::assets::ASSETS {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        e.write_all(a.bytes)?;
        gz += e.finish()?.len();
        raw += a.bytes.len();
    }
    if !args.json {
        eprintln!("done");
    }
    let report = json!({
        "machine": machine(),
        "runs": {"count": args.runs, "first_page": summary(runs_page), "filtered_page": summary(runs_filtered), "text_search": summary(runs_text), "by_best": summary(runs_best)},
        "evaluations_page": {"evaluated_runs": evaluated_singulation, "page": summary(evaluations)},
        "long_run": {
            "points_per_series": args.points, "series": args.series, "record_s": record_s,
            "page": summary(run_page), "chart_call": summary(chart), "page_and_chart": summary(served),
            "points_drawn_per_series": drawn,
        },
        "compare_20x10": summary(compare),
        "bundle": {"files": actuate_dashboard::assets::ASSETS.len(), "bytes": raw, "gzip_bytes": gz},
    });
    drop(platform);
    let _ = std::fs::remove_dir_all(&data);
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}
