//! The tonic implementation of `actuate.sim.v1.Simulation`.

use std::collections::HashMap;
use std::io::Cursor;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, TryLockError};
use std::time::Instant;

use actuate_proto::convert::{
    check_overrides, env_spec, metric_info, observation, step_info, task_error, task_kind,
};
use actuate_proto::grpc::blocking;
use actuate_proto::policy::v1::ActRequest;
use actuate_proto::policy::v1::policy_client::PolicyClient;
use actuate_proto::sim::v1 as pb;
use actuate_proto::sim::v1::simulation_server::Simulation;
use actuate_proto::telemetry::{PeerChannel, peer_channel_of_this_request};
use actuate_proto::tonic::transport::Channel;
use actuate_proto::tonic::{Request, Response, Status};
use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_tasks::controllers::make_controller;
use actuate_tasks::render::Renderer;
use actuate_tasks::{Env, Scenario, ScenarioCatalog, Step, TaskKind, VecEnv};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;

use crate::convert::{flat_actions, step_response};
use crate::{Config, Limits};

/// Frame size when a request leaves it at 0 (the CLI's default).
const DEFAULT_FRAME: (u32, u32) = (640, 240);

/// A live env: its copies and when it was last used.
struct Live {
    envs: VecEnv,
    last_used: Instant,
}

type Shared<T> = Arc<Mutex<T>>;

struct Inner {
    limits: Limits,
    catalog: ScenarioCatalog,
    tasks: Vec<pb::TaskInfo>,
    envs: Mutex<HashMap<String, Shared<Live>>>,
    next_id: AtomicU64,
    policy_addr: Option<String>,
}

/// The simulation service; clones share one set of live envs.
#[derive(Clone)]
pub struct SimulationService {
    inner: Arc<Inner>,
}

fn lock<T>(m: &Mutex<T>) -> Result<std::sync::MutexGuard<'_, T>, ServiceError> {
    // A panic while an env was locked leaves it unknown: refuse rather than step it.
    m.lock()
        .map_err(|e| ServiceError::internal_because("using an env that failed earlier", e))
}

impl SimulationService {
    /// A service for `config` (reads the scenario catalog once).
    pub fn new(config: Config) -> Self {
        let catalog = config
            .scenarios
            .as_deref()
            .map(ScenarioCatalog::load)
            .unwrap_or_default();
        let tasks = TaskKind::ALL
            .iter()
            .map(|&task| pb::TaskInfo {
                name: task.name().into(),
                spec: task
                    .default_scenario()
                    .build(0)
                    .ok()
                    .map(|e| env_spec(e.spec())),
                controllers: task.controllers().iter().map(|c| c.to_string()).collect(),
                scenarios: catalog.names(task),
                summary: task.summary().into(),
                fidelities: task.fidelities().iter().map(|f| f.to_string()).collect(),
                metrics: task.metrics().iter().map(metric_info).collect(),
            })
            .collect();
        Self {
            inner: Arc::new(Inner {
                limits: config.limits,
                catalog,
                tasks,
                envs: Mutex::new(HashMap::new()),
                next_id: AtomicU64::new(1),
                policy_addr: config.policy_addr,
            }),
        }
    }

    /// The limits it enforces.
    pub fn limits(&self) -> &Limits {
        &self.inner.limits
    }

    /// Closes the envs idle for longer than the timeout; returns how many.
    pub fn close_idle(&self) -> usize {
        let timeout = self.inner.limits.idle_timeout;
        let Ok(mut envs) = self.inner.envs.lock() else {
            return 0;
        };
        let before = envs.len();
        envs.retain(|_, live| match live.try_lock() {
            Ok(live) => live.last_used.elapsed() < timeout,
            // Busy in a call, hence in use.
            Err(TryLockError::WouldBlock) => true,
            // A call panicked while stepping it: its state is unknown.
            Err(TryLockError::Poisoned(_)) => false,
        });
        live_envs(envs.len());
        before - envs.len()
    }

