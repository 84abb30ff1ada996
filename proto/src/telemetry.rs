//! What every Actuate process shares to be operated: logs and spans ([`init_logging`]:
//! `RUST_LOG` levels, text or JSON lines), the request id carried from the gateway through
//! every gRPC call it makes ([`REQUEST_ID_HEADER`], [`PropagateRequestId`]), a span and
//! metrics per RPC ([`GrpcTelemetryLayer`]), and the Prometheus registry every metric of the
//! process goes to ([`metrics`]).
//!
//! Metrics are named `actuate_<what>_<unit>`:
//!
//! | metric | kind | labels |
//! | --- | --- | --- |
//! | `actuate_http_requests_total`, `actuate_http_request_duration_seconds` | counter, histogram | `method`, `route`, `status` |
//! | `actuate_http_requests_in_flight` | gauge | |
//! | `actuate_rpc_requests_total`, `actuate_rpc_duration_seconds` | counter, histogram | `service`, `method`, `code` |
//! | `actuate_rpc_in_flight` | gauge | |
//! | `actuate_training_jobs` | gauge | `state` (`queued`, `running`) |
//! | `actuate_training_env_steps_per_second` | gauge | (the running jobs' sum; each run's own is in its metrics) |
//! | `actuate_training_env_steps_total` | counter | |
//! | `actuate_sim_live_envs`, `actuate_sim_env_steps_total` | gauge, counter | |
//! | `actuate_policy_loaded`, `actuate_policy_act_batch_size` | gauge, histogram | |
//!
//! Labels take only known values: an RPC to an unknown service or method is counted as
//! `(unknown)`, an HTTP method outside the standard ones as `OTHER`, an unrouted path as
//! `(unmatched)`.
//!
//! A process has one registry: in `actuate up` the gateway's `/metrics` shows every service;
//! a service run alone (`actuate serve <service> --metrics-listen ADDR`, served by the
//! gateway crate's `serve_metrics`) shows its own.

use std::future::Future;
use std::pin::Pin;
use std::sync::OnceLock;
use std::task::{Context, Poll};
use std::time::Instant;

use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use tonic::metadata::MetadataValue;
use tonic::service::Interceptor;
use tracing::Instrument;

/// The header (HTTP) and metadata key (gRPC) that carries a request's id.
pub const REQUEST_ID_HEADER: &str = "x-request-id";

/// Longest request id taken from a client; a longer one is replaced by a fresh id.
pub const MAX_REQUEST_ID_LEN: usize = 128;

tokio::task_local! {
    static REQUEST_ID: String;
}

/// The id of the request this task serves, if it serves one.
pub fn current_request_id() -> Option<String> {
    REQUEST_ID.try_with(String::clone).ok()
}

/// Runs `f` as the work of request `id`: gRPC calls made from it carry the id.
pub async fn with_request_id<F: Future>(id: String, f: F) -> F::Output {
    REQUEST_ID.scope(id, f).await
}

/// A client's id where it is a usable one (printable ASCII, at most
/// [`MAX_REQUEST_ID_LEN`] bytes), else a new one.
pub fn request_id_or_new(given: Option<&str>) -> String {
    match given {
        Some(id)
            if !id.is_empty()
                && id.len() <= MAX_REQUEST_ID_LEN
                && id.bytes().all(|b| b.is_ascii_graphic()) =>
        {
            id.to_string()
        }
        _ => new_request_id(),
    }
}

/// A new request id: 16 hex digits, unique within the process and unlikely to repeat across
/// processes (a per-process random start, then a counter).
pub fn new_request_id() -> String {
    use std::hash::BuildHasher;
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: OnceLock<AtomicU64> = OnceLock::new();
    let next = NEXT.get_or_init(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        AtomicU64::new(std::collections::hash_map::RandomState::new().hash_one(nanos))
    });
    format!("{:016x}", next.fetch_add(1, Ordering::Relaxed))
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LogFormat {
    /// Human-readable lines (the default).
    #[default]
    Text,
    /// One JSON object per line, its span fields included (for log collectors).
    Json,
}

