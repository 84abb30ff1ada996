//! The classical detector on rendered frames against the simulator's ground truth, and the
//! observation built from its detections against the env's own.

use actuate_tasks::TaskKind;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::render::Renderer;
use actuate_tasks::{Env, Observation, Step};
use actuate_vision::{ClassicalDetector, Layout, detections_to_parcels};

const SIZE: (u32, u32) = (800, 600);

/// Steps `task`'s default scenario under its baseline for `steps` steps.
fn env_after(task: &str, controller: &str, steps: usize, seed: u64) -> Box<dyn Env> {
    let scenario = TaskKind::from_name(task).unwrap().default_scenario();
    let mut env = scenario.build(seed).unwrap();
    let mut c = make_controller(controller, &scenario, env.spec(), seed).unwrap();
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; env.spec().action.dim()];
    let mut step = Step::empty();
    for _ in 0..steps {
        c.act(&obs, &mut action);
        env.step_into(&action, &mut step).unwrap();
        if step.done() {
            obs = env.reset(seed + 1);
        } else {
            std::mem::swap(&mut obs, &mut step.obs);
        }
    }
    env
}

/// (recall, precision, mean centre error m, mean size error m) over the frames.
fn score(task: &str, controller: &str) -> (f64, f64, f64, f64) {
    let detector = ClassicalDetector::default();
    let (mut found, mut truth, mut kept, mut detected) = (0usize, 0usize, 0usize, 0usize);
    let (mut centre, mut size) = (0.0f64, 0.0f64);
    for (i, steps) in [20usize, 40, 60, 80, 100, 140].into_iter().enumerate() {
        let mut env = env_after(task, controller, steps, i as u64);
        let frame = Renderer::new(SIZE.0, SIZE.1).render(&env.scene());
        let layout = Layout::of(env.as_mut(), SIZE.0, SIZE.1);
        let (x0, y0, x1, y1) = layout.bounds;
        let parcels = detections_to_parcels(&detector.detect(&frame), layout);
        detected += parcels.len();
        let gt: Vec<_> = env
            .parcel_world()
            .unwrap()
            .parcels()
            .iter()
            .filter(|p| p.x_min() > x0 && p.x_max() < x1 && p.y_min() > y0 && p.y_max() < y1)
            .copied()
            .collect();
        truth += gt.len();
        for g in &gt {
            let nearest = parcels.iter().min_by(|a, b| {
                let d = |p: &actuate_tasks::conveyor::Parcel| (p.x_m - g.x_m).hypot(p.y_m - g.y_m);
                d(a).total_cmp(&d(b))
            });
            if let Some(p) = nearest {
                let d = f64::from((p.x_m - g.x_m).hypot(p.y_m - g.y_m));
                if d < 0.02 {
                    found += 1;
                    centre += d;
                    let (ph, gh) = (p.half_extents(), g.half_extents());
                    size += f64::from((ph.0 - gh.0).abs() + (ph.1 - gh.1).abs());
                }
            }
        }
        kept += parcels
            .iter()
            .filter(|p| {
                gt.iter()
                    .any(|g| (p.x_m - g.x_m).hypot(p.y_m - g.y_m) < 0.02)
            })
            .count();
    }
    let n = found.max(1) as f64;
    (
        found as f64 / truth.max(1) as f64,
        kept as f64 / detected.max(1) as f64,
        centre / n,
        size / n,
    )
}

#[test]
fn parcels_on_rendered_sorting_and_singulation_frames_are_found_where_they_are() {
    for (task, controller) in [("sorting", "heuristic"), ("singulation", "greedy")] {
        let (recall, precision, centre, size) = score(task, controller);
        println!(
            "{task}: recall {recall:.3}, precision {precision:.3}, centre error {:.1} mm, size error {:.1} mm",
            centre * 1e3,
            size * 1e3
        );
        assert!(recall >= 0.9, "{task}: recall {recall}");
        assert!(precision >= 0.9, "{task}: precision {precision}");
        assert!(centre < 0.005, "{task}: centre error {centre} m");
        assert!(size < 0.02, "{task}: size error {size} m");
    }
}

#[test]
fn the_observation_from_a_frame_matches_the_envs_own() {
    let detector = ClassicalDetector::default();
    // The first frame with two parcels on the module.
    let occupied = |v: &[f32]| -> Vec<usize> {
        v.chunks(4)
            .enumerate()
            .filter(|(_, c)| c[2] > 0.0)
            .map(|(i, _)| i)
            .collect()
    };
    let own_of = |env: &dyn Env| {
        let mut own = Observation::Vector(Vec::new());
        env.observe_into(&mut own);
        own.values().to_vec()
    };
    let mut env = (20..1000)
        .step_by(20)
        .map(|steps| env_after("sorting", "heuristic", steps, 3))
        .find(|env| occupied(&own_of(env.as_ref())).len() >= 2)
        .expect("parcels reach the module");
    let frame = Renderer::new(SIZE.0, SIZE.1).render(&env.scene());
    let layout = Layout::of(env.as_mut(), SIZE.0, SIZE.1);
    let seen = env
        .parcel_world()
        .unwrap()
        .observe_parcels(&detections_to_parcels(&detector.detect(&frame), layout))
        .unwrap();
    let own = own_of(env.as_ref());
    let (seen, own) = (seen.values(), own.as_slice());
    assert_eq!(seen.len(), own.len());
    assert_eq!(occupied(seen), occupied(own));
    for (s, o) in seen.iter().zip(own) {
        assert!((s - o).abs() < 0.01, "{s} vs {o}");
    }
    let pendulum = TaskKind::Pendulum.default_scenario().build(0).unwrap();
    // A task without parcels has no parcel world to observe detections through.
    assert!(pendulum.parcel_world().is_none());
}
