//! Unit tests of the PPO learner on Pendulum: the exploration options, the critic's own rate,
//! mirror augmentation and the mapping of actions onto the box.

use super::*;
use crate::state::StateConfig;
use actuate_tasks::TaskKind;

fn pendulum_ppo(cfg: PpoConfig, num_envs: usize) -> (Ppo, Scenario) {
    let scenario = TaskKind::Pendulum.default_scenario();
    let spec = scenario.build(0).unwrap().spec().clone();
    let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
    (
        Ppo::new(cfg, (&scenario, &spec), enc, num_envs, 0).unwrap(),
        scenario,
    )
}

/// Two reset copies of `scenario` in one thread, and their episode tracker.
fn two_envs(scenario: &Scenario) -> (actuate_tasks::VecEnv, EpisodeTracker) {
    let built = (0..2).map(|_| scenario.build(0).unwrap()).collect();
    let mut envs = actuate_tasks::VecEnv::new(built, 1).unwrap();
    envs.reset(0);
    (envs, EpisodeTracker::new(2))
}

fn ppo(normalize_actions: bool) -> Ppo {
    let cfg = PpoConfig {
        normalize_actions,
        ..PpoConfig::default()
    };
    pendulum_ppo(cfg, 1).0
}

fn log_std_rows(ppo: &Ppo, rows: &[[f32; 3]]) -> Vec<f32> {
    let x = Tensor::from_slice(rows.as_flattened(), (rows.len(), 3), &Device::Cpu).unwrap();
    let out = ppo.model().forward(&x).unwrap();
    assert_eq!(out.log_std.dims(), [rows.len(), 1], "one log σ per state");
    out.log_std.flatten_all().unwrap().to_vec1().unwrap()
}

#[test]
fn a_state_dependent_std_starts_at_its_init_and_learns_per_state() {
    let cfg = PpoConfig {
        state_dependent_std: true,
        log_std_init: LogStdInit::All(-1.5),
        n_steps: 64,
        batch_size: 32,
        n_epochs: 4,
        learning_rate: 3e-3,
        ..PpoConfig::default()
    };
    let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
    assert!(ppo.model().state_dependent_std());
    let names: Vec<String> = ppo.varmap.data().lock().unwrap().keys().cloned().collect();
    assert!(
        !names.iter().any(|n| n == "log_std"),
        "no shared vector: {names:?}"
    );
    assert!(names.iter().any(|n| n == "log_std_net.out.bias"));
    // Pendulum observations [cos θ, sin θ, θ̇]: hanging still, upright and spinning.
    let states = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 8.0]];
    for v in log_std_rows(&ppo, &states) {
        assert!(
            (v + 1.5).abs() < 0.05,
            "log σ starts at log_std_init, got {v}"
        );
    }
    let (mut envs, mut episodes) = two_envs(&scenario);
    let before = log_std_rows(&ppo, &states);
    for i in 0..3 {
        let stats = ppo
            .update(&mut envs, &mut episodes, i as f64 / 3.0)
            .unwrap();
        assert!(stats.std.is_finite() && stats.std > 0.0);
        // Both networks get a gradient, reported apart.
        assert!(stats.grad_norm_policy.is_finite() && stats.grad_norm_policy > 0.0);
        assert!(stats.grad_norm_value.is_finite() && stats.grad_norm_value > 0.0);
    }
    let after = log_std_rows(&ppo, &states);
    let moved: Vec<f32> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
    let spread = moved.iter().cloned().fold(f32::MIN, f32::max)
        - moved.iter().cloned().fold(f32::MAX, f32::min);
    assert!(
        spread > 1e-4,
        "the updates move log σ differently per state: {moved:?}"
    );
    // Sampled actions follow the state's σ: tiny σ in one state keeps samples at μ.
    let mean = ppo.act(&states[0], true).unwrap()[0];
    let sample = ppo.act(&states[0], false).unwrap()[0];
    assert!(
        (sample - mean).abs() < 10.0 * after[0].exp(),
        "{sample} vs {mean}"
    );
}