    /// Live envs now.
    pub fn live_envs(&self) -> usize {
        self.inner.envs.lock().map_or(0, |e| e.len())
    }

    /// The scenario a request names (`task`, `scenario`) with its `overrides`.
    fn scenario(
        &self,
        task: &str,
        scenario: &str,
        overrides: &[String],
    ) -> Result<Scenario, ServiceError> {
        let task = task_kind(task, "task")?;
        let (s, _) = self
            .inner
            .catalog
            .resolve(task, scenario)
            .map_err(task_error)?;
        check_overrides(overrides, "overrides")?;
        if overrides.is_empty() {
            return Ok(s);
        }
        let (s, _) = s
            .with_overrides(overrides)
            .map_err(|e| task_error(e).within("overrides"))?;
        Ok(s)
    }

    fn live(&self, id: &str) -> Result<Shared<Live>, ServiceError> {
        lock(&self.inner.envs)?
            .get(id)
            .cloned()
            .ok_or_else(|| ServiceError::not_found("env_id", "env", id))
    }

    /// Runs `f` on the locked env `id` on the blocking pool, marking it used.
    async fn with_env<T: Send + 'static>(
        &self,
        id: &str,
        f: impl FnOnce(&mut Live) -> Result<T, ServiceError> + Send + 'static,
    ) -> Result<T, ServiceError> {
        let live = self.live(id)?;
        blocking("running the simulation", move || {
            let mut live = lock(&live)?;
            live.last_used = Instant::now();
            f(&mut live)
        })
        .await
    }
}

/// Sets the live-env gauge to `n`.
fn live_envs(n: usize) {
    metrics::gauge!("actuate_sim_live_envs").set(n as f64);
}

fn frame_size(width: u32, height: u32, limits: &Limits) -> Result<(u32, u32), ServiceError> {
    // Each side left at 0 takes the default's.
    let or = |side: u32, default: u32| if side == 0 { default } else { side };
    let (w, h) = (or(width, DEFAULT_FRAME.0), or(height, DEFAULT_FRAME.1));
    for (field, side) in [("width", w), ("height", h)] {
        if !(16..=limits.max_frame_side).contains(&side) {
            return Err(ServiceError::bad_request(
                field,
                format!("{side} px is outside 16..={}", limits.max_frame_side),
            ));
        }
    }
    Ok((w, h))
}

fn png(env: &mut dyn Env, renderer: &Renderer) -> Result<Vec<u8>, ServiceError> {
    let image = renderer.render(&env.scene());
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| ServiceError::internal_because("encoding the frame", e))?;
    Ok(bytes)
}

type EpisodeStream = Pin<Box<dyn Stream<Item = Result<pb::EpisodeEvent, Status>> + Send>>;

/// What drives a streamed episode.
enum Driver {
    Controller(Box<dyn actuate_tasks::controllers::Controller>),
    Policy(
        Box<PolicyClient<PeerChannel>>,
        String,
        tokio::runtime::Handle,
    ),
}

impl Driver {
    fn act(
        &mut self,
        obs: &actuate_tasks::Observation,
        out: &mut [f32],
    ) -> Result<(), ServiceError> {
        match self {
            Self::Controller(c) => {
                c.act(obs, out);
                Ok(())
            }
            Self::Policy(client, id, handle) => {
                let request = ActRequest {
                    policy_id: id.clone(),
                    observations: vec![observation(obs)],
                };
                let reply = handle
                    .block_on(client.act(request))
                    .map_err(ServiceError::from)?
                    .into_inner();
                let action = reply.actions.into_iter().next().unwrap_or_default();
                if action.values.len() != out.len() {
                    return Err(ServiceError::new(
                        ServiceErrorCode::FailedPrecondition,
                        format!(
                            "policy {id} answered {} values for an action of {}",
                            action.values.len(),
                            out.len()
                        ),
                    )
                    .with_field("policy_id"));
                }
                out.copy_from_slice(&action.values);
                Ok(())
            }
        }
    }
}

