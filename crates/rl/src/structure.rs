//! Policy structures of seed 002 (§3.2, §3.3, §4.3): the mean of the policy's Gaussian as
//!
//! - `mlp`: μ = π_θ(x), the unstructured baseline;
//! - `residual`: μ = π_BASE(x) + λ·π_θ(x) (Silver et al. 2018; §3.2), π_BASE the linear
//!   attractor of §4.2 — a constant of θ, so ∇_θ μ = λ·∇_θ π_θ;
//! - `msvf`: μ = the manifold stable vector field's Δx ([`crate::msvf`]).
//!
//! `residual` and `msvf` read the insertion observation itself (goal-frame pose, §4.1.1), so
//! they need the flat state and no observation normalisation (§4.1.1: "no further scaling of
//! the observations is needed").

use actuate_tasks::insertion::ControlConfig;
use actuate_tasks::insertion::Pose;
use actuate_tasks::insertion::pose::toward;
use actuate_tasks::{EnvSpec, ObservationSpace};
use candle_core::{Device, Module, Tensor};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::msvf::{Msvf, MsvfConfig, chart_to_action, tangent_of_observation};
use crate::nets::{Mlp, MlpConfig};

/// Which structure the policy mean has.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StructureConfig {
    /// μ = π_θ(x).
    #[default]
    Mlp,
    /// μ = π_BASE(x) + λ·π_θ(x).
    Residual {
        /// λ, the weight of the learned correction (ours: 1; §3.2 gives none).
        #[serde(default = "one")]
        lambda: f64,
    },
    /// μ = the MSVF's Δx.
    Msvf(MsvfConfig),
}

fn one() -> f64 {
    1.0
}

impl StructureConfig {
    /// The name in configs.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Mlp => "mlp",
            Self::Residual { .. } => "residual",
            Self::Msvf(_) => "msvf",
        }
    }

    /// Checks the values and that the env fits, naming the key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        match self {
            Self::Mlp => Ok(()),
            Self::Residual { lambda } => {
                if lambda.is_finite() && *lambda >= 0.0 {
                    Ok(())
                } else {
                    Err(RlError::config(
                        format!("{prefix}.lambda"),
                        format!("must be ≥ 0, got {lambda}"),
                    ))
                }
            }
            Self::Msvf(c) => c.validate(prefix).map_err(|(k, m)| RlError::config(k, m)),
        }
    }
}

/// The insertion layout a structured policy needs: planar (3 actions) or spatial (6), and
/// the action limits of §4.1.2 (for π_BASE's clipping).
#[derive(Debug, Clone, PartialEq)]
pub struct InsertionLayout {
    /// x–y plane (action (Δx, Δy, Δθ)) or space (Δp, Δr).
    pub planar: bool,
    control: ControlConfig,
}

impl InsertionLayout {
    /// The layout of `spec`, or an error naming `key` when the env is not an insertion task.
    pub fn of(spec: &EnvSpec, key: &str) -> Result<Self> {
        let obs_ok = matches!(&spec.observation, ObservationSpace::Box(b) if b.dim() == 12);
        let a = spec.action.dim();
        if spec.task != "insertion" || !obs_ok || !(a == 3 || a == 6) {
            return Err(RlError::config(
                key,
                format!(
                    "needs an insertion task (pose observation of 12, 3 or 6 actions), not {}",
                    spec.task
                ),
            ));
        }
        let control = ControlConfig {
            max_delta_m: spec.action.high[0] as f64,
            max_delta_rad: spec.action.high[a - 1] as f64,
            ..ControlConfig::default()
        };
        Ok(Self {
            planar: a == 3,
            control,
        })
    }

    /// Actions (and tangent dimensions): 3 in the plane, 6 in space.
    pub fn dim(&self) -> usize {
        if self.planar { 3 } else { 6 }
    }

