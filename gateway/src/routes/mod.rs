//! The routes: one module per area, each with its `router()`; this file joins them, adds
//! auth, the body limit, the request telemetry, `/metrics` and `/readyz`, the OpenAPI
//! document and the index page.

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

/// The routes and their OpenAPI document, its error responses completed.
fn parts() -> (axum::Router<AppState>, utoipa::openapi::OpenApi) {
    let (api, mut doc) = api().split_for_parts();
    complete_responses(&mut doc);
    (api, doc)
}

/// Adds the error responses that any route of a kind can give, where its annotation leaves
/// them out: 401 on the routes that need the bearer token (every one but GET), 413 on those
/// that take a body, 503 on all (a service behind the gateway is unreachable).
fn complete_responses(doc: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::{ContentBuilder, Ref, RefOr, Response, ResponseBuilder};
    let error = |description: &str| -> RefOr<Response> {
        let body = ContentBuilder::new()
            .schema(Some(Ref::from_schema_name("ErrorBody")))
            .build();
        ResponseBuilder::new()
            .description(description)
            .content("application/json", body)
            .build()
            .into()
    };
    for item in doc.paths.paths.values_mut() {
        let operations = [
            &mut item.get,
            &mut item.put,
            &mut item.post,
            &mut item.delete,
        ];
        for op in operations.into_iter().flatten() {
            let responses = &mut op.responses.responses;
            if op.security.is_some() {
                responses
                    .entry("401".into())
                    .or_insert_with(|| error("The bearer token is missing or wrong."));
            }
            if op.request_body.is_some() {
                responses
                    .entry("413".into())
                    .or_insert_with(|| error("The body is larger than the limit."));
            }
            responses
                .entry("503".into())
                .or_insert_with(|| error("A service behind the gateway is unavailable."));
        }
    }
}

/// The OpenAPI document of every route.
pub fn openapi() -> utoipa::openapi::OpenApi {
    parts().1
}

pub fn router(state: AppState) -> axum::Router {
    let (api, doc) = parts();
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
        .merge(crate::observe::router())
        .merge(api)
        .route_layer(middleware::from_fn(crate::observe::mark_route))
        .fallback(|| async {
            AppError::new(actuate_proto::ServiceErrorCode::NotFound, "no such route")
        })
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(DefaultBodyLimit::max(limit))
        .layer(middleware::from_fn(crate::observe::track))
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

#[cfg(test)]
mod tests {
    /// Every mutating route says it needs the token (the middleware asks it of all but GET),
    /// and the document lists the errors each kind of route can give.
    #[test]
    fn every_operation_documents_its_token_and_error_responses() {
        let doc = super::openapi();
        let mut mutating = 0;
        for (path, item) in &doc.paths.paths {
            let reading = item.get.iter().map(|op| (op, false));
            let writing = [&item.put, &item.post, &item.delete]
                .into_iter()
                .flatten()
                .map(|op| (op, true));
            for (op, writes) in reading.chain(writing) {
                let responses = &op.responses.responses;
                assert_eq!(op.security.is_some(), writes, "{path}: bearer security");
                assert!(responses.contains_key("503"), "{path}: 503");
                if writes {
                    mutating += 1;
                    assert!(responses.contains_key("401"), "{path}: 401");
                }
                if op.request_body.is_some() {
                    assert!(responses.contains_key("413"), "{path}: 413");
                }
            }
        }
        assert!(mutating >= 10, "{mutating} mutating operations");
    }
}
