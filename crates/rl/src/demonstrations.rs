//! Behaviour cloning from a controller before learning (ours; seed 002 is silent on it).
//!
//! `[demonstrations]` in a train config rolls a controller of `actuate rollout` (for
//! insertion `scripted` or `linear_attractor`) out for some episodes and fits the policy's
//! mean to its actions by regression before PPO starts:
//!
//! L_BC = mean over samples and action dimensions of ((μ_θ(s) − a_ctrl(s)) / h)²,
//!
//! h the half-width of the action box per dimension, so metres and radians weigh alike; for
//! the MSVF the fix-center loss is added as in PPO's objective (c·L_FCL, seed 002 §4.4.1).
//! Only the policy's mean is fitted (the variables under `pi.`): σ and the value function
//! start as they would without it. The stable vector fields this policy class comes from
//! were learnt from demonstrations in the first place (Urain et al. 2020, ImitationFlow;
//! Rana et al. 2020, Euclideanizing Flows), so the MSVF can start from a field that already
//! knows the way in. A run with it is a run *from demonstrations*; report it as one.
//!
//! A clone drifts off the states it was shown and its errors compound there. `dagger_rounds`
//! adds DAgger (Ross, Gordon & Bagnell 2011, with β = 0 after the first round): the fitted
//! policy's deterministic mean drives `dagger_episodes` new episodes, the controller labels
//! every state they visit, the samples join the set, and the fit goes on over all of it for
//! `dagger_epochs`.

use actuate_tasks::Scenario;
use actuate_tasks::controllers::make_controller;
use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::rollout::Observer;

/// `[demonstrations]`: which controller, how much of it, and how to fit it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoConfig {
    /// The controller whose actions the policy's mean is fitted to (a name of `actuate
    /// rollout --controller` for the task).
    pub controller: String,
    /// Episodes of it, from env seeds `seed + 1_000_000 + k` (ours: 20).
    #[serde(default = "twenty")]
    pub episodes: u32,
    /// Passes over the samples (ours: 50).
    #[serde(default = "fifty")]
    pub epochs: u32,
    /// Samples per Adam step (ours: 256).
    #[serde(default = "two_five_six")]
    pub batch_size: usize,
    /// Adam's step size (ours: 1e-3).
    #[serde(default = "milli")]
    pub learning_rate: f64,
    /// Rounds of DAgger after the first fit (ours: 0, plain cloning).
    #[serde(default)]
    pub dagger_rounds: u32,
    /// Episodes the policy drives per round, from env seeds `seed + 2_000_000 + r·n + k`
    /// (default: `episodes`).
    #[serde(default)]
    pub dagger_episodes: Option<u32>,
    /// Passes over the whole set after each round (default: `epochs`).
    #[serde(default)]
    pub dagger_epochs: Option<u32>,
}

fn twenty() -> u32 {
    20
}
fn fifty() -> u32 {
    50
}
fn two_five_six() -> usize {
    256
}
fn milli() -> f64 {
    1e-3
}

impl DemoConfig {
    /// Refuses values that cannot run, naming the key.
    pub fn validate(&self) -> Result<()> {
        let bad = |k: &str, why: &str| Err(RlError::config(format!("demonstrations.{k}"), why));
        if self.episodes == 0 {
            return bad("episodes", "need at least 1");
        }
        if self.epochs == 0 {
            return bad("epochs", "need at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "need at least 1");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad("learning_rate", "must be a finite number above 0");
        }
        if self.dagger_episodes == Some(0) {
            return bad("dagger_episodes", "need at least 1");
        }
        if self.dagger_epochs == Some(0) {
            return bad("dagger_epochs", "need at least 1");
        }
        Ok(())
    }

    /// Episodes per DAgger round.
    pub fn dagger_episodes(&self) -> u32 {
        self.dagger_episodes.unwrap_or(self.episodes)
    }

    /// Passes over the set after each DAgger round.
    pub fn dagger_epochs(&self) -> u32 {
        self.dagger_epochs.unwrap_or(self.epochs)
    }
}

/// A controller's rollouts: the encoded observation rows the policy sees and the env
/// actions the controller took there.
#[derive(Debug, Clone, Default)]
pub struct Demonstrations {
    /// `samples × obs_dim` rows, encoded and normalised as the learner's observer does.
    pub rows: Vec<f32>,
    /// `samples × act_dim` env actions.
    pub actions: Vec<f32>,
    /// Action dimensions.
    pub act_dim: usize,
    /// Episodes rolled out.
    pub episodes: u32,
    /// Of them, those that reached the goal (`info.task.goal_reached()`; insertion).
    pub reached_goal: u32,
    /// Mean undiscounted return.
    pub mean_return: f64,
}

impl Demonstrations {
    /// Samples (steps).
    pub fn len(&self) -> usize {
        self.actions.len().checked_div(self.act_dim).unwrap_or(0)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds `other`'s samples (a DAgger round's) to these; the episode counts stay this
    /// set's.
    pub fn extend(&mut self, other: &Demonstrations) {
        self.rows.extend_from_slice(&other.rows);
        self.actions.extend_from_slice(&other.actions);
    }
}

/// Who moves the env while the controller labels the states: the controller itself, on
/// env seeds `seed + 1_000_000 + k`, or a policy mapping an encoded row to an env action
/// in DAgger round `round`, on seeds `seed + 2_000_000 + round·n + k`.
enum Driver<'a> {
    Controller,
    Policy {
        round: u32,
        policy: &'a mut dyn FnMut(&[f32]) -> Result<Vec<f32>>,
    },
}

