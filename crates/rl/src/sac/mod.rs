//! Soft actor-critic (Haarnoja et al. 2018, with automatic entropy tuning) over a [`VecEnv`],
//! the algorithm in this file, top to bottom; its configuration in `config.rs`, actor and
//! critics in `nets.rs`, acting and the checkpointed state in `learner.rs`. Semantics and defaults are
//! Stable-Baselines3's `SAC`:
//!
//! - actor: a = tanh(u), u ~ N(μ_φ(s), σ_φ(s)²), log σ clamped to [−20, 2]; the env gets a
//!   scaled from [−1, 1] to the action box, the replay buffer keeps a;
//! - twin critics Q_θ1, Q_θ2 with target copies updated by Polyak averaging,
//!   θ̄ ← τ·θ + (1 − τ)·θ̄ (τ = 0.005);
//! - critic loss ½·Σ_i E[(Q_θi(s, a) − y)²], y = r + γ·(1 − terminated)·(min_i Q_θ̄i(s', a')
//!   − α·log π(a'|s')), a' ~ π(·|s') (a truncated episode still bootstraps);
//! - actor loss E[α·log π(ã|s) − min_i Q_θi(s, ã)], ã ~ π(·|s) reparameterised;
//! - temperature: log α trained on −E[log α·(log π(ã|s) + H̄)] with target entropy
//!   H̄ = −dim(A), α₀ = 1;
//! - uniform random actions for the first `learning_starts` steps, then one gradient step
//!   per env step (`train_freq` 1, `gradient_steps` 1).

use actuate_tasks::{EnvSpec, Observation, Scenario, VecEnv};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use crate::error::{Result, RlError};
use crate::init::{Init, named_vars, reinit};
use crate::msvf::pretrain_fix_center;
use crate::optim::Adam;
use crate::replay::ReplayBuffer;
use crate::rollout::{EpisodeTracker, Observer};
use crate::state::StateEncoder;
use crate::structure::{BasePolicy, StructureConfig};

mod config;
mod learner;
mod nets;

pub use config::SacConfig;
pub use nets::{Actor, Critic};

/// Statistics of the last gradient phase, SB3's names.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SacStats {
    /// Critic loss.
    pub critic_loss: f32,
    /// Actor loss.
    pub actor_loss: f32,
    /// Temperature α.
    pub ent_coef: f32,
    /// Temperature loss.
    pub ent_coef_loss: f32,
    /// Gradient steps so far.
    pub n_updates: u64,
    /// The critics' step size at that gradient step (SB3 logs `train/learning_rate`).
    pub learning_rate: f64,
    /// The actor's.
    pub actor_learning_rate: f64,
}

/// A SAC learner with its replay buffer.
pub struct Sac {
    cfg: SacConfig,
    varmap: VarMap,
    target_varmap: VarMap,
    actor: Actor,
    /// The averaged actor (`actor_ema_tau`) and its variables.
    averaged: Option<(VarMap, Actor)>,
    /// The trained actor acts deterministically even though there is an average
    /// ([`Learner::act_with_trained_actor`]).
    trained_acts: bool,
    critic: Critic,
    critic_frozen: Critic,
    target: Critic,
    log_alpha: Var,
    actor_opt: Adam,
    critic_opt: Adam,
    alpha_opt: Option<Adam>,
    target_entropy: f64,
    observer: Observer,
    buffer: ReplayBuffer,
    low: Vec<f32>,
    high: Vec<f32>,
    act_dim: usize,
    /// λ and π_BASE of the residual structure.
    residual: Option<(f64, BasePolicy)>,
    rng: ChaCha8Rng,
    obs: Vec<f32>,
    env_steps: u64,
    n_updates: u64,
    stats: SacStats,
}

