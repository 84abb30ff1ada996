//! `actuate train` and `actuate eval`: learning from a config file, and evaluating a
//! checkpoint.

use std::io::Write;
use std::path::{Path, PathBuf};

use actuate_rl::train::{load_scenario_with_overrides, split_overrides};
use actuate_rl::{Policy, Progress, RlError, TrainConfig, Trainer};
use actuate_tasks::Scenario;
use actuate_tasks::render::Renderer;
use anyhow::Context;
use clap::Args;
use serde_json::json;

use crate::common::{
    create_trace, load_scenario, machine, parse_size, progress, save_frame, write_trace,
};

/// Flags of `actuate train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Training config (TOML; see configs/).
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Seed (overrides the config's).
    #[arg(long)]
    seed: Option<u64>,
    /// Env steps to train for (overrides the config's total_steps).
    #[arg(long)]
    steps: Option<u64>,
    /// Directory for checkpoints (default runs/<config name>-seed<S>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run saved in this checkpoint directory.
    #[arg(long, conflicts_with_all = ["config", "seed", "steps"])]
    resume: Option<PathBuf>,
    /// Start from the networks of this checkpoint directory (its weights, but PPO's σ and
    /// SAC's α from the config, and its observation statistics; a fresh optimiser, counters
    /// and envs) instead of their initialisation; replaces the config's `[demonstrations]`,
    /// so a cloned policy (`step-0000000000`) is trained on without cloning again. Sets the
    /// config's `init_from`.
    #[arg(long, conflicts_with = "resume")]
    init_from: Option<PathBuf>,
    /// Stop (with a checkpoint) after this many progress points.
    #[arg(long)]
    stop_after: Option<u64>,
    /// Stop (with an evaluation and a checkpoint) after this many minutes of wall time,
    /// counted from the start of the command: behaviour cloning from demonstrations counts.
    #[arg(long)]
    max_minutes: Option<f64>,
    /// One JSON line per progress point, and a final line with the checkpoint.
    #[arg(long)]
    json: bool,
    /// Insertion environment (overrides the config's scenario).
    #[arg(long, conflicts_with = "resume")]
    env: Option<String>,
    /// Insertion start region, T or G (overrides the config's scenario).
    #[arg(long, conflicts_with = "resume")]
    region: Option<String>,
    /// Override one value of the config, `KEY=VALUE` with a dotted key (`sac.learning_rate=1e-4`,
    /// `sac.structure.lambda=0.2`); keys under `scenario.` set the scenario file's values
    /// (`scenario.reward.miss_penalty=10`). Repeatable, later ones win; the checkpoint's
    /// manifest keeps the config and scenario trained on, overrides included.
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    overrides: Vec<String>,
    /// Print the config as it would be trained (its `extends` chain and the config's
    /// overrides applied) as TOML, then stop without training; with `--json` one object
    /// `{"config", "scenario_toml"}`, the scenario with its `scenario.` overrides applied.
    #[arg(long, conflicts_with = "resume")]
    print_config: bool,
}

/// Sets candle's CPU thread count for this process (candle reads `RAYON_NUM_THREADS` at each
/// kernel call). Called before any thread exists.
#[allow(unsafe_code)]
pub fn set_candle_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: single-threaded here (flags parsed, no env, worker or pool started yet), so
        // nothing reads the environment concurrently.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
    }
}

