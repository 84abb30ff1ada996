//! The residual structure is π_BASE plus a learned correction, for PPO and SAC alike; SAC's
//! MSVF mean is the field's step squashed into the action box.

use actuate_rl::ppo::{Ppo, PpoConfig};
use actuate_rl::sac::{Sac, SacConfig};
use actuate_rl::state::{StateConfig, StateEncoder};
use actuate_rl::structure::StructureConfig;
use actuate_tasks::TaskKind;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::insertion::pose::linear_attractor;
use actuate_tasks::insertion::{
    ControlConfig, InsertionConfig, InsertionEnv, InsertionKind, Pose, Region,
};
use actuate_tasks::{Env, Observation, Scenario};
use rand::SeedableRng;

fn env(kind: InsertionKind) -> InsertionEnv {
    InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap()
}

fn scenario(kind: InsertionKind) -> Scenario {
    Scenario::Insertion(InsertionConfig::new(kind, Region::T))
}

fn base(obs: &[f32], planar: bool) -> Vec<f32> {
    let mut a = vec![0.0; if planar { 3 } else { 6 }];
    linear_attractor(
        &Pose::from_observation(obs),
        planar,
        &ControlConfig::default(),
        &mut a,
    );
    a
}

/// Every `every`-th state of episodes of `scenario` from `seed` on, driven by its controller
/// `name` (the next seed's episode after one ends), with that controller's action there.
fn driven(
    scenario: &Scenario,
    name: &str,
    seed: u64,
    steps: usize,
    every: usize,
) -> Vec<(Observation, Vec<f32>)> {
    let mut e = scenario.build(0).unwrap();
    let spec = e.spec().clone();
    let mut c = make_controller(name, scenario, &spec, 0).unwrap();
    let mut a = vec![0.0; spec.action.dim()];
    let (mut obs, mut episode, mut out) = (e.reset(seed), seed, Vec::new());
    for t in 1..=steps {
        c.act(&obs, &mut a);
        if t % every == 0 {
            out.push((obs.clone(), a.clone()));
        }
        let step = e.step(&a).unwrap();
        obs = if step.done() {
            episode += 1;
            e.reset(episode)
        } else {
            step.obs
        };
    }
    out
}

#[test]
fn residual_with_lambda_zero_is_the_linear_attractor_for_ppo_and_sac() {
    for kind in [InsertionKind::Box2d, InsertionKind::Box3d] {
        let mut e = env(kind);
        let spec = e.spec().clone();
        let encoder = || StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let structure = StructureConfig::Residual {
            lambda: 0.0,
            base: None,
        };
        let mut ppo = Ppo::new(
            PpoConfig {
                structure: structure.clone(),
                ..PpoConfig::default()
            },
            (&scenario(kind), &spec),
            encoder(),
            1,
            0,
        )
        .unwrap();
        let mut sac = Sac::new(
            SacConfig {
                structure,
                ..SacConfig::default()
            },
            (&scenario(kind), &spec),
            encoder(),
            0,
        )
        .unwrap();
        for seed in 0..5 {
            let obs = e.reset(seed);
            let want = base(obs.values(), kind.is_planar());
            let a = ppo.act(obs.values(), true).unwrap();
            let b = sac.act(obs.values(), true).unwrap();
            for i in 0..want.len() {
                assert!(
                    (a[i] - want[i]).abs() < 1e-6,
                    "{kind:?} PPO {a:?} vs {want:?}"
                );
                assert!(
                    (b[i] - want[i]).abs() < 1e-6,
                    "{kind:?} SAC {b:?} vs {want:?}"
                );
            }
        }
        // With λ = 1 the correction shows: a stochastic SAC action differs from π_BASE.
        let mut sac = Sac::new(
            SacConfig {
                structure: StructureConfig::Residual {
                    lambda: 1.0,
                    base: None,
                },
                ..SacConfig::default()
            },
            (&scenario(kind), &spec),
            encoder(),
            0,
        )
        .unwrap();
        let obs = e.reset(9);
        assert_ne!(
            sac.act(obs.values(), false).unwrap(),
            base(obs.values(), kind.is_planar())
        );
    }
}

