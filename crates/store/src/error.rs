//! What can go wrong in the store.

use std::path::PathBuf;

/// A store operation failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The id names no row.
    #[error("no {what} with id {id}")]
    NotFound {
        /// `run`, `checkpoint`, `evaluation`.
        what: &'static str,
        /// The id asked for.
        id: i64,
    },
    /// The run's status does not allow the change.
    #[error("run {id} is {from}; it cannot become {to}")]
    Transition {
        /// The run.
        id: i64,
        /// Its status now.
        from: String,
        /// The status asked for.
        to: String,
    },
    /// A value the schema refuses, named by its field.
    #[error("{field}: {message}")]
    Invalid {
        /// The field at fault.
        field: String,
        /// Why.
        message: String,
    },
    /// A checkpoint's files no longer hash to what was recorded.
    #[error("checkpoint {id}: the files at {path} hash to {actual}, the store recorded {expected}")]
    HashMismatch {
        /// The checkpoint.
        id: i64,
        /// Where its files are.
        path: PathBuf,
        /// The recorded sha256.
        expected: String,
        /// The sha256 of the files now.
        actual: String,
    },
    /// A checkpoint's files are no longer where the store recorded them.
    #[error("checkpoint {id}: no files at {path}")]
    FilesMissing {
        /// The checkpoint.
        id: i64,
        /// Where they were.
        path: PathBuf,
    },
    /// Reading files failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The database failed.
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    /// The schema could not be brought up to date.
    #[error("migrating the database: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

impl StoreError {
    /// `error`, read as "the `what` with id `id` it refers to does not exist" when it is a
    /// foreign-key violation.
    pub(crate) fn or_missing(error: sqlx::Error, what: &'static str, id: i64) -> Self {
        match &error {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => Self::NotFound { what, id },
            _ => Self::Database(error),
        }
    }

    pub(crate) fn invalid(field: &str, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.to_string(),
            message: message.into(),
        }
    }
}
