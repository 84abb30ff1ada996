//! Training configuration files (TOML): which task and scenario, which algorithm with which
//! hyperparameters, how states are encoded, when to evaluate and checkpoint. Unknown keys,
//! wrong types and out-of-range values are refused with the key named.

use std::path::{Path, PathBuf};

use actuate_tasks::starts::ControllerStartsConfig;
use serde::{Deserialize, Serialize};

use crate::demonstrations::DemoConfig;
use crate::error::{Result, RlError};
use crate::ppo::PpoConfig;
use crate::sac::SacConfig;
use crate::state::StateConfig;
use crate::structure::StructureConfig;

/// The learning algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// Proximal policy optimisation.
    Ppo,
    /// Soft actor-critic.
    Sac,
}

/// The envs to train on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// The task (a name of the registry: `pendulum`, `singulation`, `sorting`, `insertion`).
    pub task: actuate_tasks::TaskKind,
    /// Scenario file, relative to this config file; the task's default when absent.
    #[serde(default)]
    pub scenario: Option<PathBuf>,
    /// Envs stepped together (1).
    #[serde(default = "one")]
    pub num_envs: usize,
    /// Threads stepping them (1).
    #[serde(default = "one")]
    pub threads: usize,
    /// `[env.controller_starts]`: start part of the training episodes along a baseline
    /// controller's rollout ([`actuate_tasks::starts`]; ours, off when absent). Evaluation
    /// keeps the scenario's own starts.
    #[serde(default)]
    pub controller_starts: Option<ControllerStartsConfig>,
}

fn one() -> usize {
    1
}

fn thousand() -> u64 {
    1000
}

/// [`EvalConfig::best_by`]'s default: the evaluation's mean return.
pub const MEAN_RETURN: &str = "mean_return";

/// Evaluation during and after training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Episodes per evaluation (10).
    pub episodes: u64,
    /// Seed of the evaluation episodes (1,000,000: apart from training seeds).
    pub seed: u64,
    /// Evaluate every this many env steps; 0: only at the end.
    pub every_steps: u64,
    /// What makes an evaluation the run's best (`best.json`): `mean_return` (Stable-Baselines3
    /// `EvalCallback`'s rule, the default) or one of the task's metrics where more is better
    /// (the registry's `selectable` metrics: singulation `pass_rate`, `pooled_pass_rate`,
    /// `efficiency_pph`, `pph`; sorting `accuracy`, `pooled_accuracy`, `pph`; insertion
    /// `success_rate`), ties going to the higher mean return. `pass_rate` is the mean of the
    /// episodes' rates, `pooled_pass_rate` parcels passed over parcels out across all the
    /// episodes, which one short jammed episode moves far less. Ours: a task's target is
    /// often its metric, not the return the learner shapes.
    pub best_by: String,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            episodes: 10,
            seed: 1_000_000,
            every_steps: 0,
            best_by: MEAN_RETURN.into(),
        }
    }
}

/// A training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Run name (reports, checkpoint manifests).
    #[serde(default)]
    pub name: Option<String>,
    /// `ppo` or `sac`.
    pub algorithm: Algorithm,
    /// Env steps to train for (all envs together).
    pub total_steps: u64,
    /// Seed of the networks, the sampling and the envs (0); `--seed` overrides it.
    #[serde(default)]
    pub seed: u64,
    /// Threads of candle's CPU kernels (1: measured fastest for these small networks on
    /// 2 cores).
    #[serde(default = "one")]
    pub candle_threads: usize,
    /// Save a checkpoint every this many env steps (0: only at the end).
    #[serde(default)]
    pub checkpoint_every_steps: u64,
    /// SAC: a progress point every this many env steps (1,000); PPO reports every iteration.
    #[serde(default = "thousand")]
    pub report_every_steps: u64,
    /// The envs.
    pub env: EnvConfig,
    /// State encoding (`flat` for vector observations).
    #[serde(default = "flat")]
    pub state: StateConfig,
    /// PPO hyperparameters (used when `algorithm = "ppo"`).
    #[serde(default)]
    pub ppo: PpoConfig,
    /// SAC hyperparameters (used when `algorithm = "sac"`).
    #[serde(default)]
    pub sac: SacConfig,
    /// Evaluation.
    #[serde(default)]
    pub eval: EvalConfig,
    /// Behaviour cloning from a controller before learning (PPO only; none by default).
    #[serde(default)]
    pub demonstrations: Option<DemoConfig>,
    /// A checkpoint directory this run starts from (none: the networks' initialisation).
    /// Every network's weights and the observation statistics are the checkpoint's, but for
    /// how much the run explores: PPO's σ starts at this run's `ppo.log_std_init` (cloning
    /// fits the mean only), SAC's α at `sac.ent_coef_init`. The optimiser, the counters and
    /// the envs start fresh, as in a new run (`actuate train --resume` continues one). The
    /// checkpoint must come from the same algorithm, on the same spaces, with networks that
    /// compute the same way (structure, activation, action mapping, encoding), and it
    /// replaces `[demonstrations]` (a cloned policy saved as `step-0000000000` is started from
    /// without cloning again). Ours: seed 002 trains from scratch. `actuate train` reads a
    /// relative path from the config file's directory, as `env.scenario`; its `--init-from`
    /// sets the key from the command line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<PathBuf>,
}

