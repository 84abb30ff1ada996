//! Action distributions, written by hand as tensor ops (so gradients flow through them).

use candle_core::{D, Result, Tensor};

/// ½·log(2π).
const HALF_LOG_TWO_PI: f64 = 0.918_938_533_204_672_8;

/// log N(x; μ, σ) summed over the last dimension, σ = exp(log_std) broadcast over the batch:
/// −½·Σ((x − μ)/σ)² − Σ log σ − d·½·log 2π. Shape `[batch]`.
pub fn gaussian_log_prob(x: &Tensor, mean: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    let d = x.dim(D::Minus1)? as f64;
    let z = x.sub(mean)?.broadcast_div(&log_std.exp()?)?;
    let quad = z
        .sqr()?
        .sum(D::Minus1)?
        .affine(-0.5, -d * HALF_LOG_TWO_PI)?;
    quad.broadcast_sub(&log_std.sum(D::Minus1)?)
}

/// Entropy of the diagonal Gaussian: Σ (½ + ½·log 2π + log σ). Shape of `log_std` without its
/// last dimension.
pub fn gaussian_entropy(log_std: &Tensor) -> Result<Tensor> {
    let d = log_std.dim(D::Minus1)? as f64;
    log_std
        .sum(D::Minus1)?
        .affine(1.0, d * (0.5 + HALF_LOG_TWO_PI))
}

/// softplus(x) = log(1 + eˣ), computed as max(x, 0) + log(1 + e^−|x|) so it never overflows.
pub fn softplus(x: &Tensor) -> Result<Tensor> {
    x.relu()?
        .add(&x.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?)
}

/// log-density of a = tanh(u), u ~ N(μ, σ) (SAC, Haarnoja et al. 2018, appendix C):
/// log π(a) = log N(u; μ, σ) − Σ log(1 − tanh²u), with the stable identity
/// log(1 − tanh²u) = 2·(log 2 − u − softplus(−2u)). Shape `[batch]`. Exact for every u: SB3
/// computes log(1 − tanh²u + 10⁻⁶) instead, which caps the correction at ~13.8 per dimension
/// for saturated actions (our choice: the exact density).
pub fn squashed_gaussian_log_prob(u: &Tensor, mean: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    let base = gaussian_log_prob(u, mean, log_std)?;
    let log_det = (u.neg()?.affine(1.0, std::f64::consts::LN_2)?
        - softplus(&u.affine(-2.0, 0.0)?)?)?
    .affine(2.0, 0.0)?
    .sum(D::Minus1)?;
    base - log_det
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn t(v: &[f32], shape: (usize, usize)) -> Tensor {
        Tensor::from_slice(v, shape, &Device::Cpu).unwrap()
    }

    #[test]
    fn gaussian_matches_the_closed_form() {
        let (x, mu, ls) = ([0.3f32, -1.2], [0.1f32, 0.4], [-0.5f32, 0.2]);
        let lp = gaussian_log_prob(&t(&x, (1, 2)), &t(&mu, (1, 2)), &t(&ls, (1, 2)))
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()[0];
        let expect: f64 = (0..2)
            .map(|i| {
                let s = (ls[i] as f64).exp();
                let z = (x[i] - mu[i]) as f64 / s;
                -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
            })
            .sum();
        assert!((lp as f64 - expect).abs() < 1e-5, "{lp} {expect}");
        let h = gaussian_entropy(&t(&ls, (1, 2)))
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()[0];
        let expect_h: f64 = ls
            .iter()
            .map(|&l| 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + l as f64)
            .sum();
        assert!((h as f64 - expect_h).abs() < 1e-5);
    }

    #[test]
    fn squashed_gaussian_matches_the_closed_form() {
        // Includes large |u| where the naive log(1 − tanh²u) loses every digit.
        for (u, mu, ls) in [
            (0.7f32, 0.2f32, -0.3f32),
            (-2.5, -1.0, 0.5),
            (9.0, 8.0, 0.0),
        ] {
            let lp =
                squashed_gaussian_log_prob(&t(&[u], (1, 1)), &t(&[mu], (1, 1)), &t(&[ls], (1, 1)))
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap()[0] as f64;
            let (u, mu, s) = (u as f64, mu as f64, (ls as f64).exp());
            let z = (u - mu) / s;
            let base = -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
            // 1 − tanh²u = sech²u = 4/(eᵘ + e⁻ᵘ)².
            let log_sech2 = (4.0f64).ln() - 2.0 * (u.exp() + (-u).exp()).ln();
            let expect = base - log_sech2;
            assert!((lp - expect).abs() < 1e-4, "u {u}: {lp} vs {expect}");
        }
    }
}
