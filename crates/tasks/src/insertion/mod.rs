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
pub use env::{InsertionEnv, Outcome};
pub use geometry::{Block, Geometry};
pub use physics::Physics;
pub use pose::Pose;

use crate::env::Step;

/// Task metrics of insertion rollouts (seed 002 Figure 3: success rate and steps to goal).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InsertionMetrics {
    episodes: u64,
    successes: u64,
    out_of_bounds: u64,
    steps_to_goal: u64,
    steps: u64,
    episode_steps: u64,
    returns: f64,
    episode_return: f64,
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
        self.steps += 1;
        self.episode_steps += 1;
        self.episode_return += step.reward as f64;
        if step.done() {
            self.episodes += 1;
            if step.info.goal_reached {
                self.successes += 1;
                self.steps_to_goal += self.episode_steps;
            }
            if step.info.out_of_bounds {
                self.out_of_bounds += 1;
            }
            self.returns += self.episode_return;
            self.episode_steps = 0;
            self.episode_return = 0.0;
        }
    }

    /// Rates and means so far.
    pub fn summary(&self) -> InsertionSummary {
        let n = self.episodes.max(1) as f64;
        InsertionSummary {
            episodes: self.episodes,
            success_rate: self.successes as f64 / n,
            mean_steps_to_goal: (self.successes > 0)
                .then(|| self.steps_to_goal as f64 / self.successes as f64),
            out_of_bounds: self.out_of_bounds,
            steps: self.steps,
            mean_return: self.returns / n,
        }
    }
}
