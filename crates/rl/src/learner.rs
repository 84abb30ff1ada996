//! What the trainer, the evaluator and the checkpoints need from an algorithm.

use std::collections::HashMap;

use actuate_tasks::Observation;
use candle_core::Tensor;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::rollout::Observer;

/// A learner's state as data: model tensors (what a policy needs to act), training tensors
/// (optimiser moments, replay buffer, the current observation rows) and the rest as JSON.
#[derive(Debug, Default)]
pub struct Parts {
    /// Network weights, by name.
    pub model: Vec<(String, Tensor)>,
    /// Training state tensors, by name.
    pub train: Vec<(String, Tensor)>,
    /// Counters, statistics, the RNG.
    pub json: serde_json::Value,
}

/// Loaded tensors, looked up by name.
pub type TensorMap = HashMap<String, Tensor>;

/// The refusal of [`Learner::act_with_trained_actor`] by a policy that is its trained actor.
pub(crate) fn no_averaged_actor() -> crate::error::RlError {
    crate::error::RlError::config(
        "sac.actor_ema_tau",
        "this policy is its trained actor: there is no averaged one",
    )
}

/// PPO or SAC, as the trainer and the evaluator see them.
pub trait Learner: Send {
    /// `ppo` or `sac`.
    fn algorithm(&self) -> &'static str;
    /// Actions (in the env's box) for rows of encoded observations.
    fn act(&mut self, rows: &[f32], deterministic: bool) -> Result<Vec<f32>>;
    /// The same, given also the observations the rows encode (one each): what a residual
    /// over a controller reading a set observation needs.
    fn act_observed(
        &mut self,
        _obs: &[Observation],
        rows: &[f32],
        deterministic: bool,
    ) -> Result<Vec<f32>> {
        self.act(rows, deterministic)
    }
    /// Restarts the generator the non-deterministic actions are drawn from at `seed`, so a
    /// loaded policy's sampled evaluation repeats for its seed. Not for a learner in
    /// training: its stream would no longer be the one a resumed run continues.
    fn reseed(&mut self, seed: u64);
    /// The observation encoder and normaliser.
    fn observer(&self) -> &Observer;
    /// The same, to restore its statistics.
    fn observer_mut(&mut self) -> &mut Observer;
    /// Everything needed to continue (or, model only, to act).
    fn save(&self) -> Result<Parts>;
    /// Makes the trained actor the deterministic policy where the policy is an average of it
    /// (SAC's `actor_ema_tau`), to compare the two on one run; an error for every other
    /// learner. The average stays in the learner, so what it saves afterwards is still whole.
    fn act_with_trained_actor(&mut self) -> Result<()> {
        Err(no_averaged_actor())
    }
    /// Which of two actors acts deterministically: `Some("averaged")` or `Some("trained")`
    /// where the learner keeps both (SAC's `actor_ema_tau`), `None` where there is one.
    fn deterministic_actor(&self) -> Option<&'static str> {
        None
    }
    /// The MSVF of the policy's structure, if it has one ([`crate::stability`]).
    fn msvf(&self) -> Option<&crate::msvf::Msvf> {
        None
    }
    /// Restores the model (always) and, when `train` is given, the training state.
    fn load(
        &mut self,
        model: &TensorMap,
        train: Option<(&TensorMap, &serde_json::Value)>,
    ) -> Result<()>;
}

/// The exact position of a ChaCha8 generator (seed, stream, word position), so a resumed run
/// draws the same numbers the uninterrupted one would.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte seed, hex.
    pub seed: String,
    /// Stream id.
    pub stream: u64,
    /// Word position (a u128, as a decimal string: JSON numbers are f64).
    pub word_pos: String,
}

impl RngState {
    /// Captures `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// The generator at this position.
    pub fn restore(&self) -> std::result::Result<ChaCha8Rng, String> {
        use rand::SeedableRng;
        let bytes: Vec<u8> = (0..self.seed.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(self.seed.get(i..i + 2).unwrap_or("zz"), 16))
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| format!("rng.seed: {e}"))?;
        let seed: [u8; 32] = bytes
            .try_into()
            .map_err(|_| "rng.seed: need 32 bytes".to_string())?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(
            self.word_pos
                .parse()
                .map_err(|e| format!("rng.word_pos: {e}"))?,
        );
        Ok(rng)
    }
}

/// The variables of `varmap` as named tensors, `prefix` before each name (for [`Parts`]).
pub fn var_tensors(varmap: &candle_nn::VarMap, prefix: &str) -> Vec<(String, Tensor)> {
    crate::init::named_vars(varmap)
        .into_iter()
        .map(|(n, v)| (format!("{prefix}{n}"), v.as_detached_tensor()))
        .collect()
}

/// The generator saved under `json["rng"]`.
pub fn rng_from(json: &serde_json::Value) -> std::result::Result<ChaCha8Rng, String> {
    let state: RngState =
        serde_json::from_value(json["rng"].clone()).map_err(|e| format!("rng: {e}"))?;
    state.restore()
}

/// Sets every named tensor of `vars` from `map`, checking names and shapes.
pub fn load_vars(
    vars: &[(String, candle_core::Var)],
    prefix: &str,
    map: &TensorMap,
) -> std::result::Result<(), String> {
    for (name, var) in vars {
        let key = format!("{prefix}{name}");
        let t = map
            .get(&key)
            .ok_or_else(|| format!("missing tensor {key}"))?;
        if t.dims() != var.dims() {
            return Err(format!(
                "tensor {key}: shape {:?}, the model has {:?}",
                t.dims(),
                var.dims()
            ));
        }
        var.set(t).map_err(|e| format!("tensor {key}: {e}"))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn rng_state_round_trips_mid_stream() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for _ in 0..37 {
            rng.random::<u32>();
        }
        let mut back = RngState::of(&rng).restore().unwrap();
        let a: Vec<u64> = (0..10).map(|_| rng.random()).collect();
        let b: Vec<u64> = (0..10).map(|_| back.random()).collect();
        assert_eq!(a, b);
    }
}
