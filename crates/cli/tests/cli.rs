//! The `actuate` binary's output shapes, which other tools read: tasks, rollouts and
//! benchmarks (training and evaluation: `train.rs`).

mod binary;

use binary::{actuate, json};

#[test]
fn tasks_lists_every_task_with_spaces() {
    let (code, out, _) = actuate(&["tasks", "--json"]);
    assert_eq!(code, 0);
    let v = json(&out);
    let tasks: Vec<_> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["task"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(tasks, ["singulation", "sorting", "insertion", "pendulum"]);
    assert_eq!(v[0]["spec"]["action"]["low"].as_array().unwrap().len(), 25);
    assert_eq!(v[0]["spec"]["observation"]["kind"], "set");
    assert_eq!(v[1]["spec"]["observation"]["shape"][0], 100);
    assert_eq!(v[2]["spec"]["observation"]["shape"][0], 12);
    assert!((v[2]["spec"]["action"]["high"][0].as_f64().unwrap() - 0.1).abs() < 1e-6);
    assert_eq!(v[3]["spec"]["action"]["high"][0], 2.0);
    let (code, out, _) = actuate(&["tasks"]);
    assert_eq!(code, 0);
    assert!(out.contains("singulation") && out.contains("controllers"));
}

#[test]
fn rollout_json_trace_and_frames() {
    let dir = std::env::temp_dir().join(format!("actuate-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let trace = dir.join("trace.jsonl");
    let frames = dir.join("frames");
    let (code, out, err) = actuate(&[
        "rollout",
        "--task",
        "sorting",
        "--controller",
        "heuristic",
        "--episodes",
        "1",
        "--seed",
        "2",
        "--json",
        "--trace",
        trace.to_str().unwrap(),
        "--frames",
        frames.to_str().unwrap(),
        "--frame-size",
        "64x96",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    for key in [
        "task",
        "controller",
        "episodes",
        "parcels_out",
        "accuracy",
        "pph",
        "mean_gap_m",
        "jams",
        "mean_return",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["parcels_out"], 20);
    let lines: Vec<_> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(json)
        .collect();
    assert_eq!(lines.len() as u64, v["steps"].as_u64().unwrap());
    let first = &lines[0];
    for key in ["episode", "step", "parcels", "actions", "reward"] {
        assert!(first.get(key).is_some(), "trace line lacks {key}");
    }
    assert_eq!(first["actions"].as_array().unwrap().len(), 50);
    let p = &first["parcels"][0];
    for key in ["id", "x", "y", "w", "l", "angle", "vx", "vy"] {
        assert!(p.get(key).is_some(), "trace parcel lacks {key}");
    }
    let pngs = std::fs::read_dir(&frames).unwrap().count() as u64;
    assert_eq!(
        pngs,
        lines.len() as u64 + 1,
        "one frame per step plus the reset"
    );

    let (code, out, _) = actuate(&[
        "rollout",
        "--task",
        "singulation",
        "--controller",
        "greedy",
        "--episodes",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0);
    assert!(json(&out)["pass_rate"].as_f64().unwrap() > 0.5);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_refused_with_the_field_named() {
    let (code, _, err) = actuate(&[
        "rollout",
        "--task",
        "sorting",
        "--controller",
        "greedy",
        "--episodes",
        "1",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("controller") && err.contains("heuristic"),
        "{err}"
    );
    let (code, _, err) = actuate(&["rollout", "--task", "welding", "--controller", "zero"]);
    assert_eq!(code, 2);
    assert!(err.contains("task"), "{err}");
    let bad = std::env::temp_dir().join(format!("actuate-bad-{}.toml", std::process::id()));
    std::fs::write(
        &bad,
        "task = \"sorting\"\nfidelity = \"kinematic\"\n[module]\nrows = -1\n",
    )
    .unwrap();
    let (code, _, err) = actuate(&[
        "rollout",
        "--task",
        "sorting",
        "--scenario",
        bad.to_str().unwrap(),
        "--controller",
        "zero",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("module.rows"), "{err}");
    std::fs::remove_file(bad).unwrap();
}

#[test]
fn rollout_set_overrides_scenario_keys_by_name() {
    let rollout = |margin: &str| {
        actuate(&[
            "rollout",
            "--task",
            "singulation",
            "--controller",
            "greedy",
            "--episodes",
            "1",
            "--seed",
            "1",
            "--json",
            "--set",
            "max_episode_steps=300",
            "--set",
            margin,
        ])
    };
    let (code, tight, err) = rollout("greedy.margin=0.0");
    assert_eq!(code, 0, "{err}");
    let (code, wide, err) = rollout("greedy.margin=0.5");
    assert_eq!(code, 0, "{err}");
    let (tight, wide) = (json(&tight), json(&wide));
    assert!(
        wide["pass_rate"].as_f64() > tight["pass_rate"].as_f64(),
        "{tight} vs {wide}"
    );
    for (bad, key) in [
        ("greedy.margn=0.1", "greedy.margn"),
        ("greedy.margin=-1", "greedy.margin"),
        ("greedy.margin", "greedy.margin"),
    ] {
        let (code, _, err) = rollout(bad);
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains(key), "{bad}: {err}");
    }
}

#[test]
fn insertion_rollouts_report_success_steps_and_bounds() {
    let run = |env: &str, region: &str, controller: &str| {
        let (code, out, err) = actuate(&[
            "rollout",
            "--task",
            "insertion",
            "--env",
            env,
            "--region",
            region,
            "--controller",
            controller,
            "--episodes",
            "4",
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        json(&out)
    };
    let v = run("lshape2d", "G", "scripted");
    assert_eq!(
        (v["env"].as_str(), v["region"].as_str()),
        (Some("lshape2d"), Some("G"))
    );
    assert_eq!(v["success_rate"], 1.0);
    assert!(v["mean_steps_to_goal"].as_f64().unwrap() > 1.0);
    assert_eq!(v["out_of_bounds"], 0);
    let v = run("lshape2d", "T", "linear_attractor");
    assert_eq!(v["success_rate"], 0.0);
    assert!(v["mean_steps_to_goal"].is_null());
    let v = run("panda_lshape", "T", "scripted");
    assert_eq!(v["env"].as_str(), Some("panda_lshape"));
    assert_eq!(v["success_rate"], 1.0);
    // Flags that do not fit are refused by name.
    let (code, _, err) = actuate(&[
        "rollout",
        "--task",
        "sorting",
        "--env",
        "box2d",
        "--controller",
        "zero",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("env"), "{err}");
    let (code, _, err) = actuate(&[
        "rollout",
        "--task",
        "insertion",
        "--region",
        "Q",
        "--controller",
        "zero",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("region"), "{err}");
}

#[test]
fn bench_physics_runs_both_reference_scenes() {
    for scene in ["box_on_plane", "panda_home"] {
        let (code, out, err) = actuate(&[
            "bench", "physics", "--scene", scene, "--steps", "500", "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let v = json(&out);
        assert!(v["physics_steps_per_s"].as_f64().unwrap() > 0.0);
        // The cube rests on the plane; the arm holds its pose.
        assert!((v["height_m"].as_f64().unwrap() - 0.03).abs() < 1e-3, "{v}");
        // Only the Panda scene has an arm.
        match scene {
            "panda_home" => assert!(v["arm_deviation_rad"].as_f64().unwrap() < 0.02, "{v}"),
            _ => assert!(v["arm_deviation_rad"].is_null(), "{v}"),
        }
    }
    let (code, _, err) = actuate(&["bench", "physics", "--scene", "moon"]);
    assert_ne!(code, 0);
    assert!(err.contains("--scene"), "{err}");
}

#[test]
fn bench_platform_measures_every_part_and_refuses_bad_sizes() {
    let scenarios = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    let (code, out, err) = actuate(&[
        "bench",
        "platform",
        "--calls",
        "100",
        "--clients",
        "4",
        "--seconds",
        "0.5",
        "--step-envs",
        "3",
        "--step-calls",
        "5",
        "--runs",
        "20",
        "--scenarios",
        scenarios,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert_eq!(v["bare_tonic_round_trip"]["n"], 100);
    assert_eq!(v["act_single_client"]["n"], 100);
    assert!(v["act_single_client"]["p99_us"].as_f64().unwrap() > 0.0);
    assert_eq!(v["act_concurrent"]["errors"], 0);
    assert!(v["act_concurrent"]["calls"].as_u64().unwrap() >= 4);
    assert_eq!(v["step_batched"]["latency"]["n"], 5);
    assert!(v["step_batched"]["env_steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["gateway_get_runs"]["runs_in_store"], 20);
    assert_eq!(v["gateway_get_runs"]["errors"], 0);

    for (flag, value) in [("--calls", "5"), ("--step-calls", "0"), ("--clients", "0")] {
        let (code, _, err) = actuate(&["bench", "platform", flag, value]);
        assert_ne!(code, 0);
        assert!(err.contains(flag), "{flag}: {err}");
    }
}

#[test]
fn bench_sim_prints_rates() {
    let (code, out, err) = actuate(&[
        "bench",
        "sim",
        "--task",
        "sorting",
        "--parcels",
        "10",
        "--steps",
        "2000",
        "--envs",
        "2",
        "--threads",
        "2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert!(v["env_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["parcel_steps_per_s"].as_f64().unwrap() > v["env_steps_per_s"].as_f64().unwrap());
    assert_eq!(v["steps"], 2000);
}
