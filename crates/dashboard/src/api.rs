//! The public REST API, called in process: a page's handler sends the same request a
//! browser or the Python client would (`GET /api/v1/…`) through the gateway's API router
//! with `tower`'s `oneshot`, so the pages read nothing the API does not offer.

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use tower::ServiceExt;

/// The API router (`/api/v1/…`, its layers and state applied).
#[derive(Clone)]
pub struct Api {
    app: Router,
}

/// An API call that did not succeed: its status and error body (`code`, `message`, `field`).
#[derive(Debug, Clone, Deserialize)]
pub struct ApiFailure {
    /// The HTTP status.
    #[serde(skip, default = "internal")]
    pub status: StatusCode,
    /// The error code (`not_found`, `invalid_argument` …).
    #[serde(default)]
    pub code: String,
    /// What went wrong.
    pub message: String,
    /// The request field it is about.
    #[serde(default)]
    pub field: Option<String>,
}

fn internal() -> StatusCode {
    StatusCode::INTERNAL_SERVER_ERROR
}

impl ApiFailure {
    fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            code: String::new(),
            message: message.into(),
            field: None,
        }
    }
}

/// Bodies read back from the API at most this long (a page of 1,000 runs is ~400 KB).
const MAX_REPLY: usize = 64 << 20;

impl Api {
    /// Calls into `app`, the API's router.
    pub fn new(app: Router) -> Self {
        Self { app }
    }

    /// `GET /api/v1{path_and_query}` as JSON. The future owns what it needs, so a page can
    /// `join!` calls whose paths it formats in place.
    pub fn get<T: DeserializeOwned + Send + 'static>(
        &self,
        path_and_query: &str,
    ) -> impl Future<Output = Result<T, ApiFailure>> + Send + 'static {
        let app = self.app.clone();
        let path_and_query = path_and_query.to_string();
        async move {
            let request = Request::get(format!("/api/v1{path_and_query}"))
                .header(header::ACCEPT, "application/json")
                .body(Body::empty())
                .map_err(|e| ApiFailure::new(StatusCode::BAD_REQUEST, e.to_string()))?;
            let response = match app.oneshot(request).await {
                Ok(r) => r,
                Err(never) => match never {},
            };
            let status = response.status();
            let body = axum::body::to_bytes(response.into_body(), MAX_REPLY)
                .await
                .map_err(|e| ApiFailure::new(StatusCode::BAD_GATEWAY, e.to_string()))?;
            if !status.is_success() {
                let mut failure: ApiFailure = serde_json::from_slice(&body)
                    .unwrap_or_else(|_| ApiFailure::new(status, String::from_utf8_lossy(&body)));
                failure.status = status;
                return Err(failure);
            }
            serde_json::from_slice(&body).map_err(|e| {
                ApiFailure::new(
                    StatusCode::INTERNAL_SERVER_ERROR,
                    format!("the API's reply to {path_and_query} did not parse: {e}"),
                )
            })
        }
    }
}

/// `key=value` pairs as a query string (`?…`, or nothing when all are empty).
pub fn query(pairs: &[(&str, &str)]) -> String {
    let pairs: Vec<_> = pairs.iter().filter(|(_, v)| !v.is_empty()).collect();
    if pairs.is_empty() {
        return String::new();
    }
    format!(
        "?{}",
        serde_urlencoded::to_string(pairs).unwrap_or_default()
    )
}
