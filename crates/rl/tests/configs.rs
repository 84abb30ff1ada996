//! Every training config in configs/ parses, validates, finds its scenario and builds its
//! learner.

use actuate_rl::TrainConfig;
use actuate_rl::train::{load_scenario, new_learner};

#[test]
fn every_training_config_builds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        if path.extension().is_none_or(|e| e != "toml")
            || !text.lines().any(|l| l.starts_with("algorithm = "))
        {
            continue;
        }
        let cfg =
            TrainConfig::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (scenario, _) =
            load_scenario(&cfg, &dir).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let spec = scenario.build(0).unwrap().spec().clone();
        new_learner(&cfg, &scenario, &spec).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        seen.push(path.file_stem().unwrap().to_string_lossy().into_owned());
    }
    // Seed 002's issue: one PPO config per (insertion env × policy structure).
    let mut wanted: Vec<String> = vec!["pendulum-ppo".into(), "pendulum-sac".into()];
    for env in ["box2d", "lshape2d", "box3d", "panda_stick", "panda_lshape"] {
        for structure in ["mlp", "residual", "msvf"] {
            wanted.push(format!("insertion-{env}-{structure}-ppo"));
        }
    }
    for name in &wanted {
        assert!(
            seen.iter().any(|s| s == name),
            "configs/{name}.toml missing; found {seen:?}"
        );
    }
}

#[test]
fn manifests_name_the_code_version() {
    let v = actuate_rl::checkpoint::code_version();
    assert!(
        v.starts_with(&format!("actuate-rl {}", env!("CARGO_PKG_VERSION"))),
        "{v}"
    );
    // Built from a git checkout (as here and in CI) the commit is named.
    if std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../.git")).exists() {
        assert!(!v.contains("unknown commit"), "{v}");
    }
}
