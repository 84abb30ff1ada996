//! Checkpoints: a directory with `model.safetensors` (the networks), `train.safetensors` (the
//! optimiser moments, replay buffer and current observation rows) and `manifest.json`, which
//! makes the directory self-describing: task and scenario, the observation and action contract
//! (shapes, bounds, units, normalisation statistics), algorithm and configuration, tensor
//! structure, training step, seed, code version, and the exact state of the envs and the RNG,
//! so resuming continues the same run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use actuate_tasks::{BoxSpace, EnvSpec, ObservationSpace, VecEnvSnapshot};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::error::{Result, RlError};
use crate::learner::{Parts, TensorMap};
use crate::normalize::RunningMeanStd;
use crate::rollout::EpisodeTracker;
use crate::state::StateConfig;

/// The manifest's format tag.
pub const FORMAT: &str = "actuate-checkpoint/1";

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// Run name.
    pub name: Option<String>,
    /// Task.
    pub task: actuate_tasks::TaskKind,
    /// Env fidelity (`kinematic`, `rigid`, …).
    pub fidelity: String,
    /// The scenario file's text ("" for the task's default).
    pub scenario_toml: String,
    /// `ppo` or `sac`.
    pub algorithm: String,
    /// The full training configuration.
    pub config: TrainConfig,
    /// What the policy reads.
    pub observation: ObservationSpace,
    /// What the policy writes.
    pub action: BoxSpace,
    /// How observations become network rows.
    pub state: StateConfig,
    /// Values per network row.
    pub encoded_dim: usize,
    /// Observation normalisation statistics (when normalising).
    pub normalization: Option<RunningMeanStd>,
    /// Every model tensor's shape, by name.
    pub structure: BTreeMap<String, Vec<usize>>,
    /// Env steps trained.
    pub step: u64,
    /// Updates (PPO iterations or SAC gradient steps' reporting periods) done.
    pub updates: u64,
    /// The run's seed.
    pub seed: u64,
    /// `actuate-rl` version and git commit.
    pub code_version: String,
    /// Seconds of training so far.
    pub wall_s: f64,
    /// The envs, exactly (for resuming).
    pub envs: VecEnvSnapshot,
    /// Episode bookkeeping (for resuming).
    pub episodes: EpisodeTracker,
    /// The learner's own counters, statistics and RNG.
    pub learner: serde_json::Value,
    /// The run's best in-training evaluation so far (for resuming its bookkeeping; the run
    /// directory's `best.json` says the same).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<BestEval>,
}

/// The checkpoint of a run whose in-training evaluation had the highest mean return so far
/// (Stable-Baselines3's `EvalCallback` keeps its `best_model` by the same rule), or the highest
/// task metric `eval.best_by` names: what a user deploys when the last checkpoint is not the
/// best one. Written as `best.json` beside the
/// run's checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestEval {
    /// Env steps at that evaluation.
    pub step: u64,
    /// The checkpoint's directory name in the run directory (`step-<N>`).
    pub checkpoint: String,
    /// Its evaluation's mean return (the training reward, over `eval.episodes` episodes).
    pub eval_mean_return: f64,
    /// Its evaluation's task metrics (means).
    pub eval_metrics: std::collections::BTreeMap<String, f64>,
    /// The rule that made it the best (`eval.best_by`: `mean_return` or a task metric).
    #[serde(default = "mean_return")]
    pub best_by: String,
}

fn mean_return() -> String {
    crate::config::MEAN_RETURN.into()
}

impl BestEval {
    /// The evaluation's score under its `best_by` rule, then its mean return (the tie-break):
    /// a later evaluation is the new best when its score is higher.
    /// (The rule's metric is always in `eval_metrics`: the trainer refuses an evaluation
    /// without it; `mean_return` is not a metric, so it scores by the return.)
    pub fn score(&self) -> (f64, f64) {
        let r = self.eval_mean_return;
        (
            self.eval_metrics.get(&self.best_by).copied().unwrap_or(r),
            r,
        )
    }
}

