//! `actuate up`: the four services and the gateway in one process, on one data directory.
//! The services listen on loopback ports of their own (picked free); the gateway on
//! `--bind`. Jobs a previous `up` left running resume.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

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
    #[arg(long, env = "ACTUATE_TOKEN")]
    token: Option<String>,
    /// Leave mutating routes open (no token).
    #[arg(long, conflicts_with = "token")]
    no_auth: bool,
}

/// A random token: 32 hex digits from the OS's randomness.
fn new_token() -> anyhow::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("reading /dev/urandom for a token")?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

pub fn run(args: UpArgs) -> anyhow::Result<()> {
    set_candle_threads(1);
    tokio::runtime::Runtime::new()?.block_on(up(args))
}

/// Where and how to start the platform.
pub struct PlatformOptions {
    /// Data directory.
    pub data: PathBuf,
    /// Scenario files.
    pub scenarios: PathBuf,
    /// The gateway's address.
    pub bind: String,
    /// Bearer token (None: open).
    pub token: Option<String>,
}

/// A started platform: the services and the gateway run as tasks of the current runtime.
pub struct Platform {
    /// The gateway, `http://host:port`.
    pub url: String,
    /// The services' addresses.
    pub addrs: actuate_gateway::PeerAddrs,
    /// The records.
    pub store: actuate_store::Store,
    /// Jobs resumed from an earlier run.
    pub resumed: usize,
    tasks: tokio::task::JoinSet<anyhow::Result<()>>,
}

impl Platform {
    /// Waits until a service stops (an error) or ctrl-c.
    pub async fn run_until_stopped(mut self) -> anyhow::Result<()> {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => Ok(()),
            Some(r) = self.tasks.join_next() => r?.and(Err(anyhow::anyhow!("a service stopped"))),
        }
    }
}

/// Starts the four services on loopback ports and the gateway on `o.bind`.
pub async fn start(o: &PlatformOptions) -> anyhow::Result<Platform> {
    let db = o.data.join("actuate.db");
    let store = actuate_store::Store::open(&db)
        .await
        .with_context(|| format!("opening {}", db.display()))?;
    let loopback = || tokio::net::TcpListener::bind("127.0.0.1:0");
    let (sim, policy, training, vision) = (
        loopback().await?,
        loopback().await?,
        loopback().await?,
        loopback().await?,
    );
    let url = |l: &tokio::net::TcpListener| l.local_addr().map(|a| format!("http://{a}"));
    let addrs = actuate_gateway::PeerAddrs {
        simulation: url(&sim)?,
        policy: url(&policy)?,
        training: url(&training)?,
        vision: url(&vision)?,
    };
    let never = std::future::pending::<()>;
    let sim_config = actuate_simulation::Config {
        scenarios: Some(o.scenarios.clone()),
        policy_addr: Some(addrs.policy.clone()),
        ..Default::default()
    };
    let policy_config = actuate_policy::Config {
        store: Some(store.clone()),
        data_dir: o.data.clone(),
        ..Default::default()
    };
    let jobs = actuate_training::Jobs::new(
        store.clone(),
        actuate_training::JobsConfig {
            data_dir: o.data.clone(),
            scenarios: o.scenarios.clone(),
            ..Default::default()
        },
    );
    let resumed = jobs.recover().await?;
    let vision_config = actuate_vision_service::Config {
        scenarios: Some(o.scenarios.clone()),
        ..Default::default()
    };
    let gateway = tokio::net::TcpListener::bind(&o.bind)
        .await
        .with_context(|| format!("--bind {}", o.bind))?;
    let gateway_url = format!("http://{}", gateway.local_addr()?);
    let state = actuate_gateway::AppState {
        peers: actuate_gateway::Peers::lazy(&addrs).map_err(anyhow::Error::msg)?,
        token: o.token.clone(),
        limits: Default::default(),
    };
    let mut tasks = tokio::task::JoinSet::new();
    tasks.spawn(async move { Ok(actuate_simulation::serve(sim, sim_config, never()).await?) });
    tasks.spawn(async move { Ok(actuate_policy::serve(policy, policy_config, never()).await?) });
    tasks.spawn(async move { Ok(actuate_training::serve(training, jobs, never()).await?) });
    tasks.spawn(
        async move { Ok(actuate_vision_service::serve(vision, vision_config, never()).await?) },
    );
    tasks.spawn(async move { Ok(actuate_gateway::serve(gateway, state, never()).await?) });
    Ok(Platform {
        url: gateway_url,
        addrs,
        store,
        resumed,
        tasks,
    })
}

async fn up(args: UpArgs) -> anyhow::Result<()> {
    let token = match (&args.token, args.no_auth) {
        (Some(t), _) => Some(t.clone()),
        (None, true) => None,
        (None, false) => Some(new_token()?),
    };
    let platform = start(&PlatformOptions {
        data: args.data.clone(),
        scenarios: args.scenarios,
        bind: args.bind,
        token: token.clone(),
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
