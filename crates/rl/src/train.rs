//! A training run from a [`TrainConfig`]: envs, learner, progress reports, evaluations and
//! checkpoints on a schedule, and resuming a run from its checkpoint so that 2N updates equal
//! N, resume, N.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use actuate_tasks::starts::ControllerStarts;
use actuate_tasks::{Env, EnvSpec, Scenario, TaskKind, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::actor_critic::is_exploration_noise;
use crate::checkpoint::{self, BestEval, Manifest};
use crate::config::{Algorithm, TrainConfig};
use crate::demonstrations::{collect, collect_dagger};
use crate::error::{Result, RlError};
use crate::eval::{EvalReport, evaluate};
use crate::learner::{Learner, TensorMap};
use crate::normalize::RunningMeanStd;
use crate::ppo::Ppo;
use crate::rollout::EpisodeTracker;
use crate::sac::Sac;
use crate::state::StateEncoder;

/// One progress point (a PPO iteration, or `report_every_steps` SAC env steps).
#[derive(Debug, Clone, Serialize)]
pub struct Progress {
    /// Env steps so far (all envs).
    pub step: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the last (≤ 100) finished episodes.
    pub mean_return: Option<f64>,
    /// Env steps per second of training wall time (evaluations and checkpoints excluded),
    /// this run segment.
    pub steps_per_s: f64,
    /// Progress points so far.
    pub updates: u64,
    /// The algorithm's losses and statistics.
    pub losses: serde_json::Value,
    /// An evaluation, when one was due.
    pub eval: Option<EvalReport>,
    /// A checkpoint written at this point.
    pub checkpoint: Option<PathBuf>,
    /// Whether this point's evaluation is the best of the run so far (its checkpoint is then
    /// the run's `best.json`).
    pub new_best: bool,
}

enum Algo {
    Ppo(Box<Ppo>),
    Sac(Box<Sac>),
}

impl Algo {
    fn learner(&mut self) -> &mut dyn Learner {
        match self {
            Self::Ppo(p) => p.as_mut(),
            Self::Sac(s) => s.as_mut(),
        }
    }

    fn learner_ref(&self) -> &dyn Learner {
        match self {
            Self::Ppo(p) => p.as_ref(),
            Self::Sac(s) => s.as_ref(),
        }
    }
}

/// A run in progress.
pub struct Trainer {
    cfg: TrainConfig,
    scenario: Scenario,
    scenario_toml: String,
    spec: EnvSpec,
    envs: VecEnv,
    algo: Algo,
    episodes: EpisodeTracker,
    step: u64,
    updates: u64,
    wall_before_s: f64,
    out: PathBuf,
    demonstrations: Option<DemoReport>,
    best: Option<BestEval>,
}

/// What behaviour cloning did before the run (`[demonstrations]`).
#[derive(Debug, Clone, Serialize)]
pub struct DemoReport {
    /// The controller.
    pub controller: String,
    /// Its episodes.
    pub episodes: u32,
    /// Of them, those that reached the goal.
    pub reached_goal: u32,
    /// Its mean return.
    pub mean_return: f64,
    /// Samples (steps) fitted, the DAgger rounds' included.
    pub samples: usize,
    /// L_BC over the controller's own samples before fitting.
    pub loss_before: f64,
    /// L_BC over all samples after the last fit.
    pub loss_after: f64,
    /// The DAgger rounds (`demonstrations.dagger_rounds`), in order.
    pub dagger: Vec<DaggerRound>,
    /// Seconds the rollouts and fits took (the run's wall clock starts with them).
    pub wall_s: f64,
}

/// One DAgger round: how the policy fitted so far did in the episodes it drove, and the fit
/// after their states joined the set.
#[derive(Debug, Clone, Serialize)]
pub struct DaggerRound {
    /// Of the policy's episodes, those that reached the goal.
    pub reached_goal: u32,
    /// The policy's mean return in them.
    pub mean_return: f64,
    /// Samples in the set after the round.
    pub samples: usize,
    /// L_BC over the set after the round's fit.
    pub loss_after: f64,
}

/// The scenario of a config: its file (relative to the config's directory) or the default.
pub fn load_scenario(cfg: &TrainConfig, config_dir: &Path) -> Result<(Scenario, String)> {
    match &cfg.env.scenario {
        None => Ok((Scenario::default_for(cfg.env.task), String::new())),
        Some(p) => {
            let path = if p.is_absolute() {
                p.clone()
            } else {
                config_dir.join(p)
            };
            std::fs::metadata(&path).map_err(|e| RlError::io(&path, e))?;
            let text = actuate_tasks::scenario::read_extended(&path, &[])?;
            Ok((Scenario::from_toml(cfg.env.task, &text)?, text))
        }
    }
}

/// The scenario a manifest keeps (its TOML; empty: the task's default).
/// `--set` overrides split into the config's keys and the scenario's (`scenario.KEY=V`, the
/// prefix taken off).
pub fn split_overrides(overrides: &[String]) -> (Vec<String>, Vec<String>) {
    let (scenario, config): (Vec<String>, Vec<String>) = overrides
        .iter()
        .cloned()
        .partition(|o| o.trim_start().starts_with("scenario."));
    let scenario = scenario
        .iter()
        .map(|o| o.trim_start()["scenario.".len()..].to_string())
        .collect();
    (config, scenario)
}

/// [`load_scenario`] with `overrides` of the scenario's keys applied (the manifest keeps the
/// scenario trained on, overrides included); a bad one is refused as `scenario.KEY`.
pub fn load_scenario_with_overrides(
    cfg: &TrainConfig,
    config_dir: &Path,
    overrides: &[String],
) -> Result<(Scenario, String)> {
    let (scenario, text) = load_scenario(cfg, config_dir)?;
    if overrides.is_empty() {
        return Ok((scenario, text));
    }
    Scenario::from_toml_with_overrides(cfg.env.task, &text, overrides).map_err(|e| match e {
        actuate_tasks::TaskError::Scenario { key, message } => {
            RlError::config(format!("scenario.{key}"), message)
        }
        other => other.into(),
    })
}

pub(crate) fn scenario_from_text(task: TaskKind, text: &str) -> Result<Scenario> {
    Ok(Scenario::from_toml_with_overrides(task, text, &[])?.0)
}

/// A learner for `cfg` on envs of `scenario` with `spec`, initialised from `seed` (no
/// training state).
pub fn new_learner(
    cfg: &TrainConfig,
    scenario: &Scenario,
    spec: &EnvSpec,
) -> Result<Box<dyn Learner>> {
    Ok(match new_algo(cfg, scenario, spec)? {
        Algo::Ppo(p) => p,
        Algo::Sac(s) => s,
    })
}

fn new_algo(cfg: &TrainConfig, scenario: &Scenario, spec: &EnvSpec) -> Result<Algo> {
    let encoder = StateEncoder::new(&cfg.state, spec)?;
    Ok(match cfg.algorithm {
        Algorithm::Ppo => Algo::Ppo(Box::new(Ppo::new(
            cfg.ppo.clone(),
            (scenario, spec),
            encoder,
            cfg.env.num_envs,
            cfg.seed,
        )?)),
        Algorithm::Sac => Algo::Sac(Box::new(Sac::new(
            cfg.sac.clone(),
            (scenario, spec),
            encoder,
            cfg.seed,
        )?)),
    })
}

/// Loads a checkpoint's `model` (and `train`ing state) into `learner` and gives it the
/// checkpoint's observation statistics; a failure comes back as its message.
pub(crate) fn restore(
    learner: &mut dyn Learner,
    model: &TensorMap,
    train: Option<(&TensorMap, &serde_json::Value)>,
    stats: Option<RunningMeanStd>,
) -> std::result::Result<(), String> {
    learner.load(model, train).map_err(|e| e.to_string())?;
    if let Some(stats) = stats {
        learner.observer_mut().set_statistics(stats);
    }
    Ok(())
}

/// Sets `learner`'s networks (PPO's σ and SAC's α excepted) and observation statistics from
/// the checkpoint `dir` (`init_from`); refused by that key when the checkpoint was trained
/// with another algorithm, on other spaces, or with networks that compute otherwise.
fn start_from(
    dir: &Path,
    cfg: &TrainConfig,
    spec: &EnvSpec,
    learner: &mut dyn Learner,
) -> Result<()> {
    let refuse = |m: String| RlError::config("init_from", format!("{}: {m}", dir.display()));
    // Checkpoint errors name the directory already.
    let refused = |e: RlError| RlError::config("init_from", e.to_string());
    let loaded = checkpoint::load(dir).map_err(refused)?;
    let m = &loaded.manifest;
    checkpoint::check_contract(dir, m, spec).map_err(refused)?;
    let was = &m.config;
    if was.algorithm != cfg.algorithm {
        return Err(refuse(format!(
            "trained with {}, this run is {}",
            m.algorithm,
            learner.algorithm()
        )));
    }
    // What the networks compute beyond their shapes (which loading checks): the structure,
    // the activation, and for PPO where its actions land (clipped or mapped onto the box)
    // and how far observations are clipped.
    let forward = |c: &TrainConfig| match c.algorithm {
        Algorithm::Ppo => format!(
            "structure {:?}, activation {:?}, normalize_actions {}, clip_obs {}",
            c.ppo.structure, c.ppo.activation, c.ppo.normalize_actions, c.ppo.clip_obs
        ),
        Algorithm::Sac => format!(
            "structure {:?}, activation {:?}",
            c.sac.structure, c.sac.activation
        ),
    };
    if forward(was) != forward(cfg) {
        return Err(refuse(format!(
            "its policy computes with {}, this run's with {}",
            forward(was),
            forward(cfg)
        )));
    }
    if m.state != cfg.state {
        return Err(refuse(format!(
            "its state encoding is {:?}, this run's {:?}",
            m.state, cfg.state
        )));
    }
    let normalizes = learner.observer().statistics().is_some();
    if m.normalization.is_some() != normalizes {
        return Err(refuse(format!(
            "it {} observations, this run {}",
            if normalizes {
                "does not normalise"
            } else {
                "normalises"
            },
            if normalizes { "does" } else { "does not" }
        )));
    }
    let stats = m.normalization.clone();
    // How much the run explores is its own: PPO's σ (`ppo.log_std_init`; behaviour cloning
    // fits the mean only) and SAC's entropy coefficient α (`sac.ent_coef_init`).
    let own = |name: &str| match cfg.algorithm {
        Algorithm::Ppo => is_exploration_noise(name),
        Algorithm::Sac => name == "log_alpha",
    };
    let mut model = loaded.model;
    for (name, t) in learner.save()?.model {
        if own(&name) {
            model.insert(name, t.copy()?);
        }
    }
    restore(learner, &model, None, stats).map_err(refuse)
}

fn build_envs(cfg: &TrainConfig, scenario: &Scenario) -> Result<VecEnv> {
    if let Some(starts) = &cfg.env.controller_starts {
        starts.validate(scenario, "env.controller_starts")?;
    }
    let envs = (0..cfg.env.num_envs)
        .map(|_| -> Result<Box<dyn Env>> {
            let env = scenario.build(cfg.seed)?;
            Ok(match &cfg.env.controller_starts {
                Some(starts) => Box::new(ControllerStarts::new(env, scenario, starts.clone())?),
                None => env,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut v = VecEnv::new(envs, cfg.env.threads)?;
    v.record_episodes(true);
    v.reset(cfg.seed);
    Ok(v)
}

impl Trainer {
    /// A new run writing its checkpoints under `out`.
    pub fn new(
        cfg: TrainConfig,
        scenario: Scenario,
        scenario_toml: String,
        out: PathBuf,
    ) -> Result<Self> {
        cfg.validate()?;
        let envs = build_envs(&cfg, &scenario)?;
        let spec = envs.spec().clone();
        let mut algo = new_algo(&cfg, &scenario, &spec)?;
        if let Some(dir) = &cfg.init_from {
            start_from(dir, &cfg, &spec, algo.learner())?;
        }
        let demonstrations = match (&cfg.demonstrations, &mut algo) {
            (Some(d), Algo::Ppo(ppo)) => {
                let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xDE30);
                let started = Instant::now();
                let observer = ppo.observer().clone();
                let mut demos = collect(d, &scenario, &observer, cfg.seed, &mut rng)?;
                let (loss_before, mut loss_after) = ppo.clone_behaviour(&demos, d, d.epochs)?;
                let mut dagger = Vec::with_capacity(d.dagger_rounds as usize);
                for round in 0..d.dagger_rounds {
                    let mut policy = |row: &[f32]| ppo.act(row, true);
                    let (seed, rng) = (cfg.seed, &mut rng);
                    let visited =
                        collect_dagger(d, &scenario, &observer, seed, round, &mut policy, rng)?;
                    demos.extend(&visited);
                    loss_after = ppo.clone_behaviour(&demos, d, d.dagger_epochs())?.1;
                    dagger.push(DaggerRound {
                        reached_goal: visited.reached_goal,
                        mean_return: visited.mean_return,
                        samples: demos.len(),
                        loss_after,
                    });
                }
                Some(DemoReport {
                    controller: d.controller.clone(),
                    episodes: demos.episodes,
                    reached_goal: demos.reached_goal,
                    mean_return: demos.mean_return,
                    samples: demos.len(),
                    loss_before,
                    loss_after,
                    dagger,
                    wall_s: started.elapsed().as_secs_f64(),
                })
            }
            _ => None,
        };
        Ok(Self {
            wall_before_s: demonstrations.as_ref().map_or(0.0, |d| d.wall_s),
            demonstrations,
            episodes: EpisodeTracker::new(cfg.env.num_envs),
            cfg,
            scenario,
            scenario_toml,
            spec,
            envs,
            algo,
            step: 0,
            updates: 0,
            out,
            best: None,
        })
    }

    /// Continues the run saved in checkpoint `dir`; new checkpoints go to `dir`'s parent.
    pub fn resume(dir: &Path) -> Result<Self> {
        let loaded = checkpoint::load(dir)?;
        let m = loaded.manifest;
        let cfg = m.config.clone();
        let scenario = scenario_from_text(m.task, &m.scenario_toml)?;
        let mut envs = build_envs(&cfg, &scenario)?;
        envs.restore(&m.envs)
            .map_err(|e| RlError::checkpoint(dir, format!("envs: {e}")))?;
        let spec = envs.spec().clone();
        checkpoint::check_contract(dir, &m, &spec)?;
        let mut algo = new_algo(&cfg, &scenario, &spec)?;
        let train = checkpoint::load_train(dir)?;
        let stats = m.normalization.clone();
        restore(
            algo.learner(),
            &loaded.model,
            Some((&train, &m.learner)),
            stats,
        )
        .map_err(|e| RlError::checkpoint(dir, e))?;
        let out = dir
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        Ok(Self {
            cfg,
            scenario,
            scenario_toml: m.scenario_toml,
            spec,
            envs,
            algo,
            episodes: m.episodes,
            step: m.step,
            updates: m.updates,
            wall_before_s: m.wall_s,
            out,
            demonstrations: None,
            best: m.best,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    /// Env steps trained.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The checkpoint with the best in-training evaluation so far (`best.json`).
    pub fn best(&self) -> Option<&BestEval> {
        self.best.as_ref()
    }

    /// What behaviour cloning did before this run started (none when resumed).
    pub fn demonstrations(&self) -> Option<&DemoReport> {
        self.demonstrations.as_ref()
    }

    /// The learner.
    pub fn learner(&mut self) -> &mut dyn Learner {
        self.algo.learner()
    }

    /// Trains until `total_steps` (or `stop_after` more progress points), calling `report`
    /// after each; returns the final checkpoint's directory.
    pub fn run(
        &mut self,
        stop_after: Option<u64>,
        report: impl FnMut(&Progress),
    ) -> Result<PathBuf> {
        self.run_limited(stop_after, None, report)
    }

    /// [`run`](Self::run), also stopping (with a checkpoint and an evaluation) at the first
    /// progress point after `max_wall_s` seconds of this segment.
    pub fn run_limited(
        &mut self,
        stop_after: Option<u64>,
        max_wall_s: Option<f64>,
        report: impl FnMut(&Progress),
    ) -> Result<PathBuf> {
        self.run_until(stop_after, max_wall_s, &AtomicBool::new(false), report)
    }

    /// [`run_limited`](Self::run_limited), also stopping (with an evaluation and a
    /// checkpoint, like the end of the run) at the first progress point after `cancel` was
    /// set; the training service cancels jobs this way.
    pub fn run_until(
        &mut self,
        stop_after: Option<u64>,
        max_wall_s: Option<f64>,
        cancel: &AtomicBool,
        mut report: impl FnMut(&Progress),
    ) -> Result<PathBuf> {
        checkpoint::sync_best(&self.out, self.best.as_ref())?;
        let started = Instant::now();
        let start_step = self.step;
        let mut points = 0;
        let mut last = None;
        // Wall time spent training, without evaluations and checkpoints.
        let mut training_s = 0.0;
        let mut stop_now = false;
        while self.step < self.cfg.total_steps && stop_after.is_none_or(|n| points < n) && !stop_now
        {
            let before = self.step;
            let t = Instant::now();
            let losses = self.iterate()?;
            training_s += t.elapsed().as_secs_f64();
            self.updates += 1;
            points += 1;
            let crossed = |every: u64| every > 0 && before / every != self.step / every;
            stop_now = max_wall_s.is_some_and(|m| started.elapsed().as_secs_f64() >= m)
                || cancel.load(Ordering::Relaxed);
            let finished = self.step >= self.cfg.total_steps || stop_now;
            let eval = if crossed(self.cfg.eval.every_steps) || finished {
                Some(evaluate(
                    self.algo.learner(),
                    &self.scenario,
                    self.cfg.eval.episodes,
                    self.cfg.eval.seed,
                )?)
            } else {
                None
            };
            let by = &self.cfg.eval.best_by;
            let scores = eval.as_ref().map(|e| e.selection_metrics());
            if let (Some(e), Some(s)) = (&eval, &scores)
                && by != crate::config::MEAN_RETURN
                && !s.contains_key(by)
            {
                return Err(RlError::config(
                    "eval.best_by",
                    format!("the {} evaluation reports no {by:?}", e.task),
                ));
            }
            let candidate = eval.as_ref().zip(scores).map(|(e, s)| BestEval {
                step: self.step,
                checkpoint: checkpoint_name(self.step),
                eval_mean_return: e.mean_return.mean,
                eval_metrics: s,
                best_by: by.clone(),
            });
            let new_best = candidate
                .as_ref()
                .is_some_and(|c| self.best.as_ref().is_none_or(|b| c.score() > b.score()));
            if new_best {
                self.best = candidate;
            }
            let checkpoint = if crossed(self.cfg.checkpoint_every_steps)
                || finished
                || new_best
                || stop_after.is_some_and(|n| points == n)
            {
                Some(self.save(self.wall_before_s + started.elapsed().as_secs_f64())?)
            } else {
                None
            };
            if checkpoint.is_some() {
                last.clone_from(&checkpoint);
            }
            if let (true, Some(best)) = (new_best, &self.best) {
                checkpoint::write_best(&self.out, best)?;
            }
            report(&Progress {
                step: self.step,
                episodes: self.episodes.finished,
                mean_return: self.episodes.mean_return(),
                steps_per_s: (self.step - start_step) as f64 / f64::max(training_s, 1e-9),
                updates: self.updates,
                losses,
                eval,
                checkpoint,
                new_best,
            });
        }
        match last {
            Some(p) => Ok(p),
            None => self.save(self.wall_before_s + started.elapsed().as_secs_f64()),
        }
    }

    /// One progress point of training; returns the losses.
    fn iterate(&mut self) -> Result<serde_json::Value> {
        let total = self.cfg.total_steps;
        match &mut self.algo {
            Algo::Ppo(p) => {
                // SB3 anneals on the progress after the rollout it is about to learn from.
                let rollout = (p.config().n_steps * self.envs.len()) as u64;
                let progress = (self.step + rollout) as f64 / total as f64;
                let stats = p.update(&mut self.envs, &mut self.episodes, progress)?;
                self.step += (p.config().n_steps * self.envs.len()) as u64;
                Ok(serde_json::to_value(stats).expect("stats serialise"))
            }
            Algo::Sac(s) => {
                let target = (self.step + self.cfg.report_every_steps).min(total);
                while s.env_steps() < target {
                    s.anneal(s.env_steps() as f64 / total as f64);
                    s.step(&mut self.envs, &mut self.episodes)?;
                }
                self.step = s.env_steps();
                Ok(serde_json::to_value(s.stats()).expect("stats serialise"))
            }
        }
    }

    /// Writes a checkpoint `out/step-<step>`; returns its directory.
    pub fn save(&self, wall_s: f64) -> Result<PathBuf> {
        let learner = self.algo.learner_ref();
        let parts = learner.save()?;
        let dir = self.out.join(checkpoint_name(self.step));
        let manifest = Manifest {
            format: checkpoint::FORMAT.into(),
            name: self.cfg.name.clone(),
            task: self.spec.task,
            fidelity: self.spec.fidelity.clone(),
            scenario_toml: self.scenario_toml.clone(),
            algorithm: learner.algorithm().into(),
            config: self.cfg.clone(),
            observation: self.spec.observation.clone(),
            action: self.spec.action.clone(),
            state: self.cfg.state.clone(),
            encoded_dim: learner.observer().dim(),
            normalization: learner.observer().statistics().cloned(),
            structure: parts
                .model
                .iter()
                .map(|(n, t)| (n.clone(), t.dims().to_vec()))
                .collect(),
            step: self.step,
            updates: self.updates,
            seed: self.cfg.seed,
            code_version: checkpoint::code_version(),
            wall_s,
            envs: self.envs.snapshot(),
            episodes: self.episodes.clone(),
            learner: parts.json.clone(),
            best: self.best.clone(),
        };
        checkpoint::save(&dir, &manifest, &parts)?;
        Ok(dir)
    }
}

/// The directory name of the checkpoint at `step` in a run directory.
fn checkpoint_name(step: u64) -> String {
    format!("step-{step:010}")
}
