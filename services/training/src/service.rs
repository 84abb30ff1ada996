//! The tonic implementation of `actuate.training.v1.Training`.

use std::collections::{BTreeMap, HashMap};
use std::pin::Pin;

use actuate_proto::error::{checkpoint_error, rl_error, store_error};
use actuate_proto::tonic::{Request, Response, Status};
use actuate_proto::training::v1 as pb;
use actuate_proto::training::v1::training_server::Training;
use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_rl::{Policy, TrainConfig};
use actuate_store::{NewBaseline, NewEvaluation, Run, RunFilter, RunOrder};
use actuate_tasks::{ScenarioCatalog, TaskKind};
use tokio::sync::broadcast;
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;

use crate::convert::{self, job, job_spec, page_token, status_filter};
use crate::jobs::{JobEvent, Jobs, algorithm_name};
use crate::tables;

/// Page size when a request leaves it at 0.
const DEFAULT_PAGE: u32 = 50;
/// Most episodes one Evaluate call may run.
const MAX_EVAL_EPISODES: u32 = 1000;

/// The training service over a [`Jobs`] queue.
#[derive(Clone)]
pub struct TrainingService {
    jobs: Jobs,
    catalog: std::sync::Arc<ScenarioCatalog>,
}

impl TrainingService {
    /// A service over `jobs`.
    pub fn new(jobs: Jobs) -> Self {
        let catalog = std::sync::Arc::new(ScenarioCatalog::load(&jobs.config().scenarios));
        Self { jobs, catalog }
    }

