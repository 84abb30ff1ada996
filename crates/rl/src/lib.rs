//! Actuate's reinforcement learning on candle (CPU): PPO and SAC over the task crate's
//! `VecEnv`, the set-state modules of seed 000 (zero-padding, DeepSet, S3), checkpoints and
//! evaluation.
//!
//! # Layout
//! - [`ppo`], [`sac`]: one file per algorithm, configuration to update, SB3 defaults; SAC's
//!   replay buffer in [`replay`];
//! - [`gae`]: advantage estimation, a pure function;
//! - [`distributions`]: Gaussian and tanh-squashed Gaussian log-densities;
//! - [`structure`]: policy structures of seed 002 (`mlp`, `residual`, `msvf`), the MSVF in
//!   [`msvf`] (neural-ODE diffeomorphism, Jacobian, stable latent field, fix-center loss);
//! - [`nets`]: MLPs in the candle-nn style; [`init`]: seeded initialisation;
//!   [`optim`]: Adam with exposed state, gradient clipping; [`ops`]: a fused tanh kernel;
//! - [`state`]: set observations → fixed-size rows; [`rollout`]: observation rows and
//!   episode bookkeeping; [`normalize`]: running statistics;
//! - [`config`]: training files; [`train`]: runs and resuming; [`policy`]: a trained
//!   policy loaded from its checkpoint;
//!   [`checkpoint`]: safetensors + manifest; [`eval`]: the evaluation runner;
//!   [`stability`]: seed 002's stability claims checked on an MSVF policy.

pub mod actor_critic;
pub mod checkpoint;
pub mod config;
pub mod demonstrations;
pub mod distributions;
pub mod error;
pub mod eval;
pub mod gae;
pub mod init;
pub mod learner;
pub mod msvf;
pub mod nets;
pub mod normalize;
pub mod ops;
pub mod optim;
pub mod policy;
pub mod ppo;
pub mod replay;
pub mod rollout;
pub mod sac;
pub mod stability;
pub mod state;
pub mod structure;
pub mod train;

pub use config::TrainConfig;
pub use error::{Result, RlError};
pub use policy::Policy;
pub use train::{Progress, Trainer};