#[test]
fn sac_with_msvf_acts_with_the_fields_step_squashed_into_the_box() {
    use actuate_rl::msvf::{MsvfConfig, chart_to_action, tangent_of_observation};
    use candle_core::{DType, Device, Tensor};
    for kind in [InsertionKind::Box2d, InsertionKind::Box3d] {
        let mut e = env(kind);
        let spec = e.spec().clone();
        let cfg = SacConfig {
            hidden: vec![16],
            structure: StructureConfig::Msvf(MsvfConfig {
                ode_hidden: vec![16],
                scale_hidden: vec![16],
                ..MsvfConfig::default()
            }),
            ..SacConfig::default()
        };
        let encoder = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
        let mut sac = Sac::new(cfg, (&scenario(kind), &spec), encoder, 0).unwrap();
        let (lo, hi) = (&spec.action.low, &spec.action.high);
        for seed in 0..5 {
            let obs = e.reset(seed);
            // The field's step Δx from the MSVF's own pass, mapped from the chart.
            let msvf = sac.actor().msvf().unwrap();
            let x = tangent_of_observation(obs.values(), kind.is_planar());
            let d = x.len();
            let xt = Tensor::from_vec(x.iter().map(|&v| v as f32).collect(), (1, d), &Device::Cpu)
                .unwrap();
            let delta = msvf.forward(&xt).unwrap().delta;
            let chart = chart_to_action(&x, d, DType::F32).unwrap();
            let step: Vec<f32> = chart
                .matmul(&delta.unsqueeze(2).unwrap())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            // Deterministic: c + h·tanh((Δx − c)/h), the step squashed into the box.
            let a = sac.act(obs.values(), true).unwrap();
            for i in 0..d {
                let (c, h) = (0.5 * (lo[i] + hi[i]), 0.5 * (hi[i] - lo[i]));
                let want = c + h * ((step[i] - c) / h).tanh();
                assert!(
                    (a[i] - want).abs() < 1e-5 * h,
                    "{kind:?} seed {seed}: {a:?} vs step {step:?}"
                );
            }
            // Stochastic: noise about it.
            assert_ne!(sac.act(obs.values(), false).unwrap(), a);
        }
    }
    // On a task without a pose it is refused by name.
    let pendulum = TaskKind::Pendulum.default_scenario();
    let spec = pendulum.build(0).unwrap().spec().clone();
    let cfg = SacConfig {
        structure: StructureConfig::Msvf(MsvfConfig::default()),
        ..SacConfig::default()
    };
    let err = Sac::new(
        cfg,
        (&pendulum, &spec),
        StateEncoder::new(&StateConfig::Flat, &spec).unwrap(),
        0,
    )
    .err()
    .expect("refused");
    assert!(err.to_string().contains("sac.structure"), "{err}");
}

