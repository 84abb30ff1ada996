//! A whole Actuate in one process for end-to-end tests: the four services and the gateway,
//! each on its own `127.0.0.1:0` port, on a fresh data directory.

use actuate_gateway::{AppState, PeerAddrs, Peers};
use actuate_store::Store;
use tokio::net::TcpListener;

/// The bearer token of [`Platform`]s.
pub const TOKEN: &str = "e2e-token";

/// A running platform; the data directory goes when it is dropped.
pub struct Platform {
    /// The gateway, `http://127.0.0.1:PORT`.
    pub url: String,
    /// The services' addresses.
    pub addrs: PeerAddrs,
    /// The records (the same database the services use).
    pub store: Store,
    /// The data directory.
    pub data: tempfile::TempDir,
}

async fn listener() -> (TcpListener, String) {
    let l = TcpListener::bind("127.0.0.1:0").await.expect("a free port");
    let url = format!("http://{}", l.local_addr().expect("bound"));
    (l, url)
}

/// Starts everything; the gateway's body limit is `max_body_bytes`.
pub async fn start(max_body_bytes: usize) -> Platform {
    let data = tempfile::tempdir().expect("a temporary directory");
    let store = Store::open(&data.path().join("actuate.db"))
        .await
        .expect("the store");
    let scenarios = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs"));
    let (sim, sim_url) = listener().await;
    let (policy, policy_url) = listener().await;
    let (training, training_url) = listener().await;
    let (vision, vision_url) = listener().await;
    let (gateway, url) = listener().await;
    let addrs = PeerAddrs {
        simulation: sim_url,
        policy: policy_url.clone(),
        training: training_url,
        vision: vision_url,
    };
    let never = std::future::pending::<()>;
    tokio::spawn(actuate_simulation::serve(
        sim,
        actuate_simulation::Config {
            scenarios: Some(scenarios.clone()),
            policy_addr: Some(policy_url),
            ..Default::default()
        },
        never(),
    ));
    tokio::spawn(actuate_policy::serve(
        policy,
        actuate_policy::Config {
            store: Some(store.clone()),
            data_dir: data.path().to_path_buf(),
            ..Default::default()
        },
        never(),
    ));
    let jobs = actuate_training::Jobs::new(
        store.clone(),
        actuate_training::JobsConfig {
            data_dir: data.path().to_path_buf(),
            scenarios: scenarios.clone(),
            ..Default::default()
        },
    );
    tokio::spawn(actuate_training::serve(training, jobs, never()));
    tokio::spawn(actuate_vision_service::serve(
        vision,
        actuate_vision_service::Config {
            scenarios: Some(scenarios),
            ..Default::default()
        },
        never(),
    ));
    let state = AppState {
        peers: Peers::lazy(&addrs).expect("valid addresses"),
        token: Some(TOKEN.into()),
        limits: actuate_gateway::Limits {
            max_body_bytes,
            ..Default::default()
        },
    };
    tokio::spawn(actuate_gateway::serve(gateway, state, never()));
    Platform {
        url,
        addrs,
        store,
        data,
    }
}
