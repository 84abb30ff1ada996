//! `actuate-policy --listen ADDR [--data DIR]`: the policy service alone.

use std::path::PathBuf;

use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50052")]
    listen: String,
    /// Data directory (its actuate.db is opened read-only to load checkpoints by id).
    #[arg(long)]
    data: Option<PathBuf>,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let mut config = actuate_policy::Config::default();
    if let Some(dir) = args.data {
        config.store = Some(actuate_store::Store::open_read_only(&dir.join("actuate.db")).await?);
        config.data_dir = dir;
    }
    let listener = tokio::net::TcpListener::bind(&args.listen).await?;
    eprintln!("policy service on {}", listener.local_addr()?);
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    actuate_policy::serve(listener, config, shutdown).await?;
    Ok(())
}
