//! Peg-in-hole insertion (seed 002, "Reinforcement Learning of Insertion Tasks: A Comparison
//! Between Policy Structures"), §4.1 is the specification:
//!
//! - five environments ([`InsertionKind`]): Box2D, LShape2D (the plane: x, y, rotation about
//!   z), Box3D, PandaStick, PandaLShape (SE(3)); clearances 1 mm (5 mm for PandaLShape),
//!   friction μ = 0.4, stiff contacts, gravity off;
//! - the policy acts at 20 Hz with Δx = (Δp, Δr), clipped to ±0.1 m and ±45°, x_DES = x + Δx;
//!   a 240 Hz impedance controller (12 substeps per step) drives the peg toward x_DES;
//! - observation (§4.1.1): peg position (3) + flattened rotation matrix (9) = 12 values;
//! - reward (§4.1.3, eq. 5): [`RewardConfig`]; success at the bottom of the hole within
//!   tolerance; −100 out of bounds;
//! - start regions 𝒯 and 𝒢 (§4.1.4, §5.4): [`StartConfig`];
//! - π_BASE, the linear attractor (§4.2): [`pose::linear_attractor`].
//!
//! Physics: [`planar`] (rapier2d) for the 2D tasks, [`spatial`] (rapier3d) for Box3D, [`arm`]
//! (a rapier3d multibody Franka Panda under operational-space control, [`panda`] for its
//! parameters) for PandaStick and PandaLShape.

/// A rapier world (2D or 3D: the crates' types share their names; `planar` says which) with
/// gravity off and the solver settings of a [`PhysicsConfig`] at `hz`; every backend and
/// the reference scenes start from it.
macro_rules! insertion_world {
    ($physics:expr, $hz:expr, $planar:expr) => {{
        let p: &$crate::insertion::PhysicsConfig = $physics;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        let ip = &mut world.integration_parameters;
        ip.dt = (1.0 / $hz) as f32;
        ip.num_solver_iterations = p.solver_iterations;
        ip.length_unit = p.length_unit_m as f32;
        ip.normalized_prediction_distance = (p.prediction_distance_m / p.length_unit_m) as f32;
        let soft =
            SpringCoefficients::new(p.contact_hz($planar) as f32, p.contact_damping_ratio as f32);
        ip.contact_softness = soft;
        ip.static_contact_softness = soft;
        world
    }};
}

pub mod arm;
pub mod config;
pub mod controllers;
pub mod env;
pub mod geometry;
pub mod panda;
pub mod physics;
pub mod planar;
pub mod pose;
pub mod reference;
pub mod solid;
pub mod spatial;

pub use config::{
    ArmConfig, ControlConfig, HoleCollision, InsertionConfig, InsertionKind, PhysicsConfig, Region,
    RewardConfig, StartConfig,
};
pub use env::{InsertionEnv, InsertionInfo, Outcome};
pub use geometry::{Block, Geometry};
pub use physics::Physics;
pub use pose::Pose;

use serde_json::{Map, Value, json};

use crate::controllers::Controller;
use crate::env::{Env, EnvSpec, Step};
use crate::error::TaskError;
use crate::metrics::{EpisodeRecorder, MetricDef, Returns};
use crate::tables::{PaperColumn, PaperTable, Reported};
use crate::task::Task;
use controllers::{LinearAttractor, ScriptedInsertion};

/// The registry's entry.
pub struct Insertion;

/// The environments, as named scenario variants.
const ENV_NAMES: [&str; 5] = [
    InsertionKind::Box2d.name(),
    InsertionKind::Lshape2d.name(),
    InsertionKind::Box3d.name(),
    InsertionKind::PandaStick.name(),
    InsertionKind::PandaLshape.name(),
];

