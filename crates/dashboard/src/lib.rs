//! Actuate's dashboard: pages rendered on the server (askama) from the public REST API,
//! with htmx for partial updates and uPlot charts in one bundled, embedded script.
//!
//! The gateway merges [`router`] beside `/api/v1`; every page reads the API through
//! [`Api`], so a page shows nothing a REST client could not fetch. Read-only pages need no
//! token; actions (cancel, submit, evaluate) are the browser's own API calls with the token
//! from sessionStorage as the bearer header.

mod api;
pub mod assets;
mod compare;
mod evaluations;
mod format;
mod replay;
mod run;
mod runs;
mod submit;

use askama::Template;
use axum::Router;
use axum::http::StatusCode;
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::get;

pub use api::{Api, ApiFailure};

/// The pages: `/` (to `/runs`), `/runs`, `/runs/{run_id}`, `/submit`, `/compare`, `/evaluations`, `/replay` and the bundle at
/// `/assets/…`.
pub fn router(api: Api) -> Router {
    Router::new()
        .route("/", get(|| async { Redirect::to("/runs") }))
        .route("/runs", get(runs::page))
        .route("/runs/{run_id}", get(run::page))
        .route("/submit", get(submit::page))
        .route("/compare", get(compare::page))
        .route("/evaluations", get(evaluations::page))
        .route("/replay", get(replay::page))
        .route("/assets/{name}", get(assets::serve))
        .with_state(api)
}

/// What every page's layout needs: its title, which menu entry is current, the bundle.
pub(crate) struct Layout {
    pub title: String,
    pub nav: &'static str,
    pub css: Option<&'static str>,
    pub js: Option<&'static str>,
}

impl Layout {
    pub fn new(title: impl Into<String>, nav: &'static str) -> Self {
        Self {
            title: title.into(),
            nav,
            css: assets::named(".css"),
            js: assets::named(".js"),
        }
    }

    /// Whether the charts' script is there (without it, data tables stand in).
    pub fn scripts(&self) -> bool {
        self.js.is_some()
    }
}

/// A page that could not be made: the API's status and message, and where to go on.
#[derive(Template)]
#[template(path = "error.html")]
struct ErrorPage {
    layout: Layout,
    status: u16,
    reason: String,
    message: String,
}

/// Renders `page`, or the error page when the template fails.
pub(crate) fn render(page: impl Template) -> Response {
    match page.render() {
        Ok(html) => Html(html).into_response(),
        Err(e) => {
            tracing::error!(error = %e, "a dashboard template did not render");
            (StatusCode::INTERNAL_SERVER_ERROR, "the page did not render").into_response()
        }
    }
}

impl IntoResponse for ApiFailure {
    fn into_response(self) -> Response {
        let status = self.status;
        let message = match &self.field {
            Some(field) => format!("{field}: {}", self.message),
            None => self.message.clone(),
        };
        let page = ErrorPage {
            layout: Layout::new(format!("{}", status.as_u16()), ""),
            status: status.as_u16(),
            reason: status.canonical_reason().unwrap_or("Error").to_string(),
            message,
        };
        let mut response = render(page);
        *response.status_mut() = status;
        response
    }
}
