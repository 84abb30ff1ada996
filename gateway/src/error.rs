//! The one error type of the gateway: every failure becomes JSON `{code, message, field}`
//! with the HTTP status of `actuate_proto::ServiceErrorCode`.

use actuate_proto::{ServiceError, ServiceErrorCode};
use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

/// A failed request.
#[derive(Debug, Clone)]
pub struct AppError(pub ServiceError);

/// The body of every error response.
#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorBody {
    /// `bad_request`, `unauthenticated`, `not_found`, `payload_too_large`, ...
    pub code: String,
    /// What went wrong.
    pub message: String,
    /// The input field at fault, when one is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl AppError {
    /// Invalid input at `field`.
    pub fn bad_request(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self(ServiceError::bad_request(field, message))
    }

    /// An error of `code`.
    pub fn new(code: ServiceErrorCode, message: impl Into<String>) -> Self {
        Self(ServiceError::new(code, message))
    }

    /// The error with its field, as a peer named it in its gRPC request, rewritten by
    /// `rename` into the name the REST request gives it.
    pub fn map_field(mut self, rename: impl FnOnce(&str) -> String) -> Self {
        self.0.field = self.0.field.as_deref().map(rename);
        self
    }

    /// The error with a field starting `from` made to start `to` instead (`spec.seed` →
    /// `seed` where the REST body is the gRPC `spec` itself).
    pub fn rename_field(self, from: &str, to: &str) -> Self {
        self.map_field(|f| match f.strip_prefix(from) {
            Some(rest) => format!("{to}{rest}"),
            None => f.to_string(),
        })
    }
}

impl From<ServiceError> for ErrorBody {
    fn from(e: ServiceError) -> Self {
        Self {
            code: e.code.as_str().into(),
            message: e.message,
            field: e.field,
        }
    }
}

impl From<ServiceError> for AppError {
    fn from(e: ServiceError) -> Self {
        Self(e)
    }
}

impl From<actuate_proto::tonic::Status> for AppError {
    fn from(status: actuate_proto::tonic::Status) -> Self {
        // A peer that cannot be reached reports UNAVAILABLE with transport details: keep
        // those out of the body.
        if status.code() == actuate_proto::tonic::Code::Unavailable {
            return Self::new(
                ServiceErrorCode::Unavailable,
                "a service behind the gateway is unavailable",
            );
        }
        Self(ServiceError::from(status))
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.0.code.http_status())
            .unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (status, Json(ErrorBody::from(self.0))).into_response()
    }
}

/// What handlers return.
pub type ApiResult<T> = Result<T, AppError>;