#[test]
fn a_zero_policy_head_starts_the_residual_at_the_linear_attractor_with_per_dimension_noise() {
    use actuate_rl::ppo::LogStdInit;
    let mut e = env(InsertionKind::Box2d);
    let spec = e.spec().clone();
    let cfg = PpoConfig {
        structure: StructureConfig::Residual {
            lambda: 1.0,
            base: None,
        },
        policy_head_gain: 0.0,
        log_std_init: LogStdInit::PerDimension(vec![-8.0, -2.3, -5.0]),
        ..PpoConfig::default()
    };
    let new = |cfg: PpoConfig| {
        Ppo::new(
            cfg,
            (&scenario(InsertionKind::Box2d), &spec),
            StateEncoder::new(&StateConfig::Flat, &spec).unwrap(),
            1,
            0,
        )
    };
    let mut ppo = new(cfg.clone()).unwrap();
    let mut y_moved = 0;
    for seed in 0..5 {
        let obs = e.reset(seed);
        let want = base(obs.values(), true);
        // Deterministic: π_BASE exactly (λ = 1, π_θ = 0).
        assert_eq!(ppo.act(obs.values(), true).unwrap(), want);
        // Stochastic: x barely moves (σ = e⁻⁸ ≈ 0.3 mm), y does (σ ≈ 0.1 m).
        let a = ppo.act(obs.values(), false).unwrap();
        assert!((a[0] - want[0]).abs() < 3e-3, "{a:?} vs {want:?}");
        if (a[1] - want[1]).abs() > 1e-3 {
            y_moved += 1;
        }
    }
    assert!(y_moved > 0, "the y noise never showed");
    // A list of the wrong length is refused, naming the key.
    let err = new(PpoConfig {
        log_std_init: LogStdInit::PerDimension(vec![-1.0, -1.0]),
        ..cfg.clone()
    })
    .err()
    .expect("refused");
    assert!(err.to_string().contains("ppo.log_std_init"), "{err}");
    // Both spellings parse from TOML.
    for text in ["log_std_init = -2.3", "log_std_init = [-8.0, -2.3, -5.0]"] {
        let c: PpoConfig = toml::from_str(text).unwrap();
        assert!(c.log_std_init.values(Some(3)).len() == 3, "{text}");
    }
}

#[test]
fn a_residual_over_a_task_controller_starts_at_that_controller_and_bad_bases_are_named() {
    use actuate_rl::structure::BasePolicy;
    let scenario = TaskKind::Sorting.default_scenario();
    let spec = scenario.build(0).unwrap().spec().clone();
    let encoder = || StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
    let residual = |lambda| StructureConfig::Residual {
        lambda,
        base: Some("heuristic".into()),
    };
    // PPO with a zero head and SAC with λ = 0: exactly the heuristic, deterministically.
    let mut ppo = Ppo::new(
        PpoConfig {
            structure: residual(1.0),
            policy_head_gain: 0.0,
            ..PpoConfig::default()
        },
        (&scenario, &spec),
        encoder(),
        1,
        0,
    )
    .unwrap();
    let mut sac = Sac::new(
        SacConfig {
            structure: residual(0.0),
            ..SacConfig::default()
        },
        (&scenario, &spec),
        encoder(),
        0,
    )
    .unwrap();
    let states = driven(&scenario, "heuristic", 3, 400, 40);
    for (t, (obs, want)) in states.iter().enumerate() {
        assert_eq!(
            &ppo.act(obs.values(), true).unwrap(),
            want,
            "PPO, state {t}"
        );
        assert_eq!(
            &sac.act(obs.values(), true).unwrap(),
            want,
            "SAC, state {t}"
        );
    }
    // The heuristic slows parcels in some of these states, so they are not all alike.
    assert!(states.iter().any(|(_, a)| a.chunks(2).any(|c| c[1] < 0.5)));
    // Stochastic PPO actions are noise about it.
    let (obs, want) = &states[0];
    assert_ne!(&ppo.act(obs.values(), false).unwrap(), want);

    // Bad bases are refused by key: another task's controller, and `random`.
    let err = BasePolicy::new(Some("greedy"), &scenario, &spec, "ppo.structure")
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("ppo.structure.base") && err.contains("heuristic") && !err.contains("random"),
        "{err}"
    );
    let random = StructureConfig::Residual {
        lambda: 1.0,
        base: Some("random".into()),
    };
    let err = random.validate("ppo.structure").unwrap_err().to_string();
    assert!(err.contains("ppo.structure.base"), "{err}");
}

