//! Policy structures of seed 002 (§3.2, §3.3, §4.3): the mean of the policy's Gaussian as
//!
//! - `mlp`: μ = π_θ(x), the unstructured baseline;
//! - `residual`: μ = π_BASE(x) + λ·π_θ(x) (Silver et al. 2018; §3.2), π_BASE the linear
//!   attractor of §4.2 — a constant of θ, so ∇_θ μ = λ·∇_θ π_θ. Outside insertion, π_BASE is
//!   any deterministic baseline controller of the task (`base = "heuristic"` for sorting):
//!   residual policy learning over the floor the learner must beat;
//! - `msvf`: μ = the manifold stable vector field's Δx ([`crate::msvf`]).
//!
//! `residual` and `msvf` read the observation itself (for insertion the goal-frame pose,
//! §4.1.1), so they need the flat state and no observation normalisation (§4.1.1: "no further
//! scaling of the observations is needed").

use std::sync::Mutex;

use actuate_tasks::controllers::{Controller, controller_names, make_controller};
use actuate_tasks::insertion::ControlConfig;
use actuate_tasks::insertion::Pose;
use actuate_tasks::insertion::pose::toward;
use actuate_tasks::{EnvSpec, Observation, ObservationSpace, Scenario, TaskKind};
use candle_core::{Device, Module, Tensor};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

