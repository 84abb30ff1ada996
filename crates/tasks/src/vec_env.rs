//! Many copies of an env stepped together, with auto-reset, optionally on several threads.
//!
//! Env `i` starts its episode `e` from [`episode_seed`]`(seed, i, e)`, so a `VecEnv` of N is
//! N envs stepped alone with those seeds, bit for bit, whatever the thread count. When an
//! episode ends the env is reset at once: the returned step carries the new episode's first
//! observation and the last observation of the finished one is kept in
//! [`VecEnv::final_observations`] (Stable-Baselines3's `terminal_observation`).
//!
//! **Threads.** With T threads the envs are split into T contiguous blocks; the calling thread
//! steps the first block and T − 1 persistent workers the others. A block travels to its
//! worker and back by value over a channel (no shared mutable state, no `unsafe`). Workers
//! and the caller spin briefly ([`SPIN`]) before they block on the channel, so a training or
//! benchmark loop that steps again within that time never pays for waking a parked thread —
//! on 2 cores that hand-off, not the stepping, is what limited a work-stealing pool to
//! 1.2–1.6× (bench/notes/simulators.md, "VecEnv scaling").

use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::env::{Env, Observation, Step};
use crate::error::TaskError;

/// How long a waiting thread spins before it blocks.
pub const SPIN: Duration = Duration::from_micros(200);

