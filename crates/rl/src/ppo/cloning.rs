//! Behaviour cloning for PPO (`[demonstrations]`, see [`crate::demonstrations`]).

use candle_core::{Device, Tensor};
use rand::seq::SliceRandom;

use super::{ActorCritic, Ppo};
use crate::demonstrations::{DemoConfig, Demonstrations};
use crate::error::{Result, RlError};
use crate::init::named_vars;
use crate::optim::{Adam, grad_sq_norms, scale_to_norm};

impl Ppo {
    /// Fits the policy's mean to a controller's actions (see [`crate::demonstrations`]):
    /// `epochs` passes of Adam (a fresh one) on L_BC (+ c·L_FCL for the MSVF) over the variables under
    /// `pi.`, minibatches shuffled with the learner's RNG, gradients clipped to
    /// `max_grad_norm`. Returns L_BC over all samples before and after.
    pub fn clone_behaviour(
        &mut self,
        demos: &Demonstrations,
        cfg: &DemoConfig,
        epochs: u32,
    ) -> Result<(f64, f64)> {
        let (n, a_dim, o_dim) = (demos.len(), self.act_dim, self.observer.dim());
        if n == 0 || demos.act_dim != a_dim || demos.rows.len() != n * o_dim {
            return Err(RlError::config(
                "demonstrations",
                format!(
                    "{n} samples of {} action values do not fit this policy",
                    demos.act_dim
                ),
            ));
        }
        let dev = Device::Cpu;
        // Targets in the space of the mean, each dimension divided by the box's half-width.
        let mut target = demos.actions.clone();
        let mut inv_h = vec![0f32; a_dim];
        for (d, w) in inv_h.iter_mut().enumerate() {
            let h = 0.5 * (self.high[d] - self.low[d]);
            *w = if self.cfg.normalize_actions {
                1.0
            } else {
                1.0 / h
            };
        }
        if self.cfg.normalize_actions {
            for (i, v) in target.iter_mut().enumerate() {
                let d = i % a_dim;
                *v = (*v - self.low[d]) / (0.5 * (self.high[d] - self.low[d])) - 1.0;
            }
        }
        let t_obs = Tensor::from_slice(&demos.rows, (n, o_dim), &dev)?;
        let t_act = Tensor::from_slice(&target, (n, a_dim), &dev)?;
        let t_inv_h = Tensor::from_slice(&inv_h, (1, a_dim), &dev)?;
        let bc_loss = |model: &ActorCritic, obs: &Tensor, act: &Tensor| -> Result<Tensor> {
            let mean = model.forward(obs)?.mean;
            Ok((mean - act)?.broadcast_mul(&t_inv_h)?.sqr()?.mean_all()?)
        };
        let before = bc_loss(&self.model, &t_obs, &t_act)?.to_scalar::<f32>()? as f64;
        let vars: Vec<_> = named_vars(&self.varmap)
            .into_iter()
            .filter(|(name, _)| name.starts_with("pi."))
            .collect();
        let mut opt = Adam::new(vars, cfg.learning_rate, self.cfg.adam_eps)?;
        let mut idx: Vec<u32> = (0..n as u32).collect();
        for _ in 0..epochs {
            idx.shuffle(&mut self.rng);
            for mb in idx.chunks(cfg.batch_size) {
                let i = Tensor::from_slice(mb, mb.len(), &dev)?;
                let (obs, act) = (t_obs.index_select(&i, 0)?, t_act.index_select(&i, 0)?);
                let mut loss = bc_loss(&self.model, &obs, &act)?;
                if let Some(aux) = self.model.actor().aux_loss()? {
                    loss = (loss + aux)?;
                }
                let mut grads = loss.backward()?;
                let norm = grad_sq_norms(&grads, opt.vars())?
                    .iter()
                    .sum::<f64>()
                    .sqrt();
                if !norm.is_finite() {
                    return Err(RlError::Diverged(format!(
                        "behaviour cloning gradient norm is {norm}; try a smaller \
                         demonstrations.learning_rate"
                    )));
                }
                scale_to_norm(&mut grads, opt.vars(), norm, self.cfg.max_grad_norm)?;
                opt.step(&grads)?;
            }
        }
        let after = bc_loss(&self.model, &t_obs, &t_act)?.to_scalar::<f32>()? as f64;
        Ok((before, after))
    }
}
