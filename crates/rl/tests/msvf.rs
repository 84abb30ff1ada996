//! Seed 002's stability claims for the MSVF policy, checked in our envs: the goal is a fixed
//! point of the field, and ‖z‖ = ‖F_θ(LOGMAP(x))‖ decreases along every rolled-out
//! trajectory of the deterministic policy, right after the fix-center pre-training.

use actuate_rl::msvf::tangent_of_observation;
use actuate_rl::ppo::{Ppo, PpoConfig};
use actuate_rl::state::{StateConfig, StateEncoder};
use actuate_rl::structure::StructureConfig;
use actuate_tasks::insertion::{InsertionConfig, InsertionEnv, InsertionKind, Region};
use actuate_tasks::{Env, Observation};
use candle_core::{Device, Tensor};

fn msvf_ppo(env: &InsertionEnv) -> Ppo {
    let cfg = PpoConfig {
        pi_hidden: vec![64, 64],
        n_steps: 128,
        learning_rate: 1e-3,
        structure: StructureConfig::Msvf(actuate_rl::msvf::MsvfConfig {
            ode_hidden: vec![64, 64],
            scale_hidden: vec![64, 64],
            ..Default::default()
        }),
        ..PpoConfig::default()
    };
    let encoder = StateEncoder::new(&StateConfig::Flat, env.spec()).unwrap();
    Ppo::new(cfg, env.spec(), encoder, 1, 0).unwrap()
}

fn latent_norm(ppo: &Ppo, obs: &Observation, planar: bool) -> f64 {
    let msvf = ppo.model().actor().msvf().unwrap();
    let x: Vec<f32> = tangent_of_observation(obs.values(), planar)
        .into_iter()
        .map(|v| v as f32)
        .collect();
    let d = x.len();
    let z = msvf
        .flow(&Tensor::from_vec(x, (1, d), &Device::Cpu).unwrap())
        .unwrap();
    let z: Vec<f32> = z.flatten_all().unwrap().to_vec1().unwrap();
    z.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt()
}

/// ‖z‖ of the commanded next state, from the policy's own Δx applied kinematically.
fn commanded(obs: &Observation, a: &[f32], planar: bool) -> Observation {
    let pose = actuate_tasks::insertion::Pose::from_observation(obs.values());
    let (dp, dr) = actuate_tasks::insertion::pose::action_delta(
        a,
        planar,
        &actuate_tasks::insertion::ControlConfig::default(),
    );
    let mut v = Vec::new();
    pose.shifted(&dp, &dr).observation(&mut v);
    Observation::Vector(v)
}

/// The checks below on `ppo`'s current field.
fn check_stability(kind: InsertionKind, ppo: &mut Ppo, when: &str) {
    {
        let planar = kind.is_planar();
        let mut env = InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap();
        let top = env.geometry().top + env.geometry().peg_radius();
        let up = env.geometry().up();
        // At the goal the policy asks for (almost) nothing.
        let mut goal = Vec::new();
        actuate_tasks::insertion::Pose::goal().observation(&mut goal);
        let a = ppo.act(&goal, true).unwrap();
        assert!(
            a.iter().all(|v| v.abs() < 2e-3),
            "{kind:?} {when}: action at the goal {a:?}"
        );
        for seed in 0..5 {
            // The field itself, integrated without physics (x ← x + Δx): ‖z‖ falls at every
            // step and reaches the goal.
            let mut obs = env.reset(seed);
            let mut last = latent_norm(ppo, &obs, planar);
            for t in 0..200 {
                let a = ppo.act(obs.values(), true).unwrap();
                obs = commanded(&obs, &a, planar);
                let now = latent_norm(ppo, &obs, planar);
                assert!(
                    now < last || now < 1e-4,
                    "{kind:?} {when} seed {seed} step {t}: ‖z‖ {last} → {now}"
                );
                last = now;
            }
            assert!(
                last < 1e-3,
                "{kind:?} {when} seed {seed}: ‖z‖ = {last} after 200 steps"
            );
            // In the env, until the peg can touch the hole: the impedance controller lags
            // its target but never drives the peg away.
            let mut obs = env.reset(seed);
            let mut last = latent_norm(ppo, &obs, planar);
            for t in 0..60 {
                let a = ppo.act(obs.values(), true).unwrap();
                let step = env.step(&a).unwrap();
                if step.done() || env.pose().p[up] < top {
                    break;
                }
                let now = latent_norm(ppo, &step.obs, planar);
                assert!(
                    now < last,
                    "{kind:?} {when} seed {seed} env step {t}: ‖z‖ {last} → {now}"
                );
                last = now;
                obs = step.obs;
            }
        }
    }
}

#[test]
fn the_goal_is_a_fixed_point_and_the_latent_norm_decreases_along_rollouts() {
    for kind in [InsertionKind::Box2d, InsertionKind::Box3d] {
        let env = InsertionEnv::new(InsertionConfig::new(kind, Region::T), 0).unwrap();
        let mut ppo = msvf_ppo(&env);
        check_stability(kind, &mut ppo, "after pre-training");
        // A few PPO updates change θ and ψ; the structure keeps the guarantees.
        let envs: Vec<Box<dyn Env>> = (0..1)
            .map(|i| {
                Box::new(InsertionEnv::new(InsertionConfig::new(kind, Region::T), i).unwrap())
                    as Box<dyn Env>
            })
            .collect();
        let mut vec = actuate_tasks::VecEnv::new(envs, 1).unwrap();
        vec.reset(0);
        let mut episodes = actuate_rl::rollout::EpisodeTracker::new(1);
        for u in 0..3 {
            ppo.update(&mut vec, &mut episodes, u as f64 / 3.0).unwrap();
        }
        check_stability(kind, &mut ppo, "after training");
    }
}
