//! The job queue: validated specs become queued runs; at most `max_concurrent` train at
//! once, each on tokio's blocking pool; every progress point is recorded in one store
//! transaction (metrics, and the checkpoint with its evaluation when one was saved); a
//! cancelled job stops at its next progress point with a checkpoint. After a restart,
//! [`Jobs::recover`] puts queued runs back on the queue and resumes running ones from their
//! last recorded checkpoint, discarding what the dead process recorded after it — so per
//! run and key the metric steps stay strictly increasing, and nothing is recorded twice.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use actuate_proto::convert::check_overrides;
use actuate_proto::error::{rl_error, store_error};
use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_rl::train::{load_scenario_with_overrides, split_overrides};
use actuate_rl::{Progress, RlError, TrainConfig, Trainer};
use actuate_store::{
    NewCheckpoint, NewRun, PointEvaluation, ProgressPoint, Run, RunStatus, Store, StoreError,
    checkpoint_digest, now_ms,
};
use actuate_tasks::Scenario;
use serde::{Deserialize, Serialize};
use tokio::sync::{Semaphore, broadcast};
use tracing::Instrument;

/// What to train: a training config as `actuate train --config` reads it, with the CLI's
/// overrides.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JobSpec {
    /// Display name (default: the config's `name`, else `<task>-<algorithm>`).
    pub name: String,
    /// The training config, TOML. Its `env.scenario`, if any, is a file name in the server's
    /// scenarios directory.
    pub config_toml: String,
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Overrides the config's `total_steps`.
    pub total_steps: Option<u64>,
    /// Group label.
    pub group: String,
    /// `KEY=VALUE` overrides of the config's keys (`actuate train --set`; `scenario.KEY` sets
    /// the scenario's).
    #[serde(default)]
    pub overrides: Vec<String>,
    /// Stops the run (with a checkpoint and an evaluation) at the first progress point after
    /// this many minutes of wall time, counted again from a resume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_minutes: Option<f64>,
    /// Runs recorded before `overrides` existed named insertion's environment and start
    /// region here; read as `scenario.env` and `scenario.region` overrides, never written.
    #[serde(default, skip_serializing)]
    pub env: Option<String>,
    /// See [`env`](Self::env).
    #[serde(default, skip_serializing)]
    pub region: Option<String>,
}

impl JobSpec {
    /// Every override: [`overrides`](Self::overrides), then those of the older records'
    /// `env` and `region`.
    pub fn all_overrides(&self) -> Vec<String> {
        let mut all = self.overrides.clone();
        all.extend(self.env.iter().map(|e| format!("scenario.env={e}")));
        all.extend(self.region.iter().map(|r| format!("scenario.region={r}")));
        all
    }
}

/// Limits and places of the queue.
#[derive(Debug, Clone)]
pub struct JobsConfig {
    /// Where runs write checkpoints (`<data>/runs/<id>/step-<N>`).
    pub data_dir: PathBuf,
    /// Where scenario files named by configs are.
    pub scenarios: PathBuf,
    /// Jobs training at once.
    pub max_concurrent: usize,
    /// Largest step budget accepted.
    pub max_total_steps: u64,
}

impl Default for JobsConfig {
    fn default() -> Self {
        Self {
            data_dir: PathBuf::from("actuate-data"),
            scenarios: PathBuf::from("configs"),
            // One: this machine has two cores, and one training job uses them.
            max_concurrent: 1,
            max_total_steps: 1_000_000_000,
        }
    }
}

/// What watchers of a run hear.
#[derive(Debug, Clone, PartialEq)]
pub enum JobEvent {
    /// A progress point was recorded.
    Progress {
        /// Env step.
        step: u64,
        /// When, Unix ms.
        wall_ms: i64,
        /// The values recorded.
        values: Vec<(String, f64)>,
    },
    /// The run reached a final status.
    Finished(Run),
}

