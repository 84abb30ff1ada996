//! Every training config in configs/ and every frozen benchmark variant in
//! bench/insertion-variants/ parses, validates, finds its scenario and builds its learner.

use actuate_rl::TrainConfig;
use actuate_rl::train::{load_scenario, new_learner};

/// Builds every training config (a TOML file with an `algorithm`) in `dir`, relative to the
/// workspace root; their names.
fn build_every_config_in(dir: &str) -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(dir);
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        // Its `extends` chain resolved: a training config is one with an algorithm.
        let text = TrainConfig::read_file(&path).unwrap_or_default();
        if !text.lines().any(|l| l.starts_with("algorithm = ")) {
            continue;
        }
        let cfg =
            TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (scenario, _) =
            load_scenario(&cfg, &dir).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let spec = scenario.build(0).unwrap().spec().clone();
        new_learner(&cfg, &scenario, &spec).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        seen.push(path.file_stem().unwrap().to_string_lossy().into_owned());
    }
    seen
}

#[test]
fn every_training_config_builds() {
    let seen = build_every_config_in("configs");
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
fn every_frozen_insertion_variant_builds() {
    let seen = build_every_config_in("bench/insertion-variants");
    assert!(seen.len() >= 40, "{seen:?}");
    // Each row's file carries its own name, the key bench/notes/insertion.md and ONLY= use.
    for name in &seen {
        let path = format!(
            "{}/../../bench/insertion-variants/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let cfg = TrainConfig::from_file(std::path::Path::new(&path)).unwrap();
        assert_eq!(cfg.name.as_deref(), Some(name.as_str()));
        // A short delta over one of the frozen bases (bench/insertion-variants/bases/).
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.lines().any(|l| l.starts_with("extends = \"bases/")),
            "{name} extends no base"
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