    /// π_BASE for every row of `obs` (`[n, 12]` host rows): `[n, act_dim]`.
    pub fn base_actions(&self, rows: &[f32]) -> Vec<f32> {
        let dim = self.dim();
        let mut out = vec![0.0f32; rows.len() / 12 * dim];
        for (row, o) in rows.chunks_exact(12).zip(out.chunks_exact_mut(dim)) {
            let pose = Pose::from_observation(row);
            toward(&pose, &Pose::goal(), self.planar, &self.control, o);
        }
        out
    }
}

/// The policy mean μ(x) of one structure.
pub enum Actor {
    /// μ = π_θ(f(x)).
    Mlp(Mlp),
    /// μ = π_BASE(x) + λ·π_θ(f(x)).
    Residual {
        /// π_θ.
        mlp: Mlp,
        /// λ.
        lambda: f64,
        /// Where π_BASE comes from.
        layout: InsertionLayout,
    },
    /// μ = the MSVF's Δx, mapped from the chart to the action.
    Msvf {
        /// H_θ and S_ψ.
        msvf: Msvf,
        /// Planar or spatial.
        layout: InsertionLayout,
    },
}

impl Actor {
    /// The actor for `cfg` under `vb` (`pi.*` for the MLPs, `pi.msvf.*` for the MSVF).
    pub fn new(
        cfg: &StructureConfig,
        mlp: &MlpConfig,
        spec: &EnvSpec,
        key: &str,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(match cfg {
            StructureConfig::Mlp => Self::Mlp(Mlp::new(mlp, vb)?),
            StructureConfig::Residual { lambda } => Self::Residual {
                mlp: Mlp::new(mlp, vb)?,
                lambda: *lambda,
                layout: InsertionLayout::of(spec, key)?,
            },
            StructureConfig::Msvf(c) => {
                let layout = InsertionLayout::of(spec, key)?;
                Self::Msvf {
                    msvf: Msvf::new(c, layout.dim(), vb.pp("msvf"))?,
                    layout,
                }
            }
        })
    }

    /// μ `[B, act_dim]` from the features `f` and the observation rows `obs` (the same
    /// batch; `obs` is the raw goal-frame pose for the structured policies).
    pub fn mean(&self, f: &Tensor, obs: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Self::Mlp(m) => m.forward(f),
            Self::Residual {
                mlp,
                lambda,
                layout,
            } => {
                let rows = obs.flatten_all()?.to_vec1::<f32>()?;
                let base = layout.base_actions(&rows);
                let base = Tensor::from_vec(base, (obs.dim(0)?, layout.dim()), &Device::Cpu)?;
                base + (mlp.forward(f)? * *lambda)?
            }
            Self::Msvf { msvf, layout } => {
                let rows = obs.flatten_all()?.to_vec1::<f32>()?;
                let n = obs.dim(0)?;
                // One log map per row, for the MSVF's input and for its chart-to-action map.
                let tangent: Vec<f64> = rows
                    .chunks_exact(12)
                    .flat_map(|r| tangent_of_observation(r, layout.planar))
                    .collect();
                let d = msvf.dim();
                let x = Tensor::from_vec(tangent.clone(), (n, d), &Device::Cpu)?
                    .to_dtype(msvf.dtype())?;
                let out = msvf.forward(&x)?;
                let chart = chart_to_action(&tangent, d, out.delta.dtype())?;
                chart.matmul(&out.delta.unsqueeze(2)?)?.squeeze(2)
            }
        }
    }

    /// The structure's own loss term (MSVF: c·L_FCL), if any.
    pub fn aux_loss(&self) -> candle_core::Result<Option<Tensor>> {
        match self {
            Self::Msvf { msvf, .. } => {
                Ok(Some((msvf.fix_center_loss()? * msvf.config().fcl_coef)?))
            }
            _ => Ok(None),
        }
    }

    /// The MSVF, if this is one.
    pub fn msvf(&self) -> Option<&Msvf> {
        match self {
            Self::Msvf { msvf, .. } => Some(msvf),
            _ => None,
        }
    }
}
