//! The seed papers' tables of a task (`TaskKind::tables`) filled from the records: a row per
//! policy, labelled as the papers name it (`TrainConfig::policy_label`: `S3-SAC`,
//! `MSVF-PPO`), with its best evaluation on each column's scenario, and a row per baseline
//! controller evaluated on that column's episodes.
//!
//! An evaluation lands in a column when its scenario is the column's: both are resolved
//! (catalog names, TOML, overrides) and compared as scenarios, not as strings, so an
//! evaluation of `insertion-box2d.toml` during training and one asked for as `box2d` meet.
//! An evaluation with no scenario of its own (during training, or `Evaluate` with none) is
//! of its run's scenario, overrides included.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;

use actuate_proto::common::v1::MetricSummary as PbSummary;
use actuate_proto::training::v1 as pb;
use actuate_store::{Baseline, Evaluation, MetricSummary, Run};
use actuate_tasks::{PaperTable, Scenario, ScenarioCatalog, TaskKind};

use crate::jobs::{JobSpec, JobsConfig, prepare};

/// Episodes and seed of a column with no policy cell, for its baselines (ours).
pub const DEFAULT_EPISODES: u32 = 20;

/// What a table needs of a run: the policy's label and the scenario it trained on.
struct RunInfo {
    label: String,
    scenario: Scenario,
    /// Its config's `env.scenario`, as in-training evaluations record it.
    scenario_path: String,
}

/// The records a task's tables are filled from.
pub struct Records {
    /// Every evaluation of the task's checkpoints, with its run id.
    pub evaluations: Vec<(i64, Evaluation)>,
    /// Those runs.
    pub runs: HashMap<i64, Run>,
    /// The task's controller evaluations.
    pub baselines: Vec<Baseline>,
}

/// `task`'s tables from `records`, scenarios resolved with `catalog` and runs' specs with
/// `config` (a run whose spec no longer resolves, say its config file is gone, is left out).
pub fn tables<'a>(
    task: TaskKind,
    catalog: &ScenarioCatalog,
    config: &JobsConfig,
    records: &'a Records,
) -> Vec<pb::PaperTable> {
    // Runs of one config differ in their seed, name and group: each spec resolved once.
    let mut specs: HashMap<String, Option<Arc<RunInfo>>> = HashMap::new();
    let runs: HashMap<i64, Arc<RunInfo>> = records
        .runs
        .iter()
        .filter_map(|(&id, run)| {
            let info = specs
                .entry(spec_key(&run.spec_json))
                .or_insert_with(|| run_info(run, config).map(Arc::new));
            Some((id, info.clone()?))
        })
        .collect();
    // Each scenario named resolved once.
    let mut named: HashMap<&str, Option<Scenario>> = HashMap::new();
    let mut resolve = |name: &'a str| {
        named
            .entry(name)
            .or_insert_with(|| catalog.resolve(task, name).ok().map(|(s, _)| s))
            .clone()
    };
    let evaluated: Vec<(&RunInfo, i64, &Evaluation, Scenario)> = records
        .evaluations
        .iter()
        .filter_map(|(run_id, e)| {
            let info = runs.get(run_id)?;
            let scenario = if e.scenario.is_empty() || e.scenario == info.scenario_path {
                info.scenario.clone()
            } else {
                resolve(&e.scenario)?
            };
            Some((info.as_ref(), *run_id, e, scenario))
        })
        .collect();
    let baselines: Vec<(&Baseline, Scenario)> = records
        .baselines
        .iter()
        .filter_map(|b| Some((b, resolve(&b.scenario)?)))
        .collect();
    task.tables()
        .iter()
        .map(|table| fill(table, catalog, task, &evaluated, &baselines))
        .collect()
}

/// What of a run's spec decides its label and scenario: the spec without its seed, total
/// steps, name, group and time limit, none of which they depend on (the raw text where it
/// does not parse).
fn spec_key(spec_json: &str) -> String {
    match serde_json::from_str::<JobSpec>(spec_json) {
        // The older records' `env` and `region` (never written) as the overrides they are.
        Ok(spec) => serde_json::to_string(&JobSpec {
            name: String::new(),
            seed: None,
            total_steps: None,
            group: String::new(),
            max_minutes: None,
            overrides: spec.all_overrides(),
            ..spec
        })
        .unwrap_or_else(|_| spec_json.to_string()),
        Err(_) => spec_json.to_string(),
    }
}

