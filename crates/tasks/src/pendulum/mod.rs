//! Pendulum, identical to Gymnasium's `Pendulum-v1` (gymnasium/envs/classic_control/
//! pendulum.py): the yardstick the RL algorithms are checked on against Stable-Baselines3.
//!
//! State (θ, θ̇), θ = 0 upright. Dynamics, explicit Euler with dt = 0.05 s:
//!
//! θ̇ ← clip(θ̇ + (3g/(2l)·sin θ + 3/(m·l²)·u)·dt, −8, 8),  θ ← θ + θ̇·dt
//!
//! with u = clip(u, −2, 2), g = 10, m = l = 1. Reward −(norm(θ)² + 0.1·θ̇² + 0.001·u²) with
//! norm(θ) the angle in [−π, π) and θ̇, u *before* the update (as Gymnasium computes it).
//! Observation [cos θ, sin θ, θ̇]. Start: θ ~ U(−π, π), θ̇ ~ U(−1, 1). Never terminates;
//! truncated after 200 steps (Gymnasium's `TimeLimit`). Gymnasium computes in float64; so do
//! we, emitting float32 like its observation space.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::{BoxSpace, Env, EnvSpec, Mirror, Observation, ObservationSpace, Step};
use crate::error::TaskError;
use crate::metrics::{EpisodeRecorder, MetricDef, ReturnRecorder};
use crate::render::Scene;
use crate::scenario::check_range;
use crate::task::{Task, TaskKind};

/// The registry's entry (`task.rs`): the smallest a task can be, with no controllers of its
/// own and no metrics beyond the return.
pub struct Pendulum;

impl Task for Pendulum {
    type Config = PendulumConfig;
    const NAME: &'static str = "pendulum";
    const SUMMARY: &'static str = "Gymnasium's Pendulum-v1 swing-up, the learners' yardstick";
    const FIDELITIES: &'static [&'static str] = &["gymnasium-v1"];
    const CONTROLLERS: &'static [&'static str] = &[];
    const METRICS: &'static [MetricDef] = &[];

    fn default_config() -> PendulumConfig {
        PendulumConfig::default()
    }

    fn config_from_toml(text: &str) -> Result<PendulumConfig, TaskError> {
        PendulumConfig::from_toml(text)
    }

    fn build(config: &PendulumConfig, seed: u64) -> Result<Box<dyn Env>, TaskError> {
        Ok(Box::new(PendulumEnv::new(config.clone(), seed)?))
    }

    fn recorder(_spec: &EnvSpec) -> Box<dyn EpisodeRecorder> {
        Box::new(ReturnRecorder::default())
    }
}

/// Pendulum parameters; the defaults are `Pendulum-v1`'s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PendulumConfig {
    /// Must be `"pendulum"`.
    pub task: String,
    /// Gravity, m/s² (Gymnasium: `g=10.0`).
    pub g: f64,
    /// Mass, kg (1).
    pub mass_kg: f64,
    /// Length, m (1).
    pub length_m: f64,
    /// Largest |θ̇|, rad/s (8).
    pub max_speed_radps: f64,
    /// Largest |u|, N·m (2).
    pub max_torque_nm: f64,
    /// Step, s (0.05).
    pub dt_s: f64,
    /// Steps per episode (Gymnasium's registration: 200).
    pub max_episode_steps: u32,
}

impl Default for PendulumConfig {
    fn default() -> Self {
        Self {
            task: Pendulum::NAME.into(),
            g: 10.0,
            mass_kg: 1.0,
            length_m: 1.0,
            max_speed_radps: 8.0,
            max_torque_nm: 2.0,
            dt_s: 0.05,
            max_episode_steps: 200,
        }
    }
}

