//! The evaluation runner: N episodes of a scenario from fixed seeds with the deterministic
//! policy, the task's metrics per episode, and their mean with a 95 % confidence interval.

use std::collections::BTreeMap;

use actuate_tasks::controllers::make_controller;
use actuate_tasks::vec_env::episode_seed;
use actuate_tasks::{Aggregate, Env, Observation, Scenario, Step, TaskKind};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use actuate_tasks::stats::Estimate;

use crate::error::Result;
use crate::learner::Learner;

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// Its seed.
    pub seed: u64,
    /// Undiscounted return.
    pub return_: f64,
    /// Steps.
    pub steps: u64,
    /// The task's metrics of the episode (its registry entry's list, `TaskKind::metrics`).
    pub metrics: BTreeMap<String, f64>,
    /// Where the episode started: its first observation, for the tasks whose observation is
    /// the start pose (insertion: position, then the rotation matrix row by row, goal frame),
    /// so failures can be placed; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<Vec<f32>>,
}

/// An evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Task.
    pub task: TaskKind,
    /// Episodes.
    pub episodes: u64,
    /// Seed the episode seeds derive from.
    pub seed: u64,
    /// Return over episodes.
    pub mean_return: Estimate,
    /// Task metrics over episodes.
    pub metrics: BTreeMap<String, Estimate>,
    /// The task's pooled metrics ([`Aggregate::Pooled`]) under the name of the rate they pool:
    /// for the conveyor tasks the rate over all parcels of all episodes (passed summed over
    /// parcels out summed; `pass_rate` for singulation, `accuracy` for sorting), what `actuate
    /// rollout` reports. The mean in `metrics` weights every episode alike; this weights
    /// every parcel alike. Empty for the other tasks.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub pooled: BTreeMap<String, f64>,
    /// Every episode.
    pub per_episode: Vec<EpisodeResult>,
}

impl EvalReport {
    /// What [`crate::config::EvalConfig::best_by`] can name: each metric's mean over the
    /// episodes, and each pooled metric under its own name (`pooled_pass_rate`,
    /// `pooled_accuracy`; 0 when no parcel came out).
    pub fn selection_metrics(&self) -> BTreeMap<String, f64> {
        let mut m: BTreeMap<String, f64> = self
            .metrics
            .iter()
            .map(|(k, v)| (k.clone(), v.mean))
            .collect();
        for def in self.task.metrics() {
            if let Aggregate::Pooled { of, .. } = def.aggregate {
                let rate = self.pooled.get(of).copied().unwrap_or(0.0);
                m.insert(def.name.to_string(), rate);
            }
        }
        m
    }
}

/// Runs `episodes` episodes of `scenario`, episode e from `episode_seed(seed, 0, e)`, acting
/// with `learner`'s deterministic policy.
pub fn evaluate(
    learner: &mut dyn Learner,
    scenario: &Scenario,
    episodes: u64,
    seed: u64,
) -> Result<EvalReport> {
    evaluate_watched(learner, scenario, episodes, seed, |_| Ok(()))
}

/// What [`evaluate_watched`]'s hook sees: the env after a reset (`t` = 0, no action, reward
/// 0) or after step `t` of `episode`, with the action taken and the reward it earned.
pub struct Moment<'a> {
    /// The env, as the step left it.
    pub env: &'a mut dyn Env,
    /// Episode index, from 0.
    pub episode: u64,
    /// Steps taken in the episode.
    pub t: u32,
    /// The action of step `t` in env units (empty after a reset).
    pub action: &'a [f32],
    /// The reward of step `t`.
    pub reward: f32,
}

