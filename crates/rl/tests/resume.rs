//! Checkpoints continue runs exactly: 2N progress points equal N, save, resume, N — for PPO
//! and SAC, envs and RNG included; a seeded run repeats bit for bit; a loaded policy acts as
//! the one that was saved.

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