/// The name of the best-checkpoint record in a run directory.
pub const BEST_FILE: &str = "best.json";

/// Writes `best` to `run_dir/best.json`, whole or not at all (a temporary file renamed).
pub fn write_best(run_dir: &Path, best: &BestEval) -> Result<()> {
    let path = run_dir.join(BEST_FILE);
    let tmp = run_dir.join(format!("{BEST_FILE}.partial"));
    let json = serde_json::to_string_pretty(best).expect("records serialise");
    std::fs::write(&tmp, json).map_err(|e| RlError::io(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| RlError::io(&path, e))
}

/// Makes `run_dir`'s `best.json` say `best`: written when there is one, removed when there is
/// none yet (a fresh run in a directory an earlier run left one in), so that a run, or a run
/// resumed from an earlier checkpoint than its last, never shows another run's best.
pub fn sync_best(run_dir: &Path, best: Option<&BestEval>) -> Result<()> {
    match best {
        Some(b) => write_best(run_dir, b),
        None => match std::fs::remove_file(run_dir.join(BEST_FILE)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(RlError::io(run_dir.join(BEST_FILE), e))
            }
            _ => Ok(()),
        },
    }
}

/// The version string written into manifests.
pub fn code_version() -> String {
    format!(
        "actuate-rl {} ({})",
        env!("CARGO_PKG_VERSION"),
        option_env!("ACTUATE_GIT_COMMIT").unwrap_or("unknown commit")
    )
}

/// Writes a checkpoint to `dir` (created; an existing checkpoint there is replaced only once
/// the new one is complete: files are written to a temporary directory and renamed).
pub fn save(dir: &Path, manifest: &Manifest, parts: &Parts) -> Result<()> {
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| RlError::io(parent, e))?;
    let tmp = dir.with_extension("partial");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| RlError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| RlError::io(&tmp, e))?;
    let model: std::collections::HashMap<_, _> = parts.model.iter().cloned().collect();
    candle_core::safetensors::save(&model, tmp.join("model.safetensors"))?;
    let train: std::collections::HashMap<_, _> = parts.train.iter().cloned().collect();
    candle_core::safetensors::save(&train, tmp.join("train.safetensors"))?;
    let json = serde_json::to_string_pretty(manifest).expect("manifests serialise");
    let mpath = tmp.join("manifest.json");
    std::fs::write(&mpath, json).map_err(|e| RlError::io(&mpath, e))?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| RlError::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| RlError::io(dir, e))?;
    Ok(())
}

/// A checkpoint read back.
pub struct Loaded {
    /// The directory.
    pub dir: PathBuf,
    /// `manifest.json`.
    pub manifest: Manifest,
    /// `model.safetensors`.
    pub model: TensorMap,
}

/// Reads the manifest and the model tensors of `dir`, checking the format and that every
/// tensor the manifest lists is there with its shape.
pub fn load(dir: &Path) -> Result<Loaded> {
    let mpath = dir.join("manifest.json");
    let text = std::fs::read_to_string(&mpath).map_err(|e| RlError::io(&mpath, e))?;
    let manifest: Manifest = serde_json::from_str(&text)
        .map_err(|e| RlError::checkpoint(dir, format!("manifest.json: {e}")))?;
    if manifest.format != FORMAT {
        return Err(RlError::checkpoint(
            dir,
            format!("format {:?}, expected {FORMAT:?}", manifest.format),
        ));
    }
    let model =
        candle_core::safetensors::load(dir.join("model.safetensors"), &candle_core::Device::Cpu)
            .map_err(|e| RlError::checkpoint(dir, format!("model.safetensors: {e}")))?;
    for (name, shape) in &manifest.structure {
        match model.get(name) {
            Some(t) if t.dims() == shape.as_slice() => {}
            Some(t) => {
                return Err(RlError::checkpoint(
                    dir,
                    format!(
                        "tensor {name}: shape {:?}, manifest says {shape:?}",
                        t.dims()
                    ),
                ));
            }
            None => return Err(RlError::checkpoint(dir, format!("tensor {name} missing"))),
        }
    }
    Ok(Loaded {
        dir: dir.to_path_buf(),
        manifest,
        model,
    })
}

