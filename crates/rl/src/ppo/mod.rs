//! Proximal policy optimisation (Schulman et al. 2017) over a [`VecEnv`]: the configuration,
//! the rollout and the update, top to bottom (the networks are in [`crate::actor_critic`]).
//! Semantics and defaults are Stable-Baselines3's `PPO` (so results can be compared one to
//! one):
//!
//! - policy π(a|s) = N(μ_θ(s), diag σ²) with a state-independent log σ; the env gets the
//!   sample clipped to the action box, the buffer keeps the unclipped sample; the rollout's
//!   noise is i.i.d. unless `noise_correlation` makes it persist over steps (ours);
//! - advantages by GAE ([`compute_gae`]), bootstrapping from V(s_final) on truncation, not on
//!   termination; normalised per minibatch;
//! - loss L = −E[min(ρ·Â, clip(ρ, 1 − ε, 1 + ε)·Â)] + c_v·E[(R − V)²] − c_e·H[π],
//!   ρ = π_θ(a|s)/π_old(a|s), with optional value clipping V_old + clip(V − V_old, ±ε_v);
//! - Adam (ε = 1e-5 as SB3), global gradient-norm clipping, optional linear learning-rate
//!   decay, orthogonal initialisation (gains √2, policy head 0.01, value head 1);
//! - optional observation and reward normalisation with running statistics (SB3's
//!   `VecNormalize`), saved with the model;
//! - optional mirror augmentation (ours, not SB3's): for a task with a mirror symmetry
//!   ([`actuate_tasks::Mirror`]) every minibatch also holds the reflections of its samples,
//!   (M_s·s, M_a·a) with the same advantage and return and π_old(M_a·a | M_s·s) as the old
//!   probability — the symmetric data augmentation of Mittal et al. (2024, "Symmetry
//!   considerations for learning task symmetric robot policies").

use actuate_tasks::{EnvSpec, Mirror, Scenario, VecEnv};
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use crate::actor_critic::{ActorCritic, PolicyOutput};
use crate::distributions::{gaussian_entropy, gaussian_log_prob};
use crate::error::{Result, RlError};
use crate::gae::{Transitions, compute_gae};
use crate::init::{Init, named_vars, reinit};
use crate::msvf::pretrain_fix_center;
use crate::normalize::RunningMeanStd;
use crate::optim::{Adam, grad_sq_norms, scale_to_norm};
use crate::rollout::{EpisodeTracker, Observer};
use crate::state::StateEncoder;

mod cloning;
mod config;
mod learner;
mod noise;
mod objective;
pub use config::{LogStdInit, PpoConfig};
use noise::Exploration;
use objective::{adapt_lr, clipped_surrogate, explained_variance};

/// What a PPO network variable is, read off its name (the networks name their layers `l0`,
/// `l1`, …, `out` under `pi`, `vf`, `log_std_net`, the set encoder's `features.phi` and the
/// MSVF's `pi.msvf.ode` / `pi.msvf.scale`), which decides how it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum VarRole {
    /// The state-independent log σ, or the bias of log σ_φ(s)'s head: `log_std_init`.
    LogStd,
    /// The weights of log σ_φ(s)'s head: orthogonal × 0.01, so it starts near `log_std_init`
    /// everywhere.
    LogStdHead,
    /// A bias: 0 (orthogonal initialisation) or U(±1/√fan_in).
    Bias,
    /// The policy mean's head: orthogonal × `policy_head_gain` (SB3: 0.01).
    PolicyHead,
    /// The MSVF's heads (F_θ's and S_ψ's outputs): orthogonal × 0.01, so F_θ ≈ identity.
    MsvfHead,
    /// The value head: orthogonal × 1.
    ValueHead,
    /// A hidden layer's weights: orthogonal × √2.
    Hidden,
}

