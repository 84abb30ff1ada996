//! Checkpoints: where a run's saved state lies and the hash it had when saved.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Serialize;
use sqlx::SqliteConnection;

use crate::{MetricSummary, Store, StoreError, checkpoint_digest, from_db, now_ms, to_db};

/// A checkpoint to record.
#[derive(Debug, Clone, PartialEq)]
pub struct NewCheckpoint {
    /// The run it belongs to.
    pub run_id: i64,
    /// The training step it holds.
    pub step: u64,
    /// Its directory; relative paths are taken relative to the data directory.
    pub path: String,
    /// [`checkpoint_digest`] of its files.
    pub sha256: String,
    /// Their total size.
    pub bytes: u64,
}

/// A recorded checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Checkpoint {
    /// Row id.
    pub id: i64,
    /// Its run.
    pub run_id: i64,
    /// Training step.
    pub step: u64,
    /// Directory (relative to the data directory, or absolute).
    pub path: String,
    /// sha256 of its files when recorded.
    pub sha256: String,
    /// Their total size.
    pub bytes: u64,
    /// When recorded, Unix ms.
    pub created_ms: i64,
}

impl Checkpoint {
    /// Its directory, resolved against `data_dir`.
    pub fn resolve(&self, data_dir: &Path) -> PathBuf {
        data_dir.join(&self.path)
    }

    /// The checkpoint's directory, after checking that its files still hash to what was
    /// recorded; a file changed, added or removed since is refused.
    pub fn verify(&self, data_dir: &Path) -> Result<PathBuf, StoreError> {
        let path = self.resolve(data_dir);
        if !path.is_dir() {
            return Err(StoreError::FilesMissing { id: self.id, path });
        }
        let (actual, _) = checkpoint_digest(&path)?;
        if actual == self.sha256 {
            Ok(path)
        } else {
            Err(StoreError::HashMismatch {
                id: self.id,
                path,
                expected: self.sha256.clone(),
                actual,
            })
        }
    }
}

struct CheckpointRow {
    id: i64,
    run_id: i64,
    step: i64,
    path: String,
    sha256: String,
    bytes: i64,
    created_ms: i64,
}

impl From<CheckpointRow> for Checkpoint {
    fn from(row: CheckpointRow) -> Self {
        Self {
            id: row.id,
            run_id: row.run_id,
            step: from_db(row.step),
            path: row.path,
            sha256: row.sha256,
            bytes: from_db(row.bytes),
            created_ms: row.created_ms,
        }
    }
}

/// Refuses a malformed hash.
pub(crate) fn check_checkpoint(new: &NewCheckpoint) -> Result<(), StoreError> {
    if new.sha256.len() != 64 || !new.sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(StoreError::invalid("sha256", "must be 64 hex digits"));
    }
    Ok(())
}

/// Upserts the checkpoint (checked by [`check_checkpoint`]) on `conn`.
pub(crate) async fn insert_checkpoint(
    conn: &mut SqliteConnection,
    new: &NewCheckpoint,
) -> Result<Checkpoint, StoreError> {
    let (step, bytes, now) = (to_db(new.step), to_db(new.bytes), now_ms());
    let row = sqlx::query_as!(
        CheckpointRow,
        r#"INSERT INTO checkpoints (run_id, step, path, sha256, bytes, created_ms)
           VALUES (?, ?, ?, ?, ?, ?)
           ON CONFLICT (run_id, step) DO UPDATE
             SET path = excluded.path, sha256 = excluded.sha256, bytes = excluded.bytes
           RETURNING id AS "id!", run_id, step, path, sha256, bytes, created_ms"#,
        new.run_id,
        step,
        new.path,
        new.sha256,
        bytes,
        now
    )
    .fetch_one(&mut *conn)
    .await
    .map_err(|e| StoreError::or_missing(e, "run", new.run_id))?;
    Ok(row.into())
}

impl Store {
    /// Records a checkpoint. Recording the same (run, step) again (a resumed run saving the
    /// step it replayed) replaces the earlier record's path and hash and keeps its id.
    pub async fn record_checkpoint(&self, new: &NewCheckpoint) -> Result<Checkpoint, StoreError> {
        check_checkpoint(new)?;
        let mut conn = self.pool.acquire().await?;
        insert_checkpoint(&mut conn, new).await
    }

