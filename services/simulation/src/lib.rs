//! The simulation service (`actuate.sim.v1.Simulation`): the environments of
//! `actuate-tasks` for outside clients — create an env of `num_envs` copies, reset, step all
//! copies in one call, render PNG frames, stream whole episodes driven by a baseline
//! controller or a policy of the policy service.
//!
//! Live envs have ids, expire after an idle timeout and are capped in number and size
//! ([`Limits`]). Stepping runs on tokio's blocking pool, so slow physics never stalls the
//! server's reactor.

mod convert;
mod service;

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use actuate_proto::sim::v1::simulation_server::SimulationServer;
use tokio::net::TcpListener;

pub use service::SimulationService;

/// What the service allows.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Envs alive at once (RESOURCE_EXHAUSTED beyond).
    pub max_envs: usize,
    /// Copies in one env (`num_envs`).
    pub max_num_envs: u32,
    /// An env not used for this long is closed.
    pub idle_timeout: Duration,
    /// Largest frame side, pixels.
    pub max_frame_side: u32,
    /// Most steps one streamed episode may run.
    pub max_stream_steps: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_envs: 64,
            max_num_envs: 256,
            idle_timeout: Duration::from_secs(600),
            max_frame_side: 4096,
            max_stream_steps: 100_000,
        }
    }
}

/// How to build the service.
#[derive(Debug, Clone, Default)]
pub struct Config {
    /// Limits on live envs.
    pub limits: Limits,
    /// Directory of named scenario files (`configs/`).
    pub scenarios: Option<PathBuf>,
    /// The policy service, for episodes driven by a loaded policy (`http://host:port`).
    pub policy_addr: Option<String>,
}

/// The tonic service for `config`, for adding to a server of one's own.
pub fn service(config: Config) -> SimulationServer<SimulationService> {
    SimulationServer::new(SimulationService::new(config))
        .max_decoding_message_size(64 << 20)
        .max_encoding_message_size(64 << 20)
}

/// Serves the simulation service (with health and reflection) on `listener` until
/// `shutdown` resolves, closing idle envs in the background.
pub async fn serve(
    listener: TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), actuate_proto::tonic::transport::Error> {
    let svc = SimulationService::new(config);
    let sweeper = svc.clone();
    let every = (svc.limits().idle_timeout / 4).max(Duration::from_millis(100));
    let sweep = tokio::spawn(async move {
        let mut tick = tokio::time::interval(every);
        loop {
            tick.tick().await;
            sweeper.close_idle();
        }
    });
    let server = SimulationServer::new(svc)
        .max_decoding_message_size(64 << 20)
        .max_encoding_message_size(64 << 20);
    let result = actuate_proto::grpc::serve(listener, server, shutdown).await;
    sweep.abort();
    result
}