/// Seed of episode `episode` of env `index` in a `VecEnv` seeded with `seed` (SplitMix64 of
/// the three, so neighbouring envs get unrelated streams).
pub fn episode_seed(seed: u64, index: usize, episode: u64) -> u64 {
    let mut z = seed
        .wrapping_add((index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(episode.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

struct Slot {
    env: Box<dyn Env>,
    step: Step,
    final_obs: Option<Observation>,
    episode: u64,
    /// The actions of the current episode, when recording.
    history: Option<Vec<f32>>,
}

/// Steps one env (its action already validated) and auto-resets it.
fn step_slot(index: usize, slot: &mut Slot, action: &[f32], seed: u64) {
    let Slot {
        env,
        step,
        final_obs,
        episode,
        history,
    } = slot;
    env.step_into(action, step).expect("actions were validated");
    if let Some(h) = history {
        h.extend_from_slice(action);
    }
    if step.done() {
        *episode += 1;
        if let Some(h) = history {
            h.clear();
        }
        *final_obs = Some(std::mem::replace(
            &mut step.obs,
            env.reset(episode_seed(seed, index, *episode)),
        ));
    } else {
        *final_obs = None;
    }
}

/// A block of envs on its way to a worker: the envs, their actions, the index of the first.
struct Job {
    slots: Vec<Slot>,
    actions: Vec<f32>,
    first: usize,
    seed: u64,
    dim: usize,
}

/// Receives, spinning for up to [`SPIN`] before blocking; `None` when the sender is gone.
fn spin_recv<T>(rx: &Receiver<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if start.elapsed() < SPIN => std::hint::spin_loop(),
            Err(TryRecvError::Empty) => return rx.recv().ok(),
        }
    }
}

struct Worker {
    to: Option<Sender<Job>>,
    from: Receiver<Job>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    fn spawn() -> Self {
        let (to, rx) = mpsc::channel::<Job>();
        let (tx, from) = mpsc::channel::<Job>();
        let handle = std::thread::spawn(move || {
            while let Some(mut job) = spin_recv(&rx) {
                for (i, (slot, a)) in job
                    .slots
                    .iter_mut()
                    .zip(job.actions.chunks(job.dim))
                    .enumerate()
                {
                    step_slot(job.first + i, slot, a, job.seed);
                }
                if tx.send(job).is_err() {
                    return;
                }
            }
        });
        Self {
            to: Some(to),
            from,
            handle: Some(handle),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.to.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A vector of envs of one spec.
pub struct VecEnv {
    /// Block b holds envs b·per .. (b + 1)·per; block 0 is stepped by the caller.
    blocks: Vec<Vec<Slot>>,
    per: usize,
    workers: Vec<Worker>,
    buffers: Vec<Vec<f32>>,
    seed: u64,
    act_dim: usize,
}

impl VecEnv {
    /// Wraps `envs` (all of the same spec) and steps them on `threads` threads (1: the
    /// calling thread only; more threads than envs are not started).
    pub fn new(envs: Vec<Box<dyn Env>>, threads: usize) -> Result<Self, TaskError> {
        let first = envs
            .first()
            .ok_or_else(|| TaskError::invalid("num_envs", "need at least one env"))?;
        let spec = first.spec().clone();
        if envs.iter().any(|e| *e.spec() != spec) {
            return Err(TaskError::invalid(
                "envs",
                "all envs of a VecEnv must share one spec",
            ));
        }
        if threads == 0 {
            return Err(TaskError::invalid("threads", "need at least one thread"));
        }
        let per = envs.len().div_ceil(threads.min(envs.len()));
        let mut blocks: Vec<Vec<Slot>> = Vec::new();
        for env in envs {
            if blocks.last().is_none_or(|b| b.len() == per) {
                blocks.push(Vec::with_capacity(per));
            }
            blocks.last_mut().expect("just pushed").push(Slot {
                env,
                step: Step::empty(),
                final_obs: None,
                episode: 0,
                history: None,
            });
        }
        let workers = (1..blocks.len()).map(|_| Worker::spawn()).collect();
        Ok(Self {
            buffers: vec![Vec::new(); blocks.len()],
            blocks,
            per,
            workers,
            seed: 0,
            act_dim: spec.action.dim(),
        })
    }

    fn slots(&self) -> impl Iterator<Item = &Slot> {
        self.blocks.iter().flatten()
    }

    fn slot(&self, i: usize) -> &Slot {
        &self.blocks[i / self.per][i % self.per]
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.blocks.iter().map(Vec::len).sum()
    }

    /// Always false: a `VecEnv` holds at least one env.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Threads stepping the envs (the caller included).
    pub fn threads(&self) -> usize {
        self.blocks.len()
    }

    /// The envs' shared spec.
    pub fn spec(&self) -> &crate::env::EnvSpec {
        self.blocks[0][0].env.spec()
    }

    /// Resets every env: env `i` from `episode_seed(seed, i, 0)`.
    pub fn reset(&mut self, seed: u64) -> Vec<Observation> {
        self.seed = seed;
        self.blocks
            .iter_mut()
            .flatten()
            .enumerate()
            .map(|(i, s)| {
                s.episode = 0;
                s.final_obs = None;
                if let Some(h) = &mut s.history {
                    h.clear();
                }
                s.env.reset(episode_seed(seed, i, 0))
            })
            .collect()
    }

    /// Steps every env with its slice of `actions` (`len() × action_dim`, env-major).
    /// Every slice is checked before any env moves, so a bad action changes nothing.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), TaskError> {
        let dim = self.act_dim;
        if actions.len() != dim * self.len() {
            return Err(TaskError::ActionLength {
                expected: dim * self.len(),
                got: actions.len(),
            });
        }
        for (s, a) in self.slots().zip(actions.chunks(dim)) {
            s.env.spec().action.validate(a)?;
        }
        let (seed, per) = (self.seed, self.per);
        // Send the other blocks off, step the first here, then take them back.
        for (w, worker) in self.workers.iter().enumerate() {
            let b = w + 1;
            let mut buf = std::mem::take(&mut self.buffers[b]);
            buf.clear();
            let start = b * per * dim;
            buf.extend_from_slice(&actions[start..start + self.blocks[b].len() * dim]);
            let job = Job {
                slots: std::mem::take(&mut self.blocks[b]),
                actions: buf,
                first: b * per,
                seed,
                dim,
            };
            worker
                .to
                .as_ref()
                .expect("workers live as long as the VecEnv")
                .send(job)
                .expect("VecEnv worker stopped");
        }
        for (i, (slot, a)) in self.blocks[0]
            .iter_mut()
            .zip(actions.chunks(dim))
            .enumerate()
        {
            step_slot(i, slot, a, seed);
        }
        for (w, worker) in self.workers.iter().enumerate() {
            let job = spin_recv(&worker.from).expect("VecEnv worker panicked");
            self.blocks[w + 1] = job.slots;
            self.buffers[w + 1] = job.actions;
        }
        Ok(())
    }

    /// The last step of env `i`.
    pub fn last_step(&self, i: usize) -> &Step {
        &self.slot(i).step
    }

    /// The last step of each env (after auto-reset, `obs` is the new episode's first).
    pub fn steps(&self) -> impl Iterator<Item = &Step> {
        self.slots().map(|s| &s.step)
    }

    /// For each env whose episode ended on the last step, that episode's final observation.
    pub fn final_observations(&self) -> impl Iterator<Item = Option<&Observation>> {
        self.slots().map(|s| s.final_obs.as_ref())
    }

    /// Env `i`.
    pub fn env(&self, i: usize) -> &dyn Env {
        self.slot(i).env.as_ref()
    }

    /// Env `i`, mutably (rendering builds its scene on demand).
    pub fn env_mut(&mut self, i: usize) -> &mut dyn Env {
        let per = self.per;
        self.blocks[i / per][i % per].env.as_mut()
    }

    /// Starts (or stops) keeping every env's actions since its episode began, so that
    /// [`snapshot`](Self::snapshot) can describe the envs' state exactly.
    pub fn record_episodes(&mut self, on: bool) {
        for s in self.blocks.iter_mut().flatten() {
            s.history = on.then(Vec::new);
        }
    }

    /// Where every env stands: the seed, each env's episode index and the actions of its
    /// current episode (empty unless [`record_episodes`](Self::record_episodes) is on).
    pub fn snapshot(&self) -> VecEnvSnapshot {
        VecEnvSnapshot {
            seed: self.seed,
            episodes: self.slots().map(|s| s.episode).collect(),
            actions: self
                .slots()
                .map(|s| s.history.clone().unwrap_or_default())
                .collect(),
        }
    }

    /// Brings every env to the state `snap` describes: reset to its episode's seed, then its
    /// recorded actions replayed (envs are deterministic, so this is the same state bit for
    /// bit). Recording stays on.
    pub fn restore(&mut self, snap: &VecEnvSnapshot) -> Result<(), TaskError> {
        let n = self.len();
        if snap.episodes.len() != n || snap.actions.len() != n {
            return Err(TaskError::invalid(
                "snapshot",
                format!(
                    "describes {} envs, this VecEnv has {n}",
                    snap.episodes.len()
                ),
            ));
        }
        let dim = self.act_dim;
        if let Some(i) = snap.actions.iter().position(|a| a.len() % dim != 0) {
            return Err(TaskError::invalid(
                format!("snapshot.actions[{i}]"),
                format!("not a multiple of the action size {dim}"),
            ));
        }
        self.seed = snap.seed;
        let seed = snap.seed;
        for (i, s) in self.blocks.iter_mut().flatten().enumerate() {
            s.episode = snap.episodes[i];
            s.final_obs = None;
            s.env.reset(episode_seed(seed, i, s.episode));
            for a in snap.actions[i].chunks(dim) {
                s.env.step_into(a, &mut s.step)?;
                if s.step.done() {
                    return Err(TaskError::invalid(
                        format!("snapshot.actions[{i}]"),
                        "the recorded actions end the episode early",
                    ));
                }
            }
            s.history = Some(snap.actions[i].clone());
        }
        Ok(())
    }
}

/// The state of a [`VecEnv`] as data: enough to rebuild it exactly ([`VecEnv::restore`]).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VecEnvSnapshot {
    /// The seed episodes derive from.
    pub seed: u64,
    /// Each env's episode index.
    pub episodes: Vec<u64>,
    /// Each env's actions since its episode began (env-major, action after action).
    pub actions: Vec<Vec<f32>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sorting::{SortingConfig, SortingEnv};

    #[test]
    fn seeds_differ_across_envs_and_episodes() {
        let a = episode_seed(7, 0, 0);
        assert_ne!(a, episode_seed(7, 1, 0));
        assert_ne!(a, episode_seed(7, 0, 1));
        assert_eq!(a, episode_seed(7, 0, 0));
    }

    #[test]
    fn auto_reset_keeps_the_final_observation() {
        // Episodes of two steps: the second step of each ends it and resets the env at once.
        use crate::singulation::{SingulationConfig, SingulationEnv};
        let cfg = SingulationConfig {
            max_episode_steps: 2,
            ..SingulationConfig::default()
        };
        let envs: Vec<Box<dyn Env>> = (0..3)
            .map(|_| Box::new(SingulationEnv::new(cfg.clone(), 0).unwrap()) as Box<dyn Env>)
            .collect();
        let mut v = VecEnv::new(envs, 2).unwrap();
        v.reset(3);
        let dim = v.spec().action.dim();
        let ahead: Vec<f32> = (0..3 * dim)
            .map(|i| if i % 2 == 0 { 1.5 } else { 1.0 })
            .collect();
        v.step(&ahead).unwrap();
        assert!(v.final_observations().all(|f| f.is_none()));
        v.step(&ahead).unwrap();
        for (i, (step, fin)) in v.steps().zip(v.final_observations()).enumerate() {
            assert!(step.truncated, "env {i}");
            let fin = fin.expect("the finished episode's last observation is kept");
            // The returned observation is the new episode's first, from episode seed 1.
            let mut fresh = SingulationEnv::new(cfg.clone(), 0).unwrap();
            assert_eq!(step.obs, fresh.reset(episode_seed(3, i, 1)), "env {i}");
            assert_ne!(&step.obs, fin, "env {i}");
        }
        // A step that ends nothing clears them.
        v.step(&ahead).unwrap();
        assert!(v.final_observations().all(|f| f.is_none()));
    }

    #[test]
    fn a_bad_action_moves_no_env() {
        let envs: Vec<Box<dyn Env>> = (0..2)
            .map(|_| {
                Box::new(SortingEnv::new(SortingConfig::default(), 0).unwrap()) as Box<dyn Env>
            })
            .collect();
        let mut v = VecEnv::new(envs, 1).unwrap();
        v.reset(1);
        let dim = v.spec().action.dim();
        let mut actions = vec![0.5; 2 * dim];
        actions[dim + 3] = f32::NAN;
        let before: Vec<_> = (0..2)
            .map(|i| v.env(i).parcel_world().unwrap().parcels().to_vec())
            .collect();
        assert!(matches!(
            v.step(&actions),
            Err(TaskError::ActionNotFinite { index: 3, .. })
        ));
        assert!(matches!(
            v.step(&actions[..dim]),
            Err(TaskError::ActionLength { .. })
        ));
        let after: Vec<_> = (0..2)
            .map(|i| v.env(i).parcel_world().unwrap().parcels().to_vec())
            .collect();
        assert_eq!(before, after);
    }
}