/// The keys of a config that hold paths relative to its file.
pub const PATH_KEYS: &[&str] = &["env.scenario", "init_from"];

fn flat() -> StateConfig {
    StateConfig::Flat
}

impl TrainConfig {
    /// The policy as the papers' tables name it: the state module where the observation is a
    /// set (seed 000: `S3`, `DeepSet`, `Zero-padding`), the mean's structure (seed 002: `MLP`,
    /// `Residual`, `MSVF`; left out after a state module when it is the plain MLP) and the
    /// algorithm: `S3-SAC`, `MSVF-PPO`, `MLP-PPO`.
    pub fn policy_label(&self) -> String {
        let (algorithm, structure) = match self.algorithm {
            Algorithm::Ppo => ("PPO", &self.ppo.structure),
            Algorithm::Sac => ("SAC", &self.sac.structure),
        };
        let state = match self.state {
            StateConfig::Flat => None,
            StateConfig::ZeroPad { .. } => Some("Zero-padding"),
            StateConfig::S3 { .. } => Some("S3"),
            StateConfig::DeepSet { .. } => Some("DeepSet"),
        };
        let structure = match structure {
            StructureConfig::Mlp if state.is_some() => None,
            StructureConfig::Mlp => Some("MLP"),
            StructureConfig::Residual { .. } => Some("Residual"),
            StructureConfig::Msvf(_) => Some("MSVF"),
        };
        [state, structure, Some(algorithm)]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("-")
    }

    /// Parses and checks `text`.
    pub fn from_toml(text: &str) -> Result<Self> {
        Self::from_toml_with_overrides(text, &[])
    }