/// Each variable of `ppo` by name, as host values.
fn weights(ppo: &Ppo) -> Vec<(String, Vec<f32>)> {
    let vars = ppo.varmap.data().lock().unwrap();
    let mut out: Vec<(String, Vec<f32>)> = vars
        .iter()
        .map(|(n, v)| (n.clone(), v.flatten_all().unwrap().to_vec1().unwrap()))
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn the_value_network_steps_at_its_own_rate_and_leaves_the_policy_alone() {
    // No gradient clipping, so the two networks' steps do not share a scale: the policy's
    // loss does not depend on the critic within an update (the advantages are fixed), so
    // its steps must be the same whatever the critic's rate.
    let run = |vf_learning_rate: Option<f64>| {
        let cfg = PpoConfig {
            n_steps: 64,
            batch_size: 32,
            n_epochs: 2,
            learning_rate: 1e-4,
            vf_learning_rate,
            max_grad_norm: 1e30,
            ..PpoConfig::default()
        };
        let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
        let before = weights(&ppo);
        let (mut envs, mut episodes) = two_envs(&scenario);
        ppo.update(&mut envs, &mut episodes, 0.0).unwrap();
        let moved = |value: bool| -> f32 {
            let pairs = weights(&ppo).into_iter().zip(&before);
            let it = pairs.filter(|((n, _), _)| n.starts_with("vf.") == value);
            it.flat_map(|((_, a), (_, b))| a.into_iter().zip(b).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f32::max)
        };
        (weights(&ppo), moved(false), moved(true))
    };
    let (same, pi_same, vf_same) = run(None);
    let (fast, pi_fast, vf_fast) = run(Some(3e-3));
    // Adam moves each weight by at most ~α a step: 8 steps here.
    assert!(vf_same <= 8.0 * 1e-4 * 1.01, "{vf_same}");
    assert!(
        vf_fast > 8.0 * 1e-4 * 1.5,
        "the critic steps at 3e-3: {vf_fast}"
    );
    assert!(
        pi_fast > 0.0 && (pi_fast - pi_same).abs() < 1e-9,
        "{pi_fast} {pi_same}"
    );
    for ((name, a), (_, b)) in same.iter().zip(&fast) {
        if !name.starts_with("vf.") {
            assert_eq!(
                a, b,
                "{name}: the policy's steps do not depend on the critic's rate"
            );
        }
    }
    assert!(vf_same > 0.0);
}

#[test]
fn log_std_min_is_a_floor_under_sigma() {
    let states = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 8.0]];
    let with = |init: f32, floor: LogStdInit| PpoConfig {
        state_dependent_std: true,
        log_std_init: LogStdInit::All(init),
        log_std_min: Some(floor),
        ..PpoConfig::default()
    };
    let (below, _) = pendulum_ppo(with(-5.0, LogStdInit::All(-3.0)), 2);
    assert_eq!(log_std_rows(&below, &states), [-3.0; 3]);
    let (above, _) = pendulum_ppo(with(-1.0, LogStdInit::All(-3.0)), 2);
    for v in log_std_rows(&above, &states) {
        assert!(
            (v + 1.0).abs() < 0.05,
            "above the floor log σ is its own: {v}"
        );
    }
    let scenario = TaskKind::Pendulum.default_scenario();
    let spec = scenario.build(0).unwrap().spec().clone();
    let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
    let cfg = with(-1.0, LogStdInit::PerDimension(vec![-3.0, -3.0]));
    let err = Ppo::new(cfg, (&scenario, &spec), enc, 2, 0).err().unwrap();
    assert_eq!(
        err.field(),
        "ppo.log_std_min",
        "Pendulum has one action dimension"
    );
}

