//! `actuate bench platform`: the platform's serving numbers, measured over loopback with Rust
//! clients (tonic for gRPC, reqwest for HTTP) against everything started in this process:
//! a bare tonic round trip (gRPC health on the policy server) as the floor, interleaved call
//! by call with Act for a sorting PPO policy;
//! Act throughput and latency with N concurrent clients; batched Step throughput; and the
//! gateway's `GET /api/v1/runs` with 5,000 runs in the store.

use std::time::{Duration, Instant};

use actuate_proto::common::v1::{Action, Observation};
use actuate_proto::policy::v1::policy_client::PolicyClient;
use actuate_proto::policy::v1::{ActRequest, LoadPolicyRequest, load_policy_request::Source};
use actuate_proto::sim::v1::simulation_client::SimulationClient;
use actuate_proto::sim::v1::{CreateEnvRequest, ResetRequest, StepRequest};
use actuate_proto::tonic::transport::Channel;
use actuate_proto::tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
use actuate_proto::training::v1::training_client::TrainingClient;
use actuate_proto::training::v1::{
    GetJobRequest, JobSpec, JobStatus, ListCheckpointsRequest, SubmitJobRequest,
};
use anyhow::Context;
use clap::Args;
use serde_json::json;

use crate::common::machine;
use actuate_platform::{PlatformOptions, start};
use actuate_tasks::TaskKind;

