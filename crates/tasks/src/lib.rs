//! Actuate's environments: belt-conveyor singulation (seed 000), AMS sorting (seed 001),
//! peg-in-hole insertion (seed 002) and the Pendulum-v1 yardstick, in the Gymnasium shape, deterministic from a seed.
//!
//! # Layout
//! - [`env`]: the [`Env`] trait, spaces ([`EnvSpec`]), [`Observation`] (vectors and parcel
//!   sets), [`Step`];
//! - [`vec_env`]: [`VecEnv`], many envs with auto-reset on one or more threads;
//! - [`conveyor`]: the shared parcel world — [`Parcel`](conveyor::Parcel),
//!   [`ParcelGenerator`](conveyor::ParcelGenerator), collision tests (parry), the rapier2d
//!   rigid model, gap and throughput metrics;
//! - [`singulation`]: the belt-actuator array, `paper-code` and `rigid` fidelities;
//! - [`sorting`]: the AMS matrix, `kinematic` (Algorithm 1) and `dynamic` fidelities,
//!   reward Algorithm 2;
//! - [`insertion`]: peg-in-hole (seed 002) under impedance control, Box2D and LShape2D in
//!   rapier2d;
//! - [`pendulum`]: Gymnasium's `Pendulum-v1`, the yardstick of the learners;
//! - [`controllers`]: baselines without learning (`greedy`, `heuristic`, `random`, `zero`);
//! - [`render`]: top-down RGB frames with randomisable appearance;
//! - [`scenario`]: TOML scenario parsing with key-named errors; [`task`]: the task registry
//!   ([`TaskKind`], [`Task`]: every task named once); [`metrics`]: the episode metrics each
//!   task reports ([`MetricDef`], [`EpisodeRecorder`]); [`catalog`]: scenarios by name (the
//!   files of `configs/`); [`stats`]: the interval estimators evaluations and the
//!   dashboard share.
//!
//! Units are SI throughout (metres, seconds, m/s, radians, kilograms).

pub mod catalog;
pub mod controllers;
pub mod conveyor;
pub mod env;
pub mod error;
pub mod insertion;
pub mod metrics;
pub mod pendulum;
pub mod render;
pub mod scenario;
pub mod singulation;
pub mod sorting;
pub mod starts;
pub mod stats;
pub mod tables;
pub mod task;
pub mod vec_env;

pub use catalog::ScenarioCatalog;
pub use env::{
    BoxSpace, Env, EnvSpec, Mirror, Observation, ObservationSpace, ParcelWorld, Step, StepInfo,
    TaskInfo,
};
pub use error::TaskError;
pub use metrics::{Aggregate, EpisodeRecorder, MetricDef};
pub use tables::{PaperColumn, PaperTable, Reported};
pub use task::{Scenario, Task, TaskKind};
pub use vec_env::{VecEnv, VecEnvSnapshot};
