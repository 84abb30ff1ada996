//! Bad input is refused with a typed error naming the field, and leaves the env unchanged.

use actuate_tasks::TaskKind;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::{Scenario, TaskError};

fn assert_unchanged_after_refusal(task: TaskKind) {
    let scenario = task.default_scenario();
    let mut env = scenario.build(3).unwrap();
    let mut twin = scenario.build(3).unwrap();
    let dim = env.spec().action.dim();
    let good = vec![0.2; dim];
    env.step(&good).unwrap();
    twin.step(&good).unwrap();

    let short = vec![0.2; dim - 1];
    assert_eq!(
        env.step(&short).unwrap_err(),
        TaskError::ActionLength {
            expected: dim,
            got: dim - 1
        }
    );
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut a = good.clone();
        a[dim / 2] = bad;
        let err = env.step(&a).unwrap_err();
        assert!(
            matches!(err, TaskError::ActionNotFinite { index, .. } if index == dim / 2),
            "{err}"
        );
        assert_eq!(err.field(), format!("action[{}]", dim / 2));
        assert!(
            err.to_string().contains(&env.spec().action.names[dim / 2]),
            "{err}"
        );
    }
    // The refused steps changed nothing: env and twin step on identically.
    assert_eq!(
        env.parcel_world().unwrap().parcels(),
        twin.parcel_world().unwrap().parcels()
    );
    let (a, b) = (env.step(&good).unwrap(), twin.step(&good).unwrap());
    assert_eq!(a, b);
}

#[test]
fn singulation_refuses_bad_actions_unchanged() {
    assert_unchanged_after_refusal(TaskKind::Singulation);
}

#[test]
fn sorting_refuses_bad_actions_unchanged() {
    assert_unchanged_after_refusal(TaskKind::Sorting);
}

#[test]
fn stepping_a_finished_episode_asks_for_reset() {
    let scenario = TaskKind::Singulation.default_scenario();
    let mut env = scenario.build(0).unwrap();
    // All belts still: the parcels never move and the episode ends in a jam.
    let step = env.step(&vec![0.0; env.spec().action.dim()]).unwrap();
    assert!(step.terminated && step.info.task.conveyor().unwrap().jammed);
    assert_eq!(
        env.step(&vec![0.0; env.spec().action.dim()]).unwrap_err(),
        TaskError::NeedsReset
    );
    env.reset(1);
    assert!(env.step(&vec![1.0; env.spec().action.dim()]).is_ok());
}

#[test]
fn unknown_names_are_refused() {
    let e = TaskKind::from_name("palletising").unwrap_err();
    assert_eq!(e.field(), "task");
    let s = TaskKind::Sorting.default_scenario();
    let spec = s.build(0).unwrap().spec().clone();
    let e = make_controller("greedy", &s, &spec, 0).err().unwrap();
    assert_eq!(e.field(), "controller");
    assert!(e.to_string().contains("heuristic"), "{e}");
}

#[test]
fn scenario_errors_name_the_key() {
    let cases: &[(&str, &str, &str)] = &[
        ("singulation", "task = \"singulation\"\n", "fidelity"),
        (
            "singulation",
            "task = \"singulation\"\nfidelity = \"exact\"\n",
            "fidelity",
        ),
        (
            "singulation",
            "task = \"singulation\"\nfidelity = \"rigid\"\nmax_parcels = 0\n",
            "max_parcels",
        ),
        (
            "singulation",
            "task = \"singulation\"\nfidelity = \"rigid\"\n[array]\nrows = \"six\"\n",
            "array.rows",
        ),
        (
            "singulation",
            "task = \"singulation\"\nfidelity = \"rigid\"\n[array]\nbelt_length_m = -0.5\n",
            "array.belt_length_m",
        ),
        (
            "singulation",
            "task = \"singulation\"\nfidelity = \"rigid\"\n[reward]\npass_intervl_m = 0.7\n",
            "reward.pass_intervl_m",
        ),
        (
            "sorting",
            "task = \"sorting\"\nfidelity = \"kinematic\"\n[module]\ncell_m = 0.0\n",
            "module.cell_m",
        ),
        (
            "sorting",
            "task = \"sorting\"\nfidelity = \"kinematic\"\n[arrivals]\nmode = \"stream\"\n",
            "arrivals.pph",
        ),
        (
            "sorting",
            "task = \"sorting\"\nfidelity = \"kinematic\"\n[arrivals]\nmode = \"stream\"\npph = -5.0\n",
            "arrivals.pph",
        ),
        (
            "sorting",
            "task = \"sorting\"\nfidelity = \"kinematic\"\n[generator.sizes]\nkind = \"preset\"\nname = \"bricks\"\n",
            "generator.sizes.name",
        ),
        (
            "sorting",
            "task = \"singulation\"\nfidelity = \"kinematic\"\n",
            "task",
        ),
        (
            "sorting",
            "task = \"sorting\"\nfidelity = \"kinematic\"\ndt_s = \n",
            "(syntax)",
        ),
    ];
    for (task, text, key) in cases {
        let task = TaskKind::from_name(task).unwrap();
        let err = Scenario::from_toml(task, text).unwrap_err();
        assert_eq!(err.field(), *key, "{text:?} gave {err}");
    }
}
