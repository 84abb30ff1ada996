//! The whole of Actuate in one process: the four gRPC services, each on a loopback port of
//! its own (picked free), and the REST gateway on the address asked for, over one data
//! directory; jobs a previous start left running resume. `actuate up`, `actuate bench
//! platform` and the end-to-end tests all start it so.

use std::path::PathBuf;

use anyhow::Context;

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
    /// The gateway's limits (body size, page size, points per series).
    pub limits: actuate_gateway::Limits,
}

/// A started platform: the services and the gateway run as tasks of the current runtime;
/// dropping it stops them.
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
    /// Each service's stop signal (dropped with the platform, which stops them all).
    stops: Vec<(&'static str, tokio::sync::oneshot::Sender<()>)>,
}

impl Platform {
    /// Stops service `name` (`simulation`, `policy`, `training`, `vision` or `gateway`)
    /// gracefully: it takes no new connection, finishes the calls in flight and closes.
    /// Returns whether there was such a running service.
    pub fn stop(&mut self, name: &str) -> bool {
        match self.stops.iter().position(|(n, _)| *n == name) {
            Some(i) => self.stops.remove(i).1.send(()).is_ok(),
            None => false,
        }
    }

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
    // Each service stops when its sender sends or is dropped.
    let mut stops = Vec::new();
    let mut stop_signal = |name: &'static str| {
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        stops.push((name, tx));
        async move {
            let _ = rx.await;
        }
    };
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
        limits: o.limits.clone(),
    };
    let mut tasks = tokio::task::JoinSet::new();
    let stop = stop_signal("simulation");
    tasks.spawn(async move { Ok(actuate_simulation::serve(sim, sim_config, stop).await?) });
    let stop = stop_signal("policy");
    tasks.spawn(async move { Ok(actuate_policy::serve(policy, policy_config, stop).await?) });
    let stop = stop_signal("training");
    tasks.spawn(async move { Ok(actuate_training::serve(training, jobs, stop).await?) });
    let stop = stop_signal("vision");
    tasks.spawn(
        async move { Ok(actuate_vision_service::serve(vision, vision_config, stop).await?) },
    );
    let stop = stop_signal("gateway");
    tasks.spawn(async move { Ok(actuate_gateway::serve(gateway, state, stop).await?) });
    Ok(Platform {
        url: gateway_url,
        addrs,
        store,
        resumed,
        tasks,
        stops,
    })
}