/// [`evaluate`], calling `watch` after every reset and every step ([`Moment`]), for frames or
/// traces of what the policy does; an error from it ends the evaluation.
pub fn evaluate_watched(
    learner: &mut dyn Learner,
    scenario: &Scenario,
    episodes: u64,
    seed: u64,
    watch: impl FnMut(Moment<'_>) -> Result<()>,
) -> Result<EvalReport> {
    let env = scenario.build(seed)?;
    evaluate_env_watched(learner, env, episodes, seed, true, watch)
}

/// [`evaluate_watched`] in an env already built from the scenario (with `seed`), for callers
/// that inspect it first (a checkpoint's contract against its spec); `deterministic` false
/// acts with samples of the policy's distribution instead of its mean.
pub fn evaluate_env_watched(
    learner: &mut dyn Learner,
    env: Box<dyn Env>,
    episodes: u64,
    seed: u64,
    deterministic: bool,
    watch: impl FnMut(Moment<'_>) -> Result<()>,
) -> Result<EvalReport> {
    let mut act = |obs: &Observation, env: &dyn Env, rng: &mut ChaCha8Rng| {
        let row = learner.observer().observe_one(obs, env, rng)?;
        learner.act_observed(std::slice::from_ref(obs), &row, deterministic)
    };
    run_episodes(&mut act, env, episodes, seed, watch)
}

/// The baseline controller `name` (`actuate rollout --controller`: the task's own, `random`,
/// `zero`) on `scenario` for the same episodes as [`evaluate`] with `seed` (episode e from
/// `episode_seed(seed, 0, e)`), summarised the same way: the floor a policy's evaluation is
/// read against. An unknown name is refused naming `controller`.
pub fn evaluate_controller(
    name: &str,
    scenario: &Scenario,
    episodes: u64,
    seed: u64,
) -> Result<EvalReport> {
    let env = scenario.build(seed)?;
    let spec = env.spec().clone();
    let mut controller = make_controller(name, scenario, &spec, seed)?;
    let dim = spec.action.dim();
    let mut act = |obs: &Observation, _: &dyn Env, _: &mut ChaCha8Rng| {
        let mut action = vec![0.0f32; dim];
        controller.act(obs, &mut action);
        Ok(action)
    };
    run_episodes(&mut act, env, episodes, seed, |_| Ok(()))
}

/// What acts in [`run_episodes`]: the action for an observation of the env (with the
/// evaluation's generator, for observers that sample).
type Actor<'a> = dyn FnMut(&Observation, &dyn Env, &mut ChaCha8Rng) -> Result<Vec<f32>> + 'a;

/// `episodes` episodes of `env` acting with `act`, each metric summarised over them.
fn run_episodes(
    act: &mut Actor<'_>,
    mut env: Box<dyn Env>,
    episodes: u64,
    seed: u64,
    mut watch: impl FnMut(Moment<'_>) -> Result<()>,
) -> Result<EvalReport> {
    let spec = env.spec().clone();
    let task = spec.task;
    // Where the observation is the pose, each episode reports where it started.
    let pose_start = task.reports_start();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut step = Step::empty();
    let mut per_episode = Vec::with_capacity(episodes as usize);
    for e in 0..episodes {
        let ep_seed = episode_seed(seed, 0, e);
        let mut obs = env.reset(ep_seed);
        let start = pose_start.then(|| obs.values().to_vec());
        let mut m = task.recorder(&spec);
        let mut return_ = 0.0f64;
        let mut t = 0;
        watch(Moment {
            env: env.as_mut(),
            episode: e,
            t,
            action: &[],
            reward: 0.0,
        })?;
        loop {
            let action = act(&obs, env.as_ref(), &mut rng)?;
            env.step_into(&action, &mut step)?;
            t += 1;
            watch(Moment {
                env: env.as_mut(),
                episode: e,
                t,
                action: &action,
                reward: step.reward,
            })?;
            m.record(&step);
            return_ += step.reward as f64;
            if step.done() {
                break;
            }
            std::mem::swap(&mut obs, &mut step.obs);
        }
        let metrics = m
            .values()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        per_episode.push(EpisodeResult {
            seed: ep_seed,
            return_,
            steps: t as u64,
            metrics,
            start,
        });
    }
    let returns: Vec<f64> = per_episode.iter().map(|e| e.return_).collect();
    let mut metrics = BTreeMap::new();
    if let Some(first) = per_episode.first() {
        for key in first.metrics.keys() {
            let xs: Vec<f64> = per_episode.iter().map(|e| e.metrics[key]).collect();
            metrics.insert(key.clone(), Estimate::of(&xs));
        }
    }
    Ok(EvalReport {
        task,
        episodes,
        seed,
        mean_return: Estimate::of(&returns),
        metrics,
        pooled: pooled(task, &per_episode),
        per_episode,
    })
}

/// The metrics of `task`'s evaluations where more is better, which can pick a run's best
/// checkpoint ([`crate::config::EvalConfig::best_by`]): the registry's list.
pub fn selectable_metrics(task: TaskKind) -> Vec<&'static str> {
    task.selectable_metrics()
}

/// [`EvalReport::pooled`] of `episodes` of `task`: each pooled metric's numerator summed over
/// its denominator summed, under the name of the rate it pools (none when nothing came out).
fn pooled(task: TaskKind, episodes: &[EpisodeResult]) -> BTreeMap<String, f64> {
    let sum = |k: &str| episodes.iter().map(|e| e.metrics[k]).sum::<f64>();
    task.metrics()
        .iter()
        .filter_map(|def| match def.aggregate {
            Aggregate::Pooled {
                of,
                numerator,
                denominator,
            } => {
                let below = sum(denominator);
                (below != 0.0).then(|| (of.to_string(), sum(numerator) / below))
            }
            Aggregate::Mean => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pooled_rate_weights_parcels_not_episodes() {
        let episode = |passed: f64, out: f64| EpisodeResult {
            seed: 0,
            return_: 0.0,
            steps: 1,
            metrics: BTreeMap::from([
                ("accuracy".to_string(), passed / out),
                ("passed".to_string(), passed),
                ("parcels_out".to_string(), out),
            ]),
            start: None,
        };
        // 9 of 10 and 1 of 2: the episodes' mean is 0.7, the parcels' rate 10/12.
        let eps = [episode(9.0, 10.0), episode(1.0, 2.0)];
        let p = pooled(TaskKind::Sorting, &eps);
        assert!((p["accuracy"] - 10.0 / 12.0).abs() < 1e-12, "{p:?}");
        assert!(pooled(TaskKind::Insertion, &[]).is_empty());
        assert!(pooled(TaskKind::Sorting, &[episode(0.0, 0.0)]).is_empty());
        // `best_by` sees both: the mean as `accuracy`, the pooled rate as `pooled_accuracy`,
        // and 0 for the pooled rate of an evaluation in which no parcel came out.
        let report = |task: TaskKind, eps: &[EpisodeResult]| EvalReport {
            task,
            episodes: eps.len() as u64,
            seed: 0,
            mean_return: Estimate::of(&[0.0]),
            metrics: BTreeMap::from([(
                "accuracy".to_string(),
                Estimate::of(
                    &eps.iter()
                        .map(|e| e.metrics["accuracy"])
                        .collect::<Vec<_>>(),
                ),
            )]),
            pooled: pooled(task, eps),
            per_episode: eps.to_vec(),
        };
        let s = report(TaskKind::Sorting, &eps).selection_metrics();
        assert!((s["accuracy"] - 0.7).abs() < 1e-12, "{s:?}");
        assert!((s["pooled_accuracy"] - 10.0 / 12.0).abs() < 1e-12, "{s:?}");
        let none_out = [EpisodeResult {
            metrics: BTreeMap::from([
                ("accuracy".to_string(), 0.0),
                ("passed".to_string(), 0.0),
                ("parcels_out".to_string(), 0.0),
            ]),
            ..eps[0].clone()
        }];
        assert_eq!(
            report(TaskKind::Sorting, &none_out).selection_metrics()["pooled_accuracy"],
            0.0
        );
        assert!(
            !report(TaskKind::Insertion, &[])
                .selection_metrics()
                .contains_key("pooled_accuracy")
        );
    }

    #[test]
    fn a_controller_is_evaluated_on_the_episodes_a_rollout_of_it_runs() {
        let scenario = TaskKind::Pendulum.default_scenario();
        let report = evaluate_controller("zero", &scenario, 3, 11).unwrap();
        assert_eq!(
            report,
            evaluate_controller("zero", &scenario, 3, 11).unwrap()
        );
        assert_eq!(report.per_episode.len(), 3);
        // The rollout's loop by hand: the same seeds give the same returns.
        let mut env = scenario.build(11).unwrap();
        let mut step = Step::empty();
        for (e, episode) in report.per_episode.iter().enumerate() {
            assert_eq!(episode.seed, episode_seed(11, 0, e as u64));
            env.reset(episode.seed);
            let mut return_ = 0.0f64;
            loop {
                env.step_into(&[0.0], &mut step).unwrap();
                return_ += step.reward as f64;
                if step.done() {
                    break;
                }
            }
            assert_eq!(episode.return_, return_);
        }
        let error = evaluate_controller("greedy", &scenario, 1, 0).unwrap_err();
        assert_eq!(error.field(), "controller", "{error}");
    }
}