impl PendulumConfig {
    /// Parses and checks a scenario file.
    pub fn from_toml(text: &str) -> Result<Self, TaskError> {
        let cfg: Self = crate::scenario::parse(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value, naming the key of the first bad one.
    pub fn validate(&self) -> Result<(), TaskError> {
        if self.task != Pendulum::NAME {
            return Err(TaskError::scenario(
                "task",
                format!("expected {:?}, got {:?}", Pendulum::NAME, self.task),
            ));
        }
        check_range("g", self.g, 0.0, 100.0)?;
        check_range("mass_kg", self.mass_kg, 1e-3, 1e3)?;
        check_range("length_m", self.length_m, 1e-3, 1e3)?;
        check_range("max_speed_radps", self.max_speed_radps, 1e-3, 1e3)?;
        check_range("max_torque_nm", self.max_torque_nm, 1e-3, 1e3)?;
        check_range("dt_s", self.dt_s, 1e-4, 1.0)?;
        check_range("max_episode_steps", self.max_episode_steps as f64, 1.0, 1e7)?;
        Ok(())
    }
}

/// θ wrapped into [−π, π) (Gymnasium's `angle_normalize`, Python's floored modulo).
fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// The pendulum swing-up task.
pub struct PendulumEnv {
    cfg: PendulumConfig,
    spec: EnvSpec,
    rng: ChaCha8Rng,
    theta: f64,
    theta_dot: f64,
    steps: u32,
    done: bool,
    obs: Observation,
}

impl PendulumEnv {
    /// An env for a checked configuration, reset with `seed`.
    pub fn new(cfg: PendulumConfig, seed: u64) -> Result<Self, TaskError> {
        cfg.validate()?;
        let s = cfg.max_speed_radps as f32;
        let t = cfg.max_torque_nm as f32;
        let spec = EnvSpec {
            task: TaskKind::Pendulum,
            fidelity: Pendulum::FIDELITIES[0].into(),
            observation: ObservationSpace::Box(BoxSpace {
                shape: vec![3],
                low: vec![-1.0, -1.0, -s],
                high: vec![1.0, 1.0, s],
                names: vec!["cos_theta".into(), "sin_theta".into(), "theta_dot".into()],
                units: vec!["1".into(), "1".into(), "rad/s".into()],
            }),
            action: BoxSpace {
                shape: vec![1],
                low: vec![-t],
                high: vec![t],
                names: vec!["torque".into()],
                units: vec!["N·m".into()],
            },
            dt_s: cfg.dt_s as f32,
            max_episode_steps: cfg.max_episode_steps,
            // θ ↦ −θ: the dynamics (θ̈ ∝ sin θ + u), the cost and the start are symmetric.
            mirror: Some(Mirror {
                about: "theta ↦ −theta".into(),
                observation_sign: vec![1.0, -1.0, -1.0],
                action_sign: vec![-1.0],
            }),
        };
        let mut env = Self {
            cfg,
            spec,
            rng: ChaCha8Rng::seed_from_u64(seed),
            theta: 0.0,
            theta_dot: 0.0,
            steps: 0,
            done: false,
            obs: Observation::Vector(vec![0.0; 3]),
        };
        env.reset(seed);
        Ok(env)
    }

    /// The state (θ, θ̇).
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Sets the state (θ, θ̇), e.g. to replay a Gymnasium trajectory.
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) {
        self.theta = theta;
        self.theta_dot = theta_dot;
        self.write_obs();
    }

    fn write_obs(&mut self) {
        let Observation::Vector(v) = &mut self.obs else {
            unreachable!("pendulum observations are vectors")
        };
        v.clear();
        v.extend([
            self.theta.cos() as f32,
            self.theta.sin() as f32,
            self.theta_dot as f32,
        ]);
    }
}

impl Env for PendulumEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        use std::f64::consts::PI;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.theta = self.rng.random_range(-PI..PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.done = false;
        self.write_obs();
        self.obs.clone()
    }

    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError> {
        if self.done {
            return Err(TaskError::NeedsReset);
        }
        self.spec.action.validate(action)?;
        let c = &self.cfg;
        let u = (action[0] as f64).clamp(-c.max_torque_nm, c.max_torque_nm);
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let (g, m, l, dt) = (c.g, c.mass_kg, c.length_m, c.dt_s);
        let new_thdot = (thdot + (3.0 * g / (2.0 * l) * th.sin() + 3.0 / (m * l * l) * u) * dt)
            .clamp(-c.max_speed_radps, c.max_speed_radps);
        self.theta = th + new_thdot * dt;
        self.theta_dot = new_thdot;
        self.steps += 1;
        let truncated = self.steps >= c.max_episode_steps;
        self.done = truncated;
        self.write_obs();
        out.fill(&self.obs, -cost as f32, false, truncated, self.steps);
        Ok(())
    }

    fn observe_into(&self, out: &mut Observation) {
        out.clone_from(&self.obs);
    }

