//! Runs: one per training job, from queued to a final status.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::{Store, StoreError, from_db, now_ms, to_db};

/// Where a run is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Waiting for a training slot.
    Queued,
    /// Training (or, after a crash, to be resumed).
    Running,
    /// Trained to its step budget.
    Succeeded,
    /// Stopped by an error (the run's `error` says which).
    Failed,
    /// Stopped on request.
    Cancelled,
}

impl RunStatus {
    /// The name stored and sent (`queued`, `running`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
        }
    }

    /// The status named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        [
            Self::Queued,
            Self::Running,
            Self::Succeeded,
            Self::Failed,
            Self::Cancelled,
        ]
        .into_iter()
        .find(|s| s.as_str() == name)
    }

    /// No change follows.
    pub fn is_final(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Cancelled)
    }
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A run to record, queued.
#[derive(Debug, Clone, PartialEq)]
pub struct NewRun {
    /// Display name.
    pub name: String,
    /// Task family.
    pub task: String,
    /// `ppo`, `sac`.
    pub algorithm: String,
    /// The job spec as submitted, JSON.
    pub spec_json: String,
    /// Training seed.
    pub seed: u64,
    /// Free-form group label ("" for none).
    pub group: String,
    /// Step budget, > 0.
    pub total_steps: u64,
}

/// A recorded run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// Row id.
    pub id: i64,
    /// Display name.
    pub name: String,
    /// Task family.
    pub task: String,
    /// Algorithm.
    pub algorithm: String,
    /// The job spec, JSON.
    pub spec_json: String,
    /// Training seed.
    pub seed: u64,
    /// Group label.
    pub group: String,
    /// Status now.
    pub status: RunStatus,
    /// Step budget.
    pub total_steps: u64,
    /// When it was submitted, Unix ms.
    pub created_ms: i64,
    /// When it first started training.
    pub started_ms: Option<i64>,
    /// When it reached a final status.
    pub finished_ms: Option<i64>,
    /// Why it failed.
    pub error: Option<String>,
}

/// Which runs to list (`None` matches all), and in which order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFilter {
    /// Only this status.
    pub status: Option<RunStatus>,
    /// Only this task.
    pub task: Option<String>,
    /// Only this algorithm.
    pub algorithm: Option<String>,
    /// Only this group.
    pub group: Option<String>,
    /// Only runs whose name or group contains this (ASCII letters in either case), or
    /// whose id it is.
    pub text: Option<String>,
    /// The order.
    pub order: RunOrder,
    /// For [`RunOrder::Best`]: the metric each task's runs are ranked by, task → metric (the
    /// task registry's main metric; the store knows no task). A run of a task not named, or
    /// without an evaluated best checkpoint, ranks last.
    pub rank_by: BTreeMap<String, String>,
}

/// How a run list is ordered. Ties, and runs without the value, go newest first.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum RunOrder {
    /// Newest first.
    #[default]
    Newest,
    /// Oldest first.
    Oldest,
    /// By name, A to Z (bytewise).
    Name,
    /// By the best checkpoint's first evaluation of the task's ranking metric
    /// ([`RunFilter::rank_by`]), highest first.
    Best,
}

impl RunOrder {
    /// Whether pages of this order are cut by id (the cursor is the last id seen) rather
    /// than by position (the cursor is the rows already seen).
    fn by_id(self) -> bool {
        matches!(self, Self::Newest | Self::Oldest)
    }
}

/// `text` as a LIKE pattern that matches it anywhere, its `%`, `_` and `\` literal (the
/// queries say `ESCAPE '\'`).
fn contains_pattern(text: &str) -> String {
    let mut pattern = String::with_capacity(text.len() + 2);
    pattern.push('%');
    for c in text.chars() {
        if matches!(c, '%' | '_' | '\\') {
            pattern.push('\\');
        }
        pattern.push(c);
    }
    pattern.push('%');
    pattern
}

/// One page of runs, newest first.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPage {
    /// The runs.
    pub runs: Vec<Run>,
    /// Pass as `cursor` for the next page; `None` on the last.
    pub next_cursor: Option<i64>,
    /// How many runs match the filter in all.
    pub total: u64,
}

/// The row as sqlite returns it.
struct RunRow {
    id: i64,
    name: String,
    task: String,
    algorithm: String,
    spec_json: String,
    seed: i64,
    run_group: String,
    status: String,
    total_steps: i64,
    created_ms: i64,
    started_ms: Option<i64>,
    finished_ms: Option<i64>,
    error: Option<String>,
}