impl Sac {
    /// A fresh learner for envs of `scenario` with `spec`, initialised from `seed`.
    pub fn new(
        cfg: SacConfig,
        (scenario, spec): (&Scenario, &EnvSpec),
        encoder: StateEncoder,
        seed: u64,
    ) -> Result<Self> {
        cfg.validate()?;
        let residual = match &cfg.structure {
            StructureConfig::Residual { lambda, base } => Some((
                *lambda,
                BasePolicy::new(base.as_deref(), scenario, spec, "sac.structure")?,
            )),
            _ => None,
        };
        let dev = Device::Cpu;
        let act_dim = spec.action.dim();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let actor = Actor::new(&cfg, &encoder, spec, vb.pp("actor"))?;
        let critic = Critic::new(&cfg, &encoder, act_dim, vb.pp("critic"))?;
        vb.get_with_hints(
            1,
            "log_alpha",
            candle_nn::Init::Const(cfg.ent_coef_init.ln()),
        )?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let alpha0 = cfg.ent_coef_init.ln() as f32;
        let msvf = actor.msvf();
        reinit(&varmap, "", &mut rng, |name| {
            let field = name.strip_prefix("actor.msvf.");
            if let Some(init) = msvf
                .zip(field)
                .and_then(|(m, local)| m.initial_values(local))
            {
                return Some(init);
            }
            Some(if name == "log_alpha" {
                Init::Const(alpha0)
            } else if name.starts_with("actor.msvf.ode.out")
                || name.starts_with("actor.msvf.scale.out")
            {
                // As PPO's: F_θ ≈ identity and S_ψ ≈ its bias (the initial scale) at the start.
                Init::Orthogonal { gain: 0.01 }
            } else {
                Init::FanInUniform
            })
        })?;
        if let Some(msvf) = actor.msvf() {
            pretrain_fix_center(msvf, &varmap, "actor.msvf.ode.")?;
        }
        if cfg.mean_head_zero {
            zero_mean_head(&varmap, act_dim)?;
        }
        // The averaged actor starts as a copy of the initial actor.
        let averaged = match cfg.actor_ema_tau {
            Some(_) => {
                let m = VarMap::new();
                let vb = VarBuilder::from_varmap(&m, DType::F32, &dev);
                let a = Actor::new(&cfg, &encoder, spec, vb.pp("actor"))?;
                copy_vars(&varmap, &m, 1.0)?;
                Some((m, a))
            }
            None => None,
        };
        // The target critic starts as a copy of the critic.
        let target_varmap = VarMap::new();
        let tvb = VarBuilder::from_varmap(&target_varmap, DType::F32, &dev);
        let target = Critic::new(&cfg, &encoder, act_dim, tvb.pp("critic"))?;
        copy_vars(&varmap, &target_varmap, 1.0)?;
        let named = named_vars(&varmap);
        let pick = |prefix: &str| {
            named
                .iter()
                .filter(|(n, _)| n.starts_with(prefix))
                .cloned()
                .collect::<Vec<_>>()
        };
        let actor_opt = Adam::new(pick("actor."), cfg.actor_lr(), 1e-8)?;
        let critic_opt = Adam::new(pick("critic."), cfg.learning_rate, 1e-8)?;
        let alpha_opt = if cfg.auto_ent_coef {
            Some(Adam::new(pick("log_alpha"), cfg.learning_rate, 1e-8)?)
        } else {
            None
        };
        let log_alpha = named
            .iter()
            .find(|(n, _)| n == "log_alpha")
            .map(|(_, v)| v.clone())
            .expect("log_alpha was created");
        let obs_dim = encoder.encoded_dim();
        let target_entropy = cfg.target_entropy.unwrap_or(-(act_dim as f64));
        let critic_frozen = critic.detached();
        let target = target.detached();
        // The step sizes are reported before the first gradient step too.
        let stats = SacStats {
            learning_rate: cfg.learning_rate,
            actor_learning_rate: cfg.actor_lr(),
            ..SacStats::default()
        };
        Ok(Self {
            buffer: ReplayBuffer::new(cfg.buffer_size, obs_dim, act_dim),
            observer: Observer::new(encoder, None),
            target_entropy,
            cfg,
            varmap,
            target_varmap,
            actor,
            averaged,
            trained_acts: false,
            critic,
            critic_frozen,
            target,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            low: spec.action.low.clone(),
            high: spec.action.high.clone(),
            act_dim,
            residual,
            rng,
            obs: Vec::new(),
            env_steps: 0,
            n_updates: 0,
            stats,
        })
    }
}

impl Sac {
    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// The trained actor.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }

