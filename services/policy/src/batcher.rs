//! Answers Act calls for one loaded policy: a call that finds the policy idle is answered at
//! once on the caller's thread; calls that arrive while it is busy queue for the policy's
//! own thread, which answers them in batches.
//!
//! Why two paths: a call handed to another thread pays two wake-ups (the policy thread's,
//! then the tokio worker's), each tens of µs on a small VM, which is more than a small
//! network's forward pass (~10–20 µs for the sorting PPO). An idle policy therefore
//! answers inline; under load the queue is rarely empty, calls go to the thread, and it
//! batches them (one forward pass for up to `max_batch` observations).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};

use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_rl::Policy;
use actuate_tasks::{Env, Observation};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::oneshot;

use crate::convert::rl_error;

/// Requests waiting for one policy, at most.
const QUEUE: usize = 4096;
/// Most observations a call may have to be answered inline (larger ones go to the thread,
/// so a big batch never holds up a tokio worker).
const INLINE_MAX: usize = 8;

type Reply = Result<Vec<Vec<f32>>, ServiceError>;

struct Job {
    observations: Vec<Observation>,
    reply: oneshot::Sender<Reply>,
}

/// The network and what encoding needs, behind one lock.
struct Engine {
    policy: Policy,
    env: Box<dyn Env>,
    /// S3 padding draws parcels; a fixed seed keeps a served policy's answers reproducible.
    rng: ChaCha8Rng,
    rows: Vec<f32>,
}

impl Engine {
    /// Encodes `jobs`' observations and runs them through the network as one batch; each
    /// job gets its own actions (a job whose encoding fails gets its error alone).
    fn answer(&mut self, jobs: Vec<(Vec<Observation>, impl FnOnce(Reply))>) {
        let act_dim = self.env.spec().action.dim();
        self.rows.clear();
        let mut batch = Vec::with_capacity(jobs.len());
        // The observations themselves too: a residual over a controller reading a set
        // observation takes π_BASE from them, not from their encoding.
        let mut observed = Vec::new();
        for (observations, reply) in jobs {
            let start = self.rows.len();
            let encoded: Result<(), ServiceError> = observations.iter().try_for_each(|obs| {
                let row = self
                    .policy
                    .learner
                    .observer()
                    .observe_one(obs, self.env.as_ref(), &mut self.rng)
                    .map_err(rl_error)?;
                self.rows.extend_from_slice(&row);
                Ok(())
            });
            match encoded {
                Ok(()) => {
                    batch.push((observations.len(), reply));
                    observed.extend(observations);
                }
                Err(e) => {
                    self.rows.truncate(start);
                    reply(Err(e));
                }
            }
        }
        if batch.is_empty() {
            return;
        }
        metrics::histogram!("actuate_policy_act_batch_size").record(observed.len() as f64);
        match self
            .policy
            .learner
            .act_observed(&observed, &self.rows, true)
        {
            Ok(actions) => {
                let mut chunks = actions.chunks(act_dim);
                for (n, reply) in batch {
                    reply(Ok((&mut chunks).take(n).map(<[f32]>::to_vec).collect()));
                }
            }
            Err(e) => {
                let error = rl_error(e);
                for (_, reply) in batch {
                    reply(Err(error.clone()));
                }
            }
        }
    }
}

/// A poisoned lock means a panic mid-batch; the engine holds no invariant across calls.
fn lock(engine: &Mutex<Engine>) -> MutexGuard<'_, Engine> {
    engine.lock().unwrap_or_else(|p| p.into_inner())
}

/// The front of a policy; its thread stops when this is dropped.
pub struct Batcher {
    engine: Arc<Mutex<Engine>>,
    /// Jobs sent to the thread and not yet taken by it.
    queued: Arc<AtomicUsize>,
    tx: SyncSender<Job>,
}

impl Batcher {
    /// Starts the thread for `policy`, encoding against `env`, batching up to `max_batch`
    /// observations.
    pub fn start(policy: Policy, env: Box<dyn Env>, max_batch: usize, name: &str) -> Self {
        let engine = Arc::new(Mutex::new(Engine {
            policy,
            env,
            rng: ChaCha8Rng::seed_from_u64(0),
            rows: Vec::new(),
        }));
        let queued = Arc::new(AtomicUsize::new(0));
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let (e, q) = (engine.clone(), queued.clone());
        std::thread::Builder::new()
            .name(format!("policy {name}"))
            .spawn(move || run(&e, &q, max_batch.max(1), rx))
            .expect("spawning a thread");
        Self { engine, queued, tx }
    }