impl std::str::FromStr for LogFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "text" => Ok(Self::Text),
            "json" => Ok(Self::Json),
            other => Err(format!("--log-format: `{other}` is not text or json")),
        }
    }
}

/// Installs the process's log subscriber on stderr: levels from `RUST_LOG` (default `info`),
/// lines in `format`. A second call (tests, several services in one process) keeps the first.
pub fn init_logging(format: LogFormat) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .with_span_list(true)
            .try_init(),
    };
}

/// Latency buckets, seconds: 0.5 ms to 10 s.
const SECONDS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

/// Act batch-size buckets, rows.
const ROWS: [f64; 9] = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0];

/// The process's Prometheus registry, installed as the `metrics` recorder on first use (every
/// server calls it as it starts: a metric recorded before goes nowhere); its `render()` is
/// the text of `GET /metrics`. Where another recorder was installed first (an
/// embedding program's), the registry stays empty and says so in the log.
pub fn metrics() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let builder = PrometheusBuilder::new()
            .set_buckets(&SECONDS)
            .and_then(|b| {
                b.set_buckets_for_metric(
                    Matcher::Full("actuate_policy_act_batch_size".into()),
                    &ROWS,
                )
            })
            .expect("the buckets are not empty");
        let recorder = builder.build_recorder();
        let handle = recorder.handle();
        if metrics::set_global_recorder(recorder).is_err() {
            tracing::warn!("another metrics recorder is installed; /metrics stays empty");
        }
        describe();
        handle
    })
}

fn describe() {
    use metrics::{Unit, describe_counter, describe_gauge, describe_histogram};
    describe_counter!(
        "actuate_http_requests_total",
        "HTTP requests answered by the gateway"
    );
    describe_histogram!(
        "actuate_http_request_duration_seconds",
        Unit::Seconds,
        "time to the response's head"
    );
    describe_gauge!(
        "actuate_http_requests_in_flight",
        "HTTP requests being answered"
    );
    describe_counter!("actuate_rpc_requests_total", "gRPC calls answered");
    describe_histogram!(
        "actuate_rpc_duration_seconds",
        Unit::Seconds,
        "time to the reply's head"
    );
    describe_gauge!("actuate_rpc_in_flight", "gRPC calls being answered");
    describe_gauge!("actuate_training_jobs", "training jobs by state");
    describe_gauge!(
        "actuate_training_env_steps_per_second",
        "env steps per second of a running job, at its last progress point"
    );
    describe_counter!(
        "actuate_training_env_steps_total",
        "env steps trained, all jobs"
    );
    describe_gauge!(
        "actuate_sim_live_envs",
        "envs open in the simulation service"
    );
    describe_counter!(
        "actuate_sim_env_steps_total",
        "env copies stepped by the simulation service"
    );
    describe_gauge!(
        "actuate_policy_loaded",
        "policies loaded in the policy service"
    );
    describe_histogram!(
        "actuate_policy_act_batch_size",
        "observation rows per forward pass of a policy"
    );
}

/// Adds a request id to every outgoing gRPC call: the id it was made with, else that of the
/// request the calling task serves (a client of the gateway, or of a service calling another).
#[derive(Debug, Clone, Default)]
pub struct PropagateRequestId(pub Option<String>);

impl Interceptor for PropagateRequestId {
    fn call(&mut self, mut req: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        let id = self.0.clone().or_else(current_request_id);
        if let Some(value) = id.and_then(|id| MetadataValue::try_from(id).ok()) {
            req.metadata_mut().insert(REQUEST_ID_HEADER, value);
        }
        Ok(req)
    }
}

/// A gRPC channel whose calls carry the request id.
pub type PeerChannel =
    tonic::service::interceptor::InterceptedService<tonic::transport::Channel, PropagateRequestId>;