    /// The actor of the deterministic policy: the averaged one under `actor_ema_tau` (unless
    /// [`Learner::act_with_trained_actor`] was asked for), else the trained one.
    pub fn policy_actor(&self) -> &Actor {
        match &self.averaged {
            Some((_, a)) if !self.trained_acts => a,
            _ => &self.actor,
        }
    }

    /// Env steps taken (all envs).
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Actions in the env's box for `rows` of encoded observations: tanh(μ) (deterministic) or
    /// a sample. A residual over a controller that reads a set observation needs the
    /// observations themselves: [`act_observed`](Self::act_observed).
    pub fn act(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let base = match &self.residual {
            Some((_, b)) => Some(b.actions(rows)?),
            None => None,
        };
        let squashed = self.act_squashed(rows, deterministic)?;
        Ok(self.to_env(base.as_deref(), &squashed))
    }

    /// As [`act`](Self::act), π_BASE read off the observations `obs` (one per row).
    pub fn act_observed(
        &mut self,
        obs: &[Observation],
        rows: &[f32],
        deterministic: bool,
    ) -> Result<Vec<f32>> {
        let base = self.residual.as_ref().map(|(_, b)| b.actions_of(obs));
        let squashed = self.act_squashed(rows, deterministic)?;
        Ok(self.to_env(base.as_deref(), &squashed))
    }

    /// Squashed actions → env actions: scaled to the box; with the residual structure
    /// clip(π_BASE(s) + λ·a), a scaled about the box's centre (`base`: π_BASE of each row).
    fn to_env(&self, base: Option<&[f32]>, squashed: &[f32]) -> Vec<f32> {
        let (Some((lambda, _)), Some(base)) = (&self.residual, base) else {
            return self.scale(squashed);
        };
        squashed
            .iter()
            .zip(base)
            .enumerate()
            .map(|(i, (&a, &b))| {
                let d = i % self.act_dim;
                let (lo, hi) = (self.low[d], self.high[d]);
                let centred = 0.5 * (a + 1.0) * (hi - lo) + lo - 0.5 * (lo + hi);
                (b + *lambda as f32 * centred).clamp(lo, hi)
            })
            .collect()
    }

    fn act_squashed(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let n = rows.len() / self.observer.dim();
        let x = Tensor::from_slice(rows, (n, self.observer.dim()), &Device::Cpu)?;
        let u = if deterministic {
            self.policy_actor().forward(&x)?.0
        } else {
            let (mean, log_std) = self.actor.forward(&x)?;
            let eps = self.noise(n)?;
            (&mean + (log_std.exp()? * eps)?)?
        };
        Ok(u.tanh()?.flatten_all()?.to_vec1::<f32>()?)
    }

    fn noise(&mut self, n: usize) -> candle_core::Result<Tensor> {
        let e: Vec<f32> = (0..n * self.act_dim)
            .map(|_| StandardNormal.sample(&mut self.rng))
            .collect();
        Tensor::from_vec(e, (n, self.act_dim), &Device::Cpu)
    }

    /// [−1, 1] → the action box: low + (a + 1)/2·(high − low).
    fn scale(&self, a: &[f32]) -> Vec<f32> {
        a.iter()
            .enumerate()
            .map(|(i, &v)| {
                let d = i % self.act_dim;
                (self.low[d] + 0.5 * (v + 1.0) * (self.high[d] - self.low[d]))
                    .clamp(self.low[d], self.high[d])
            })
            .collect()
    }