#[test]
fn sac_residual_over_a_set_reading_controller_takes_the_observations_ppo_refuses_it() {
    use actuate_rl::learner::Learner;
    let scenario = TaskKind::Singulation.default_scenario();
    let spec = scenario.build(0).unwrap().spec().clone();
    let s3 = StateConfig::S3 { slots: 10 };
    let encoder = || StateEncoder::new(&s3, &spec).unwrap();
    let structure = StructureConfig::Residual {
        lambda: 0.0,
        base: Some("greedy".into()),
    };
    let mut sac = Sac::new(
        SacConfig {
            structure: structure.clone(),
            ..SacConfig::default()
        },
        (&scenario, &spec),
        encoder(),
        0,
    )
    .unwrap();
    let e = scenario.build(0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let states = driven(&scenario, "greedy", 1, 3000, 300);
    assert_eq!(states.len(), 10);
    for (t, (obs, want)) in states.iter().enumerate() {
        let row = sac
            .observer()
            .observe_one(obs, e.as_ref(), &mut rng)
            .unwrap();
        // λ = 0: the greedy controller's speeds, read off the set, not the padded rows.
        let a = sac
            .act_observed(std::slice::from_ref(obs), &row, true)
            .unwrap();
        assert_eq!(&a, want, "state {t}");
        // Without the observations it is refused by key (S3's rows hold re-drawn parcels).
        let err = sac.act(&row, true).unwrap_err().to_string();
        assert!(
            err.contains("sac.structure.base") && err.contains("greedy"),
            "{err}"
        );
    }
    // PPO recomputes its mean from the stored rows: refused by key.
    let err = Ppo::new(
        PpoConfig {
            structure,
            ..PpoConfig::default()
        },
        (&scenario, &spec),
        encoder(),
        1,
        0,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        err.contains("ppo.structure.base") && err.contains("set"),
        "{err}"
    );
}

#[test]
fn sac_can_start_its_residual_at_zero_and_hold_the_actor_through_a_burn_in() {
    use actuate_rl::learner::Learner;
    use actuate_rl::rollout::EpisodeTracker;
    use actuate_tasks::VecEnv;
    let scenario = TaskKind::Sorting.default_scenario();
    let spec = scenario.build(0).unwrap().spec().clone();
    let cfg = SacConfig {
        hidden: vec![16],
        batch_size: 16,
        learning_starts: 10,
        structure: StructureConfig::Residual {
            lambda: 1.0,
            base: Some("heuristic".into()),
        },
        mean_head_zero: true,
        actor_burn_in: 30,
        ..SacConfig::default()
    };
    let encoder = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
    let mut sac = Sac::new(cfg.clone(), (&scenario, &spec), encoder.clone(), 0).unwrap();
    let weights = |sac: &Sac, prefix: &str| -> Vec<f32> {
        let parts = sac.save().unwrap();
        parts
            .model
            .iter()
            .filter(|(n, _)| n.starts_with(prefix))
            .flat_map(|(_, t)| t.flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    };
    // λ = 1 and a zero mean head: the deterministic action is the heuristic's.
    for (obs, want) in driven(&scenario, "heuristic", 5, 200, 50) {
        assert_eq!(sac.act(obs.values(), true).unwrap(), want);
    }
    // Through the burn-in (30 gradient steps after 10 random ones) only the critics move.
    let mut envs = VecEnv::new(vec![scenario.build(0).unwrap()], 1).unwrap();
    envs.reset(0);
    let mut episodes = EpisodeTracker::new(1);
    let (actor0, critic0) = (weights(&sac, "actor."), weights(&sac, "critic."));
    for _ in 0..40 {
        sac.step(&mut envs, &mut episodes).unwrap();
    }
    assert_eq!(
        weights(&sac, "actor."),
        actor0,
        "the actor moved in the burn-in"
    );
    assert_ne!(weights(&sac, "critic."), critic0);
    for _ in 0..5 {
        sac.step(&mut envs, &mut episodes).unwrap();
    }
    assert_ne!(weights(&sac, "actor."), actor0, "the actor never learned");
    // With the msvf structure there is no mean head to zero: refused by key.
    let err = SacConfig {
        structure: StructureConfig::Msvf(Default::default()),
        mean_head_zero: true,
        ..SacConfig::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(err.contains("sac.mean_head_zero"), "{err}");
}
