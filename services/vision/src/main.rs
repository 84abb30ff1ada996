//! `actuate-vision-service --listen ADDR`: the vision service alone.

use std::path::PathBuf;

use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50054")]
    listen: String,
    /// Directory of named scenarios.
    #[arg(long, default_value = "configs")]
    scenarios: PathBuf,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let listener = tokio::net::TcpListener::bind(&args.listen).await?;
    eprintln!("vision service on {}", listener.local_addr()?);
    let config = actuate_vision_service::Config {
        scenarios: Some(args.scenarios),
        ..Default::default()
    };
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    actuate_vision_service::serve(listener, config, shutdown).await?;
    Ok(())
}