struct Inner {
    store: Store,
    config: JobsConfig,
    slots: Arc<Semaphore>,
    /// Cancel flags of queued and running jobs.
    live: Mutex<HashMap<i64, Arc<AtomicBool>>>,
    /// Of them, the running (the rest are queued).
    running: std::sync::atomic::AtomicUsize,
    /// Each running job's env steps/s at its last progress point.
    steps_per_s: Mutex<HashMap<i64, f64>>,
    events: Mutex<HashMap<i64, broadcast::Sender<JobEvent>>>,
}

/// The queue; clones share it.
#[derive(Clone)]
pub struct Jobs {
    inner: Arc<Inner>,
}

/// A spec made ready to train.
pub struct Prepared {
    /// The config, overrides applied.
    pub cfg: TrainConfig,
    /// Its scenario.
    pub scenario: Scenario,
    /// The scenario as TOML, overrides applied.
    pub scenario_toml: String,
}

/// An error of a job's spec as the client sees it: a bad key set by an override is refused
/// as that override, `spec.overrides[i]` (the last one of the key: later ones win), another
/// as `spec.config_toml.<key>`; a task error (of the server's scenario file) under `spec.`.
fn spec_error(e: RlError, overrides: &[String]) -> ServiceError {
    const TOML: &str = "spec.config_toml";
    match &e {
        RlError::Config { key, message } => match overrides.iter().rposition(|o| {
            let k = o.split_once('=').map_or(o.as_str(), |(k, _)| k.trim());
            k == key || key.starts_with(&format!("{k}."))
        }) {
            Some(i) => ServiceError::bad_request(
                format!("spec.overrides[{i}]"),
                format!("{key}: {message}"),
            ),
            None => rl_error(e, TOML),
        },
        RlError::Task(_) => rl_error(e, TOML).within("spec"),
        _ => rl_error(e, TOML),
    }
}

/// The longest wall-time budget a job may ask for: a week.
pub const MAX_MINUTES: f64 = 7.0 * 24.0 * 60.0;

/// The most seeds one group submission holds.
pub const MAX_GROUP: usize = 64;

/// Checks `spec` and builds its config and scenario (refusals name `spec.<field>`; a bad
/// override `spec.overrides[i]`).
pub(crate) fn prepare(spec: &JobSpec, config: &JobsConfig) -> Result<Prepared, ServiceError> {
    const TOML: &str = "spec.config_toml";
    if spec.config_toml.len() > 256 * 1024 {
        return Err(ServiceError::bad_request(TOML, "more than 256 kB"));
    }
    let extends = toml::from_str::<toml::Table>(&spec.config_toml)
        .is_ok_and(|t| t.contains_key(actuate_tasks::scenario::EXTENDS));
    if extends {
        return Err(ServiceError::bad_request(
            format!("{TOML}.{}", actuate_tasks::scenario::EXTENDS),
            "a config sent to the service is whole: `extends` names a file on the server; \
             send the config with its base's keys written out (`actuate train --config FILE \
             --print-config` prints them)",
        ));
    }
    let overrides = spec.all_overrides();
    check_overrides(&overrides, "spec.overrides")?;
    // An override's own error names it; the config's errors name their key in the TOML.
    let blame = |e: RlError| spec_error(e, &overrides);
    let (config_keys, scenario_keys) = split_overrides(&overrides);
    let mut cfg =
        TrainConfig::from_toml_with_overrides(&spec.config_toml, &config_keys).map_err(blame)?;
    if let Some(seed) = spec.seed {
        cfg.seed = seed;
    }
    if let Some(steps) = spec.total_steps {
        cfg.total_steps = steps;
    }
    if let Some(m) = spec.max_minutes
        && !(m > 0.0 && m <= MAX_MINUTES)
    {
        return Err(ServiceError::bad_request(
            "spec.max_minutes",
            format!("{m} is outside (0, {MAX_MINUTES}]"),
        ));
    }
    if cfg.total_steps == 0 || cfg.total_steps > config.max_total_steps {
        return Err(ServiceError::bad_request(
            "spec.total_steps",
            format!(
                "{} is outside 1..={}",
                cfg.total_steps, config.max_total_steps
            ),
        ));
    }
    cfg.validate().map_err(|e| rl_error(e, TOML))?;
    if cfg.init_from.is_some() {
        // A path on the server's disk, outside what the service records: not for clients.
        return Err(ServiceError::bad_request(
            format!("{TOML}.init_from"),
            "the service starts runs from scratch or from demonstrations; a checkpoint \
             path is for `actuate train --init-from`",
        ));
    }
    if let Some(p) = &cfg.env.scenario {
        let bare = p.components().count() == 1 && p.file_name().is_some_and(|n| n == p.as_os_str());
        if !bare {
            return Err(ServiceError::bad_request(
                format!("{TOML}.env.scenario"),
                "name a scenario file of the server's scenarios directory (no path)",
            ));
        }
    }
    let (scenario, scenario_toml) =
        load_scenario_with_overrides(&cfg, &config.scenarios, &scenario_keys).map_err(|e| {
            // The one file a config names is its scenario.
            let missing_file = matches!(e, RlError::Io { .. });
            let error = blame(e);
            if missing_file && error.code == ServiceErrorCode::BadRequest {
                error.with_field(format!("{TOML}.env.scenario"))
            } else {
                error
            }
        })?;
    Ok(Prepared {
        cfg,
        scenario,
        scenario_toml,
    })
}

