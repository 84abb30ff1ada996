//! Seed 002's stability claims for a policy with the MSVF structure (§3.3.3, §4.4), checked on
//! any learner that has one — right after the fix-center pre-training, or loaded from a
//! checkpoint after training (`actuate eval --stability`):
//!
//! - **the goal is a fixed point**: the deterministic action at the goal pose is (almost) zero;
//! - **‖z‖ falls along the field**: from each episode's start, the policy's own deterministic
//!   step applied without physics (x ← x ⊕ Δx) lowers ‖z‖ = ‖F_θ(LOGMAP(x))‖ at every step
//!   and reaches the goal;
//! - **‖z‖ falls along the rolled-out trajectory**: in the env, every policy step taken while
//!   the peg is still above the hole (nothing to touch) lowers ‖z‖. Once the peg can touch
//!   the hole, contacts may hold it back or push it aside; those steps are counted and their
//!   largest rise reported, not required to fall (the field is stable, the contact is not
//!   part of it).

use actuate_tasks::insertion::{InsertionConfig, InsertionEnv, Pose};
use actuate_tasks::vec_env::episode_seed;
use actuate_tasks::{Env, Observation};
use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::{Result, RlError};
use crate::learner::Learner;
use crate::msvf::tangent_of_observation;

/// Steps of the field integrated without physics, per start.
pub const FIELD_STEPS: usize = 200;

/// ‖z‖ below this is at the goal (the latent space's units are the tangent chart's: metres
/// and radians).
pub const AT_GOAL: f64 = 1e-3;

/// Largest |action| at the goal that still counts as a fixed point (the action's units, m
/// and rad; 2 mm is below the 1 mm-clearance fit's tolerance on either side).
pub const GOAL_ACTION_TOLERANCE: f64 = 2e-3;

/// What [`check_msvf`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StabilityReport {
    /// The largest |action| at the goal pose (deterministic policy, the action's units).
    pub goal_action_max_abs: f64,
    /// The field integrated without physics.
    pub field: FieldCheck,
    /// Rollouts in the env.
    pub env: EnvCheck,
}

impl StabilityReport {
    /// Whether every claim holds: the goal a fixed point (|a| < [`GOAL_ACTION_TOLERANCE`]),
    /// ‖z‖ falling at every field step and every free env step, every field trajectory at the
    /// goal.
    pub fn holds(&self) -> bool {
        self.goal_action_max_abs < GOAL_ACTION_TOLERANCE
            && self.field.increases == 0
            && self.field.reached == self.field.trajectories
            && self.env.free_increases == 0
    }
}

/// ‖z‖ along the field integrated without physics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldCheck {
    /// Starts (the episodes' reset poses).
    pub trajectories: u64,
    /// Steps taken before reaching the goal, over all starts.
    pub steps: u64,
    /// Steps where ‖z‖ did not fall (and was not yet at the goal).
    pub increases: u64,
    /// Starts whose trajectory reached ‖z‖ < [`AT_GOAL`] within [`FIELD_STEPS`].
    pub reached: u64,
    /// The largest ‖z‖ at the end of a trajectory.
    pub max_final_norm: f64,
}

/// ‖z‖ along the deterministic policy's episodes in the env.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvCheck {
    /// Episodes.
    pub episodes: u64,
    /// Episodes that reached the goal.
    pub successes: u64,
    /// Policy steps ending with the peg above the hole (free space).
    pub free_steps: u64,
    /// Of those, steps where ‖z‖ did not fall.
    pub free_increases: u64,
    /// Policy steps ending with the peg low enough to touch the hole.
    pub contact_steps: u64,
    /// Of those, steps where ‖z‖ did not fall.
    pub contact_increases: u64,
    /// The largest rise of ‖z‖ in one contact step (0 if none rose).
    pub max_contact_increase: f64,
}