impl Task for Insertion {
    type Config = InsertionConfig;
    const NAME: &'static str = "insertion";
    const SUMMARY: &'static str =
        "peg-in-hole in 2D, 3D and by a Franka Panda under impedance control (seed 002)";
    /// The environments are scenarios ([`Self::VARIANTS`]); the physics is one.
    const FIDELITIES: &'static [&'static str] = &ENV_NAMES;
    const CONTROLLERS: &'static [&'static str] = &[
        "linear_attractor",
        "scripted",
        "scripted_slide",
        "scripted_funnel",
    ];
    /// Seed 002 Figure 3: success rate and steps to the goal.
    const METRICS: &'static [MetricDef] = &[
        MetricDef::mean(
            "success_rate",
            "Success rate",
            "1",
            true,
            "share of the episodes whose peg reaches the bottom of the hole (seed 002 Fig. 3)",
        ),
        MetricDef::mean(
            "steps_to_goal",
            "Steps to goal",
            "steps",
            false,
            "policy steps of the episode: to the goal when it succeeds, the time limit \
             otherwise (seed 002 Fig. 3)",
        ),
        MetricDef::mean(
            "out_of_bounds",
            "Out of bounds",
            "1",
            false,
            "share of the episodes that end with the peg outside the workspace",
        ),
    ];
    const VARIANTS: &'static [&'static str] = &ENV_NAMES;
    const REPORTS_START: bool = true;

    /// Seed 002 §5.4 Table 1: the success rate from the training region 𝒯 and the
    /// generalisation region 𝒢 per environment, for each policy structure, beside the scripted
    /// controller and the linear attractor (π_BASE of §4.2).
    const TABLES: &'static [PaperTable] = &[PaperTable {
        id: "insertion-generalisation",
        title: "Success rate from 𝒯 and 𝒢 per environment",
        source: "seed 002 §5.4, Table 1",
        metrics: &["success_rate"],
        columns: &[
            PaperColumn::of("Box2D 𝒯", "box2d"),
            PaperColumn {
                label: "Box2D 𝒢",
                scenario: "box2d",
                overrides: &["region=G"],
            },
            PaperColumn::of("LShape2D 𝒯", "lshape2d"),
            PaperColumn {
                label: "LShape2D 𝒢",
                scenario: "lshape2d",
                overrides: &["region=G"],
            },
            PaperColumn::of("Box3D 𝒯", "box3d"),
            PaperColumn {
                label: "Box3D 𝒢",
                scenario: "box3d",
                overrides: &["region=G"],
            },
            PaperColumn::of("PandaStick 𝒯", "panda_stick"),
            PaperColumn {
                label: "PandaStick 𝒢",
                scenario: "panda_stick",
                overrides: &["region=G"],
            },
            PaperColumn::of("PandaLShape 𝒯", "panda_lshape"),
            PaperColumn {
                label: "PandaLShape 𝒢",
                scenario: "panda_lshape",
                overrides: &["region=G"],
            },
        ],
        baselines: &["scripted", "linear_attractor"],
        // Seed 002 Table 1, verbatim (100 epochs of training per setup).
        reported: &[
            Reported {
                label: "MLP",
                metric: "success_rate",
                values: &[
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(0.99),
                    Some(1.00),
                    Some(0.97),
                ],
            },
            Reported {
                label: "residual",
                metric: "success_rate",
                values: &[
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(0.99),
                    Some(1.00),
                    Some(0.98),
                ],
            },
            Reported {
                label: "MSVF",
                metric: "success_rate",
                values: &[
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(1.00),
                    Some(0.97),
                    Some(1.00),
                    Some(0.94),
                ],
            },
        ],
    }];

    fn default_config() -> InsertionConfig {
        InsertionConfig::new(InsertionKind::Box2d, Region::T)
    }

    fn config_from_toml(text: &str) -> Result<InsertionConfig, TaskError> {
        InsertionConfig::from_toml(text)
    }

    fn variant(name: &str) -> Option<InsertionConfig> {
        let kind = InsertionKind::from_name(name).ok()?;
        Some(InsertionConfig::new(kind, Region::T))
    }

    fn build(config: &InsertionConfig, seed: u64) -> Result<Box<dyn Env>, TaskError> {
        Ok(Box::new(InsertionEnv::new(config.clone(), seed)?))
    }

    fn controller(name: &str, cfg: &InsertionConfig) -> Option<Box<dyn Controller>> {
        Some(match name {
            "linear_attractor" => Box::new(LinearAttractor::new(cfg)),
            "scripted" => Box::new(ScriptedInsertion::new(cfg)),
            "scripted_slide" => Box::new(ScriptedInsertion::new(cfg).sliding(1.0)),
            "scripted_funnel" => Box::new(ScriptedInsertion::new(cfg).sliding(1.0).funnel()),
            _ => return None,
        })
    }

    fn recorder(_spec: &EnvSpec) -> Box<dyn EpisodeRecorder> {
        Box::new(InsertionMetrics::new())
    }

    fn labels(cfg: &InsertionConfig) -> Vec<(&'static str, String)> {
        vec![
            ("env", cfg.env.name().to_string()),
            ("region", cfg.region.name().to_string()),
        ]
    }
}

