//! `actuate train` and `actuate eval`: what they print, write and refuse.

mod binary;

use binary::{actuate, actuate_in, json};

#[test]
fn train_then_eval_then_refuse_a_foreign_env() {
    let (dir, cfg) = fresh_config(
        "actuate-cli-train",
        "algorithm = \"ppo\"\ntotal_steps = 256\n[env]\ntask = \"pendulum\"\nnum_envs = 2\n\
         [ppo]\nn_steps = 64\nbatch_size = 32\nn_epochs = 1\n[eval]\nepisodes = 2\n",
    );
    let out = dir.join("run");
    let (code, stdout, stderr) = train_json(&cfg, &out);
    assert_eq!(code, 0, "{stderr}");
    let lines: Vec<serde_json::Value> = stdout.lines().map(json).collect();
    assert_eq!(lines.len(), 3, "two updates and the final line: {stdout}");
    for (i, l) in lines[..2].iter().enumerate() {
        assert_eq!(l["step"], 128 * (i as u64 + 1));
        for key in [
            "episodes",
            "mean_return",
            "steps_per_s",
            "policy_gradient_loss",
            "value_loss",
            "approx_kl",
        ] {
            assert!(l.get(key).is_some(), "{key} missing in {l}");
        }
    }
    assert!(lines[1]["eval_mean_return"].as_f64().unwrap() < 0.0);
    let ckpt = lines[2]["checkpoint"].as_str().unwrap().to_string();
    assert!(std::path::Path::new(&ckpt).join("manifest.json").exists());

    let (code, stdout, stderr) = actuate(&[
        "eval",
        "--checkpoint",
        &ckpt,
        "--episodes",
        "3",
        "--seed",
        "4",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v = json(&stdout);
    assert_eq!(v["episodes"], 3);
    assert_eq!(v["algorithm"], "ppo");
    assert!(
        v["mean_return"]["mean"].as_f64().is_some() && v["mean_return"]["ci95"].as_f64().is_some()
    );
    assert_eq!(v["actions"], "mean");
    // The stochastic policy: samples drawn from the seed, so it repeats for a seed and
    // differs from the mean's evaluation and from another seed's.
    let sampled = |seed: &str| {
        let args = ["eval", "--checkpoint", &ckpt, "--episodes", "3", "--json"];
        let (code, stdout, stderr) = actuate(&[&args[..], &["--seed", seed, "--sampled"]].concat());
        assert_eq!(code, 0, "{stderr}");
        let v = json(&stdout);
        assert_eq!(v["actions"], "sampled");
        v["mean_return"]["mean"].as_f64().unwrap()
    };
    let mean = v["mean_return"]["mean"].as_f64().unwrap();
    assert_eq!(sampled("4"), sampled("4"));
    assert_ne!(sampled("4"), mean);
    assert_ne!(sampled("4"), sampled("5"));

    // A scenario whose action bounds differ from the policy's contract is refused, and
    // leaves no trace file or frames folder behind.
    let foreign = dir.join("strong.toml");
    std::fs::write(&foreign, "task = \"pendulum\"\nmax_torque_nm = 3.0\n").unwrap();
    let (refused_trace, refused_frames) = (dir.join("refused.jsonl"), dir.join("refused"));
    let (code, _, stderr) = actuate(&[
        "eval",
        "--checkpoint",
        &ckpt,
        "--scenario",
        foreign.to_str().unwrap(),
        "--episodes",
        "1",
        "--trace",
        refused_trace.to_str().unwrap(),
        "--frames",
        refused_frames.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("action space"), "{stderr}");
    assert!(!refused_trace.exists() && !refused_frames.exists());

    // Bad configs name the key.
    std::fs::write(&cfg, "algorithm = \"ppo\"\ntotal_steps = 256\n[env]\ntask = \"pendulum\"\n[ppo]\nlearning_rate = -0.1\n").unwrap();
    let (code, _, stderr) = actuate(&["train", "--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("ppo.learning_rate"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_set_overrides_config_and_scenario_values_and_the_manifest_keeps_them() {
    let (dir, cfg) = fresh_config(
        "actuate-cli-set",
        "algorithm = \"ppo\"\ntotal_steps = 128\n[env]\ntask = \"pendulum\"\nnum_envs = 2\n\
         [ppo]\nn_steps = 64\nbatch_size = 32\nn_epochs = 1\n[eval]\nepisodes = 1\n",
    );
    let train = |extra: &[&str]| {
        let out = dir.join("run");
        let _ = std::fs::remove_dir_all(&out);
        let mut args = vec!["train", "--config", cfg.to_str().unwrap()];
        args.extend_from_slice(&["--out", out.to_str().unwrap(), "--json"]);
        args.extend_from_slice(extra);
        actuate(&args)
    };
    let (code, stdout, stderr) = train(&[
        "--steps",
        "640",
        "--set",
        "eval.every_steps=128",
        "--set",
        "ppo.learning_rate=1e-3",
        "--set",
        "ppo.pi_hidden=[8]",
        "--set",
        "scenario.max_torque_nm=3.0",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let ckpt = json(stdout.lines().last().unwrap())["checkpoint"]
        .as_str()
        .unwrap()
        .to_string();
    let manifest =
        json(&std::fs::read_to_string(std::path::Path::new(&ckpt).join("manifest.json")).unwrap());
    assert_eq!(manifest["config"]["ppo"]["learning_rate"], 1e-3);
    assert_eq!(
        manifest["config"]["ppo"]["pi_hidden"],
        serde_json::json!([8])
    );
    let scenario = manifest["scenario_toml"].as_str().unwrap();
    assert!(scenario.contains("max_torque_nm = 3.0"), "{scenario}");
    // The policy's contract is the overridden scenario's: torque bounds ±3.
    assert_eq!(manifest["action"]["high"], serde_json::json!([3.0]));

    // The run keeps its best evaluation's checkpoint (SB3's EvalCallback rule: the highest
    // mean return so far) in best.json, and the final line names it.
    let lines: Vec<serde_json::Value> = stdout.lines().map(json).collect();
    let evals: Vec<(u64, f64, bool)> = lines
        .iter()
        .filter_map(|l| {
            let r = l.get("eval_mean_return")?.as_f64()?;
            Some((l["step"].as_u64()?, r, l.get("new_best").is_some()))
        })
        .collect();
    assert_eq!(evals.len(), 5, "{stdout}");
    let mut best = f64::NEG_INFINITY;
    for &(step, r, flagged) in &evals {
        assert_eq!(flagged, r > best, "step {step}: {stdout}");
        best = best.max(r);
    }
    let &(best_step, best_return, _) = evals.iter().rev().find(|e| e.2).unwrap();
    let record = json(&std::fs::read_to_string(dir.join("run").join("best.json")).unwrap());
    assert_eq!(record["step"], best_step);
    assert_eq!(record["eval_mean_return"].as_f64(), Some(best_return));
    let best_dir = dir.join("run").join(record["checkpoint"].as_str().unwrap());
    assert!(best_dir.join("manifest.json").exists(), "{best_dir:?}");
    assert_eq!(
        lines.last().unwrap()["best"].as_str(),
        best_dir.to_str(),
        "{stdout}"
    );

    // eval --set changes the scenario trained on: a shorter episode is still this policy's
    // env; a weaker motor is not, and is refused with what differs.
    let eval = |set: &str| {
        actuate(&[
            "eval",
            "--checkpoint",
            &ckpt,
            "--episodes",
            "1",
            "--json",
            "--set",
            set,
        ])
    };
    let (code, stdout, stderr) = eval("max_episode_steps=50");
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json(&stdout)["episodes"], 1);
    let (code, _, stderr) = eval("max_torque_nm=2.0");
    assert_eq!(code, 2);
    assert!(stderr.contains("action space"), "{stderr}");
    let (code, _, stderr) = eval("max_torq=2.0");
    assert_eq!(code, 2);
    assert!(stderr.contains("max_torq"), "{stderr}");

    // Bad overrides are refused before anything is written, the key named as given.
    for (bad, key) in [
        ("ppo.learning_rate=-1", "ppo.learning_rate"),
        ("ppo.lr=1e-3", "ppo.lr"),
        ("ppo.learning_rate", "ppo.learning_rate"),
        ("scenario.max_torque=3", "scenario.max_torque"),
        ("scenario.max_torque_nm=strong", "scenario.max_torque_nm"),
    ] {
        let (code, _, stderr) = train(&["--set", bad]);
        assert_eq!(code, 2, "{bad}: {stderr}");
        assert!(stderr.contains(key), "{bad}: {stderr}");
        assert!(
            !dir.join("run").exists(),
            "{bad}: a refused run leaves nothing"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn insertion_trains_with_a_structure_and_evaluates_from_either_region() {
    let (dir, cfg) = fresh_config(
        "actuate-cli-ins",
        "algorithm = \"ppo\"\ntotal_steps = 128\n[env]\ntask = \"insertion\"\nnum_envs = 2\n\
         [ppo]\nn_steps = 64\nbatch_size = 32\nn_epochs = 1\npi_hidden = [16]\n\
         [ppo.structure]\nkind = \"msvf\"\node_hidden = [16]\nscale_hidden = [8]\n\
         euler_steps = 4\npretrain_steps = 10\n[eval]\nepisodes = 2\n",
    );
    let out = dir.join("run");
    let (code, stdout, stderr) = actuate(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--env",
        "lshape2d",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let last = json(stdout.lines().last().unwrap());
    let ckpt = last["checkpoint"].as_str().unwrap().to_string();
    let manifest =
        std::fs::read_to_string(std::path::Path::new(&ckpt).join("manifest.json")).unwrap();
    assert!(
        manifest.contains("lshape2d") && manifest.contains("msvf"),
        "{manifest}"
    );
    for region in ["T", "G"] {
        let (code, stdout, stderr) = actuate(&[
            "eval",
            "--checkpoint",
            &ckpt,
            "--episodes",
            "2",
            "--region",
            region,
            "--json",
            "--per-episode",
        ]);
        assert_eq!(code, 0, "{stderr}");
        let v = json(&stdout);
        for k in ["success_rate", "steps_to_goal", "out_of_bounds"] {
            assert!(
                v["metrics"][k]["mean"].as_f64().is_some(),
                "{k} missing: {v}"
            );
        }
        // Each episode names its start pose (position, rotation matrix).
        let episodes = v["per_episode"].as_array().unwrap();
        assert_eq!(episodes.len(), 2, "{v}");
        for e in episodes {
            assert_eq!(e["start"].as_array().map(Vec::len), Some(12), "{e}");
        }
    }
    // `--frames` draws what the policy does: a frame after the reset and one per step;
    // `--trace` writes a line for each, with the peg's observation, the action and reward.
    let frames = dir.join("frames");
    let trace = dir.join("eval-trace.jsonl");
    let (code, stdout, stderr) = actuate(&[
        "eval",
        "--checkpoint",
        &ckpt,
        "--episodes",
        "1",
        "--frames",
        frames.to_str().unwrap(),
        "--frame-size",
        "64x32",
        "--trace",
        trace.to_str().unwrap(),
        "--json",
        "--per-episode",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report = json(&stdout);
    let episode = &report["per_episode"][0];
    let steps = episode["steps"].as_u64().unwrap();
    let drawn = std::fs::read_dir(&frames).unwrap().count() as u64;
    assert_eq!(drawn, steps + 1, "{stdout}");
    assert!(frames.join(format!("ep0000_step{steps:05}.png")).exists());
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(json)
        .collect();
    assert_eq!(lines.len() as u64, steps + 1);
    assert_eq!(lines[0]["obs"], episode["start"], "step 0 is the start");
    assert_eq!(lines[0]["actions"].as_array().map(Vec::len), Some(0));
    let mut total = 0.0;
    for (t, line) in lines.iter().enumerate() {
        assert_eq!(line["step"].as_u64(), Some(t as u64), "{line}");
        assert_eq!(line["obs"].as_array().map(Vec::len), Some(12), "{line}");
        if t > 0 {
            assert_eq!(line["actions"].as_array().map(Vec::len), Some(3), "{line}");
        }
        total += line["reward"].as_f64().unwrap();
    }
    let ret = episode["return_"].as_f64().unwrap();
    assert!(
        (total - ret).abs() < 1e-3 * (1.0 + ret.abs()),
        "{total} vs {ret}"
    );
    let (code, _, stderr) = actuate(&[
        "eval",
        "--checkpoint",
        &ckpt,
        "--stability",
        "--frames",
        frames.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--frames"), "{stderr}");
    let (code, _, stderr) = actuate(&[
        "eval",
        "--checkpoint",
        &ckpt,
        "--stability",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--trace"), "{stderr}");
    // Seed 002's stability claims hold on the trained field, PPO's and SAC's (loaded from
    // their checkpoints); a policy without the MSVF is refused by name.
    let stability = |ckpt: &str| {
        actuate(&[
            "eval",
            "--checkpoint",
            ckpt,
            "--stability",
            "--episodes",
            "2",
            "--json",
        ])
    };
    let (code, stdout, stderr) = stability(&ckpt);
    assert_eq!(code, 0, "{stderr}");
    let v = json(&stdout);
    assert_eq!(v["holds"], true, "{v}");
    assert_eq!(v["field"]["increases"], 0, "{v}");
    assert!(v["env"]["free_steps"].as_u64().unwrap() > 0, "{v}");
    let train = |body: &str, name: &str| {
        std::fs::write(&cfg, body).unwrap();
        let run = dir.join(name);
        let (code, stdout, stderr) = train_json(&cfg, &run);
        assert_eq!(code, 0, "{stderr}");
        json(stdout.lines().last().unwrap())["checkpoint"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let sac = train(
        "algorithm = \"sac\"\ntotal_steps = 60\n[env]\ntask = \"insertion\"\n\
         [sac]\nlearning_starts = 20\nbatch_size = 16\nhidden = [16]\n\
         [sac.structure]\nkind = \"msvf\"\node_hidden = [16]\nscale_hidden = [8]\n\
         euler_steps = 4\npretrain_steps = 10\n[eval]\nepisodes = 1\n",
        "sac",
    );
    let (code, stdout, stderr) = stability(&sac);
    assert_eq!(code, 0, "{stderr}");
    let v = json(&stdout);
    assert_eq!(
        (v["holds"].clone(), v["algorithm"].clone()),
        (true.into(), "sac".into()),
        "{v}"
    );
    let mlp = train(
        "algorithm = \"ppo\"\ntotal_steps = 64\n[env]\ntask = \"insertion\"\n\
         [ppo]\nn_steps = 64\nbatch_size = 32\nn_epochs = 1\npi_hidden = [16]\n[eval]\nepisodes = 1\n",
        "mlp",
    );
    let (code, _, stderr) = stability(&mlp);
    assert_ne!(code, 0);
    assert!(stderr.contains("structure.kind"), "{stderr}");

    // A structured policy on a task without a pose is refused by name.
    std::fs::write(
        &cfg,
        "algorithm = \"ppo\"\ntotal_steps = 64\n[env]\ntask = \"pendulum\"\n[ppo.structure]\nkind = \"residual\"\n",
    )
    .unwrap();
    let (code, _, stderr) = actuate(&["train", "--config", cfg.to_str().unwrap(), "--steps", "64"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("ppo.structure"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `actuate train --config cfg --out out --json`.
fn train_json(cfg: &std::path::Path, out: &std::path::Path) -> (i32, String, String) {
    let (cfg, out) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    actuate(&["train", "--config", cfg, "--out", out, "--json"])
}

/// The last line of `actuate train --json` names the checkpoint `step` as the run's end.
fn assert_last_checkpoint(train_out: &str, step: &str) {
    let last = json(train_out.lines().last().unwrap());
    assert!(
        last["checkpoint"].as_str().unwrap().ends_with(step),
        "{last}"
    );
}

/// A fresh folder `name-<pid>` holding `config.toml` with `text`: (folder, config path).
fn fresh_config(name: &str, text: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("config.toml");
    std::fs::write(&cfg, text).unwrap();
    (dir, cfg)
}

/// A fresh folder holding a small PPO config on insertion that clones the scripted
/// controller first (2 episodes, 3 epochs), and `total_steps` of training after.
fn cloning_run(name: &str, total_steps: u64) -> (std::path::PathBuf, std::path::PathBuf) {
    fresh_config(
        name,
        &format!(
            "algorithm = \"ppo\"\ntotal_steps = {total_steps}\n[env]\ntask = \"insertion\"\n\
             num_envs = 1\n[ppo]\nn_steps = 64\nbatch_size = 32\nn_epochs = 1\npi_hidden = [16]\n\
             vf_hidden = [8]\n[eval]\nepisodes = 1\n[demonstrations]\ncontroller = \"scripted\"\n\
             episodes = 2\nepochs = 3\nbatch_size = 32\n"
        ),
    )
}

#[test]
fn train_max_minutes_is_checked_before_the_cloning_and_counts_it() {
    let (dir, cfg) = cloning_run("actuate-cli-budget", 64000);
    let out = dir.join("run");
    let train = |minutes: &str| {
        actuate(&[
            "train",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--max-minutes",
            minutes,
            "--json",
        ])
    };
    // A bad budget is refused before any work: no cloning, nothing written.
    let (code, stdout, stderr) = train("0");
    assert_ne!(code, 0);
    assert!(stderr.contains("--max-minutes"), "{stderr}");
    assert!(stdout.is_empty(), "{stdout}");
    assert!(!out.exists());
    // A budget the cloning spends: one progress point, its evaluation and checkpoint.
    let (code, stdout, stderr) = train("0.000001");
    assert_eq!(code, 0, "{stderr}");
    assert_last_checkpoint(&stdout, "step-0000000064");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_with_demonstrations_reports_the_cloning_and_saves_the_clone_at_step_zero() {
    let (dir, cfg) = cloning_run("actuate-cli-demos", 64);
    let out = dir.join("run");
    let (code, train_out, stderr) = train_json(&cfg, &out);
    assert_eq!(code, 0, "{stderr}");
    let first = json(train_out.lines().next().unwrap());
    let d = &first["demonstrations"];
    assert_eq!(d["controller"], "scripted", "{first}");
    assert_eq!(d["episodes"], 2, "{first}");
    assert_eq!(
        d["reached_goal"], 2,
        "the scripted insertion succeeds from 𝒯: {first}"
    );
    assert!(d["samples"].as_u64().unwrap() >= 2, "{first}");
    for k in ["mean_return", "loss_before", "loss_after", "wall_s"] {
        assert!(d[k].as_f64().is_some_and(f64::is_finite), "{k}: {first}");
    }
    let zero = first["checkpoint_saved"].as_str().unwrap();
    assert_eq!(
        std::path::Path::new(zero),
        out.join("step-0000000000"),
        "{first}"
    );
    // The clone is a policy of its own: it evaluates.
    let (code, stdout, stderr) =
        actuate(&["eval", "--checkpoint", zero, "--episodes", "1", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v = json(&stdout);
    assert!(
        v["metrics"]["success_rate"]["mean"].as_f64().is_some(),
        "{v}"
    );
    // The lines after it are the run's own, ending with its checkpoint.
    assert_last_checkpoint(&train_out, "step-0000000064");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_init_from_starts_from_the_saved_clone_without_cloning_again() {
    let (dir, cfg) = cloning_run("actuate-cli-init", 64);
    let out = dir.join("run");
    let cfg_s = cfg.to_str().unwrap();
    let (code, _, stderr) = actuate(&["train", "--config", cfg_s, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let zero = out.join("step-0000000000");
    // From the working directory the clone's path may be relative: the manifest keeps it whole.
    let again = dir.join("again");
    let (code, stdout, stderr) = actuate_in(
        &dir,
        &[
            "train",
            "--config",
            cfg_s,
            "--init-from",
            "run/step-0000000000",
            "--out",
            again.to_str().unwrap(),
            "--json",
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let first = json(stdout.lines().next().unwrap());
    assert!(first.get("demonstrations").is_none(), "no cloning: {first}");
    assert_eq!(first["step"], 64, "a run of its own from step 0: {first}");
    assert_last_checkpoint(&stdout, "step-0000000064");
    let manifest = json(
        &std::fs::read_to_string(again.join("step-0000000064").join("manifest.json")).unwrap(),
    );
    let from = manifest["config"]["init_from"].as_str().unwrap();
    assert_eq!(
        std::fs::canonicalize(from).unwrap(),
        std::fs::canonicalize(&zero).unwrap()
    );
    assert!(manifest["config"]["demonstrations"].is_null(), "{manifest}");
    // The run it starts from is not written over: --out must be another directory.
    let (code, _, stderr) = actuate(&[
        "train",
        "--config",
        cfg_s,
        "--init-from",
        zero.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--out"), "{stderr}");
    assert!(zero.join("manifest.json").exists());
    // In a config file the path is the file's own: relative to its directory.
    let from_file = dir.join("sub").join("from.toml");
    std::fs::create_dir_all(from_file.parent().unwrap()).unwrap();
    let text = std::fs::read_to_string(&cfg).unwrap();
    let text = text[..text.find("[demonstrations]").unwrap()].to_string();
    std::fs::write(
        &from_file,
        format!("init_from = \"../run/step-0000000000\"\n{text}"),
    )
    .unwrap();
    let third = dir.join("third");
    let (code, stdout, stderr) = actuate(&[
        "train",
        "--config",
        from_file.to_str().unwrap(),
        "--out",
        third.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_last_checkpoint(&stdout, "step-0000000064");
    let manifest = json(
        &std::fs::read_to_string(third.join("step-0000000064").join("manifest.json")).unwrap(),
    );
    let from = std::path::Path::new(manifest["config"]["init_from"].as_str().unwrap());
    assert!(from.is_absolute(), "{from:?}");
    assert_eq!(
        std::fs::canonicalize(from).unwrap(),
        std::fs::canonicalize(&zero).unwrap()
    );
    // A checkpoint of other networks, or none, is refused by the key.
    for (bad, set) in [
        (zero.to_str().unwrap(), "ppo.pi_hidden=[8]"),
        ("nowhere", "seed=1"),
    ] {
        let (code, _, stderr) = actuate_in(
            &dir,
            &["train", "--config", cfg_s, "--init-from", bad, "--set", set],
        );
        assert_eq!(code, 2, "{stderr}");
        assert!(stderr.contains("init_from"), "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
