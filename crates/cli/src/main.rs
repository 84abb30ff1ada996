//! `actuate`: the command-line entry point. Each subcommand lives in its own module; this file
//! only parses flags and dispatches.

mod bench;
mod bench_dashboard;
mod bench_platform;
mod common;
mod rollout;
mod serve;
mod tasks;
mod train;
mod up;

use clap::{Parser, Subcommand};

/// mimalloc instead of the system allocator: candle allocates a fresh buffer for every tensor,
/// and glibc returns the large ones to the kernel on free, so each SAC gradient step paid
/// ~14 % of its time in page faults (bench/notes/learning.md, "Throughput against SB3").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Actuate: simulate, benchmark, train and serve RL control policies for conveyors.
#[derive(Parser)]
#[command(name = "actuate", version, about)]
struct Cli {
    /// How the services (`up`, `serve`) write their log lines on stderr: `text` or `json`
    /// (one object per line, with the span's fields: request_id, run_id, …). Levels come
    /// from `RUST_LOG` (default `info`, e.g. `RUST_LOG=actuate_training=debug`).
    #[arg(long, global = true, default_value = "text")]
    log_format: actuate_proto::telemetry::LogFormat,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the tasks with their observation and action spaces.
    Tasks(tasks::TasksArgs),
    /// Run a baseline controller for some episodes and report the task metrics.
    Rollout(rollout::RolloutArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Train a policy from a config file (PPO or SAC).
    Train(train::TrainArgs),
    /// Evaluate a checkpoint: task metrics with 95 % confidence intervals.
    Eval(train::EvalArgs),
    /// Run one service alone (simulation, policy, training, vision).
    Serve(serve::ServeArgs),
    /// Run every service and the REST gateway in one process.
    Up(up::UpArgs),
    /// Probe a service's health (exit 0: serving).
    Health(serve::HealthArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    if matches!(cli.command, Command::Serve(_) | Command::Up(_)) {
        actuate_proto::telemetry::init_logging(cli.log_format);
    }
    let result = match cli.command {
        Command::Tasks(a) => tasks::run(a),
        Command::Rollout(a) => rollout::run(a),
        Command::Bench(b) => bench::run(b),
        Command::Train(a) => train::train(a),
        Command::Eval(a) => train::eval(a),
        Command::Serve(a) => serve::run(a),
        Command::Up(a) => up::run(a),
        Command::Health(a) => serve::health(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
