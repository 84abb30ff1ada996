//! Many copies of an env stepped together, with auto-reset, optionally on several threads.
//!
//! Env `i` starts its episode `e` from [`episode_seed`]`(seed, i, e)`, so a `VecEnv` of N is
//! N envs stepped alone with those seeds, bit for bit, whatever the thread count. When an
//! episode ends the env is reset at once: the returned step carries the new episode's first
//! observation and the last observation of the finished one is kept in
//! [`VecEnv::final_observations`] (Stable-Baselines3's `terminal_observation`).

use rayon::prelude::*;

use crate::env::{Env, Observation, Step};
use crate::error::TaskError;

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
}

/// A vector of envs of one spec.
pub struct VecEnv {
    slots: Vec<Slot>,
    seed: u64,
    pool: Option<rayon::ThreadPool>,
    act_dim: usize,
}

impl VecEnv {
    /// Wraps `envs` (all of the same spec) and steps them on `threads` threads (1: the
    /// calling thread only).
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
        let pool = (threads > 1)
            .then(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build())
            .transpose()
            .map_err(|e| TaskError::invalid("threads", e.to_string()))?;
        Ok(Self {
            act_dim: spec.action.dim(),
            slots: envs
                .into_iter()
                .map(|env| Slot {
                    env,
                    step: Step::empty(),
                    final_obs: None,
                    episode: 0,
                })
                .collect(),
            seed: 0,
            pool,
        })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false: a `VecEnv` holds at least one env.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The envs' shared spec.
    pub fn spec(&self) -> &crate::env::EnvSpec {
        self.slots[0].env.spec()
    }

    /// Resets every env: env `i` from `episode_seed(seed, i, 0)`.
    pub fn reset(&mut self, seed: u64) -> Vec<Observation> {
        self.seed = seed;
        self.slots
            .iter_mut()
            .enumerate()
            .map(|(i, s)| {
                s.episode = 0;
                s.final_obs = None;
                s.env.reset(episode_seed(seed, i, 0))
            })
            .collect()
    }

    /// Steps every env with its slice of `actions` (`len() × action_dim`, env-major).
    /// Every slice is checked before any env moves, so a bad action changes nothing.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), TaskError> {
        let dim = self.act_dim;
        if actions.len() != dim * self.slots.len() {
            return Err(TaskError::ActionLength {
                expected: dim * self.slots.len(),
                got: actions.len(),
            });
        }
        for (s, a) in self.slots.iter().zip(actions.chunks(dim)) {
            s.env.spec().action.validate(a)?;
        }
        let seed = self.seed;
        let run = |(i, (s, a)): (usize, (&mut Slot, &[f32]))| {
            let Slot {
                env,
                step,
                final_obs,
                episode,
            } = s;
            env.step_into(a, step).expect("actions were validated");
            if step.done() {
                *episode += 1;
                *final_obs = Some(std::mem::replace(
                    &mut step.obs,
                    env.reset(episode_seed(seed, i, *episode)),
                ));
            } else {
                *final_obs = None;
            }
        };
        match &self.pool {
            None => self
                .slots
                .iter_mut()
                .zip(actions.chunks(dim))
                .enumerate()
                .for_each(run),
            Some(pool) => {
                // One contiguous block of envs per thread: no stealing, no shared cache lines
                // except at the block edges.
                let per = self.slots.len().div_ceil(pool.current_num_threads());
                pool.install(|| {
                    self.slots
                        .par_chunks_mut(per)
                        .zip(actions.par_chunks(per * dim))
                        .enumerate()
                        .for_each(|(c, (slots, acts))| {
                            for (i, sa) in slots.iter_mut().zip(acts.chunks(dim)).enumerate() {
                                run((c * per + i, sa));
                            }
                        })
                })
            }
        }
        Ok(())
    }

    /// The last step of env `i`.
    pub fn last_step(&self, i: usize) -> &Step {
        &self.slots[i].step
    }

    /// The last step of each env (after auto-reset, `obs` is the new episode's first).
    pub fn steps(&self) -> impl Iterator<Item = &Step> {
        self.slots.iter().map(|s| &s.step)
    }

    /// For each env whose episode ended on the last step, that episode's final observation.
    pub fn final_observations(&self) -> impl Iterator<Item = Option<&Observation>> {
        self.slots.iter().map(|s| s.final_obs.as_ref())
    }

    /// Env `i`.
    pub fn env(&self, i: usize) -> &dyn Env {
        self.slots[i].env.as_ref()
    }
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
        let before: Vec<_> = (0..2).map(|i| v.env(i).parcels().to_vec()).collect();
        assert!(matches!(
            v.step(&actions),
            Err(TaskError::ActionNotFinite { index: 3, .. })
        ));
        assert!(matches!(
            v.step(&actions[..dim]),
            Err(TaskError::ActionLength { .. })
        ));
        let after: Vec<_> = (0..2).map(|i| v.env(i).parcels().to_vec()).collect();
        assert_eq!(before, after);
    }
}
