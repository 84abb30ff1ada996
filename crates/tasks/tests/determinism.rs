//! One seed gives one trajectory, bit for bit; a VecEnv of N equals N envs stepped alone; an
//! env's own parcels encode to its own observation.

use actuate_tasks::TaskKind;
use actuate_tasks::controllers::make_controller;
use actuate_tasks::singulation::SingulationFidelity;
use actuate_tasks::sorting::SortingFidelity;
use actuate_tasks::vec_env::episode_seed;
use actuate_tasks::{Env, Scenario, Step, VecEnv};

fn scenarios() -> Vec<Scenario> {
    let mut out = Vec::new();
    for f in [SingulationFidelity::PaperCode, SingulationFidelity::Rigid] {
        let Scenario::Singulation(mut c) = TaskKind::Singulation.default_scenario() else {
            unreachable!()
        };
        c.fidelity = f;
        c.max_episode_steps = 60;
        out.push(Scenario::Singulation(c));
    }
    for f in [SortingFidelity::Kinematic, SortingFidelity::Dynamic] {
        let Scenario::Sorting(mut c) = TaskKind::Sorting.default_scenario() else {
            unreachable!()
        };
        c.fidelity = f;
        c.max_episode_steps = 150;
        out.push(Scenario::Sorting(c));
    }
    out
}

/// The full state after each step: every parcel's pose and velocity, the reward and flags.
fn trace(scenario: &Scenario, seed: u64, steps: usize) -> Vec<String> {
    let mut env = scenario.build(seed).unwrap();
    let spec = env.spec().clone();
    let mut ctl = make_controller("random", scenario, &spec, seed).unwrap();
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; spec.action.dim()];
    let mut out = Vec::new();
    for _ in 0..steps {
        ctl.act(&obs, &mut action);
        let step = env.step(&action).unwrap();
        out.push(format!(
            "{:?} {} {} {}",
            env.parcel_world().unwrap().parcels(),
            step.reward.to_bits(),
            step.terminated,
            step.truncated
        ));
        if step.done() {
            obs = env.reset(seed + 1);
        } else {
            obs = step.obs;
        }
    }
    out
}

#[test]
fn same_seed_same_trace_every_task_and_fidelity() {
    for s in scenarios() {
        let a = trace(&s, 11, 80);
        let b = trace(&s, 11, 80);
        assert_eq!(a, b, "{} is not deterministic", s.task());
        let c = trace(&s, 12, 80);
        assert_ne!(a, c, "{}: different seeds should differ", s.task());
    }
}

#[test]
fn vec_env_of_n_equals_n_envs_alone_on_any_thread_count() {
    for s in scenarios() {
        let n = 3;
        let steps = 70;
        let spec = s.build(0).unwrap().spec().clone();
        let dim = spec.action.dim();
        // Fixed action sequence shared by both runs.
        let mut ctl = make_controller("random", &s, &spec, 5).unwrap();
        let dummy = s.build(0).unwrap().reset(0);
        let actions: Vec<Vec<f32>> = (0..steps)
            .map(|_| {
                let mut a = vec![0.0; dim * n];
                for chunk in a.chunks_mut(dim) {
                    ctl.act(&dummy, chunk);
                }
                a
            })
            .collect();

        // Alone, with the VecEnv's seeding and auto-reset rule.
        let mut alone: Vec<Vec<(f32, bool)>> = vec![Vec::new(); n];
        for (i, record) in alone.iter_mut().enumerate() {
            let mut env = s.build(0).unwrap();
            env.reset(episode_seed(9, i, 0));
            let mut episode = 0;
            let mut step = Step::empty();
            for a in &actions {
                env.step_into(&a[i * dim..(i + 1) * dim], &mut step)
                    .unwrap();
                record.push((step.reward, step.done()));
                if step.done() {
                    episode += 1;
                    env.reset(episode_seed(9, i, episode));
                }
            }
        }
        for threads in [1, 2, 3, 5] {
            let envs: Vec<Box<dyn Env>> = (0..n).map(|_| s.build(0).unwrap()).collect();
            let mut v = VecEnv::new(envs, threads).unwrap();
            v.reset(9);
            let mut got: Vec<Vec<(f32, bool)>> = vec![Vec::new(); n];
            for a in &actions {
                v.step(a).unwrap();
                for (i, st) in v.steps().enumerate() {
                    got[i].push((st.reward, st.done()));
                }
            }
            assert_eq!(got, alone, "{} with {threads} threads", s.task());
        }
    }
}

/// What the vision service relies on: the env's own parcels, encoded by `observe_parcels`,
/// give the observation the env returned, at every step of a random rollout.
#[test]
fn observe_parcels_of_the_envs_own_parcels_is_its_observation() {
    for s in scenarios() {
        let mut env = s.build(3).unwrap();
        let spec = env.spec().clone();
        let mut ctl = make_controller("random", &s, &spec, 3).unwrap();
        let mut obs = env.reset(3);
        let mut action = vec![0.0; spec.action.dim()];
        let mut step = Step::empty();
        let mut parcels_seen = 0;
        for _ in 0..60 {
            let world = env.parcel_world().unwrap();
            assert_eq!(
                world.observe_parcels(world.parcels()).unwrap(),
                obs,
                "{s:?}"
            );
            parcels_seen += world.parcels().len();
            ctl.act(&obs, &mut action);
            env.step_into(&action, &mut step).unwrap();
            if step.done() {
                obs = env.reset(4);
            } else {
                std::mem::swap(&mut obs, &mut step.obs);
            }
        }
        assert!(parcels_seen > 0, "{s:?}: no parcels to encode");
    }
}
