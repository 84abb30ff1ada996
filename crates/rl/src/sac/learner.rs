//! SAC as the trainer and the evaluator see it ([`Learner`]): acting (the averaged actor where
//! there is one), and the training state a checkpoint carries (the replay buffer, Adam's
//! moments, the temperature, the target critics, the RNG), so a resumed run continues bit for
//! bit.

use actuate_tasks::Observation;
use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::Sac;
use crate::error::{Result, RlError};
use crate::init::named_vars;
use crate::learner::{Learner, Parts, RngState, TensorMap, load_vars, rng_from, var_tensors};
use crate::msvf::Msvf;
use crate::rollout::Observer;

impl Learner for Sac {
    fn algorithm(&self) -> &'static str {
        "sac"
    }

    fn msvf(&self) -> Option<&Msvf> {
        self.policy_actor().msvf()
    }

    fn act_with_trained_actor(&mut self) -> Result<()> {
        if self.averaged.is_none() {
            return Err(crate::learner::no_averaged_actor());
        }
        self.trained_acts = true;
        Ok(())
    }

    fn deterministic_actor(&self) -> Option<&'static str> {
        self.averaged.as_ref().map(|_| {
            if self.trained_acts {
                "trained"
            } else {
                "averaged"
            }
        })
    }

    fn act(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        Sac::act(self, rows, deterministic)
    }

    fn act_observed(
        &mut self,
        obs: &[Observation],
        rows: &[f32],
        deterministic: bool,
    ) -> Result<Vec<f32>> {
        Sac::act_observed(self, obs, rows, deterministic)
    }

    fn reseed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn observer(&self) -> &Observer {
        &self.observer
    }

    fn observer_mut(&mut self) -> &mut Observer {
        &mut self.observer
    }

    fn save(&self) -> Result<Parts> {
        let mut model = var_tensors(&self.varmap, "");
        model.extend(var_tensors(&self.target_varmap, "target."));
        if let Some((m, _)) = &self.averaged {
            model.extend(var_tensors(m, "averaged."));
        }
        let mut train = self.actor_opt.state("opt.actor")?;
        train.extend(self.critic_opt.state("opt.critic")?);
        if let Some(o) = &self.alpha_opt {
            train.extend(o.state("opt.alpha")?);
        }
        let (arrays, (capacity, pos, len)) = self.buffer.parts();
        for (name, data) in arrays {
            train.push((
                format!("replay.{name}"),
                Tensor::from_slice(data, data.len(), &Device::Cpu)?,
            ));
        }
        if !self.obs.is_empty() {
            train.push((
                "rollout.obs".into(),
                Tensor::from_slice(&self.obs, self.obs.len(), &Device::Cpu)?,
            ));
        }
        let json = serde_json::json!({
            "rng": RngState::of(&self.rng),
            "env_steps": self.env_steps,
            "n_updates": self.n_updates,
            "replay": {"capacity": capacity, "pos": pos, "len": len},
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
        load_vars(&named_vars(&self.target_varmap), "target.", model).map_err(bad)?;
        if let Some((m, _)) = &self.averaged {
            load_vars(&named_vars(m), "averaged.", model).map_err(bad)?;
        }
        let Some((tensors, json)) = train else {
            return Ok(());
        };
        let get = |k: &str| tensors.get(k).cloned();
        self.actor_opt.load_state("opt.actor", &get).map_err(bad)?;
        self.critic_opt
            .load_state("opt.critic", &get)
            .map_err(bad)?;
        if let Some(o) = &mut self.alpha_opt {
            o.load_state("opt.alpha", &get).map_err(bad)?;
        }
        let vec = |k: &str| -> Result<Vec<f32>> {
            match tensors.get(k) {
                Some(t) => Ok(t.flatten_all()?.to_vec1()?),
                None => Err(bad(format!("missing tensor {k}"))),
            }
        };
        let r = &json["replay"];
        let field = |k: &str| {
            r[k].as_u64()
                .map(|v| v as usize)
                .ok_or_else(|| bad(format!("replay.{k} missing")))
        };
        let (capacity, pos, len) = (field("capacity")?, field("pos")?, field("len")?);
        if capacity != self.buffer.capacity() {
            return Err(bad(format!(
                "replay capacity {capacity}, the config says {}",
                self.buffer.capacity()
            )));
        }
        self.buffer
            .restore(
                [
                    vec("replay.obs")?,
                    vec("replay.next_obs")?,
                    vec("replay.actions")?,
                    vec("replay.rewards")?,
                    vec("replay.terminated")?,
                ],
                pos,
                len,
            )
            .map_err(bad)?;
        self.obs = match tensors.get("rollout.obs") {
            Some(t) => t.to_vec1()?,
            None => Vec::new(),
        };
        if !self.obs.len().is_multiple_of(self.observer.dim()) {
            return Err(bad(format!(
                "rollout.obs: {} values, rows of {}",
                self.obs.len(),
                self.observer.dim()
            )));
        }
        self.rng = rng_from(json).map_err(bad)?;
        self.env_steps = json["env_steps"]
            .as_u64()
            .ok_or_else(|| bad("env_steps missing".into()))?;
        self.n_updates = json["n_updates"]
            .as_u64()
            .ok_or_else(|| bad("n_updates missing".into()))?;
        Ok(())
    }
}