    /// One env step of every env (random actions before `learning_starts`), stored in the
    /// buffer, then the gradient steps that are due. Returns whether it trained.
    pub fn step(&mut self, envs: &mut VecEnv, episodes: &mut EpisodeTracker) -> Result<bool> {
        let n = envs.len();
        if self.obs.is_empty() {
            self.obs = self.observer.observe_all(envs, &mut self.rng, false)?;
        }
        let squashed = if (self.env_steps as usize) < self.cfg.learning_starts {
            (0..n * self.act_dim)
                .map(|_| self.rng.random_range(-1.0f32..1.0))
                .collect()
        } else {
            let rows = std::mem::take(&mut self.obs);
            let a = self.act_squashed(&rows, false)?;
            self.obs = rows;
            a
        };
        // π_BASE of the residual from the envs' own observations (a set task's rows are an
        // encoding).
        let base = match &self.residual {
            Some((_, b)) => {
                let raw: Vec<Observation> = (0..n)
                    .map(|i| {
                        let mut o = Observation::Vector(Vec::new());
                        envs.env(i).observe_into(&mut o);
                        o
                    })
                    .collect();
                Some(b.actions_of(&raw))
            }
            None => None,
        };
        envs.step(&self.to_env(base.as_deref(), &squashed))?;
        self.env_steps += n as u64;
        let next = self.observer.observe_all(envs, &mut self.rng, false)?;
        let d = self.observer.dim();
        for (i, (step, fin)) in envs.steps().zip(envs.final_observations()).enumerate() {
            episodes.record(i, step.reward, step.done());
            // After an auto-reset the next state of the transition is the final observation.
            let final_row;
            let next_row = match fin {
                Some(f) => {
                    final_row = self.observer.observe_one(f, envs.env(i), &mut self.rng)?;
                    &final_row[..]
                }
                None => &next[i * d..(i + 1) * d],
            };
            self.buffer.push(
                &self.obs[i * d..(i + 1) * d],
                &squashed[i * self.act_dim..(i + 1) * self.act_dim],
                step.reward,
                next_row,
                step.terminated,
            );
        }
        self.obs = next;
        let per_env_steps = self.env_steps / n as u64;
        let due = self.env_steps as usize > self.cfg.learning_starts
            && per_env_steps.is_multiple_of(self.cfg.train_freq as u64);
        if due {
            for _ in 0..self.cfg.gradient_steps {
                self.train_step()?;
            }
        }
        Ok(due)
    }

    /// Sets the optimisers' step size for `progress` ∈ [0, 1] of the run (the env steps done
    /// over the total): each rate ·(1 − progress) under `linear_lr_decay`, else unchanged.
    /// Computed from the progress alone, so a resumed run continues the same schedule.
    pub fn anneal(&mut self, progress: f64) {
        if !self.cfg.linear_lr_decay {
            return;
        }
        let left = (1.0 - progress).clamp(0.0, 1.0);
        let lr = self.cfg.learning_rate * left;
        self.actor_opt.lr = self.cfg.actor_lr() * left;
        self.critic_opt.lr = lr;
        if let Some(o) = self.alpha_opt.as_mut() {
            o.lr = lr;
        }
    }

    /// Statistics of the last gradient step.
    pub fn stats(&self) -> &SacStats {
        &self.stats
    }

