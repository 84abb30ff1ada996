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

    /// The scenario of `text` (the task's default when empty) with `overrides` of its keys
    /// applied (`dotted.key=VALUE`, see [`crate::scenario::with_overrides`]), and its text:
    /// `text` itself when there is no override.
    pub fn from_toml_with_overrides(
        task: &str,
        text: &str,
        overrides: &[String],
    ) -> Result<(Self, String), TaskError> {
        if overrides.is_empty() {
            let scenario = if text.is_empty() {
                Self::default_for(task)?
            } else {
                Self::from_toml(task, text)?
            };
            return Ok((scenario, text.to_string()));
        }
        let base = if text.is_empty() {
            Self::default_for(task)?.to_toml()?
        } else {
            text.to_string()
        };
        let text = crate::scenario::with_overrides(&base, overrides)?;
        Ok((Self::from_toml(task, &text)?, text))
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

    /// The scenario as a TOML file that [`Scenario::from_toml`] reads back.
    pub fn to_toml(&self) -> Result<String, TaskError> {
        let text = match self {
            Self::Singulation(c) => toml::to_string(c),
            Self::Sorting(c) => toml::to_string(c),
            Self::Insertion(c) => toml::to_string(c),
            Self::Pendulum(c) => toml::to_string(c),
        };
        text.map_err(|e| TaskError::invalid("scenario", e.to_string()))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_round_trip_through_toml_and_insertion_flags_apply() {
        let mut s = Scenario::default_for("insertion").unwrap();
        s.set_insertion(Some("lshape2d"), Some("G")).unwrap();
        let back = Scenario::from_toml("insertion", &s.to_toml().unwrap()).unwrap();
        assert_eq!(back, s);
        // The Panda with every optional setting away from its default.
        let mut panda = crate::insertion::InsertionConfig::new(
            crate::insertion::InsertionKind::PandaLshape,
            crate::insertion::Region::G,
        );
        panda.physics.contact_natural_frequency = Some(2000.0);
        panda.physics.hole_collision = crate::insertion::HoleCollision::Mesh;
        panda.arm.null_space_damping = 1.5;
        panda.arm.limit_torques = false;
        let s = Scenario::Insertion(panda);
        assert_eq!(
            Scenario::from_toml("insertion", &s.to_toml().unwrap()).unwrap(),
            s
        );
        for task in TASKS {
            let s = Scenario::default_for(task).unwrap();
            assert_eq!(
                Scenario::from_toml(task, &s.to_toml().unwrap()).unwrap(),
                s,
                "{task}"
            );
        }
        let mut p = Scenario::default_for("pendulum").unwrap();
        assert_eq!(
            p.set_insertion(None, Some("T")).unwrap_err().field(),
            "region"
        );
        assert_eq!(
            s.clone()
                .set_insertion(Some("box9d"), None)
                .unwrap_err()
                .field(),
            "env"
        );
    }
}