#[test]
fn the_adaptive_learning_rate_drives_alpha_to_its_bounds_in_a_run() {
    // In a run: a κ no update can meet drives α to its floor, one every update is far
    // below drives it to its ceiling; off, α stays.
    let run = |kappa: Option<f32>| {
        let cfg = PpoConfig {
            adaptive_lr_kl: kappa,
            adaptive_lr_min: 1e-5,
            adaptive_lr_max: 1e-3,
            n_steps: 64,
            batch_size: 32,
            n_epochs: 4,
            ..PpoConfig::default()
        };
        let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
        let (mut envs, mut episodes) = two_envs(&scenario);
        (0..2)
            .map(|i| {
                ppo.update(&mut envs, &mut episodes, i as f64 / 2.0)
                    .unwrap()
                    .learning_rate
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(None), [3e-4, 3e-4]);
    assert_eq!(
        run(Some(1e-9)),
        [1e-5, 1e-5],
        "16 minibatches of ÷1.5 reach the floor"
    );
    assert_eq!(run(Some(10.0)), [1e-3, 1e-3]);
}

/// |μ(M_s·s) − M_a·μ(s)| averaged over a grid of Pendulum states.
fn asymmetry(ppo: &Ppo) -> f32 {
    let mut rows = Vec::new();
    for i in 0..16 {
        let th = i as f32 * std::f32::consts::PI / 8.0;
        for w in [-4.0f32, -1.0, 0.5, 3.0] {
            rows.extend([th.cos(), th.sin(), w]);
        }
    }
    let mut mirrored = rows.clone();
    Mirror::apply(&[1.0, -1.0, -1.0], &mut mirrored);
    let mean = |r: &[f32]| {
        let x = Tensor::from_slice(r, (r.len() / 3, 3), &Device::Cpu).unwrap();
        ppo.model()
            .forward(&x)
            .unwrap()
            .mean
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    };
    let (a, b) = (mean(&rows), mean(&mirrored));
    a.iter().zip(&b).map(|(x, y)| (x + y).abs()).sum::<f32>() / a.len() as f32
}

#[test]
fn mirror_images_carry_the_old_policy_at_the_reflected_state() {
    let cfg = PpoConfig {
        mirror_augment: true,
        ..PpoConfig::default()
    };
    let (ppo, _) = pendulum_ppo(cfg, 1);
    let m = ppo.mirror.clone().expect("Pendulum declares θ ↦ −θ");
    let mut obs = vec![0.6, 0.8, 2.0, -1.0, 0.0, -5.0];
    let mut act = vec![0.7, -1.5];
    let (mut logp, mut val) = (vec![0.0, 0.0], vec![0.0, 0.0]);
    ppo.add_mirror_images(&m, [&mut obs, &mut act, &mut logp, &mut val])
        .unwrap();
    assert_eq!(obs[6..], [0.6, -0.8, -2.0, -1.0, -0.0, 5.0]);
    assert_eq!(act[2..], [-0.7, 1.5]);
    let x = Tensor::from_slice(&obs[6..], (2, 3), &Device::Cpu).unwrap();
    let out = ppo.model().forward(&x).unwrap();
    let a = Tensor::from_slice(&act[2..], (2, 1), &Device::Cpu).unwrap();
    let want: Vec<f32> = gaussian_log_prob(&a, &out.mean, &out.log_std)
        .unwrap()
        .to_vec1()
        .unwrap();
    assert_eq!(logp[2..], want[..]);
    assert_eq!(val[2..], out.value.to_vec1::<f32>().unwrap()[..]);
}

#[test]
fn mirror_augmentation_makes_the_policy_symmetric() {
    let run = |mirror_augment: bool| {
        let cfg = PpoConfig {
            mirror_augment,
            n_steps: 256,
            n_epochs: 4,
            learning_rate: 3e-3,
            ..PpoConfig::default()
        };
        let (mut ppo, scenario) = pendulum_ppo(cfg, 2);
        let (mut envs, mut episodes) = two_envs(&scenario);
        let before = asymmetry(&ppo);
        for i in 0..4 {
            ppo.update(&mut envs, &mut episodes, i as f64 / 4.0)
                .unwrap();
        }
        (before, asymmetry(&ppo))
    };
    let (plain, mirrored) = (run(false), run(true));
    println!("asymmetry before → after: plain {plain:?}, mirrored {mirrored:?}");
    assert_eq!(plain.0, mirrored.0, "the same initial policy");
    assert!(
        mirrored.1 < 0.5 * plain.1,
        "plain {plain:?}, mirrored {mirrored:?}"
    );
}

#[test]
fn mirror_augmentation_needs_a_mirrored_task() {
    let scenario = Scenario::Insertion(actuate_tasks::insertion::InsertionConfig::new(
        actuate_tasks::insertion::InsertionKind::Lshape2d,
        actuate_tasks::insertion::Region::T,
    ));
    let spec = scenario.build(0).unwrap().spec().clone();
    let enc = StateEncoder::new(&StateConfig::Flat, &spec).unwrap();
    let cfg = PpoConfig {
        mirror_augment: true,
        ..PpoConfig::default()
    };
    let err = Ppo::new(cfg.clone(), (&scenario, &spec), enc.clone(), 1, 0)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("ppo.mirror_augment") && err.contains("lshape2d"),
        "{err}"
    );
    let cfg = PpoConfig {
        normalize_obs: true,
        ..cfg
    };
    let err = cfg.validate(1).unwrap_err().to_string();
    assert!(
        err.contains("ppo.mirror_augment") && err.contains("normalize_obs"),
        "{err}"
    );
}

#[test]
fn env_actions_are_clipped_or_mapped_onto_the_box() {
    // Pendulum's torque box is [−2, 2].
    let mut a = [-3.0, 0.5, 1.0, 2.5];
    ppo(false).to_env(&mut a);
    assert_eq!(a, [-2.0, 0.5, 1.0, 2.0]);
    let mut a = [-3.0, 0.5, 0.0, 2.5];
    ppo(true).to_env(&mut a);
    assert_eq!(a, [-2.0, 1.0, 0.0, 2.0]);
}

/// Every variable of every network PPO builds has an initialisation rule of its own (the
/// configs' learners are all built by `tests/configs.rs`, which a variable without a rule
/// would fail), and the roles are what their names say.
#[test]
fn every_variable_starts_by_the_rule_of_its_role() {
    let (ppo, _) = pendulum_ppo(
        PpoConfig {
            state_dependent_std: true,
            ..PpoConfig::default()
        },
        1,
    );
    let names: Vec<String> = named_vars(&ppo.varmap)
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    assert!(names.iter().all(|n| VarRole::of(n).is_some()), "{names:?}");
    for (name, role) in [
        ("log_std", VarRole::LogStd),
        ("log_std_net.out.bias", VarRole::LogStd),
        ("log_std_net.out.weight", VarRole::LogStdHead),
        ("log_std_net.l0.weight", VarRole::Hidden),
        ("pi.l1.weight", VarRole::Hidden),
        ("pi.l1.bias", VarRole::Bias),
        ("pi.out.weight", VarRole::PolicyHead),
        ("vf.out.weight", VarRole::ValueHead),
        ("features.phi.l0.weight", VarRole::Hidden),
        ("pi.msvf.ode.out.weight", VarRole::MsvfHead),
        ("pi.msvf.scale.l0.weight", VarRole::Hidden),
    ] {
        assert_eq!(VarRole::of(name), Some(role), "{name}");
    }
    for unknown in [
        "pi.head.weight",
        "vf.lx.weight",
        "critic.l0.weight",
        "pi.l.weight",
    ] {
        assert_eq!(VarRole::of(unknown), None, "{unknown}");
    }
}