/// Prints a progress line; a closed stdout (a reader that went away, `| head`) does not stop
/// the training, the lines are dropped.
fn emit(line: &str) {
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    if let Some(m) = args.max_minutes {
        anyhow::ensure!(m.is_finite() && m > 0.0, "--max-minutes: must be positive");
    }
    let mut trainer = match &args.resume {
        Some(dir) => {
            let cfg = actuate_rl::checkpoint::load(dir)?.manifest.config;
            set_candle_threads(cfg.candle_threads);
            Trainer::resume(dir).with_context(|| format!("resuming {}", dir.display()))?
        }
        None => {
            let path = args.config.as_ref().expect("clap requires --config");
            let (config_overrides, scenario_overrides) = split_overrides(&args.overrides);
            let mut cfg = TrainConfig::from_file_with_overrides(path, &config_overrides)
                .with_context(|| format!("config {}", path.display()))?;
            if let Some(s) = args.seed {
                cfg.seed = s;
            }
            let whole = |p: PathBuf| std::path::absolute(&p).unwrap_or(p);
            if let Some(dir) = &args.init_from {
                cfg.demonstrations = None;
                cfg.init_from = Some(whole(dir.clone()));
            } else if let Some(dir) = cfg.init_from.take() {
                // A path in the config file is read from the file's directory, as its scenario.
                cfg.init_from = Some(whole(path.parent().unwrap_or(Path::new(".")).join(dir)));
            }
            if let Some(n) = args.steps {
                anyhow::ensure!(n >= 1, "--steps: need at least 1");
                cfg.total_steps = n;
            }
            set_candle_threads(cfg.candle_threads);
            let dir = path.parent().unwrap_or(Path::new("."));
            let keys =
                crate::common::scenario_overrides(&scenario_overrides, &args.env, &args.region);
            let (scenario, text) = load_scenario_with_overrides(&cfg, dir, &keys)?;
            if args.print_config {
                if args.json {
                    emit(&json!({ "config": cfg, "scenario_toml": text }).to_string());
                } else {
                    // The config alone, a file `actuate train` and the API read as it is.
                    emit(&toml::to_string(&cfg).context("the config as TOML")?);
                }
                return Ok(());
            }
            let stem = cfg.name.clone().unwrap_or_else(|| {
                path.file_stem()
                    .map_or("run".into(), |s| s.to_string_lossy().into_owned())
            });
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-seed{}", cfg.seed)));
            if let Some(from) = &cfg.init_from {
                // A run writes its checkpoints over any of the same names in its directory.
                let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
                    (Ok(a), Ok(b)) => a == b,
                    _ => false,
                };
                anyhow::ensure!(
                    !from.parent().is_some_and(|run| same(run, &out)),
                    "--out: {} holds the checkpoint the run starts from ({}); give the new run \
                     its own directory",
                    out.display(),
                    from.display()
                );
            }
            Trainer::new(cfg, scenario, text, out)?
        }
    };
    if let Some(d) = trainer.demonstrations() {
        // The cloned policy before any learning, as `step-0000000000`: it can be evaluated
        // on its own, and the run resumed from it.
        let saved = trainer.save(d.wall_s)?;
        if args.json {
            emit(&json!({ "demonstrations": d, "checkpoint_saved": saved }).to_string());
        } else {
            println!(
                "demonstrations: {} × {} episodes ({} reached the goal, return {:.1}), {} samples, \
                 L_BC {:.3e} → {:.3e} in {:.1} s; the cloned policy: {}",
                d.controller,
                d.episodes,
                d.reached_goal,
                d.mean_return,
                d.samples,
                d.loss_before,
                d.loss_after,
                d.wall_s,
                saved.display()
            );
            for (r, round) in d.dagger.iter().enumerate() {
                println!(
                    "DAgger round {}: the policy reached the goal in {} episodes (return {:.1}); \
                     {} samples, L_BC {:.3e}",
                    r + 1,
                    round.reached_goal,
                    round.mean_return,
                    round.samples,
                    round.loss_after
                );
            }
        }
    }
    let total = trainer.config().total_steps;
    let bar = progress(total, "train");
    bar.set_position(trainer.step());
    let json = args.json;
    // What is left of the budget once the trainer is built (demonstrations cloned): a clone
    // that used it all still gets one progress point, its evaluation and a checkpoint.
    let max_wall_s = args
        .max_minutes
        .map(|m| (m * 60.0 - started.elapsed().as_secs_f64()).max(0.0));
    let final_dir = trainer.run_limited(args.stop_after, max_wall_s, |p: &Progress| {
        if json {
            let mut v = json!({
                "step": p.step,
                "episodes": p.episodes,
                "mean_return": p.mean_return,
                "steps_per_s": p.steps_per_s,
                "updates": p.updates,
            });
            if let (Some(obj), Some(losses)) = (v.as_object_mut(), p.losses.as_object()) {
                obj.extend(losses.clone());
                if let Some(e) = &p.eval {
                    obj.insert("eval_mean_return".into(), json!(e.mean_return.mean));
                    obj.insert("eval_metrics".into(), json!(e.metrics));
                }
                if let Some(c) = &p.checkpoint {
                    obj.insert("checkpoint_saved".into(), json!(c));
                }
                if p.new_best {
                    obj.insert("new_best".into(), json!(true));
                }
            }
            emit(&v.to_string());
        }
        bar.set_position(p.step);
        bar.set_message(format!(
            "{:.0} steps/s, return {}",
            p.steps_per_s,
            p.mean_return.map_or("-".into(), |r| format!("{r:.1}"))
        ));
    })?;
    bar.finish_and_clear();
    if json {
        emit(
            &json!({
                "checkpoint": final_dir,
                "step": trainer.step(),
                "best": trainer.best().map(|b| final_dir.with_file_name(&b.checkpoint)),
                "machine": machine()
            })
            .to_string(),
        );
    } else {
        println!("checkpoint {}", final_dir.display());
        if let Some(b) = trainer.best() {
            let (score, _) = b.score();
            println!(
                "best {} (evaluation {} {score:.4}, return {:.1})",
                final_dir.with_file_name(&b.checkpoint).display(),
                b.best_by,
                b.eval_mean_return
            );
        }
    }
    Ok(())
}

