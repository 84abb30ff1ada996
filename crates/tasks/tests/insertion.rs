//! Seed 002's "what must hold" for the insertion tasks in our physics: every task solvable by
//! the scripted controller from 𝒯, the linear attractor failing LShape2D as in the paper, and
//! no tunnelling under random actions.

use actuate_tasks::controllers::make_controller;
use actuate_tasks::insertion::{
    InsertionConfig, InsertionEnv, InsertionKind, InsertionMetrics, InsertionSummary, Region,
};
use actuate_tasks::vec_env::episode_seed;
use actuate_tasks::{Env, Scenario, Step};

const SIMULATED: [InsertionKind; 5] = [
    InsertionKind::Box2d,
    InsertionKind::Lshape2d,
    InsertionKind::Box3d,
    InsertionKind::PandaStick,
    InsertionKind::PandaLshape,
];

fn rollout(
    kind: InsertionKind,
    region: Region,
    controller: &str,
    episodes: u64,
) -> InsertionSummary {
    let cfg = InsertionConfig::new(kind, region);
    let scenario = Scenario::Insertion(cfg.clone());
    let mut env = InsertionEnv::new(cfg, 0).unwrap();
    let mut ctl = make_controller(controller, &scenario, &env.spec().clone(), 0).unwrap();
    let mut metrics = InsertionMetrics::new();
    let mut action = vec![0.0f32; env.spec().action.dim()];
    let mut step = Step::empty();
    for e in 0..episodes {
        let mut obs = env.reset(episode_seed(0, 0, e));
        loop {
            ctl.act(&obs, &mut action);
            env.step_into(&action, &mut step).unwrap();
            metrics.record(&step);
            if step.done() {
                break;
            }
            std::mem::swap(&mut obs, &mut step.obs);
        }
    }
    metrics.summary()
}

#[test]
fn the_scripted_controller_solves_every_simulated_task_from_t() {
    for kind in SIMULATED {
        let s = rollout(kind, Region::T, "scripted", 20);
        assert_eq!(s.success_rate, 1.0, "{kind:?}: {s:?}");
        assert_eq!(s.out_of_bounds, 0, "{kind:?}: {s:?}");
    }
}

#[test]
fn the_sliding_scripted_controllers_solve_every_simulated_task_from_t_but_panda_lshape() {
    // The ways in a smooth field can take (`scripted_slide`, `scripted_funnel`): down the
    // wall of an L's shaft and along its floor, no sharp turn at the bottom.
    for controller in ["scripted_slide", "scripted_funnel"] {
        for kind in SIMULATED {
            let s = rollout(kind, Region::T, controller, 20);
            assert_eq!(s.out_of_bounds, 0, "{controller} {kind:?}: {s:?}");
            if kind == InsertionKind::PandaLshape {
                // Its 5 mm clearance lets the peg tilt ~6° as it slides, and it wedges 3–5 mm
                // above the floor in a tenth to a fifth of the episodes (the controllers' docs).
                assert!(s.success_rate >= 0.75, "{controller} {kind:?}: {s:?}");
            } else {
                assert_eq!(s.success_rate, 1.0, "{controller} {kind:?}: {s:?}");
            }
        }
    }
}

#[test]
fn the_linear_attractor_fails_lshape2d_as_in_the_paper() {
    let s = rollout(InsertionKind::Lshape2d, Region::T, "linear_attractor", 20);
    assert_eq!(s.success_rate, 0.0, "{s:?}");
    // It does solve Box2D some of the time (seed 002 Figure 3 plots a non-zero rate).
    let b = rollout(InsertionKind::Box2d, Region::T, "linear_attractor", 20);
    assert!(b.success_rate > 0.0, "{b:?}");
}

/// The policy the learners would need on Box2D is linear: π_BASE's full correction across and
/// in rotation, but only `vertical_gain` of the way down per step (a residual of
/// (0, (1 − gain)·y, 0) on π_BASE). The success rate from 𝒯 over `episodes`.
fn slow_descent(kind: InsertionKind, vertical_gain: f64, episodes: u64) -> f64 {
    use actuate_tasks::insertion::Pose;
    use actuate_tasks::insertion::pose::toward;
    let cfg = InsertionConfig::new(kind, Region::T);
    let control = cfg.control.clone();
    let mut env = InsertionEnv::new(cfg, 0).unwrap();
    let mut step = Step::empty();
    let mut metrics = InsertionMetrics::new();
    for e in 0..episodes {
        let mut obs = env.reset(episode_seed(0, 0, e));
        loop {
            let pose = Pose::from_observation(obs.values());
            let mut target = Pose::goal();
            target.p.y = pose.p.y * (1.0 - vertical_gain);
            let mut action = [0.0f32; 3];
            toward(&pose, &target, true, &control, &mut action);
            env.step_into(&action, &mut step).unwrap();
            metrics.record(&step);
            if step.done() {
                break;
            }
            std::mem::swap(&mut obs, &mut step.obs);
        }
    }
    metrics.summary().success_rate
}

