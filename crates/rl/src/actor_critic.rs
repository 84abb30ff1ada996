//! PPO's networks: μ_θ(s) (through the policy structure) and V_φ(s) on a shared feature
//! extractor, and log σ — SB3's state-independent vector, or log σ_φ(s) from its own MLP.

use actuate_tasks::{EnvSpec, Scenario};
use candle_core::{D, Module, Tensor};
use candle_nn::VarBuilder;

use crate::error::Result;
use crate::nets::{Mlp, MlpConfig};
use crate::ppo::PpoConfig;
use crate::state::{Features, StateEncoder};
use crate::structure::Actor;

/// log σ of the policy: one learned vector, or a network of the state.
enum LogStd {
    /// `[act_dim]`, the same in every state (SB3).
    Vector(Tensor),
    /// log σ_φ(features) `[batch, act_dim]`.
    Net(Mlp),
}

/// SAC's bounds on a state-dependent log σ (SB3's `LOG_STD_MIN`, `LOG_STD_MAX`).
const LOG_STD_BOUNDS: (f64, f64) = (-20.0, 2.0);

/// μ_θ(s) and V_φ(s) on a shared feature extractor, and log σ (a vector or log σ_φ(s)).
pub struct ActorCritic {
    features: Features,
    pi: Actor,
    vf: Mlp,
    log_std: LogStd,
    /// `ppo.log_std_min`, `[act_dim]`.
    log_std_min: Option<Tensor>,
}

/// One evaluation of the networks on a batch.
pub struct PolicyOutput {
    /// μ `[batch, act_dim]`.
    pub mean: Tensor,
    /// log σ, `[act_dim]` or `[batch, act_dim]` (broadcasts against μ).
    pub log_std: Tensor,
    /// V `[batch]`.
    pub value: Tensor,
}

/// The name of the state-independent log σ vector.
const LOG_STD: &str = "log_std";
/// The prefix of the state-dependent log σ_φ(s) network's variables.
const LOG_STD_NET: &str = "log_std_net";

/// Whether the variable `name` of [`ActorCritic::new`] is the exploration noise (`log_std`
/// or `log_std_net.*`) rather than the policy's mean or the critic.
pub fn is_exploration_noise(name: &str) -> bool {
    name == LOG_STD
        || name
            .strip_prefix(LOG_STD_NET)
            .is_some_and(|rest| rest.starts_with('.'))
}

impl ActorCritic {
    /// The networks under `vb` (`features.*`, `pi.*`, `vf.*`, and `log_std` or
    /// `log_std_net.*`) for envs of `scenario` with `spec`.
    pub fn new(
        cfg: &PpoConfig,
        encoder: &StateEncoder,
        (scenario, spec): (&Scenario, &EnvSpec),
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
            (scenario, spec),
            "ppo.structure",
            vb.pp("pi"),
        )?;
        let vf = Mlp::new(&mlp(&cfg.vf_hidden, 1), vb.pp("vf"))?;
        let log_std = if cfg.state_dependent_std {
            LogStd::Net(Mlp::new(&mlp(&cfg.pi_hidden, act_dim), vb.pp(LOG_STD_NET))?)
        } else {
            LogStd::Vector(vb.get_with_hints(act_dim, LOG_STD, candle_nn::Init::Const(0.0))?)
        };
        let log_std_min = match &cfg.log_std_min {
            None => None,
            Some(m) => {
                let v = m.values(Some(act_dim));
                if v.len() != act_dim {
                    return Err(crate::error::RlError::config(
                        "ppo.log_std_min",
                        format!(
                            "has {} values, the action has {act_dim} dimensions",
                            v.len()
                        ),
                    ));
                }
                Some(Tensor::from_vec(v, act_dim, vb.device())?)
            }
        };
        Ok(Self {
            features,
            pi,
            vf,
            log_std,
            log_std_min,
        })
    }

    /// μ, log σ and V of `obs` `[batch, obs_dim]`.
    pub fn forward(&self, obs: &Tensor) -> candle_core::Result<PolicyOutput> {
        let f = self.features.forward(obs)?;
        let log_std = match &self.log_std {
            LogStd::Vector(v) => v.clone(),
            LogStd::Net(net) => net.forward(&f)?.clamp(LOG_STD_BOUNDS.0, LOG_STD_BOUNDS.1)?,
        };
        let log_std = match &self.log_std_min {
            Some(floor) => log_std.broadcast_maximum(floor)?,
            None => log_std,
        };
        Ok(PolicyOutput {
            mean: self.pi.mean(&f, obs)?,
            log_std,
            value: self.vf.forward(&f)?.squeeze(D::Minus1)?,
        })
    }

    /// Whether log σ depends on the state.
    pub fn state_dependent_std(&self) -> bool {
        matches!(self.log_std, LogStd::Net(_))
    }

    /// The policy mean's structure.
    pub fn actor(&self) -> &Actor {
        &self.pi
    }
}
