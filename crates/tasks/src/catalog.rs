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
use crate::insertion::InsertionKind;
use crate::task::{Scenario, TASKS};

/// The scenario files of one directory, read once.
#[derive(Debug, Clone, Default)]
pub struct ScenarioCatalog {
    /// task → file stem → TOML text.
    files: BTreeMap<&'static str, BTreeMap<String, String>>,
}

/// Longest scenario text accepted inline (TOML scenarios are a few kB).
pub const MAX_SCENARIO_BYTES: usize = 64 * 1024;

impl ScenarioCatalog {
    /// Reads every `*.toml` of `dir` that parses as a scenario of one of the tasks (training
    /// configs and other files are skipped). A missing directory gives an empty catalog.
    pub fn load(dir: &Path) -> Self {
        let mut files: BTreeMap<&'static str, BTreeMap<String, String>> = BTreeMap::new();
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
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            if let Some(task) = TASKS
                .into_iter()
                .find(|t| Scenario::from_toml(t, &text).is_ok())
            {
                files
                    .entry(task)
                    .or_default()
                    .insert(stem.to_string(), text);
            }
        }
        Self { files }
    }

    /// The names [`resolve`](Self::resolve) accepts for `task`, sorted.
    pub fn names(&self, task: &str) -> Vec<String> {
        let mut names: Vec<String> = self
            .files
            .get(task)
            .map(|f| f.keys().cloned().collect())
            .unwrap_or_default();
        if task == "insertion" {
            names.extend(InsertionKind::ALL.map(|k| k.name().to_string()));
        }
        names
    }

    /// The scenario `spec` names for `task` and its TOML (empty for the default), errors
    /// naming `field`.
    pub fn resolve(&self, task: &str, spec: &str) -> Result<(Scenario, String), TaskError> {
        let field = "scenario";
        if spec.len() > MAX_SCENARIO_BYTES {
            return Err(TaskError::invalid(
                field,
                format!("{} bytes is more than {MAX_SCENARIO_BYTES}", spec.len()),
            ));
        }
        let spec = spec.trim();
        if spec.is_empty() {
            return Ok((Scenario::default_for(task)?, String::new()));
        }
        if spec.contains('\n') || spec.contains('=') {
            return Ok((Scenario::from_toml(task, spec)?, spec.to_string()));
        }
        // Unknown tasks are reported as such before the name.
        let mut scenario = Scenario::default_for(task)?;
        let files = self.files.get(task);
        let prefixed = format!("{task}-{spec}");
        if let Some(text) = files.and_then(|f| f.get(spec).or_else(|| f.get(&prefixed))) {
            return Ok((Scenario::from_toml(task, text)?, text.clone()));
        }
        if task == "insertion" && InsertionKind::from_name(spec).is_ok() {
            scenario.set_insertion(Some(spec), None)?;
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

    fn catalog() -> ScenarioCatalog {
        ScenarioCatalog::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs"))
    }

    #[test]
    fn the_configs_directory_names_the_papers_scenarios_and_skips_training_configs() {
        let c = catalog();
        let sorting = c.names("sorting");
        assert!(
            sorting.contains(&"sorting-table1".to_string()),
            "{sorting:?}"
        );
        assert!(!sorting.iter().any(|n| n.ends_with("-ppo")), "{sorting:?}");
        assert!(
            c.names("singulation")
                .contains(&"singulation-s12-rigid".to_string())
        );
        assert!(c.names("insertion").contains(&"box3d".to_string()));
    }

    #[test]
    fn names_toml_and_the_default_resolve_and_the_rest_is_refused_naming_the_field() {
        let c = catalog();
        let (by_name, text) = c.resolve("sorting", "sorting-two-modules").unwrap();
        let (short, _) = c.resolve("sorting", "two-modules").unwrap();
        assert_eq!(by_name, short);
        assert_eq!(c.resolve("sorting", &text).unwrap().0, by_name);
        assert_eq!(
            c.resolve("sorting", "").unwrap().0,
            Scenario::default_for("sorting").unwrap()
        );
        let (panda, text) = c.resolve("insertion", "panda_stick").unwrap();
        let Scenario::Insertion(cfg) = &panda else {
            panic!("{panda:?}")
        };
        assert_eq!(cfg.env, InsertionKind::PandaStick);
        assert_eq!(Scenario::from_toml("insertion", &text).unwrap(), panda);

        let error = c.resolve("sorting", "no-such").unwrap_err();
        assert_eq!(error.field(), "scenario");
        assert!(error.to_string().contains("sorting-table1"), "{error}");
        assert_eq!(c.resolve("juggling", "x").unwrap_err().field(), "task");
        assert!(c.resolve("sorting", "speed = \"fast\"").is_err());
        let huge = "#".repeat(MAX_SCENARIO_BYTES + 1);
        assert_eq!(c.resolve("sorting", &huge).unwrap_err().field(), "scenario");
    }
}
