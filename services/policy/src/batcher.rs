//! One thread per loaded policy: it owns the network and an env to encode observations
//! against, and answers queued requests in batches.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_rl::Policy;
use actuate_tasks::{Env, Observation};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::oneshot;

use crate::convert::rl_error;

/// Requests waiting for one policy, at most.
const QUEUE: usize = 4096;

type Reply = Result<Vec<Vec<f32>>, ServiceError>;

struct Job {
    observations: Vec<Observation>,
    reply: oneshot::Sender<Reply>,
}

/// The queue in front of a policy's thread; the thread stops when this is dropped.
pub struct Batcher {
    tx: SyncSender<Job>,
}

impl Batcher {
    /// Starts the thread for `policy`, encoding against `env`, batching up to `max_batch`
    /// observations.
    pub fn start(policy: Policy, env: Box<dyn Env>, max_batch: usize, name: &str) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        std::thread::Builder::new()
            .name(format!("policy {name}"))
            .spawn(move || run(policy, env, max_batch.max(1), rx))
            .expect("spawning a thread");
        Self { tx }
    }

    /// The actions for `observations` (checked against the policy's spaces beforehand).
    pub async fn act(&self, observations: Vec<Observation>) -> Reply {
        let (reply, answer) = oneshot::channel();
        self.tx
            .try_send(Job {
                observations,
                reply,
            })
            .map_err(|e| match e {
                TrySendError::Full(_) => ServiceError::new(
                    ServiceErrorCode::ResourceExhausted,
                    "the policy's queue is full; retry",
                ),
                TrySendError::Disconnected(_) => {
                    ServiceError::internal("acting (the policy stopped)")
                }
            })?;
        answer
            .await
            .map_err(|_| ServiceError::internal("acting (the policy stopped)"))?
    }
}

fn run(mut policy: Policy, env: Box<dyn Env>, max_batch: usize, rx: Receiver<Job>) {
    // S3 padding draws parcels; a fixed seed keeps a served policy's answers reproducible.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let act_dim = env.spec().action.dim();
    let mut rows = Vec::new();
    while let Ok(first) = rx.recv() {
        let mut jobs = vec![first];
        let mut count = jobs[0].observations.len();
        while count < max_batch {
            match rx.try_recv() {
                Ok(job) => {
                    count += job.observations.len();
                    jobs.push(job);
                }
                Err(_) => break,
            }
        }
        // Encode every job's observations; a job whose encoding fails is answered alone.
        rows.clear();
        let mut batch = Vec::with_capacity(jobs.len());
        for job in jobs {
            let start = rows.len();
            let encoded: Result<(), ServiceError> = job.observations.iter().try_for_each(|obs| {
                let row = policy
                    .learner
                    .observer()
                    .observe_one(obs, env.as_ref(), &mut rng)
                    .map_err(rl_error)?;
                rows.extend_from_slice(&row);
                Ok(())
            });
            match encoded {
                Ok(()) => batch.push(job),
                Err(e) => {
                    rows.truncate(start);
                    let _ = job.reply.send(Err(e));
                }
            }
        }
        if batch.is_empty() {
            continue;
        }
        match policy.learner.act(&rows, true) {
            Ok(actions) => {
                let mut chunks = actions.chunks(act_dim);
                for job in batch {
                    let answer = (&mut chunks)
                        .take(job.observations.len())
                        .map(<[f32]>::to_vec)
                        .collect();
                    let _ = job.reply.send(Ok(answer));
                }
            }
            Err(e) => {
                let error = rl_error(e);
                for job in batch {
                    let _ = job.reply.send(Err(error.clone()));
                }
            }
        }
    }
}