#[test]
fn a_linear_policy_that_descends_slowly_solves_box2d_but_not_lshape2d() {
    // π_BASE itself (gain 1) jams on the rim; a third of the way down per step aligns first.
    // bench/notes/insertion.md quotes the printed sweep (`-- --nocapture`).
    for gain in [1.0, 0.5, 0.3, 0.2, 0.1] {
        println!(
            "Box2D, vertical gain {gain}: success {:.2}",
            slow_descent(InsertionKind::Box2d, gain, 100)
        );
    }
    assert!(slow_descent(InsertionKind::Box2d, 1.0, 100) < 0.1);
    assert_eq!(slow_descent(InsertionKind::Box2d, 0.3, 100), 1.0);
    // The L needs the sideways move at the bottom, which no such field makes.
    assert_eq!(slow_descent(InsertionKind::Lshape2d, 0.3, 50), 0.0);
}

/// Where a push from LShape2D's shaft ends: the peg placed upright in the shaft's column
/// (2 cm left of the goal, `height` above it) and pushed by `gain` of π_BASE's step for 100
/// steps toward the point `aim_below` × the lateral distance left below the goal (0: at the
/// goal itself); its final height above the goal, metres, or `None` if it reached the goal.
fn push_from_the_shaft(friction: f64, height: f64, gain: f32, aim_below: f64) -> Option<f64> {
    use actuate_tasks::insertion::pose::toward;
    use actuate_tasks::insertion::{Geometry, Pose};
    let mut cfg = InsertionConfig::new(InsertionKind::Lshape2d, Region::T);
    cfg.physics.friction = friction;
    let g = Geometry::new(InsertionKind::Lshape2d, cfg.clearance());
    let mut env = InsertionEnv::new(cfg.clone(), 0).unwrap();
    let mut p = g.entry;
    p.y = height;
    env.place(&Pose {
        p,
        r: nalgebra::Rotation3::identity(),
    })
    .unwrap();
    let mut a = [0f32; 3];
    for _ in 0..100 {
        let pose = env.pose();
        let mut aim = Pose::goal();
        aim.p.y -= aim_below * pose.p.x.abs();
        toward(&pose, &aim, true, &cfg.control, &mut a);
        a.iter_mut().for_each(|v| *v *= gain);
        let step = env.step(&a).unwrap();
        if step.terminated {
            assert!(step.info.task.goal_reached(), "ended out of bounds");
            return None;
        }
    }
    Some(env.pose().p.y)
}

/// Why a stable field must bend on LShape2D: from inside the shaft, a push straight at the
/// goal (2 cm to the right, h below) presses the foot on the shaft's right wall, and Coulomb
/// friction holds the peg once h < μ·2 cm = 8 mm, before the foot is low enough to slide
/// under the overhang (1 mm). Any MSVF is such a field near the goal (ẋ̂ = −s·x̂/‖J·x̂‖ where F
/// is linear), so its F must bend inside the last ~8 mm above the floor, 2 cm from the goal.
#[test]
fn a_push_straight_at_the_goal_locks_on_friction_in_the_lshape_shaft() {
    for height in [0.02, 0.05] {
        // Nearly quasi-static (a tenth of π_BASE's step): the stall is the friction cone's.
        let stall = push_from_the_shaft(0.4, height, 0.1, 0.0).expect("got in with μ = 0.4");
        assert!(
            (0.006..0.010).contains(&stall),
            "from {height}: stalls at {stall}"
        );
        // π_BASE's full step stalls too, a little lower (the impact carries it).
        let stall = push_from_the_shaft(0.4, height, 1.0, 0.0).expect("got in at gain 1");
        assert!(
            (0.002..0.010).contains(&stall),
            "from {height}: stalls at {stall}"
        );
    }
    // Without friction the same slow push gets in, from 2 cm and from 5 cm (which caught a
    // corner on the seam of a left wall cut in two boxes until each wall was one box).
    for height in [0.02, 0.05] {
        assert_eq!(push_from_the_shaft(0.0, height, 0.1, 0.0), None, "{height}");
    }
}

