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
        Ok(())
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
    /// Of them, those that reached the goal (`info.goal_reached`; insertion).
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
}

/// Rolls `cfg.controller` out on envs of `scenario` for `cfg.episodes` episodes.
pub fn collect(
    cfg: &DemoConfig,
    scenario: &Scenario,
    observer: &Observer,
    seed: u64,
    rng: &mut dyn RngCore,
) -> Result<Demonstrations> {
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
    for k in 0..cfg.episodes {
        let mut obs = env.reset(seed + 1_000_000 + k as u64);
        loop {
            let row = observer.observe_one(&obs, env.as_ref(), rng)?;
            controller.act(&obs, &mut action);
            d.rows.extend_from_slice(&row);
            d.actions.extend_from_slice(&action);
            let step = env.step(&action)?;
            total += step.reward as f64;
            if step.terminated || step.truncated {
                d.reached_goal += step.info.goal_reached as u32;
                break;
            }
            obs = step.obs;
        }
    }
    d.episodes = cfg.episodes;
    d.mean_return = total / cfg.episodes as f64;
    Ok(d)
}
