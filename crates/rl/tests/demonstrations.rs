//! Behaviour cloning from a controller (`[demonstrations]`): the scripted insertion's
//! rollouts are collected as the policy would see them, fitting brings the policy's mean to
//! the controller's actions, and bad settings are refused by key.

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
pi_hidden = [32, 32]
vf_hidden = [16]
[ppo.structure]
kind = "STRUCTURE"
[eval]
episodes = 1
"#;

fn trainer(text: &str, out: &Path) -> actuate_rl::Result<Trainer> {
    let cfg = TrainConfig::from_toml(text)?;
    let (scenario, toml) = load_scenario(&cfg, Path::new("."))?;
    Trainer::new(cfg, scenario, toml, out.to_path_buf())
}

fn config(structure: &str, demos: &str) -> String {
    format!(
        "{}\n[demonstrations]\n{demos}\n",
        RUN.replace("STRUCTURE", structure)
    )
}

#[test]
fn cloning_the_scripted_insertion_brings_the_mean_to_its_actions() {
    let out = std::env::temp_dir().join(format!("actuate-demos-{}", std::process::id()));
    // The MSVF with its goal fixed exactly: with the fix-center loss its gradient swamps
    // the fit (crates/rl/src/msvf.rs, module docs).
    for structure in ["mlp", "msvf\"\nfix_center = \"exact"] {
        let text = config(
            structure,
            "controller = \"scripted\"\nepisodes = 4\nepochs = 40\nbatch_size = 64",
        );
        let t = trainer(&text, &out).unwrap();
        let d = t.demonstrations().expect("a report of the cloning");
        assert_eq!((d.controller.as_str(), d.episodes), ("scripted", 4));
        // The scripted insertion succeeds from 𝒯 in every env (issue 4).
        assert_eq!(d.reached_goal, 4, "{structure}");
        assert!(d.samples >= 4 * 3, "{structure}: {} samples", d.samples);
        assert!(
            d.loss_after < 0.5 * d.loss_before,
            "{structure}: L_BC {} → {}",
            d.loss_before,
            d.loss_after
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn without_the_section_nothing_is_cloned() {
    let out = std::env::temp_dir().join(format!("actuate-demos-none-{}", std::process::id()));
    let t = trainer(&RUN.replace("STRUCTURE", "mlp"), &out).unwrap();
    assert!(t.demonstrations().is_none());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_demonstration_settings_are_refused_by_key() {
    let out = std::env::temp_dir().join(format!("actuate-demos-bad-{}", std::process::id()));
    let field = |demos: &str| match trainer(&config("mlp", demos), &out) {
        Ok(_) => panic!("accepted {demos:?}"),
        Err(e) => e.field(),
    };
    assert_eq!(
        field("controller = \"greedy\""),
        "demonstrations.controller"
    );
    assert_eq!(
        field("controller = \"scripted\"\nepisodes = 0"),
        "demonstrations.episodes"
    );
    assert_eq!(
        field("controller = \"scripted\"\nbatch_size = 0"),
        "demonstrations.batch_size"
    );
    assert_eq!(field("episodes = 3"), "demonstrations.controller");
    let _ = std::fs::remove_dir_all(&out);
}
