//! The one error type of the task crate. Every variant names the field or key at fault, so a
//! service can turn it into `INVALID_ARGUMENT` / HTTP 400 with a useful message.

use thiserror::Error;

/// Why a task refused a request. Nothing is changed in the env when one of these is returned.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TaskError {
    /// The action vector has the wrong number of values.
    #[error("action: expected {expected} values, got {got}")]
    ActionLength {
        /// Values the action space has.
        expected: usize,
        /// Values received.
        got: usize,
    },
    /// An action value is NaN or infinite.
    #[error("action[{index}] ({name}): value {value} is not finite")]
    ActionNotFinite {
        /// Index in the flat action vector.
        index: usize,
        /// Name of that action dimension.
        name: String,
        /// The offending value.
        value: f32,
    },
    /// A scenario value is missing, of the wrong type or out of range.
    #[error("scenario key `{key}`: {message}")]
    Scenario {
        /// Dotted path of the key in the TOML file.
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// A name (task, controller, fidelity) that does not exist.
    #[error("{field}: unknown value `{value}` (expected one of: {expected})")]
    UnknownName {
        /// Which field held the name.
        field: String,
        /// The name given.
        value: String,
        /// The names that exist.
        expected: String,
    },
    /// `step` was called on an episode that already ended; call `reset` first.
    #[error("episode is over (terminated or truncated): call reset before step")]
    NeedsReset,
    /// An argument out of its range (counts, sizes).
    #[error("{field}: {message}")]
    InvalidArgument {
        /// Which argument.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

impl TaskError {
    /// A scenario error for `key`.
    pub fn scenario(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Scenario {
            key: key.into(),
            message: message.into(),
        }
    }

    /// An invalid-argument error for `field`.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidArgument {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field or key this error is about, for wire errors.
    pub fn field(&self) -> String {
        match self {
            Self::ActionLength { .. } => "action".into(),
            Self::ActionNotFinite { index, .. } => format!("action[{index}]"),
            Self::Scenario { key, .. } => key.clone(),
            Self::UnknownName { field, .. } | Self::InvalidArgument { field, .. } => field.clone(),
            Self::NeedsReset => "reset".into(),
        }
    }
}
