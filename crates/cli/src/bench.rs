//! `actuate bench sim`: env steps per second of a task, with pre-sampled random actions (the
//! controller's cost is not the simulator's), on one or more threads.

use std::time::Instant;

use actuate_tasks::sorting::ArrivalConfig;
use actuate_tasks::{Env, Scenario, VecEnv};
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::common::{ScenarioArgs, machine, progress};

/// Benchmarks.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Simulator throughput.
    Sim(SimArgs),
    /// Frames rendered per second (the frame of every step of a random rollout).
    Render(RenderArgs),
    /// Physics steps per second of a reference scene, to compare with PyBullet's.
    Physics(PhysicsArgs),
    /// Serving numbers of the platform over loopback (Act, Step, GET /runs).
    Platform(crate::bench_platform::PlatformArgs),
    /// The dashboard's page times with thousands of runs and millions of points.
    Dashboard(crate::bench_dashboard::DashboardArgs),
}

/// Flags of `actuate bench physics`.
#[derive(Args)]
pub struct PhysicsArgs {
    /// Scene: box_on_plane (a 6 cm cube resting on a plane, 240 Hz) or panda_home (the
    /// Franka Panda holding its ready pose over the plane with the cube).
    #[arg(long, default_value = "box_on_plane")]
    scene: String,
    /// Physics steps to time.
    #[arg(long, default_value_t = 200_000)]
    steps: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn physics(args: PhysicsArgs) -> anyhow::Result<()> {
    use actuate_tasks::insertion::reference::ReferenceScene;
    use actuate_tasks::insertion::{ControlConfig, PhysicsConfig};
    anyhow::ensure!(args.steps >= 1, "--steps: need at least 1");
    let (physics, control) = (PhysicsConfig::default(), ControlConfig::default());
    let mut scene = match args.scene.as_str() {
        "box_on_plane" => ReferenceScene::box_on_plane(&physics, &control),
        "panda_home" => ReferenceScene::panda_home(&physics, &control),
        other => {
            anyhow::bail!("--scene: unknown scene `{other}` (expected box_on_plane, panda_home)")
        }
    };
    // Settle first: the timed steps are the resting contact's.
    for _ in 0..240 {
        scene.step();
    }
    let start = Instant::now();
    for _ in 0..args.steps {
        scene.step();
    }
    let wall = start.elapsed().as_secs_f64();
    let rate = args.steps as f64 / wall;
    let v = json!({"scene": args.scene, "steps": args.steps, "wall_s": wall, "physics_steps_per_s": rate,
                   "height_m": scene.height(), "arm_deviation_rad": scene.arm_deviation(),
                   "hz": control.physics_hz, "machine": machine()});
    if args.json {
        println!("{v}");
    } else {
        let arm = scene
            .arm_deviation()
            .map(|d| format!(", arm {d:.4} rad off its pose"))
            .unwrap_or_default();
        println!(
            "{} at {} Hz: {rate:.0} physics steps/s (box at {:.4} m{arm})",
            args.scene,
            control.physics_hz,
            scene.height()
        );
        println!("machine  {}", machine());
    }
    Ok(())
}

/// Flags of `actuate bench render`.
#[derive(Args)]
pub struct RenderArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Frames to render.
    #[arg(long, default_value_t = 500)]
    frames: u64,
    /// Frame width, pixels.
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Frame height, pixels.
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// Randomised appearance (lighting, noise, blur) instead of the plain look.
    #[arg(long)]
    random_appearance: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    use actuate_tasks::controllers::make_controller;
    use actuate_tasks::render::{Appearance, Renderer};
    anyhow::ensure!(args.frames >= 1, "--frames: need at least 1");
    anyhow::ensure!(
        (16..=8192).contains(&args.width) && (16..=8192).contains(&args.height),
        "--width/--height: 16..=8192"
    );
    let scenario = args.scenario.load()?;
    let mut env = scenario.build(0)?;
    let spec = env.spec().clone();
    let mut ctl = make_controller("random", &scenario, &spec, 0)?;
    let mut renderer = Renderer::new(args.width, args.height);
    if args.random_appearance {
        renderer.appearance = Appearance::randomized(1);
    }
    let mut img = image::RgbImage::new(args.width, args.height);
    let mut obs = env.reset(0);
    let mut action = vec![0.0; spec.action.dim()];
    let mut busy = std::time::Duration::ZERO;
    for _ in 0..args.frames {
        ctl.act(&obs, &mut action);
        let step = env.step(&action)?;
        obs = if step.done() { env.reset(1) } else { step.obs };
        let t = Instant::now();
        renderer.render_into(&env.scene(), &mut img);
        busy += t.elapsed();
    }
    let fps = args.frames as f64 / busy.as_secs_f64();
    let v = json!({"task": args.scenario.task, "width": args.width, "height": args.height, "frames": args.frames,
                   "random_appearance": args.random_appearance, "frames_per_s": fps, "ms_per_frame": 1000.0 / fps, "machine": machine()});
    if args.json {
        println!("{v}");
    } else {
        println!(
            "{} {}x{}: {fps:.0} frames/s ({:.2} ms a frame)",
            args.scenario.task,
            args.width,
            args.height,
            1000.0 / fps
        );
    }
    Ok(())
}