/// Flags of `actuate eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// Checkpoint directory.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Scenario file (default: the one the policy was trained on).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Episodes.
    #[arg(long, default_value_t = 10)]
    episodes: u64,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 1_000_000)]
    seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Include every episode in the JSON.
    #[arg(long)]
    per_episode: bool,
    /// Insertion environment (overrides the scenario's).
    #[arg(long)]
    env: Option<String>,
    /// Insertion start region, T or G (overrides the scenario's).
    #[arg(long)]
    region: Option<String>,
    /// Override one value of the scenario (the file's, or the one trained on), `KEY=VALUE`
    /// with a dotted key (`reward.miss_penalty=0`); repeatable, later ones win.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Act with the trained actor of a SAC policy that averages it (`sac.actor_ema_tau`)
    /// instead of the average, to compare the two on one checkpoint.
    #[arg(long)]
    trained_actor: bool,
    /// Act with samples of the policy's distribution (drawn from --seed) instead of its
    /// mean: the stochastic policy, as MushroomRL's `Core.evaluate` acts (seed 002's
    /// library), independent at every step even where training correlated its noise
    /// (`ppo.noise_correlation`); SAC samples its trained actor. The JSON says which
    /// (`"actions": "sampled"` or `"mean"`).
    #[arg(long, conflicts_with = "stability")]
    sampled: bool,
    /// Check seed 002's stability claims on an MSVF policy instead (the goal a fixed point,
    /// ‖z‖ falling along the field and along the episodes' free-space steps) over the
    /// episodes' starts; fails when a claim does not hold.
    #[arg(long)]
    stability: bool,
    /// Write a PNG frame of every step of every episode into this directory
    /// (`ep<episode>_step<step>.png`, as `actuate rollout --frames`).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Frame size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x240")]
    frame_size: String,
    /// Write one JSON line per reset and step of every episode to this file (as `actuate
    /// rollout --trace`, step 0 after the reset; for insertion with the peg's observation).
    #[arg(long)]
    trace: Option<PathBuf>,
}

/// How the evaluated policy acts: `sampled` or with its `mean`.
fn actions(policy: &Policy) -> &'static str {
    if policy.samples_actions() {
        "sampled"
    } else {
        "mean"
    }
}

/// `v` (a JSON object) with the checkpoint it is about: its directory, algorithm and step.
fn about_checkpoint(mut v: serde_json::Value, dir: &Path, policy: &Policy) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.insert("checkpoint".into(), json!(dir));
        o.insert("algorithm".into(), json!(policy.manifest.algorithm));
        o.insert("step".into(), json!(policy.manifest.step));
        if let Some(actor) = policy.learner.deterministic_actor() {
            // Sampling draws from the trained actor's distribution, never the average's.
            let actor = if policy.samples_actions() {
                "trained"
            } else {
                actor
            };
            o.insert("actor".into(), json!(actor));
        }
        o.insert("actions".into(), json!(actions(policy)));
    }
    v
}

