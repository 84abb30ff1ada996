//! PPO's configuration: the hyperparameters with Stable-Baselines3's defaults, their checks
//! (each refusal names its key, `ppo.…`) and the task symmetry that `mirror_augment` uses.

use actuate_tasks::{EnvSpec, Mirror};
use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::nets::Activation;
use crate::structure::StructureConfig;

/// A log σ of the Gaussian policy (`log_std_init`, `log_std_min`): one value for all
/// dimensions or one each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LogStdInit {
    /// The same for every dimension.
    All(f32),
    /// One per action dimension.
    PerDimension(Vec<f32>),
}

impl LogStdInit {
    /// The values for an action of `dim` dimensions (`None`: as written).
    pub fn values(&self, dim: Option<usize>) -> Vec<f32> {
        match self {
            Self::All(v) => vec![*v; dim.unwrap_or(1)],
            Self::PerDimension(v) => v.clone(),
        }
    }
}

/// PPO hyperparameters; defaults are Stable-Baselines3's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Adam step size α (SB3: 3e-4).
    pub learning_rate: f64,
    /// Decay α linearly to 0 over the run's total steps (SB3: constant).
    pub linear_lr_decay: bool,
    /// Adam step size of the value network (`vf.*`; none: `learning_rate`, SB3's one rate
    /// for both). The critic steps at this multiple of the policy's α throughout, so linear
    /// decay and the adaptive schedule scale both. Ours: fine-tuning a cloned policy needs a
    /// slow policy under a critic that still learns (measured in bench/notes/insertion.md).
    pub vf_learning_rate: Option<f64>,
    /// Steps per env per rollout (SB3: 2048).
    pub n_steps: usize,
    /// Minibatch size (SB3: 64).
    pub batch_size: usize,
    /// Passes over each rollout (SB3: 10).
    pub n_epochs: usize,
    /// Discount γ (0.99).
    pub gamma: f32,
    /// GAE λ (0.95).
    pub gae_lambda: f32,
    /// Surrogate clipping ε (0.2).
    pub clip_range: f32,
    /// Dual clip c > 1 (none, SB3's plain clipped surrogate): for a negative advantage the
    /// surrogate min(r·A, clip(r, 1 ± ε)·A) is bounded below by c·A, so a sample whose ratio
    /// r has run far past 1 + ε no longer drives the update by r·A (dual-clip PPO, Ye et al.
    /// 2020, "Mastering Complex Control in MOBA Games with Deep Reinforcement Learning",
    /// eq. 5, c = 3). Ours (measured on insertion in bench/notes/insertion.md).
    pub dual_clip: Option<f32>,
    /// Value clipping ε_v; none by default (SB3: `clip_range_vf=None`).
    pub clip_range_vf: Option<f32>,
    /// Normalise advantages per minibatch (true).
    pub normalize_advantage: bool,
    /// Entropy coefficient c_e (0).
    pub ent_coef: f32,
    /// Value-loss coefficient c_v (0.5).
    pub vf_coef: f32,
    /// Largest gradient L2 norm (0.5).
    pub max_grad_norm: f64,
    /// Stop an update's epochs early when the approximate KL exceeds 1.5× this (none).
    pub target_kl: Option<f32>,
    /// Adapt α to how far each step moves the policy (none: α stays `learning_rate`, SB3's
    /// constant schedule). After every minibatch, with κ this value and KL the approximate KL
    /// of the current policy from the rollout's on that minibatch: α ← max(α/1.5,
    /// `adaptive_lr_min`) when KL > 2κ, α ← min(1.5·α, `adaptive_lr_max`) when KL < κ/2
    /// (the "adaptive" schedule of rl_games, Makoviichuk & Makoviychuk 2021, whose κ is
    /// 0.008). `learning_rate` is where α starts; α carries over from update to update and
    /// is saved in the checkpoint. Ours (Adam's steps are of a fixed size, however small σ
    /// has become; measured in bench/notes/insertion.md); seed 002 is silent.
    pub adaptive_lr_kl: Option<f32>,
    /// Smallest α of the adaptive schedule (rl_games: 1e-6).
    pub adaptive_lr_min: f64,
    /// Largest α of the adaptive schedule (rl_games: 1e-2).
    pub adaptive_lr_max: f64,
    /// Initial log σ (0): one value for every action dimension, or one per dimension (ours:
    /// a precise dimension can start with less exploration noise than a coarse one).
    pub log_std_init: LogStdInit,
    /// A floor under log σ, one value for every action dimension or one per dimension (none:
    /// SAC's −20 for log σ_φ(s), no floor for the vector). The policy never explores less
    /// than this; where its own log σ is lower it is clamped, with no gradient. Ours
    /// (bench/notes/insertion.md has why).
    pub log_std_min: Option<LogStdInit>,
    /// log σ as a function of the state, log σ_φ(s) from its own MLP (`pi_hidden` widths,
    /// output weights near 0, output bias `log_std_init`, clamped to [−20, 2] as SAC's),
    /// instead of one learned vector (false, SB3's default). Ours, for tasks where the
    /// exploration a state can bear differs by orders of magnitude, as in insertion: 0.5 mm
    /// over the opening, centimetres away from it (seed 002 §4.3 gives SAC's policy "mean and
    /// variance components, each generated by separate FCNNs of identical structure").
    pub state_dependent_std: bool,
    /// Gain of the policy head's orthogonal initialisation (SB3: 0.01, so π_θ starts near
    /// 0). 0 starts π_θ at exactly 0: a residual policy then starts as π_BASE itself.
    pub policy_head_gain: f32,
    /// Orthogonal initialisation (true).
    pub ortho_init: bool,
    /// Policy MLP hidden widths (SB3: [64, 64]).
    pub pi_hidden: Vec<usize>,
    /// Value MLP hidden widths ([64, 64]).
    pub vf_hidden: Vec<usize>,
    /// Hidden nonlinearity (tanh).
    pub activation: Activation,
    /// Normalise observations with running statistics (off; SB3 `VecNormalize(norm_obs)`).
    pub normalize_obs: bool,
    /// Scale rewards by the running std of the discounted return (off).
    pub normalize_reward: bool,
    /// Clip normalised observations to ±this (10).
    pub clip_obs: f32,
    /// Clip normalised rewards to ±this (10).
    pub clip_reward: f32,
    /// Adam ε (SB3's PPO: 1e-5).
    pub adam_eps: f64,
    /// Let the Gaussian live in [−1, 1]ᵈ and map it linearly onto the action box,
    /// a = low + (clip(u, −1, 1) + 1)/2·(high − low), instead of clipping u to the box itself
    /// (SB3's behaviour, the default). For boxes like sorting's [0, π] × [0, 2 m/s], where
    /// the initial mean 0 sits on the lower bound (cells stopped), this starts the policy
    /// mid-box instead (seed 001 is silent; our choice, used by configs/sorting-ppo.toml).
    pub normalize_actions: bool,
    /// Correlation ρ ∈ [0, 1) of the exploration noise from one rollout step to the next, per
    /// env and action dimension: ε_t = ρ·ε_{t−1} + √(1 − ρ²)·ξ_t, ξ_t ~ N(0, I), restarted
    /// from ξ at each episode's start (0, SB3's i.i.d. noise). Each ε_t is still N(0, I), so
    /// every sample is still drawn from the policy N(μ, σ²) the update's ratios assume; what
    /// changes is that a perturbation persists for ~1/(1 − ρ) steps, long enough for the
    /// controller to carry it out (ours: temporally correlated exploration as in DDPG's
    /// Ornstein–Uhlenbeck noise, Lillicrap et al. 2016, and the coloured noise of Eberhard
    /// et al. 2023, "Pink noise is all you need"; seed 002 is silent).
    pub noise_correlation: f32,
    /// The policy mean's structure (seed 002 §3.2–3.3): `mlp` (the default), `residual`
    /// (π_BASE + λ·π_θ) or `msvf` ([`crate::structure`]).
    pub structure: StructureConfig,
    /// Add each minibatch's mirror images to it (off; ours): the task must declare a mirror
    /// symmetry (`EnvSpec::mirror`: Pendulum, Box2D, Box3D). The minibatch doubles, the
    /// number of gradient steps stays. A policy that has learned one side of a symmetric
    /// task learns the other from the same episodes (bench/notes/insertion.md).
    pub mirror_augment: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            learning_rate: 3e-4,
            linear_lr_decay: false,
            vf_learning_rate: None,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            dual_clip: None,
            clip_range_vf: None,
            normalize_advantage: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            adaptive_lr_kl: None,
            adaptive_lr_min: 1e-6,
            adaptive_lr_max: 1e-2,
            log_std_init: LogStdInit::All(0.0),
            log_std_min: None,
            state_dependent_std: false,
            policy_head_gain: 0.01,
            ortho_init: true,
            pi_hidden: vec![64, 64],
            vf_hidden: vec![64, 64],
            activation: Activation::Tanh,
            normalize_obs: false,
            normalize_reward: false,
            clip_obs: 10.0,
            clip_reward: 10.0,
            adam_eps: 1e-5,
            normalize_actions: false,
            noise_correlation: 0.0,
            structure: StructureConfig::Mlp,
            mirror_augment: false,
        }
    }
}

