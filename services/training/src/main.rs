//! `actuate-training --listen ADDR --data DIR`: the training service alone (the one writer
//! of the store).

use std::path::PathBuf;

use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50053")]
    listen: String,
    /// Data directory: actuate.db and the runs' checkpoints.
    #[arg(long, default_value = "actuate-data")]
    data: PathBuf,
    /// Directory of the scenario files configs name.
    #[arg(long, default_value = "configs")]
    scenarios: PathBuf,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let store = actuate_store::Store::open(&args.data.join("actuate.db")).await?;
    let config = actuate_training::JobsConfig {
        data_dir: args.data,
        scenarios: args.scenarios,
        ..Default::default()
    };
    let jobs = actuate_training::Jobs::new(store, config);
    let resumed = jobs.recover().await?;
    let listener = tokio::net::TcpListener::bind(&args.listen).await?;
    eprintln!(
        "training service on {} ({resumed} jobs resumed)",
        listener.local_addr()?
    );
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    actuate_training::serve(listener, jobs, shutdown).await?;
    Ok(())
}
