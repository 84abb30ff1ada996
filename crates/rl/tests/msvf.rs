//! Seed 002's stability claims for the MSVF policy, checked in our envs: the goal is a fixed
//! point of the field, and ‖z‖ = ‖F_θ(LOGMAP(x))‖ decreases along every rolled-out
//! trajectory of the deterministic policy, right after the fix-center pre-training and after
//! a few updates, for the field as PPO's mean and as SAC's.

use actuate_rl::learner::Learner;
use actuate_rl::ppo::{Ppo, PpoConfig};
use actuate_rl::sac::{Sac, SacConfig};
use actuate_rl::stability::check_msvf;
use actuate_rl::state::{StateConfig, StateEncoder};
use actuate_rl::structure::StructureConfig;
use actuate_tasks::insertion::{InsertionConfig, InsertionEnv, InsertionKind, Region};
use actuate_tasks::{Env, Scenario};

/// The MSVF with 2 × 64 networks (the paper's 2 × 256 is slower and no different here).
fn small_msvf() -> StructureConfig {
    StructureConfig::Msvf(actuate_rl::msvf::MsvfConfig {
        ode_hidden: vec![64, 64],
        scale_hidden: vec![64, 64],
        ..Default::default()
    })
}

fn scenario(env: &InsertionEnv) -> Scenario {
    Scenario::Insertion(env.config().clone())
}

fn msvf_ppo(env: &InsertionEnv) -> Ppo {
    let cfg = PpoConfig {
        pi_hidden: vec![64, 64],
        n_steps: 128,
        learning_rate: 1e-3,
        structure: small_msvf(),
        ..PpoConfig::default()
    };
    let encoder = StateEncoder::new(&StateConfig::Flat, env.spec()).unwrap();
    Ppo::new(cfg, (&scenario(env), env.spec()), encoder, 1, 0).unwrap()
}

fn msvf_sac(env: &InsertionEnv) -> Sac {
    let cfg = SacConfig {
        hidden: vec![64, 64],
        batch_size: 32,
        learning_starts: 50,
        structure: small_msvf(),
        ..SacConfig::default()
    };
    let encoder = StateEncoder::new(&StateConfig::Flat, env.spec()).unwrap();
    Sac::new(cfg, (&scenario(env), env.spec()), encoder, 0).unwrap()
}

/// The claims of [`check_msvf`] on `learner`'s current field, over five starts from 𝒯.
fn check_stability(kind: InsertionKind, learner: &mut dyn Learner, when: &str) {
    let cfg = InsertionConfig::new(kind, Region::T);
    let r = check_msvf(learner, &cfg, 5, 0).unwrap();
    let what = format!("{kind:?} {} {when}: {r:?}", learner.algorithm());
    // The goal a fixed point, ‖z‖ falling at every step of the field (integrated without
    // physics) and at every env step before the peg can touch the hole, every start's field
    // at the goal: the impedance controller lags its target but never drives the peg away.
    assert!(r.holds(), "{what}");
    // Not vacuously: the field and the free flight took steps.
    assert!(r.field.steps >= 5 && r.env.free_steps >= 5, "{what}");
}

fn vec_env(kind: InsertionKind) -> actuate_tasks::VecEnv {
    let env = InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap();
    let mut vec = actuate_tasks::VecEnv::new(vec![Box::new(env) as Box<dyn Env>], 1).unwrap();
    vec.reset(0);
    vec
}

