//! `[env.controller_starts]`: training episodes that start along a baseline controller's
//! rollout (actuate_tasks::starts) change the training run, and bad settings are refused by
//! key before anything runs.

use std::path::Path;

use actuate_rl::train::load_scenario;
use actuate_rl::{TrainConfig, Trainer};

const RUN: &str = r#"
algorithm = "ppo"
total_steps = 256
seed = 4
[env]
task = "insertion"             # the default scenario: Box2D from 𝒯
num_envs = 1
[ppo]
n_steps = 128
batch_size = 64
n_epochs = 1
pi_hidden = [16]
vf_hidden = [16]
[eval]
episodes = 1
"#;

fn trainer(starts: &str, out: &Path) -> actuate_rl::Result<Trainer> {
    let text = format!("{RUN}\n[env.controller_starts]\n{starts}\n");
    let cfg = TrainConfig::from_toml(&text)?;
    let (scenario, toml) = load_scenario(&cfg, Path::new("."))?;
    Trainer::new(cfg, scenario, toml, out.to_path_buf())
}

/// With every episode starting part-way along the scripted insertion, the peg starts nearer
/// the goal: the first rollout's episodes are shorter and earn more than from 𝒯.
#[test]
fn starting_along_the_scripted_insertion_changes_what_the_learner_sees() {
    let out = std::env::temp_dir().join(format!("actuate-starts-{}", std::process::id()));
    let mut returns = Vec::new();
    for starts in [
        "controller = \"scripted\"\nfraction = 0.0",
        "controller = \"scripted\"\nfraction = 1.0",
    ] {
        let mut t = trainer(starts, &out).unwrap();
        let mut last = None;
        t.run(Some(2), |p| last = p.mean_return).unwrap();
        returns.push(last.expect("finished episodes in 256 steps"));
    }
    assert!(
        returns[1] > returns[0],
        "returns from 𝒯 vs along the way in: {returns:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_controller_starts_are_refused_by_key() {
    let out = std::env::temp_dir().join(format!("actuate-starts-bad-{}", std::process::id()));
    let field = |starts: &str| match trainer(starts, &out) {
        Ok(_) => panic!("accepted {starts:?}"),
        Err(e) => e.field(),
    };
    assert_eq!(
        field("controller = \"greedy\""),
        "env.controller_starts.controller"
    );
    assert_eq!(
        field("controller = \"scripted\"\nfraction = 1.5"),
        "env.controller_starts.fraction"
    );
    assert_eq!(
        field("controller = \"scripted\"\nmax_steps = 0"),
        "env.controller_starts.max_steps"
    );
    let _ = std::fs::remove_dir_all(&out);
}