/// Flags of `actuate bench platform`.
#[derive(Args)]
pub struct PlatformArgs {
    /// Sequential calls for the latency measurements.
    #[arg(long, default_value_t = 5000)]
    calls: usize,
    /// Concurrent Act clients.
    #[arg(long, default_value_t = 64)]
    clients: usize,
    /// Seconds of the concurrent Act run.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Copies per Step call in the Step throughput run.
    #[arg(long, default_value_t = 64)]
    step_envs: u32,
    /// Step calls in the Step throughput run.
    #[arg(long, default_value_t = 2000)]
    step_calls: usize,
    /// Runs in the store for the GET /api/v1/runs measurement.
    #[arg(long, default_value_t = 5000)]
    runs: usize,
    /// Directory of the scenario files.
    #[arg(long, default_value = "configs")]
    scenarios: std::path::PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// A tiny sorting PPO (the Act benchmark measures serving, not the policy's quality).
const JOB: &str = r#"
name = "bench-sorting-ppo"
algorithm = "ppo"
total_steps = 256
seed = 0
[env]
task = "sorting"
scenario = "sorting-table1.toml"
num_envs = 1
[ppo]
n_steps = 256
batch_size = 64
n_epochs = 1
[eval]
episodes = 1
"#;

/// p50, p99 and mean of latencies in µs (nulls when there are none, e.g. every call failed).
fn percentiles(mut us: Vec<f64>) -> serde_json::Value {
    if us.is_empty() {
        return json!({"n": 0, "p50_us": null, "p99_us": null, "mean_us": null});
    }
    us.sort_by(f64::total_cmp);
    let at = |q: f64| us[((us.len() - 1) as f64 * q).round() as usize];
    json!({"n": us.len(), "p50_us": at(0.5), "p99_us": at(0.99), "mean_us": us.iter().sum::<f64>() / us.len() as f64})
}

async fn timed<F, Fut, T, E>(calls: usize, mut f: F) -> anyhow::Result<Vec<f64>>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, E>>,
    E: std::fmt::Display,
{
    let mut us = Vec::with_capacity(calls);
    for _ in 0..calls {
        let t = Instant::now();
        f().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    Ok(us)
}

pub fn run(args: PlatformArgs) -> anyhow::Result<()> {
    crate::train::set_candle_threads(1);
    tokio::runtime::Runtime::new()?.block_on(bench(args))
}

async fn bench(args: PlatformArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.calls >= 100, "--calls: at least 100");
    anyhow::ensure!(args.clients >= 1, "--clients: at least 1");
    anyhow::ensure!(args.seconds > 0.0, "--seconds: must be positive");
    anyhow::ensure!(args.step_calls >= 1, "--step-calls: at least 1");
    anyhow::ensure!(args.step_envs >= 1, "--step-envs: at least 1");
    let data = std::env::temp_dir().join(format!("actuate-bench-platform-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let platform = start(&PlatformOptions {
        data: data.clone(),
        scenarios: args.scenarios.clone(),
        bind: "127.0.0.1:0".into(),
        token: None,
        limits: Default::default(),
    })
    .await?;
    let channel = |addr: &str| Channel::from_shared(addr.to_string()).map(|e| e.connect_lazy());

    // A sorting policy to serve.
    let mut training = TrainingClient::new(channel(&platform.addrs.training)?);
    let job = training
        .submit_job(SubmitJobRequest {
            spec: Some(JobSpec {
                config_toml: JOB.into(),
                ..Default::default()
            }),
        })
        .await?
        .into_inner()
        .job
        .context("no job")?;
    loop {
        let j = training
            .get_job(GetJobRequest { run_id: job.run_id })
            .await?
            .into_inner();
        if j.status == JobStatus::Succeeded as i32 {
            break;
        }
        anyhow::ensure!(
            j.status != JobStatus::Failed as i32,
            "training failed: {}",
            j.error
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let checkpoint = training
        .list_checkpoints(ListCheckpointsRequest {
            run_id: job.run_id,
            page: None,
        })
        .await?
        .into_inner()
        .checkpoints
        .first()
        .context("no checkpoint")?
        .checkpoint_id;
    let policy_channel = channel(&platform.addrs.policy)?;
    let mut policy = PolicyClient::new(policy_channel.clone());
    let policy_id = policy
        .load_policy(LoadPolicyRequest {
            source: Some(Source::CheckpointId(checkpoint)),
        })
        .await?
        .into_inner()
        .policy
        .context("no policy")?
        .policy_id;
    let mut sim = SimulationClient::new(channel(&platform.addrs.simulation)?);
    let env = sim
        .create_env(CreateEnvRequest {
            task: TaskKind::Sorting.name().into(),
            scenario: "sorting-table1".into(),
            num_envs: 1,
            ..Default::default()
        })
        .await?
        .into_inner();
    let observation: Observation = sim
        .reset(ResetRequest {
            env_id: env.env_id.clone(),
            seed: 1,
        })
        .await?
        .into_inner()
        .observations
        .remove(0);

    // Floor: a bare tonic round trip on the same server.
    let health = HealthClient::new(policy_channel.clone());
    let check = || {
        let mut h = health.clone();
        async move {
            h.check(HealthCheckRequest {
                service: String::new(),
            })
            .await
        }
    };
    let act = |policy: &mut PolicyClient<Channel>| {
        let request = ActRequest {
            policy_id: policy_id.clone(),
            observations: vec![observation.clone()],
        };
        let mut p = policy.clone();
        async move { p.act(request).await }
    };
    timed(200, check).await?;
    timed(200, || act(&mut policy)).await?;
    // Interleaved, one health check then one Act, so both see the same machine: on a
    // shared 2-core VM the floor drifts by tens of µs from one run to the next.
    let (mut bare, mut single) = (Vec::new(), Vec::new());
    for _ in 0..args.calls {
        bare.extend(timed(1, check).await?);
        single.extend(timed(1, || act(&mut policy)).await?);
    }

    // N concurrent clients, each on its own connection, for `seconds`.
    let until = Instant::now() + Duration::from_secs_f64(args.seconds);
    let mut clients = tokio::task::JoinSet::new();
    for _ in 0..args.clients {
        let mut client = PolicyClient::new(channel(&platform.addrs.policy)?);
        let request = ActRequest {
            policy_id: policy_id.clone(),
            observations: vec![observation.clone()],
        };
        clients.spawn(async move {
            let (mut us, mut errors) = (Vec::new(), 0usize);
            while Instant::now() < until {
                let t = Instant::now();
                match client.act(request.clone()).await {
                    Ok(_) => us.push(t.elapsed().as_secs_f64() * 1e6),
                    Err(_) => errors += 1,
                }
            }
            (us, errors)
        });
    }
    let (mut all, mut errors) = (Vec::new(), 0);
    while let Some(r) = clients.join_next().await {
        let (us, e) = r?;
        all.extend(us);
        errors += e;
    }
    let concurrent_calls = all.len();

    // Batched Step throughput: one call steps `step_envs` copies.
    let batch = sim
        .create_env(CreateEnvRequest {
            task: TaskKind::Sorting.name().into(),
            scenario: "sorting-table1".into(),
            num_envs: args.step_envs,
            ..Default::default()
        })
        .await?
        .into_inner();
    // Every copy at the middle of the action box (all cells running, parcels flowing).
    let space = batch.spec.context("spec")?.action.context("action")?;
    let middle = space
        .low
        .iter()
        .zip(&space.high)
        .map(|(lo, hi)| 0.5 * (lo + hi))
        .collect();
    let actions = vec![Action { values: middle }; args.step_envs as usize];
    let step = |sim: &mut SimulationClient<Channel>| {
        let request = StepRequest {
            env_id: batch.env_id.clone(),
            actions: actions.clone(),
        };
        let mut s = sim.clone();
        async move { s.step(request).await }
    };
    let step_calls = args.step_calls;
    let t = Instant::now();
    let step_us = timed(step_calls, || step(&mut sim)).await?;
    let step_s = t.elapsed().as_secs_f64();

    // GET /api/v1/runs with `runs` runs in the store, each with 10 progress points of 3
    // metrics (a listed run carries its latest step), 16 concurrent HTTP clients.
    for i in 0..args.runs {
        let run = platform
            .store
            .create_run(&actuate_store::NewRun {
                name: format!("bench-{i}"),
                task: if i % 2 == 0 {
                    TaskKind::Sorting
                } else {
                    TaskKind::Singulation
                }
                .name()
                .into(),
                algorithm: "ppo".into(),
                spec_json: "{}".into(),
                seed: i as u64,
                group: "bench".into(),
                total_steps: 10_240,
            })
            .await?;
        for step in (1..=10).map(|k| k * 1024) {
            let values = [
                ("mean_return", 1.0),
                ("steps_per_s", 2.0),
                ("train/loss", 3.0),
            ];
            platform
                .store
                .record_metrics(run.id, step, 0, &values)
                .await?;
        }
    }
    let http = reqwest::Client::new();
    let url = format!("{}/api/v1/runs?page_size=50", platform.url);
    anyhow::ensure!(
        http.get(&url).send().await?.status().is_success(),
        "GET {url}"
    );
    let until = Instant::now() + Duration::from_secs_f64((args.seconds / 3.0).max(1.0));
    let started = Instant::now();
    let mut readers = tokio::task::JoinSet::new();
    for _ in 0..16 {
        let (http, url) = (http.clone(), url.clone());
        readers.spawn(async move {
            let (mut us, mut errors) = (Vec::new(), 0usize);
            while Instant::now() < until {
                let t = Instant::now();
                let ok = match http.get(&url).send().await {
                    Ok(r) => r.status().is_success() && r.bytes().await.is_ok(),
                    Err(_) => false,
                };
                if ok {
                    us.push(t.elapsed().as_secs_f64() * 1e6);
                } else {
                    errors += 1;
                }
            }
            (us, errors)
        });
    }
    let (mut gets, mut get_errors) = (Vec::new(), 0);
    while let Some(r) = readers.join_next().await {
        let (us, e) = r?;
        gets.extend(us);
        get_errors += e;
    }
    let get_s = started.elapsed().as_secs_f64();

    let report = json!({
        "machine": machine(),
        "bare_tonic_round_trip": percentiles(bare),
        "act_single_client": percentiles(single),
        "act_concurrent": {
            "clients": args.clients, "seconds": args.seconds, "calls": concurrent_calls, "errors": errors,
            "calls_per_s": concurrent_calls as f64 / args.seconds, "latency": percentiles(all),
        },
        "step_batched": {
            "copies_per_call": args.step_envs, "calls": step_calls,
            "env_steps_per_s": (step_calls as f64 * f64::from(args.step_envs)) / step_s,
            "latency": percentiles(step_us),
        },
        "gateway_get_runs": {
            "runs_in_store": args.runs, "metric_points_per_run": 30, "page_size": 50, "clients": 16,
            "requests_per_s": gets.len() as f64 / get_s, "errors": get_errors,
            "latency": percentiles(gets),
        },
    });
    let _ = std::fs::remove_dir_all(&data);
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    // The issue's concurrency check: 64 clients for 30 s with no errors.
    anyhow::ensure!(
        errors == 0 && get_errors == 0,
        "{errors} Act calls and {get_errors} GET /api/v1/runs requests failed"
    );
    Ok(())
}