    /// Parses and checks `text` with `overrides` of its keys applied (`dotted.key=VALUE`,
    /// see [`actuate_tasks::scenario::with_overrides`]); a bad one is refused by its key.
    pub fn from_toml_with_overrides(text: &str, overrides: &[String]) -> Result<Self> {
        let as_config = |e| match e {
            actuate_tasks::TaskError::Scenario { key, message } => RlError::config(key, message),
            other => RlError::Task(other),
        };
        let text = actuate_tasks::scenario::with_overrides(text, overrides).map_err(as_config)?;
        let cfg: Self = actuate_tasks::scenario::parse(&text).map_err(as_config)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads, parses and checks a config file.
    pub fn from_file(path: &Path) -> Result<Self> {
        Self::from_file_with_overrides(path, &[])
    }

    /// [`from_file`](Self::from_file) with `overrides` applied, as
    /// [`from_toml_with_overrides`](Self::from_toml_with_overrides). The file may extend
    /// another ([`actuate_tasks::scenario::read_extended`]; its relative paths, `env.scenario`
    /// and `init_from`, keep naming what they named from the base's directory).
    pub fn from_file_with_overrides(path: &Path, overrides: &[String]) -> Result<Self> {
        Self::from_toml_with_overrides(&Self::read_file(path)?, overrides)
    }

    /// The text of the config file at `path`, its `extends` chain resolved.
    pub fn read_file(path: &Path) -> Result<String> {
        std::fs::metadata(path).map_err(|e| RlError::io(path, e))?;
        actuate_tasks::scenario::read_extended(path, PATH_KEYS).map_err(|e| match e {
            actuate_tasks::TaskError::Scenario { key, message } => RlError::config(key, message),
            other => RlError::Task(other),
        })
    }

    /// Checks every value, naming the key of the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.total_steps == 0 {
            return Err(RlError::config("total_steps", "need at least 1"));
        }
        if self.env.num_envs == 0 || self.env.num_envs > 4096 {
            return Err(RlError::config("env.num_envs", "must be in 1..=4096"));
        }
        if self.env.threads == 0 || self.env.threads > 256 {
            return Err(RlError::config("env.threads", "must be in 1..=256"));
        }
        if self.candle_threads == 0 || self.candle_threads > 256 {
            return Err(RlError::config("candle_threads", "must be in 1..=256"));
        }
        if self.report_every_steps == 0 {
            return Err(RlError::config("report_every_steps", "need at least 1"));
        }
        let selectable = crate::eval::selectable_metrics(self.env.task);
        if self.eval.best_by != MEAN_RETURN && !selectable.contains(&self.eval.best_by.as_str()) {
            return Err(RlError::config(
                "eval.best_by",
                format!(
                    "{:?} is not {MEAN_RETURN} or a {} metric where more is better ({})",
                    self.eval.best_by,
                    self.env.task,
                    selectable.join(", ")
                ),
            ));
        }
        if self.eval.episodes == 0 {
            return Err(RlError::config("eval.episodes", "need at least 1"));
        }
        if let Some(d) = &self.demonstrations {
            if self.algorithm != Algorithm::Ppo {
                return Err(RlError::config(
                    "demonstrations",
                    "behaviour cloning is implemented for PPO only",
                ));
            }
            d.validate()?;
            if self.init_from.is_some() {
                return Err(RlError::config(
                    "init_from",
                    "a run starts from a checkpoint or from demonstrations, not both",
                ));
            }
        }
        // Both sections, whichever runs: a bad value is bad wherever it is.
        self.ppo.validate(self.env.num_envs)?;
        self.sac.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = "algorithm = \"ppo\"\ntotal_steps = 1000\n[env]\ntask = \"pendulum\"\n";