fn run_info(run: &Run, config: &JobsConfig) -> Option<RunInfo> {
    let prepared = serde_json::from_str::<JobSpec>(&run.spec_json)
        .map_err(|e| e.to_string())
        .and_then(|spec| prepare(&spec, config).map_err(|e| e.message));
    let p = match prepared {
        Ok(p) => p,
        Err(why) => {
            tracing::debug!(run_id = run.id, %why, "a run's spec does not resolve: left out of the tables");
            return None;
        }
    };
    Some(RunInfo {
        label: p.cfg.policy_label(),
        scenario: p.scenario,
        scenario_path: p
            .cfg
            .env
            .scenario
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
    })
}

/// A column's scenario as sent back to clients (the name, or TOML with its overrides) and as
/// resolved (none where the catalog lacks the file).
fn column_scenario(
    task: TaskKind,
    catalog: &ScenarioCatalog,
    name: &str,
    overrides: &[&str],
) -> (String, Option<Scenario>) {
    let Ok((scenario, text)) = catalog.resolve(task, name) else {
        return (name.to_string(), None);
    };
    if overrides.is_empty() {
        return (name.to_string(), Some(scenario));
    }
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    match actuate_tasks::scenario::with_overrides(&text, &overrides)
        .and_then(|t| Ok((task.scenario_from_toml(&t)?, t)))
    {
        Ok((scenario, text)) => (text, Some(scenario)),
        Err(_) => (name.to_string(), None),
    }
}

fn fill(
    table: &PaperTable,
    catalog: &ScenarioCatalog,
    task: TaskKind,
    evaluated: &[(&RunInfo, i64, &Evaluation, Scenario)],
    baselines: &[(&Baseline, Scenario)],
) -> pb::PaperTable {
    let columns: Vec<(String, Option<Scenario>)> = table
        .columns
        .iter()
        .map(|c| column_scenario(task, catalog, c.scenario, c.overrides))
        .collect();
    let main = table.metrics.first().copied().unwrap_or("mean_return");
    let score = |e: &Evaluation| e.metrics.get(main).map_or(f64::NEG_INFINITY, |m| m.mean);
    // label → column → (the best evaluation and its run, the runs evaluated there).
    type Best<'a> = (Option<(i64, &'a Evaluation)>, BTreeSet<i64>);
    let mut policies: BTreeMap<&str, Vec<Best<'_>>> = BTreeMap::new();
    for (info, run_id, e, scenario) in evaluated {
        let Some(col) = columns.iter().position(|c| c.1.as_ref() == Some(scenario)) else {
            continue;
        };
        let row = policies
            .entry(info.label.as_str())
            .or_insert_with(|| vec![(None, BTreeSet::new()); columns.len()]);
        let (best, runs) = &mut row[col];
        runs.insert(*run_id);
        // Ties go to the newer evaluation (the records come oldest first).
        if best.is_none_or(|(_, b)| score(e) >= score(b)) {
            *best = Some((*run_id, *e));
        }
    }
    let cell = |e: &Evaluation, run_id: i64, runs: usize| pb::PaperCell {
        evaluation_id: e.id,
        run_id,
        checkpoint_id: e.checkpoint_id,
        episodes: e.episodes,
        seed: e.seed,
        metrics: metrics_of(table, &e.metrics),
        runs: runs as u32,
    };
    let mut rows: Vec<pb::PaperRow> = policies
        .iter()
        .map(|(label, cols)| pb::PaperRow {
            label: label.to_string(),
            controller: String::new(),
            cells: cols
                .iter()
                .map(|(best, runs)| match best {
                    Some((run_id, e)) => cell(e, *run_id, runs.len()),
                    None => pb::PaperCell::default(),
                })
                .collect(),
        })
        .collect();
    // The episodes a column's baselines run: its policy cell with the most episodes.
    let episodes: Vec<(u32, u64)> = (0..columns.len())
        .map(|col| {
            rows.iter()
                .map(|r| &r.cells[col])
                .filter(|c| c.evaluation_id != 0)
                .max_by_key(|c| c.episodes)
                .map_or((DEFAULT_EPISODES, 0), |c| (c.episodes, c.seed))
        })
        .collect();
    for controller in table.baselines {
        let cells = columns
            .iter()
            .zip(&episodes)
            .map(|((_, scenario), &(n, seed))| {
                baselines
                    .iter()
                    .rev()
                    .find(|(b, s)| {
                        b.controller == *controller
                            && b.episodes == n
                            && b.seed == seed
                            && Some(s) == scenario.as_ref()
                    })
                    .map_or_else(pb::PaperCell::default, |(b, _)| pb::PaperCell {
                        evaluation_id: b.id,
                        episodes: b.episodes,
                        seed: b.seed,
                        metrics: metrics_of(table, &b.metrics),
                        ..Default::default()
                    })
            })
            .collect();
        rows.push(pb::PaperRow {
            label: controller.to_string(),
            controller: controller.to_string(),
            cells,
        });
    }
    pb::PaperTable {
        id: table.id.into(),
        title: table.title.into(),
        source: table.source.into(),
        metrics: table.metrics.iter().map(|m| m.to_string()).collect(),
        columns: columns
            .into_iter()
            .zip(table.columns)
            .zip(episodes)
            .map(|(((scenario, _), c), (episodes, seed))| pb::PaperColumn {
                label: c.label.into(),
                scenario,
                episodes,
                seed,
            })
            .collect(),
        rows,
    }
}

