//! The task registry: names, scenario files, env construction.

use crate::env::Env;
use crate::error::TaskError;
use crate::insertion::{InsertionConfig, InsertionEnv, InsertionKind, Region};
use crate::pendulum::{PendulumConfig, PendulumEnv};
use crate::singulation::{SingulationConfig, SingulationEnv};
use crate::sorting::{SortingConfig, SortingEnv};

/// The tasks this crate simulates.
pub const TASKS: [&str; 4] = ["singulation", "sorting", "insertion", "pendulum"];

/// A task with its scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum Scenario {
    /// Seed 000.
    Singulation(SingulationConfig),
    /// Seed 001.
    Sorting(SortingConfig),
    /// Seed 002.
    Insertion(InsertionConfig),
    /// Gymnasium's Pendulum-v1.
    Pendulum(PendulumConfig),
}

impl Scenario {
    /// The paper-default scenario of `task`.
    pub fn default_for(task: &str) -> Result<Self, TaskError> {
        match task {
            "singulation" => Ok(Self::Singulation(SingulationConfig::default())),
            "sorting" => Ok(Self::Sorting(SortingConfig::default())),
            "insertion" => Ok(Self::Insertion(InsertionConfig::new(
                InsertionKind::Box2d,
                Region::T,
            ))),
            "pendulum" => Ok(Self::Pendulum(PendulumConfig::default())),
            other => Err(unknown_task(other)),
        }
    }

    /// Parses a scenario file for `task`; the file's `task` key must agree.
    pub fn from_toml(task: &str, text: &str) -> Result<Self, TaskError> {
        match task {
            "singulation" => SingulationConfig::from_toml(text).map(Self::Singulation),
            "sorting" => SortingConfig::from_toml(text).map(Self::Sorting),
            "insertion" => InsertionConfig::from_toml(text).map(Self::Insertion),
            "pendulum" => PendulumConfig::from_toml(text).map(Self::Pendulum),
            other => Err(unknown_task(other)),
        }
    }

    /// The task name.
    pub fn task(&self) -> &'static str {
        match self {
            Self::Singulation(_) => "singulation",
            Self::Sorting(_) => "sorting",
            Self::Insertion(_) => "insertion",
            Self::Pendulum(_) => "pendulum",
        }
    }

    /// Sets the insertion environment and start region (`--env`, `--region`); refused, naming
    /// the field, for other tasks.
    pub fn set_insertion(
        &mut self,
        env: Option<&str>,
        region: Option<&str>,
    ) -> Result<(), TaskError> {
        let Self::Insertion(cfg) = self else {
            let field = if env.is_some() { "env" } else { "region" };
            if env.is_some() || region.is_some() {
                return Err(TaskError::invalid(
                    field,
                    format!("only the insertion task has one, not {}", self.task()),
                ));
            }
            return Ok(());
        };
        if let Some(e) = env {
            cfg.env = InsertionKind::from_name(e)?;
        }
        if let Some(r) = region {
            cfg.region = Region::from_name(r)?;
        }
        cfg.validate()
    }

    /// A new env, reset with `seed`.
    pub fn build(&self, seed: u64) -> Result<Box<dyn Env>, TaskError> {
        Ok(match self {
            Self::Singulation(c) => Box::new(SingulationEnv::new(c.clone(), seed)?),
            Self::Sorting(c) => Box::new(SortingEnv::new(c.clone(), seed)?),
            Self::Insertion(c) => Box::new(InsertionEnv::new(c.clone(), seed)?),
            Self::Pendulum(c) => Box::new(PendulumEnv::new(c.clone(), seed)?),
        })
    }
}

fn unknown_task(name: &str) -> TaskError {
    TaskError::UnknownName {
        field: "task".into(),
        value: name.into(),
        expected: TASKS.join(", "),
    }
}
