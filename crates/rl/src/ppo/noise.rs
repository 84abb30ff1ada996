//! PPO's exploration noise: μ → μ + σ·ε, with ε i.i.d. N(0, I) per step (SB3's) or correlated
//! over the rollout's steps (`ppo.noise_correlation` ρ > 0, ours):
//! ε_t = ρ·ε_{t−1} + √(1 − ρ²)·ξ_t, ξ_t ~ N(0, I), so every ε_t is still N(0, I) and each
//! sample still comes from the policy N(μ, σ²) the update's ratios assume, while a
//! perturbation lasts ~1/(1 − ρ) steps.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The rollout's noise state: ε of the last step per env and action dimension (empty before
/// the first rollout step and always at ρ = 0).
#[derive(Debug, Clone, Default)]
pub(super) struct Exploration {
    rho: f32,
    eps: Vec<f32>,
}

impl Exploration {
    pub(super) fn new(rho: f32) -> Self {
        Self {
            rho,
            eps: Vec::new(),
        }
    }

    /// a → a + σ·ε, fresh i.i.d. ε (evaluation samples, and the rollout at ρ = 0); `std` has
    /// one value per action dimension, or one per value of `a`.
    pub(super) fn add_iid(a: &mut [f32], std: &[f32], rng: &mut ChaCha8Rng) {
        for (i, v) in a.iter_mut().enumerate() {
            let e: f32 = StandardNormal.sample(rng);
            *v += std[i % std.len()] * e;
        }
    }

    /// The rollout's a → a + σ·ε with ε advanced one step (at ρ = 0: [`Self::add_iid`]).
    pub(super) fn add(&mut self, a: &mut [f32], std: &[f32], rng: &mut ChaCha8Rng) {
        if self.rho == 0.0 {
            return Self::add_iid(a, std, rng);
        }
        if self.eps.len() != a.len() {
            self.eps = (0..a.len())
                .map(|_| StandardNormal.sample(&mut *rng))
                .collect();
        }
        let keep = (1.0 - self.rho * self.rho).sqrt();
        for (i, (v, e)) in a.iter_mut().zip(&mut self.eps).enumerate() {
            let xi: f32 = StandardNormal.sample(rng);
            *e = self.rho * *e + keep * xi;
            *v += std[i % std.len()] * *e;
        }
    }

    /// Env `env`'s episode ended: its ε_{t−1} is drawn afresh from N(0, I), so its next ε
    /// is independent of this episode's and still N(0, I). Nothing at ρ = 0 (no RNG draw).
    pub(super) fn restart(&mut self, env: usize, act_dim: usize, rng: &mut ChaCha8Rng) {
        if let Some(e) = self.eps.get_mut(env * act_dim..(env + 1) * act_dim) {
            for v in e {
                *v = StandardNormal.sample(&mut *rng);
            }
        }
    }

    /// The state to save (empty before the first step and at ρ = 0).
    pub(super) fn state(&self) -> &[f32] {
        &self.eps
    }

    /// Restores a saved state.
    pub(super) fn set_state(&mut self, eps: Vec<f32>) {
        self.eps = eps;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// ε of `steps` rollout steps of one env, restarting every `restart_every` steps.
    fn rollout_noise(rho: f32, steps: usize, restart_every: Option<usize>) -> Vec<f32> {
        let mut x = Exploration::new(rho);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        (0..steps)
            .map(|t| {
                if restart_every.is_some_and(|k| t % k == 0) {
                    x.restart(0, 1, &mut rng);
                }
                let mut a = [0.0f32];
                x.add(&mut a, &[1.0], &mut rng);
                a[0]
            })
            .collect()
    }

    /// Mean of x_t·x_{t+lag} over pairs (t, t + lag) with `t % period == period − 1` when
    /// `period` is given (the pairs across a restart), over all pairs otherwise.
    fn lagged_product(x: &[f32], lag: usize, period: Option<usize>) -> f64 {
        let pairs: Vec<f64> = (0..x.len() - lag)
            .filter(|t| period.is_none_or(|p| t % p == p - 1))
            .map(|t| x[t] as f64 * x[t + lag] as f64)
            .collect();
        pairs.iter().sum::<f64>() / pairs.len() as f64
    }

    #[test]
    fn correlated_noise_keeps_unit_variance_and_persists_over_steps() {
        let n = 40_000;
        for rho in [0.0f32, 0.5, 0.9] {
            let e = rollout_noise(rho, n, None);
            let var = lagged_product(&e, 0, None);
            let lag1 = lagged_product(&e, 1, None);
            let lag5 = lagged_product(&e, 5, None);
            // Stationary AR(1): Var 1, autocorrelation ρ^k (tolerances ≈ 5 standard errors).
            assert!((var - 1.0).abs() < 0.06, "ρ {rho}: variance {var}");
            assert!((lag1 - rho as f64).abs() < 0.06, "ρ {rho}: lag 1 {lag1}");
            assert!(
                (lag5 - (rho as f64).powi(5)).abs() < 0.08,
                "ρ {rho}: lag 5 {lag5}"
            );
        }
    }

    #[test]
    fn a_new_episode_starts_its_noise_afresh() {
        // Restarting every 4 steps: the pairs across a restart are uncorrelated, those
        // within an episode still ρ, and the variance stays 1.
        let e = rollout_noise(0.9, 80_000, Some(4));
        let across = lagged_product(&e, 1, Some(4));
        let within = lagged_product(&e, 1, None);
        assert!(across.abs() < 0.05, "across a restart {across}");
        // Three of every four pairs are within an episode (0.9), one across (0).
        assert!((within - 0.675).abs() < 0.05, "{within}");
        assert!((lagged_product(&e, 0, None) - 1.0).abs() < 0.05);
    }

    #[test]
    fn without_correlation_nothing_is_kept_and_no_extra_draw_is_made() {
        // ρ = 0 must draw exactly as the i.i.d. sampler does, so earlier runs repeat.
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        let mut x = Exploration::new(0.0);
        let (mut a, mut b) = ([0.0f32; 4], [0.0f32; 4]);
        x.add(&mut a, &[1.0, 2.0], &mut r1);
        x.restart(1, 2, &mut r1);
        x.add(&mut a, &[1.0, 2.0], &mut r1);
        Exploration::add_iid(&mut b, &[1.0, 2.0], &mut r2);
        Exploration::add_iid(&mut b, &[1.0, 2.0], &mut r2);
        assert_eq!(a, b);
        assert!(x.state().is_empty());
    }
}