    /// The checkpoint `id`.
    pub async fn get_checkpoint(&self, id: i64) -> Result<Checkpoint, StoreError> {
        sqlx::query_as!(
            CheckpointRow,
            "SELECT id, run_id, step, path, sha256, bytes, created_ms FROM checkpoints WHERE id = ?",
            id
        )
        .fetch_optional(&self.pool)
        .await?
        .map(Checkpoint::from)
        .ok_or(StoreError::NotFound {
            what: "checkpoint",
            id,
        })
    }

    /// Checkpoints of run `run_id` (every run's with `None`), newest first, `limit` at most,
    /// older than `before_id` when given.
    pub async fn list_checkpoints(
        &self,
        run_id: Option<i64>,
        before_id: Option<i64>,
        limit: u32,
    ) -> Result<Vec<Checkpoint>, StoreError> {
        let limit = i64::from(limit.clamp(1, crate::runs::MAX_PAGE));
        Ok(sqlx::query_as!(
            CheckpointRow,
            r#"SELECT id, run_id, step, path, sha256, bytes, created_ms FROM checkpoints
               WHERE (?1 IS NULL OR run_id = ?1) AND (?2 IS NULL OR id < ?2)
               ORDER BY id DESC LIMIT ?3"#,
            run_id,
            before_id,
            limit
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Checkpoint::from)
        .collect())
    }

    /// The checkpoint of the run's best evaluation so far (the trainer's `best.json`), if a
    /// progress point has named one ([`crate::ProgressPoint::best`]).
    pub async fn best_checkpoint(&self, run_id: i64) -> Result<Option<Checkpoint>, StoreError> {
        Ok(sqlx::query_as!(
            CheckpointRow,
            r#"SELECT c.id, c.run_id, c.step, c.path, c.sha256, c.bytes, c.created_ms
               FROM best_checkpoints b JOIN checkpoints c ON c.id = b.checkpoint_id
               WHERE b.run_id = ?"#,
            run_id
        )
        .fetch_optional(&self.pool)
        .await?
        .map(Checkpoint::from))
    }

    /// [`best_checkpoint`](Self::best_checkpoint)'s id for each of `run_ids` that has one.
    pub async fn best_checkpoint_ids(
        &self,
        run_ids: &[i64],
    ) -> Result<HashMap<i64, i64>, StoreError> {
        let ids = crate::json_ids(run_ids);
        let rows = sqlx::query!(
            r#"SELECT run_id AS "run_id!: i64", checkpoint_id AS "checkpoint_id!: i64"
               FROM best_checkpoints WHERE run_id IN (SELECT value FROM json_each(?1))"#,
            ids
        )
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .into_iter()
            .map(|r| (r.run_id, r.checkpoint_id))
            .collect())
    }

    /// For each of `run_ids` whose best checkpoint has been evaluated, that checkpoint's
    /// first evaluation's metrics (the one training made when it chose it): the runs list's
    /// "best" column, in one query for a page.
    pub async fn best_metrics(
        &self,
        run_ids: &[i64],
    ) -> Result<HashMap<i64, BTreeMap<String, MetricSummary>>, StoreError> {
        let ids = crate::json_ids(run_ids);
        let rows = sqlx::query!(
            r#"SELECT b.run_id AS "run_id!: i64", m.name AS "name!: String", m.mean AS "mean!: f64",
                      m.ci95 AS "ci95!: f64", m.n AS "n!: i64"
               FROM best_checkpoints b
               JOIN evaluation_metrics m ON m.evaluation_id =
                    (SELECT MIN(e.id) FROM evaluations e WHERE e.checkpoint_id = b.checkpoint_id)
               WHERE b.run_id IN (SELECT value FROM json_each(?1))"#,
            ids
        )
        .fetch_all(&self.pool)
        .await?;
        let mut out: HashMap<i64, BTreeMap<String, MetricSummary>> = HashMap::new();
        for r in rows {
            out.entry(r.run_id).or_default().insert(
                r.name,
                MetricSummary {
                    mean: r.mean,
                    ci95: r.ci95,
                    n: u32::try_from(r.n).unwrap_or(0),
                },
            );
        }
        Ok(out)
    }

    /// The run's checkpoint with the highest step, if any.
    pub async fn latest_checkpoint(&self, run_id: i64) -> Result<Option<Checkpoint>, StoreError> {
        Ok(sqlx::query_as!(
            CheckpointRow,
            r#"SELECT id, run_id, step, path, sha256, bytes, created_ms FROM checkpoints
               WHERE run_id = ? ORDER BY step DESC LIMIT 1"#,
            run_id
        )
        .fetch_optional(&self.pool)
        .await?
        .map(Checkpoint::from))
    }
}