/// Task metrics of insertion rollouts (seed 002 Figure 3: success rate and steps to goal).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InsertionMetrics {
    returns: Returns,
    successes: u64,
    out_of_bounds: u64,
    steps_to_goal: u64,
    episode_steps: u64,
}

/// The summary of [`InsertionMetrics`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InsertionSummary {
    /// Finished episodes.
    pub episodes: u64,
    /// Fraction of episodes that reached the goal.
    pub success_rate: f64,
    /// Mean policy steps to the goal over the successful episodes (`None` without any).
    pub mean_steps_to_goal: Option<f64>,
    /// Episodes that ended out of bounds.
    pub out_of_bounds: u64,
    /// Policy steps taken.
    pub steps: u64,
    /// Mean episode return.
    pub mean_return: f64,
}

impl InsertionMetrics {
    /// Empty.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one step.
    pub fn record(&mut self, step: &Step) {
        self.returns.record(step);
        self.episode_steps += 1;
        if step.done() {
            let outcome = step.info.task.insertion().copied().unwrap_or_default();
            if outcome.goal_reached {
                self.successes += 1;
                self.steps_to_goal += self.episode_steps;
            }
            if outcome.out_of_bounds {
                self.out_of_bounds += 1;
            }
            self.episode_steps = 0;
        }
    }

    /// Rates and means so far.
    pub fn summary(&self) -> InsertionSummary {
        let r = &self.returns;
        let n = r.episodes.max(1) as f64;
        InsertionSummary {
            episodes: r.episodes,
            success_rate: self.successes as f64 / n,
            mean_steps_to_goal: (self.successes > 0)
                .then(|| self.steps_to_goal as f64 / self.successes as f64),
            out_of_bounds: self.out_of_bounds,
            steps: r.steps,
            mean_return: r.return_sum / n,
        }
    }
}

impl EpisodeRecorder for InsertionMetrics {
    fn record(&mut self, step: &Step) {
        InsertionMetrics::record(self, step);
    }

    /// Per episode: whether it succeeded, whether it left the workspace, and its length
    /// (steps to the goal when it succeeded, the time limit otherwise); means over several.
    fn values(&self) -> Vec<(&'static str, f64)> {
        let r = &self.returns;
        let n = r.episodes.max(1) as f64;
        vec![
            ("success_rate", self.successes as f64 / n),
            ("steps_to_goal", r.steps as f64 / n),
            ("out_of_bounds", self.out_of_bounds as f64 / n),
        ]
    }

    fn summary(&self) -> Map<String, Value> {
        let s = InsertionMetrics::summary(self);
        let v = json!({
            "episodes": s.episodes,
            "steps": s.steps,
            "success_rate": s.success_rate,
            "mean_steps_to_goal": s.mean_steps_to_goal,
            "out_of_bounds": s.out_of_bounds,
            "mean_return": s.mean_return,
        });
        v.as_object().cloned().unwrap_or_default()
    }
}
