//! The SAC actor (a squashed Gaussian, its mean from an MLP or from the MSVF) and the twin
//! critics.

use actuate_tasks::EnvSpec;
use candle_core::{D, Device, Module, Tensor};
use candle_nn::VarBuilder;

use super::SacConfig;
use crate::distributions::squashed_gaussian_log_prob;
use crate::error::Result;
use crate::msvf::Msvf;
use crate::nets::{Mlp, MlpConfig};
use crate::state::{Features, StateEncoder};
use crate::structure::{Actor as StructuredActor, InsertionLayout, StructureConfig};

/// log σ bounds of the actor (SB3's `LOG_STD_MIN`, `LOG_STD_MAX`).
const LOG_STD_MIN: f64 = -20.0;
const LOG_STD_MAX: f64 = 2.0;

/// The squashed-Gaussian actor: features → MLP → [μ, log σ]; with the MSVF structure,
/// features → MLP → log σ and μ from the field.
///
/// The MSVF's step Δx (seed 002 §3.3.3, in the env's action units) enters the pre-tanh space
/// as u = (Δx − c)/h for the action box's centre c and half-width h, so the deterministic
/// action c + h·tanh(u) is the field's step where it is small (near the goal, tanh(u) ≈ u, the
/// goal stays a fixed point) and saturates smoothly at the box, where PPO's env clips it; the
/// gradient reaches θ and ψ everywhere. Ours: seed 002 evaluates with PPO and gives no SAC
/// form of the field.
pub struct Actor {
    features: Features,
    net: Mlp,
    act_dim: usize,
    field: Option<FieldMean>,
}

/// The MSVF mean of a SAC actor and the box it is mapped from.
struct FieldMean {
    msvf: StructuredActor,
    /// c, `[1, act_dim]`.
    centre: Tensor,
    /// 1/h, `[1, act_dim]`.
    inv_half: Tensor,
}

impl Actor {
    pub(super) fn new(
        cfg: &SacConfig,
        enc: &StateEncoder,
        spec: &EnvSpec,
        vb: VarBuilder,
    ) -> Result<Self> {
        let act_dim = spec.action.dim();
        let features = enc.features(vb.pp("features"))?;
        let field = match &cfg.structure {
            StructureConfig::Msvf(c) => {
                let (lo, hi) = (&spec.action.low, &spec.action.high);
                let centre: Vec<f32> = lo.iter().zip(hi).map(|(l, h)| 0.5 * (l + h)).collect();
                let inv_half: Vec<f32> = lo.iter().zip(hi).map(|(l, h)| 2.0 / (h - l)).collect();
                let layout = InsertionLayout::of(spec, "sac.structure")?;
                c.check_dim(layout.dim(), "sac.structure")?;
                Some(FieldMean {
                    msvf: StructuredActor::Msvf {
                        msvf: Box::new(Msvf::new(c, layout.dim(), vb.pp("msvf"))?),
                        layout,
                    },
                    centre: Tensor::from_vec(centre, (1, act_dim), &Device::Cpu)?,
                    inv_half: Tensor::from_vec(inv_half, (1, act_dim), &Device::Cpu)?,
                })
            }
            _ => None,
        };
        let net = Mlp::new(
            &MlpConfig {
                input: features.dim(),
                hidden: cfg.hidden.clone(),
                output: if field.is_some() {
                    act_dim
                } else {
                    2 * act_dim
                },
                activation: cfg.activation,
            },
            vb.pp("net"),
        )?;
        Ok(Self {
            features,
            net,
            act_dim,
            field,
        })
    }

    /// The MSVF, if the actor has that structure.
    pub fn msvf(&self) -> Option<&Msvf> {
        self.field.as_ref().and_then(|f| f.msvf.msvf())
    }

    /// (μ, log σ clamped), each `[batch, act_dim]`.
    pub(super) fn forward(&self, obs: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let f = self.features.forward(obs)?;
        let out = self.net.forward(&f)?;
        let (mean, log_std) = match &self.field {
            None => (
                out.narrow(1, 0, self.act_dim)?,
                out.narrow(1, self.act_dim, self.act_dim)?,
            ),
            Some(field) => {
                let step = field.msvf.mean(&f, obs)?;
                let u = step
                    .broadcast_sub(&field.centre)?
                    .broadcast_mul(&field.inv_half)?;
                (u, out)
            }
        };
        Ok((mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)?))
    }

    /// The structure's own loss (MSVF: c·L_FCL), added to the actor's.
    pub(super) fn aux_loss(&self) -> candle_core::Result<Option<Tensor>> {
        match &self.field {
            Some(f) => f.msvf.aux_loss(),
            None => Ok(None),
        }
    }

    /// Reparameterised sample: (a = tanh(μ + σ·ε) `[batch, act_dim]`, log π(a|s) `[batch]`).
    pub(super) fn sample(
        &self,
        obs: &Tensor,
        eps: &Tensor,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        let (mean, log_std) = self.forward(obs)?;
        let u = (&mean + (log_std.exp()? * eps)?)?;
        let logp = squashed_gaussian_log_prob(&u, &mean, &log_std)?;
        Ok((u.tanh()?, logp))
    }
}

/// Twin Q networks on a shared feature extractor.
pub struct Critic {
    features: Features,
    q: [Mlp; 2],
}

impl Critic {
    pub(super) fn new(
        cfg: &SacConfig,
        enc: &StateEncoder,
        act_dim: usize,
        vb: VarBuilder,
    ) -> candle_core::Result<Self> {
        let features = enc.features(vb.pp("features"))?;
        let q = |name: &str| {
            Mlp::new(
                &MlpConfig {
                    input: features.dim() + act_dim,
                    hidden: cfg.hidden.clone(),
                    output: 1,
                    activation: cfg.activation,
                },
                vb.pp(name),
            )
        };
        Ok(Self {
            q: [q("q1")?, q("q2")?],
            features,
        })
    }

    /// (Q1, Q2), each `[batch]`.
    pub(super) fn forward(
        &self,
        obs: &Tensor,
        act: &Tensor,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        let x = Tensor::cat(&[&self.features.forward(obs)?, act], 1)?;
        Ok((
            self.q[0].forward(&x)?.squeeze(D::Minus1)?,
            self.q[1].forward(&x)?.squeeze(D::Minus1)?,
        ))
    }

    pub(super) fn detached(&self) -> Self {
        Self {
            features: self.features.detached(),
            q: [self.q[0].detached(), self.q[1].detached()],
        }
    }
}
