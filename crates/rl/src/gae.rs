//! Generalised advantage estimation (Schulman et al. 2016), as a pure function.

/// A rollout's per-step arrays, step-major (`index = t·N + env`).
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    /// r_t.
    pub rewards: &'a [f32],
    /// V(s_t).
    pub values: &'a [f32],
    /// V of the state step t reached (before any auto-reset).
    pub next_values: &'a [f32],
    /// Step t ended its episode in a terminal state.
    pub terminated: &'a [bool],
    /// Step t ended its episode (terminated or truncated).
    pub dones: &'a [bool],
}

/// Advantages and returns of a rollout of `T` steps × `N` envs, stored step-major
/// (`index = t·N + env`).
///
/// δ_t = r_t + γ·(1 − term_t)·V(s_{t+1}) − V(s_t),  A_t = δ_t + γ·λ·(1 − done_t)·A_{t+1},
/// returns R_t = A_t + V(s_t).
///
/// - `values[t·N + i]`: V(s_t) of env i;
/// - `next_values[t·N + i]`: V of the state *reached* by step t — the observation before any
///   auto-reset, so a **truncated** episode bootstraps from its final state (γ·V(s_T)) while a
///   **terminated** one does not (`terminated` zeroes it);
/// - `dones[t·N + i]`: the episode ended at step t (terminated or truncated): the advantage
///   recursion does not run across it.
///
/// Returns `(advantages, returns)`.
pub fn compute_gae(
    tr: &Transitions<'_>,
    num_envs: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let Transitions {
        rewards,
        values,
        next_values,
        terminated,
        dones,
    } = *tr;
    let len = rewards.len();
    assert!(
        num_envs > 0 && len % num_envs == 0,
        "rollout is T × num_envs"
    );
    assert!(
        [
            values.len(),
            next_values.len(),
            terminated.len(),
            dones.len()
        ]
        .iter()
        .all(|&l| l == len),
        "every rollout array has T × num_envs entries"
    );
    let steps = len / num_envs;
    let mut adv = vec![0.0f32; len];
    for env in 0..num_envs {
        let mut next_adv = 0.0f32;
        for t in (0..steps).rev() {
            let k = t * num_envs + env;
            let bootstrap = if terminated[k] { 0.0 } else { next_values[k] };
            let delta = rewards[k] + gamma * bootstrap - values[k];
            let carry = if dones[k] { 0.0 } else { next_adv };
            next_adv = delta + gamma * lambda * carry;
            adv[k] = next_adv;
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_hand_computed_values() {
        // One env, 4 steps, γ = 0.5, λ = 0.5 (γλ = 0.25). The episode terminates at t = 1 and a
        // new one is truncated at t = 3 (bootstrapping from V(s_final) = 4).
        let rewards = [1.0, 2.0, 3.0, 4.0];
        let values = [0.5, 1.0, 1.5, 2.0];
        let next_values = [1.0, 9.0, 2.0, 4.0]; // 9 must be ignored: terminated
        let terminated = [false, true, false, false];
        let dones = [false, true, false, true];
        let tr = Transitions {
            rewards: &rewards,
            values: &values,
            next_values: &next_values,
            terminated: &terminated,
            dones: &dones,
        };
        let (adv, ret) = compute_gae(&tr, 1, 0.5, 0.5);
        // t = 3: δ = 4 + 0.5·4 − 2 = 4, A = 4.
        // t = 2: δ = 3 + 0.5·2 − 1.5 = 2.5, A = 2.5 + 0.25·4 = 3.5.
        // t = 1: δ = 2 + 0 − 1 = 1 (terminated), A = 1 (done: no carry).
        // t = 0: δ = 1 + 0.5·1 − 0.5 = 1, A = 1 + 0.25·1 = 1.25.
        let expect = [1.25, 1.0, 3.5, 4.0];
        for (a, e) in adv.iter().zip(expect) {
            assert!((a - e).abs() < 1e-6, "{adv:?}");
        }
        for ((r, a), v) in ret.iter().zip(adv).zip(values) {
            assert!((r - (a + v)).abs() < 1e-6);
        }
    }

    #[test]
    fn envs_are_independent_and_step_major() {
        // Two envs interleaved: env 1 is env 0's rollout shifted; each must match alone.
        let (r0, v0, n0) = ([1.0, 0.0, 2.0], [0.1, 0.2, 0.3], [0.2, 0.3, 0.7]);
        let (t0, d0) = ([false, false, true], [false, false, true]);
        let (r1, v1, n1) = ([0.5, 1.5, -1.0], [0.0, 1.0, 0.5], [1.0, 0.5, 0.25]);
        let (t1, d1) = ([false, false, false], [false, true, false]);
        let gae = |r: &[f32], v: &[f32], nv: &[f32], t: &[bool], d: &[bool], n| {
            let tr = Transitions {
                rewards: r,
                values: v,
                next_values: nv,
                terminated: t,
                dones: d,
            };
            compute_gae(&tr, n, 0.99, 0.95)
        };
        let alone0 = gae(&r0, &v0, &n0, &t0, &d0, 1);
        let alone1 = gae(&r1, &v1, &n1, &t1, &d1, 1);
        let zip = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .flat_map(|(x, y)| [*x, *y])
                .collect::<Vec<_>>()
        };
        let zipb = |a: &[bool], b: &[bool]| {
            a.iter()
                .zip(b)
                .flat_map(|(x, y)| [*x, *y])
                .collect::<Vec<_>>()
        };
        let (adv, _) = gae(
            &zip(&r0, &r1),
            &zip(&v0, &v1),
            &zip(&n0, &n1),
            &zipb(&t0, &t1),
            &zipb(&d0, &d1),
            2,
        );
        assert_eq!(adv, zip(&alone0.0, &alone1.0));
    }
}
