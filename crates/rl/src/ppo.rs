//! Proximal policy optimisation (Schulman et al. 2017) over a [`VecEnv`], in one file: the
//! configuration, the actor-critic, the rollout and the update, top to bottom. Semantics and
//! defaults are Stable-Baselines3's `PPO` (so results can be compared one to one):
//!
//! - policy π(a|s) = N(μ_θ(s), diag σ²) with a state-independent log σ; the env gets the
//!   sample clipped to the action box, the buffer keeps the unclipped sample;
//! - advantages by GAE ([`compute_gae`]), bootstrapping from V(s_final) on truncation, not on
//!   termination; normalised per minibatch;
//! - loss L = −E[min(ρ·Â, clip(ρ, 1 − ε, 1 + ε)·Â)] + c_v·E[(R − V)²] − c_e·H[π],
//!   ρ = π_θ(a|s)/π_old(a|s), with optional value clipping V_old + clip(V − V_old, ±ε_v);
//! - Adam (ε = 1e-5 as SB3), global gradient-norm clipping, optional linear learning-rate
//!   decay, orthogonal initialisation (gains √2, policy head 0.01, value head 1);
//! - optional observation and reward normalisation with running statistics (SB3's
//!   `VecNormalize`), saved with the model.

use actuate_tasks::{EnvSpec, VecEnv};
use candle_core::{D, DType, Device, Module, Tensor};
use candle_nn::{VarBuilder, VarMap};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::distributions::{gaussian_entropy, gaussian_log_prob};
use crate::error::{Result, RlError};
use crate::gae::{Transitions, compute_gae};
use crate::init::{Init, named_vars, reinit};
use crate::learner::{Learner, Parts, RngState, TensorMap, load_vars, rng_from, var_tensors};
use crate::msvf::Msvf;
use crate::nets::{Activation, Mlp, MlpConfig};
use crate::normalize::RunningMeanStd;
use crate::optim::{Adam, clip_grad_norm};
use crate::rollout::{EpisodeTracker, Observer};
use crate::state::{Features, StateEncoder};
use crate::structure::{Actor, StructureConfig};

