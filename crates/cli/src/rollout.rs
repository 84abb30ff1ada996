//! `actuate rollout`: a baseline controller for N episodes, with task metrics, an optional
//! per-step JSONL trace and PNG frames.

use std::io::Write;
use std::path::PathBuf;

use actuate_tasks::Step;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::render::{Appearance, Renderer};
use actuate_tasks::vec_env::episode_seed;
use anyhow::Context;
use clap::Args;
use serde_json::json;

use crate::common::{ScenarioArgs, create_trace, parse_size, progress, save_frame, write_trace};

/// Flags of `actuate rollout`.
#[derive(Args)]
pub struct RolloutArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller: greedy (singulation), heuristic (sorting), linear_attractor, scripted,
    /// scripted_slide or scripted_funnel (insertion), random, zero.
    #[arg(long)]
    controller: String,
    /// Episodes to run.
    #[arg(long, default_value_t = 10)]
    episodes: u64,
    /// Seed: episode e runs from a seed derived from (seed, e).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object with the metrics.
    #[arg(long)]
    json: bool,
    /// Write one JSON line per step to this file.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Write a PNG frame per step into this directory.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Frame size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x240")]
    frame_size: String,
    /// Randomise the frames' appearance per episode.
    #[arg(long)]
    random_appearance: bool,
}

pub fn run(args: RolloutArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes: need at least 1");
    let scenario = args.scenario.load()?;
    let mut env = scenario.build(args.seed)?;
    let spec = env.spec().clone();
    let mut controller = make_controller(&args.controller, &scenario, &spec, args.seed)?;
    let (w, h) = parse_size(&args.frame_size)?;
    let mut renderer = Renderer::new(w, h);
    if let Some(dir) = &args.frames {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut trace = args.trace.as_deref().map(create_trace).transpose()?;

    let task = scenario.kind();
    let mut metrics = task.recorder(&spec);
    let main = task.main_metric().map(|m| m.name);
    let mut action = vec![0.0f32; spec.action.dim()];
    let mut step = Step::empty();
    let bar = progress(args.episodes, "rollout");
    for episode in 0..args.episodes {
        let mut obs = env.reset(episode_seed(args.seed, 0, episode));
        if args.random_appearance {
            renderer.appearance = Appearance::randomized(episode_seed(args.seed, 1, episode));
        }
        let mut t = 0u32;
        if let Some(dir) = &args.frames {
            save_frame(env.as_mut(), &renderer, dir, episode, t)?;
        }
        loop {
            controller.act(&obs, &mut action);
            env.step_into(&action, &mut step)?;
            t += 1;
            metrics.record(&step);
            if let Some(out) = &mut trace {
                write_trace(out, env.as_ref(), episode, t, &action, step.reward)?;
            }
            if let Some(dir) = &args.frames {
                save_frame(env.as_mut(), &renderer, dir, episode, t)?;
            }
            if step.done() {
                break;
            }
            std::mem::swap(&mut obs, &mut step.obs);
        }
        bar.inc(1);
        if let Some((name, value)) =
            main.and_then(|m| metrics.values().into_iter().find(|v| v.0 == m))
        {
            bar.set_message(format!("{name} {value:.3}"));
        }
    }
    bar.finish_and_clear();
    if let Some(mut out) = trace {
        out.flush()?;
    }

    let mut report = serde_json::Map::new();
    report.insert("task".into(), json!(task.name()));
    for (key, value) in scenario.labels() {
        report.insert(key.into(), json!(value));
    }
    report.insert("fidelity".into(), json!(spec.fidelity));
    report.insert(
        "scenario".into(),
        json!(
            args.scenario
                .scenario
                .as_ref()
                .map(|p| p.display().to_string())
        ),
    );
    report.insert("controller".into(), json!(args.controller));
    report.insert("seed".into(), json!(args.seed));
    report.extend(metrics.summary());
    if args.json {
        println!("{}", serde_json::Value::Object(report));
    } else {
        // One line per value, the histogram left to --json.
        for (key, value) in &report {
            match value {
                serde_json::Value::Object(_) => {}
                serde_json::Value::Number(n) if n.is_f64() => {
                    println!("{key:<20} {:.4}", n.as_f64().unwrap_or(f64::NAN))
                }
                serde_json::Value::Null => println!("{key:<20} -"),
                serde_json::Value::String(text) => println!("{key:<20} {text}"),
                other => println!("{key:<20} {other}"),
            }
        }
    }
    Ok(())
}