impl PpoConfig {
    /// Checks every value for a run with `num_envs` envs, naming the key (`ppo.…`).
    pub fn validate(&self, num_envs: usize) -> Result<()> {
        let k = |f: &str| format!("ppo.{f}");
        let positive = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RlError::config(k(f), format!("must be positive, got {v}")))
            }
        };
        let unit = |f: &str, v: f32| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(RlError::config(k(f), format!("must be in [0, 1], got {v}")))
            }
        };
        positive("learning_rate", self.learning_rate)?;
        if let Some(lr) = self.vf_learning_rate {
            positive("vf_learning_rate", lr)?;
        }
        positive("n_steps", self.n_steps as f64)?;
        positive("batch_size", self.batch_size as f64)?;
        positive("n_epochs", self.n_epochs as f64)?;
        let rollout = self.n_steps * num_envs;
        if self.batch_size > rollout {
            return Err(RlError::config(
                k("batch_size"),
                format!(
                    "{} is larger than the rollout (n_steps {} × {num_envs} envs = {rollout})",
                    self.batch_size, self.n_steps
                ),
            ));
        }
        unit("gamma", self.gamma)?;
        unit("gae_lambda", self.gae_lambda)?;
        positive("clip_range", self.clip_range as f64)?;
        if let Some(c) = self.dual_clip
            && !(c.is_finite() && c > 1.0)
        {
            return Err(RlError::config(
                k("dual_clip"),
                format!("must be greater than 1, got {c}"),
            ));
        }
        if let Some(c) = self.clip_range_vf {
            positive("clip_range_vf", c as f64)?;
        }
        if !(self.ent_coef.is_finite() && self.ent_coef >= 0.0) {
            return Err(RlError::config(k("ent_coef"), "must be ≥ 0"));
        }
        positive("vf_coef", self.vf_coef as f64)?;
        positive("max_grad_norm", self.max_grad_norm)?;
        if let Some(t) = self.target_kl {
            positive("target_kl", t as f64)?;
        }
        if let Some(kl) = self.adaptive_lr_kl {
            positive("adaptive_lr_kl", kl as f64)?;
            positive("adaptive_lr_min", self.adaptive_lr_min)?;
            let (lo, hi, lr) = (
                self.adaptive_lr_min,
                self.adaptive_lr_max,
                self.learning_rate,
            );
            if !(hi.is_finite() && lo <= lr && lr <= hi) {
                return Err(RlError::config(
                    k("adaptive_lr_max"),
                    format!(
                        "needs adaptive_lr_min ≤ learning_rate ≤ adaptive_lr_max, got {lo} ≤ \
                         {lr} ≤ {hi}"
                    ),
                ));
            }
            if self.linear_lr_decay {
                return Err(RlError::config(
                    k("adaptive_lr_kl"),
                    "cannot be combined with ppo.linear_lr_decay (both set the learning rate)",
                ));
            }
        }
        if !self.log_std_init.values(None).iter().all(|v| v.is_finite()) {
            return Err(RlError::config(k("log_std_init"), "must be finite"));
        }
        if let Some(m) = &self.log_std_min
            && !m.values(None).iter().all(|v| v.is_finite() && *v <= 2.0)
        {
            return Err(RlError::config(
                k("log_std_min"),
                "must be finite and at most 2 (log σ's upper bound)",
            ));
        }
        if !(0.0..1.0).contains(&self.noise_correlation) {
            return Err(RlError::config(
                k("noise_correlation"),
                format!("must be in [0, 1), got {}", self.noise_correlation),
            ));
        }
        if !(self.policy_head_gain.is_finite() && self.policy_head_gain >= 0.0) {
            return Err(RlError::config(k("policy_head_gain"), "must be ≥ 0"));
        }
        for (f, h) in [
            ("pi_hidden", &self.pi_hidden),
            ("vf_hidden", &self.vf_hidden),
        ] {
            if h.is_empty() || h.contains(&0) {
                return Err(RlError::config(
                    k(f),
                    "need at least one layer, none of width 0",
                ));
            }
        }
        positive("clip_obs", self.clip_obs as f64)?;
        positive("clip_reward", self.clip_reward as f64)?;
        positive("adam_eps", self.adam_eps)?;
        self.structure.validate("ppo.structure")?;
        if self.structure != StructureConfig::Mlp {
            // The structured means read the raw observation and act in the env's units.
            for (f, on) in [
                ("normalize_obs", self.normalize_obs),
                ("normalize_actions", self.normalize_actions),
            ] {
                if on {
                    return Err(RlError::config(
                        k(f),
                        format!(
                            "must be false with structure `{}` (it reads the observation itself \
                             and acts in the env's units)",
                            self.structure.name()
                        ),
                    ));
                }
            }
        }
        if self.mirror_augment && self.normalize_obs {
            return Err(RlError::config(
                k("mirror_augment"),
                "needs ppo.normalize_obs = false (the reflection acts on the env's observation)",
            ));
        }
        Ok(())
    }

    /// The task's mirror when `mirror_augment` is on (`None` off), checked against what the
    /// learner sees: `obs_dim` encoded values, the action box symmetric where a sign flips.
    pub(super) fn mirror(&self, spec: &EnvSpec, obs_dim: usize) -> Result<Option<Mirror>> {
        if !self.mirror_augment {
            return Ok(None);
        }
        let bad = |m: String| RlError::config("ppo.mirror_augment", m);
        let Some(m) = spec.mirror.clone() else {
            return Err(bad(format!(
                "the task `{}` ({}) declares no mirror symmetry",
                spec.task, spec.fidelity
            )));
        };
        if m.observation_sign.len() != obs_dim || m.action_sign.len() != spec.action.dim() {
            return Err(bad(format!(
                "the mirror has {} observation and {} action signs; the learner sees {obs_dim} \
                 and {} (set states have no mirror)",
                m.observation_sign.len(),
                m.action_sign.len(),
                spec.action.dim()
            )));
        }
        let a = &spec.action;
        if let Some(d) = (0..a.dim()).find(|&d| m.action_sign[d] < 0.0 && a.low[d] != -a.high[d]) {
            return Err(bad(format!(
                "action `{}` flips sign but its box [{}, {}] is not symmetric",
                a.names.get(d).map_or("?", String::as_str),
                a.low[d],
                a.high[d]
            )));
        }
        Ok(Some(m))
    }
}