#[actuate_proto::tonic::async_trait]
impl Simulation for SimulationService {
    async fn list_tasks(
        &self,
        _: Request<pb::ListTasksRequest>,
    ) -> Result<Response<pb::ListTasksResponse>, Status> {
        Ok(Response::new(pb::ListTasksResponse {
            tasks: self.inner.tasks.clone(),
        }))
    }

    async fn create_env(
        &self,
        request: Request<pb::CreateEnvRequest>,
    ) -> Result<Response<pb::CreateEnvResponse>, Status> {
        let r = request.into_inner();
        let limits = &self.inner.limits;
        let copies = r.num_envs.max(1);
        if copies > limits.max_num_envs {
            return Err(ServiceError::bad_request(
                "num_envs",
                format!("{copies} is more than the limit {}", limits.max_num_envs),
            )
            .into());
        }
        let scenario = self.scenario(&r.task, &r.scenario, &r.overrides)?;
        self.close_idle();
        if self.live_envs() >= limits.max_envs {
            return Err(ServiceError::new(
                ServiceErrorCode::ResourceExhausted,
                format!(
                    "{} envs are live, the limit; close one first",
                    limits.max_envs
                ),
            )
            .into());
        }
        let seed = r.seed;
        let envs = blocking("running the simulation", move || {
            let built = (0..copies)
                .map(|i| scenario.build(seed.wrapping_add(u64::from(i))))
                .collect::<Result<Vec<_>, _>>()
                .map_err(task_error)?;
            let mut envs = VecEnv::new(built, 1).map_err(task_error)?;
            envs.reset(seed);
            Ok(envs)
        })
        .await?;
        let spec = env_spec(envs.spec());
        let id = format!("env-{}", self.inner.next_id.fetch_add(1, Ordering::Relaxed));
        let live = Live {
            envs,
            last_used: Instant::now(),
        };
        {
            let mut all = lock(&self.inner.envs)?;
            if all.len() >= limits.max_envs {
                return Err(ServiceError::new(
                    ServiceErrorCode::ResourceExhausted,
                    format!("{} envs are live, the limit", limits.max_envs),
                )
                .into());
            }
            all.insert(id.clone(), Arc::new(Mutex::new(live)));
            live_envs(all.len());
        }
        Ok(Response::new(pb::CreateEnvResponse {
            env_id: id,
            spec: Some(spec),
            num_envs: copies,
        }))
    }

