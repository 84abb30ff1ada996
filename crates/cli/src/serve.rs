//! `actuate serve <service>`: one service alone, for compose or a separate machine.

use std::path::PathBuf;

use anyhow::Context;
use clap::builder::NonEmptyStringValueParser;
use clap::{Args, ValueEnum};

use crate::train::set_candle_threads;

/// The services `actuate serve` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Service {
    /// Environments over gRPC.
    Simulation,
    /// Loaded checkpoints answering Act.
    Policy,
    /// The job queue (the store's one writer).
    Training,
    /// Frames to detections and observations.
    Vision,
    /// The REST gateway over the other four (`--simulation`, `--policy`, `--training`,
    /// `--vision` name them).
    Gateway,
}

/// Flags of `actuate serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// Which service.
    service: Service,
    /// Address to listen on (port 0: any free port; the line `listening on ADDR` says which).
    #[arg(long, default_value = "127.0.0.1:0")]
    listen: String,
    /// Data directory: actuate.db and checkpoints (training writes, policy reads).
    #[arg(long, default_value = "actuate-data")]
    data: PathBuf,
    /// Directory of named scenario files.
    #[arg(long, default_value = "configs")]
    scenarios: PathBuf,
    /// The policy service's address (`http://host:port`): for the simulation service's
    /// policy-driven episodes, and the gateway's peer.
    #[arg(long)]
    policy: Option<String>,
    /// The gateway's simulation peer.
    #[arg(long)]
    simulation: Option<String>,
    /// The gateway's training peer.
    #[arg(long)]
    training: Option<String>,
    /// The gateway's vision peer.
    #[arg(long)]
    vision: Option<String>,
    /// The gateway's bearer token for mutating routes (none: open).
    #[arg(long, env = "ACTUATE_TOKEN", value_parser = NonEmptyStringValueParser::new())]
    token: Option<String>,
    /// Serve this process's Prometheus metrics at `GET /metrics` (plain HTTP) on this
    /// address: the scrape endpoint of a service run alone (the gateway serves `/metrics` on
    /// its own port anyway).
    #[arg(long)]
    metrics_listen: Option<String>,
}

/// Flags of `actuate health`.
#[derive(Args)]
pub struct HealthArgs {
    /// A gRPC service (`http://host:port`) or, with `--http`, the gateway's URL.
    addr: String,
    /// Probe the gateway's `/healthz` over HTTP instead of gRPC health.
    #[arg(long)]
    http: bool,
    /// With `--http`: probe `/readyz` (the gateway and the four services behind it answer)
    /// instead of `/healthz` (the gateway answers).
    #[arg(long, requires = "http")]
    ready: bool,
}

/// Exits 0 when the service at `addr` reports serving (for container health checks).
pub fn health(args: HealthArgs) -> anyhow::Result<()> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(async {
            let probe = async {
                if args.http {
                    let path = if args.ready { "readyz" } else { "healthz" };
                    let url = format!("{}/{path}", args.addr.trim_end_matches('/'));
                    let status = reqwest::get(&url).await?.status();
                    anyhow::ensure!(status.is_success(), "{url}: {status}");
                } else {
                    use actuate_proto::tonic_health::pb::{
                        HealthCheckRequest, health_client::HealthClient,
                    };
                    let channel =
                        actuate_proto::tonic::transport::Endpoint::from_shared(args.addr.clone())?
                            .connect()
                            .await?;
                    let mut client = HealthClient::new(channel);
                    let reply = client
                        .check(HealthCheckRequest {
                            service: String::new(),
                        })
                        .await?;
                    anyhow::ensure!(
                        reply.into_inner().status == 1,
                        "{} is not serving",
                        args.addr
                    );
                }
                Ok::<_, anyhow::Error>(())
            };
            tokio::time::timeout(std::time::Duration::from_secs(5), probe)
                .await
                .map_err(|_| anyhow::anyhow!("no answer in 5 s"))
                .and_then(|r| r)
                .map_err(|e| anyhow::anyhow!("{}: {e:#}", args.addr))
        })
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    // One candle thread per network: small policies are fastest so on two cores.
    set_candle_threads(1);
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(serve(args))
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let listener = tokio::net::TcpListener::bind(&args.listen)
        .await
        .with_context(|| format!("--listen {}", args.listen))?;
    let db = args.data.join("actuate.db");
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    if let Some(addr) = &args.metrics_listen {
        let metrics = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("--metrics-listen {addr}"))?;
        tracing::info!(addr = %metrics.local_addr()?, "metrics at /metrics");
        tokio::spawn(async move {
            let stop = async {
                let _ = tokio::signal::ctrl_c().await;
            };
            if let Err(e) = actuate_gateway::serve_metrics(metrics, stop).await {
                tracing::error!(error = %e, "the metrics endpoint stopped");
            }
        });
    }
    let announce = |what: &str| -> anyhow::Result<()> {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{what} listening on {}", listener.local_addr()?)?;
        Ok(out.flush()?)
    };
    match args.service {
        Service::Simulation => {
            let config = actuate_simulation::Config {
                scenarios: Some(args.scenarios),
                policy_addr: args.policy,
                ..Default::default()
            };
            announce("simulation")?;
            actuate_simulation::serve(listener, config, shutdown).await?;
        }
        Service::Policy => {
            let store = actuate_store::Store::open_read_only(&db)
                .await
                .with_context(|| format!("opening {}", db.display()))?;
            let config = actuate_policy::Config {
                store: Some(store),
                data_dir: args.data,
                ..Default::default()
            };
            announce("policy")?;
            actuate_policy::serve(listener, config, shutdown).await?;
        }
        Service::Training => {
            let store = actuate_store::Store::open(&db)
                .await
                .with_context(|| format!("opening {}", db.display()))?;
            let jobs = actuate_training::Jobs::new(
                store,
                actuate_training::JobsConfig {
                    data_dir: args.data,
                    scenarios: args.scenarios,
                    ..Default::default()
                },
            );
            let resumed = jobs.recover().await?;
            announce(&format!("training ({resumed} jobs resumed)"))?;
            actuate_training::serve(listener, jobs, shutdown).await?;
        }
        Service::Gateway => {
            let peer = |addr: Option<String>, flag: &str| {
                addr.ok_or_else(|| {
                    anyhow::anyhow!("--{flag}: the gateway needs the {flag} service's address")
                })
            };
            let addrs = actuate_gateway::PeerAddrs {
                simulation: peer(args.simulation, "simulation")?,
                policy: peer(args.policy, "policy")?,
                training: peer(args.training, "training")?,
                vision: peer(args.vision, "vision")?,
            };
            let state = actuate_gateway::AppState {
                peers: actuate_gateway::Peers::lazy(&addrs).map_err(anyhow::Error::msg)?,
                token: args.token,
                limits: Default::default(),
            };
            announce("gateway")?;
            actuate_gateway::serve(listener, state, shutdown).await?;
        }
        Service::Vision => {
            let config = actuate_vision_service::Config {
                scenarios: Some(args.scenarios),
                ..Default::default()
            };
            announce("vision")?;
            actuate_vision_service::serve(listener, config, shutdown).await?;
        }
    }
    Ok(())
}
