//! `actuate rollout`: a baseline controller for N episodes, with task metrics, an optional
//! per-step JSONL trace and PNG frames.

use std::io::Write;
use std::path::PathBuf;

use actuate_tasks::controllers::make_controller;
use actuate_tasks::conveyor::EpisodeMetrics;
use actuate_tasks::insertion::{InsertionConfig, InsertionMetrics, InsertionSummary};
use actuate_tasks::render::{Appearance, Renderer};
use actuate_tasks::vec_env::episode_seed;
use actuate_tasks::{Scenario, Step};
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

    let mut metrics = EpisodeMetrics::new(spec.dt_s);
    let mut insertion = InsertionMetrics::new();
    let is_insertion = matches!(scenario, Scenario::Insertion(_));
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
            metrics.record(step.reward, step.done(), &step.info);
            insertion.record(&step);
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
        if is_insertion {
            bar.set_message(format!("success {:.3}", insertion.summary().success_rate));
        } else {
            bar.set_message(format!("pass {:.3}", metrics.pass_rate()));
        }
    }
    bar.finish_and_clear();
    if let Some(mut out) = trace {
        out.flush()?;
    }

    if let Scenario::Insertion(cfg) = &scenario {
        report_insertion(&args, cfg, &insertion.summary());
        return Ok(());
    }
    let s = metrics.summary();
    let rate_key = if args.scenario.task == "sorting" {
        "accuracy"
    } else {
        "pass_rate"
    };
    if args.json {
        let mut v = json!({
            "task": args.scenario.task,
            "fidelity": spec.fidelity,
            "scenario": args.scenario.scenario.as_ref().map(|p| p.display().to_string()),
            "controller": args.controller,
            "seed": args.seed,
            "episodes": s.episodes,
            "steps": s.steps,
            "parcels_out": s.parcels_out,
            "passed": s.passed,
            "pph": s.pph,
            "efficiency_pph": s.efficiency_pph,
            "mean_gap_m": s.mean_gap_m,
            "jams": s.jams,
            "mean_return": s.mean_return,
            "gap_histogram": s.gap_histogram,
        });
        v[rate_key] = json!(s.pass_rate);
        println!("{v}");
    } else {
        println!("task         {} ({})", args.scenario.task, spec.fidelity);
        println!("controller   {}", args.controller);
        println!(
            "episodes     {} ({} steps, {} jams)",
            s.episodes, s.steps, s.jams
        );
        println!("parcels out  {} ({} passed)", s.parcels_out, s.passed);
        println!("{rate_key:<12} {:.4}", s.pass_rate);
        println!(
            "pph          {:.0} (efficiency {:.0} pph)",
            s.pph, s.efficiency_pph
        );
        match s.mean_gap_m {
            Some(g) => println!("mean gap     {g:.3} m"),
            None => println!("mean gap     -"),
        }
        println!("mean return  {:.2}", s.mean_return);
    }
    Ok(())
}

/// Insertion metrics (seed 002 Figure 3: success rate and steps to goal).
fn report_insertion(args: &RolloutArgs, cfg: &InsertionConfig, s: &InsertionSummary) {
    let env = cfg.env.name();
    let region = cfg.region;
    if args.json {
        let v = json!({
            "task": "insertion",
            "env": env,
            "region": region,
            "scenario": args.scenario.scenario.as_ref().map(|p| p.display().to_string()),
            "controller": args.controller,
            "seed": args.seed,
            "episodes": s.episodes,
            "steps": s.steps,
            "success_rate": s.success_rate,
            "mean_steps_to_goal": s.mean_steps_to_goal,
            "out_of_bounds": s.out_of_bounds,
            "mean_return": s.mean_return,
        });
        println!("{v}");
    } else {
        println!("task                insertion ({env})");
        println!("controller          {}", args.controller);
        println!("episodes            {} ({} steps)", s.episodes, s.steps);
        println!("success_rate        {:.4}", s.success_rate);
        match s.mean_steps_to_goal {
            Some(m) => println!("mean_steps_to_goal  {m:.1}"),
            None => println!("mean_steps_to_goal  -"),
        }
        println!("out_of_bounds       {}", s.out_of_bounds);
        println!("mean return         {:.2}", s.mean_return);
    }
}
