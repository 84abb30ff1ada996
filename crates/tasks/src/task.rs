//! The task registry: every task is named here once, and everything else (the CLI, the
//! learners, the services, the gateway) asks it for names, fidelities, scenarios, envs,
//! controllers and the metrics each task reports.
//!
//! A task implements [`Task`] in its own folder (`pendulum/mod.rs` is the smallest: a scenario
//! type, an env, no controllers of its own, no metrics) and takes one line in
//! [`registry!`]'s list below; that line makes its [`TaskKind`] variant and its
//! [`Scenario`] variant. Nothing else changes to add a task.

use std::fmt;
use std::str::FromStr;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::controllers::Controller;
use crate::env::{Env, EnvSpec};
use crate::error::TaskError;
use crate::metrics::{EpisodeRecorder, MetricDef};
use crate::tables::PaperTable;

/// What a task is. Implemented once per task, in its folder; [`TaskKind`] and [`Scenario`]
/// dispatch to it.
pub trait Task {
    /// The scenario: the task's configuration, as its scenario files hold it.
    type Config: Clone + fmt::Debug + PartialEq + Serialize + DeserializeOwned + Send + Sync;
    /// The name in files, on the wire and on the command line.
    const NAME: &'static str;
    /// What it is, in one line.
    const SUMMARY: &'static str;
    /// Its model fidelities, the default first.
    const FIDELITIES: &'static [&'static str];
    /// Its own baseline controllers ([`crate::controllers`] adds `random` and `zero`).
    const CONTROLLERS: &'static [&'static str];
    /// The episode metrics it reports, the main one first ([`MetricDef`]).
    const METRICS: &'static [MetricDef];
    /// Names of built-in variants of the default scenario (insertion: its environments).
    const VARIANTS: &'static [&'static str] = &[];
    /// Whether the first observation of an episode says where it started (insertion: the
    /// peg's pose), so evaluations report it per episode.
    const REPORTS_START: bool = false;
    /// Its paper's result tables ([`PaperTable`]), for the dashboard's `/evaluations`.
    const TABLES: &'static [PaperTable] = &[];

    /// The paper's default scenario.
    fn default_config() -> Self::Config;
    /// Parses and checks a scenario file.
    fn config_from_toml(text: &str) -> Result<Self::Config, TaskError>;
    /// The built-in variant `name` (one of [`Self::VARIANTS`]).
    fn variant(_name: &str) -> Option<Self::Config> {
        None
    }
    /// A new env, reset with `seed`.
    fn build(config: &Self::Config, seed: u64) -> Result<Box<dyn Env>, TaskError>;
    /// The controller `name` (one of [`Self::CONTROLLERS`]) for `config`.
    fn controller(_name: &str, _config: &Self::Config) -> Option<Box<dyn Controller>> {
        None
    }
    /// A recorder of [`Self::METRICS`] over the steps of envs with `spec`.
    fn recorder(spec: &EnvSpec) -> Box<dyn EpisodeRecorder>;
    /// What a report names besides the task (insertion: `env` and `region`).
    fn labels(_config: &Self::Config) -> Vec<(&'static str, String)> {
        Vec::new()
    }
}

