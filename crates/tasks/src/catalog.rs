//! Named scenarios: the scenario files of a directory (`configs/` by default), so a service
//! can accept `sorting-table1` where a client would otherwise send the file's TOML.
//!
//! A request names its scenario by one string: empty for the task's paper default; TOML text
//! (anything holding a newline or `=`); or a name — a file `<name>.toml` in the catalog's
//! directory whose scenario is of the task (with or without the `<task>-` prefix), or, for
//! insertion, an environment name (`box2d`, ..., `panda_lshape`) on the default scenario.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::TaskError;
use crate::task::{Scenario, TaskKind};

/// The scenario files of one directory, read once.
#[derive(Debug, Clone, Default)]
pub struct ScenarioCatalog {
    /// task → file stem → TOML text.
    files: BTreeMap<TaskKind, BTreeMap<String, String>>,
}

/// Longest scenario text accepted inline (TOML scenarios are a few kB).
pub const MAX_SCENARIO_BYTES: usize = 64 * 1024;

impl ScenarioCatalog {
    /// Reads every `*.toml` of `dir` that parses as a scenario of one of the tasks (training
    /// configs and other files are skipped). A missing directory gives an empty catalog.
    pub fn load(dir: &Path) -> Self {
        let mut files: BTreeMap<TaskKind, BTreeMap<String, String>> = BTreeMap::new();
        let Ok(entries) = std::fs::read_dir(dir) else {
            return Self::default();
        };
        for path in entries.flatten().map(|e| e.path()) {
            let (Some(stem), Some("toml")) = (
                path.file_stem().and_then(|s| s.to_str()),
                path.extension().and_then(|s| s.to_str()),
            ) else {
                continue;
            };
            let Ok(text) = crate::scenario::read_extended(&path, &[]) else {
                continue;
            };
            if let Some(&task) = TaskKind::ALL
                .iter()
                .find(|t| t.scenario_from_toml(&text).is_ok())
            {
                files
                    .entry(task)
                    .or_default()
                    .insert(stem.to_string(), text);
            }
        }
        Self { files }
    }

    /// The names [`resolve`](Self::resolve) accepts for `task`, sorted: its files, then its
    /// built-in variants (insertion's environments).
    pub fn names(&self, task: TaskKind) -> Vec<String> {
        let mut names: Vec<String> = self
            .files
            .get(&task)
            .map(|f| f.keys().cloned().collect())
            .unwrap_or_default();
        names.extend(task.variants().iter().map(|v| v.to_string()));
        names
    }

    /// The scenario `spec` names for `task` and its TOML (empty for the default), errors
    /// naming `scenario`.
    pub fn resolve(&self, task: TaskKind, spec: &str) -> Result<(Scenario, String), TaskError> {
        let field = "scenario";
        if spec.len() > MAX_SCENARIO_BYTES {
            return Err(TaskError::invalid(
                field,
                format!("{} bytes is more than {MAX_SCENARIO_BYTES}", spec.len()),
            ));
        }
        let spec = spec.trim();
        if spec.is_empty() {
            return Ok((task.default_scenario(), String::new()));
        }
        if spec.contains('\n') || spec.contains('=') {
            return Ok((task.scenario_from_toml(spec)?, spec.to_string()));
        }
        let files = self.files.get(&task);
        let prefixed = format!("{task}-{spec}");
        if let Some(text) = files.and_then(|f| f.get(spec).or_else(|| f.get(&prefixed))) {
            return Ok((task.scenario_from_toml(text)?, text.clone()));
        }
        if let Some(scenario) = task.variant(spec) {
            let text = scenario.to_toml()?;
            return Ok((scenario, text));
        }
        Err(TaskError::UnknownName {
            field: field.into(),
            value: spec.into(),
            expected: self.names(task).join(", "),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::InsertionKind;

    fn catalog() -> ScenarioCatalog {
        ScenarioCatalog::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs"))
    }

    #[test]
    fn the_configs_directory_names_the_papers_scenarios_and_skips_training_configs() {
        let c = catalog();
        let sorting = c.names(TaskKind::Sorting);
        assert!(
            sorting.contains(&"sorting-table1".to_string()),
            "{sorting:?}"
        );
        assert!(!sorting.iter().any(|n| n.ends_with("-ppo")), "{sorting:?}");
        assert!(
            c.names(TaskKind::Singulation)
                .contains(&"singulation-s12-rigid".to_string())
        );
        assert!(c.names(TaskKind::Insertion).contains(&"box3d".to_string()));
    }

    #[test]
    fn names_toml_and_the_default_resolve_and_the_rest_is_refused_naming_the_field() {
        let c = catalog();
        let (by_name, text) = c.resolve(TaskKind::Sorting, "sorting-two-modules").unwrap();
        let (short, _) = c.resolve(TaskKind::Sorting, "two-modules").unwrap();
        assert_eq!(by_name, short);
        assert_eq!(c.resolve(TaskKind::Sorting, &text).unwrap().0, by_name);
        assert_eq!(
            c.resolve(TaskKind::Sorting, "").unwrap().0,
            TaskKind::Sorting.default_scenario()
        );
        let (panda, text) = c.resolve(TaskKind::Insertion, "panda_stick").unwrap();
        let Scenario::Insertion(cfg) = &panda else {
            panic!("{panda:?}")
        };
        assert_eq!(cfg.env, InsertionKind::PandaStick);
        assert_eq!(
            Scenario::from_toml(TaskKind::Insertion, &text).unwrap(),
            panda
        );

        let error = c.resolve(TaskKind::Sorting, "no-such").unwrap_err();
        assert_eq!(error.field(), "scenario");
        assert!(error.to_string().contains("sorting-table1"), "{error}");
        assert!(c.resolve(TaskKind::Sorting, "speed = \"fast\"").is_err());
        let huge = "#".repeat(MAX_SCENARIO_BYTES + 1);
        assert_eq!(
            c.resolve(TaskKind::Sorting, &huge).unwrap_err().field(),
            "scenario"
        );
    }

    #[test]
    fn every_papers_table_names_scenarios_metrics_and_controllers_of_its_task() {
        let c = catalog();
        for &task in TaskKind::ALL {
            for table in task.tables() {
                let mut scenarios = Vec::new();
                for column in table.columns {
                    let overrides: Vec<String> =
                        column.overrides.iter().map(|o| o.to_string()).collect();
                    let (_, text) = c.resolve(task, column.scenario).unwrap();
                    let text = crate::scenario::with_overrides(&text, &overrides).unwrap();
                    let scenario = task.scenario_from_toml(&text).unwrap();
                    assert!(
                        !scenarios.contains(&scenario),
                        "{}: {}",
                        table.id,
                        column.label
                    );
                    scenarios.push(scenario);
                }
                for metric in table.metrics {
                    assert!(
                        task.metrics().iter().any(|m| m.name == *metric),
                        "{}: {metric}",
                        table.id
                    );
                }
                for r in table.reported {
                    assert_eq!(r.values.len(), table.columns.len(), "{}", r.label);
                    assert!(table.metrics.contains(&r.metric), "{}", r.metric);
                }
                for baseline in table.baselines {
                    assert!(task.own_controllers().contains(baseline), "{baseline}");
                }
            }
        }
        assert_eq!(TaskKind::Singulation.tables()[0].columns.len(), 6);
        assert_eq!(TaskKind::Insertion.tables()[0].columns.len(), 10);
    }
}