/// What the bend can do instead: a push aimed below the goal by the lateral distance left
/// (45° down toward the foot at the floor, steeper above it) stays inside the friction cone
/// of the wall (less than atan(1/μ) ≈ 68° from the vertical) while it slides down, and
/// outside that of the floor (more than atan(μ) ≈ 22°) once there; with π_BASE's step the
/// peg slides down the wall and along the floor under the overhang, no sideways turn at the
/// millimetre scale needed. Direction is not all: a tenth of that step lets the foot's
/// friction on the wall tilt the peg across the 1 mm clearance, and it wedges on the floor
/// with the foot's tip under the overhang's edge (`scripted_slide` pushes with 5 cm steps).
#[test]
fn a_firm_push_aimed_below_the_goal_slides_down_the_wall_and_into_the_foot() {
    for height in [0.02, 0.05] {
        assert_eq!(
            push_from_the_shaft(0.4, height, 1.0, 1.0),
            None,
            "from {height}"
        );
        let wedged = push_from_the_shaft(0.4, height, 0.1, 1.0).expect("a gentle push wedges");
        assert!(
            wedged < 1e-3,
            "from {height}: stalls at {wedged}, above the floor"
        );
    }
}

/// Random actions for `episodes` episodes (pushed downward when `down`); the deepest
/// peg–hole penetration seen, metres.
fn deepest_penetration(kind: InsertionKind, episodes: u64, down: bool) -> f64 {
    deepest_penetration_with(InsertionConfig::new(kind, Region::T), episodes, down).0
}

/// [`deepest_penetration`] with `cfg`; also the physics steps after which
/// `physics.depenetration` moved the peg, and the env steps.
fn deepest_penetration_with(cfg: InsertionConfig, episodes: u64, down: bool) -> (f64, u64, u64) {
    let kind = cfg.env;
    let scenario = Scenario::Insertion(cfg.clone());
    let mut env = InsertionEnv::new(cfg, 0).unwrap();
    env.track_penetration(true);
    let mut ctl = make_controller("random", &scenario, &env.spec().clone(), 1).unwrap();
    let mut action = vec![0.0f32; env.spec().action.dim()];
    let mut step = Step::empty();
    let mut deepest = 0.0f64;
    let (mut steps, mut fixes) = (0u64, 0u64);
    for e in 0..episodes {
        let mut obs = env.reset(episode_seed(1, 0, e));
        loop {
            steps += 1;
            ctl.act(&obs, &mut action);
            // Uniform random actions from 𝒯 often fly off without touching the hole; the
            // harsher variant pushes them downward so the peg hits the block, its edges and
            // the opening hard and often.
            if down {
                let up = if kind.is_planar() { 1 } else { 2 };
                action[up] = -action[up].abs();
            }
            env.step_into(&action, &mut step).unwrap();
            if step.done() {
                break;
            }
            std::mem::swap(&mut obs, &mut step.obs);
        }
        deepest = deepest.max(env.max_penetration_m());
        fixes += env.depenetrations();
    }
    (deepest, fixes, steps)
}

#[test]
fn downward_random_actions_never_push_the_peg_into_the_walls_2d() {
    for kind in [InsertionKind::Box2d, InsertionKind::Lshape2d] {
        let d = deepest_penetration(kind, 100, true);
        assert!(d <= 5e-4, "{kind:?}: penetration {:.3} mm", d * 1e3);
    }
}

/// The 3D envs within seed 002's issue's 0.5 mm over 30 episodes each (the full 1,000 below;
/// rapier's contacts alone, without `physics.depenetration`, reach 1.2–2.6 mm there:
/// bench/notes/insertion.md, "No tunnelling").
#[test]
fn random_actions_never_push_a_3d_peg_more_than_half_a_millimetre_into_the_walls() {
    for kind in [
        InsertionKind::Box3d,
        InsertionKind::PandaStick,
        InsertionKind::PandaLshape,
    ] {
        for down in [false, true] {
            let d = deepest_penetration(kind, 30, down);
            assert!(
                d <= 5e-4,
                "{kind:?} (down: {down}): penetration {:.3} mm",
                d * 1e3
            );
        }
    }
}