#[test]
fn the_goal_is_a_fixed_point_and_the_latent_norm_decreases_along_rollouts() {
    for kind in [InsertionKind::Box2d, InsertionKind::Box3d] {
        let env = InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap();
        let mut ppo = msvf_ppo(&env);
        check_stability(kind, &mut ppo, "after pre-training");
        // A few PPO updates change θ and ψ; the structure keeps the guarantees.
        let mut vec = vec_env(kind);
        let mut episodes = actuate_rl::rollout::EpisodeTracker::new(1);
        for u in 0..3 {
            ppo.update(&mut vec, &mut episodes, u as f64 / 3.0).unwrap();
        }
        check_stability(kind, &mut ppo, "after training");

        // The same field as SAC's mean: pre-trained, then 100 gradient steps.
        let mut sac = msvf_sac(&env);
        check_stability(kind, &mut sac, "after pre-training");
        let before = sac.actor().msvf().unwrap().fix_center_loss().unwrap();
        let mut vec = vec_env(kind);
        let mut episodes = actuate_rl::rollout::EpisodeTracker::new(1);
        let mut trained = 0;
        while trained < 100 {
            trained += sac.step(&mut vec, &mut episodes).unwrap() as u32;
        }
        check_stability(kind, &mut sac, "after training");
        // The actor's gradient reached H_θ: F_θ(0) moved.
        let after = sac.actor().msvf().unwrap().fix_center_loss().unwrap();
        assert_ne!(
            before.to_scalar::<f32>().unwrap(),
            after.to_scalar::<f32>().unwrap()
        );
    }
}

#[test]
fn the_stability_check_refuses_a_policy_without_the_msvf_by_name() {
    let env = InsertionEnv::new(InsertionConfig::new(InsertionKind::Box2d, Region::T), 0).unwrap();
    let encoder = StateEncoder::new(&StateConfig::Flat, env.spec()).unwrap();
    let mut ppo = Ppo::new(
        PpoConfig::default(),
        (&scenario(&env), env.spec()),
        encoder,
        1,
        0,
    )
    .unwrap();
    let cfg = InsertionConfig::new(InsertionKind::Box2d, Region::T);
    let err = check_msvf(&mut ppo, &cfg, 1, 0).unwrap_err();
    assert!(err.to_string().contains("structure.kind"), "{err}");
}

/// `latent_rates = "learned"` (ours): the stability claims hold with rates set apart, at the
/// start and after updates, in the plane and in space; bad rates are refused by key.
#[test]
fn learned_latent_rates_keep_the_stability_claims_and_bad_rates_are_refused_by_key() {
    use actuate_rl::msvf::{LatentRates, MsvfConfig};
    let with_rates = |rates: Option<Vec<f64>>, learned: bool| {
        StructureConfig::Msvf(MsvfConfig {
            ode_hidden: vec![64, 64],
            scale_hidden: vec![64, 64],
            latent_rates: if learned {
                LatentRates::Learned
            } else {
                LatentRates::Unit
            },
            initial_rates: rates,
            ..Default::default()
        })
    };
    let ppo = |env: &InsertionEnv, structure: StructureConfig| {
        let cfg = PpoConfig {
            pi_hidden: vec![64, 64],
            n_steps: 128,
            learning_rate: 1e-3,
            structure,
            ..PpoConfig::default()
        };
        let encoder = StateEncoder::new(&StateConfig::Flat, env.spec()).unwrap();
        Ppo::new(cfg, (&scenario(env), env.spec()), encoder, 1, 0)
    };
    for (kind, rates) in [
        (InsertionKind::Box2d, vec![4.0, 1.0, 4.0]),
        (InsertionKind::Box3d, vec![4.0, 4.0, 1.0, 4.0, 4.0, 4.0]),
    ] {
        let env = InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap();
        let mut learner = ppo(&env, with_rates(Some(rates), true)).unwrap();
        check_stability(kind, &mut learner, "with rates apart");
        let mut vec = vec_env(kind);
        let mut episodes = actuate_rl::rollout::EpisodeTracker::new(1);
        for u in 0..3 {
            learner
                .update(&mut vec, &mut episodes, u as f64 / 3.0)
                .unwrap();
        }
        check_stability(kind, &mut learner, "with rates apart, after training");
    }
    let env = InsertionEnv::new(InsertionConfig::new(InsertionKind::Box2d, Region::T), 0).unwrap();
    for (structure, why) in [
        (with_rates(Some(vec![1.0; 6]), true), "has 6 values"),
        (with_rates(Some(vec![1.0, 0.0, 1.0]), true), "got 0"),
        (with_rates(Some(vec![1.0; 3]), false), "learned"),
    ] {
        let err = ppo(&env, structure).err().expect("refused").to_string();
        assert!(
            err.contains("ppo.structure.initial_rates") && err.contains(why),
            "{err}"
        );
    }
}
