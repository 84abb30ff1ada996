//! A short training run really learns: PPO with the rl-baselines3-zoo Pendulum settings
//! improves the deterministic evaluation return well beyond the untrained policy's within
//! 40,960 steps. (The full learning checks are benchmarks: bench/rl.sh, BENCHMARKS.md and
//! bench/notes/learning.md.)

use std::path::Path;

use actuate_rl::eval::evaluate;
use actuate_rl::train::load_scenario;
use actuate_rl::{TrainConfig, Trainer};

#[test]
fn ppo_learns_pendulum_in_a_short_run() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/pendulum-ppo-zoo.toml"),
    )
    .unwrap();
    let mut cfg = TrainConfig::from_toml(&text).unwrap();
    cfg.total_steps = 40_960;
    cfg.eval.episodes = 5;
    let (scenario, toml) = load_scenario(&cfg, Path::new(".")).unwrap();
    let out = std::env::temp_dir().join(format!("actuate-smoke-{}", std::process::id()));
    let mut trainer = Trainer::new(cfg, scenario.clone(), toml, out.clone()).unwrap();
    let before = evaluate(trainer.learner(), &scenario, 5, 123)
        .unwrap()
        .mean_return
        .mean;
    let mut evals = Vec::new();
    trainer
        .run(None, |p| {
            if let Some(e) = &p.eval {
                evals.push(e.mean_return.mean);
            }
        })
        .unwrap();
    let after = evaluate(trainer.learner(), &scenario, 5, 123)
        .unwrap()
        .mean_return
        .mean;
    let _ = std::fs::remove_dir_all(&out);
    assert_eq!(evals.len(), 1, "one evaluation, at the end");
    assert!(
        after > before + 300.0 && after > -900.0,
        "return {before:.0} → {after:.0}"
    );
}
