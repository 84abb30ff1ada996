//! What operators see of the gateway: a span, an id and metrics per request
//! ([`track`]), the Prometheus text at `/metrics`, `/readyz` from the four services' gRPC
//! health, and [`serve_metrics`], the scrape endpoint of a service run on its own.

use std::future::Future;
use std::time::{Duration, Instant};

use actuate_proto::telemetry::{
    InFlight, REQUEST_ID_HEADER, metrics, request_id_or_new, with_request_id,
};
use actuate_proto::tonic_health::pb::health_check_response::ServingStatus;
use actuate_proto::tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
use axum::Json;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;
use tracing::Instrument;

use crate::AppState;

/// The route a request matched, passed from [`mark_route`] to [`track`] in the response.
#[derive(Clone)]
struct RouteLabel(String);

/// Innermost, on the matched routes: hands the route's template (`/api/v1/runs/{id}`) to
/// [`track`], which sees the request before routing.
pub async fn mark_route(matched: MatchedPath, req: Request, next: Next) -> Response {
    let route = matched.as_str().to_string();
    let mut response = next.run(req).await;
    response.extensions_mut().insert(RouteLabel(route));
    response
}

/// Outermost: the request's id (its `x-request-id` where usable, else a new one; sent back
/// in the response and on to the services), a span `http{method, route, request_id}`, a log
/// line when it is answered, and the HTTP metrics by method, route and status.
pub async fn track(req: Request, next: Next) -> Response {
    let id = request_id_or_new(
        req.headers()
            .get(REQUEST_ID_HEADER)
            .and_then(|v| v.to_str().ok()),
    );
    let method = method_label(req.method());
    let span = tracing::info_span!(
        "http",
        %method,
        route = tracing::field::Empty,
        request_id = %id
    );
    let in_flight = InFlight::new("actuate_http_requests_in_flight");
    let start = Instant::now();
    let mut response = with_request_id(id.clone(), next.run(req))
        .instrument(span.clone())
        .await;
    drop(in_flight);
    let elapsed = start.elapsed();
    let route = response
        .extensions()
        .get::<RouteLabel>()
        .map_or_else(|| "(unmatched)".to_string(), |r| r.0.clone());
    let status = response.status().as_u16();
    span.record("route", route.as_str());
    let labels = [
        ("method", method),
        ("route", route),
        ("status", status.to_string()),
    ];
    metrics::counter!("actuate_http_requests_total", &labels).increment(1);
    metrics::histogram!("actuate_http_request_duration_seconds", &labels)
        .record(elapsed.as_secs_f64());
    span.in_scope(|| {
        let ms = elapsed.as_secs_f64() * 1e3;
        if status >= 500 {
            tracing::warn!(status, elapsed_ms = ms, "answered");
        } else {
            tracing::info!(status, elapsed_ms = ms, "answered");
        }
    });
    if let Ok(value) = HeaderValue::from_str(&id) {
        response.headers_mut().insert(REQUEST_ID_HEADER, value);
    }
    response
}

/// A request's method as a label: the standard ones by name, any other as `OTHER` (a client
/// could otherwise make a series per made-up method).
fn method_label(method: &axum::http::Method) -> String {
    use axum::http::Method;
    let known = [
        Method::GET,
        Method::POST,
        Method::PUT,
        Method::DELETE,
        Method::PATCH,
        Method::HEAD,
        Method::OPTIONS,
    ];
    if known.contains(method) {
        method.to_string()
    } else {
        "OTHER".into()
    }
}

/// `/metrics` and `/readyz`.
pub fn router() -> axum::Router<AppState> {
    axum::Router::new()
        .route("/metrics", get(|| async { prometheus_text() }))
        .route("/readyz", get(readyz))
}

/// The process's Prometheus text, with its content type.
fn prometheus_text() -> impl IntoResponse {
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        metrics().render(),
    )
}

/// How long `/readyz` waits for a service's health answer.
const HEALTH_TIMEOUT: Duration = Duration::from_secs(2);

/// The gRPC service each peer reports serving (`grpc.health.v1` by service name).
fn health_name(peer: &str) -> &'static str {
    match peer {
        "simulation" => "actuate.sim.v1.Simulation",
        "policy" => "actuate.policy.v1.Policy",
        "training" => "actuate.training.v1.Training",
        _ => "actuate.vision.v1.Vision",
    }
}

/// `/readyz`'s answer.
#[derive(Debug, Serialize)]
struct Readiness {
    /// Every service answers serving.
    ready: bool,
    /// Each service's state: `serving`, or why not.
    services: std::collections::BTreeMap<&'static str, String>,
    /// The services that are not ready, with why (absent when all are).
    #[serde(skip_serializing_if = "Option::is_none")]
    message: Option<String>,
}

/// 200 when the four services answer their gRPC health check serving (within 2 s each,
/// asked at once); 503 naming those that do not.
async fn readyz(State(state): State<AppState>) -> Response {
    let checks: Vec<_> = state
        .peers
        .channels
        .iter()
        .map(|(name, channel)| {
            let (name, channel) = (*name, channel.clone());
            tokio::spawn(async move {
                let mut client = HealthClient::new(channel);
                let ask = client.check(HealthCheckRequest {
                    service: health_name(name).into(),
                });
                let state = match tokio::time::timeout(HEALTH_TIMEOUT, ask).await {
                    Err(_) => "no answer within 2 s".to_string(),
                    Ok(Err(status)) => format!("unavailable ({})", status.message()),
                    Ok(Ok(reply)) => {
                        let status = reply.into_inner().status();
                        match status {
                            ServingStatus::Serving => "serving".to_string(),
                            other => other.as_str_name().to_lowercase(),
                        }
                    }
                };
                (name, state)
            })
        })
        .collect();
    let mut services = std::collections::BTreeMap::new();
    for check in checks {
        if let Ok((name, state)) = check.await {
            services.insert(name, state);
        }
    }
    let down: Vec<String> = services
        .iter()
        .filter(|(_, s)| s.as_str() != "serving")
        .map(|(n, s)| format!("{n}: {s}"))
        .collect();
    let ready = down.is_empty() && services.len() == state.peers.channels.len();
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    let message = (!ready).then(|| format!("not ready: {}", down.join("; ")));
    (
        status,
        Json(Readiness {
            ready,
            services,
            message,
        }),
    )
        .into_response()
}

/// Serves `GET /metrics` (the process's Prometheus text) and `GET /healthz` over plain HTTP
/// on `listener` until `shutdown`: the scrape endpoint of a service run on its own
/// (`actuate serve <service> --metrics-listen ADDR`).
pub async fn serve_metrics(
    listener: tokio::net::TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let app = axum::Router::new()
        .route("/metrics", get(|| async { prometheus_text() }))
        .route("/healthz", get(|| async { "ok" }));
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown)
        .await
}