/// `channel` with the request id of the calling task added to its calls.
pub fn peer_channel(channel: tonic::transport::Channel) -> PeerChannel {
    tonic::service::interceptor::InterceptedService::new(channel, PropagateRequestId(None))
}

/// `channel` with the id of the request served now added to its calls, wherever they are
/// made from (a spawned task, a blocking thread).
pub fn peer_channel_of_this_request(channel: tonic::transport::Channel) -> PeerChannel {
    tonic::service::interceptor::InterceptedService::new(
        channel,
        PropagateRequestId(current_request_id()),
    )
}

/// A tower layer for gRPC servers: a span per call (`rpc{service, method, request_id}`, the
/// id from the `x-request-id` metadata or made), the id available to the calls the handler
/// makes, a log line when it ends (health checks and reflection at debug), and the RPC
/// metrics.
#[derive(Debug, Clone, Copy, Default)]
pub struct GrpcTelemetryLayer;

impl<S> tower_layer::Layer<S> for GrpcTelemetryLayer {
    type Service = GrpcTelemetry<S>;

    fn layer(&self, inner: S) -> Self::Service {
        GrpcTelemetry { inner }
    }
}

/// The service of [`GrpcTelemetryLayer`].
#[derive(Debug, Clone)]
pub struct GrpcTelemetry<S> {
    inner: S,
}

impl<S, B, R> tower_service::Service<http::Request<B>> for GrpcTelemetry<S>
where
    S: tower_service::Service<http::Request<B>, Response = http::Response<R>>
        + Clone
        + Send
        + 'static,
    S::Future: Send + 'static,
    B: Send + 'static,
{
    type Response = http::Response<R>;
    type Error = S::Error;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, Self::Error>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, req: http::Request<B>) -> Self::Future {
        // The clone is ready (tower's rule): take it, leave the fresh clone for the next call.
        let clone = self.inner.clone();
        let mut inner = std::mem::replace(&mut self.inner, clone);
        let (service, method) = split_path(req.uri().path());
        let id = request_id_or_new(
            req.headers()
                .get(REQUEST_ID_HEADER)
                .and_then(|v| v.to_str().ok()),
        );
        let quiet = service.starts_with("grpc.");
        let span = tracing::info_span!("rpc", %service, %method, request_id = %id);
        Box::pin(
            async move {
                let _in_flight = InFlight::new("actuate_rpc_in_flight");
                let start = Instant::now();
                let result = with_request_id(id, inner.call(req)).await;
                let elapsed = start.elapsed();
                let code = match &result {
                    Ok(response) => grpc_code(response.headers()),
                    Err(_) => "transport",
                };
                // A path that names no service or method of ours is not a label of its own.
                let (service, method) = if code == "UNIMPLEMENTED" {
                    (UNKNOWN.to_string(), UNKNOWN.to_string())
                } else {
                    (service, method)
                };
                let labels = [
                    ("service", service),
                    ("method", method),
                    ("code", code.to_string()),
                ];
                metrics::counter!("actuate_rpc_requests_total", &labels).increment(1);
                metrics::histogram!("actuate_rpc_duration_seconds", &labels)
                    .record(elapsed.as_secs_f64());
                let ms = elapsed.as_secs_f64() * 1e3;
                if quiet {
                    tracing::debug!(code, elapsed_ms = ms, "rpc finished");
                } else {
                    tracing::info!(code, elapsed_ms = ms, "rpc finished");
                }
                result
            }
            .instrument(span),
        )
    }
}

/// The label of an RPC to a service or method the server does not have.
const UNKNOWN: &str = "(unknown)";

