//! The one error-code mapping: a [`ServiceErrorCode`] goes to exactly one `tonic::Code` and
//! one HTTP status, here and nowhere else. A [`ServiceError`] carries the code, a message fit
//! for clients (never internals) and, for rejected input, the field it names. Over gRPC the
//! field travels in the `actuate-field` metadata entry, so the gateway can turn a service's
//! status back into the same JSON `{code, message, field}`.

use serde::Serialize;
use tonic::metadata::MetadataValue;

/// gRPC metadata key that carries [`ServiceError::field`].
pub const FIELD_METADATA_KEY: &str = "actuate-field";

/// What kind of failure a request met.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceErrorCode {
    /// The input is invalid (the field says which part).
    BadRequest,
    /// No or a wrong bearer token.
    Unauthenticated,
    /// The id names nothing.
    NotFound,
    /// The thing exists already.
    AlreadyExists,
    /// The request is valid but the target's state does not allow it (e.g. cancelling a
    /// finished job).
    FailedPrecondition,
    /// The body is larger than the limit.
    PayloadTooLarge,
    /// A limit on live resources is reached (envs, loaded policies).
    ResourceExhausted,
    /// A peer service cannot be reached now.
    Unavailable,
    /// The operation was cancelled.
    Cancelled,
    /// A fault on our side; the message says no more than what failed.
    Internal,
}

impl ServiceErrorCode {
    /// Every code, for tests and documents.
    pub const ALL: [ServiceErrorCode; 10] = [
        Self::BadRequest,
        Self::Unauthenticated,
        Self::NotFound,
        Self::AlreadyExists,
        Self::FailedPrecondition,
        Self::PayloadTooLarge,
        Self::ResourceExhausted,
        Self::Unavailable,
        Self::Cancelled,
        Self::Internal,
    ];

    /// The gRPC status code.
    pub fn grpc(self) -> tonic::Code {
        match self {
            Self::BadRequest => tonic::Code::InvalidArgument,
            Self::Unauthenticated => tonic::Code::Unauthenticated,
            Self::NotFound => tonic::Code::NotFound,
            Self::AlreadyExists => tonic::Code::AlreadyExists,
            Self::FailedPrecondition => tonic::Code::FailedPrecondition,
            // gRPC has no "too large"; OUT_OF_RANGE is what tonic's own size limit is not,
            // so the code stays distinct from RESOURCE_EXHAUSTED (a live-resource limit).
            Self::PayloadTooLarge => tonic::Code::OutOfRange,
            Self::ResourceExhausted => tonic::Code::ResourceExhausted,
            Self::Unavailable => tonic::Code::Unavailable,
            Self::Cancelled => tonic::Code::Cancelled,
            Self::Internal => tonic::Code::Internal,
        }
    }

    /// The HTTP status.
    pub fn http_status(self) -> u16 {
        match self {
            Self::BadRequest => 400,
            Self::Unauthenticated => 401,
            Self::NotFound => 404,
            Self::AlreadyExists | Self::FailedPrecondition => 409,
            Self::PayloadTooLarge => 413,
            Self::ResourceExhausted => 429,
            Self::Cancelled => 499,
            Self::Internal => 500,
            Self::Unavailable => 503,
        }
    }

    /// The code a gRPC status maps back to (codes we never send map to the nearest kind).
    pub fn from_grpc(code: tonic::Code) -> Self {
        use tonic::Code;
        match code {
            Code::InvalidArgument => Self::BadRequest,
            Code::Unauthenticated | Code::PermissionDenied => Self::Unauthenticated,
            Code::NotFound => Self::NotFound,
            Code::AlreadyExists => Self::AlreadyExists,
            Code::FailedPrecondition | Code::Aborted => Self::FailedPrecondition,
            Code::OutOfRange => Self::PayloadTooLarge,
            Code::ResourceExhausted => Self::ResourceExhausted,
            Code::Unavailable | Code::DeadlineExceeded => Self::Unavailable,
            Code::Cancelled => Self::Cancelled,
            Code::Ok | Code::Unknown | Code::Unimplemented | Code::Internal | Code::DataLoss => {
                Self::Internal
            }
        }
    }

