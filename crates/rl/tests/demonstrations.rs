//! Behaviour cloning from a controller (`[demonstrations]`): the scripted insertion's
//! rollouts are collected as the policy would see them, fitting brings the policy's mean to
//! the controller's actions, the cloned policy saved before learning resumes the same run,
//! and bad settings are refused by key.

use std::path::Path;

use actuate_rl::train::load_scenario;
use actuate_rl::{TrainConfig, Trainer, checkpoint};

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

fn tensors(dir: &Path) -> Vec<(String, Vec<f32>)> {
    let mut v: Vec<_> = checkpoint::load(dir)
        .unwrap()
        .model
        .iter()
        .map(|(k, t)| (k.clone(), t.flatten_all().unwrap().to_vec1().unwrap()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[test]
fn the_cloned_policy_saved_at_step_zero_resumes_the_same_run() {
    // `actuate train` saves the cloned policy as step 0 before learning; a run resumed from
    // it (no second cloning) ends where the straight run ends.
    let root = std::env::temp_dir().join(format!("actuate-demos-zero-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let text = config(
        "mlp",
        "controller = \"scripted\"\nepisodes = 2\nepochs = 5\nbatch_size = 64",
    );
    let mut straight = trainer(&text, &root.join("straight")).unwrap();
    let zero = straight.save(0.0).unwrap();
    assert!(zero.ends_with("step-0000000000"), "{}", zero.display());
    let end = straight.run(None, |_| {}).unwrap();
    let zero = trainer(&text, &root.join("split"))
        .unwrap()
        .save(0.0)
        .unwrap();
    // What was saved is the clone, not a fresh network.
    let fresh = TrainConfig::from_toml(&RUN.replace("STRUCTURE", "mlp")).unwrap();
    let (scenario, toml) = load_scenario(&fresh, Path::new(".")).unwrap();
    let unfit = Trainer::new(fresh, scenario, toml, root.join("fresh"))
        .unwrap()
        .save(0.0)
        .unwrap();
    assert_ne!(tensors(&zero), tensors(&unfit));
    let mut resumed = Trainer::resume(&zero).unwrap();
    assert!(
        resumed.demonstrations().is_none(),
        "resuming does not clone again"
    );
    let split = resumed.run(None, |_| {}).unwrap();
    assert_eq!(end.file_name(), split.file_name());
    assert!(tensors(&end) == tensors(&split), "the resumed run differs");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_run_started_from_the_saved_clone_has_its_networks_and_checks_they_fit() {
    let root = std::env::temp_dir().join(format!("actuate-demos-init-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let text = config(
        "mlp",
        "controller = \"scripted\"\nepisodes = 2\nepochs = 5\nbatch_size = 64",
    );
    let zero = trainer(&text, &root.join("clone"))
        .unwrap()
        .save(0.0)
        .unwrap();
    let from = |text: &str, dir: &Path| {
        let mut cfg = TrainConfig::from_toml(text).unwrap();
        cfg.init_from = Some(dir.to_path_buf());
        let (scenario, toml) = load_scenario(&cfg, Path::new(".")).unwrap();
        Trainer::new(cfg, scenario, toml, root.join("from"))
    };
    let plain = RUN.replace("STRUCTURE", "mlp");
    let mut started = from(&plain, &zero).unwrap();
    assert!(started.demonstrations().is_none(), "no cloning");
    assert_eq!(started.step(), 0);
    // Its networks are the clone's (not a fresh initialisation), and it trains on.
    let saved = started.save(0.0).unwrap();
    assert!(tensors(&saved) == tensors(&zero), "the clone's weights");
    let end = started.run(None, |_| {}).unwrap();
    assert!(tensors(&end) != tensors(&zero), "PPO moved them");
    // PPO's σ is the new run's: the mean and the critic are the clone's.
    let quiet = plain.replace("[ppo]\n", "[ppo]\nlog_std_init = -3.0\n");
    let quiet = from(&quiet, &zero).unwrap().save(0.0).unwrap();
    for ((name, a), (_, b)) in tensors(&quiet).iter().zip(&tensors(&zero)) {
        if name == "log_std" {
            assert!(a.iter().all(|&v| v == -3.0), "{a:?}");
        } else {
            assert_eq!(a, b, "{name}");
        }
    }
    // Other networks, another structure or algorithm, or no checkpoint: refused by the key.
    let wider = plain.replace("pi_hidden = [32, 32]", "pi_hidden = [32, 16]");
    let residual = RUN.replace("STRUCTURE", "residual");
    let sac = plain.replace("algorithm = \"ppo\"", "algorithm = \"sac\"");
    let relu = plain.replace("[ppo]\n", "[ppo]\nactivation = \"relu\"\n");
    let nowhere = root.join("nowhere");
    for (text, dir) in [
        (&wider, &zero),
        (&residual, &zero),
        (&sac, &zero),
        (&relu, &zero),
        (&plain, &nowhere),
    ] {
        let e = from(text, dir).err().expect("refused");
        assert_eq!(e.field(), "init_from", "{e}");
    }
    // SAC from a SAC checkpoint: its networks, the new run's α.
    let first = {
        let cfg = TrainConfig::from_toml(&sac).unwrap();
        let (scenario, toml) = load_scenario(&cfg, Path::new(".")).unwrap();
        let t = Trainer::new(cfg, scenario, toml, root.join("sac")).unwrap();
        t.save(0.0).unwrap()
    };
    let fixed = format!("{sac}[sac]\nent_coef_init = 0.5\nauto_ent_coef = false\n");
    let second = from(&fixed, &first).unwrap().save(0.0).unwrap();
    for ((name, a), (_, b)) in tensors(&second).iter().zip(&tensors(&first)) {
        if name == "log_alpha" {
            assert!((a[0] - 0.5f32.ln()).abs() < 1e-6, "{a:?}");
        } else {
            assert_eq!(a, b, "{name}");
        }
    }
    // A config with both starts is refused before any work.
    let both = format!("init_from = {:?}\n{text}", zero.display().to_string());
    let e = TrainConfig::from_toml(&both).unwrap_err();
    assert_eq!(e.field(), "init_from", "{e}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn dagger_rounds_grow_the_set_and_repeat_bit_for_bit() {
    let root = std::env::temp_dir().join(format!("actuate-demos-dagger-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let demos = "controller = \"scripted\"\nepisodes = 2\nepochs = 3\nbatch_size = 64\n\
                 dagger_rounds = 2\ndagger_episodes = 2\ndagger_epochs = 2";
    let text = config("mlp", demos);
    let a = trainer(&text, &root.join("a")).unwrap();
    let d = a.demonstrations().unwrap().clone();
    assert_eq!(d.dagger.len(), 2);
    // The controller's own samples, as a run without DAgger fits them; each round adds
    // the policy's two episodes, at least a step each.
    let plain = config("mlp", &demos[..demos.find("dagger").unwrap()]);
    let p = trainer(&plain, &root.join("plain")).unwrap();
    let p = p.demonstrations().unwrap();
    assert!(p.dagger.is_empty());
    assert_eq!(p.loss_before, d.loss_before);
    assert!(d.dagger[0].samples >= p.samples + 2, "{d:?}");
    assert!(d.dagger[1].samples >= d.dagger[0].samples + 2, "{d:?}");
    assert_eq!(d.samples, d.dagger[1].samples);
    assert_eq!(d.loss_after, d.dagger[1].loss_after);
    let b = trainer(&text, &root.join("b")).unwrap();
    assert_eq!(
        tensors(&a.save(0.0).unwrap()),
        tensors(&b.save(0.0).unwrap())
    );
    let _ = std::fs::remove_dir_all(&root);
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
    assert_eq!(
        field("controller = \"scripted\"\ndagger_episodes = 0"),
        "demonstrations.dagger_episodes"
    );
    assert_eq!(
        field("controller = \"scripted\"\ndagger_epochs = 0"),
        "demonstrations.dagger_epochs"
    );
    assert_eq!(field("episodes = 3"), "demonstrations.controller");
    let _ = std::fs::remove_dir_all(&out);
}