fn stability(args: &EvalArgs, policy: &mut Policy, scenario: &Scenario) -> anyhow::Result<()> {
    let Scenario::Insertion(cfg) = scenario else {
        anyhow::bail!(
            "--stability: needs an insertion policy, not {}",
            scenario.task()
        );
    };
    let r =
        actuate_rl::stability::check_msvf(policy.learner.as_mut(), cfg, args.episodes, args.seed)?;
    let holds = r.holds();
    if args.json {
        let mut v = about_checkpoint(serde_json::to_value(&r)?, &args.checkpoint, policy);
        if let Some(o) = v.as_object_mut() {
            o.insert("holds".into(), json!(holds));
            o.insert("episodes".into(), json!(args.episodes));
            o.insert("seed".into(), json!(args.seed));
        }
        println!("{v}");
    } else {
        let (f, e) = (&r.field, &r.env);
        println!(
            "stability of {} at step {} over {} starts",
            policy.manifest.algorithm, policy.manifest.step, args.episodes
        );
        println!("goal action   max |a| {:.2e}", r.goal_action_max_abs);
        println!(
            "field         {} steps, ‖z‖ rose at {}, {}/{} at the goal (largest final ‖z‖ {:.2e})",
            f.steps, f.increases, f.reached, f.trajectories, f.max_final_norm
        );
        println!(
            "env           {} free steps, ‖z‖ rose at {}; {} contact steps, rose at {} (largest {:.2e}); {}/{} episodes succeeded",
            e.free_steps,
            e.free_increases,
            e.contact_steps,
            e.contact_increases,
            e.max_contact_increase,
            e.successes,
            e.episodes
        );
        println!("holds         {holds}");
    }
    anyhow::ensure!(holds, "the stability claims do not hold for this policy");
    Ok(())
}

pub fn eval(args: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes: need at least 1");
    let manifest = actuate_rl::checkpoint::load(&args.checkpoint)?.manifest;
    set_candle_threads(manifest.config.candle_threads);
    let mut policy = Policy::load(&args.checkpoint)?;
    if args.trained_actor {
        policy.learner.act_with_trained_actor()?;
    }
    if args.sampled {
        // Not the episodes' seed itself, so the noise is not the envs' starts.
        policy.sample_actions(args.seed ^ 0x5A3D_1E00);
    }
    let overrides = crate::common::scenario_overrides(&args.overrides, &args.env, &args.region);
    let scenario = match &args.scenario {
        Some(p) => load_scenario(policy.manifest.task, Some(p), &overrides)?,
        None => {
            let m = &policy.manifest;
            Scenario::from_toml_with_overrides(m.task, &m.scenario_toml, &overrides)
                .context("the scenario trained on")?
                .0
        }
    };
    if args.stability {
        anyhow::ensure!(args.frames.is_none(), "--frames: not with --stability");
        anyhow::ensure!(args.trace.is_none(), "--trace: not with --stability");
        return stability(&args, &mut policy, &scenario);
    }
    // The frames folder and the trace file are made at the first step, so a refused eval
    // (a checkpoint that does not fit the scenario) leaves nothing behind.
    let renderer = match &args.frames {
        Some(dir) => {
            let (w, h) = parse_size(&args.frame_size)?;
            Some((Renderer::new(w, h), dir))
        }
        None => None,
    };
    let mut made_frames = false;
    let mut trace = None;
    let mut report = policy.evaluate_watched(&scenario, args.episodes, args.seed, |m| {
        let shown = |err: anyhow::Error, path: &Path| RlError::Io {
            path: path.display().to_string(),
            cause: std::io::Error::other(format!("{err:#}")),
        };
        if let Some((renderer, dir)) = &renderer {
            if !made_frames {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))
                    .map_err(|e| shown(e, dir))?;
                made_frames = true;
            }
            save_frame(m.env, renderer, dir, m.episode, m.t).map_err(|e| shown(e, dir))?;
        }
        if let Some(path) = &args.trace {
            let out = match &mut trace {
                Some(out) => out,
                None => trace.insert(create_trace(path).map_err(|e| shown(e, path))?),
            };
            write_trace(out, m.env, m.episode, m.t, m.action, m.reward)
                .map_err(|e| shown(e, path))?;
        }
        Ok(())
    })?;
    if let (Some(mut out), Some(path)) = (trace, &args.trace) {
        out.flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if !args.per_episode {
        report.per_episode.clear();
    }
    if args.json {
        let mut v = about_checkpoint(serde_json::to_value(&report)?, &args.checkpoint, &policy);
        if !args.per_episode
            && let Some(o) = v.as_object_mut()
        {
            o.remove("per_episode");
        }
        println!("{v}");
    } else {
        println!(
            "{} episodes of {} ({} at step {}, {} actions)",
            report.episodes,
            report.task,
            policy.manifest.algorithm,
            policy.manifest.step,
            actions(&policy)
        );
        println!(
            "return  {:.2} ± {:.2}",
            report.mean_return.mean, report.mean_return.ci95
        );
        for (k, e) in &report.metrics {
            println!("{k:<8}{:.4} ± {:.4}", e.mean, e.ci95);
        }
        for (k, v) in &report.pooled {
            println!("{k:<8}{v:.4} over all parcels (pooled)");
        }
    }
    Ok(())
}
