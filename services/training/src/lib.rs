//! The training service (`actuate.training.v1.Training`): submit, list, watch and cancel
//! training jobs; their metrics, checkpoints and evaluations, from the store.
//!
//! The queue itself is [`Jobs`]; the tonic service is a thin adapter over it and the store.

mod convert;
pub mod jobs;
mod service;
mod tables;

use std::future::Future;

use actuate_proto::training::v1::training_server::TrainingServer;
use tokio::net::TcpListener;

pub use jobs::{JobEvent, JobSpec, Jobs, JobsConfig};
pub use service::TrainingService;

/// The tonic service over `jobs`.
pub fn service(jobs: Jobs) -> TrainingServer<TrainingService> {
    TrainingServer::new(TrainingService::new(jobs))
        .max_decoding_message_size(16 << 20)
        .max_encoding_message_size(64 << 20)
}

/// Serves the training service (with health and reflection) on `listener` until `shutdown`.
/// Call [`Jobs::recover`] first to resume what a previous process left.
pub async fn serve(
    listener: TcpListener,
    jobs: Jobs,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), actuate_proto::tonic::transport::Error> {
    actuate_proto::grpc::serve(listener, service(jobs), shutdown).await
}