    fn train_step(&mut self) -> Result<()> {
        let bs = self.cfg.batch_size.min(self.buffer.len());
        let [obs, act, rew, next_obs, term] = self.buffer.sample(bs, &mut self.rng)?;

        // Temperature, on the current policy's log-probabilities (after the burn-in).
        let actor_learns = self.n_updates >= self.cfg.actor_burn_in;
        let eps = self.noise(bs)?;
        let (act_pi, logp_pi) = self.actor.sample(&obs, &eps)?;
        let alpha = self.log_alpha.as_tensor().detach().exp()?;
        let mut ent_coef_loss = 0.0;
        if let Some(opt) = self.alpha_opt.as_mut().filter(|_| actor_learns) {
            let loss = self
                .log_alpha
                .as_tensor()
                .broadcast_mul(&(logp_pi.detach() + self.target_entropy)?)?
                .mean_all()?
                .neg()?;
            ent_coef_loss = loss.to_scalar::<f32>()?;
            opt.step(&loss.backward()?)?;
        }

        // Critics, towards the soft Bellman target.
        let eps_next = self.noise(bs)?;
        let (next_act, next_logp) = self.actor.sample(&next_obs, &eps_next)?;
        let (t1, t2) = self.target.forward(&next_obs, &next_act.detach())?;
        let next_q = (t1.minimum(&t2)? - next_logp.detach().broadcast_mul(&alpha)?)?;
        let not_done = term.affine(-1.0, 1.0)?;
        let y = (rew + (not_done * next_q)?.affine(self.cfg.gamma as f64, 0.0)?)?.detach();
        let (q1, q2) = self.critic.forward(&obs, &act)?;
        let critic_loss =
            (((&q1 - &y)?.sqr()?.mean_all()? + (&q2 - &y)?.sqr()?.mean_all()?)? * 0.5)?;
        let c = critic_loss.to_scalar::<f32>()?;
        if !c.is_finite() {
            return Err(RlError::Diverged(format!(
                "SAC critic loss is {c}; try a smaller sac.learning_rate"
            )));
        }
        self.critic_opt.step(&critic_loss.backward()?)?;

        // Actor, through the (updated, frozen) critics.
        let (qp1, qp2) = self.critic_frozen.forward(&obs, &act_pi)?;
        let mut actor_loss = (logp_pi.broadcast_mul(&alpha)? - qp1.minimum(&qp2)?)?.mean_all()?;
        if let Some(aux) = self.actor.aux_loss()? {
            actor_loss = (actor_loss + aux)?;
        }
        if actor_learns {
            self.actor_opt.step(&actor_loss.backward()?)?;
            if let (Some(tau), Some((m, _))) = (self.cfg.actor_ema_tau, &self.averaged) {
                copy_vars(&self.varmap, m, tau)?;
            }
        }

        self.n_updates += 1;
        if self
            .n_updates
            .is_multiple_of(self.cfg.target_update_interval as u64)
        {
            copy_vars(&self.varmap, &self.target_varmap, self.cfg.tau)?;
        }
        self.stats = SacStats {
            critic_loss: critic_loss.to_scalar::<f32>()?,
            actor_loss: actor_loss.to_scalar::<f32>()?,
            ent_coef: alpha.to_vec1::<f32>()?[0],
            ent_coef_loss,
            n_updates: self.n_updates,
            learning_rate: self.critic_opt.lr,
            actor_learning_rate: self.actor_opt.lr,
        };
        Ok(())
    }
}

/// Zeroes the rows of the actor's output layer that give μ (the first `act_dim`).
fn zero_mean_head(varmap: &VarMap, act_dim: usize) -> candle_core::Result<()> {
    let vars = varmap.data().lock().expect("varmap lock");
    for name in ["actor.net.out.weight", "actor.net.out.bias"] {
        let v = vars
            .get(name)
            .ok_or_else(|| candle_core::Error::Msg(format!("no variable {name}")))?;
        let t = v.as_tensor();
        let rest = t.narrow(0, act_dim, t.dim(0)? - act_dim)?;
        let zeros = rest.narrow(0, 0, act_dim)?.zeros_like()?;
        v.set(&Tensor::cat(&[&zeros, &rest], 0)?)?;
    }
    Ok(())
}

/// θ̄ ← τ·θ + (1 − τ)·θ̄ for every variable of `target` (its name found in `source`).
pub fn copy_vars(source: &VarMap, target: &VarMap, tau: f64) -> candle_core::Result<()> {
    let src = source.data().lock().expect("varmap lock");
    for (name, t) in target.data().lock().expect("varmap lock").iter() {
        let s = src
            .get(name)
            .expect("target and source have the same structure");
        let v = if tau >= 1.0 {
            s.as_tensor().detach().copy()?
        } else {
            ((s.as_tensor().detach() * tau)? + (t.as_tensor().detach() * (1.0 - tau))?)?
        };
        t.set(&v)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_target_update_is_polyak_averaging() {
        let dev = Device::Cpu;
        let (src, dst) = (VarMap::new(), VarMap::new());
        let a = src
            .get(3, "w", candle_nn::Init::Const(1.0), DType::F32, &dev)
            .unwrap();
        let b = dst
            .get(3, "w", candle_nn::Init::Const(5.0), DType::F32, &dev)
            .unwrap();
        copy_vars(&src, &dst, 0.25).unwrap();
        // 0.25·1 + 0.75·5 = 4.
        assert_eq!(b.to_vec1::<f32>().unwrap(), [4.0; 3]);
        copy_vars(&src, &dst, 1.0).unwrap();
        assert_eq!(b.to_vec1::<f32>().unwrap(), [1.0; 3]);
        assert_eq!(
            a.to_vec1::<f32>().unwrap(),
            [1.0; 3],
            "the source is untouched"
        );
    }
}
