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
use crate::learner::{Learner, Parts, RngState, TensorMap, load_vars, rng_from, var_tensors};
use crate::msvf::pretrain_fix_center;
use crate::normalize::RunningMeanStd;
use crate::optim::{Adam, grad_sq_norms, scale_to_norm};
use crate::rollout::{EpisodeTracker, Observer};
use crate::state::StateEncoder;

mod cloning;
mod config;
mod noise;
mod objective;
pub use config::{LogStdInit, PpoConfig};
use noise::Exploration;
use objective::{adapt_lr, clipped_surrogate, explained_variance};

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
        reinit(&varmap, "", &mut rng, |name| {
            let field = name.strip_prefix("pi.msvf.");
            if let Some(init) = msvf
                .zip(field)
                .and_then(|(m, local)| m.initial_values(local))
            {
                return Some(init);
            }
            Some(if name == "log_std" || name == "log_std_net.out.bias" {
                Init::Values(log_std_init.clone())
            } else if name == "log_std_net.out.weight" {
                // log σ_φ(s) starts at log_std_init everywhere, free to move per state.
                Init::Orthogonal { gain: 0.01 }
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

impl Learner for Ppo {
    fn algorithm(&self) -> &'static str {
        "ppo"
    }

    fn msvf(&self) -> Option<&crate::msvf::Msvf> {
        self.model.actor().msvf()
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
        let eps = self.noise.state();
        if !eps.is_empty() {
            let n = eps.len() / self.act_dim;
            train.push((
                "rollout.noise".into(),
                Tensor::from_slice(eps, (n, self.act_dim), &Device::Cpu)?,
            ));
        }
        let json = serde_json::json!({
            "rng": RngState::of(&self.rng),
            "ret_rms": self.ret_rms,
            "ret_acc": self.ret_acc,
            "lr": self.opt.lr,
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
        // The rollout's per-env state: absent before the first rollout, else one row per env.
        let envs = self.ret_acc.len();
        let per_env = |key: &str, width: usize| -> Result<Vec<f32>> {
            let v: Vec<f32> = match tensors.get(key) {
                Some(t) => t.flatten_all()?.to_vec1()?,
                None => Vec::new(),
            };
            if !v.is_empty() && v.len() != envs * width {
                return Err(bad(format!(
                    "{key} has {} values, expected {envs} envs × {width}",
                    v.len()
                )));
            }
            Ok(v)
        };
        self.obs = per_env("rollout.obs", self.observer.dim())?;
        self.noise
            .set_state(per_env("rollout.noise", self.act_dim)?);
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
        // α as the run left it (the adaptive schedule's; checkpoints before it have none).
        if let Some(lr) = json.get("lr").and_then(|v| v.as_f64()) {
            self.opt.lr = lr;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::StateConfig;

    fn pendulum_ppo(cfg: PpoConfig, num_envs: usize) -> (Ppo, Scenario) {
        let scenario = Scenario::default_for("pendulum").unwrap();
        let spec = scenario.build(0).unwrap().spec().clone();
        let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        (
            Ppo::new(cfg, (&scenario, &spec), enc, num_envs, 0).unwrap(),
            scenario,
        )
    }

    /// Two reset copies of `scenario` in one thread, and their episode tracker.
    fn two_envs(scenario: &Scenario) -> (actuate_tasks::VecEnv, EpisodeTracker) {
        let built = (0..2).map(|_| scenario.build(0).unwrap()).collect();
        let mut envs = actuate_tasks::VecEnv::new(built, 1).unwrap();
        envs.reset(0);
        (envs, EpisodeTracker::new(2))
    }

    fn ppo(normalize_actions: bool) -> Ppo {
        let cfg = PpoConfig {
            normalize_actions,
            ..PpoConfig::default()
        };
        pendulum_ppo(cfg, 1).0
    }

    fn log_std_rows(ppo: &Ppo, rows: &[[f32; 3]]) -> Vec<f32> {
        let x = Tensor::from_slice(rows.as_flattened(), (rows.len(), 3), &Device::Cpu).unwrap();
        let out = ppo.model().forward(&x).unwrap();
        assert_eq!(out.log_std.dims(), [rows.len(), 1], "one log σ per state");
        out.log_std.flatten_all().unwrap().to_vec1().unwrap()
    }

    #[test]
    fn a_state_dependent_std_starts_at_its_init_and_learns_per_state() {
        let cfg = PpoConfig {
            state_dependent_std: true,
            log_std_init: LogStdInit::All(-1.5),
            n_steps: 64,
            batch_size: 32,
            n_epochs: 4,
            learning_rate: 3e-3,
            ..PpoConfig::default()
        };
        let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
        assert!(ppo.model().state_dependent_std());
        let names: Vec<String> = ppo.varmap.data().lock().unwrap().keys().cloned().collect();
        assert!(
            !names.iter().any(|n| n == "log_std"),
            "no shared vector: {names:?}"
        );
        assert!(names.iter().any(|n| n == "log_std_net.out.bias"));
        // Pendulum observations [cos θ, sin θ, θ̇]: hanging still, upright and spinning.
        let states = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 8.0]];
        for v in log_std_rows(&ppo, &states) {
            assert!(
                (v + 1.5).abs() < 0.05,
                "log σ starts at log_std_init, got {v}"
            );
        }
        let (mut envs, mut episodes) = two_envs(&scenario);
        let before = log_std_rows(&ppo, &states);
        for i in 0..3 {
            let stats = ppo
                .update(&mut envs, &mut episodes, i as f64 / 3.0)
                .unwrap();
            assert!(stats.std.is_finite() && stats.std > 0.0);
            // Both networks get a gradient, reported apart.
            assert!(stats.grad_norm_policy.is_finite() && stats.grad_norm_policy > 0.0);
            assert!(stats.grad_norm_value.is_finite() && stats.grad_norm_value > 0.0);
        }
        let after = log_std_rows(&ppo, &states);
        let moved: Vec<f32> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
        let spread = moved.iter().cloned().fold(f32::MIN, f32::max)
            - moved.iter().cloned().fold(f32::MAX, f32::min);
        assert!(
            spread > 1e-4,
            "the updates move log σ differently per state: {moved:?}"
        );
        // Sampled actions follow the state's σ: tiny σ in one state keeps samples at μ.
        let mean = ppo.act(&states[0], true).unwrap()[0];
        let sample = ppo.act(&states[0], false).unwrap()[0];
        assert!(
            (sample - mean).abs() < 10.0 * after[0].exp(),
            "{sample} vs {mean}"
        );
    }

    /// Each variable of `ppo` by name, as host values.
    fn weights(ppo: &Ppo) -> Vec<(String, Vec<f32>)> {
        let vars = ppo.varmap.data().lock().unwrap();
        let mut out: Vec<(String, Vec<f32>)> = vars
            .iter()
            .map(|(n, v)| (n.clone(), v.flatten_all().unwrap().to_vec1().unwrap()))
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    #[test]
    fn the_value_network_steps_at_its_own_rate_and_leaves_the_policy_alone() {
        // No gradient clipping, so the two networks' steps do not share a scale: the policy's
        // loss does not depend on the critic within an update (the advantages are fixed), so
        // its steps must be the same whatever the critic's rate.
        let run = |vf_learning_rate: Option<f64>| {
            let cfg = PpoConfig {
                n_steps: 64,
                batch_size: 32,
                n_epochs: 2,
                learning_rate: 1e-4,
                vf_learning_rate,
                max_grad_norm: 1e30,
                ..PpoConfig::default()
            };
            let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
            let before = weights(&ppo);
            let (mut envs, mut episodes) = two_envs(&scenario);
            ppo.update(&mut envs, &mut episodes, 0.0).unwrap();
            let moved = |value: bool| -> f32 {
                let pairs = weights(&ppo).into_iter().zip(&before);
                let it = pairs.filter(|((n, _), _)| n.starts_with("vf.") == value);
                it.flat_map(|((_, a), (_, b))| a.into_iter().zip(b).map(|(a, b)| (a - b).abs()))
                    .fold(0.0, f32::max)
            };
            (weights(&ppo), moved(false), moved(true))
        };
        let (same, pi_same, vf_same) = run(None);
        let (fast, pi_fast, vf_fast) = run(Some(3e-3));
        // Adam moves each weight by at most ~α a step: 8 steps here.
        assert!(vf_same <= 8.0 * 1e-4 * 1.01, "{vf_same}");
        assert!(
            vf_fast > 8.0 * 1e-4 * 1.5,
            "the critic steps at 3e-3: {vf_fast}"
        );
        assert!(
            pi_fast > 0.0 && (pi_fast - pi_same).abs() < 1e-9,
            "{pi_fast} {pi_same}"
        );
        for ((name, a), (_, b)) in same.iter().zip(&fast) {
            if !name.starts_with("vf.") {
                assert_eq!(
                    a, b,
                    "{name}: the policy's steps do not depend on the critic's rate"
                );
            }
        }
        assert!(vf_same > 0.0);
    }

    #[test]
    fn log_std_min_is_a_floor_under_sigma() {
        let states = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 8.0]];
        let with = |init: f32, floor: LogStdInit| PpoConfig {
            state_dependent_std: true,
            log_std_init: LogStdInit::All(init),
            log_std_min: Some(floor),
            ..PpoConfig::default()
        };
        let (below, _) = pendulum_ppo(with(-5.0, LogStdInit::All(-3.0)), 2);
        assert_eq!(log_std_rows(&below, &states), [-3.0; 3]);
        let (above, _) = pendulum_ppo(with(-1.0, LogStdInit::All(-3.0)), 2);
        for v in log_std_rows(&above, &states) {
            assert!(
                (v + 1.0).abs() < 0.05,
                "above the floor log σ is its own: {v}"
            );
        }
        let scenario = Scenario::default_for("pendulum").unwrap();
        let spec = scenario.build(0).unwrap().spec().clone();
        let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let cfg = with(-1.0, LogStdInit::PerDimension(vec![-3.0, -3.0]));
        let err = Ppo::new(cfg, (&scenario, &spec), enc, 2, 0).err().unwrap();
        assert_eq!(
            err.field(),
            "ppo.log_std_min",
            "Pendulum has one action dimension"
        );
    }

    #[test]
    fn the_adaptive_learning_rate_drives_alpha_to_its_bounds_in_a_run() {
        // In a run: a κ no update can meet drives α to its floor, one every update is far
        // below drives it to its ceiling; off, α stays.
        let run = |kappa: Option<f32>| {
            let cfg = PpoConfig {
                adaptive_lr_kl: kappa,
                adaptive_lr_min: 1e-5,
                adaptive_lr_max: 1e-3,
                n_steps: 64,
                batch_size: 32,
                n_epochs: 4,
                ..PpoConfig::default()
            };
            let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
            let (mut envs, mut episodes) = two_envs(&scenario);
            (0..2)
                .map(|i| {
                    ppo.update(&mut envs, &mut episodes, i as f64 / 2.0)
                        .unwrap()
                        .learning_rate
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(None), [3e-4, 3e-4]);
        assert_eq!(
            run(Some(1e-9)),
            [1e-5, 1e-5],
            "16 minibatches of ÷1.5 reach the floor"
        );
        assert_eq!(run(Some(10.0)), [1e-3, 1e-3]);
    }

    /// |μ(M_s·s) − M_a·μ(s)| averaged over a grid of Pendulum states.
    fn asymmetry(ppo: &Ppo) -> f32 {
        let mut rows = Vec::new();
        for i in 0..16 {
            let th = i as f32 * std::f32::consts::PI / 8.0;
            for w in [-4.0f32, -1.0, 0.5, 3.0] {
                rows.extend([th.cos(), th.sin(), w]);
            }
        }
        let mut mirrored = rows.clone();
        Mirror::apply(&[1.0, -1.0, -1.0], &mut mirrored);
        let mean = |r: &[f32]| {
            let x = Tensor::from_slice(r, (r.len() / 3, 3), &Device::Cpu).unwrap();
            ppo.model()
                .forward(&x)
                .unwrap()
                .mean
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let (a, b) = (mean(&rows), mean(&mirrored));
        a.iter().zip(&b).map(|(x, y)| (x + y).abs()).sum::<f32>() / a.len() as f32
    }

    #[test]
    fn mirror_images_carry_the_old_policy_at_the_reflected_state() {
        let cfg = PpoConfig {
            mirror_augment: true,
            ..PpoConfig::default()
        };
        let (ppo, _) = pendulum_ppo(cfg, 1);
        let m = ppo.mirror.clone().expect("Pendulum declares θ ↦ −θ");
        let mut obs = vec![0.6, 0.8, 2.0, -1.0, 0.0, -5.0];
        let mut act = vec![0.7, -1.5];
        let (mut logp, mut val) = (vec![0.0, 0.0], vec![0.0, 0.0]);
        ppo.add_mirror_images(&m, [&mut obs, &mut act, &mut logp, &mut val])
            .unwrap();
        assert_eq!(obs[6..], [0.6, -0.8, -2.0, -1.0, -0.0, 5.0]);
        assert_eq!(act[2..], [-0.7, 1.5]);
        let x = Tensor::from_slice(&obs[6..], (2, 3), &Device::Cpu).unwrap();
        let out = ppo.model().forward(&x).unwrap();
        let a = Tensor::from_slice(&act[2..], (2, 1), &Device::Cpu).unwrap();
        let want: Vec<f32> = gaussian_log_prob(&a, &out.mean, &out.log_std)
            .unwrap()
            .to_vec1()
            .unwrap();
        assert_eq!(logp[2..], want[..]);
        assert_eq!(val[2..], out.value.to_vec1::<f32>().unwrap()[..]);
    }

    #[test]
    fn mirror_augmentation_makes_the_policy_symmetric() {
        let run = |mirror_augment: bool| {
            let cfg = PpoConfig {
                mirror_augment,
                n_steps: 256,
                n_epochs: 4,
                learning_rate: 3e-3,
                ..PpoConfig::default()
            };
            let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
            let (mut envs, mut episodes) = two_envs(&scenario);
            let before = asymmetry(&ppo);
            for i in 0..4 {
                ppo.update(&mut envs, &mut episodes, i as f64 / 4.0)
                    .unwrap();
            }
            (before, asymmetry(&ppo))
        };
        let (plain, mirrored) = (run(false), run(true));
        println!("asymmetry before → after: plain {plain:?}, mirrored {mirrored:?}");
        assert_eq!(plain.0, mirrored.0, "the same initial policy");
        assert!(
            mirrored.1 < 0.5 * plain.1,
            "plain {plain:?}, mirrored {mirrored:?}"
        );
    }

    #[test]
    fn mirror_augmentation_needs_a_mirrored_task() {
        let scenario = Scenario::Insertion(actuate_tasks::insertion::InsertionConfig::new(
            actuate_tasks::insertion::InsertionKind::Lshape2d,
            actuate_tasks::insertion::Region::T,
        ));
        let spec = scenario.build(0).unwrap().spec().clone();
        let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let cfg = PpoConfig {
            mirror_augment: true,
            ..PpoConfig::default()
        };
        let err = Ppo::new(cfg.clone(), (&scenario, &spec), enc.clone(), 1, 0)
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("ppo.mirror_augment") && err.contains("lshape2d"),
            "{err}"
        );
        let cfg = PpoConfig {
            normalize_obs: true,
            ..cfg
        };
        let err = cfg.validate(1).unwrap_err().to_string();
        assert!(
            err.contains("ppo.mirror_augment") && err.contains("normalize_obs"),
            "{err}"
        );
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
