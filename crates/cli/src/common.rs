//! Pieces the subcommands share: loading a scenario, progress bars, the machine's name.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};

use actuate_tasks::render::Renderer;
use actuate_tasks::{Env, Observation, Scenario, TaskKind};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

/// The scenario for `task`: the file's, or the paper default, with `--set` overrides of its
/// keys applied.
pub fn load_scenario(
    task: TaskKind,
    file: Option<&Path>,
    overrides: &[String],
) -> anyhow::Result<Scenario> {
    let text = match file {
        None => String::new(),
        Some(path) => {
            std::fs::metadata(path)
                .with_context(|| format!("reading scenario {}", path.display()))?;
            actuate_tasks::scenario::read_extended(path, &[])
                .with_context(|| format!("reading scenario {}", path.display()))?
        }
    };
    let what = file.map_or("the default scenario".into(), |p| {
        format!("scenario {}", p.display())
    });
    Ok(Scenario::from_toml_with_overrides(task, &text, overrides)
        .with_context(|| what)?
        .0)
}

/// The flags that pick a task's scenario, shared by the subcommands that run an env.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Task: singulation, sorting, insertion or pendulum.
    #[arg(long)]
    pub task: TaskKind,
    /// Scenario TOML (default: the paper's setting).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Insertion environment: box2d, lshape2d, box3d, panda_stick, panda_lshape (the same as
    /// `--set env=E`, after the other `--set`s).
    #[arg(long)]
    pub env: Option<String>,
    /// Insertion start region: T (training) or G (generalisation; the same as
    /// `--set region=R`, after the other `--set`s).
    #[arg(long)]
    pub region: Option<String>,
    /// Override one value of the scenario, `KEY=VALUE` with a dotted key
    /// (`greedy.margin=0.2`, `reward.miss_penalty=10`); repeatable, later ones win.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

impl ScenarioArgs {
    /// The scenario these flags name.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let overrides = scenario_overrides(&self.overrides, &self.env, &self.region);
        load_scenario(self.task, self.scenario.as_deref(), &overrides)
    }
}

/// `--set` overrides of a scenario's keys, then `--env E` and `--region R` as `env=E` and
/// `region=R` (scenario keys of insertion; refused by name on the other tasks).
pub fn scenario_overrides(
    overrides: &[String],
    env: &Option<String>,
    region: &Option<String>,
) -> Vec<String> {
    let mut all = overrides.to_vec();
    all.extend(env.iter().map(|e| format!("env={e}")));
    all.extend(region.iter().map(|r| format!("region={r}")));
    all
}

/// A progress bar on stderr when stdout is a terminal; hidden otherwise.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    if !std::io::stdout().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {per_sec} eta {eta} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

/// CPU model and core count, for benchmark records.
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{model}, {cores} cores")
}

/// `--frame-size`: WIDTHxHEIGHT, each side in 16..=4096.
pub fn parse_size(s: &str) -> anyhow::Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .context("--frame-size: expected WIDTHxHEIGHT, e.g. 640x240")?;
    let (w, h): (u32, u32) = (
        w.parse().context("--frame-size: width")?,
        h.parse().context("--frame-size: height")?,
    );
    anyhow::ensure!(
        (16..=4096).contains(&w) && (16..=4096).contains(&h),
        "--frame-size: each side must be in 16..=4096"
    );
    Ok((w, h))
}

/// Renders `env`'s scene into `dir` as `ep<episode>_step<step>.png`.
pub fn save_frame(
    env: &mut dyn Env,
    renderer: &Renderer,
    dir: &std::path::Path,
    episode: u64,
    step: u32,
) -> anyhow::Result<()> {
    let img = renderer.render(&env.scene());
    let path = dir.join(format!("ep{episode:04}_step{step:05}.png"));
    img.save(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// A `--trace` file, created (truncated) for writing.
pub fn create_trace(path: &Path) -> anyhow::Result<BufWriter<File>> {
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    Ok(BufWriter::new(file))
}

/// One `--trace` line: `{"episode", "step", "parcels": [{"id", "x", "y", "w", "l", "angle",
/// "vx", "vy"}], "actions", "reward"}` in metres, radians and m/s; for the tasks without
/// parcels (insertion, pendulum) also `"obs"`, the observation (insertion: the peg's position,
/// then the rotation matrix row by row), their parcels empty.
pub fn write_trace(
    out: &mut impl Write,
    env: &dyn Env,
    episode: u64,
    step: u32,
    action: &[f32],
    reward: f32,
) -> anyhow::Result<()> {
    let world = env.parcel_world();
    let parcels: Vec<_> = world
        .iter()
        .flat_map(|w| w.parcels())
        .map(|p| {
            json!({"id": p.id, "x": p.x_m, "y": p.y_m, "w": p.size_x_m, "l": p.size_y_m,
                   "angle": p.angle_rad, "vx": p.vx_mps, "vy": p.vy_mps})
        })
        .collect();
    let mut line = json!({"episode": episode, "step": step, "parcels": parcels, "actions": action, "reward": reward});
    if world.is_none() {
        let mut obs = Observation::Vector(Vec::new());
        env.observe_into(&mut obs);
        line["obs"] = json!(obs.values());
    }
    writeln!(out, "{line}")?;
    Ok(())
}