/// The training tensors of `dir`.
pub fn load_train(dir: &Path) -> Result<TensorMap> {
    candle_core::safetensors::load(dir.join("train.safetensors"), &candle_core::Device::Cpu)
        .map_err(|e| RlError::checkpoint(dir, format!("train.safetensors: {e}")))
}

/// Refuses an env whose spaces differ from the checkpoint's contract, saying what differs.
pub fn check_contract(dir: &Path, manifest: &Manifest, spec: &EnvSpec) -> Result<()> {
    let shape = |o: &ObservationSpace| match o {
        ObservationSpace::Box(b) => format!("vector {:?}", b.shape),
        ObservationSpace::Set { item, max_items } => {
            format!("set of ≤{max_items} × {:?}", item.shape)
        }
    };
    if spec.task != manifest.task {
        return Err(RlError::checkpoint(
            dir,
            format!(
                "trained on task {}, the env is {}",
                manifest.task, spec.task
            ),
        ));
    }
    let (want, got) = (&manifest.action, &spec.action);
    if want.shape != got.shape || want.low != got.low || want.high != got.high {
        return Err(RlError::checkpoint(
            dir,
            format!(
                "action space: the policy writes {:?} in [{:?}, {:?}], the env takes {:?} in [{:?}, {:?}]",
                want.shape, want.low, want.high, got.shape, got.low, got.high
            ),
        ));
    }
    let compatible = match (&manifest.observation, &spec.observation) {
        (ObservationSpace::Box(a), ObservationSpace::Box(b)) => a.shape == b.shape,
        (ObservationSpace::Set { item: a, .. }, ObservationSpace::Set { item: b, .. }) => {
            a.shape == b.shape
        }
        _ => false,
    };
    if !compatible {
        return Err(RlError::checkpoint(
            dir,
            format!(
                "observation space: the policy reads {}, the env gives {}",
                shape(&manifest.observation),
                shape(&spec.observation)
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(by: &str, pass_rate: f64, ret: f64) -> BestEval {
        BestEval {
            step: 0,
            checkpoint: "step-0".into(),
            eval_mean_return: ret,
            eval_metrics: [("pass_rate".to_string(), pass_rate)].into(),
            best_by: by.into(),
        }
    }

    #[test]
    fn the_best_is_the_highest_metric_then_the_highest_return() {
        let by = |rule| {
            let better = |a: BestEval, b: BestEval| a.score() > b.score();
            (
                better(eval(rule, 0.99, 3000.0), eval(rule, 0.98, 3300.0)),
                better(eval(rule, 0.98, 3300.0), eval(rule, 0.98, 3200.0)),
                better(eval(rule, 0.98, 3200.0), eval(rule, 0.98, 3200.0)),
            )
        };
        // More passed wins at a lower return; equal pass rates go to the higher return; an
        // equal evaluation is no new best (the earlier checkpoint stays).
        assert_eq!(by("pass_rate"), (true, true, false));
        // SB3's rule: the return alone.
        assert_eq!(by("mean_return"), (false, true, false));
    }

    #[test]
    fn a_record_without_a_rule_is_by_return() {
        let old = r#"{"step": 5, "checkpoint": "step-5", "eval_mean_return": 1.5,
                      "eval_metrics": {"pass_rate": 0.5}}"#;
        let b: BestEval = serde_json::from_str(old).unwrap();
        assert_eq!((b.best_by.as_str(), b.score()), ("mean_return", (1.5, 1.5)));
    }
}
