//! Fixed-size states for observations that are sets of parcels (seed 000 §2–3), usable by
//! PPO and SAC alike: the paper's three methods are three values of [`StateConfig`] on one
//! code path.
//!
//! - `zero_pad`: the k parcels present (sorted by distance to the alignment area, as the env
//!   emits them) fill the first k of n slots, the n − k others are zeros ("Zero-padding-SAC").
//! - `s3`: the n − k empty slots are filled with *padding-state resampled from generation
//!   space* (§2.2, Fig. 5): parcels drawn from the env's own generator
//!   ([`actuate_tasks::ParcelWorld::sample_set_items`]), re-drawn every step, so the standard state "can be seen as
//!   almost following the same distribution" whatever k is.
//! - `deep_set`: Ψ(X) = ρ(Σ_{x ∈ X} φ(x)) (eq. 2; Zaheer et al. 2017): φ is an MLP applied to
//!   every parcel, the sum over present parcels is permutation invariant, and ρ is the
//!   actor's or critic's MLP that follows. Encoded as n slots plus a presence mask.
//!
//! More than n parcels present: the n nearest the alignment area are kept (our choice; the
//! scenario's cap should make n enough).

use actuate_tasks::{Env, EnvSpec, Observation, ObservationSpace};
use candle_core::{D, Module, Result as CResult, Tensor};
use candle_nn::VarBuilder;
use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::nets::{Activation, Mlp, MlpConfig};

/// How observations become network inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StateConfig {
    /// The observation vector as is (vector observations only).
    Flat,
    /// n slots, zeros where no parcel is.
    ZeroPad {
        /// n, the slots.
        slots: usize,
    },
    /// n slots, empty ones filled with parcels from the env's generator, re-drawn every step.
    S3 {
        /// n, the slots.
        slots: usize,
    },
    /// φ per parcel, summed over the parcels present.
    DeepSet {
        /// The most parcels kept.
        slots: usize,
        /// φ's hidden widths.
        phi_hidden: Vec<usize>,
        /// φ's output width (the set representation's width).
        phi_out: usize,
    },
}

impl StateConfig {
    /// The method's name in seed 000's terms.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Flat => "flat",
            Self::ZeroPad { .. } => "zero_pad",
            Self::S3 { .. } => "s3",
            Self::DeepSet { .. } => "deep_set",
        }
    }
}

/// Turns observations into flat rows of [`encoded_dim`](Self::encoded_dim) values.
#[derive(Debug, Clone, PartialEq)]
pub struct StateEncoder {
    cfg: StateConfig,
    item_dim: usize,
    obs_dim: usize,
}

