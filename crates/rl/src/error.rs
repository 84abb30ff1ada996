//! Errors of the RL crate; each names the field or file it is about.

use actuate_tasks::TaskError;

/// What can go wrong configuring, training, saving or loading.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// A bad configuration value; `key` is its dotted path in the config file.
    #[error("{key}: {message}")]
    Config {
        /// Dotted key, e.g. `ppo.batch_size`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A checkpoint that cannot be read or does not fit.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The checkpoint directory.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, not chained again as a source).
        cause: std::io::Error,
    },
    /// Training produced non-finite numbers (the weights were left as they were).
    #[error("training diverged: {0}")]
    Diverged(String),
    /// The environment refused something.
    #[error(transparent)]
    Task(#[from] TaskError),
    /// A tensor operation failed (a bug, or a checkpoint with bad tensors).
    #[error("tensor: {0}")]
    Candle(#[from] candle_core::Error),
}

impl RlError {
    /// A configuration error at `key`.
    pub fn config(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Config {
            key: key.into(),
            message: message.into(),
        }
    }

    /// A checkpoint error for the directory `path`.
    pub fn checkpoint(path: impl AsRef<std::path::Path>, message: impl Into<String>) -> Self {
        Self::Checkpoint {
            path: path.as_ref().display().to_string(),
            message: message.into(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<std::path::Path>, cause: std::io::Error) -> Self {
        Self::Io {
            path: path.as_ref().display().to_string(),
            cause,
        }
    }

    /// The field, key or path the error is about.
    pub fn field(&self) -> String {
        match self {
            Self::Config { key, .. } => key.clone(),
            Self::Checkpoint { path, .. } | Self::Io { path, .. } => path.clone(),
            Self::Task(e) => e.field(),
            Self::Candle(_) => "tensor".into(),
            Self::Diverged(_) => "training".into(),
        }
    }
}

/// Results of this crate.
pub type Result<T, E = RlError> = std::result::Result<T, E>;
