//! Baseline controllers, no learning: the floor learners must beat and the proof that the
//! tasks are solvable. Each acts on the observation alone (plus the scenario's geometry), so it
//! can run against a real line fed by the vision service.
//!
//! - the tasks' own: singulation's `greedy` ([`crate::singulation::greedy`]), sorting's
//!   `heuristic` ([`crate::sorting::heuristic`]), insertion's `linear_attractor`, `scripted`,
//!   `scripted_slide` and `scripted_funnel` ([`crate::insertion::controllers`]), each built by
//!   its task's registry entry;
//! - `random`: uniform in the action box (seeded); `zero`: all zeros.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{EnvSpec, Observation};
use crate::error::TaskError;
use crate::task::{Scenario, TaskKind};

/// A policy without learning.
pub trait Controller: Send {
    /// Writes the action for `obs` into `out` (length = action dim).
    fn act(&mut self, obs: &Observation, out: &mut [f32]);
}

/// The controllers every task has.
pub const GENERIC: [&str; 2] = ["random", "zero"];

/// Names of the controllers that exist for `task` (its own, then `random` and `zero`).
pub fn controller_names(task: TaskKind) -> Vec<&'static str> {
    task.controllers()
}

/// Builds the controller `name` for a scenario; an unknown name is refused naming the field
/// `controller` and the task's controllers.
pub fn make_controller(
    name: &str,
    scenario: &Scenario,
    spec: &EnvSpec,
    seed: u64,
) -> Result<Box<dyn Controller>, TaskError> {
    Ok(match name {
        "zero" => Box::new(Zero),
        "random" => Box::new(Random {
            rng: ChaCha8Rng::seed_from_u64(seed),
            low: spec.action.low.clone(),
            high: spec.action.high.clone(),
        }),
        own => scenario
            .own_controller(own)
            .ok_or_else(|| TaskError::UnknownName {
                field: "controller".into(),
                value: name.into(),
                expected: scenario.kind().controllers().join(", "),
            })?,
    })
}

/// All zeros.
pub struct Zero;

impl Controller for Zero {
    fn act(&mut self, _: &Observation, out: &mut [f32]) {
        out.fill(0.0);
    }
}

/// Uniform random actions.
pub struct Random {
    rng: ChaCha8Rng,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl Controller for Random {
    fn act(&mut self, _: &Observation, out: &mut [f32]) {
        for ((o, &lo), &hi) in out.iter_mut().zip(&self.low).zip(&self.high) {
            *o = lo + (hi - lo) * self.rng.random::<f32>();
        }
    }
}
