//! The routes: one module per area, each with its `router()`; this file joins them, adds
//! auth, the body limit, the OpenAPI document and the index page.

mod checkpoints;
mod envs;
mod policies;
mod runs;
mod tasks;
mod types;
mod vision;

use actuate_proto::common::v1::PageRequest;
use axum::body::Bytes;
use axum::extract::DefaultBodyLimit;
use axum::http::header;
use axum::response::Html;
use axum::routing::get;
use axum::{Router, middleware};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

use crate::AppState;
use crate::auth::require_token;
use crate::error::{ApiResult, AppError};

#[derive(OpenApi)]
#[openapi(
    info(title = "Actuate", description = "Train, evaluate and serve RL control policies for intralogistics and assembly."),
    components(schemas(crate::error::ErrorBody)),
    modifiers(&BearerAuth)
)]
struct ApiDoc;

struct BearerAuth;

impl utoipa::Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

fn api() -> OpenApiRouter<AppState> {
    let v1 = OpenApiRouter::new()
        .merge(tasks::router())
        .merge(envs::router())
        .merge(runs::router())
        .merge(checkpoints::router())
        .merge(policies::router())
        .merge(vision::router());
    OpenApiRouter::with_openapi(ApiDoc::openapi()).nest("/api/v1", v1)
}

/// The OpenAPI document of every route.
pub fn openapi() -> utoipa::openapi::OpenApi {
    api().split_for_parts().1
}

pub fn router(state: AppState) -> axum::Router {
    let (api, doc) = api().split_for_parts();
    // Serialised once: the document is the same for every request.
    let doc = Bytes::from(
        doc.to_json()
            .expect("the generated OpenAPI document serialises"),
    );
    let limit = state.limits.max_body_bytes;
    Router::new()
        .route("/", get(index))
        .route("/healthz", get(|| async { "ok" }))
        .route(
            "/api/v1/openapi.json",
            get(move || {
                let doc = doc.clone();
                async move { ([(header::CONTENT_TYPE, "application/json")], doc) }
            }),
        )
        .merge(api)
        .fallback(|| async {
            AppError::new(actuate_proto::ServiceErrorCode::NotFound, "no such route")
        })
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(state)
}

async fn index() -> Html<&'static str> {
    Html(include_str!("../../static/index.html"))
}

/// An id from a path segment; errors name `field`.
pub(crate) fn parse_id(value: &str, field: &str) -> ApiResult<i64> {
    value
        .parse::<i64>()
        .ok()
        .filter(|id| *id > 0)
        .ok_or_else(|| AppError::bad_request(field, format!("`{value}` is not an id")))
}

/// Items per page when a list request does not say.
const DEFAULT_PAGE: u32 = 50;

/// The page a list request asks for, its size (default 50) checked against the limit.
pub(crate) fn page(
    limits: &crate::Limits,
    page_size: Option<u32>,
    page_token: Option<String>,
) -> ApiResult<PageRequest> {
    let page_size = page_size.unwrap_or(DEFAULT_PAGE);
    if page_size == 0 || page_size > limits.max_page {
        return Err(AppError::bad_request(
            "page_size",
            format!("must be in 1..={}", limits.max_page),
        ));
    }
    Ok(PageRequest {
        page_size,
        page_token: page_token.unwrap_or_default(),
    })
}

/// A list call's error with the gRPC `page.page_size` / `page.page_token` named as the
/// query's `page_size` / `page_token`.
pub(crate) fn page_error(status: actuate_proto::tonic::Status) -> AppError {
    AppError::from(status).rename_field("page.", "")
}

/// The next page's token, absent on the last page (the wire's empty string).
pub(crate) fn next_page(token: String) -> Option<String> {
    (!token.is_empty()).then_some(token)
}
