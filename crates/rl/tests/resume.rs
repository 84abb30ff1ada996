//! Checkpoints continue runs exactly: 2N progress points equal N, save, resume, N — for PPO
//! and SAC, envs and RNG included; a seeded run repeats bit for bit; a loaded policy acts as
//! the one that was saved.

use actuate_tasks::TaskKind;
use std::path::Path;

use actuate_rl::checkpoint;
use actuate_rl::train::load_scenario;
use actuate_rl::{Policy, TrainConfig, Trainer};

const PPO: &str = r#"
algorithm = "ppo"
total_steps = 512
seed = 7
[env]
task = "pendulum"
num_envs = 2
[ppo]
n_steps = 64
batch_size = 32
n_epochs = 2
normalize_obs = true
normalize_reward = true
[eval]
episodes = 1
"#;

const SAC: &str = r#"
algorithm = "sac"
total_steps = 240
seed = 3
report_every_steps = 60
[env]
task = "pendulum"
num_envs = 1
[sac]
learning_starts = 50
batch_size = 16
buffer_size = 1000
hidden = [16, 16]
[eval]
episodes = 1
"#;

fn trainer(text: &str, out: &Path) -> Trainer {
    let cfg = TrainConfig::from_toml(text).unwrap();
    let (scenario, toml) = load_scenario(&cfg, Path::new(".")).unwrap();
    Trainer::new(cfg, scenario, toml, out.to_path_buf()).unwrap()
}