impl VarRole {
    /// The role of variable `name`; `None` for a name no rule covers.
    fn of(name: &str) -> Option<Self> {
        let hidden = |n: &str| {
            [
                "pi.",
                "vf.",
                "log_std_net.",
                "features.phi.",
                "pi.msvf.ode.",
                "pi.msvf.scale.",
            ]
            .iter()
            .filter_map(|net| n.strip_prefix(net))
            .any(|rest| {
                rest.strip_prefix('l')
                    .and_then(|r| r.strip_suffix(".weight"))
                    .is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
            })
        };
        Some(match name {
            "log_std" | "log_std_net.out.bias" => Self::LogStd,
            "log_std_net.out.weight" => Self::LogStdHead,
            n if n.ends_with(".bias") => Self::Bias,
            "pi.out.weight" => Self::PolicyHead,
            "pi.msvf.ode.out.weight" | "pi.msvf.scale.out.weight" => Self::MsvfHead,
            "vf.out.weight" => Self::ValueHead,
            // The set encoder's output feeds the policy and value MLPs: a hidden layer to them.
            "features.phi.out.weight" => Self::Hidden,
            n if hidden(n) => Self::Hidden,
            _ => return None,
        })
    }

    /// How a variable of this role starts (`ortho`: SB3's orthogonal initialisation, else
    /// PyTorch's default U(±1/√fan_in) for everything but log σ and its head).
    fn init(self, ortho: bool, head_gain: f32, sqrt2: f32, log_std_init: &[f32]) -> Init {
        match self {
            Self::LogStd => Init::Values(log_std_init.to_vec()),
            Self::LogStdHead => Init::Orthogonal { gain: 0.01 },
            Self::Bias if ortho => Init::Const(0.0),
            _ if !ortho => Init::FanInUniform,
            Self::PolicyHead => Init::Orthogonal { gain: head_gain },
            Self::MsvfHead => Init::Orthogonal { gain: 0.01 },
            Self::ValueHead => Init::Orthogonal { gain: 1.0 },
            Self::Hidden | Self::Bias => Init::Orthogonal { gain: sqrt2 },
        }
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
    /// σ averaged over action dimensions (and, state-dependent, over the minibatches).
    pub std: f32,
    /// Mean gradient norm of the policy (every variable but the value network's) before
    /// clipping. Far above `grad_norm_value` (insertion with σ of 0.3 mm: ~400 against ~1.5),
    /// the joint clip leaves the critic a tiny step.
    pub grad_norm_policy: f32,
    /// Mean gradient norm of the value network (`vf.*`) before clipping.
    pub grad_norm_value: f32,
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
    /// The task's mirror with `mirror_augment` on.
    mirror: Option<Mirror>,
    /// The rollout's exploration noise (its ε persists over steps with `noise_correlation`).
    noise: Exploration,
}

impl Ppo {
    /// A fresh learner for envs of `scenario` with `spec`, initialised from `seed`.
    pub fn new(
        cfg: PpoConfig,
        (scenario, spec): (&Scenario, &EnvSpec),
        encoder: StateEncoder,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self> {
        cfg.validate(num_envs)?;
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let act_dim = spec.action.dim();
        let model = ActorCritic::new(&cfg, &encoder, (scenario, spec), vb)?;
        let msvf = model.actor().msvf();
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
        // Every variable has its rule, decided here before any is drawn: a network part
        // added without one is refused, not started as a hidden layer by default.
        let own = |name: &str| {
            msvf.zip(name.strip_prefix("pi.msvf."))
                .and_then(|(m, local)| m.initial_values(local))
        };
        if let Some((name, _)) = named_vars(&varmap)
            .into_iter()
            .find(|(name, _)| own(name).is_none() && VarRole::of(name).is_none())
        {
            return Err(RlError::config(
                "ppo",
                format!("no initialisation rule for the network variable {name} (a bug)"),
            ));
        }
        reinit(&varmap, "", &mut rng, |name| {
            if let Some(init) = own(name) {
                return Some(init);
            }
            VarRole::of(name).map(|role| role.init(ortho, head_gain, sqrt2, &log_std_init))
        })?;
        if let Some(msvf) = model.actor().msvf() {
            pretrain_fix_center(msvf, &varmap, "pi.msvf.ode.")?;
        }
        let vf_lr = cfg.vf_learning_rate.unwrap_or(cfg.learning_rate);
        let opt = Adam::new(named_vars(&varmap), cfg.learning_rate, cfg.adam_eps)?
            .scale_lr(|n| n.starts_with("vf."), vf_lr / cfg.learning_rate);
        let observer = Observer::new(encoder, cfg.normalize_obs.then_some(cfg.clip_obs));
        let mirror = cfg.mirror(spec, observer.dim())?;
        Ok(Self {
            mirror,
            noise: Exploration::new(cfg.noise_correlation),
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
        let out = self.model.forward(&x)?;
        let mut a = out.mean.flatten_all()?.to_vec1::<f32>()?;
        if !deterministic {
            self.add_noise(&mut a, &out.log_std, false)?;
        }
        self.to_env(&mut a);
        Ok(a)
    }

    /// μ → μ + σ·ε, ε ~ N(0, I) from the learner's RNG; `log_std` `[act_dim]` or one row
    /// per row of `a`. The rollout's noise may persist over steps instead (`noise`).
    fn add_noise(&mut self, a: &mut [f32], log_std: &Tensor, rollout: bool) -> Result<()> {
        let std: Vec<f32> = log_std.exp()?.flatten_all()?.to_vec1()?;
        if rollout {
            self.noise.add(a, &std, &mut self.rng);
        } else {
            Exploration::add_iid(a, &std, &mut self.rng);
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
            let PolicyOutput {
                mean,
                log_std,
                value,
            } = self.model.forward(&x)?;
            let mut act = mean.flatten_all()?.to_vec1::<f32>()?;
            self.add_noise(&mut act, &log_std, true)?;
            let act_t = Tensor::from_slice(&act, (n, a_dim), &dev)?;
            let logp = gaussian_log_prob(&act_t, &mean, &log_std)?.to_vec1::<f32>()?;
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
                    self.noise.restart(i, a_dim, &mut self.rng);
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
        let last_v = self.model.forward(&x)?.value.to_vec1::<f32>()?;
        b_next[len - n..].copy_from_slice(&last_v);
        if !truncated_at.is_empty() {
            let rows: Vec<f32> = truncated_at
                .iter()
                .flat_map(|(_, r)| r.iter().copied())
                .collect();
            let x = Tensor::from_slice(&rows, (truncated_at.len(), o_dim), &dev)?;
            let v = self.model.forward(&x)?.value.to_vec1::<f32>()?;
            for ((k, _), v) in truncated_at.iter().zip(v) {
                b_next[*k] = v;
            }
        }
        let (mut adv, mut ret) = compute_gae(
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
        let explained = explained_variance(&b_val, &ret);
        if let Some(m) = &self.mirror {
            self.add_mirror_images(m, [&mut b_obs, &mut b_act, &mut b_logp, &mut b_val])?;
            adv.extend_from_within(..);
            ret.extend_from_within(..);
        }
        let rows = b_logp.len();
        let t_obs = Tensor::from_vec(b_obs, (rows, o_dim), &dev)?;
        let t_act = Tensor::from_vec(b_act, (rows, a_dim), &dev)?;
        let t_logp = Tensor::from_vec(b_logp, rows, &dev)?;
        let t_adv = Tensor::from_slice(&adv, rows, &dev)?;
        let t_ret = Tensor::from_slice(&ret, rows, &dev)?;
        let t_val = Tensor::from_slice(&b_val, rows, &dev)?;
        let mut idx: Vec<u32> = (0..len as u32).collect();
        let mut mb_idx: Vec<u32> = Vec::with_capacity(2 * self.cfg.batch_size);
        let (mut pg_sum, mut v_sum, mut e_sum, mut kl_sum, mut cf_sum, mut std_sum, mut count) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
        let (mut gp_sum, mut gv_sum) = (0.0, 0.0);
        let is_value: Vec<bool> = self.opt.names().map(|n| n.starts_with("vf.")).collect();
        let clip = self.cfg.clip_range as f64;
        'epochs: for _ in 0..self.cfg.n_epochs {
            idx.shuffle(&mut self.rng);
            for mb in idx.chunks(self.cfg.batch_size) {
                // With the mirror, row k + len is the image of row k.
                mb_idx.clear();
                mb_idx.extend_from_slice(mb);
                if self.mirror.is_some() {
                    mb_idx.extend(mb.iter().map(|k| k + len as u32));
                }
                let mb = &mb_idx[..];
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
                let PolicyOutput {
                    mean,
                    log_std,
                    value: v,
                } = self.model.forward(&obs)?;
                let logp = gaussian_log_prob(&act, &mean, &log_std)?;
                let log_ratio = (&logp - &old_logp)?;
                let ratio = log_ratio.exp()?;
                let pg_loss = clipped_surrogate(&ratio, &a, clip, self.cfg.dual_clip)?
                    .mean_all()?
                    .neg()?;
                let v_pred = match self.cfg.clip_range_vf {
                    Some(c) => (&old_v + (&v - &old_v)?.clamp(-c as f64, c as f64)?)?,
                    None => v,
                };
                let v_loss = (&ret - &v_pred)?.sqr()?.mean_all()?;
                let entropy = gaussian_entropy(&log_std)?.mean_all()?;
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
                // One pass over the gradients: the global norm for clipping (summed in the
                // variables' order, as always) and the two networks' parts for the stats.
                let sq = grad_sq_norms(&grads, self.opt.vars())?;
                let norm = sq.iter().sum::<f64>().sqrt();
                let part = |value: bool| {
                    let it = sq.iter().zip(&is_value).filter(|&(_, &v)| v == value);
                    it.map(|(s, _)| s).sum::<f64>().sqrt()
                };
                let (gp, gv) = (part(false), part(true));
                scale_to_norm(&mut grads, self.opt.vars(), norm, self.cfg.max_grad_norm)?;
                if !norm.is_finite() {
                    return Err(RlError::Diverged(format!(
                        "PPO gradient norm is {norm} (loss {}); try a smaller ppo.learning_rate",
                        loss.to_scalar::<f32>()?
                    )));
                }
                self.opt.step(&grads)?;
                if let Some(kappa) = self.cfg.adaptive_lr_kl {
                    // The next minibatch steps at the adapted α.
                    self.opt.lr = adapt_lr(self.opt.lr, approx_kl, kappa, &self.cfg);
                }
                pg_sum += pg_loss.to_scalar::<f32>()? as f64;
                v_sum += v_loss.to_scalar::<f32>()? as f64;
                e_sum += ent_loss.to_scalar::<f32>()? as f64;
                kl_sum += approx_kl as f64;
                cf_sum += clipped_frac as f64;
                std_sum += log_std.exp()?.mean_all()?.to_scalar::<f32>()? as f64;
                gp_sum += gp;
                gv_sum += gv;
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
            explained_variance: explained,
            learning_rate: self.opt.lr,
            std: (std_sum / c) as f32,
            grad_norm_policy: (gp_sum / c) as f32,
            grad_norm_value: (gv_sum / c) as f32,
        })
    }

    /// Appends the rollout's mirror images to its buffers (observations, unclipped actions,
    /// old log-probabilities, old values): row k + len reflects row k, and its old
    /// log-probability and value are the pre-update policy's at the reflected state.
    fn add_mirror_images(
        &self,
        m: &Mirror,
        [obs, act, logp, val]: [&mut Vec<f32>; 4],
    ) -> Result<()> {
        let (len, dev) = (logp.len(), Device::Cpu);
        let mut m_obs = obs.clone();
        Mirror::apply(&m.observation_sign, &mut m_obs);
        let mut m_act = act.clone();
        Mirror::apply(&m.action_sign, &mut m_act);
        let x = Tensor::from_slice(&m_obs, (len, self.observer.dim()), &dev)?;
        let out = self.model.forward(&x)?;
        let a = Tensor::from_slice(&m_act, (len, self.act_dim), &dev)?;
        logp.extend(gaussian_log_prob(&a, &out.mean, &out.log_std)?.to_vec1::<f32>()?);
        val.extend(out.value.to_vec1::<f32>()?);
        obs.extend(m_obs);
        act.extend(m_act);
        Ok(())
    }
}

#[cfg(test)]
mod tests;