    /// The snake_case name used in JSON error bodies.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::BadRequest => "bad_request",
            Self::Unauthenticated => "unauthenticated",
            Self::NotFound => "not_found",
            Self::AlreadyExists => "already_exists",
            Self::FailedPrecondition => "failed_precondition",
            Self::PayloadTooLarge => "payload_too_large",
            Self::ResourceExhausted => "resource_exhausted",
            Self::Unavailable => "unavailable",
            Self::Cancelled => "cancelled",
            Self::Internal => "internal",
        }
    }
}

/// A failed request as clients see it: `{code, message, field}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, thiserror::Error)]
#[error("{message}")]
pub struct ServiceError {
    /// The kind of failure.
    pub code: ServiceErrorCode,
    /// What went wrong, for the client.
    pub message: String,
    /// The input field at fault (`spec.config_toml`, `actions[3]`), when one is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl ServiceError {
    /// An error of `code` with `message`.
    pub fn new(code: ServiceErrorCode, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
            field: None,
        }
    }

    /// Invalid input at `field`.
    pub fn bad_request(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(ServiceErrorCode::BadRequest, message).with_field(field)
    }

    /// `what` with id `id` does not exist; `field` is where the id came from.
    pub fn not_found(field: impl Into<String>, what: &str, id: impl std::fmt::Display) -> Self {
        Self::new(
            ServiceErrorCode::NotFound,
            format!("no {what} with id {id}"),
        )
        .with_field(field)
    }

    /// A fault on our side. `what_failed` must be a phrase fit for clients ("writing the
    /// checkpoint"); log the underlying error where it happens.
    pub fn internal(what_failed: impl std::fmt::Display) -> Self {
        Self::new(
            ServiceErrorCode::Internal,
            format!("internal error while {what_failed}"),
        )
    }

    /// A fault on our side caused by `cause`, which is logged here (the client sees only
    /// "internal error while `what_failed`").
    pub fn internal_because(
        what_failed: impl std::fmt::Display,
        cause: impl std::fmt::Display,
    ) -> Self {
        tracing::error!(error = %cause, "internal error while {what_failed}");
        Self::internal(what_failed)
    }

    /// The same error naming `field`.
    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// The same error with `prefix.` in front of its field (`actions[2]` →
    /// `request.actions[2]`), for errors raised on a part of a larger request.
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = Some(match self.field.take() {
            Some(field) => format!("{prefix}.{field}"),
            None => prefix.to_string(),
        });
        self
    }
}

impl From<ServiceError> for tonic::Status {
    fn from(error: ServiceError) -> Self {
        let message = match &error.field {
            Some(field) => format!("{field}: {}", error.message),
            None => error.message.clone(),
        };
        let mut status = tonic::Status::new(error.code.grpc(), message);
        if let Some(value) = error
            .field
            .as_deref()
            .and_then(|f| MetadataValue::try_from(f).ok())
        {
            status.metadata_mut().insert(FIELD_METADATA_KEY, value);
        }
        status
    }
}

impl From<tonic::Status> for ServiceError {
    fn from(status: tonic::Status) -> Self {
        let field = status
            .metadata()
            .get(FIELD_METADATA_KEY)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let prefix = field.as_deref().map(|f| format!("{f}: "));
        let message = match &prefix {
            Some(p) => status
                .message()
                .strip_prefix(p.as_str())
                .unwrap_or(status.message()),
            None => status.message(),
        };
        Self {
            code: ServiceErrorCode::from_grpc(status.code()),
            message: message.to_string(),
            field,
        }
    }
}

/// A store error as the services answer it; `field` names what the caller sent that led to
/// it (an id, a page) where the store's error names none of its own. Server paths and
/// database details stay in the log (an internal error is logged here, with its cause).
#[cfg(feature = "store")]
pub fn store_error(error: actuate_store::StoreError, field: &str) -> ServiceError {
    use actuate_store::StoreError;
    match error {
        StoreError::NotFound { what, id } => ServiceError::not_found(field, what, id),
        StoreError::Transition { from, to, .. } => ServiceError::new(
            ServiceErrorCode::FailedPrecondition,
            format!("the run is {from}; it cannot become {to}"),
        )
        .with_field(field),
        StoreError::HashMismatch { id, .. } => {
            tracing::warn!(error = %error, "a checkpoint's files changed");
            ServiceError::new(
                ServiceErrorCode::FailedPrecondition,
                format!("checkpoint {id}: its files no longer hash to what the store recorded"),
            )
            .with_field(field)
        }
        StoreError::FilesMissing { id, .. } => {
            tracing::warn!(error = %error, "a checkpoint's files are gone");
            ServiceError::new(
                ServiceErrorCode::FailedPrecondition,
                format!("checkpoint {id}: its files are no longer in the data directory"),
            )
            .with_field(field)
        }
        StoreError::Invalid { field, message } => ServiceError::bad_request(field, message),
        other => {
            tracing::error!(error = %other, "the records failed");
            ServiceError::internal("using the records")
        }
    }
}