impl Driver<'_> {
    /// The episodes' env seeds.
    fn seeds(&self, cfg: &DemoConfig, seed: u64) -> Vec<u64> {
        let (base, n) = match self {
            Driver::Controller => (seed + 1_000_000, cfg.episodes as u64),
            Driver::Policy { round, .. } => {
                let n = cfg.dagger_episodes() as u64;
                (seed + 2_000_000 + *round as u64 * n, n)
            }
        };
        (base..base + n).collect()
    }
}

/// Rolls `cfg.controller` out on envs of `scenario` for `cfg.episodes` episodes.
pub fn collect(
    cfg: &DemoConfig,
    scenario: &Scenario,
    observer: &Observer,
    seed: u64,
    rng: &mut dyn RngCore,
) -> Result<Demonstrations> {
    label(cfg, scenario, observer, seed, Driver::Controller, rng)
}

/// DAgger round `round` (from 0): `policy` drives [`DemoConfig::dagger_episodes`] episodes,
/// `cfg.controller` labels their states; `reached_goal` and `mean_return` are the policy's.
pub fn collect_dagger(
    cfg: &DemoConfig,
    scenario: &Scenario,
    observer: &Observer,
    seed: u64,
    round: u32,
    policy: &mut dyn FnMut(&[f32]) -> Result<Vec<f32>>,
    rng: &mut dyn RngCore,
) -> Result<Demonstrations> {
    let driver = Driver::Policy { round, policy };
    label(cfg, scenario, observer, seed, driver, rng)
}

/// The episodes of `driver`, every state labelled with `cfg.controller`'s action.
fn label(
    cfg: &DemoConfig,
    scenario: &Scenario,
    observer: &Observer,
    seed: u64,
    mut driver: Driver<'_>,
    rng: &mut dyn RngCore,
) -> Result<Demonstrations> {
    let seeds = driver.seeds(cfg, seed);
    let mut env = scenario.build(seed)?;
    let spec = env.spec().clone();
    let mut controller = make_controller(&cfg.controller, scenario, &spec, seed)
        .map_err(|e| RlError::config("demonstrations.controller", e.to_string()))?;
    let act_dim = spec.action.dim();
    let mut d = Demonstrations {
        act_dim,
        ..Demonstrations::default()
    };
    let mut action = vec![0.0f32; act_dim];
    let mut total = 0.0;
    let episodes = seeds.len() as u32;
    for episode_seed in seeds {
        let mut obs = env.reset(episode_seed);
        loop {
            let row = observer.observe_one(&obs, env.as_ref(), rng)?;
            controller.act(&obs, &mut action);
            d.rows.extend_from_slice(&row);
            d.actions.extend_from_slice(&action);
            let step = match &mut driver {
                Driver::Controller => env.step(&action)?,
                Driver::Policy { policy, .. } => env.step(&policy(&row)?)?,
            };
            total += step.reward as f64;
            if step.terminated || step.truncated {
                d.reached_goal += step.info.task.goal_reached() as u32;
                break;
            }
            obs = step.obs;
        }
    }
    d.episodes = episodes;
    d.mean_return = total / episodes as f64;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{StateConfig, StateEncoder};
    use actuate_tasks::Observation;
    use actuate_tasks::insertion::{InsertionConfig, InsertionKind, Region};
    use rand::SeedableRng;

    #[test]
    fn a_dagger_round_labels_the_states_the_policy_visits_with_the_controllers_actions() {
        let env = InsertionConfig::new(InsertionKind::Box2d, Region::T);
        let max_steps = env.max_episode_steps as usize;
        let scenario = Scenario::Insertion(env);
        let spec = scenario.build(0).unwrap().spec().clone();
        let encoder = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let observer = Observer::new(encoder, None);
        let cfg: DemoConfig =
            toml::from_str("controller = \"scripted\"\nepisodes = 1\ndagger_episodes = 2").unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        // A policy that never moves: its episodes run to the step limit, and what the
        // controller would do there is recorded, not done.
        let mut still = |_: &[f32]| Ok(vec![0.0f32; 3]);
        let d = collect_dagger(&cfg, &scenario, &observer, 0, 0, &mut still, &mut rng).unwrap();
        assert_eq!((d.episodes, d.reached_goal, d.len()), (2, 0, 2 * max_steps));
        let mut scripted = make_controller("scripted", &scenario, &spec, 0).unwrap();
        let mut label = [0f32; 3];
        for (row, action) in d.rows.chunks(12).zip(d.actions.chunks(3)) {
            scripted.act(&Observation::Vector(row.to_vec()), &mut label);
            assert_eq!(action, label);
        }
        assert!(
            d.actions.iter().any(|&a| a != 0.0),
            "the labels are not the policy's"
        );
        // The controller itself in the same episodes gets in, in fewer steps.
        let own = collect(&cfg, &scenario, &observer, 0, &mut rng).unwrap();
        assert_eq!(own.reached_goal, 1);
        assert!(own.len() < max_steps);
        // Each round has seeds of its own.
        let next = collect_dagger(&cfg, &scenario, &observer, 0, 1, &mut still, &mut rng).unwrap();
        assert_ne!(next.rows[..12], d.rows[..12]);
        assert_ne!(next.rows[..12], d.rows[max_steps * 12..max_steps * 12 + 12]);
    }
}
