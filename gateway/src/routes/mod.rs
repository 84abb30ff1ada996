//! The routes: one module per area, each with its `router()`; this file joins them, adds
//! auth, the body limit, the OpenAPI document and the index page.

mod checkpoints;
mod envs;
mod policies;
mod runs;
mod tasks;
mod types;
mod vision;

use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::response::Html;
use axum::routing::get;
use axum::{Json, Router, middleware};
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
    let doc = Arc::new(doc);
    let limit = state.limits.max_body_bytes;
    Router::new()
        .route("/", get(index))
        .route("/healthz", get(|| async { "ok" }))
        .route(
            "/api/v1/openapi.json",
            get(move || {
                let doc = doc.clone();
                async move { Json(doc.as_ref().clone()) }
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