impl From<RunRow> for Run {
    fn from(row: RunRow) -> Self {
        Self {
            id: row.id,
            name: row.name,
            task: row.task,
            algorithm: row.algorithm,
            spec_json: row.spec_json,
            seed: from_db(row.seed),
            group: row.run_group,
            // The CHECK constraint admits only the five names.
            status: RunStatus::parse(&row.status).unwrap_or(RunStatus::Failed),
            total_steps: from_db(row.total_steps),
            created_ms: row.created_ms,
            started_ms: row.started_ms,
            finished_ms: row.finished_ms,
            error: row.error,
        }
    }
}

/// The most runs one page holds.
pub const MAX_PAGE: u32 = 1000;

impl Store {
    /// Records a queued run.
    pub async fn create_run(&self, run: &NewRun) -> Result<Run, StoreError> {
        let mut runs = self.create_runs(std::slice::from_ref(run)).await?;
        Ok(runs.remove(0))
    }

    /// Records queued runs, all or none (a group of seeds submitted at once); a bad one is
    /// refused before anything is written, its field named `runs[i].<field>` when there
    /// are several.
    pub async fn create_runs(&self, runs: &[NewRun]) -> Result<Vec<Run>, StoreError> {
        for (i, run) in runs.iter().enumerate() {
            let field = |f: &str| {
                if runs.len() == 1 {
                    f.to_string()
                } else {
                    format!("runs[{i}].{f}")
                }
            };
            if run.total_steps == 0 || run.total_steps > i64::MAX as u64 {
                return Err(StoreError::invalid(
                    &field("total_steps"),
                    "must be in 1..=2^63-1",
                ));
            }
            if run.name.trim().is_empty() {
                return Err(StoreError::invalid(&field("name"), "must not be empty"));
            }
        }
        let now = now_ms();
        let mut tx = self.pool.begin().await?;
        let mut created = Vec::with_capacity(runs.len());
        for run in runs {
            let seed = to_db(run.seed);
            let total_steps = to_db(run.total_steps);
            let row = sqlx::query_as!(
                RunRow,
                r#"INSERT INTO runs (name, task, algorithm, spec_json, seed, run_group, status,
                                     total_steps, created_ms)
                   VALUES (?, ?, ?, ?, ?, ?, 'queued', ?, ?)
                   RETURNING id AS "id!", name, task, algorithm, spec_json, seed, run_group,
                             status, total_steps, created_ms, started_ms, finished_ms, error"#,
                run.name,
                run.task,
                run.algorithm,
                run.spec_json,
                seed,
                run.group,
                total_steps,
                now
            )
            .fetch_one(&mut *tx)
            .await?;
            created.push(Run::from(row));
        }
        tx.commit().await?;
        Ok(created)
    }

    /// The run `id`.
    pub async fn get_run(&self, id: i64) -> Result<Run, StoreError> {
        sqlx::query_as!(
            RunRow,
            r#"SELECT id, name, task, algorithm, spec_json, seed, run_group, status, total_steps,
                      created_ms, started_ms, finished_ms, error
               FROM runs WHERE id = ?"#,
            id
        )
        .fetch_optional(&self.pool)
        .await?
        .map(Run::from)
        .ok_or(StoreError::NotFound { what: "run", id })
    }

    /// Runs matching `filter` in its order, `limit` (≤ [`MAX_PAGE`]) at most, after
    /// `cursor`: the previous page's [`RunPage::next_cursor`] (for the newest and oldest
    /// orders the last id it held, so a page stays put while runs are added; for the others
    /// the runs it and the pages before it held).
    pub async fn list_runs(
        &self,
        filter: &RunFilter,
        cursor: Option<i64>,
        limit: u32,
    ) -> Result<RunPage, StoreError> {
        if limit == 0 || limit > MAX_PAGE {
            return Err(StoreError::invalid(
                "page_size",
                format!("must be in 1..={MAX_PAGE}"),
            ));
        }
        let status = filter.status.map(RunStatus::as_str);
        let (task, algorithm, group) = (&filter.task, &filter.algorithm, &filter.group);
        let text = filter.text.as_deref().map(contains_pattern);
        let id = filter
            .text
            .as_deref()
            .and_then(|t| t.trim().parse::<i64>().ok());
        // One more than asked, to know whether a next page exists.
        let fetch = i64::from(limit) + 1;
        let offset = if filter.order.by_id() {
            0
        } else {
            cursor.unwrap_or(0).max(0)
        };
        let rank_by = serde_json::to_string(&filter.rank_by)
            .map_err(|e| StoreError::invalid("rank_by", e.to_string()))?;
        // A statement per order rather than a computed ORDER BY: the id orders walk the
        // primary key in their direction and stop after `fetch` rows.
        let rows = match filter.order {
            RunOrder::Oldest => {
                sqlx::query_as!(
                    RunRow,
                    r#"SELECT id, name, task, algorithm, spec_json, seed, run_group, status,
                              total_steps, created_ms, started_ms, finished_ms, error
                       FROM runs
                       WHERE (?1 IS NULL OR status = ?1) AND (?2 IS NULL OR task = ?2)
                         AND (?3 IS NULL OR algorithm = ?3) AND (?4 IS NULL OR run_group = ?4)
                         AND (?5 IS NULL OR name LIKE ?5 ESCAPE '\' OR run_group LIKE ?5 ESCAPE '\'
                              OR id = ?6)
                         AND (?7 IS NULL OR id > ?7)
                       ORDER BY id ASC
                       LIMIT ?8"#,
                    status,
                    task,
                    algorithm,
                    group,
                    text,
                    id,
                    cursor,
                    fetch
                )
                .fetch_all(&self.pool)
                .await?
            }
            RunOrder::Newest => {
                sqlx::query_as!(
                    RunRow,
                    r#"SELECT id, name, task, algorithm, spec_json, seed, run_group, status,
                              total_steps, created_ms, started_ms, finished_ms, error
                       FROM runs
                       WHERE (?1 IS NULL OR status = ?1) AND (?2 IS NULL OR task = ?2)
                         AND (?3 IS NULL OR algorithm = ?3) AND (?4 IS NULL OR run_group = ?4)
                         AND (?5 IS NULL OR name LIKE ?5 ESCAPE '\' OR run_group LIKE ?5 ESCAPE '\'
                              OR id = ?6)
                         AND (?7 IS NULL OR id < ?7)
                       ORDER BY id DESC
                       LIMIT ?8"#,
                    status,
                    task,
                    algorithm,
                    group,
                    text,
                    id,
                    cursor,
                    fetch
                )
                .fetch_all(&self.pool)
                .await?
            }
            RunOrder::Name => {
                sqlx::query_as!(
                    RunRow,
                    r#"SELECT id, name, task, algorithm, spec_json, seed, run_group, status,
                              total_steps, created_ms, started_ms, finished_ms, error
                       FROM runs
                       WHERE (?1 IS NULL OR status = ?1) AND (?2 IS NULL OR task = ?2)
                         AND (?3 IS NULL OR algorithm = ?3) AND (?4 IS NULL OR run_group = ?4)
                         AND (?5 IS NULL OR name LIKE ?5 ESCAPE '\' OR run_group LIKE ?5 ESCAPE '\'
                              OR id = ?6)
                       ORDER BY name ASC, id DESC
                       LIMIT ?7 OFFSET ?8"#,
                    status,
                    task,
                    algorithm,
                    group,
                    text,
                    id,
                    fetch,
                    offset
                )
                .fetch_all(&self.pool)
                .await?
            }
            RunOrder::Best => {
                // The value of a run: its best checkpoint's first evaluation of its task's
                // ranking metric (what `best_metrics` shows), NULL (last) without one.
                sqlx::query_as!(
                    RunRow,
                    r#"SELECT r.id AS "id!", r.name, r.task, r.algorithm, r.spec_json, r.seed,
                              r.run_group, r.status, r.total_steps, r.created_ms, r.started_ms,
                              r.finished_ms, r.error
                       FROM runs r
                       WHERE (?1 IS NULL OR r.status = ?1) AND (?2 IS NULL OR r.task = ?2)
                         AND (?3 IS NULL OR r.algorithm = ?3) AND (?4 IS NULL OR r.run_group = ?4)
                         AND (?5 IS NULL OR r.name LIKE ?5 ESCAPE '\'
                              OR r.run_group LIKE ?5 ESCAPE '\' OR r.id = ?6)
                       ORDER BY (
                           SELECT m.mean FROM best_checkpoints b
                           JOIN evaluations e ON e.checkpoint_id = b.checkpoint_id
                           JOIN evaluation_metrics m ON m.evaluation_id = e.id
                           WHERE b.run_id = r.id
                             AND m.name = json_extract(?9, '$."' || r.task || '"')
                           ORDER BY e.id LIMIT 1
                       ) DESC NULLS LAST, r.id DESC
                       LIMIT ?7 OFFSET ?8"#,
                    status,
                    task,
                    algorithm,
                    group,
                    text,
                    id,
                    fetch,
                    offset,
                    rank_by
                )
                .fetch_all(&self.pool)
                .await?
            }
        };
        let mut runs: Vec<Run> = rows.into_iter().map(Run::from).collect();
        let total = sqlx::query_scalar!(
            r#"SELECT COUNT(*) AS "n!: i64" FROM runs
               WHERE (?1 IS NULL OR status = ?1) AND (?2 IS NULL OR task = ?2)
                 AND (?3 IS NULL OR algorithm = ?3) AND (?4 IS NULL OR run_group = ?4)
                 AND (?5 IS NULL OR name LIKE ?5 ESCAPE '\' OR run_group LIKE ?5 ESCAPE '\'
                      OR id = ?6)"#,
            status,
            task,
            algorithm,
            group,
            text,
            id
        )
        .fetch_one(&self.pool)
        .await?;
        let next_cursor = if runs.len() > limit as usize {
            runs.truncate(limit as usize);
            if filter.order.by_id() {
                runs.last().map(|r| r.id)
            } else {
                Some(offset + i64::from(limit))
            }
        } else {
            None
        };
        Ok(RunPage {
            runs,
            next_cursor,
            total: from_db(total),
        })
    }

    /// Every run with `status`, oldest first (recovery after a restart: queued and running
    /// runs go back on the queue).
    pub async fn runs_with_status(&self, status: RunStatus) -> Result<Vec<Run>, StoreError> {
        let status = status.as_str();
        Ok(sqlx::query_as!(
            RunRow,
            r#"SELECT id, name, task, algorithm, spec_json, seed, run_group, status, total_steps,
                      created_ms, started_ms, finished_ms, error
               FROM runs WHERE status = ? ORDER BY id"#,
            status
        )
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(Run::from)
        .collect())
    }

    /// Marks a queued (or, resuming, a running) run running; the first start time stays.
    pub async fn start_run(&self, id: i64) -> Result<Run, StoreError> {
        let now = now_ms();
        let row = sqlx::query_as!(
            RunRow,
            r#"UPDATE runs SET status = 'running', started_ms = COALESCE(started_ms, ?)
               WHERE id = ? AND status IN ('queued', 'running')
               RETURNING id AS "id!", name, task, algorithm, spec_json, seed, run_group,
                         status, total_steps, created_ms, started_ms, finished_ms, error"#,
            now,
            id
        )
        .fetch_optional(&self.pool)
        .await?;
        match row {
            Some(row) => Ok(row.into()),
            None => Err(self.transition_error(id, RunStatus::Running).await),
        }
    }

    /// Moves a queued or running run to the final `status` (with `error` for failures).
    pub async fn finish_run(
        &self,
        id: i64,
        status: RunStatus,
        error: Option<&str>,
    ) -> Result<Run, StoreError> {
        if !status.is_final() {
            return Err(StoreError::invalid(
                "status",
                format!("{status} is not final"),
            ));
        }
        let now = now_ms();
        let name = status.as_str();
        let row = sqlx::query_as!(
            RunRow,
            r#"UPDATE runs SET status = ?, finished_ms = ?, error = ?
               WHERE id = ? AND status IN ('queued', 'running')
               RETURNING id AS "id!", name, task, algorithm, spec_json, seed, run_group,
                         status, total_steps, created_ms, started_ms, finished_ms, error"#,
            name,
            now,
            error,
            id
        )
        .fetch_optional(&self.pool)
        .await?;
        match row {
            Some(row) => Ok(row.into()),
            None => Err(self.transition_error(id, status).await),
        }
    }

    async fn transition_error(&self, id: i64, to: RunStatus) -> StoreError {
        match self.get_run(id).await {
            Ok(run) => StoreError::Transition {
                id,
                from: run.status.to_string(),
                to: to.to_string(),
            },
            Err(error) => error,
        }
    }
}