/// The registry: one line per task, `Variant => type implementing Task`. It defines
/// [`TaskKind`] and [`Scenario`] with a variant each.
macro_rules! registry {
    ($($(#[$doc:meta])* $kind:ident => $task:ty,)+) => {
        /// A task of the registry.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum TaskKind {
            $($(#[$doc])* $kind,)+
        }

        impl TaskKind {
            /// Every task, in the registry's order.
            pub const ALL: &'static [TaskKind] = &[$(TaskKind::$kind,)+];

            /// Its name.
            pub fn name(self) -> &'static str {
                match self { $(Self::$kind => <$task as Task>::NAME,)+ }
            }

            /// What it is, in one line.
            pub fn summary(self) -> &'static str {
                match self { $(Self::$kind => <$task as Task>::SUMMARY,)+ }
            }

            /// Its fidelities, the default first.
            pub fn fidelities(self) -> &'static [&'static str] {
                match self { $(Self::$kind => <$task as Task>::FIDELITIES,)+ }
            }

            /// Its own controllers (without `random` and `zero`).
            pub fn own_controllers(self) -> &'static [&'static str] {
                match self { $(Self::$kind => <$task as Task>::CONTROLLERS,)+ }
            }

            /// The metrics its episodes report, the main one first.
            pub fn metrics(self) -> &'static [MetricDef] {
                match self { $(Self::$kind => <$task as Task>::METRICS,)+ }
            }

            /// Whether evaluations report each episode's first observation as its start.
            pub fn reports_start(self) -> bool {
                match self { $(Self::$kind => <$task as Task>::REPORTS_START,)+ }
            }

            /// Its paper's result tables.
            pub fn tables(self) -> &'static [PaperTable] {
                match self { $(Self::$kind => <$task as Task>::TABLES,)+ }
            }

            /// Its built-in scenario variants.
            pub fn variants(self) -> &'static [&'static str] {
                match self { $(Self::$kind => <$task as Task>::VARIANTS,)+ }
            }

            /// The paper-default scenario.
            pub fn default_scenario(self) -> Scenario {
                match self { $(Self::$kind => Scenario::$kind(<$task as Task>::default_config()),)+ }
            }

            /// The built-in variant `name`, if it is one.
            pub fn variant(self, name: &str) -> Option<Scenario> {
                match self { $(Self::$kind => <$task as Task>::variant(name).map(Scenario::$kind),)+ }
            }

            /// Parses a scenario file of this task; the file's `task` key must agree.
            pub fn scenario_from_toml(self, text: &str) -> Result<Scenario, TaskError> {
                match self { $(Self::$kind => <$task as Task>::config_from_toml(text).map(Scenario::$kind),)+ }
            }

            /// A recorder of the task's metrics over steps of envs with `spec`.
            pub fn recorder(self, spec: &EnvSpec) -> Box<dyn EpisodeRecorder> {
                match self { $(Self::$kind => <$task as Task>::recorder(spec),)+ }
            }
        }

        /// A task with its scenario.
        #[derive(Debug, Clone, PartialEq)]
        pub enum Scenario {
            $($(#[$doc])* $kind(<$task as Task>::Config),)+
        }

        impl Scenario {
            /// The task.
            pub fn kind(&self) -> TaskKind {
                match self { $(Self::$kind(_) => TaskKind::$kind,)+ }
            }

            /// The scenario as a TOML file that [`Scenario::from_toml`] reads back.
            pub fn to_toml(&self) -> Result<String, TaskError> {
                let text = match self { $(Self::$kind(c) => toml::to_string(c),)+ };
                text.map_err(|e| TaskError::invalid("scenario", e.to_string()))
            }

            /// A new env, reset with `seed`.
            pub fn build(&self, seed: u64) -> Result<Box<dyn Env>, TaskError> {
                match self { $(Self::$kind(c) => <$task as Task>::build(c, seed),)+ }
            }

            /// The task's own controller `name` for this scenario, if it has one of that name.
            pub fn own_controller(&self, name: &str) -> Option<Box<dyn Controller>> {
                match self { $(Self::$kind(c) => <$task as Task>::controller(name, c),)+ }
            }

            /// What a report names besides the task (insertion: `env`, `region`).
            pub fn labels(&self) -> Vec<(&'static str, String)> {
                match self { $(Self::$kind(c) => <$task as Task>::labels(c),)+ }
            }
        }
    };
}

registry! {
    /// Seed 000: a belt-actuator array singulates a dense parcel stream.
    Singulation => crate::singulation::Singulation,
    /// Seed 001: an AMS cell matrix opens gaps between parcels.
    Sorting => crate::sorting::Sorting,
    /// Seed 002: peg-in-hole under impedance control.
    Insertion => crate::insertion::Insertion,
    /// Gymnasium's Pendulum-v1, the yardstick of the learners.
    Pendulum => crate::pendulum::Pendulum,
}

impl TaskKind {
    /// The task named `name`; an unknown one is refused naming the field `task`.
    pub fn from_name(name: &str) -> Result<Self, TaskError> {
        Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| TaskError::UnknownName {
                field: "task".into(),
                value: name.into(),
                expected: Self::names().join(", "),
            })
    }

    /// Every task's name, in the registry's order.
    pub fn names() -> Vec<&'static str> {
        Self::ALL.iter().map(|k| k.name()).collect()
    }

    /// Every controller of the task: its own, then `random` and `zero`.
    pub fn controllers(self) -> Vec<&'static str> {
        let mut names = self.own_controllers().to_vec();
        names.extend(crate::controllers::GENERIC);
        names
    }

    /// The metric named `name`, if the task reports one.
    pub fn metric(self, name: &str) -> Option<&'static MetricDef> {
        self.metrics().iter().find(|m| m.name == name)
    }

    /// The names of the metrics `eval.best_by` may pick a checkpoint by (more is better).
    pub fn selectable_metrics(self) -> Vec<&'static str> {
        self.metrics()
            .iter()
            .filter(|m| m.selectable)
            .map(|m| m.name)
            .collect()
    }

    /// The metric a summary shows first: the task's main metric, `None` for a task without
    /// metrics (its return is its measure).
    pub fn main_metric(self) -> Option<&'static MetricDef> {
        self.metrics().first()
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = TaskError;

    fn from_str(name: &str) -> Result<Self, TaskError> {
        Self::from_name(name)
    }
}

impl Serialize for TaskKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for TaskKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Self::from_name(&name).map_err(|_| {
            serde::de::Error::custom(format!(
                "unknown task {name:?}; expected one of {}",
                Self::names().join(", ")
            ))
        })
    }
}

impl Scenario {
    /// The paper-default scenario of `task`.
    pub fn default_for(task: TaskKind) -> Self {
        task.default_scenario()
    }

    /// Parses a scenario file for `task`; the file's `task` key must agree.
    pub fn from_toml(task: TaskKind, text: &str) -> Result<Self, TaskError> {
        task.scenario_from_toml(text)
    }

