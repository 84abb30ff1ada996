//! `actuate serve <service>`: one service alone, for compose or a separate machine.

use std::path::PathBuf;

use anyhow::Context;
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
    /// The policy service's address (`http://host:port`), for the simulation service's
    /// policy-driven episodes.
    #[arg(long)]
    policy: Option<String>,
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
    }
    Ok(())
}