/// An RL error as the services answer it. `config_field` is where the caller's training
/// config is (`spec.config_toml`): a bad key is refused as `<config_field>.<key>`. The
/// message never holds a server path (a file is named by its name only); faults on our side
/// are logged here with their cause and answered as internal errors.
///
/// | RlError | code | field |
/// | --- | --- | --- |
/// | `Config` | bad request | `<config_field>.<key>` |
/// | `Task` | bad request | the task error's |
/// | `Io` of a missing file | bad request | `<config_field>` (the caller may name the key) |
/// | `Io`, other | internal (logged) | |
/// | `Checkpoint` | failed precondition | `checkpoint` |
/// | `Diverged` | failed precondition | `<config_field>` (the message names the key to change) |
/// | `Candle` | internal (logged) | |
#[cfg(feature = "rl")]
pub fn rl_error(error: actuate_rl::RlError, config_field: &str) -> ServiceError {
    use actuate_rl::RlError;
    let file_name = |path: &str| {
        std::path::Path::new(path).file_name().map_or_else(
            || "a file".to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    match error {
        RlError::Config { key, message } => {
            ServiceError::bad_request(format!("{config_field}.{key}"), message)
        }
        RlError::Task(e) => crate::convert::task_error(e),
        RlError::Io {
            ref path,
            ref cause,
        } if cause.kind() == std::io::ErrorKind::NotFound => ServiceError::bad_request(
            config_field,
            format!("no file {} on the server", file_name(path)),
        ),
        e @ RlError::Io { .. } => {
            tracing::error!(error = %e, "reading or writing a file failed");
            ServiceError::internal("reading or writing a file")
        }
        RlError::Checkpoint { path, message } => ServiceError::new(
            ServiceErrorCode::FailedPrecondition,
            format!("checkpoint {}: {message}", file_name(&path)),
        )
        .with_field("checkpoint"),
        RlError::Diverged(reason) => ServiceError::new(
            ServiceErrorCode::FailedPrecondition,
            format!("training diverged: {reason}"),
        )
        .with_field(config_field),
        e @ RlError::Candle(_) => {
            tracing::error!(error = %e, "a tensor operation failed");
            ServiceError::internal("computing with the networks")
        }
    }
}

/// A checkpoint that does not load (its manifest, its tensors, its scenario) although the
/// request named it correctly: the fault is in the files on the server, so 409 naming
/// `field` (the request's `checkpoint_id`, `path`, …) with the reason, no path; a fault on
/// our side stays internal. The one mapping ([`rl_error`]) makes the message.
#[cfg(feature = "rl")]
pub fn checkpoint_error(error: actuate_rl::RlError, field: &str) -> ServiceError {
    let e = rl_error(error, field);
    match e.code {
        ServiceErrorCode::Internal => e,
        _ => ServiceError::new(ServiceErrorCode::FailedPrecondition, e.message).with_field(field),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "store")]
    #[test]
    fn store_errors_keep_their_field_and_hide_database_details() {
        use actuate_store::StoreError;
        let missing = store_error(StoreError::NotFound { what: "run", id: 4 }, "run_id");
        assert_eq!(missing, ServiceError::not_found("run_id", "run", 4));
        let invalid = StoreError::Invalid {
            field: "page_size".into(),
            message: "must be in 1..=1000".into(),
        };
        assert_eq!(
            store_error(invalid, "page").field.as_deref(),
            Some("page_size")
        );
        let io = StoreError::Io {
            path: "/data/runs/1".into(),
            source: std::io::Error::other("disk"),
        };
        let hidden = store_error(io, "run_id");
        assert_eq!(
            (hidden.code, hidden.field),
            (ServiceErrorCode::Internal, None)
        );
        assert!(!hidden.message.contains("/data"), "{}", hidden.message);
        for e in [
            StoreError::FilesMissing {
                id: 3,
                path: "/data/runs/1/step-0000000256".into(),
            },
            StoreError::HashMismatch {
                id: 3,
                path: "/data/runs/1/step-0000000256".into(),
                expected: "0".repeat(64),
                actual: "1".repeat(64),
            },
        ] {
            let shown = store_error(e, "checkpoint_id");
            assert_eq!(shown.code, ServiceErrorCode::FailedPrecondition);
            assert!(!shown.message.contains("/data"), "{}", shown.message);
        }
    }

    #[cfg(feature = "rl")]
    #[test]
    fn rl_errors_have_one_mapping_and_show_no_server_path() {
        use actuate_rl::RlError;
        let config = rl_error(
            RlError::config("ppo.batch_size", "too big"),
            "spec.config_toml",
        );
        assert_eq!(
            (config.code, config.field.as_deref()),
            (
                ServiceErrorCode::BadRequest,
                Some("spec.config_toml.ppo.batch_size")
            )
        );
        let missing = rl_error(
            RlError::io(
                "/srv/actuate/configs/no-such.toml",
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ),
            "spec.config_toml",
        );
        assert_eq!(missing.code, ServiceErrorCode::BadRequest);
        assert_eq!(missing.message, "no file no-such.toml on the server");
        let denied = rl_error(
            RlError::io("/srv/actuate/data", std::io::Error::other("disk full")),
            "x",
        );
        assert_eq!(denied.code, ServiceErrorCode::Internal);
        let checkpoint = rl_error(
            RlError::checkpoint(
                "/srv/actuate/data/runs/3/step-1",
                "manifest.json is missing",
            ),
            "x",
        );
        assert_eq!(checkpoint.code, ServiceErrorCode::FailedPrecondition);
        let diverged = rl_error(
            RlError::Diverged("PPO gradient norm is NaN; try a smaller ppo.learning_rate".into()),
            "spec.config_toml",
        );
        assert!(diverged.message.contains("try a smaller ppo.learning_rate"));
        for e in [&missing, &denied, &checkpoint, &diverged] {
            assert!(!e.message.contains("/srv"), "{}", e.message);
        }
    }

    #[test]
    fn every_code_survives_the_round_trip_through_grpc() {
        for code in ServiceErrorCode::ALL {
            assert_eq!(ServiceErrorCode::from_grpc(code.grpc()), code, "{code:?}");
        }
    }

    #[test]
    fn the_http_statuses_are_the_documented_ones() {
        use ServiceErrorCode::*;
        let statuses: Vec<_> = [
            BadRequest,
            Unauthenticated,
            NotFound,
            PayloadTooLarge,
            Internal,
        ]
        .map(ServiceErrorCode::http_status)
        .into();
        assert_eq!(statuses, [400, 401, 404, 413, 500]);
        for code in ServiceErrorCode::ALL {
            assert!((400..600).contains(&code.http_status()), "{code:?}");
        }
    }

    #[test]
    fn the_field_travels_in_grpc_metadata_and_comes_back() {
        let error = ServiceError::bad_request("actions[3]", "value is NaN").within("request");
        let status = tonic::Status::from(error.clone());
        assert_eq!(status.code(), tonic::Code::InvalidArgument);
        assert_eq!(status.message(), "request.actions[3]: value is NaN");
        assert_eq!(ServiceError::from(status), error);
    }

    #[test]
    fn an_error_without_a_field_has_no_metadata_and_serialises_without_one() {
        let error = ServiceError::not_found("run_id", "run", 7);
        assert_eq!(error.message, "no run with id 7");
        let status = tonic::Status::from(ServiceError::internal("writing the checkpoint"));
        assert!(status.metadata().get(FIELD_METADATA_KEY).is_none());
        assert_eq!(
            status.message(),
            "internal error while writing the checkpoint"
        );
        let json = serde_json::to_string(&ServiceError::new(ServiceErrorCode::Unavailable, "down"));
        assert_eq!(json.unwrap(), r#"{"code":"unavailable","message":"down"}"#);
    }
}