    /// The scenario of `text` (the task's default when empty) with `overrides` of its keys
    /// applied (`dotted.key=VALUE`, see [`crate::scenario::with_overrides`]), and its text:
    /// `text` itself when there is no override.
    pub fn from_toml_with_overrides(
        task: TaskKind,
        text: &str,
        overrides: &[String],
    ) -> Result<(Self, String), TaskError> {
        if overrides.is_empty() {
            let scenario = if text.is_empty() {
                task.default_scenario()
            } else {
                task.scenario_from_toml(text)?
            };
            return Ok((scenario, text.to_string()));
        }
        let base = if text.is_empty() {
            task.default_scenario().to_toml()?
        } else {
            text.to_string()
        };
        let text = crate::scenario::with_overrides(&base, overrides)?;
        Ok((task.scenario_from_toml(&text)?, text))
    }

    /// The task's name.
    pub fn task(&self) -> &'static str {
        self.kind().name()
    }

    /// The scenario with `overrides` of its keys applied, and its text (as
    /// [`from_toml_with_overrides`](Self::from_toml_with_overrides) over this scenario's TOML).
    pub fn with_overrides(&self, overrides: &[String]) -> Result<(Self, String), TaskError> {
        Self::from_toml_with_overrides(self.kind(), &self.to_toml()?, overrides)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_round_trip_through_toml_and_overrides_apply() {
        let s = TaskKind::Insertion.default_scenario();
        let (lshape, _) = s
            .with_overrides(&["env=lshape2d".into(), "region=G".into()])
            .unwrap();
        let back = Scenario::from_toml(TaskKind::Insertion, &lshape.to_toml().unwrap()).unwrap();
        assert_eq!(back, lshape);
        assert_eq!(
            lshape.labels(),
            [("env", "lshape2d".to_string()), ("region", "G".to_string())]
        );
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
            Scenario::from_toml(TaskKind::Insertion, &s.to_toml().unwrap()).unwrap(),
            s
        );
        for &task in TaskKind::ALL {
            let s = task.default_scenario();
            assert_eq!(s.kind(), task);
            assert_eq!(
                Scenario::from_toml(task, &s.to_toml().unwrap()).unwrap(),
                s,
                "{task}"
            );
        }
        let p = TaskKind::Pendulum.default_scenario();
        assert_eq!(
            p.with_overrides(&["region=T".into()]).unwrap_err().field(),
            "region"
        );
        assert_eq!(
            s.with_overrides(&["env=box9d".into()]).unwrap_err().field(),
            "env"
        );
    }

    #[test]
    fn names_parse_back_and_unknown_ones_are_refused_by_field() {
        for &task in TaskKind::ALL {
            assert_eq!(TaskKind::from_name(task.name()).unwrap(), task);
            assert_eq!(task.to_string().parse::<TaskKind>().unwrap(), task);
            let json = serde_json::to_string(&task).unwrap();
            assert_eq!(serde_json::from_str::<TaskKind>(&json).unwrap(), task);
            assert!(!task.fidelities().is_empty(), "{task}");
            assert!(task.controllers().ends_with(&["random", "zero"]), "{task}");
        }
        let e = TaskKind::from_name("juggling").unwrap_err();
        assert_eq!(e.field(), "task");
        assert!(e.to_string().contains("singulation, sorting"), "{e}");
        assert!(serde_json::from_str::<TaskKind>("\"juggling\"").is_err());
    }

    #[test]
    fn every_metric_is_named_once_and_pooled_ones_pool_metrics_of_the_task() {
        for &task in TaskKind::ALL {
            let names: Vec<_> = task.metrics().iter().map(|m| m.name).collect();
            let mut unique = names.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), names.len(), "{task}: {names:?}");
            for m in task.metrics() {
                assert!(
                    !m.display.is_empty() && !m.unit.is_empty(),
                    "{task} {}",
                    m.name
                );
                if let crate::metrics::Aggregate::Pooled {
                    numerator,
                    denominator,
                    ..
                } = m.aggregate
                {
                    assert!(task.metric(numerator).is_some(), "{task} {}", m.name);
                    assert!(task.metric(denominator).is_some(), "{task} {}", m.name);
                }
            }
        }
        // Each recorder reports exactly its task's mean metrics, in the list's order.
        for &task in TaskKind::ALL {
            let mut env = task.default_scenario().build(0).unwrap();
            let mut recorder = task.recorder(env.spec());
            let action = vec![0.0; env.spec().action.dim()];
            let mut step = env.step(&action).unwrap();
            step.truncated = true;
            recorder.record(&step);
            let reported: Vec<_> = recorder.values().into_iter().map(|(k, _)| k).collect();
            let means: Vec<_> = task
                .metrics()
                .iter()
                .filter(|m| m.aggregate == crate::metrics::Aggregate::Mean)
                .map(|m| m.name)
                .collect();
            assert_eq!(reported, means, "{task}");
        }
        assert_eq!(TaskKind::Pendulum.main_metric(), None);
        assert_eq!(
            TaskKind::Singulation.main_metric().map(|m| m.name),
            Some("pass_rate")
        );
    }
}
