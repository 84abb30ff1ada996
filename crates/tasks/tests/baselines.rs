//! The baselines prove the tasks solvable and order as expected; the rigid model keeps
//! parcels apart; the S3 sampler draws parcels as the generator places them.

use actuate_tasks::Scenario;
use actuate_tasks::TaskKind;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::conveyor::{EpisodeMetrics, Parcel, parcels_intersect};
use actuate_tasks::singulation::SingulationFidelity;
use rand::SeedableRng;

fn rollout(scenario: &Scenario, controller: &str, episodes: u64, seed: u64) -> EpisodeMetrics {
    let mut env = scenario.build(seed).unwrap();
    let spec = env.spec().clone();
    let mut ctl = make_controller(controller, scenario, &spec, seed).unwrap();
    let mut m = EpisodeMetrics::new(spec.dt_s);
    let mut a = vec![0.0; spec.action.dim()];
    for e in 0..episodes {
        let mut obs = env.reset(seed * 100 + e);
        loop {
            ctl.act(&obs, &mut a);
            let s = env.step(&a).unwrap();
            m.record(&s);
            if s.done() {
                break;
            }
            obs = s.obs;
        }
    }
    m
}

#[test]
fn greedy_singulates_better_than_random() {
    let Scenario::Singulation(mut c) = TaskKind::Singulation.default_scenario() else {
        unreachable!()
    };
    c.max_episode_steps = 400;
    let s = Scenario::Singulation(c);
    let greedy = rollout(&s, "greedy", 1, 1);
    let random = rollout(&s, "random", 1, 1);
    assert!(
        greedy.parcels_out > 50,
        "greedy moved only {} parcels",
        greedy.parcels_out
    );
    assert!(
        greedy.pass_rate() > 0.8,
        "greedy pass rate {}",
        greedy.pass_rate()
    );
    assert!(
        greedy.pass_rate() > random.pass_rate() + 0.3,
        "{} vs {}",
        greedy.pass_rate(),
        random.pass_rate()
    );
    assert_eq!(rollout(&s, "zero", 1, 1).jams, 1);
}

/// The greedy controller's margin (scenario `greedy.margin`) is a real trade: releasing parcels
/// at PI exactly moves more of them and passes fewer than asking for 30 % more.
#[test]
fn greedy_margin_trades_throughput_for_passes() {
    let with = |margin: f32| {
        let Scenario::Singulation(mut c) = TaskKind::Singulation.default_scenario() else {
            unreachable!()
        };
        c.max_episode_steps = 600;
        c.greedy.margin = margin;
        rollout(&Scenario::Singulation(c), "greedy", 1, 1)
    };
    let (tight, wide) = (with(0.0), with(0.3));
    assert!(
        wide.pass_rate() > tight.pass_rate() + 0.2,
        "{} vs {}",
        wide.pass_rate(),
        tight.pass_rate()
    );
    assert!(
        tight.parcels_out > wide.parcels_out,
        "{} vs {}",
        tight.parcels_out,
        wide.parcels_out
    );
}

/// The heuristic's target gap (scenario `heuristic.target_gap_m`) reaches the controller: asking
/// for 3 m between parcels changes what it does.
#[test]
fn heuristic_target_gap_is_the_scenarios() {
    let with = |gap: f32| {
        let Scenario::Sorting(mut c) = TaskKind::Sorting.default_scenario() else {
            unreachable!()
        };
        c.heuristic.target_gap_m = gap;
        rollout(&Scenario::Sorting(c), "heuristic", 1, 1)
            .summary()
            .mean_return
    };
    assert_ne!(with(0.15), with(3.0));
}

#[test]
fn heuristic_sorts_better_than_random() {
    let s = TaskKind::Sorting.default_scenario();
    let heuristic = rollout(&s, "heuristic", 2, 1);
    let random = rollout(&s, "random", 2, 1);
    assert_eq!(
        heuristic.parcels_out, 40,
        "every parcel of both episodes leaves"
    );
    assert!(
        heuristic.pass_rate() > random.pass_rate(),
        "{} vs {}",
        heuristic.pass_rate(),
        random.pass_rate()
    );
    assert!(heuristic.summary().mean_return > random.summary().mean_return);
}

fn shrunk(p: &Parcel, by: f32) -> Parcel {
    Parcel {
        size_x_m: p.size_x_m - 2.0 * by,
        size_y_m: p.size_y_m - 2.0 * by,
        ..*p
    }
}