/// Counts one request in flight on gauge `name` while it lives: dropped when the request is
/// answered or abandoned (a client that goes away cancels the future; the count still falls).
pub struct InFlight(&'static str);

impl InFlight {
    /// One more in flight on `name`.
    pub fn new(name: &'static str) -> Self {
        metrics::gauge!(name).increment(1.0);
        Self(name)
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        metrics::gauge!(self.0).decrement(1.0);
    }
}

/// `/actuate.training.v1.Training/SubmitJob` → (`actuate.training.v1.Training`, `SubmitJob`).
fn split_path(path: &str) -> (String, String) {
    let path = path.trim_start_matches('/');
    match path.split_once('/') {
        Some((service, method)) => (service.to_string(), method.to_string()),
        None => (path.to_string(), String::new()),
    }
}

/// The gRPC status code of a reply's head: a refused call answers trailers-only, its
/// `grpc-status` in the headers; a reply without one is OK there (a stream that fails later
/// reports it in its trailers, after this is counted).
fn grpc_code(headers: &http::HeaderMap) -> &'static str {
    let code = headers
        .get("grpc-status")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<i32>().ok())
        .unwrap_or(0);
    code_name(tonic::Code::from_i32(code))
}

/// The canonical name of a gRPC code (`OK`, `INVALID_ARGUMENT`, …).
pub fn code_name(code: tonic::Code) -> &'static str {
    use tonic::Code::*;
    match code {
        Ok => "OK",
        Cancelled => "CANCELLED",
        Unknown => "UNKNOWN",
        InvalidArgument => "INVALID_ARGUMENT",
        DeadlineExceeded => "DEADLINE_EXCEEDED",
        NotFound => "NOT_FOUND",
        AlreadyExists => "ALREADY_EXISTS",
        PermissionDenied => "PERMISSION_DENIED",
        ResourceExhausted => "RESOURCE_EXHAUSTED",
        FailedPrecondition => "FAILED_PRECONDITION",
        Aborted => "ABORTED",
        OutOfRange => "OUT_OF_RANGE",
        Unimplemented => "UNIMPLEMENTED",
        Internal => "INTERNAL",
        Unavailable => "UNAVAILABLE",
        DataLoss => "DATA_LOSS",
        Unauthenticated => "UNAUTHENTICATED",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_ids_are_kept_when_usable_and_made_otherwise() {
        assert_eq!(request_id_or_new(Some("abc-123")), "abc-123");
        let made = request_id_or_new(None);
        assert_eq!(made.len(), 16);
        assert_ne!(made, request_id_or_new(None));
        assert_ne!(request_id_or_new(Some("has space")), "has space");
        let long = "x".repeat(MAX_REQUEST_ID_LEN + 1);
        assert_ne!(request_id_or_new(Some(&long)), long);
    }

    #[test]
    fn rpc_paths_and_codes_are_named() {
        assert_eq!(
            split_path("/actuate.training.v1.Training/SubmitJob"),
            ("actuate.training.v1.Training".into(), "SubmitJob".into())
        );
        let mut headers = http::HeaderMap::new();
        assert_eq!(grpc_code(&headers), "OK");
        headers.insert("grpc-status", "3".parse().unwrap());
        assert_eq!(grpc_code(&headers), "INVALID_ARGUMENT");
    }

    #[tokio::test]
    async fn the_request_id_travels_in_outgoing_metadata() {
        let req = with_request_id("r-1".into(), async {
            PropagateRequestId(None)
                .call(tonic::Request::new(()))
                .unwrap()
        })
        .await;
        assert_eq!(req.metadata().get(REQUEST_ID_HEADER).unwrap(), "r-1");
        let outside = PropagateRequestId(None)
            .call(tonic::Request::new(()))
            .unwrap();
        assert!(outside.metadata().get(REQUEST_ID_HEADER).is_none());
        let fixed = PropagateRequestId(Some("r-2".into()))
            .call(tonic::Request::new(()))
            .unwrap();
        assert_eq!(fixed.metadata().get(REQUEST_ID_HEADER).unwrap(), "r-2");
    }
}
