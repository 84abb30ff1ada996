//! Bearer-token auth on mutating routes: POST, PUT, PATCH and DELETE need
//! `Authorization: Bearer <token>`; reads stay open. The comparison takes the same time
//! wherever the tokens first differ.

use actuate_proto::ServiceErrorCode;
use axum::extract::{Request, State};
use axum::http::{Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::AppState;
use crate::error::AppError;

fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The middleware.
pub async fn require_token(
    State(state): State<AppState>,
    request: Request,
    next: Next,
) -> Response {
    let mutating = !matches!(
        *request.method(),
        Method::GET | Method::HEAD | Method::OPTIONS
    );
    if let (true, Some(token)) = (mutating, &state.token) {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.split_once(' '))
            // The scheme's name is case-insensitive (RFC 7235 §2.1).
            .and_then(|(scheme, t)| scheme.eq_ignore_ascii_case("bearer").then_some(t.trim()));
        let error = match given {
            None => Some("this route needs Authorization: Bearer <token>"),
            Some(g) if !same(g.as_bytes(), token.as_bytes()) => Some("the token is wrong"),
            Some(_) => None,
        };
        if let Some(message) = error {
            let error =
                actuate_proto::ServiceError::new(ServiceErrorCode::Unauthenticated, message)
                    .with_field("authorization");
            return AppError(error).into_response();
        }
    }
    next.run(request).await
}