/// The run to record for `spec`, trained with `cfg`.
fn new_run(spec: &JobSpec, cfg: &TrainConfig) -> Result<NewRun, ServiceError> {
    let name = match (spec.name.trim(), &cfg.name) {
        ("", Some(n)) => n.clone(),
        ("", None) => format!("{}-{}", cfg.env.task, algorithm_name(cfg)),
        (n, _) => n.to_string(),
    };
    let spec_json = serde_json::to_string(spec)
        .map_err(|e| ServiceError::internal_because("recording the job", e))?;
    Ok(NewRun {
        name,
        task: cfg.env.task.name().to_string(),
        algorithm: algorithm_name(cfg).into(),
        spec_json,
        seed: cfg.seed,
        group: spec.group.clone(),
        total_steps: cfg.total_steps,
    })
}

/// The values of a progress point, in the store's keys.
fn point_values(p: &Progress) -> Vec<(String, f64)> {
    let mut values = vec![
        ("episodes".to_string(), p.episodes as f64),
        ("steps_per_s".to_string(), p.steps_per_s),
        ("updates".to_string(), p.updates as f64),
    ];
    if let Some(r) = p.mean_return {
        values.push(("mean_return".into(), r));
    }
    if let Some(losses) = p.losses.as_object() {
        for (k, v) in losses {
            if let Some(x) = v.as_f64() {
                values.push((format!("train/{k}"), x));
            }
        }
    }
    if let Some(e) = &p.eval {
        values.push(("eval/mean_return".into(), e.mean_return.mean));
        for (k, m) in &e.metrics {
            values.push((format!("eval/{k}"), m.mean));
        }
    }
    // The store keeps finite values only; a diverged loss is left out, not recorded as 0.
    values.retain(|(_, v)| v.is_finite());
    values
}

fn point_evaluation(p: &Progress, cfg: &TrainConfig) -> Option<PointEvaluation> {
    let e = p.eval.as_ref()?;
    let n = e.episodes as u32;
    let mut metrics = crate::convert::summaries(e, n);
    metrics.retain(|_, m| m.mean.is_finite() && m.ci95.is_finite());
    Some(PointEvaluation {
        scenario: cfg
            .env
            .scenario
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        episodes: n.max(1),
        seed: e.seed,
        metrics,
    })
}

