//! Sorting / gap creation (seed 001): an n×m matrix of AMS cells, each with a speed and a
//! direction, opens gaps along the travel direction between parcels fed from below.
//!
//! - [`config`]: the scenario;
//! - [`kinematic`]: Algorithm 1 and the module layout;
//! - [`reward`]: Algorithm 2;
//! - [`env`]: the environment ([`SortingEnv`]), kinematic or dynamic.

pub mod config;
pub mod env;
pub mod kinematic;
pub mod reward;

pub use config::{ArrivalConfig, ScoreGain, SortingConfig, SortingFidelity};
pub use env::SortingEnv;
pub use kinematic::{AmsLayout, KinematicScratch, kinematic_step};
pub use reward::gap_reward;