/// Flags of `actuate bench sim`.
#[derive(Args)]
pub struct SimArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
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
        BenchCommand::Render(a) => render(a),
        BenchCommand::Physics(a) => physics(a),
        BenchCommand::Platform(a) => crate::bench_platform::run(a),
        BenchCommand::Dashboard(a) => crate::bench_dashboard::run(a),
    }
}

fn sim(args: SimArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.envs >= 1, "--envs: need at least 1");
    anyhow::ensure!(
        args.steps >= args.envs as u64,
        "--steps: need at least one step per env"
    );
    let mut scenario = args.scenario.load()?;
    if let Some(k) = args.parcels {
        anyhow::ensure!(k >= 1, "--parcels: need at least 1");
        match &mut scenario {
            Scenario::Singulation(c) => {
                c.max_parcels = k as usize;
                c.initial_parcels = Some((k as usize).saturating_sub(1).max(1));
            }
            Scenario::Sorting(c) => c.arrivals = ArrivalConfig::KeepPresent { parcels: k },
            _ => anyhow::bail!("--parcels: {} has no parcels", args.scenario.task),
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
    // The sum of every reward: a fingerprint of the trajectories (a change meant to be
    // only faster must leave it the same).
    let mut reward_sum = 0f64;
    let (mut on_module, mut samples) = (0u64, 0u64);
    let exit = module_exit(&scenario);
    let sorting = matches!(scenario, Scenario::Sorting(_));
    let start = Instant::now();
    for r in 0..rounds {
        vec.step(&pool[r as usize % pool.len()])?;
        for s in vec.steps() {
            parcel_steps += s.info.task.conveyor().map_or(0, |c| c.parcels_present) as u64;
            reward_sum += s.reward as f64;
        }
        if sorting && r % 16 == 0 {
            samples += 1;
            for i in 0..vec.len() {
                on_module += vec
                    .env(i)
                    .parcel_world()
                    .map_or(&[][..], |w| w.parcels())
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
        "task": args.scenario.task,
        "fidelity": spec.fidelity,
        "envs": args.envs,
        "threads": args.threads,
        "actions": args.actions,
        "steps": env_steps,
        "wall_s": wall,
        "env_steps_per_s": env_steps as f64 / wall,
        "parcel_steps_per_s": parcel_steps as f64 / wall,
        "mean_parcels": parcel_steps as f64 / env_steps as f64,
        "reward_sum": reward_sum,
        "mean_parcels_on_module": if sorting { Some(on_module as f64 / (samples * vec.len() as u64) as f64) } else { None },
        "machine": machine(),
    });
    if args.json {
        println!("{v}");
    } else {
        println!(
            "{} ({}), {} envs on {} threads",
            args.scenario.task, spec.fidelity, args.envs, args.threads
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
        _ => f32::MAX,
    }
}