impl StateEncoder {
    /// Checks `cfg` against the env's observation space (the key `state` is named on error).
    pub fn new(cfg: &StateConfig, spec: &EnvSpec) -> Result<Self> {
        let bad = |m: String| RlError::config("state.kind", m);
        let (item_dim, obs_dim) = match (&spec.observation, cfg) {
            (ObservationSpace::Box(b), StateConfig::Flat) => (0, b.dim()),
            (ObservationSpace::Box(_), other) => {
                return Err(bad(format!(
                    "{} needs set observations; {} observations are vectors (use flat)",
                    other.name(),
                    spec.task
                )));
            }
            (ObservationSpace::Set { .. }, StateConfig::Flat) => {
                return Err(bad(format!(
                    "{} observations are sets of parcels: use zero_pad, s3 or deep_set",
                    spec.task
                )));
            }
            (ObservationSpace::Set { item, .. }, _) => (item.dim(), 0),
        };
        if let StateConfig::ZeroPad { slots }
        | StateConfig::S3 { slots }
        | StateConfig::DeepSet { slots, .. } = cfg
            && *slots == 0
        {
            return Err(RlError::config("state.slots", "need at least 1 slot"));
        }
        Ok(Self {
            cfg: cfg.clone(),
            item_dim,
            obs_dim,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &StateConfig {
        &self.cfg
    }

    /// Values per encoded observation.
    pub fn encoded_dim(&self) -> usize {
        match &self.cfg {
            StateConfig::Flat => self.obs_dim,
            StateConfig::ZeroPad { slots } | StateConfig::S3 { slots } => slots * self.item_dim,
            StateConfig::DeepSet { slots, .. } => slots * (self.item_dim + 1),
        }
    }

    /// The leading values of a row that are observations (all but a DeepSet row's presence
    /// mask): what observation normalisation may touch.
    pub fn value_dim(&self) -> usize {
        match &self.cfg {
            StateConfig::DeepSet { slots, .. } => slots * self.item_dim,
            _ => self.encoded_dim(),
        }
    }

    /// Appends the encoding of `obs` to `out`. S3 draws its padding from `env`'s generator
    /// with `rng`.
    pub fn encode(
        &self,
        obs: &Observation,
        env: &dyn Env,
        rng: &mut dyn RngCore,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        let start = out.len();
        match (&self.cfg, obs) {
            (StateConfig::Flat, Observation::Vector(v)) => out.extend_from_slice(v),
            (StateConfig::ZeroPad { slots }, Observation::Set { items, .. }) => {
                let kept = self.kept(items, *slots);
                out.extend_from_slice(kept);
                out.resize(start + slots * self.item_dim, 0.0);
            }
            (StateConfig::S3 { slots }, Observation::Set { items, .. }) => {
                let kept = self.kept(items, *slots);
                out.extend_from_slice(kept);
                let missing = slots - kept.len() / self.item_dim;
                let world = env.parcel_world().ok_or_else(|| {
                    actuate_tasks::TaskError::invalid(
                        "state",
                        format!(
                            "S3 padding needs a task made of parcels, not {}",
                            env.spec().task
                        ),
                    )
                })?;
                world.sample_set_items(rng, missing, out)?;
            }
            (StateConfig::DeepSet { slots, .. }, Observation::Set { items, .. }) => {
                let kept = self.kept(items, *slots);
                let k = kept.len() / self.item_dim;
                out.extend_from_slice(kept);
                out.resize(start + slots * self.item_dim, 0.0);
                out.extend((0..*slots).map(|i| if i < k { 1.0 } else { 0.0 }));
            }
            _ => {
                return Err(RlError::config(
                    "state.kind",
                    "observation kind does not match the state encoding",
                ));
            }
        }
        debug_assert_eq!(out.len() - start, self.encoded_dim());
        Ok(())
    }

    fn kept<'a>(&self, items: &'a [f32], slots: usize) -> &'a [f32] {
        &items[..items.len().min(slots * self.item_dim)]
    }

    /// The feature extractor in front of the actor's and critics' MLPs.
    pub fn features(&self, vb: VarBuilder) -> CResult<Features> {
        Ok(match &self.cfg {
            StateConfig::DeepSet {
                slots,
                phi_hidden,
                phi_out,
            } => Features::DeepSet {
                phi: Mlp::new(
                    &MlpConfig {
                        input: self.item_dim,
                        hidden: phi_hidden.clone(),
                        output: *phi_out,
                        activation: Activation::Relu,
                    },
                    vb.pp("phi"),
                )?,
                slots: *slots,
                item_dim: self.item_dim,
                out: *phi_out,
            },
            _ => Features::Identity(self.encoded_dim()),
        })
    }
}

/// Encoded rows → the vectors the MLPs see.
#[derive(Debug, Clone)]
pub enum Features {
    /// Rows pass unchanged (flat, zero_pad, s3); the width.
    Identity(usize),
    /// Σ over present slots of φ(slot).
    DeepSet {
        /// φ.
        phi: Mlp,
        /// Slots per row.
        slots: usize,
        /// Values per parcel.
        item_dim: usize,
        /// φ's output width.
        out: usize,
    },
}

impl Features {
    /// The same extractor with its weights cut from the autograd graph (storage shared, so
    /// later updates of the weights show through).
    pub fn detached(&self) -> Self {
        match self {
            Self::Identity(d) => Self::Identity(*d),
            Self::DeepSet {
                phi,
                slots,
                item_dim,
                out,
            } => Self::DeepSet {
                phi: phi.detached(),
                slots: *slots,
                item_dim: *item_dim,
                out: *out,
            },
        }
    }

    /// Output width.
    pub fn dim(&self) -> usize {
        match self {
            Self::Identity(d) => *d,
            Self::DeepSet { out, .. } => *out,
        }
    }
}

impl Module for Features {
    fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        match self {
            Self::Identity(_) => Ok(x.clone()),
            Self::DeepSet {
                phi,
                slots,
                item_dim,
                ..
            } => {
                let b = x.dim(0)?;
                let items = x
                    .narrow(1, 0, slots * item_dim)?
                    .reshape((b * slots, *item_dim))?;
                let mask = x
                    .narrow(1, slots * item_dim, *slots)?
                    .reshape((b, *slots, 1))?;
                let per_item = phi.forward(&items)?.reshape((b, *slots, ()))?;
                per_item.broadcast_mul(&mask)?.sum(D::Minus2)
            }
        }
    }
}
