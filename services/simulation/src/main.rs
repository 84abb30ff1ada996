//! `actuate-simulation --listen ADDR`: the simulation service alone.

use std::path::PathBuf;

use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50051")]
    listen: String,
    /// Directory of named scenarios.
    #[arg(long, default_value = "configs")]
    scenarios: PathBuf,
    /// The policy service, for policy-driven episodes.
    #[arg(long)]
    policy: Option<String>,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let listener = tokio::net::TcpListener::bind(&args.listen).await?;
    eprintln!("simulation service on {}", listener.local_addr()?);
    let config = actuate_simulation::Config {
        scenarios: Some(args.scenarios),
        policy_addr: args.policy,
        ..Default::default()
    };
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    actuate_simulation::serve(listener, config, shutdown).await?;
    Ok(())
}