    fn scene(&mut self) -> Scene<'_> {
        Scene {
            bounds: (-1.2, -1.2, 1.2, 1.2),
            surfaces: &[],
            parcels: &[],
            goal_lines: &[],
            polygons: &[],
            speed_scale_mps: 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_declared_mirror_maps_trajectories_onto_trajectories() {
        let mut a = PendulumEnv::new(PendulumConfig::default(), 0).unwrap();
        let mut b = PendulumEnv::new(PendulumConfig::default(), 0).unwrap();
        let m = a.spec().mirror.clone().unwrap();
        a.set_state(0.7, -1.3);
        b.set_state(-0.7, 1.3);
        for t in 0..50 {
            let u = [1.9 * (t as f32 * 0.7).sin()];
            let mut mirrored = u;
            Mirror::apply(&m.action_sign, &mut mirrored);
            let (sa, sb) = (a.step(&u).unwrap(), b.step(&mirrored).unwrap());
            let mut ob = sb.obs.values().to_vec();
            Mirror::apply(&m.observation_sign, &mut ob);
            assert_eq!(sa.obs.values(), &ob[..], "step {t}");
            assert_eq!(sa.reward, sb.reward, "step {t}");
        }
    }

    #[test]
    fn matches_gymnasium_by_hand() {
        // Gymnasium Pendulum-v1 from θ = 1, θ̇ = 0.5 with u = 1.5 (numbers worked by hand):
        // cost = 1² + 0.1·0.25 + 0.001·2.25 = 1.02725;
        // θ̇' = 0.5 + (15·sin 1 + 3·1.5)·0.05 = 0.5 + (12.62206 + 4.5)·0.05 = 1.356103;
        // θ' = 1 + 1.356103·0.05 = 1.067805.
        let mut env = PendulumEnv::new(PendulumConfig::default(), 0).unwrap();
        env.set_state(1.0, 0.5);
        let s = env.step(&[1.5]).unwrap();
        assert!((s.reward + 1.02725).abs() < 1e-6, "{}", s.reward);
        let (th, thdot) = env.state();
        assert!((thdot - 1.356_103).abs() < 1e-6, "{thdot}");
        assert!((th - 1.067_805).abs() < 1e-6, "{th}");
        assert_eq!(
            s.obs.values(),
            &[th.cos() as f32, th.sin() as f32, thdot as f32]
        );
        // Torque is clipped to 2 and speed to 8 (7.9 + (15·1 + 3·2)·0.05 = 8.95); the angle
        // cost wraps (θ = 5π/2 costs (π/2)²).
        env.set_state(2.5 * std::f64::consts::PI, 7.9);
        let s = env.step(&[5.0]).unwrap();
        let expect = (0.5 * std::f64::consts::PI).powi(2) + 0.1 * 7.9 * 7.9 + 0.001 * 4.0;
        assert!((s.reward as f64 + expect).abs() < 1e-5);
        assert_eq!(env.state().1, 8.0);
    }

    #[test]
    fn episodes_last_200_steps_and_start_in_range() {
        let mut env = PendulumEnv::new(PendulumConfig::default(), 3).unwrap();
        for seed in 0..50 {
            env.reset(seed);
            let (th, thdot) = env.state();
            assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&th));
            assert!((-1.0..1.0).contains(&thdot));
        }
        let mut steps = 0;
        loop {
            steps += 1;
            let s = env.step(&[0.0]).unwrap();
            assert!(!s.terminated);
            if s.truncated {
                break;
            }
        }
        assert_eq!(steps, 200);
        assert!(matches!(env.step(&[0.0]), Err(TaskError::NeedsReset)));
    }

    #[test]
    fn bad_input_names_the_field() {
        let mut env = PendulumEnv::new(PendulumConfig::default(), 0).unwrap();
        let before = env.state();
        assert_eq!(env.step(&[f32::NAN]).unwrap_err().field(), "action[0]");
        assert_eq!(env.step(&[0.0, 1.0]).unwrap_err().field(), "action");
        assert_eq!(env.state(), before);
        let e = PendulumConfig::from_toml("task = \"pendulum\"\ng = -1.0\n").unwrap_err();
        assert_eq!(e.field(), "g");
        let e = PendulumConfig::from_toml("task = \"pendulum\"\ngravity = 9.8\n").unwrap_err();
        assert_eq!(e.field(), "gravity");
    }
}