/// The table's metrics of `metrics`, in the table's order.
fn metrics_of(table: &PaperTable, metrics: &BTreeMap<String, MetricSummary>) -> Vec<PbSummary> {
    table
        .metrics
        .iter()
        .filter_map(|name| {
            let m = metrics.get(*name)?;
            Some(PbSummary {
                name: name.to_string(),
                mean: m.mean,
                ci95: m.ci95,
                n: m.n,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use actuate_store::RunStatus;

    use super::*;

    fn configs() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
    }

    fn run(id: i64, config: &str, overrides: &[&str]) -> Run {
        let spec = JobSpec {
            config_toml: std::fs::read_to_string(configs().join(format!("{config}.toml"))).unwrap(),
            overrides: overrides.iter().map(|o| o.to_string()).collect(),
            ..Default::default()
        };
        Run {
            id,
            name: config.into(),
            task: "insertion".into(),
            algorithm: "ppo".into(),
            spec_json: serde_json::to_string(&spec).unwrap(),
            seed: 0,
            group: String::new(),
            status: RunStatus::Succeeded,
            total_steps: 1,
            created_ms: 0,
            started_ms: None,
            finished_ms: None,
            error: None,
        }
    }

    fn metrics(success: f64) -> BTreeMap<String, MetricSummary> {
        let m = |mean| MetricSummary {
            mean,
            ci95: 0.0,
            n: 10,
        };
        [
            ("mean_return".to_string(), m(1.0)),
            ("success_rate".to_string(), m(success)),
        ]
        .into()
    }

    fn evaluation(id: i64, checkpoint_id: i64, scenario: &str, success: f64) -> Evaluation {
        Evaluation {
            id,
            checkpoint_id,
            scenario: scenario.into(),
            episodes: 10,
            seed: 3,
            metrics: metrics(success),
            created_ms: 0,
        }
    }

    #[test]
    fn evaluations_land_in_the_columns_of_their_scenarios_and_baselines_on_their_episodes() {
        let config = JobsConfig {
            scenarios: configs(),
            ..Default::default()
        };
        let catalog = ScenarioCatalog::load(&configs());
        // Two MSVF-PPO runs on Box2D (one on 𝒢 by override) and an MLP-PPO run on Box3D.
        let runs: HashMap<i64, Run> = [
            (1, run(1, "insertion-box2d-msvf-ppo", &[])),
            (
                2,
                run(2, "insertion-box2d-msvf-ppo", &["scenario.region=G"]),
            ),
            (3, run(3, "insertion-box3d-mlp-ppo", &[])),
        ]
        .into();
        let g_box2d = &TaskKind::Insertion.tables()[0].columns[1];
        let (g_toml, _) = column_scenario(
            TaskKind::Insertion,
            &catalog,
            g_box2d.scenario,
            g_box2d.overrides,
        );
        let evaluations = vec![
            // In training (the config's path), asked for by name, and on 𝒢 as TOML.
            (1, evaluation(10, 100, "insertion-box2d.toml", 0.5)),
            (1, evaluation(11, 101, "box2d", 0.9)),
            (1, evaluation(12, 101, &g_toml, 0.7)),
            (2, evaluation(13, 200, "", 0.8)),
            (3, evaluation(14, 300, "", 1.0)),
            // A built-in variant's name, and a scenario that no longer resolves (skipped).
            (3, evaluation(15, 301, "lshape2d", 0.2)),
            (3, evaluation(16, 301, "nowhere", 0.3)),
        ];
        let baseline = |id, scenario: &str, episodes, seed| Baseline {
            id,
            task: "insertion".into(),
            controller: "scripted".into(),
            scenario: scenario.into(),
            episodes,
            seed,
            metrics: metrics(0.6),
            created_ms: 0,
        };
        let baselines = vec![
            baseline(1, "box2d", 10, 3),
            // Other episodes than the column's policies: not its cell.
            baseline(2, "box3d", 20, 0),
        ];
        let records = Records {
            evaluations,
            runs,
            baselines,
        };
        let tables = tables(TaskKind::Insertion, &catalog, &config, &records);
        let t = &tables[0];
        assert_eq!(t.metrics, ["success_rate"]);
        assert_eq!(t.columns[1].scenario, g_toml);
        assert_eq!(t.columns[0].scenario, "box2d");
        let labels: Vec<&str> = t.rows.iter().map(|r| r.label.as_str()).collect();
        assert_eq!(
            labels,
            ["MLP-PPO", "MSVF-PPO", "scripted", "linear_attractor"]
        );
        let msvf = &t.rows[1].cells;
        // Box2D 𝒯: the better of the in-training and the named evaluation, one run.
        assert_eq!((msvf[0].evaluation_id, msvf[0].runs), (11, 1));
        assert_eq!(msvf[0].metrics[0].mean, 0.9);
        // Box2D 𝒢: run 2's own scenario and run 1's TOML one, the best (0.8) of two runs.
        assert_eq!(
            (msvf[1].evaluation_id, msvf[1].run_id, msvf[1].runs),
            (13, 2, 2)
        );
        assert_eq!(msvf[1].checkpoint_id, 200);
        let mlp = &t.rows[0].cells;
        assert_eq!(mlp[4].evaluation_id, 14, "Box3D 𝒯");
        assert_eq!(mlp[2].evaluation_id, 15, "LShape2D 𝒯");
        assert!(
            mlp.iter()
                .enumerate()
                .all(|(i, c)| i == 2 || i == 4 || c.evaluation_id == 0)
        );
        // The columns' episodes are their policies'; the baselines' cells match them.
        assert_eq!((t.columns[0].episodes, t.columns[0].seed), (10, 3));
        assert_eq!(
            (t.columns[3].episodes, t.columns[3].seed),
            (DEFAULT_EPISODES, 0)
        );
        let scripted = &t.rows[2];
        assert_eq!(scripted.controller, "scripted");
        assert_eq!(scripted.cells[0].evaluation_id, 1);
        assert_eq!(
            scripted.cells[4].evaluation_id, 0,
            "box3d at 20 episodes ≠ 10"
        );
        assert!(t.rows[3].cells.iter().all(|c| c.evaluation_id == 0));
    }

    #[test]
    fn runs_of_one_config_share_a_spec_key_whatever_their_seed_and_name() {
        let spec = |name: &str, seed, overrides: &[&str], env: Option<&str>| {
            serde_json::to_string(&JobSpec {
                name: name.into(),
                config_toml: "algorithm = \"ppo\"\n".into(),
                seed,
                group: format!("g-{name}"),
                overrides: overrides.iter().map(|o| o.to_string()).collect(),
                env: env.map(str::to_string),
                ..Default::default()
            })
            .unwrap()
        };
        let key = |json: &str| spec_key(json);
        assert_eq!(
            key(&spec("a", Some(1), &[], None)),
            key(&spec("b", Some(2), &[], None))
        );
        assert_ne!(
            key(&spec("a", None, &["scenario.region=G"], None)),
            key(&spec("a", None, &[], None))
        );
        // The older records' env field is the override it stands for (it is never written, so
        // spell the record out).
        let legacy =
            r#"{"name":"","config_toml":"algorithm = \"ppo\"\n","group":"","env":"box3d"}"#;
        assert_eq!(
            key(legacy),
            key(&spec("", None, &["scenario.env=box3d"], None))
        );
        assert_eq!(key("not json"), "not json");
    }
}