fn tensors(dir: &Path) -> Vec<(String, Vec<f32>)> {
    let loaded = checkpoint::load(dir).unwrap();
    let mut v: Vec<_> = loaded
        .model
        .iter()
        .map(|(k, t)| {
            (
                k.clone(),
                t.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn check_resume_equals_straight(text: &str, name: &str) {
    let root = std::env::temp_dir().join(format!("actuate-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let straight = trainer(text, &root.join("straight"))
        .run(None, |_| {})
        .unwrap();
    let half = trainer(text, &root.join("split"))
        .run(Some(2), |_| {})
        .unwrap();
    let mut resumed = Trainer::resume(&half).unwrap();
    let split = resumed.run(None, |_| {}).unwrap();
    assert_eq!(straight.file_name(), split.file_name(), "same final step");
    let (a, b) = (tensors(&straight), tensors(&split));
    assert_eq!(a.len(), b.len());
    for ((ka, va), (kb, vb)) in a.iter().zip(&b) {
        assert_eq!(ka, kb);
        assert!(va == vb, "{name}: tensor {ka} differs after resuming");
    }
    let (ma, mb) = (
        checkpoint::load(&straight).unwrap().manifest,
        checkpoint::load(&split).unwrap().manifest,
    );
    assert_eq!(ma.envs, mb.envs, "{name}: env state differs");
    assert_eq!(ma.learner, mb.learner, "{name}: learner state differs");
    assert_eq!(ma.normalization, mb.normalization);
    // A second straight run from the same seed is the same run.
    let again = trainer(text, &root.join("again"))
        .run(None, |_| {})
        .unwrap();
    assert_eq!(tensors(&again), a, "{name}: a seeded run repeats");
    // The saved policy acts exactly as the trainer's did.
    let mut policy = Policy::load(&straight).unwrap();
    let rows: Vec<f32> = (0..30)
        .map(|i| ((i * 37) % 11) as f32 * 0.2 - 1.0)
        .collect();
    let mut live = Trainer::resume(&straight).unwrap();
    let a1 = policy.learner.act(&rows, true).unwrap();
    let a2 = live.learner().act(&rows, true).unwrap();
    assert_eq!(a1, a2);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn ppo_resume_continues_the_same_run() {
    check_resume_equals_straight(PPO, "ppo");
}

#[test]
fn ppo_with_a_state_dependent_std_resumes_the_same_run() {
    let text = PPO.replace(
        "[ppo]",
        "[ppo]\nstate_dependent_std = true\npi_hidden = [16]",
    );
    check_resume_equals_straight(&text, "ppo-state-std");
}

#[test]
fn ppo_with_correlated_noise_resumes_the_same_run() {
    // The noise state ε is part of the run: without it in the checkpoint the resumed half
    // draws different actions.
    let text = PPO.replace("[ppo]", "[ppo]\nnoise_correlation = 0.9");
    check_resume_equals_straight(&text, "ppo-correlated");
}

#[test]
fn ppo_with_an_adaptive_learning_rate_resumes_the_same_run() {
    // α is part of the run: a resumed half that restarted from learning_rate would step
    // differently. κ is tiny, so α falls at every minibatch and differs at the split.
    let text = PPO.replace(
        "[ppo]",
        "[ppo]\nadaptive_lr_kl = 1e-7\nadaptive_lr_min = 1e-9",
    );
    check_resume_equals_straight(&text, "ppo-adaptive-lr");
}

#[test]
fn ppo_with_controller_starts_resumes_the_same_run() {
    // A wrapped env's start depends on its episode seed alone, so the snapshot's replay
    // rebuilds it; a resume that lost the wrapper would start its episodes elsewhere.
    let text = format!(
        "{PPO}\n[env.controller_starts]\ncontroller = \"random\"\nfraction = 0.5\nmax_steps = 50\n"
    );
    check_resume_equals_straight(&text, "ppo-controller-starts");
}

#[test]
fn sac_resume_continues_the_same_run() {
    check_resume_equals_straight(SAC, "sac");
}

#[test]
fn sac_with_a_linear_lr_decay_resumes_the_same_run() {
    // The step size is a function of the progress, so the resumed half continues the
    // schedule rather than restarting it from learning_rate.
    let text = SAC.replace("[sac]", "[sac]\nlinear_lr_decay = true");
    check_resume_equals_straight(&text, "sac-lr-decay");
}

#[test]
fn sac_with_an_averaged_actor_resumes_the_same_run() {
    // The averaged weights are part of the run: a resumed half that restarted them from the
    // trained actor would act differently at the end.
    let text = SAC.replace("[sac]", "[sac]\nactor_ema_tau = 0.05");
    check_resume_equals_straight(&text, "sac-averaged-actor");
}

#[test]
fn an_averaged_actor_leaves_training_as_it_was_and_is_the_deterministic_policy() {
    let root = std::env::temp_dir().join(format!("actuate-averaged-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let plain = trainer(SAC, &root.join("plain")).run(None, |_| {}).unwrap();
    let averaged = trainer(
        &SAC.replace("[sac]", "[sac]\nactor_ema_tau = 0.05"),
        &root.join("averaged"),
    )
    .run(None, |_| {})
    .unwrap();
    let (a, b) = (tensors(&plain), tensors(&averaged));
    // Every tensor of the plain run (actor, critics, targets, α) is the same in the other:
    // exploration and the gradients use the trained actor, and averaging draws no numbers.
    let extra: Vec<_> = b
        .iter()
        .filter(|(k, _)| !a.iter().any(|(ka, _)| ka == k))
        .map(|(k, _)| k.clone())
        .collect();
    assert!(!extra.is_empty() && extra.iter().all(|k| k.starts_with("averaged.actor.")));
    for (k, v) in &a {
        let w = &b.iter().find(|(kb, _)| kb == k).unwrap().1;
        assert!(v == w, "tensor {k} differs with an averaged actor");
    }
    // The averaged weights lag the trained ones: 190 actor steps at τ 0.05 leave them apart.
    let weight = |name: &str| &b.iter().find(|(k, _)| k == name).unwrap().1;
    assert_ne!(
        weight("actor.net.out.weight"),
        weight("averaged.actor.net.out.weight")
    );
    // The deterministic policy is the average; the plain run's is the trained actor.
    let rows: Vec<f32> = (0..30)
        .map(|i| ((i * 37) % 11) as f32 * 0.2 - 1.0)
        .collect();
    let act = |dir: &Path| Policy::load(dir).unwrap().learner.act(&rows, true).unwrap();
    assert_ne!(act(&plain), act(&averaged));
    // Asked for its trained actor, the averaged run's policy is the plain run's; a policy
    // with no average refuses, naming the key.
    let mut trained = Policy::load(&averaged).unwrap();
    assert_eq!(trained.learner.deterministic_actor(), Some("averaged"));
    trained.learner.act_with_trained_actor().unwrap();
    assert_eq!(trained.learner.deterministic_actor(), Some("trained"));
    assert_eq!(trained.learner.act(&rows, true).unwrap(), act(&plain));
    // It keeps the average: what it saves still holds every tensor of the run.
    let saved = trained.learner.save().unwrap();
    let names = |parts: &[(String, candle_core::Tensor)]| {
        let mut n: Vec<String> = parts.iter().map(|(k, _)| k.clone()).collect();
        n.sort();
        n
    };
    assert_eq!(
        names(&saved.model),
        names(
            &Policy::load(&averaged)
                .unwrap()
                .learner
                .save()
                .unwrap()
                .model
        )
    );
    assert_eq!(
        Policy::load(&plain).unwrap().learner.deterministic_actor(),
        None
    );
    let refused = Policy::load(&plain)
        .unwrap()
        .learner
        .act_with_trained_actor()
        .unwrap_err();
    assert!(
        refused.to_string().contains("sac.actor_ema_tau"),
        "{refused}"
    );
    // With τ_π = 1 the average is the trained actor, so the two policies act alike.
    let copy = trainer(
        &SAC.replace("[sac]", "[sac]\nactor_ema_tau = 1.0"),
        &root.join("copy"),
    )
    .run(None, |_| {})
    .unwrap();
    assert_eq!(act(&plain), act(&copy));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn sac_linear_lr_decay_falls_from_each_learning_rate_to_zero_with_the_progress() {
    let tmp = tempfile::tempdir().unwrap();
    let rate = |text: &str, dir: &str| {
        let mut rates = Vec::new();
        trainer(text, &tmp.path().join(dir))
            .run(None, |p| {
                let rate = |k: &str| p.losses[k].as_f64().unwrap();
                rates.push((p.step, rate("learning_rate"), rate("actor_learning_rate")))
            })
            .unwrap();
        rates
    };
    let text = SAC.replace(
        "[sac]",
        "[sac]\nlinear_lr_decay = true\nactor_learning_rate = 1e-5",
    );
    let decayed = rate(&text, "decay");
    assert_eq!(decayed.len(), 4, "a point every 60 of 240 steps");
    for &(step, critic, actor) in &decayed {
        // The last gradient step of a point ran at the progress before its env step.
        let left = 1.0 - (step - 1) as f64 / 240.0;
        assert!(
            (critic - 3e-4 * left).abs() < 1e-12,
            "step {step}: {critic}"
        );
        assert!(
            (actor - 1e-5 * left).abs() < 1e-12,
            "step {step}: actor {actor}"
        );
    }
    for (step, critic, actor) in rate(SAC, "constant") {
        assert_eq!(
            (critic, actor),
            (3e-4, 3e-4),
            "step {step}: without the decay the rates stay"
        );
    }
}

#[test]
fn best_json_always_describes_this_run() {
    use actuate_rl::checkpoint::{BEST_FILE, BestEval};
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let read = || -> Option<BestEval> {
        let text = std::fs::read_to_string(run.join(BEST_FILE)).ok()?;
        Some(serde_json::from_str(&text).unwrap())
    };
    let stale = |step: u64| {
        let b = BestEval {
            step,
            checkpoint: format!("step-{step}"),
            eval_mean_return: 1e9,
            eval_metrics: Default::default(),
            best_by: "mean_return".into(),
        };
        checkpoint::write_best(&run, &b).unwrap();
    };
    // A fresh run in a directory another run left a best.json in: gone before this run has
    // evaluated anything (its first point, at 60 steps, has no evaluation).
    std::fs::create_dir_all(&run).unwrap();
    stale(999);
    let text = SAC.replace("[eval]", "[eval]\nevery_steps = 120");
    let first = trainer(&text, &run).run(Some(1), |_| {}).unwrap();
    assert_eq!(
        read(),
        None,
        "a stale best.json outlived the start of a new run"
    );
    // The rest of the run: evaluations at 120 and 240, the file follows the trainer.
    let mut rest = Trainer::resume(&first).unwrap();
    rest.run(None, |_| {}).unwrap();
    let best = rest.best().cloned().expect("two evaluations");
    assert_eq!(read().as_ref(), Some(&best));
    // Resumed from an earlier checkpoint than the last, the run's best is that checkpoint's,
    // whatever the file said before.
    stale(999);
    let earlier = Trainer::resume(&run.join("step-0000000120")).unwrap();
    let want = earlier
        .best()
        .cloned()
        .expect("the first evaluation is a best");
    assert_eq!(want.step, 120);
    let mut earlier = earlier;
    earlier.run(Some(1), |_| {}).unwrap();
    assert_eq!(read(), Some(want));
}

#[test]
fn best_by_a_task_metric_picks_the_evaluation_with_the_most_of_it() {
    use actuate_rl::checkpoint::{BEST_FILE, BestEval};
    let tmp = tempfile::tempdir().unwrap();
    let text = r#"
algorithm = "ppo"
total_steps = 1024
seed = 5
[env]
task = "singulation"
num_envs = 1
[state]
kind = "zero_pad"
slots = 12
[ppo]
n_steps = 128
batch_size = 64
n_epochs = 1
learning_rate = 3e-3
[eval]
episodes = 1
every_steps = 128
best_by = "pass_rate"
"#;
    let cfg = TrainConfig::from_toml(text).unwrap();
    // Seed 000's 9-parcel scenario in 150-step episodes.
    let file = include_str!("../../../configs/singulation-s09-paper-code.toml");
    let short = ["max_episode_steps=150".to_string()];
    let (scenario, toml) =
        actuate_tasks::Scenario::from_toml_with_overrides(TaskKind::Singulation, file, &short)
            .unwrap();
    let mut evals = Vec::new();
    let mut t = Trainer::new(cfg, scenario, toml, tmp.path().join("run")).unwrap();
    t.run(None, |p| {
        if let Some(e) = &p.eval {
            let pass = e.metrics["pass_rate"].mean;
            evals.push((p.step, (pass, e.mean_return.mean), p.new_best));
        }
    })
    .unwrap();
    assert_eq!(evals.len(), 8);
    // This seed tells the rules apart: the evaluation with the most passed has less than the
    // highest return (if a change of numbers loses that, pick a seed that has it).
    let top_return = evals
        .iter()
        .map(|e| e.1.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let top_pass = evals
        .iter()
        .map(|e| e.1.0)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        evals
            .iter()
            .any(|e| e.1.0 == top_pass && e.1.1 < top_return),
        "{evals:?}"
    );
    let mut top = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &(step, score, flagged) in &evals {
        assert_eq!(flagged, score > top, "step {step}: {evals:?}");
        if flagged {
            top = score;
        }
    }
    let text = std::fs::read_to_string(tmp.path().join("run").join(BEST_FILE)).unwrap();
    let record: BestEval = serde_json::from_str(&text).unwrap();
    assert_eq!(record.best_by, "pass_rate");
    assert_eq!(record.score(), top);
    assert_eq!(t.best(), Some(&record));
}

#[test]
fn a_cancelled_run_stops_at_the_next_progress_point_with_a_checkpoint_that_resumes() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let tmp = tempfile::tempdir().unwrap();
    let mut t = trainer(PPO, &tmp.path().join("run"));
    let cancel = AtomicBool::new(false);
    let mut points = Vec::new();
    let dir = t
        .run_until(None, None, &cancel, |p| {
            points.push((p.step, p.checkpoint.is_some(), p.eval.is_some()));
            if points.len() == 2 {
                cancel.store(true, Ordering::Relaxed);
            }
        })
        .unwrap();
    // 2 envs × 64 steps per point; cancelled after the second, stopped after the third,
    // which evaluates and saves like the end of a run.
    assert_eq!(points.last(), Some(&(384, true, true)), "{points:?}");
    assert_eq!(points.len(), 3);
    assert_eq!(checkpoint::load(&dir).unwrap().manifest.step, 384);
    let mut resumed = Trainer::resume(&dir).unwrap();
    resumed.run(None, |_| {}).unwrap();
    assert_eq!(resumed.step(), 512);
}