use crate::error::{Result, RlError};
use crate::msvf::{FixCenter, Msvf, MsvfConfig, chart_to_action, tangent_of_observation};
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
        /// π_BASE: a deterministic controller of the task (`actuate rollout --controller`
        /// names); none means insertion's linear attractor (§4.2).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        base: Option<String>,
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
            Self::Residual { lambda, base } => {
                if !(lambda.is_finite() && *lambda >= 0.0) {
                    return Err(RlError::config(
                        format!("{prefix}.lambda"),
                        format!("must be ≥ 0, got {lambda}"),
                    ));
                }
                match base.as_deref() {
                    Some("random") => Err(RlError::config(
                        format!("{prefix}.base"),
                        "must be a deterministic controller, not `random`",
                    )),
                    _ => Ok(()),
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
        if spec.task != TaskKind::Insertion || !obs_ok || !(a == 3 || a == 6) {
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

/// π_BASE of the residual structure, a function of the raw observation.
pub enum BasePolicy {
    /// Insertion's linear attractor (§4.2), limits from the action box.
    Attractor(InsertionLayout),
    /// A baseline controller of the task ([`actuate_tasks::controllers`]); the lock only
    /// guards its scratch buffers (a controller acts with `&mut self`).
    Controller {
        /// Its name, for messages.
        name: String,
        /// The structure's config key (`ppo.structure`, `sac.structure`).
        key: String,
        /// The controller.
        controller: Mutex<Box<dyn Controller>>,
        /// Observation values per row when the task observes a vector; `None` for a set
        /// (the rows are then an encoding, and π_BASE needs the observations themselves).
        obs_dim: Option<usize>,
        /// Action values per row.
        act_dim: usize,
    },
}

impl BasePolicy {
    /// The base `name` (none: the linear attractor) for envs of `scenario` with `spec`; errors
    /// name `key` (the structure's config key).
    pub fn new(name: Option<&str>, scenario: &Scenario, spec: &EnvSpec, key: &str) -> Result<Self> {
        let Some(name) = name else {
            return Ok(Self::Attractor(InsertionLayout::of(spec, key)?));
        };
        let controller = make_controller(name, scenario, spec, 0).map_err(|_| {
            let names = controller_names(scenario.kind());
            let deterministic: Vec<&str> = names.into_iter().filter(|n| *n != "random").collect();
            RlError::config(
                format!("{key}.base"),
                format!(
                    "unknown controller `{name}` for {} (expected one of: {})",
                    spec.task,
                    deterministic.join(", ")
                ),
            )
        })?;
        Ok(Self::Controller {
            name: name.to_string(),
            key: key.to_string(),
            controller: Mutex::new(controller),
            obs_dim: match &spec.observation {
                ObservationSpace::Box(b) => Some(b.dim()),
                ObservationSpace::Set { .. } => None,
            },
            act_dim: spec.action.dim(),
        })
    }

    /// Whether π_BASE can be read off the encoded rows (the task observes a vector, taken as
    /// it is), or needs the observations ([`actions_of`](Self::actions_of)).
    pub fn reads_rows(&self) -> bool {
        !matches!(self, Self::Controller { obs_dim: None, .. })
    }

    /// π_BASE of every row of `rows` (raw vector observations, one after another): `act_dim`
    /// values per row. For a task observing a set, use [`actions_of`](Self::actions_of).
    pub fn actions(&self, rows: &[f32]) -> Result<Vec<f32>> {
        match self {
            Self::Attractor(layout) => Ok(layout.base_actions(rows)),
            Self::Controller {
                obs_dim: Some(d), ..
            } => {
                let obs: Vec<Observation> = rows
                    .chunks_exact(*d)
                    .map(|r| Observation::Vector(r.to_vec()))
                    .collect();
                Ok(self.actions_of(&obs))
            }
            Self::Controller { name, key, .. } => Err(RlError::config(
                format!("{key}.base"),
                format!("`{name}` reads the task's set observation, not its encoding"),
            )),
        }
    }

    /// π_BASE of each observation: `act_dim` values each.
    pub fn actions_of(&self, obs: &[Observation]) -> Vec<f32> {
        match self {
            Self::Attractor(layout) => {
                let rows: Vec<f32> = obs
                    .iter()
                    .flat_map(|o| o.values().iter().copied())
                    .collect();
                layout.base_actions(&rows)
            }
            Self::Controller {
                controller,
                act_dim,
                ..
            } => {
                let mut c = controller.lock().unwrap_or_else(|e| e.into_inner());
                let mut out = vec![0.0f32; obs.len() * act_dim];
                for (o, a) in obs.iter().zip(out.chunks_exact_mut(*act_dim)) {
                    c.act(o, a);
                }
                out
            }
        }
    }

    /// Action values per row.
    pub fn dim(&self) -> usize {
        match self {
            Self::Attractor(layout) => layout.dim(),
            Self::Controller { act_dim, .. } => *act_dim,
        }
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
        /// π_BASE.
        base: BasePolicy,
    },
    /// μ = the MSVF's Δx, mapped from the chart to the action.
    Msvf {
        /// H_θ and S_ψ (boxed: far larger than the other variants).
        msvf: Box<Msvf>,
        /// Planar or spatial.
        layout: InsertionLayout,
    },
}

impl Actor {
    /// The actor for `cfg` under `vb` (`pi.*` for the MLPs, `pi.msvf.*` for the MSVF), for
    /// envs of `scenario` with `spec`.
    pub fn new(
        cfg: &StructureConfig,
        mlp: &MlpConfig,
        (scenario, spec): (&Scenario, &EnvSpec),
        key: &str,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(match cfg {
            StructureConfig::Mlp => Self::Mlp(Mlp::new(mlp, vb)?),
            StructureConfig::Residual { lambda, base } => {
                let base = BasePolicy::new(base.as_deref(), scenario, spec, key)?;
                if !base.reads_rows() {
                    // The mean is recomputed from stored rows in every minibatch.
                    return Err(RlError::config(
                        format!("{key}.base"),
                        format!(
                            "this structure needs a task observing a vector; {} observes a \
                             set (SAC's residual supports it)",
                            spec.task
                        ),
                    ));
                }
                Self::Residual {
                    mlp: Mlp::new(mlp, vb)?,
                    lambda: *lambda,
                    base,
                }
            }
            StructureConfig::Msvf(c) => {
                let layout = InsertionLayout::of(spec, key)?;
                c.check_dim(layout.dim(), key)?;
                Self::Msvf {
                    msvf: Box::new(Msvf::new(c, layout.dim(), vb.pp("msvf"))?),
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
            Self::Residual { mlp, lambda, base } => {
                let rows = obs.flatten_all()?.to_vec1::<f32>()?;
                let a = base
                    .actions(&rows)
                    .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                let base = Tensor::from_vec(a, (obs.dim(0)?, base.dim()), &Device::Cpu)?;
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
            Self::Msvf { msvf, .. } if msvf.config().fix_center == FixCenter::Loss => {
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