#[test]
fn rigid_parcels_collide_instead_of_passing_through() {
    let Scenario::Singulation(mut c) = TaskKind::Singulation.default_scenario() else {
        unreachable!()
    };
    c.fidelity = SingulationFidelity::Rigid;
    let s = Scenario::Singulation(c);
    let mut rotated = false;
    for seed in [4, 5, 6, 7] {
        let mut env = s.build(seed).unwrap();
        let spec = env.spec().clone();
        let mut ctl = make_controller("random", &s, &spec, seed).unwrap();
        let mut obs = env.reset(seed);
        let mut a = vec![0.0; spec.action.dim()];
        for _ in 0..300 {
            ctl.act(&obs, &mut a);
            let st = env.step(&a).unwrap();
            let ps = env.parcel_world().unwrap().parcels();
            for (i, p) in ps.iter().enumerate() {
                rotated |= p.angle_rad.abs() > 0.05;
                for q in &ps[i + 1..] {
                    // Contacts may sink in by the solver's slop, never by 2 cm.
                    assert!(
                        !parcels_intersect(&shrunk(p, 0.02), &shrunk(q, 0.02)),
                        "seed {seed}: {p:?} inside {q:?}"
                    );
                }
            }
            if st.done() {
                break;
            }
            obs = st.obs;
        }
    }
    assert!(
        rotated,
        "differential belt speeds should rotate some parcel"
    );
}

#[test]
fn s3_sampler_draws_infeed_parcels() {
    let s = TaskKind::Singulation.default_scenario();
    let env = s.build(0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut items = Vec::new();
    env.parcel_world()
        .unwrap()
        .sample_set_items(&mut rng, 500, &mut items)
        .unwrap();
    assert_eq!(items.len(), 500 * 5);
    let Scenario::Singulation(c) = &s else {
        unreachable!()
    };
    for it in items.chunks(5) {
        // At the infeed's upstream end, at rest, inside the array's height.
        assert_eq!(it[0], 0.0);
        assert_eq!(it[4], 0.0);
        assert!(it[1] > 0.0 && it[1] * c.observation.x_scale_m <= 1.11);
        assert!(it[2] >= 0.0 && it[3] * c.observation.y_scale_m <= 1.25 + 1e-5 && it[3] > it[2]);
    }
    // The common 80×60-unit parcel (0.405 m long after the code's +1 unit) is about half.
    let common = items
        .chunks(5)
        .filter(|it| (it[1] * c.observation.x_scale_m - 0.405).abs() < 1e-4)
        .count();
    assert!((200..300).contains(&common), "{common}");
    let sorting = TaskKind::Sorting.default_scenario().build(0).unwrap();
    assert!(
        sorting
            .parcel_world()
            .unwrap()
            .sample_set_items(&mut rng, 1, &mut items)
            .is_err()
    );
}

#[test]
fn singulation_arrival_rate_caps_the_inflow() {
    let Scenario::Singulation(mut c) = TaskKind::Singulation.default_scenario() else {
        unreachable!()
    };
    c.generator.arrival_pph = Some(1800.0);
    c.max_episode_steps = 1000; // 200 s: 100 parcels at 1,800 pph
    let s = Scenario::Singulation(c.clone());
    let mut env = s.build(2).unwrap();
    let spec = env.spec().clone();
    let mut ctl = make_controller("greedy", &s, &spec, 2).unwrap();
    let mut obs = env.reset(2);
    let mut a = vec![0.0; spec.action.dim()];
    let info = loop {
        ctl.act(&obs, &mut a);
        let st = env.step(&a).unwrap();
        if st.done() {
            break st.info.task.conveyor().cloned().unwrap();
        }
        obs = st.obs;
    };
    let initial = c.initial_parcels() as u32;
    let arrived = info.parcels_in - initial;
    assert!(
        (95..=100).contains(&arrived),
        "{arrived} parcels arrived at 1,800 pph in 200 s"
    );
}

#[test]
fn dynamic_sorting_keeps_parcels_ordered_and_counted() {
    let Scenario::Sorting(mut c) = TaskKind::Sorting.default_scenario() else {
        unreachable!()
    };
    c.fidelity = actuate_tasks::sorting::SortingFidelity::Dynamic;
    c.arrivals = actuate_tasks::sorting::ArrivalConfig::Stream { pph: 12_000.0 };
    c.max_episode_steps = 400;
    let s = Scenario::Sorting(c);
    let mut env = s.build(8).unwrap();
    let spec = env.spec().clone();
    let mut ctl = make_controller("heuristic", &s, &spec, 8).unwrap();
    let mut obs = env.reset(8);
    let mut a = vec![0.0; spec.action.dim()];
    let mut out = 0;
    loop {
        ctl.act(&obs, &mut a);
        let st = env.step(&a).unwrap();
        let info = st.info.task.conveyor().unwrap();
        out += info.crossings.len();
        let ys: Vec<f32> = env
            .parcel_world()
            .unwrap()
            .parcels()
            .iter()
            .map(|p| p.y_m)
            .collect();
        assert!(
            ys.windows(2).all(|w| w[0] >= w[1]),
            "not leading first: {ys:?}"
        );
        assert_eq!(info.parcels_in, info.parcels_removed + info.parcels_present);
        if st.done() {
            break;
        }
        obs = st.obs;
    }
    assert!(out > 10, "only {out} parcels left the module");
}