    async fn reset(
        &self,
        request: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::ResetResponse>, Status> {
        let r = request.into_inner();
        let observations = self
            .with_env(&r.env_id, move |live| {
                Ok(live.envs.reset(r.seed).iter().map(observation).collect())
            })
            .await?;
        Ok(Response::new(pb::ResetResponse { observations }))
    }

    async fn step(
        &self,
        request: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let r = request.into_inner();
        let reply = self
            .with_env(&r.env_id, move |live| {
                let space = &live.envs.spec().action;
                let flat = flat_actions(&r.actions, live.envs.len(), space)?;
                live.envs.step(&flat).map_err(task_error)?;
                metrics::counter!("actuate_sim_env_steps_total").increment(live.envs.len() as u64);
                Ok(step_response(&live.envs))
            })
            .await?;
        Ok(Response::new(reply))
    }

    async fn render(
        &self,
        request: Request<pb::RenderRequest>,
    ) -> Result<Response<pb::RenderResponse>, Status> {
        let r = request.into_inner();
        let (width, height) = frame_size(r.width, r.height, &self.inner.limits)?;
        let png = self
            .with_env(&r.env_id, move |live| {
                let index = r.index as usize;
                if index >= live.envs.len() {
                    return Err(ServiceError::bad_request(
                        "index",
                        format!("the env has {} copies", live.envs.len()),
                    ));
                }
                png(live.envs.env_mut(index), &Renderer::new(width, height))
            })
            .await?;
        Ok(Response::new(pb::RenderResponse { png, width, height }))
    }

    type StreamEpisodeStream = EpisodeStream;

    async fn stream_episode(
        &self,
        request: Request<pb::StreamEpisodeRequest>,
    ) -> Result<Response<EpisodeStream>, Status> {
        let r = request.into_inner();
        let limits = self.inner.limits.clone();
        let scenario = self.scenario(&r.task, &r.scenario, &r.overrides)?;
        let frames = if r.frames {
            Some(frame_size(r.width, r.height, &limits)?)
        } else {
            None
        };
        if r.max_steps > limits.max_stream_steps {
            return Err(ServiceError::bad_request(
                "max_steps",
                format!(
                    "{} is more than the limit {}",
                    r.max_steps, limits.max_stream_steps
                ),
            )
            .into());
        }
        let max_steps = match r.max_steps {
            0 => limits.max_stream_steps,
            n => n,
        };
        let seed = r.seed;
        let mut env = blocking("running the simulation", {
            let scenario = scenario.clone();
            move || scenario.build(seed).map_err(task_error)
        })
        .await?;
        let mut driver = match r.driver {
            Some(pb::stream_episode_request::Driver::Controller(name)) => Driver::Controller(
                make_controller(&name, &scenario, env.spec(), seed)
                    .map_err(|e| ServiceError::bad_request("controller", e.to_string()))?,
            ),
            Some(pb::stream_episode_request::Driver::PolicyId(id)) => {
                let Some(addr) = self.inner.policy_addr.clone() else {
                    return Err(ServiceError::new(
                        ServiceErrorCode::FailedPrecondition,
                        "this simulation service has no policy service to ask",
                    )
                    .with_field("policy_id")
                    .into());
                };
                let channel = Channel::from_shared(addr)
                    .map_err(|e| ServiceError::internal_because("naming the policy service", e))?
                    .connect()
                    .await
                    .map_err(|e| {
                        tracing::warn!(error = %e, "the policy service cannot be reached");
                        ServiceError::new(
                            ServiceErrorCode::Unavailable,
                            "the policy service cannot be reached",
                        )
                    })?;
                // The episode's Act calls carry this request's id.
                let client = Box::new(PolicyClient::new(peer_channel_of_this_request(channel)));
                Driver::Policy(client, id, tokio::runtime::Handle::current())
            }
            None => {
                return Err(ServiceError::bad_request(
                    "driver",
                    "name a controller or a policy_id",
                )
                .into());
            }
        };
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        tokio::task::spawn_blocking(move || {
            let renderer = frames.map(|(w, h)| Renderer::new(w, h));
            let mut obs = env.reset(seed);
            let mut action = vec![0.0; env.spec().action.dim()];
            let mut step = Step::empty();
            for t in 1..=max_steps {
                let event = (|| {
                    driver.act(&obs, &mut action)?;
                    env.step_into(&action, &mut step).map_err(task_error)?;
                    let png = match &renderer {
                        Some(r) => png(env.as_mut(), r)?,
                        None => Vec::new(),
                    };
                    Ok::<_, ServiceError>(pb::EpisodeEvent {
                        step: t,
                        observation: Some(observation(&step.obs)),
                        action: Some(actuate_proto::common::v1::Action {
                            values: action.clone(),
                        }),
                        reward: step.reward,
                        terminated: step.terminated,
                        truncated: step.truncated,
                        info: Some(step_info(&step.info)),
                        png,
                    })
                })();
                let done = step.done() || event.is_err();
                // A client that went away ends the episode.
                if tx.blocking_send(event.map_err(Status::from)).is_err() || done {
                    break;
                }
                std::mem::swap(&mut obs, &mut step.obs);
            }
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn close_env(
        &self,
        request: Request<pb::CloseEnvRequest>,
    ) -> Result<Response<pb::CloseEnvResponse>, Status> {
        let id = request.into_inner().env_id;
        let mut envs = lock(&self.inner.envs)?;
        envs.remove(&id)
            .ok_or_else(|| ServiceError::not_found("env_id", "env", &id))?;
        live_envs(envs.len());
        Ok(Response::new(pb::CloseEnvResponse {}))
    }
}