/// What the hole's collision shape does to the 3D tail: 30 pushed-down episodes with each
/// `physics.hole_collision` (bench/notes/insertion.md quotes the printed lines; `-- --ignored
/// --nocapture`).
#[test]
#[ignore]
fn convex_blocks_sink_less_than_the_mesh() {
    use actuate_tasks::insertion::HoleCollision;
    for kind in [InsertionKind::Box3d, InsertionKind::PandaStick] {
        let mut depth = [0.0; 2];
        for (i, shape) in [HoleCollision::Mesh, HoleCollision::Hulls]
            .into_iter()
            .enumerate()
        {
            let mut cfg = InsertionConfig::new(kind, Region::T);
            cfg.physics.hole_collision = shape;
            // The engine's contacts alone, as when this was measured.
            cfg.physics.depenetration = false;
            depth[i] = deepest_penetration_with(cfg, 30, true).0;
            println!("{kind:?} {shape:?}: {:.3} mm", depth[i] * 1e3);
        }
        assert!(depth[1] < depth[0], "{kind:?}: {depth:?}");
    }
}

/// From 𝒢 the scripted controller fails the Panda tasks only where the arm meets its joint
/// limits (seed 002 §5.4: the paper's Panda failures "got all stuck in the joint limits").
#[test]
fn the_scripted_panda_fails_from_g_only_at_its_joint_limits() {
    use actuate_tasks::insertion::panda::Q_LIMITS;
    for kind in [InsertionKind::PandaStick, InsertionKind::PandaLshape] {
        let cfg = InsertionConfig::new(kind, Region::G);
        let scenario = Scenario::Insertion(cfg.clone());
        let mut env = InsertionEnv::new(cfg, 0).unwrap();
        let mut ctl = make_controller("scripted", &scenario, &env.spec().clone(), 0).unwrap();
        let mut action = vec![0.0f32; 6];
        let mut step = Step::empty();
        let mut failures = 0;
        for e in 0..100 {
            let mut obs = env.reset(episode_seed(0, 0, e));
            let mut at_limit = false;
            loop {
                ctl.act(&obs, &mut action);
                env.step_into(&action, &mut step).unwrap();
                let q = env.arm_joints().unwrap();
                at_limit |= q
                    .iter()
                    .zip(&Q_LIMITS)
                    .any(|(v, (lo, hi))| (v - lo).abs() < 0.02 || (v - hi).abs() < 0.02);
                if step.done() {
                    break;
                }
                std::mem::swap(&mut obs, &mut step.obs);
            }
            if !step.info.task.goal_reached() {
                failures += 1;
                assert!(at_limit, "{kind:?} episode {e} failed away from the limits");
            }
        }
        assert!(failures <= 2, "{kind:?}: {failures} failures from 𝒢");
    }
}

/// The full check of seed 002's issue: 1,000 uniform random-action episodes per env, and
/// 1,000 pushed downward (`cargo test --release -p actuate-tasks --test insertion --
/// --ignored --nocapture`; one test per group of envs; bench/notes/insertion.md, "No tunnelling", quotes
/// the printed lines).
fn thousand_random_episodes(kinds: &[InsertionKind]) {
    let mut failed = Vec::new();
    for &kind in kinds {
        for down in [false, true] {
            let cfg = InsertionConfig::new(kind, Region::T);
            let (d, fixes, steps) = deepest_penetration_with(cfg, 1000, down);
            let how = if down { "pushed down" } else { "uniform" };
            println!(
                "{kind:?} ({how}): deepest penetration {:.4} mm over 1000 episodes \
                 ({steps} env steps; physics.depenetration acted after {fixes} physics steps)",
                d * 1e3
            );
            if d > 5e-4 {
                failed.push(format!("{kind:?} {how}: {:.3} mm", d * 1e3));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
#[ignore]
fn a_thousand_random_episodes_never_tunnel_2d() {
    thousand_random_episodes(&[InsertionKind::Box2d, InsertionKind::Lshape2d]);
}

#[test]
#[ignore]
fn a_thousand_random_episodes_never_tunnel_box3d() {
    thousand_random_episodes(&[InsertionKind::Box3d]);
}

#[test]
#[ignore]
fn a_thousand_random_episodes_never_tunnel_panda() {
    thousand_random_episodes(&[InsertionKind::PandaStick, InsertionKind::PandaLshape]);
}
