//! The gateway: Actuate's REST API under `/api/v1`, a client of the four gRPC services.
//!
//! - Every route is an axum handler annotated for OpenAPI; the document at
//!   `/api/v1/openapi.json` is generated from them (utoipa), so it cannot drift.
//! - Errors are JSON `{code, message, field}` with the status of the one mapping in
//!   `actuate_proto::error`; a service's gRPC status comes back as the same body.
//! - Mutating routes (POST, DELETE) need `Authorization: Bearer <token>` when a token is set.
//! - Bodies over [`Limits::max_body_bytes`] are refused with 413.
//! - Job progress streams as Server-Sent Events.
//! - Every request has a span and an id (`x-request-id`, taken or made, sent back and on to
//!   the services), and is counted and timed in the process's Prometheus registry, served at
//!   `/metrics`; `/readyz` is 200 only while the four services answer their health checks.

mod auth;
mod error;
mod extract;
mod observe;
mod routes;

use actuate_proto::policy::v1::policy_client::PolicyClient;
use actuate_proto::sim::v1::simulation_client::SimulationClient;
use actuate_proto::telemetry::{PeerChannel, peer_channel};
use actuate_proto::tonic::transport::{Channel, Endpoint};
use actuate_proto::training::v1::training_client::TrainingClient;
use actuate_proto::vision::v1::vision_client::VisionClient;
use axum::Router;
use tokio::net::TcpListener;

pub use error::AppError;
pub use observe::serve_metrics;

/// gRPC clients of the services behind the gateway; every call carries the request id of
/// the HTTP request it serves.
#[derive(Clone)]
pub struct Peers {
    /// Simulation.
    pub simulation: SimulationClient<PeerChannel>,
    /// Policy.
    pub policy: PolicyClient<PeerChannel>,
    /// Training.
    pub training: TrainingClient<PeerChannel>,
    /// Vision.
    pub vision: VisionClient<PeerChannel>,
    /// The four channels by service name, for `/readyz`'s health checks.
    pub channels: Vec<(&'static str, Channel)>,
}

/// Where the services are (`http://host:port` each).
#[derive(Debug, Clone)]
pub struct PeerAddrs {
    /// Simulation.
    pub simulation: String,
    /// Policy.
    pub policy: String,
    /// Training.
    pub training: String,
    /// Vision.
    pub vision: String,
}

impl Peers {
    /// Clients for `addrs`; connections are made on first use, so the gateway starts before
    /// (or without) its peers and reports 503 for one that is down.
    pub fn lazy(addrs: &PeerAddrs) -> Result<Self, String> {
        let channel = |addr: &str| {
            Endpoint::from_shared(addr.to_string())
                .map(|e| e.connect_lazy())
                .map_err(|e| format!("{addr}: {e}"))
        };
        let big = 64 << 20;
        let (simulation, policy, training, vision) = (
            channel(&addrs.simulation)?,
            channel(&addrs.policy)?,
            channel(&addrs.training)?,
            channel(&addrs.vision)?,
        );
        Ok(Self {
            simulation: SimulationClient::new(peer_channel(simulation.clone()))
                .max_decoding_message_size(big),
            policy: PolicyClient::new(peer_channel(policy.clone())).max_decoding_message_size(big),
            training: TrainingClient::new(peer_channel(training.clone()))
                .max_decoding_message_size(big),
            vision: VisionClient::new(peer_channel(vision.clone())).max_decoding_message_size(big),
            channels: vec![
                ("simulation", simulation),
                ("policy", policy),
                ("training", training),
                ("vision", vision),
            ],
        })
    }
}

/// Limits of the REST API.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Largest request body, bytes (413 beyond).
    pub max_body_bytes: usize,
    /// Largest page of runs.
    pub max_page: u32,
    /// Points per metric series when a request does not say (server-side downsampling).
    pub default_max_points: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_body_bytes: 8 << 20,
            max_page: 1000,
            default_max_points: 500,
        }
    }
}

/// What every handler sees.
#[derive(Clone)]
pub struct AppState {
    /// The services.
    pub peers: Peers,
    /// Bearer token required on mutating routes; `None` leaves them open.
    pub token: Option<String>,
    /// Limits.
    pub limits: Limits,
}

/// The gateway's router: `/`, `/healthz`, `/readyz`, `/metrics` and the API under `/api/v1`.
pub fn app(state: AppState) -> Router {
    // The registry takes the metrics from the first request on.
    actuate_proto::telemetry::metrics();
    routes::router(state)
}

/// Serves `app(state)` on `listener` until `shutdown`, with `TCP_NODELAY` on every
/// connection (as the gRPC servers: replies are not held back for the peer's delayed ACK).
pub async fn serve(
    listener: TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use axum::serve::ListenerExt;
    let listener = listener.tap_io(|tcp| {
        // Failing to set it costs latency, not correctness.
        let _ = tcp.set_nodelay(true);
    });
    axum::serve(listener, app(state))
        .with_graceful_shutdown(shutdown)
        .await
}

/// The OpenAPI document, as served at `/api/v1/openapi.json`.
pub fn openapi() -> serde_json::Value {
    routes::openapi()
}
