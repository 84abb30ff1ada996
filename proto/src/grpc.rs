//! What every Actuate gRPC server carries besides its own service: the standard health
//! service (`grpc.health.v1.Health`) and server reflection over [`FILE_DESCRIPTOR_SET`], so
//! `grpcurl` and health probes work against any of them, and a span, a log line and metrics
//! per call ([`crate::telemetry::GrpcTelemetryLayer`]).

use std::convert::Infallible;
use std::future::Future;

use tokio::net::TcpListener;
use tonic::body::Body;
use tonic::server::NamedService;
use tonic::transport::Server;
use tonic::transport::server::TcpIncoming;
use tonic_health::server::HealthReporter;
use tonic_reflection::server::v1::{ServerReflection, ServerReflectionServer};

use crate::FILE_DESCRIPTOR_SET;

/// Serves `service` with health (reported serving) and reflection on `listener` until
/// `shutdown` resolves; in-flight calls finish first. Accepted connections have
/// `TCP_NODELAY`: without it a reply of several segments waits out the peer's delayed ACK
/// (40 ms on Linux), which a batched Step of 64 copies hit on every call.
pub async fn serve<S>(
    listener: TcpListener,
    service: S,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), tonic::transport::Error>
where
    S: tower_service::Service<
            http::Request<Body>,
            Response = http::Response<Body>,
            Error = Infallible,
        > + NamedService
        + Clone
        + Send
        + Sync
        + 'static,
    S::Future: Send + 'static,
{
    // The registry takes the metrics from the first call on.
    crate::telemetry::metrics();
    let (reporter, health) = health();
    reporter.set_serving::<S>().await;
    Server::builder()
        .layer(crate::telemetry::GrpcTelemetryLayer)
        .add_service(health)
        .add_service(reflection())
        .add_service(service)
        .serve_with_incoming_shutdown(
            TcpIncoming::from(listener).with_nodelay(Some(true)),
            shutdown,
        )
        .await
}

/// `f` on tokio's blocking pool (simulation, detection: work that would stall the reactor),
/// in the caller's span; a panic in it becomes an internal error "while `what`", logged.
pub async fn blocking<T: Send + 'static>(
    what: &'static str,
    f: impl FnOnce() -> Result<T, crate::ServiceError> + Send + 'static,
) -> Result<T, crate::ServiceError> {
    let span = tracing::Span::current();
    tokio::task::spawn_blocking(move || span.in_scope(f))
        .await
        .map_err(|e| {
            tracing::error!(error = %e, "{what} panicked");
            crate::ServiceError::internal(what)
        })?
}

/// The reflection service for every Actuate proto (and the health proto).
pub fn reflection() -> ServerReflectionServer<impl ServerReflection> {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()
        .expect("the descriptor set compiled by build.rs is valid")
}

/// A health service and its reporter; the server marks its service serving once it is.
pub fn health() -> (
    HealthReporter,
    tonic_health::pb::health_server::HealthServer<impl tonic_health::pb::health_server::Health>,
) {
    tonic_health::server::health_reporter()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_builds_from_the_descriptor_set_of_every_service() {
        let _ = reflection();
        let _ = health();
        for package in [
            "actuate.common.v1",
            "actuate.sim.v1",
            "actuate.policy.v1",
            "actuate.training.v1",
            "actuate.vision.v1",
        ] {
            let found = FILE_DESCRIPTOR_SET
                .windows(package.len())
                .any(|w| w == package.as_bytes());
            assert!(found, "{package} is not in the descriptor set");
        }
    }
}
