//! The policy service (`actuate.policy.v1.Policy`): checkpoints loaded in memory, answering
//! batches of observations with the deterministic policy's actions.
//!
//! Each loaded policy keeps its network and the env its observation encoder samples from (S3
//! padding) behind one lock. A call of a few observations that finds the policy idle is
//! answered at once on the caller's thread; calls that find it busy queue for the policy's
//! own thread, which takes every request waiting, up to [`Config::max_batch`] observations,
//! and runs them through the network as one batch (see `batcher.rs` for why both).
//!
//! A checkpoint named by its store id is verified first: its files must still hash to the
//! sha256 the store recorded, and its manifest's observation and action contract must match
//! the env its scenario builds.

mod batcher;
mod convert;
mod service;

use std::future::Future;
use std::path::PathBuf;

use actuate_proto::policy::v1::policy_server::PolicyServer;
use actuate_store::Store;
use tokio::net::TcpListener;

pub use service::PolicyService;

/// How to build the service.
#[derive(Debug, Clone)]
pub struct Config {
    /// The records, to load checkpoints by id (paths work without).
    pub store: Option<Store>,
    /// Where relative checkpoint paths of the store lie.
    pub data_dir: PathBuf,
    /// Most observations one batch holds.
    pub max_batch: usize,
    /// Most policies loaded at once.
    pub max_policies: usize,
    /// Most observations one Act call may carry.
    pub max_request_observations: usize,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            store: None,
            data_dir: PathBuf::from("."),
            max_batch: 256,
            max_policies: 16,
            max_request_observations: 4096,
        }
    }
}

/// The tonic service for `config`.
pub fn service(config: Config) -> PolicyServer<PolicyService> {
    PolicyServer::new(PolicyService::new(config))
        .max_decoding_message_size(64 << 20)
        .max_encoding_message_size(64 << 20)
}

/// Serves the policy service (with health and reflection) on `listener` until `shutdown`.
pub async fn serve(
    listener: TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), actuate_proto::tonic::transport::Error> {
    actuate_proto::grpc::serve(listener, service(config), shutdown).await
}
