//! `actuate up`: the four services and the gateway in one process, on one data directory
//! (`actuate_platform::start`); prints the URL and the token.

use std::path::PathBuf;

use actuate_platform::{PlatformOptions, start};
use clap::Args;
use clap::builder::NonEmptyStringValueParser;

use crate::train::set_candle_threads;

/// Flags of `actuate up`.
#[derive(Args)]
pub struct UpArgs {
    /// Data directory: actuate.db and the runs' checkpoints.
    #[arg(long, default_value = "actuate-data")]
    data: PathBuf,
    /// Address of the gateway (REST).
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: String,
    /// Directory of the scenario files configs and requests name.
    #[arg(long, default_value = "configs")]
    scenarios: PathBuf,
    /// Bearer token for mutating routes (default: a new random one, printed).
    #[arg(long, env = "ACTUATE_TOKEN", value_parser = NonEmptyStringValueParser::new())]
    token: Option<String>,
    /// Leave mutating routes open (no token).
    #[arg(long, conflicts_with = "token")]
    no_auth: bool,
}

/// A random token: 32 hex digits from `rand`'s thread generator (ChaCha, seeded by the OS).
fn new_token() -> String {
    let bytes: [u8; 16] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

pub fn run(args: UpArgs) -> anyhow::Result<()> {
    set_candle_threads(1);
    tokio::runtime::Runtime::new()?.block_on(up(args))
}

async fn up(args: UpArgs) -> anyhow::Result<()> {
    let token = match (&args.token, args.no_auth) {
        (Some(t), _) => Some(t.clone()),
        (None, true) => None,
        (None, false) => Some(new_token()),
    };
    let platform = start(&PlatformOptions {
        data: args.data.clone(),
        scenarios: args.scenarios,
        bind: args.bind,
        token: token.clone(),
        limits: Default::default(),
    })
    .await?;
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "actuate listening on {}", platform.url)?;
        match &token {
            Some(t) => writeln!(out, "token {t}")?,
            None => writeln!(out, "token none (mutating routes are open)")?,
        }
        writeln!(
            out,
            "data {} ({} jobs resumed)",
            args.data.display(),
            platform.resumed
        )?;
        out.flush()?;
    }
    platform.run_until_stopped().await
}
