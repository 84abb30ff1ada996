//! Starts along a controller's trajectory: an env wrapper that begins a fraction of its
//! episodes not at the scenario's start but a few steps into a baseline controller's rollout
//! from it (ours; the papers are silent on it).
//!
//! This is "reset to demonstration states" (Nair et al. 2018, *Overcoming Exploration in
//! Reinforcement Learning with Demonstrations*, §4; Salimans & Chen 2018, *Learning
//! Montezuma's Revenge from a Single Demonstration*): a learner that only ever starts above
//! the hole rarely sees the states inside it, so its value function knows nothing of them and
//! a local optimum on the rim (LShape2D) holds. Starting some episodes part-way along the
//! scripted insertion shows the learner those states from the first update. Only training
//! envs are wrapped: evaluation keeps the scenario's own starts.
//!
//! On `reset(seed)` the wrapper resets the inner env with `seed` and, with probability
//! `fraction` (drawn from a generator seeded by `seed`), rolls the controller (built afresh
//! from `seed`, so a stochastic one repeats too) for up to `max_steps` steps, stopping one step
//! before any end of the episode. It then resets with `seed` again and replays the first k of
//! those actions, k uniform in 1..=L for a rollout of L steps (L = 0 keeps the plain start).
//! One seed still gives one trajectory bit for bit, so [`crate::VecEnv::restore`] rebuilds a
//! wrapped env exactly. The replayed steps count toward the inner env's time limit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controllers::make_controller;
use crate::env::{Env, EnvSpec, Observation, ParcelWorld, Step};
use crate::error::TaskError;
use crate::render::Scene;
use crate::task::Scenario;

/// Which controller to start along, how often, and how far into its rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerStartsConfig {
    /// A controller of `actuate rollout --controller` for the task (insertion: `scripted`).
    pub controller: String,
    /// Probability that an episode starts along the controller's rollout (ours: 0.5).
    #[serde(default = "half")]
    pub fraction: f64,
    /// Longest rollout to start from, steps (ours: 100, an insertion episode's limit).
    #[serde(default = "hundred")]
    pub max_steps: u32,
}

fn half() -> f64 {
    0.5
}
fn hundred() -> u32 {
    100
}

impl ControllerStartsConfig {
    /// Refuses values that cannot run, naming the key under `prefix` (e.g.
    /// `env.controller_starts`).
    pub fn validate(&self, scenario: &Scenario, prefix: &str) -> Result<(), TaskError> {
        if !(0.0..=1.0).contains(&self.fraction) {
            return Err(TaskError::invalid(
                format!("{prefix}.fraction"),
                format!("{} is not a probability in [0, 1]", self.fraction),
            ));
        }
        if self.max_steps == 0 {
            return Err(TaskError::invalid(
                format!("{prefix}.max_steps"),
                "need at least 1",
            ));
        }
        let spec = scenario.build(0)?.spec().clone();
        make_controller(&self.controller, scenario, &spec, 0).map_err(|e| match e {
            TaskError::UnknownName {
                value, expected, ..
            } => TaskError::UnknownName {
                field: format!("{prefix}.controller"),
                value,
                expected,
            },
            e => e,
        })?;
        Ok(())
    }
}

/// An env whose episodes start, with probability `fraction`, along a controller's rollout
/// (module docs).
pub struct ControllerStarts {
    inner: Box<dyn Env>,
    scenario: Scenario,
    cfg: ControllerStartsConfig,
    actions: Vec<f32>,
    step: Step,
    obs: Observation,
    offset: u32,
}

/// Mixed into the episode seed for the wrapper's own draws, so they are apart from the
/// inner env's.
const DRAW_SALT: u64 = 0x57A2_7500_C0DE_0001;

impl ControllerStarts {
    /// Wraps `inner`, an env of `scenario`; the configuration is checked first.
    pub fn new(
        inner: Box<dyn Env>,
        scenario: &Scenario,
        cfg: ControllerStartsConfig,
    ) -> Result<Self, TaskError> {
        cfg.validate(scenario, "controller_starts")?;
        let obs = Observation::Vector(Vec::new());
        Ok(Self {
            inner,
            scenario: scenario.clone(),
            cfg,
            actions: Vec::new(),
            step: Step::empty(),
            obs,
            offset: 0,
        })
    }

    /// Steps of the controller the current episode started after (0: the scenario's start).
    pub fn offset(&self) -> u32 {
        self.offset
    }

    /// Rolls the controller from the state `reset(seed)` gives, recording its actions, up to
    /// `max_steps` or one step before the episode would end; returns how many it kept.
    fn record(&mut self, seed: u64) -> Result<usize, TaskError> {
        let spec = self.inner.spec().clone();
        let dim = spec.action.dim();
        let mut controller = make_controller(&self.cfg.controller, &self.scenario, &spec, seed)?;
        self.actions.clear();
        let mut a = vec![0f32; dim];
        self.inner.observe_into(&mut self.obs);
        for _ in 0..self.cfg.max_steps {
            controller.act(&self.obs, &mut a);
            self.inner.step_into(&a, &mut self.step)?;
            if self.step.done() {
                break;
            }
            self.actions.extend_from_slice(&a);
            self.obs.clone_from(&self.step.obs);
        }
        Ok(self.actions.len() / dim.max(1))
    }
}