    #[test]
    fn policies_are_labelled_as_the_papers_tables_name_them() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        for (file, label) in [
            ("singulation-s3-sac", "S3-SAC"),
            ("singulation-deepset-sac", "DeepSet-SAC"),
            ("singulation-zeropad-sac", "Zero-padding-SAC"),
            ("singulation-s3-residual-sac", "S3-Residual-SAC"),
            ("insertion-box2d-mlp-ppo", "MLP-PPO"),
            ("insertion-box2d-residual-sac", "Residual-SAC"),
            ("insertion-box2d-msvf-ppo", "MSVF-PPO"),
            ("pendulum-sac", "MLP-SAC"),
        ] {
            let cfg = TrainConfig::from_file(&dir.join(format!("{file}.toml"))).unwrap();
            assert_eq!(cfg.policy_label(), label, "{file}");
        }
    }

    #[test]
    fn defaults_are_sb3s() {
        let c = TrainConfig::from_toml(OK).unwrap();
        let p = &c.ppo;
        assert_eq!(
            (p.learning_rate, p.n_steps, p.batch_size, p.n_epochs),
            (3e-4, 2048, 64, 10)
        );
        assert_eq!(
            (p.gamma, p.gae_lambda, p.clip_range, p.vf_coef, p.ent_coef),
            (0.99, 0.95, 0.2, 0.5, 0.0)
        );
        assert_eq!(p.max_grad_norm, 0.5);
        let s = &c.sac;
        assert_eq!(
            (
                s.learning_rate,
                s.buffer_size,
                s.learning_starts,
                s.batch_size
            ),
            (3e-4, 1_000_000, 100, 256)
        );
        assert_eq!(
            (s.tau, s.gamma, s.train_freq, s.gradient_steps),
            (0.005, 0.99, 1, 1)
        );
    }

    #[test]
    fn a_conveyor_run_can_be_judged_by_its_pooled_rate() {
        let recipe = include_str!("../../../configs/singulation-s3-residual-sac-30min.toml");
        let pooled = recipe.replace("best_by = \"pass_rate\"", "best_by = \"pooled_pass_rate\"");
        assert_ne!(pooled, recipe);
        assert_eq!(
            TrainConfig::from_toml(&pooled).unwrap().eval.best_by,
            "pooled_pass_rate"
        );
        let sorting = pooled.replace("pooled_pass_rate", "pooled_accuracy");
        assert_eq!(
            TrainConfig::from_toml(&sorting).unwrap_err().field(),
            "eval.best_by"
        );
    }

    #[test]
    fn bad_values_name_their_key() {
        let key = |extra: &str| {
            TrainConfig::from_toml(&format!("{OK}{extra}"))
                .unwrap_err()
                .field()
        };
        assert_eq!(key("[ppo]\nlearning_rate = -1.0\n"), "ppo.learning_rate");
        assert_eq!(key("[ppo]\nbatch_size = 4096\n"), "ppo.batch_size");
        assert_eq!(
            key("[ppo]\nnoise_correlation = 1.0\n"),
            "ppo.noise_correlation"
        );
        assert_eq!(
            key("[ppo]\nadaptive_lr_kl = 0.01\nadaptive_lr_max = 1e-4\n"),
            "ppo.adaptive_lr_max"
        );
        assert_eq!(
            key("[ppo]\nadaptive_lr_kl = 0.01\nlinear_lr_decay = true\n"),
            "ppo.adaptive_lr_kl"
        );
        assert_eq!(key("[ppo]\nadaptive_lr_kl = -0.01\n"), "ppo.adaptive_lr_kl");
        assert_eq!(key("[ppo]\ndual_clip = 1.0\n"), "ppo.dual_clip");
        assert_eq!(
            key("[ppo]\nvf_learning_rate = -1e-3\n"),
            "ppo.vf_learning_rate"
        );
        assert_eq!(key("[ppo]\nlog_std_min = 3.0\n"), "ppo.log_std_min");
        assert_eq!(key("[ppo]\nlearnin_rate = 0.1\n"), "ppo.learnin_rate");
        assert_eq!(key("[ppo]\nn_steps = \"many\"\n"), "ppo.n_steps");
        assert_eq!(key("[sac]\ntau = 2.0\n"), "sac.tau");
        assert_eq!(
            key("[sac]\nactor_learning_rate = -1e-5\n"),
            "sac.actor_learning_rate"
        );
        assert_eq!(key("[sac]\nlinear_lr_decay = 1\n"), "sac.linear_lr_decay");
        assert_eq!(key("[sac]\nactor_ema_tau = 0.0\n"), "sac.actor_ema_tau");
        assert_eq!(key("[sac]\nactor_ema_tau = 1.5\n"), "sac.actor_ema_tau");
        assert_eq!(key("[eval]\nbest_by = \"accuracy\"\n"), "eval.best_by");
        assert_eq!(key("[eval]\nbest_by = \"steps_to_goal\"\n"), "eval.best_by");
        assert_eq!(
            key("[eval]\nbest_by = \"pooled_pass_rate\"\n"),
            "eval.best_by"
        );
        let demo = |extra: &str| key(&format!("[demonstrations]\ncontroller = \"zero\"\n{extra}"));
        assert_eq!(demo("epochs = 0\n"), "demonstrations.epochs");
        assert_eq!(
            demo("learning_rate = -1e-3\n"),
            "demonstrations.learning_rate"
        );
        assert_eq!(demo("episodez = 3\n"), "demonstrations.episodez");
        let e = TrainConfig::from_toml(&format!(
            "{}[demonstrations]\ncontroller = \"zero\"\n",
            OK.replace("ppo", "sac")
        ))
        .unwrap_err();
        assert_eq!(e.field(), "demonstrations");
        assert_eq!(key("[env]\ntask = \"juggling\"\n"), "(syntax)");
        let e = TrainConfig::from_toml(&OK.replace("pendulum", "juggling")).unwrap_err();
        assert_eq!(e.field(), "env.task");
        let e = TrainConfig::from_toml(&OK.replace("ppo", "dqn")).unwrap_err();
        assert_eq!(e.field(), "algorithm");
    }
}