impl Jobs {
    /// A queue over `store`.
    pub fn new(store: Store, config: JobsConfig) -> Self {
        // The registry counts the jobs `recover` queues, before any server starts.
        actuate_proto::telemetry::metrics();
        Self {
            inner: Arc::new(Inner {
                slots: Arc::new(Semaphore::new(config.max_concurrent.max(1))),
                store,
                config,
                live: Mutex::new(HashMap::new()),
                running: std::sync::atomic::AtomicUsize::new(0),
                steps_per_s: Mutex::new(HashMap::new()),
                events: Mutex::new(HashMap::new()),
            }),
        }
    }

    /// Sets the queue's gauges from its state: the live jobs, of them the running.
    fn report_queue(&self) {
        let live = self.inner.live.lock().map_or(0, |l| l.len());
        self.set_queue_gauges(live);
    }

    /// [`Self::report_queue`] with the number of live jobs known (the caller holds the lock).
    fn set_queue_gauges(&self, live: usize) {
        let running = self.inner.running.load(Ordering::Relaxed).min(live);
        metrics::gauge!("actuate_training_jobs", "state" => "queued").set((live - running) as f64);
        metrics::gauge!("actuate_training_jobs", "state" => "running").set(running as f64);
    }

    /// Records run `id`'s env steps/s (`None`: it stopped) and sets the running jobs' sum.
    fn report_speed(&self, id: i64, steps_per_s: Option<f64>) {
        let Ok(mut speeds) = self.inner.steps_per_s.lock() else {
            return;
        };
        match steps_per_s {
            Some(v) if v.is_finite() => speeds.insert(id, v),
            _ => speeds.remove(&id),
        };
        metrics::gauge!("actuate_training_env_steps_per_second").set(speeds.values().sum::<f64>());
    }

    /// The records.
    pub fn store(&self) -> &Store {
        &self.inner.store
    }

    /// The queue's configuration.
    pub fn config(&self) -> &JobsConfig {
        &self.inner.config
    }

    /// Checks `spec` (nothing is recorded when it is refused), records a queued run and
    /// puts it on the queue.
    pub async fn submit(&self, spec: JobSpec) -> Result<Run, ServiceError> {
        let prepared = self.check(&spec).await?;
        let new = new_run(&spec, &prepared.cfg)?;
        let run = self
            .inner
            .store
            .create_run(&new)
            .await
            .map_err(|e| store_error(e, "spec"))?;
        self.enqueue(run.clone());
        Ok(run)
    }

    /// Checks `spec` as [`submit`](Self::submit) does, building its envs and networks,
    /// and records nothing: what it would train.
    pub async fn check(&self, spec: &JobSpec) -> Result<Prepared, ServiceError> {
        let config = self.inner.config.clone();
        let checked = spec.clone();
        tokio::task::spawn_blocking(move || {
            let p = prepare(&checked, &config)?;
            // Building the envs and networks catches what the config alone cannot.
            Trainer::new(
                p.cfg.clone(),
                p.scenario.clone(),
                p.scenario_toml.clone(),
                PathBuf::new(),
            )
            .map_err(|e| spec_error(e, &checked.all_overrides()))?;
            Ok::<_, ServiceError>(p)
        })
        .await
        .map_err(|e| ServiceError::internal_because("checking the job", e))?
    }