/// The initial log σ of the Gaussian policy: one value for all dimensions or one each.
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
    /// Initial log σ (0): one value for every action dimension, or one per dimension (ours:
    /// a precise dimension can start with less exploration noise than a coarse one).
    pub log_std_init: LogStdInit,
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
    /// The policy mean's structure (seed 002 §3.2–3.3): `mlp` (the default), `residual`
    /// (π_BASE + λ·π_θ) or `msvf` ([`crate::structure`]).
    pub structure: StructureConfig,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            learning_rate: 3e-4,
            linear_lr_decay: false,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            clip_range_vf: None,
            normalize_advantage: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            log_std_init: LogStdInit::All(0.0),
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
            structure: StructureConfig::Mlp,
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
        if !self.log_std_init.values(None).iter().all(|v| v.is_finite()) {
            return Err(RlError::config(k("log_std_init"), "must be finite"));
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
            // The structured means read the raw pose and produce actions in the env's units.
            for (f, on) in [
                ("normalize_obs", self.normalize_obs),
                ("normalize_actions", self.normalize_actions),
            ] {
                if on {
                    return Err(RlError::config(
                        k(f),
                        format!(
                            "must be false with structure `{}` (it reads the pose itself and \
                             acts in the env's units)",
                            self.structure.name()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// μ_θ(s) and V_φ(s) on a shared feature extractor, and the state-independent log σ.
pub struct ActorCritic {
    features: Features,
    pi: Actor,
    vf: Mlp,
    log_std: Tensor,
}

impl ActorCritic {
    /// The networks under `vb` (`features.*`, `pi.*`, `vf.*`, `log_std`).
    pub fn new(
        cfg: &PpoConfig,
        encoder: &StateEncoder,
        spec: &EnvSpec,
        vb: VarBuilder,
    ) -> Result<Self> {
        let act_dim = spec.action.dim();
        let features = encoder.features(vb.pp("features"))?;
        let mlp = |hidden: &[usize], output| MlpConfig {
            input: features.dim(),
            hidden: hidden.to_vec(),
            output,
            activation: cfg.activation,
        };
        let pi = Actor::new(
            &cfg.structure,
            &mlp(&cfg.pi_hidden, act_dim),
            spec,
            "ppo.structure",
            vb.pp("pi"),
        )?;
        let vf = Mlp::new(&mlp(&cfg.vf_hidden, 1), vb.pp("vf"))?;
        let log_std = vb.get_with_hints(act_dim, "log_std", candle_nn::Init::Const(0.0))?;
        Ok(Self {
            features,
            pi,
            vf,
            log_std,
        })
    }

    /// (μ `[batch, act_dim]`, V `[batch]`).
    pub fn forward(&self, obs: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let f = self.features.forward(obs)?;
        Ok((
            self.pi.mean(&f, obs)?,
            self.vf.forward(&f)?.squeeze(D::Minus1)?,
        ))
    }

    /// log σ.
    pub fn log_std(&self) -> &Tensor {
        &self.log_std
    }

    /// The policy mean's structure.
    pub fn actor(&self) -> &Actor {
        &self.pi
    }
}

/// Statistics of one update, SB3's names.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PpoStats {
    /// Mean clipped-surrogate loss.
    pub policy_gradient_loss: f32,
    /// Mean value loss.
    pub value_loss: f32,
    /// Mean −entropy.
    pub entropy_loss: f32,
    /// Mean approximate KL(π_old ‖ π), E[(ρ − 1) − log ρ].
    pub approx_kl: f32,
    /// Fraction of samples with |ρ − 1| > ε.
    pub clip_fraction: f32,
    /// 1 − Var(R − V)/Var(R) over the rollout.
    pub explained_variance: f32,
    /// Learning rate used.
    pub learning_rate: f64,
    /// σ averaged over action dimensions.
    pub std: f32,
}

/// A PPO learner with its rollout state.
pub struct Ppo {
    cfg: PpoConfig,
    varmap: VarMap,
    model: ActorCritic,
    opt: Adam,
    observer: Observer,
    low: Vec<f32>,
    high: Vec<f32>,
    act_dim: usize,
    rng: ChaCha8Rng,
    ret_rms: Option<RunningMeanStd>,
    ret_acc: Vec<f64>,
    /// Normalised current observation rows, one per env (empty before the first rollout).
    obs: Vec<f32>,
}

impl Ppo {
    /// A fresh learner for envs of `spec`, initialised from `seed`.
    pub fn new(
        cfg: PpoConfig,
        spec: &EnvSpec,
        encoder: StateEncoder,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self> {
        cfg.validate(num_envs)?;
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let act_dim = spec.action.dim();
        let model = ActorCritic::new(&cfg, &encoder, spec, vb)?;
        let scale_bias = model
            .actor()
            .msvf()
            .map_or(0.0, |m| m.initial_scale_bias() as f32);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sqrt2 = std::f32::consts::SQRT_2;
        let ortho = cfg.ortho_init;
        let log_std_init = cfg.log_std_init.values(Some(act_dim));
        if log_std_init.len() != act_dim {
            return Err(RlError::config(
                "ppo.log_std_init",
                format!(
                    "has {} values, the action has {act_dim} dimensions",
                    log_std_init.len()
                ),
            ));
        }
        let head_gain = cfg.policy_head_gain;
        reinit(&varmap, "", &mut rng, |name| {
            Some(if name == "log_std" {
                Init::Values(log_std_init.clone())
            } else if name == "pi.msvf.scale.out.bias" {
                Init::Const(scale_bias)
            } else if name.ends_with("bias") {
                if ortho {
                    Init::Const(0.0)
                } else {
                    Init::FanInUniform
                }
            } else if !ortho {
                Init::FanInUniform
            } else if name.starts_with("pi.out") {
                // The policy head: π_θ ≈ 0 (SB3's 0.01) or exactly 0.
                Init::Orthogonal { gain: head_gain }
            } else if name.starts_with("pi.msvf.ode.out") || name.starts_with("pi.msvf.scale.out") {
                // The MSVF's heads start near 0: F_θ ≈ identity and S_ψ ≈ its bias (the
                // initial scale).
                Init::Orthogonal { gain: 0.01 }
            } else if name.starts_with("vf.out") {
                Init::Orthogonal { gain: 1.0 }
            } else {
                Init::Orthogonal { gain: sqrt2 }
            })
        })?;
        if let Some(msvf) = model.actor().msvf() {
            pretrain_fix_center(msvf, &varmap)?;
        }
        let opt = Adam::new(named_vars(&varmap), cfg.learning_rate, cfg.adam_eps)?;
        let observer = Observer::new(encoder, cfg.normalize_obs.then_some(cfg.clip_obs));
        Ok(Self {
            ret_rms: cfg.normalize_reward.then(|| RunningMeanStd::new(1)),
            ret_acc: vec![0.0; num_envs],
            cfg,
            varmap,
            model,
            opt,
            observer,
            low: spec.action.low.clone(),
            high: spec.action.high.clone(),
            act_dim,
            rng,
            obs: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }

    /// The networks.
    pub fn model(&self) -> &ActorCritic {
        &self.model
    }

    /// Actions for `rows` of normalised encoded observations: the mean (deterministic) or a
    /// sample, as env actions (clipped to the box, or mapped onto it with `normalize_actions`),
    /// `rows.len()/obs_dim × act_dim` values.
    pub fn act(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let n = rows.len() / self.observer.dim();
        let x = Tensor::from_slice(rows, (n, self.observer.dim()), &Device::Cpu)?;
        let (mean, _) = self.model.forward(&x)?;
        let mut a = mean.flatten_all()?.to_vec1::<f32>()?;
        if !deterministic {
            self.add_noise(&mut a)?;
        }
        self.to_env(&mut a);
        Ok(a)
    }

    /// μ → μ + σ·ε, ε ~ N(0, I) from the learner's RNG.
    fn add_noise(&mut self, a: &mut [f32]) -> Result<()> {
        let std: Vec<f32> = self.model.log_std().exp()?.to_vec1()?;
        for (i, v) in a.iter_mut().enumerate() {
            let e: f32 = StandardNormal.sample(&mut self.rng);
            *v += std[i % self.act_dim] * e;
        }
        Ok(())
    }

    /// Policy samples → env actions: clipped to the box, or mapped from [−1, 1] onto it.
    fn to_env(&self, a: &mut [f32]) {
        for (i, v) in a.iter_mut().enumerate() {
            let d = i % self.act_dim;
            let (lo, hi) = (self.low[d], self.high[d]);
            *v = if self.cfg.normalize_actions {
                lo + 0.5 * (v.clamp(-1.0, 1.0) + 1.0) * (hi - lo)
            } else {
                v.clamp(lo, hi)
            };
        }
    }

    /// One PPO iteration: a rollout of `n_steps` per env, then `n_epochs` of minibatch
    /// updates. `progress` ∈ [0, 1] is the fraction of the run done once this rollout is
    /// collected (for learning-rate decay: α = α₀·(1 − progress)).
    pub fn update(
        &mut self,
        envs: &mut VecEnv,
        episodes: &mut EpisodeTracker,
        progress: f64,
    ) -> Result<PpoStats> {
        let n = envs.len();
        let (t_max, a_dim, o_dim) = (self.cfg.n_steps, self.act_dim, self.observer.dim());
        let dev = Device::Cpu;
        if self.obs.is_empty() {
            self.obs = self.observer.observe_all(envs, &mut self.rng, true)?;
        }
        let len = t_max * n;
        let mut b_obs = Vec::with_capacity(len * o_dim);
        let mut b_act = Vec::with_capacity(len * a_dim);
        let mut b_logp = Vec::with_capacity(len);
        let mut b_val = Vec::with_capacity(len);
        let mut b_rew = Vec::with_capacity(len);
        let mut b_next = vec![0.0f32; len];
        let mut b_term = Vec::with_capacity(len);
        let mut b_done = Vec::with_capacity(len);
        let mut truncated_at: Vec<(usize, Vec<f32>)> = Vec::new();
        let mut env_actions = vec![0.0f32; n * a_dim];

        // --- Rollout.
        for t in 0..t_max {
            let x = Tensor::from_slice(&self.obs, (n, o_dim), &dev)?;
            let (mean, value) = self.model.forward(&x)?;
            let mut act = mean.flatten_all()?.to_vec1::<f32>()?;
            self.add_noise(&mut act)?;
            let act_t = Tensor::from_slice(&act, (n, a_dim), &dev)?;
            let logp = gaussian_log_prob(&act_t, &mean, self.model.log_std())?.to_vec1::<f32>()?;
            env_actions.copy_from_slice(&act);
            self.to_env(&mut env_actions);
            envs.step(&env_actions)?;
            b_obs.extend_from_slice(&self.obs);
            b_act.extend_from_slice(&act);
            b_logp.extend_from_slice(&logp);
            b_val.extend(value.to_vec1::<f32>()?);
            // As SB3's VecNormalize: the new rows update the statistics first, then the final
            // observations of truncated episodes are normalised with them; the returns of all
            // envs update the reward statistics as one batch before any reward is scaled.
            let next_rows = self.observer.observe_all(envs, &mut self.rng, true)?;
            let rewards: Vec<f32> = envs.steps().map(|s| s.reward).collect();
            let scale = match &mut self.ret_rms {
                Some(rms) => {
                    for (acc, &r) in self.ret_acc.iter_mut().zip(&rewards) {
                        *acc = *acc * self.cfg.gamma as f64 + r as f64;
                    }
                    let batch: Vec<f32> = self.ret_acc.iter().map(|&a| a as f32).collect();
                    rms.update(&batch);
                    Some(1.0 / (rms.var[0] + 1e-8).sqrt())
                }
                None => None,
            };
            for (i, (step, fin)) in envs.steps().zip(envs.final_observations()).enumerate() {
                episodes.record(i, step.reward, step.done());
                let r = match scale {
                    Some(s) => ((step.reward as f64 * s) as f32)
                        .clamp(-self.cfg.clip_reward, self.cfg.clip_reward),
                    None => step.reward,
                };
                if step.done() {
                    self.ret_acc[i] = 0.0;
                }
                b_rew.push(r);
                b_term.push(step.terminated);
                b_done.push(step.done());
                if step.truncated && !step.terminated {
                    let fin = fin.expect("a finished episode has a final observation");
                    let row = self.observer.observe_one(fin, envs.env(i), &mut self.rng)?;
                    truncated_at.push((t * n + i, row));
                }
            }
            self.obs = next_rows;
        }
        // V of the state each step reached: the next step's V, V(final) on truncation.
        for k in 0..len {
            if k + n < len {
                b_next[k] = b_val[k + n];
            }
        }
        let x = Tensor::from_slice(&self.obs, (n, o_dim), &dev)?;
        let last_v = self.model.forward(&x)?.1.to_vec1::<f32>()?;
        b_next[len - n..].copy_from_slice(&last_v);
        if !truncated_at.is_empty() {
            let rows: Vec<f32> = truncated_at
                .iter()
                .flat_map(|(_, r)| r.iter().copied())
                .collect();
            let x = Tensor::from_slice(&rows, (truncated_at.len(), o_dim), &dev)?;
            let v = self.model.forward(&x)?.1.to_vec1::<f32>()?;
            for ((k, _), v) in truncated_at.iter().zip(v) {
                b_next[*k] = v;
            }
        }
        let (adv, ret) = compute_gae(
            &Transitions {
                rewards: &b_rew,
                values: &b_val,
                next_values: &b_next,
                terminated: &b_term,
                dones: &b_done,
            },
            n,
            self.cfg.gamma,
            self.cfg.gae_lambda,
        );

        // --- Update.
        if self.cfg.linear_lr_decay {
            self.opt.lr = self.cfg.learning_rate * (1.0 - progress).max(0.0);
        }
        let t_obs = Tensor::from_vec(b_obs, (len, o_dim), &dev)?;
        let t_act = Tensor::from_vec(b_act, (len, a_dim), &dev)?;
        let t_logp = Tensor::from_vec(b_logp, len, &dev)?;
        let t_adv = Tensor::from_slice(&adv, len, &dev)?;
        let t_ret = Tensor::from_slice(&ret, len, &dev)?;
        let t_val = Tensor::from_slice(&b_val, len, &dev)?;
        let mut idx: Vec<u32> = (0..len as u32).collect();
        let (mut pg_sum, mut v_sum, mut e_sum, mut kl_sum, mut cf_sum, mut count) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
        let clip = self.cfg.clip_range as f64;
        'epochs: for _ in 0..self.cfg.n_epochs {
            idx.shuffle(&mut self.rng);
            for mb in idx.chunks(self.cfg.batch_size) {
                let i = Tensor::from_slice(mb, mb.len(), &dev)?;
                let (obs, act) = (t_obs.index_select(&i, 0)?, t_act.index_select(&i, 0)?);
                let (old_logp, ret, old_v) = (
                    t_logp.index_select(&i, 0)?,
                    t_ret.index_select(&i, 0)?,
                    t_val.index_select(&i, 0)?,
                );
                let mut a = t_adv.index_select(&i, 0)?;
                if self.cfg.normalize_advantage && mb.len() > 1 {
                    let mean = a.mean_all()?;
                    let centred = a.broadcast_sub(&mean)?;
                    let std = (centred.sqr()?.sum_all()? / (mb.len() - 1) as f64)?.sqrt()?;
                    a = centred.broadcast_div(&(std + 1e-8)?)?;
                }
                let (mean, v) = self.model.forward(&obs)?;
                let logp = gaussian_log_prob(&act, &mean, self.model.log_std())?;
                let log_ratio = (&logp - &old_logp)?;
                let ratio = log_ratio.exp()?;
                let surr1 = (&ratio * &a)?;
                let surr2 = (ratio.clamp(1.0 - clip, 1.0 + clip)? * &a)?;
                let pg_loss = surr1.minimum(&surr2)?.mean_all()?.neg()?;
                let v_pred = match self.cfg.clip_range_vf {
                    Some(c) => (&old_v + (&v - &old_v)?.clamp(-c as f64, c as f64)?)?,
                    None => v,
                };
                let v_loss = (&ret - &v_pred)?.sqr()?.mean_all()?;
                let entropy = gaussian_entropy(self.model.log_std())?;
                let ent_loss = entropy.neg()?;
                let mut loss = ((&pg_loss + (&ent_loss * self.cfg.ent_coef as f64)?)?
                    + (&v_loss * self.cfg.vf_coef as f64)?)?;
                if let Some(aux) = self.model.actor().aux_loss()? {
                    loss = (loss + aux)?;
                }
                let approx_kl = ((&ratio - 1.0)? - &log_ratio)?
                    .mean_all()?
                    .to_scalar::<f32>()?;
                let clipped_frac = (&ratio - 1.0)?
                    .abs()?
                    .gt(clip)?
                    .to_dtype(DType::F32)?
                    .mean_all()?
                    .to_scalar::<f32>()?;
                if let Some(target) = self.cfg.target_kl
                    && approx_kl > 1.5 * target
                {
                    break 'epochs;
                }
                let mut grads = loss.backward()?;
                let norm = clip_grad_norm(&mut grads, self.opt.vars(), self.cfg.max_grad_norm)?;
                if !norm.is_finite() {
                    return Err(RlError::Diverged(format!(
                        "PPO gradient norm is {norm} (loss {}); try a smaller ppo.learning_rate",
                        loss.to_scalar::<f32>()?
                    )));
                }
                self.opt.step(&grads)?;
                pg_sum += pg_loss.to_scalar::<f32>()? as f64;
                v_sum += v_loss.to_scalar::<f32>()? as f64;
                e_sum += ent_loss.to_scalar::<f32>()? as f64;
                kl_sum += approx_kl as f64;
                cf_sum += clipped_frac as f64;
                count += 1;
            }
        }
        let c = count.max(1) as f64;
        Ok(PpoStats {
            policy_gradient_loss: (pg_sum / c) as f32,
            value_loss: (v_sum / c) as f32,
            entropy_loss: (e_sum / c) as f32,
            approx_kl: (kl_sum / c) as f32,
            clip_fraction: (cf_sum / c) as f32,
            explained_variance: explained_variance(&b_val, &ret),
            learning_rate: self.opt.lr,
            std: {
                let s: Vec<f32> = self.model.log_std().exp()?.to_vec1()?;
                s.iter().sum::<f32>() / s.len() as f32
            },
        })
    }
}

/// Seed 002 §4.4.1: "this loss is used to pre-train the diffeomorphism before starting to
/// learn in the environment": Adam on H_θ (`pi.msvf.ode.*`) alone, minimising L_FCL.
fn pretrain_fix_center(msvf: &Msvf, varmap: &VarMap) -> Result<()> {
    let c = msvf.config();
    if c.pretrain_steps == 0 {
        return Ok(());
    }
    let vars: Vec<_> = named_vars(varmap)
        .into_iter()
        .filter(|(n, _)| n.starts_with("pi.msvf.ode."))
        .collect();
    let mut opt = Adam::new(vars, c.pretrain_lr, 1e-8)?;
    for _ in 0..c.pretrain_steps {
        let grads = msvf.fix_center_loss()?.backward()?;
        opt.step(&grads)?;
    }
    Ok(())
}

/// 1 − Var(R − V)/Var(R) (NaN-free: 0 when Var(R) = 0).
fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let var_r = var(&mut returns.iter().map(|&r| r as f64));
    if var_r == 0.0 {
        return 0.0;
    }
    let var_d = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    (1.0 - var_d / var_r) as f32
}

impl Learner for Ppo {
    fn algorithm(&self) -> &'static str {
        "ppo"
    }

    fn act(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        Ppo::act(self, rows, deterministic)
    }

    fn observer(&self) -> &Observer {
        &self.observer
    }

    fn observer_mut(&mut self) -> &mut Observer {
        &mut self.observer
    }

    fn save(&self) -> Result<Parts> {
        let model = var_tensors(&self.varmap, "");
        let mut train = self.opt.state("opt")?;
        if !self.obs.is_empty() {
            let n = self.obs.len() / self.observer.dim();
            train.push((
                "rollout.obs".into(),
                Tensor::from_slice(&self.obs, (n, self.observer.dim()), &Device::Cpu)?,
            ));
        }
        let json = serde_json::json!({
            "rng": RngState::of(&self.rng),
            "ret_rms": self.ret_rms,
            "ret_acc": self.ret_acc,
        });
        Ok(Parts { model, train, json })
    }

    fn load(
        &mut self,
        model: &TensorMap,
        train: Option<(&TensorMap, &serde_json::Value)>,
    ) -> Result<()> {
        let bad = |m: String| RlError::checkpoint("", m);
        load_vars(&named_vars(&self.varmap), "", model).map_err(bad)?;
        let Some((tensors, json)) = train else {
            return Ok(());
        };
        self.opt
            .load_state("opt", &|k| tensors.get(k).cloned())
            .map_err(bad)?;
        self.obs = match tensors.get("rollout.obs") {
            Some(t) => t.flatten_all()?.to_vec1()?,
            None => Vec::new(),
        };
        if !self.obs.is_empty() && self.obs.len() != self.ret_acc.len() * self.observer.dim() {
            return Err(bad(format!(
                "rollout.obs has {} values, expected {} envs × {}",
                self.obs.len(),
                self.ret_acc.len(),
                self.observer.dim()
            )));
        }
        self.rng = rng_from(json).map_err(bad)?;
        self.ret_rms = serde_json::from_value(json["ret_rms"].clone())
            .map_err(|e| bad(format!("ret_rms: {e}")))?;
        if self.ret_rms.is_none() == self.cfg.normalize_reward {
            return Err(bad("ret_rms does not match ppo.normalize_reward".into()));
        }
        let ret_acc: Vec<f64> = serde_json::from_value(json["ret_acc"].clone())
            .map_err(|e| bad(format!("ret_acc: {e}")))?;
        if ret_acc.len() != self.ret_acc.len() {
            return Err(bad(format!(
                "ret_acc: {} envs, the run has {}",
                ret_acc.len(),
                self.ret_acc.len()
            )));
        }
        self.ret_acc = ret_acc;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::StateConfig;
    use actuate_tasks::Scenario;

    fn ppo(normalize_actions: bool) -> Ppo {
        let spec = Scenario::default_for("pendulum")
            .unwrap()
            .build(0)
            .unwrap()
            .spec()
            .clone();
        let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let cfg = PpoConfig {
            normalize_actions,
            ..PpoConfig::default()
        };
        Ppo::new(cfg, &spec, enc, 1, 0).unwrap()
    }

    #[test]
    fn env_actions_are_clipped_or_mapped_onto_the_box() {
        // Pendulum's torque box is [−2, 2].
        let mut a = [-3.0, 0.5, 1.0, 2.5];
        ppo(false).to_env(&mut a);
        assert_eq!(a, [-2.0, 0.5, 1.0, 2.0]);
        let mut a = [-3.0, 0.5, 0.0, 2.5];
        ppo(true).to_env(&mut a);
        assert_eq!(a, [-2.0, 1.0, 0.0, 2.0]);
    }
}
