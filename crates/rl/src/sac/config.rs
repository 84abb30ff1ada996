//! SAC's configuration: the hyperparameters with Stable-Baselines3's defaults and their checks
//! (each refusal names its key, `sac.…`).

use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::nets::Activation;
use crate::structure::StructureConfig;

/// SAC hyperparameters; defaults are Stable-Baselines3's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Adam step size of actor, critics and temperature (3e-4).
    pub learning_rate: f64,
    /// The actor's step size, when it should differ from the critics' (SB3: one rate for all).
    /// Ours: a slower actor than critic is the two-timescale condition of actor-critic
    /// convergence (Konda & Tsitsiklis 2000); a residual policy that starts at a good
    /// controller then moves only as fast as its critic learns where to.
    pub actor_learning_rate: Option<f64>,
    /// Decay the step size linearly to 0 over the run's total steps, for all three optimisers
    /// (SB3: constant; rl-baselines3-zoo's `lin_…` schedules, e.g. its SAC settings for
    /// several Bullet tasks). SB3 sets it from the progress before each gradient phase, as here.
    pub linear_lr_decay: bool,
    /// Replay buffer capacity in transitions (1,000,000).
    pub buffer_size: usize,
    /// Env steps of uniform random actions before learning (100).
    pub learning_starts: usize,
    /// Minibatch size (256).
    pub batch_size: usize,
    /// Polyak coefficient τ (0.005).
    pub tau: f64,
    /// Discount γ (0.99).
    pub gamma: f32,
    /// Env steps (per env) between gradient phases (1).
    pub train_freq: usize,
    /// Gradient steps per phase (1).
    pub gradient_steps: usize,
    /// Gradient steps between target updates (1), counted over the whole run (SB3 counts
    /// within each gradient phase; the same for the default 1).
    pub target_update_interval: usize,
    /// Initial temperature α₀ (SB3 `ent_coef="auto"`: 1.0).
    pub ent_coef_init: f64,
    /// Learn α (true); false keeps α₀.
    pub auto_ent_coef: bool,
    /// Target entropy H̄; default −dim(A).
    pub target_entropy: Option<f64>,
    /// Hidden widths of the actor and of each critic (SB3: [256, 256]).
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity (ReLU).
    pub activation: Activation,
    /// The policy's structure (seed 002): `mlp` (the default); `residual`, where the env
    /// gets clip(π_BASE(s) + λ·a) with a the squashed sample scaled to the box (the replay
    /// buffer and critics keep a: π_BASE is part of the residual agent's environment); or
    /// `msvf`, where the Gaussian's mean is the field's step in the box's units (see
    /// [`Actor`]) and the MLP gives log σ only.
    pub structure: StructureConfig,
    /// Start the actor's mean outputs (their weights and biases) at zero, so tanh(μ) = 0: a
    /// residual policy then starts at π_BASE exactly (Silver et al. 2018, "Residual Policy
    /// Learning", initialise the residual at zero). SB3: off.
    pub mean_head_zero: bool,
    /// Gradient steps in which only the critics learn, the actor and α waiting: the burn-in
    /// of Silver et al. 2018, so a residual is not steered by an untrained critic. SB3: 0.
    pub actor_burn_in: u64,
    /// τ_π of an averaged actor (ours; SB3: none): after every actor step a second copy of the
    /// actor's weights moves by φ̄ ← τ_π·φ + (1 − τ_π)·φ̄, the Polyak averaging of the target
    /// critics applied to the policy (weight averaging for stability in deep RL: Nikishin et
    /// al. 2018; TD3's target actor, Fujimoto et al. 2018). The deterministic policy (every
    /// evaluation, `best.json`, the policy service) is then the average, over about 1/τ_π
    /// updates; exploration and the gradients keep the trained actor, so the training itself is
    /// the same as without it. `None` (the default): the trained actor is the policy.
    /// Measured on singulation: bench/notes/conveyor-learning.md, "An averaged actor".
    pub actor_ema_tau: Option<f64>,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            learning_rate: 3e-4,
            actor_learning_rate: None,
            linear_lr_decay: false,
            buffer_size: 1_000_000,
            learning_starts: 100,
            batch_size: 256,
            tau: 0.005,
            gamma: 0.99,
            train_freq: 1,
            gradient_steps: 1,
            target_update_interval: 1,
            ent_coef_init: 1.0,
            auto_ent_coef: true,
            target_entropy: None,
            hidden: vec![256, 256],
            activation: Activation::Relu,
            structure: StructureConfig::Mlp,
            mean_head_zero: false,
            actor_burn_in: 0,
            actor_ema_tau: None,
        }
    }
}

impl SacConfig {
    /// The actor's step size: `actor_learning_rate`, else `learning_rate`.
    pub fn actor_lr(&self) -> f64 {
        self.actor_learning_rate.unwrap_or(self.learning_rate)
    }

    /// Checks every value, naming the key (`sac.…`).
    pub fn validate(&self) -> Result<()> {
        let k = |f: &str| format!("sac.{f}");
        let positive = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RlError::config(k(f), format!("must be positive, got {v}")))
            }
        };
        positive("learning_rate", self.learning_rate)?;
        if let Some(lr) = self.actor_learning_rate {
            positive("actor_learning_rate", lr)?;
        }
        positive("buffer_size", self.buffer_size as f64)?;
        positive("batch_size", self.batch_size as f64)?;
        positive("train_freq", self.train_freq as f64)?;
        positive("gradient_steps", self.gradient_steps as f64)?;
        positive("target_update_interval", self.target_update_interval as f64)?;
        positive("ent_coef_init", self.ent_coef_init)?;
        let unit = |f: &str, v: f64| {
            if v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(RlError::config(k(f), format!("must be in (0, 1], got {v}")))
            }
        };
        unit("tau", self.tau)?;
        if let Some(tau) = self.actor_ema_tau {
            unit("actor_ema_tau", tau)?;
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(RlError::config(
                k("gamma"),
                format!("must be in [0, 1], got {}", self.gamma),
            ));
        }
        if self.batch_size > self.buffer_size {
            return Err(RlError::config(
                k("batch_size"),
                "larger than the replay buffer",
            ));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(RlError::config(
                k("hidden"),
                "need at least one layer, none of width 0",
            ));
        }
        self.structure.validate("sac.structure")?;
        if self.mean_head_zero && matches!(self.structure, StructureConfig::Msvf(_)) {
            return Err(RlError::config(
                k("mean_head_zero"),
                "the msvf structure's mean is the field's step, not an output of the MLP",
            ));
        }
        if let Some(h) = self.target_entropy
            && !h.is_finite()
        {
            return Err(RlError::config(k("target_entropy"), "must be finite"));
        }
        Ok(())
    }
}
