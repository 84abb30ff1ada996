//! Singulation (seed 000): a sparse 2D array of belt actuators spaces out a dense parcel
//! stream so that parcels cross the goal line at least PI apart.
//!
//! - [`config`]: the scenario, with the reference code's numbers in SI units;
//! - [`array`]: the belt layout and speeds ([`BeltArray`]);
//! - [`env`]: the environment ([`SingulationEnv`]) with its two fidelities.

pub mod array;
pub mod config;
pub mod env;

pub use array::BeltArray;
pub use config::{SingulationConfig, SingulationFidelity};
pub use env::SingulationEnv;