    /// One run of `spec` per seed, in one group (`spec.group`, else `<name>-<Unix ms>`),
    /// recorded all or none: the job is checked once (seeds change no shape), then every
    /// run is written in one transaction and queued.
    pub async fn submit_group(
        &self,
        spec: JobSpec,
        seeds: &[u64],
    ) -> Result<(String, Vec<Run>), ServiceError> {
        if seeds.is_empty() || seeds.len() > MAX_GROUP {
            return Err(ServiceError::bad_request(
                "seeds",
                format!("give 1 to {MAX_GROUP} seeds, not {}", seeds.len()),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(twice) = seeds.iter().find(|s| !seen.insert(**s)) {
            return Err(ServiceError::bad_request(
                "seeds",
                format!("seed {twice} is given twice"),
            ));
        }
        let first = JobSpec {
            seed: Some(seeds[0]),
            ..spec.clone()
        };
        let prepared = self.check(&first).await?;
        let mut group = spec.group.trim().to_string();
        let mut runs = Vec::with_capacity(seeds.len());
        for &seed in seeds {
            let one = JobSpec {
                seed: Some(seed),
                ..spec.clone()
            };
            let mut cfg = prepared.cfg.clone();
            cfg.seed = seed;
            let mut new = new_run(&one, &cfg)?;
            if group.is_empty() {
                group = format!("{}-{}", new.name, now_ms());
            }
            new.group.clone_from(&group);
            let mut recorded = one;
            recorded.group.clone_from(&group);
            new.spec_json = serde_json::to_string(&recorded)
                .map_err(|e| ServiceError::internal_because("recording the job", e))?;
            runs.push(new);
        }
        let runs = self
            .inner
            .store
            .create_runs(&runs)
            .await
            .map_err(|e| store_error(e, "spec"))?;
        for run in &runs {
            self.enqueue(run.clone());
        }
        Ok((group, runs))
    }

    /// Puts the runs a stopped process left queued or running back on the queue (running
    /// ones resume from their last checkpoint); returns how many.
    pub async fn recover(&self) -> Result<usize, StoreError> {
        let store = &self.inner.store;
        let mut runs = store.runs_with_status(RunStatus::Running).await?;
        runs.extend(store.runs_with_status(RunStatus::Queued).await?);
        runs.sort_by_key(|r| r.id);
        let n = runs.len();
        for run in runs {
            self.enqueue(run);
        }
        Ok(n)
    }

    /// Cancels run `id`: a queued run at once, a running one at its next progress point.
    pub async fn cancel(&self, id: i64) -> Result<Run, ServiceError> {
        let store = &self.inner.store;
        let run = store
            .get_run(id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        if run.status.is_final() {
            return Err(ServiceError::new(
                ServiceErrorCode::FailedPrecondition,
                format!("run {id} is {} already", run.status),
            )
            .with_field("run_id"));
        }
        let flag = self
            .inner
            .live
            .lock()
            .ok()
            .and_then(|l| l.get(&id).cloned());
        if let Some(flag) = &flag {
            flag.store(true, Ordering::Relaxed);
        }
        if run.status == RunStatus::Queued {
            // Not started: finish it here (the queued task sees the flag and leaves).
            match store.finish_run(id, RunStatus::Cancelled, None).await {
                Ok(run) => {
                    match &flag {
                        Some(flag) => self.retire(id, flag, Some(run.clone())),
                        None => self.publish(id, JobEvent::Finished(run.clone())),
                    }
                    return Ok(run);
                }
                // It started meanwhile: the flag stops it.
                Err(StoreError::Transition { .. }) => {}
                Err(e) => return Err(store_error(e, "run_id")),
            }
        }
        store
            .get_run(id)
            .await
            .map_err(|e| store_error(e, "run_id"))
    }

    /// Events of run `id` from now on. For a run that is not queued or running here the
    /// receiver is closed at once (no channel is kept for it: watching finished runs leaves
    /// nothing behind).
    pub fn subscribe(&self, id: i64) -> broadcast::Receiver<JobEvent> {
        // Lock order events → live, as where a finished job's entries go.
        let mut events = self.inner.events.lock().unwrap_or_else(|p| p.into_inner());
        let live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        if !live.contains_key(&id) {
            return broadcast::channel(1).1;
        }
        events
            .entry(id)
            .or_insert_with(|| broadcast::channel(256).0)
            .subscribe()
    }

    /// Whether run `id` is queued or running in this process.
    pub fn is_live(&self, id: i64) -> bool {
        let live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        live.contains_key(&id)
    }

    fn publish(&self, id: i64, event: JobEvent) {
        let events = self.inner.events.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(tx) = events.get(&id) {
            let _ = tx.send(event);
        }
    }

    fn enqueue(&self, run: Run) {
        let flag = Arc::new(AtomicBool::new(false));
        if let Ok(mut live) = self.inner.live.lock() {
            live.insert(run.id, flag.clone());
        }
        self.report_queue();
        let jobs = self.clone();
        // Its own trace (the job outlives the call that queued it), following that call.
        let span = tracing::info_span!(parent: None, "train", run_id = run.id);
        span.follows_from(tracing::Span::current());
        tracing::info!(parent: &span, "queued");
        let work = async move {
            let Ok(_permit) = jobs.inner.slots.clone().acquire_owned().await else {
                return;
            };
            let id = run.id;
            let mut finished = None;
            if !flag.load(Ordering::Relaxed) {
                jobs.inner.running.fetch_add(1, Ordering::Relaxed);
                jobs.report_queue();
                tracing::info!("started");
                let outcome = jobs.train(run, flag.clone()).await;
                jobs.inner.running.fetch_sub(1, Ordering::Relaxed);
                jobs.report_speed(id, None);
                let (status, error) = match outcome {
                    Ok(true) => (RunStatus::Cancelled, None),
                    Ok(false) => (RunStatus::Succeeded, None),
                    Err(e) => (RunStatus::Failed, Some(e.message)),
                };
                match &error {
                    Some(reason) => tracing::warn!(%status, reason, "finished"),
                    None => tracing::info!(%status, "finished"),
                }
                let store = &jobs.inner.store;
                finished = retry(FINAL_STATUS_RETRY, || {
                    store.finish_run(id, status, error.as_deref())
                })
                .await
                .inspect_err(|e| {
                    tracing::error!(error = %e, %status,
                        "the run's final status could not be recorded; it stays running in the \
                         records until the service restarts and resumes it");
                })
                .ok();
            }
            jobs.retire(id, &flag, finished);
        };
        tokio::spawn(work.instrument(span));
    }

    /// Drops run `id`'s live entry and channel if they are still the job of `flag`'s
    /// (`recover` may have queued the run again already, with a new flag, and its watchers
    /// must keep their channel), then sends `finished` on the channel. Both under the same
    /// locks, so a watcher that has received `Finished` finds the run no longer live.
    fn retire(&self, id: i64, flag: &Arc<AtomicBool>, finished: Option<Run>) {
        // Lock order events → live, as in `subscribe`.
        let mut events = self.inner.events.lock().unwrap_or_else(|p| p.into_inner());
        let mut live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        let tx = if live.get(&id).is_some_and(|f| Arc::ptr_eq(f, flag)) {
            live.remove(&id);
            events.remove(&id)
        } else {
            events.get(&id).cloned()
        };
        self.set_queue_gauges(live.len());
        if let (Some(tx), Some(run)) = (tx, finished) {
            let _ = tx.send(JobEvent::Finished(run));
        }
    }

    /// Trains run `run` to its end; `Ok(true)` when it was cancelled.
    async fn train(&self, run: Run, cancel: Arc<AtomicBool>) -> Result<bool, ServiceError> {
        let store = self.inner.store.clone();
        let data_dir = self.inner.config.data_dir.clone();
        let id = run.id;
        store
            .start_run(id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let latest = store
            .latest_checkpoint(id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        // What a dead process recorded past the checkpoint is replayed, so it goes first.
        let resume_from = latest.as_ref().map_or(0, |c| c.step);
        store
            .discard_metrics_after(id, resume_from)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let spec: JobSpec = serde_json::from_str(&run.spec_json)
            .map_err(|e| ServiceError::internal_because("reading the job's spec", e))?;
        let config = self.inner.config.clone();
        let handle = tokio::runtime::Handle::current();
        let jobs = self.clone();
        let span = tracing::Span::current();
        tokio::task::spawn_blocking(move || {
            let _entered = span.enter();
            let mut trainer = match &latest {
                Some(c) => {
                    let dir = c
                        .verify(&data_dir)
                        .map_err(|e| store_error(e, "checkpoint"))?;
                    Trainer::resume(&dir).map_err(|e| rl_error(e, "checkpoint"))?
                }
                None => {
                    let p = prepare(&spec, &config)?;
                    let out = data_dir.join("runs").join(id.to_string());
                    Trainer::new(p.cfg, p.scenario, p.scenario_toml, out)
                        .map_err(|e| rl_error(e, "spec.config_toml"))?
                }
            };
            let cfg = trainer.config().clone();
            let mut failure: Option<ServiceError> = None;
            let mut last_step = resume_from;
            let max_wall_s = spec.max_minutes.map(|m| m * 60.0);
            let result = trainer.run_until(None, max_wall_s, &cancel, |p| {
                if failure.is_some() {
                    return;
                }
                jobs.report_speed(id, Some(p.steps_per_s));
                metrics::counter!("actuate_training_env_steps_total")
                    .increment(p.step.saturating_sub(last_step));
                last_step = p.step;
                match record(&handle, &store, &data_dir, id, p, &cfg) {
                    Ok(event) => jobs.publish(id, event),
                    Err(e) => {
                        failure = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            });
            if let Some(e) = failure {
                return Err(e);
            }
            result.map_err(|e| rl_error(e, "spec.config_toml"))?;
            Ok(cancel.load(Ordering::Relaxed))
        })
        .await
        .map_err(|e| {
            tracing::error!(error = %e, "the training job panicked");
            ServiceError::internal("training (the job panicked)")
        })?
    }
}

/// How often and how far apart a run's final status write is tried.
#[derive(Debug, Clone, Copy)]
pub struct RetryPolicy {
    /// Tries in all.
    pub attempts: u32,
    /// The wait after the first failure, doubled after each next one.
    pub first_delay: std::time::Duration,
}

/// The final status write: 6 tries over about 3 s (the records' busy timeout already waits on
/// a locked database; these are for what outlasts it).
pub const FINAL_STATUS_RETRY: RetryPolicy = RetryPolicy {
    attempts: 6,
    first_delay: std::time::Duration::from_millis(100),
};

/// `op` until it succeeds, its error is not worth another try (a refused transition, a
/// missing run), or `policy`'s tries are spent; each failure is logged.
pub async fn retry<T, F, Fut>(policy: RetryPolicy, mut op: F) -> Result<T, StoreError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, StoreError>>,
{
    let mut delay = policy.first_delay;
    let mut attempt = 1;
    loop {
        match op().await {
            Ok(value) => return Ok(value),
            Err(e) if attempt >= policy.attempts || !transient(&e) => return Err(e),
            Err(e) => {
                tracing::warn!(attempt, error = %e, "recording failed; trying again");
                tokio::time::sleep(delay).await;
                delay *= 2;
                attempt += 1;
            }
        }
    }
}

/// Whether a store error may pass if tried again (the database or the disk, not the request).
fn transient(e: &StoreError) -> bool {
    matches!(e, StoreError::Database(_) | StoreError::Io { .. })
}

pub(crate) fn algorithm_name(cfg: &TrainConfig) -> &'static str {
    match cfg.algorithm {
        actuate_rl::config::Algorithm::Ppo => "ppo",
        actuate_rl::config::Algorithm::Sac => "sac",
    }
}

/// Records progress point `p` of run `id` (from the training thread).
fn record(
    handle: &tokio::runtime::Handle,
    store: &Store,
    data_dir: &Path,
    id: i64,
    p: &Progress,
    cfg: &TrainConfig,
) -> Result<JobEvent, ServiceError> {
    let values = point_values(p);
    let keyed: Vec<(&str, f64)> = values.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    let checkpoint = match &p.checkpoint {
        None => None,
        Some(dir) => {
            let (sha256, bytes) = checkpoint_digest(dir)
                .map_err(|e| ServiceError::internal_because("hashing the checkpoint", e))?;
            let path = dir
                .strip_prefix(data_dir)
                .unwrap_or(dir)
                .display()
                .to_string();
            Some(NewCheckpoint {
                run_id: id,
                step: p.step,
                path,
                sha256,
                bytes,
            })
        }
    };
    let evaluation = checkpoint.as_ref().and_then(|_| point_evaluation(p, cfg));
    let wall_ms = now_ms();
    // The trainer writes a checkpoint at every new best, so a best point always has one.
    let best = p.new_best && checkpoint.is_some();
    let point = ProgressPoint {
        step: p.step,
        wall_ms,
        values: &keyed,
        checkpoint,
        evaluation,
        best,
    };
    handle
        .block_on(store.record_progress(id, &point))
        .map_err(|e| store_error(e, "progress"))?;
    Ok(JobEvent::Progress {
        step: p.step,
        wall_ms,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    const QUICK: RetryPolicy = RetryPolicy {
        attempts: 4,
        first_delay: std::time::Duration::from_millis(1),
    };

    fn disk_error() -> StoreError {
        StoreError::Io {
            path: "/data/actuate.db".into(),
            source: std::io::Error::other("disk busy"),
        }
    }

    #[test]
    fn a_run_recorded_with_env_and_region_resumes_with_them_as_overrides() {
        let old = r#"{"name": "", "config_toml": "x", "seed": null, "total_steps": null,
                      "env": "lshape2d", "region": "G", "group": ""}"#;
        let spec: JobSpec = serde_json::from_str(old).unwrap();
        assert_eq!(
            spec.all_overrides(),
            ["scenario.env=lshape2d", "scenario.region=G"]
        );
        let written = serde_json::to_string(&spec).unwrap();
        assert!(!written.contains("region"), "{written}");
    }

    #[test]
    fn the_last_override_of_a_key_takes_the_blame() {
        let overrides = [
            "ppo.learning_rate=1e-4".to_string(),
            "ppo.learning_rate=-1".into(),
        ];
        let e = spec_error(
            RlError::config("ppo.learning_rate", "must be positive"),
            &overrides,
        );
        assert_eq!(e.field.as_deref(), Some("spec.overrides[1]"));
        let e = spec_error(RlError::config("ppo.n_steps", "too small"), &overrides);
        assert_eq!(e.field.as_deref(), Some("spec.config_toml.ppo.n_steps"));
    }

    #[tokio::test]
    async fn the_final_status_write_is_tried_again_until_it_lands() {
        let calls = Cell::new(0);
        let result = retry(QUICK, || {
            calls.set(calls.get() + 1);
            let n = calls.get();
            async move { if n < 3 { Err(disk_error()) } else { Ok(n) } }
        })
        .await;
        assert_eq!((result.unwrap(), calls.get()), (3, 3));
    }

    #[tokio::test]
    async fn a_refused_transition_is_not_tried_again_and_tries_run_out() {
        let calls = Cell::new(0);
        let refused = retry(QUICK, || {
            calls.set(calls.get() + 1);
            async {
                Err::<(), _>(StoreError::Transition {
                    id: 1,
                    from: "succeeded".into(),
                    to: "failed".into(),
                })
            }
        })
        .await;
        assert!(matches!(refused, Err(StoreError::Transition { .. })));
        assert_eq!(calls.get(), 1);
        calls.set(0);
        let spent = retry(QUICK, || {
            calls.set(calls.get() + 1);
            async { Err::<(), _>(disk_error()) }
        })
        .await;
        assert!(spent.is_err());
        assert_eq!(calls.get(), QUICK.attempts);
    }
}
