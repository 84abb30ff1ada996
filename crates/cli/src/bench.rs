//! `actuate bench sim`: env steps per second of a task, with pre-sampled random actions (the
//! controller's cost is not the simulator's), on one or more threads.

use std::path::PathBuf;
use std::time::Instant;

use actuate_tasks::sorting::ArrivalConfig;
use actuate_tasks::{Env, Scenario, VecEnv};
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::common::{load_scenario, machine, progress};

/// Benchmarks.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Simulator throughput.
    Sim(SimArgs),
}

/// Flags of `actuate bench sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Task: singulation or sorting.
    #[arg(long)]
    task: String,
    /// Scenario TOML (default: the paper's setting).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Parcels to keep in play: singulation's max_parcels; sorting keeps this many on the
    /// feed and module.
    #[arg(long)]
    parcels: Option<u32>,
    /// Env steps to time (over all envs).
    #[arg(long)]
    steps: u64,
    /// Envs stepped together.
    #[arg(long, default_value_t = 1)]
    envs: usize,
    /// Threads stepping them.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Actions: `random` (uniform in the action box) or `forward` (sorting: every cell points
    /// straight ahead, random speeds; singulation: same as random).
    #[arg(long, default_value = "random")]
    actions: String,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Sim(a) => sim(a),
    }
}

fn sim(args: SimArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.envs >= 1, "--envs: need at least 1");
    anyhow::ensure!(
        args.steps >= args.envs as u64,
        "--steps: need at least one step per env"
    );
    let mut scenario = load_scenario(&args.task, args.scenario.as_deref())?;
    if let Some(k) = args.parcels {
        anyhow::ensure!(k >= 1, "--parcels: need at least 1");
        match &mut scenario {
            Scenario::Singulation(c) => {
                c.max_parcels = k as usize;
                c.initial_parcels = Some((k as usize).saturating_sub(1).max(1));
            }
            Scenario::Sorting(c) => c.arrivals = ArrivalConfig::KeepPresent { parcels: k },
        }
    }
    let envs: Vec<Box<dyn Env>> = (0..args.envs)
        .map(|_| scenario.build(args.seed))
        .collect::<Result<_, _>>()?;
    let mut vec = VecEnv::new(envs, args.threads)?;
    vec.reset(args.seed);
    let spec = vec.spec().clone();
    let dim = spec.action.dim();
    anyhow::ensure!(
        matches!(args.actions.as_str(), "random" | "forward"),
        "--actions: expected random or forward"
    );
    let forward = args.actions == "forward";
    // A pool of random actions, sampled up front.
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let pool: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            (0..dim * args.envs)
                .map(|i| {
                    let d = i % dim;
                    let (lo, hi) = (spec.action.low[d], spec.action.high[d]);
                    if forward && spec.action.units[d] == "rad" {
                        std::f32::consts::FRAC_PI_2
                    } else {
                        lo + (hi - lo) * rng.random::<f32>()
                    }
                })
                .collect()
        })
        .collect();
    let rounds = args.steps / args.envs as u64;
    // Warm up: fill the conveyor to its steady state.
    for r in 0..(rounds / 20).clamp(50, 2_000) {
        vec.step(&pool[r as usize % pool.len()])?;
    }
    let bar = progress(rounds, "bench");
    let mut parcel_steps = 0u64;
    let (mut on_module, mut samples) = (0u64, 0u64);
    let exit = module_exit(&scenario);
    let start = Instant::now();
    for r in 0..rounds {
        vec.step(&pool[r as usize % pool.len()])?;
        for s in vec.steps() {
            parcel_steps += s.info.parcels_present as u64;
        }
        if r % 16 == 0 {
            samples += 1;
            for i in 0..vec.len() {
                on_module += vec
                    .env(i)
                    .parcels()
                    .iter()
                    .filter(|p| p.y_m >= 0.0 && p.y_m < exit)
                    .count() as u64;
            }
        }
        if r % 1024 == 0 {
            bar.set_position(r);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let env_steps = rounds * args.envs as u64;
    let v = json!({
        "task": args.task,
        "fidelity": spec.fidelity,
        "envs": args.envs,
        "threads": args.threads,
        "actions": args.actions,
        "steps": env_steps,
        "wall_s": wall,
        "env_steps_per_s": env_steps as f64 / wall,
        "parcel_steps_per_s": parcel_steps as f64 / wall,
        "mean_parcels": parcel_steps as f64 / env_steps as f64,
        "mean_parcels_on_module": if args.task == "sorting" { Some(on_module as f64 / (samples * vec.len() as u64) as f64) } else { None },
        "machine": machine(),
    });
    if args.json {
        println!("{v}");
    } else {
        println!(
            "{} ({}), {} envs on {} threads",
            args.task, spec.fidelity, args.envs, args.threads
        );
        println!("env_steps_per_s     {:.0}", env_steps as f64 / wall);
        println!("parcel_steps_per_s  {:.0}", parcel_steps as f64 / wall);
        println!(
            "mean parcels        {:.1}",
            parcel_steps as f64 / env_steps as f64
        );
        println!("machine             {}", machine());
    }
    Ok(())
}

fn module_exit(s: &Scenario) -> f32 {
    match s {
        Scenario::Sorting(c) => (c.module.rows * c.module.modules) as f32 * c.module.cell_m,
        Scenario::Singulation(_) => f32::MAX,
    }
}
