//! PPO as the trainer and the evaluator see it ([`Learner`]): acting, and the training state a
//! checkpoint carries (Adam's moments, the rollout's current observations and noise, the RNG,
//! the reward statistics, the adaptive α), so a resumed run continues bit for bit.

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::Ppo;
use crate::error::{Result, RlError};
use crate::init::named_vars;
use crate::learner::{Learner, Parts, RngState, TensorMap, load_vars, rng_from, var_tensors};
use crate::rollout::Observer;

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