impl Env for ControllerStarts {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn reset(&mut self, seed: u64) -> Observation {
        let first = self.inner.reset(seed);
        self.offset = 0;
        let mut draw = ChaCha8Rng::seed_from_u64(seed ^ DRAW_SALT);
        if !draw.random_bool(self.cfg.fraction) {
            return first;
        }
        // A controller that fails to act (it should not) leaves the plain start.
        let kept = self.record(seed).unwrap_or_default();
        let fresh = self.inner.reset(seed);
        if kept == 0 {
            return fresh;
        }
        let k = draw.random_range(1..=kept);
        let dim = self.inner.spec().action.dim();
        for a in self.actions[..k * dim].chunks(dim) {
            if self.inner.step_into(a, &mut self.step).is_err() {
                return self.inner.reset(seed);
            }
        }
        self.offset = k as u32;
        self.step.obs.clone()
    }

    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError> {
        self.inner.step_into(action, out)
    }

    fn observe_into(&self, out: &mut Observation) {
        self.inner.observe_into(out)
    }

    fn parcel_world(&self) -> Option<&dyn ParcelWorld> {
        self.inner.parcel_world()
    }

    fn scene(&mut self) -> Scene<'_> {
        self.inner.scene()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::{InsertionConfig, InsertionKind, Region};

    fn lshape() -> Scenario {
        Scenario::Insertion(InsertionConfig::new(InsertionKind::Lshape2d, Region::T))
    }

    fn wrapped(fraction: f64) -> ControllerStarts {
        let s = lshape();
        let cfg = ControllerStartsConfig {
            controller: "scripted".into(),
            fraction,
            max_steps: 100,
        };
        ControllerStarts::new(s.build(0).unwrap(), &s, cfg).unwrap()
    }

    fn up(obs: &Observation) -> f32 {
        obs.values()[1]
    }

    #[test]
    fn fraction_zero_is_the_inner_env() {
        let mut w = wrapped(0.0);
        let mut plain = lshape().build(0).unwrap();
        for seed in 0..20 {
            assert_eq!(w.reset(seed), plain.reset(seed), "seed {seed}");
            assert_eq!(w.offset(), 0);
            let a = [0.01, -0.02, 0.05];
            assert_eq!(w.step(&a).unwrap(), plain.step(&a).unwrap());
        }
    }

    /// A start k steps in is exactly the state the controller reaches in k steps from the
    /// scenario's start of the same seed, and it is not an end of the episode.
    #[test]
    fn a_start_is_the_controllers_state_after_its_offset() {
        let s = lshape();
        let mut w = wrapped(1.0);
        let mut plain = s.build(0).unwrap();
        let spec = plain.spec().clone();
        let mut moved = 0;
        for seed in 0..12 {
            let start = w.reset(seed);
            assert_eq!(w.reset(seed), start, "seed {seed}: one seed, one start");
            let k = w.offset();
            let mut obs = plain.reset(seed);
            let mut ctrl = make_controller("scripted", &s, &spec, seed).unwrap();
            let mut a = [0f32; 3];
            for _ in 0..k {
                ctrl.act(&obs, &mut a);
                let step = plain.step(&a).unwrap();
                assert!(!step.done(), "seed {seed}: a start past the episode's end");
                obs = step.obs;
            }
            assert_eq!(start, obs, "seed {seed}, offset {k}");
            moved += usize::from(k > 0);
            // The wrapped env goes on like the inner one from there.
            let a = [0.0, -0.01, 0.0];
            assert_eq!(w.step(&a).unwrap(), plain.step(&a).unwrap());
        }
        assert_eq!(
            moved, 12,
            "every scripted LShape2D rollout has steps to start from"
        );
    }

    /// Starts spread along the whole insertion: some above the opening, some inside it.
    #[test]
    fn starts_cover_the_way_into_the_hole() {
        let mut w = wrapped(1.0);
        let g = crate::insertion::Geometry::new(InsertionKind::Lshape2d, 0.001);
        let rim = (g.top + g.peg_below) as f32;
        let ups: Vec<f32> = (0..60).map(|seed| up(&w.reset(seed))).collect();
        let inside = ups.iter().filter(|&&y| y < rim - 0.005).count();
        let above = ups.iter().filter(|&&y| y > rim + 0.005).count();
        assert!(
            inside >= 10 && above >= 10,
            "inside {inside}, above {above}"
        );
    }

    #[test]
    fn half_the_episodes_start_along_the_controller() {
        let mut w = wrapped(0.5);
        let along = (0..400)
            .filter(|&seed| {
                w.reset(seed);
                w.offset() > 0
            })
            .count();
        assert!((160..=240).contains(&along), "{along} of 400");
    }

    #[test]
    fn bad_settings_are_refused_by_key() {
        let s = lshape();
        let ok = ControllerStartsConfig {
            controller: "scripted".into(),
            fraction: 0.5,
            max_steps: 10,
        };
        let refused = |cfg: ControllerStartsConfig| {
            ControllerStarts::new(s.build(0).unwrap(), &s, cfg)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        for (cfg, key) in [
            (
                ControllerStartsConfig {
                    fraction: 1.5,
                    ..ok.clone()
                },
                "controller_starts.fraction",
            ),
            (
                ControllerStartsConfig {
                    fraction: f64::NAN,
                    ..ok.clone()
                },
                "controller_starts.fraction",
            ),
            (
                ControllerStartsConfig {
                    max_steps: 0,
                    ..ok.clone()
                },
                "controller_starts.max_steps",
            ),
            (
                ControllerStartsConfig {
                    controller: "greedy".into(),
                    ..ok.clone()
                },
                "controller_starts.controller",
            ),
        ] {
            let msg = refused(cfg);
            assert!(msg.contains(key), "{msg}");
        }
    }
}