/// ‖z‖ of the pose observation `obs` (12 values) under `learner`'s MSVF.
fn latent_norm(learner: &dyn Learner, obs: &[f32], planar: bool) -> Result<f64> {
    let msvf = learner
        .msvf()
        .ok_or_else(|| RlError::config("structure.kind", "the policy has no MSVF structure"))?;
    let x: Vec<f32> = tangent_of_observation(obs, planar)
        .into_iter()
        .map(|v| v as f32)
        .collect();
    let d = x.len();
    let x = Tensor::from_vec(x, (1, d), &Device::Cpu)?.to_dtype(msvf.dtype())?;
    let z: Vec<f64> = msvf
        .flow(&x)?
        .to_dtype(candle_core::DType::F64)?
        .flatten_all()?
        .to_vec1()?;
    Ok(z.iter().map(|v| v * v).sum::<f64>().sqrt())
}

/// Runs the three checks on `episodes` starts of the insertion scenario `cfg`, episode e
/// from `episode_seed(seed, 0, e)` (the evaluation runner's seeds).
pub fn check_msvf(
    learner: &mut dyn Learner,
    cfg: &InsertionConfig,
    episodes: u64,
    seed: u64,
) -> Result<StabilityReport> {
    if learner.msvf().is_none() {
        return Err(RlError::config(
            "structure.kind",
            "the stability check needs a policy with the msvf structure",
        ));
    }
    let mut env = InsertionEnv::new(cfg.clone(), seed)?;
    let planar = cfg.env.is_planar();
    let control = cfg.control.clone();
    let touch = env.geometry().top + env.geometry().peg_radius();
    let up = env.geometry().up();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut act = |learner: &mut dyn Learner, env: &InsertionEnv, obs: &Observation| {
        let row = learner.observer().observe_one(obs, env, &mut rng)?;
        learner.act(&row, true)
    };

    let mut goal = Vec::new();
    Pose::goal().observation(&mut goal);
    let goal = Observation::Vector(goal);
    let goal_action_max_abs = act(learner, &env, &goal)?
        .iter()
        .fold(0.0f64, |m, &a| m.max(a.abs() as f64));

    let mut field = FieldCheck {
        trajectories: episodes,
        steps: 0,
        increases: 0,
        reached: 0,
        max_final_norm: 0.0,
    };
    let mut roll = EnvCheck {
        episodes,
        successes: 0,
        free_steps: 0,
        free_increases: 0,
        contact_steps: 0,
        contact_increases: 0,
        max_contact_increase: 0.0,
    };
    for e in 0..episodes {
        let start = env.reset(episode_seed(seed, 0, e));

        let mut obs = start.clone();
        let mut last = latent_norm(learner, obs.values(), planar)?;
        for _ in 0..FIELD_STEPS {
            if last < AT_GOAL {
                break;
            }
            let a = act(learner, &env, &obs)?;
            let mut next = Vec::new();
            Pose::from_observation(obs.values())
                .commanded(&a, planar, &control)
                .observation(&mut next);
            obs = Observation::Vector(next);
            let now = latent_norm(learner, obs.values(), planar)?;
            field.steps += 1;
            field.increases += (now >= last) as u64;
            last = now;
        }
        field.reached += (last < AT_GOAL) as u64;
        field.max_final_norm = field.max_final_norm.max(last);

        let mut obs = start;
        let mut last = latent_norm(learner, obs.values(), planar)?;
        loop {
            let a = act(learner, &env, &obs)?;
            let step = env.step(&a)?;
            let now = latent_norm(learner, step.obs.values(), planar)?;
            let rose = now >= last && now >= AT_GOAL;
            if env.pose().p[up] >= touch {
                roll.free_steps += 1;
                roll.free_increases += rose as u64;
            } else {
                roll.contact_steps += 1;
                roll.contact_increases += rose as u64;
                if rose {
                    roll.max_contact_increase = roll.max_contact_increase.max(now - last);
                }
            }
            last = now;
            if step.done() {
                roll.successes += step.info.task.goal_reached() as u64;
                break;
            }
            obs = step.obs;
        }
    }
    Ok(StabilityReport {
        goal_action_max_abs,
        field,
        env: roll,
    })
}