    /// The actions for `observations` (checked against the policy's spaces beforehand).
    pub async fn act(&self, observations: Vec<Observation>) -> Reply {
        if observations.len() <= INLINE_MAX
            && self.queued.load(Ordering::Acquire) == 0
            && let Ok(mut engine) = self.engine.try_lock()
        {
            let mut answer = None;
            engine.answer(vec![(observations, |r| answer = Some(r))]);
            return answer.unwrap_or_else(|| Err(ServiceError::internal("acting")));
        }
        let (reply, answer) = oneshot::channel();
        self.queued.fetch_add(1, Ordering::AcqRel);
        let sent = self.tx.try_send(Job {
            observations,
            reply,
        });
        if let Err(e) = sent {
            self.queued.fetch_sub(1, Ordering::AcqRel);
            return Err(match e {
                TrySendError::Full(_) => ServiceError::new(
                    ServiceErrorCode::ResourceExhausted,
                    "the policy's queue is full; retry",
                ),
                TrySendError::Disconnected(_) => {
                    ServiceError::internal("acting (the policy stopped)")
                }
            });
        }
        answer
            .await
            .map_err(|e| ServiceError::internal_because("acting (the policy stopped)", e))?
    }
}

fn run(engine: &Mutex<Engine>, queued: &AtomicUsize, max_batch: usize, rx: Receiver<Job>) {
    while let Ok(first) = rx.recv() {
        let mut count = first.observations.len();
        let mut jobs = vec![first];
        while count < max_batch {
            match rx.try_recv() {
                Ok(job) => {
                    count += job.observations.len();
                    jobs.push(job);
                }
                Err(_) => break,
            }
        }
        queued.fetch_sub(jobs.len(), Ordering::AcqRel);
        let jobs = jobs
            .into_iter()
            .map(|job| {
                let reply = job.reply;
                (job.observations, move |r: Reply| {
                    let _ = reply.send(r);
                })
            })
            .collect();
        lock(engine).answer(jobs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use actuate_rl::train::load_scenario;
    use actuate_rl::{TrainConfig, Trainer};
    use actuate_tasks::controllers::make_controller;

    /// S3-SAC as a residual over greedy, its actor held at the zero mean head: the served
    /// answers must be greedy's speeds, read off the observed parcels (the S3 rows hold
    /// re-drawn ones), one call and a batch alike.
    #[test]
    fn a_served_residual_over_a_set_reading_controller_takes_the_observations() {
        let cfg = TrainConfig::from_toml(
            r#"
algorithm = "sac"
total_steps = 60
seed = 3
[env]
task = "singulation"
num_envs = 1
[state]
kind = "s3"
slots = 10
[sac]
learning_starts = 20
batch_size = 8
hidden = [16]
mean_head_zero = true
actor_burn_in = 1_000_000
[sac.structure]
kind = "residual"
lambda = 0.5
base = "greedy"
[eval]
episodes = 1
every_steps = 0
"#,
        )
        .unwrap();
        let (scenario, toml) = load_scenario(&cfg, std::path::Path::new(".")).unwrap();
        let out = tempfile::tempdir().unwrap();
        let mut trainer = Trainer::new(cfg, scenario.clone(), toml, out.path().into()).unwrap();
        let dir = trainer.run(None, |_| {}).unwrap();
        let policy = Policy::load(&dir).unwrap();
        let mut env = scenario.build(0).unwrap();
        let spec = env.spec().clone();
        let batcher = Batcher::start(policy, scenario.build(0).unwrap(), 8, "test");
        let mut greedy = make_controller("greedy", &scenario, &spec, 0).unwrap();
        let mut want = vec![0.0; spec.action.dim()];
        let (mut observations, mut wanted) = (Vec::new(), Vec::new());
        let mut obs = env.reset(4);
        for t in 0..120 {
            greedy.act(&obs, &mut want);
            if t % 40 == 39 {
                observations.push(obs.clone());
                wanted.push(want.clone());
            }
            obs = env.step(&want).unwrap().obs;
        }
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let one = rt
            .block_on(batcher.act(vec![observations[0].clone()]))
            .unwrap();
        assert_eq!(one, vec![wanted[0].clone()]);
        let all = rt.block_on(batcher.act(observations)).unwrap();
        assert_eq!(all, wanted);
    }
}
