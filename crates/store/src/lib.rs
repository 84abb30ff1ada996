//! Actuate's records: runs (training jobs), metric points, checkpoints and evaluations, in
//! sqlite through sqlx with typed, compile-time-checked queries (the offline query data in
//! `.sqlx/` lets a build go without a database).
//!
//! The store is the one async crate of `crates/`. One process writes (the training service
//! in compose; `actuate up` in one process); others open it [read-only](Store::open_read_only).
//! Journal mode WAL, so readers never block the writer.

mod baselines;
mod checkpoints;
mod digest;
mod error;
mod evaluations;
mod metrics;
mod progress;
mod runs;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};

pub use baselines::{Baseline, NewBaseline};
pub use checkpoints::{Checkpoint, NewCheckpoint};
pub use digest::checkpoint_digest;
pub use error::StoreError;
pub use evaluations::{Evaluation, MetricSummary, NewEvaluation};
pub use metrics::{Bucket, MetricPoint, PointValues};
pub use progress::{PointEvaluation, ProgressPoint};
pub use runs::{NewRun, Run, RunFilter, RunOrder, RunPage, RunStatus};
pub use sqlx;

/// The schema, from `migrations/` at the workspace root.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations");

/// How long a connection waits for a lock before it reports the database busy.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// A handle on the records; cheap to clone (a connection pool).
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
}

impl Store {
    /// Opens (creating it and its directory if needed) the database at `path` for writing and
    /// brings its schema up to date.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| StoreError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true);
        Self::connect(options, 4).await
    }

    /// Opens an existing database at `path` for reading only (no migrations are run).
    pub async fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .read_only(true)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .connect_with(options)
            .await?;
        Ok(Self { pool })
    }

    /// A fresh database in memory (tests, throwaway runs).
    pub async fn open_in_memory() -> Result<Self, StoreError> {
        // One connection: every connection to ":memory:" is a database of its own.
        Self::connect(SqliteConnectOptions::from_str("sqlite::memory:")?, 1).await
    }

    async fn connect(options: SqliteConnectOptions, connections: u32) -> Result<Self, StoreError> {
        let options = options
            .journal_mode(SqliteJournalMode::Wal)
            // NORMAL under WAL: a power cut may lose the last commits, never corrupt.
            .synchronous(SqliteSynchronous::Normal)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new()
            .max_connections(connections)
            .connect_with(options)
            .await?;
        MIGRATOR.run(&pool).await?;
        Ok(Self { pool })
    }

    /// The pool, for queries this crate does not offer.
    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// Closes every connection (checkpointing the WAL).
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// Milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// Ids as a JSON array, for `… IN (SELECT value FROM json_each(?))`: one query for a whole
/// page of runs.
fn json_ids(ids: &[i64]) -> String {
    let ids: Vec<String> = ids.iter().map(i64::to_string).collect();
    format!("[{}]", ids.join(","))
}

/// A u64 (seeds, steps) in a signed 64-bit column, bit for bit.
fn to_db(value: u64) -> i64 {
    value as i64
}

/// The inverse of [`to_db`].
fn from_db(value: i64) -> u64 {
    value as u64
}