    async fn job_of(&self, run: &Run) -> Result<pb::Job, ServiceError> {
        let store = self.jobs.store();
        let step = store
            .latest_step(run.id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let best = store
            .best_checkpoint(run.id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let metrics = store
            .best_metrics(&[run.id])
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        Ok(job(
            run,
            step.unwrap_or(0),
            best.map_or(0, |c| c.id),
            metrics.get(&run.id),
        ))
    }

    async fn get(&self, id: i64) -> Result<pb::Job, ServiceError> {
        let run = self
            .jobs
            .store()
            .get_run(id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        self.job_of(&run).await
    }
}

fn page_size(page: &Option<actuate_proto::common::v1::PageRequest>) -> (u32, String) {
    match page {
        Some(p) => (
            if p.page_size == 0 {
                DEFAULT_PAGE
            } else {
                p.page_size
            },
            p.page_token.clone(),
        ),
        None => (DEFAULT_PAGE, String::new()),
    }
}

type EventStream = Pin<Box<dyn Stream<Item = Result<pb::JobEvent, Status>> + Send>>;

/// The progress points a watcher has been sent, up to `last`.
struct Watcher {
    tx: tokio::sync::mpsc::Sender<Result<pb::JobEvent, Status>>,
    last: Option<u64>,
}

impl Watcher {
    /// Sends the point at `step` unless it was sent already; `false` once the client is gone.
    async fn progress(&mut self, step: u64, wall_ms: i64, values: BTreeMap<String, f64>) -> bool {
        if self.last.is_some_and(|l| step <= l) {
            return true;
        }
        let event = pb::JobEvent {
            event: Some(pb::job_event::Event::Progress(pb::ProgressPoint {
                step,
                wall_ms,
                values: values.into_iter().collect(),
            })),
        };
        if self.tx.send(Ok(event)).await.is_err() {
            return false;
        }
        self.last = Some(step);
        true
    }
}

#[actuate_proto::tonic::async_trait]
impl Training for TrainingService {
    async fn submit_job(
        &self,
        request: Request<pb::SubmitJobRequest>,
    ) -> Result<Response<pb::SubmitJobResponse>, Status> {
        let spec = job_spec(request.into_inner().spec)?;
        let run = self.jobs.submit(spec).await?;
        Ok(Response::new(pb::SubmitJobResponse {
            job: Some(self.job_of(&run).await?),
        }))
    }

    async fn get_job(
        &self,
        request: Request<pb::GetJobRequest>,
    ) -> Result<Response<pb::Job>, Status> {
        Ok(Response::new(self.get(request.into_inner().run_id).await?))
    }

    async fn list_jobs(
        &self,
        request: Request<pb::ListJobsRequest>,
    ) -> Result<Response<pb::ListJobsResponse>, Status> {
        let r = request.into_inner();
        let text = |s: String| (!s.is_empty()).then_some(s);
        let filter = RunFilter {
            status: status_filter(r.status)?,
            task: text(r.task),
            algorithm: text(r.algorithm),
            group: text(r.group),
            text: text(r.text.trim().to_string()),
            order: run_order(&r.order)?,
            // The order `best` ranks each task's runs by its main metric.
            rank_by: TaskKind::ALL
                .iter()
                .filter_map(|t| Some((t.name().to_string(), t.main_metric()?.name.to_string())))
                .collect(),
        };
        let (size, token) = page_size(&r.page);
        let before = page_token(&token)?;
        let store = self.jobs.store();
        let page = store
            .list_runs(&filter, before, size)
            .await
            .map_err(|e| store_error(e, "page.page_size"))?;
        let ids: Vec<i64> = page.runs.iter().map(|run| run.id).collect();
        let steps = store
            .latest_steps(&ids)
            .await
            .map_err(|e| store_error(e, "page"))?;
        let best = store
            .best_checkpoint_ids(&ids)
            .await
            .map_err(|e| store_error(e, "page"))?;
        let metrics = store
            .best_metrics(&ids)
            .await
            .map_err(|e| store_error(e, "page"))?;
        let jobs = page
            .runs
            .iter()
            .map(|run| {
                let step = steps.get(&run.id).copied().unwrap_or(0);
                let best_id = best.get(&run.id).copied().unwrap_or(0);
                job(run, step, best_id, metrics.get(&run.id))
            })
            .collect();
        Ok(Response::new(pb::ListJobsResponse {
            jobs,
            next_page_token: page
                .next_cursor
                .map(|id| id.to_string())
                .unwrap_or_default(),
            total: page.total,
        }))
    }

    async fn cancel_job(
        &self,
        request: Request<pb::CancelJobRequest>,
    ) -> Result<Response<pb::Job>, Status> {
        let run = self.jobs.cancel(request.into_inner().run_id).await?;
        Ok(Response::new(self.job_of(&run).await?))
    }

    type WatchJobStream = EventStream;

    async fn watch_job(
        &self,
        request: Request<pb::WatchJobRequest>,
    ) -> Result<Response<EventStream>, Status> {
        let r = request.into_inner();
        let id = r.run_id;
        // Subscribe before reading the records, so nothing falls between the two.
        let mut live = self.jobs.subscribe(id);
        let this = self.clone();
        this.get(id).await?;
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        tokio::spawn(async move {
            let store = this.jobs.store().clone();
            let mut watcher = Watcher {
                tx,
                last: (r.after_step > 0).then_some(r.after_step),
            };
            // What is recorded already, grouped by step; then live events after it.
            loop {
                let points = match store.metrics_after(id, watcher.last).await {
                    Ok(p) => p,
                    Err(e) => {
                        let error = Status::from(store_error(e, "run_id"));
                        let _ = watcher.tx.send(Err(error)).await;
                        return;
                    }
                };
                let mut by_step: BTreeMap<u64, (i64, BTreeMap<String, f64>)> = BTreeMap::new();
                for p in points {
                    let entry = by_step
                        .entry(p.step)
                        .or_insert((p.wall_ms, BTreeMap::new()));
                    entry.1.insert(p.key, p.value);
                }
                for (step, (wall_ms, values)) in by_step {
                    if !watcher.progress(step, wall_ms, values).await {
                        return;
                    }
                }
                let Ok(job) = this.get(id).await else { return };
                if job.status != pb::JobStatus::Queued as i32
                    && job.status != pb::JobStatus::Running as i32
                {
                    let event = pb::job_event::Event::Job(job);
                    let _ = watcher
                        .tx
                        .send(Ok(pb::JobEvent { event: Some(event) }))
                        .await;
                    return;
                }
                // Follow live events until the run ends; on lag, read the records again.
                let idle = loop {
                    match live.recv().await {
                        Ok(JobEvent::Progress {
                            step,
                            wall_ms,
                            values,
                        }) => {
                            let values = values.into_iter().collect();
                            if !watcher.progress(step, wall_ms, values).await {
                                return;
                            }
                        }
                        Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => break false,
                        Err(broadcast::error::RecvError::Closed) => break !this.jobs.is_live(id),
                    }
                };
                // Finished or lagged: the records hold the rest; the outer loop sends it and
                // the final job at once. Closed with no job here training it (the records
                // call it running before `recover` put it back): poll the records.
                if idle {
                    tokio::time::sleep(std::time::Duration::from_millis(250)).await;
                }
                live = this.jobs.subscribe(id);
            }
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn get_metrics(
        &self,
        request: Request<pb::GetMetricsRequest>,
    ) -> Result<Response<pb::GetMetricsResponse>, Status> {
        let r = request.into_inner();
        let store = self.jobs.store();
        store
            .get_run(r.run_id)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let keys = if r.keys.is_empty() {
            store
                .metric_keys(r.run_id)
                .await
                .map_err(|e| store_error(e, "run_id"))?
        } else {
            r.keys
        };
        if let (Some(from), Some(to)) = (r.from_step, r.to_step)
            && from > to
        {
            return Err(ServiceError::bad_request(
                "from_step",
                format!("{from} is after to_step {to}"),
            )
            .into());
        }
        if r.keys_only {
            let series = keys
                .into_iter()
                .map(|key| pb::MetricSeries {
                    key,
                    ..Default::default()
                })
                .collect();
            return Ok(Response::new(pb::GetMetricsResponse { series }));
        }
        // The series at once, each on a connection of the pool (sqlite's readers do not wait
        // for each other), in the order asked.
        let mut calls = tokio::task::JoinSet::new();
        let run_id = r.run_id;
        for (i, key) in keys.into_iter().enumerate() {
            let store = store.clone();
            let (range, max_points) = ((r.from_step, r.to_step), r.max_points as usize);
            calls.spawn(async move {
                let points = store.metric_envelope(run_id, &key, range, max_points).await;
                (i, key, points)
            });
        }
        let mut done = Vec::with_capacity(calls.len());
        while let Some(call) = calls.join_next().await {
            done.push(call.map_err(|e| ServiceError::internal_because("reading a series", e))?);
        }
        done.sort_by_key(|(i, ..)| *i);
        let mut series = Vec::with_capacity(done.len());
        for (_, key, points) in done {
            let points = points.map_err(|e| store_error(e, "keys"))?;
            series.push(pb::MetricSeries {
                key,
                steps: points.iter().map(|p| p.step).collect(),
                values: points.iter().map(|p| p.value).collect(),
                min: points.iter().map(|p| p.min).collect(),
                max: points.iter().map(|p| p.max).collect(),
                wall_ms: points.iter().map(|p| p.wall_ms).collect(),
            });
        }
        Ok(Response::new(pb::GetMetricsResponse { series }))
    }

    async fn list_checkpoints(
        &self,
        request: Request<pb::ListCheckpointsRequest>,
    ) -> Result<Response<pb::ListCheckpointsResponse>, Status> {
        let r = request.into_inner();
        let store = self.jobs.store();
        let run = (r.run_id != 0).then_some(r.run_id);
        if let Some(id) = run {
            store
                .get_run(id)
                .await
                .map_err(|e| store_error(e, "run_id"))?;
        }
        let (size, token) = page_size(&r.page);
        if size > 1000 {
            return Err(ServiceError::bad_request("page.page_size", "must be in 1..=1000").into());
        }
        let checkpoints = store
            .list_checkpoints(run, page_token(&token)?, size)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let next = if checkpoints.len() == size as usize {
            checkpoints
                .last()
                .map(|c| c.id.to_string())
                .unwrap_or_default()
        } else {
            String::new()
        };
        let runs: Vec<i64> = checkpoints.iter().map(|c| c.run_id).collect();
        let best = store
            .best_checkpoint_ids(&runs)
            .await
            .map_err(|e| store_error(e, "run_id"))?;
        let is_best = |c: &actuate_store::Checkpoint| best.get(&c.run_id) == Some(&c.id);
        Ok(Response::new(pb::ListCheckpointsResponse {
            checkpoints: checkpoints
                .iter()
                .map(|c| convert::checkpoint(c, is_best(c)))
                .collect(),
            next_page_token: next,
        }))
    }

    async fn list_evaluations(
        &self,
        request: Request<pb::ListEvaluationsRequest>,
    ) -> Result<Response<pb::ListEvaluationsResponse>, Status> {
        let r = request.into_inner();
        let store = self.jobs.store();
        let (run, evaluations) = match (r.checkpoint_id, r.run_id) {
            (0, 0) => {
                return Err(ServiceError::bad_request(
                    "checkpoint_id",
                    "name a checkpoint_id or a run_id",
                )
                .into());
            }
            (0, run) => {
                let run = store
                    .get_run(run)
                    .await
                    .map_err(|e| store_error(e, "run_id"))?;
                let evaluations = store.evaluations_of_run(run.id).await;
                (run, evaluations)
            }
            (c, _) => {
                let checkpoint = store
                    .get_checkpoint(c)
                    .await
                    .map_err(|e| store_error(e, "checkpoint_id"))?;
                let run = store
                    .get_run(checkpoint.run_id)
                    .await
                    .map_err(|e| store_error(e, "checkpoint_id"))?;
                (run, store.evaluations_of_checkpoint(c).await)
            }
        };
        let evaluations = evaluations.map_err(|e| store_error(e, "run_id"))?;
        let task = TaskKind::from_name(&run.task).ok();
        Ok(Response::new(pb::ListEvaluationsResponse {
            evaluations: evaluations
                .iter()
                .map(|e| convert::evaluation(e, task))
                .collect(),
        }))
    }

    async fn evaluate(
        &self,
        request: Request<pb::EvaluateRequest>,
    ) -> Result<Response<pb::Evaluation>, Status> {
        let r = request.into_inner();
        if !(1..=MAX_EVAL_EPISODES).contains(&r.episodes) {
            return Err(ServiceError::bad_request(
                "episodes",
                format!("must be in 1..={MAX_EVAL_EPISODES}"),
            )
            .into());
        }
        let store = self.jobs.store().clone();
        let checkpoint = store
            .get_checkpoint(r.checkpoint_id)
            .await
            .map_err(|e| store_error(e, "checkpoint_id"))?;
        let data_dir = self.jobs.config().data_dir.clone();
        let catalog = self.catalog.clone();
        let (scenario_name, episodes, seed) = (r.scenario.clone(), r.episodes, r.seed);
        let report = tokio::task::spawn_blocking(move || {
            let dir = checkpoint
                .verify(&data_dir)
                .map_err(|e| store_error(e, "checkpoint_id"))?;
            let mut policy =
                Policy::load(&dir).map_err(|e| checkpoint_error(e, "checkpoint_id"))?;
            let task = policy.manifest.task;
            let scenario = if scenario_name.is_empty() {
                policy.scenario()
            } else {
                catalog
                    .resolve(task, &scenario_name)
                    .map(|(s, _)| s)
                    .map_err(Into::into)
            }
            .map_err(scenario_error)?;
            let report = policy
                .evaluate(&scenario, u64::from(episodes), seed)
                .map_err(scenario_error)?;
            Ok::<_, ServiceError>((report, task))
        })
        .await
        .map_err(|e| ServiceError::internal_because("evaluating", e))??;
        let (report, task) = report;
        let metrics = convert::summaries(&report, episodes);
        let evaluation = store
            .record_evaluation(&NewEvaluation {
                checkpoint_id: r.checkpoint_id,
                scenario: r.scenario,
                episodes,
                seed,
                metrics,
            })
            .await
            .map_err(|e| store_error(e, "checkpoint_id"))?;
        Ok(Response::new(convert::evaluation(&evaluation, Some(task))))
    }

    async fn validate_job(
        &self,
        request: Request<pb::SubmitJobRequest>,
    ) -> Result<Response<pb::ValidateJobResponse>, Status> {
        let spec = job_spec(request.into_inner().spec)?;
        let p = self.jobs.check(&spec).await?;
        let config_toml = toml::to_string(&p.cfg)
            .map_err(|e| ServiceError::internal_because("writing the config as TOML", e))?;
        let name = match (spec.name.trim(), &p.cfg.name) {
            ("", Some(n)) => n.clone(),
            ("", None) => format!("{}-{}", p.cfg.env.task, algorithm_name(&p.cfg)),
            (n, _) => n.to_string(),
        };
        Ok(Response::new(pb::ValidateJobResponse {
            config_toml,
            scenario_toml: p.scenario_toml,
            name,
            task: p.cfg.env.task.name().into(),
            algorithm: algorithm_name(&p.cfg).into(),
            seed: p.cfg.seed,
            total_steps: p.cfg.total_steps,
        }))
    }

    async fn submit_job_group(
        &self,
        request: Request<pb::SubmitJobGroupRequest>,
    ) -> Result<Response<pb::SubmitJobGroupResponse>, Status> {
        let r = request.into_inner();
        let spec = job_spec(r.spec)?;
        let (group, runs) = self.jobs.submit_group(spec, &r.seeds).await?;
        let mut jobs = Vec::with_capacity(runs.len());
        for run in &runs {
            jobs.push(self.job_of(run).await?);
        }
        Ok(Response::new(pb::SubmitJobGroupResponse { group, jobs }))
    }

    async fn list_configs(
        &self,
        _request: Request<pb::ListConfigsRequest>,
    ) -> Result<Response<pb::ListConfigsResponse>, Status> {
        let dir = self.jobs.config().scenarios.clone();
        let configs = tokio::task::spawn_blocking(move || training_configs(&dir))
            .await
            .map_err(|e| ServiceError::internal_because("listing the configs", e))??;
        Ok(Response::new(pb::ListConfigsResponse { configs }))
    }

    async fn get_paper_tables(
        &self,
        request: Request<pb::GetPaperTablesRequest>,
    ) -> Result<Response<pb::GetPaperTablesResponse>, Status> {
        let task = task_named(&request.into_inner().task)?;
        let store = self.jobs.store();
        let evaluations = store
            .evaluations_of_task(task.name())
            .await
            .map_err(|e| store_error(e, "task"))?;
        let mut runs = HashMap::new();
        for (run_id, _) in &evaluations {
            if !runs.contains_key(run_id) {
                let run = store
                    .get_run(*run_id)
                    .await
                    .map_err(|e| store_error(e, "task"))?;
                runs.insert(*run_id, run);
            }
        }
        let baselines = store
            .baselines_of_task(task.name())
            .await
            .map_err(|e| store_error(e, "task"))?;
        let records = tables::Records {
            evaluations,
            runs,
            baselines,
        };
        let (catalog, config) = (self.catalog.clone(), self.jobs.config().clone());
        let tables =
            tokio::task::spawn_blocking(move || tables::tables(task, &catalog, &config, &records))
                .await
                .map_err(|e| ServiceError::internal_because("filling the papers' tables", e))?;
        Ok(Response::new(pb::GetPaperTablesResponse { tables }))
    }

    async fn evaluate_controller(
        &self,
        request: Request<pb::EvaluateControllerRequest>,
    ) -> Result<Response<pb::ControllerEvaluation>, Status> {
        let r = request.into_inner();
        let task = task_named(&r.task)?;
        let controllers = actuate_tasks::controllers::controller_names(task);
        if !controllers.contains(&r.controller.as_str()) {
            return Err(ServiceError::bad_request(
                "controller",
                format!(
                    "{:?} is not a controller of {task}; expected one of {}",
                    r.controller,
                    controllers.join(", ")
                ),
            )
            .into());
        }
        if !(1..=MAX_EVAL_EPISODES).contains(&r.episodes) {
            return Err(ServiceError::bad_request(
                "episodes",
                format!("must be in 1..={MAX_EVAL_EPISODES}"),
            )
            .into());
        }
        let (scenario, _) = self
            .catalog
            .resolve(task, &r.scenario)
            .map_err(|e| scenario_error(e.into()))?;
        let (controller, episodes, seed) = (r.controller.clone(), r.episodes, r.seed);
        let report = tokio::task::spawn_blocking(move || {
            actuate_rl::eval::evaluate_controller(&controller, &scenario, episodes.into(), seed)
        })
        .await
        .map_err(|e| ServiceError::internal_because("evaluating a controller", e))?
        .map_err(scenario_error)?;
        let baseline = self
            .jobs
            .store()
            .record_baseline(&NewBaseline {
                task: task.name().into(),
                controller: r.controller,
                scenario: r.scenario,
                episodes,
                seed,
                metrics: convert::summaries(&report, episodes),
            })
            .await
            .map_err(|e| store_error(e, "controller"))?;
        Ok(Response::new(convert::baseline(&baseline)))
    }
}

/// The orders of `ListJobs`, by name.
const RUN_ORDERS: [(&str, RunOrder); 4] = [
    ("newest", RunOrder::Newest),
    ("oldest", RunOrder::Oldest),
    ("name", RunOrder::Name),
    ("best", RunOrder::Best),
];

/// The order named `name` (empty: newest first), or 400 naming `order`.
fn run_order(name: &str) -> Result<RunOrder, ServiceError> {
    if name.is_empty() {
        return Ok(RunOrder::Newest);
    }
    RUN_ORDERS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, o)| *o)
        .ok_or_else(|| {
            let names: Vec<&str> = RUN_ORDERS.iter().map(|(n, _)| *n).collect();
            ServiceError::bad_request(
                "order",
                format!("`{name}` is not an order ({})", names.join(", ")),
            )
        })
}

/// The task named `name`, or 400 naming `task` with the registry's names.
fn task_named(name: &str) -> Result<TaskKind, ServiceError> {
    TaskKind::from_name(name).map_err(|e| ServiceError::bad_request("task", e.to_string()))
}

/// The training configs among the `.toml` files of `dir` (the others are scenarios), by
/// name, each with its `extends` chain resolved.
fn training_configs(dir: &std::path::Path) -> Result<Vec<pb::TrainingConfig>, ServiceError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        tracing::error!(error = %e, dir = %dir.display(), "the configs directory does not read");
        ServiceError::internal("the server's configs directory does not read")
    })?;
    let mut configs: Vec<pb::TrainingConfig> = entries
        .filter_map(|entry| {
            let path = entry.ok()?.path();
            if path.extension()? != "toml" {
                return None;
            }
            let text = TrainConfig::read_file(&path).ok()?;
            let cfg = TrainConfig::from_toml(&text).ok()?;
            Some(pb::TrainingConfig {
                name: path.file_stem()?.to_string_lossy().into_owned(),
                task: cfg.env.task.name().into(),
                algorithm: algorithm_name(&cfg).into(),
                seed: cfg.seed,
                total_steps: cfg.total_steps,
                config_toml: text,
            })
        })
        .collect();
    configs.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(configs)
}

/// An error of the scenario an evaluation was asked for (it does not resolve, or its spaces
/// are not the checkpoint's): 400 naming `scenario`, its message without server paths; a
/// fault on our side stays internal.
fn scenario_error(e: actuate_rl::RlError) -> ServiceError {
    let e = rl_error(e, "scenario");
    match e.code {
        ServiceErrorCode::Internal => e,
        _ => ServiceError::bad_request("scenario", e.message),
    }
}
