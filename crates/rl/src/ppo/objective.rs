//! The pure pieces of PPO's update: the clipped surrogate (with the optional dual clip), the
//! adaptive learning-rate rule and the explained variance.

use candle_core::Tensor;

use super::PpoConfig;

/// PPO's per-sample surrogate min(r·A, clip(r, 1 − ε, 1 + ε)·A), with the dual clip c
/// ([`PpoConfig::dual_clip`]) max(that, c·A) where A < 0.
pub(super) fn clipped_surrogate(
    ratio: &Tensor,
    adv: &Tensor,
    clip: f64,
    dual_clip: Option<f32>,
) -> candle_core::Result<Tensor> {
    let surr1 = (ratio * adv)?;
    let surr2 = (ratio.clamp(1.0 - clip, 1.0 + clip)? * adv)?;
    let surr = surr1.minimum(&surr2)?;
    match dual_clip {
        None => Ok(surr),
        Some(c) => {
            let bounded = surr.maximum(&(adv * c as f64)?)?;
            adv.lt(0.0)?.where_cond(&bounded, &surr)
        }
    }
}

/// The adaptive schedule's next α ([`PpoConfig::adaptive_lr_kl`]): ÷1.5 above 2κ, ×1.5
/// below κ/2, within the bounds.
pub(super) fn adapt_lr(lr: f64, kl: f32, kappa: f32, cfg: &PpoConfig) -> f64 {
    if kl > 2.0 * kappa {
        (lr / 1.5).max(cfg.adaptive_lr_min)
    } else if kl < 0.5 * kappa {
        (lr * 1.5).min(cfg.adaptive_lr_max)
    } else {
        lr
    }
}

/// 1 − Var(R − V)/Var(R) (NaN-free: 0 when Var(R) = 0).
pub(super) fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let var_r = var(&mut returns.iter().map(|&r| r as f64));
    if var_r == 0.0 {
        return 0.0;
    }
    let var_d = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    (1.0 - var_d / var_r) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn the_dual_clip_bounds_the_surrogate_of_negative_advantages_only() {
        let t = |v: &[f32]| Tensor::from_slice(v, v.len(), &Device::Cpu).unwrap();
        let ratio = t(&[0.5, 1.0, 1.5, 10.0, 0.5, 1.5, 10.0]);
        let adv = t(&[-1.0, -1.0, -1.0, -1.0, 1.0, 1.0, 1.0]);
        let get = |d: Option<f32>| -> Vec<f32> {
            clipped_surrogate(&ratio, &adv, 0.2, d)
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        // min(r·A, clip(r)·A) by hand: A = −1 → −max(r, clip(r)); A = 1 → min(r, 1.2).
        assert_eq!(get(None), [-0.8, -1.0, -1.5, -10.0, 0.5, 1.2, 1.2]);
        // c = 3 lifts only the A < 0 sample below −3.
        assert_eq!(get(Some(3.0)), [-0.8, -1.0, -1.5, -3.0, 0.5, 1.2, 1.2]);
    }

    #[test]
    fn the_adaptive_rule_divides_multiplies_or_keeps_alpha_within_its_bounds() {
        let cfg = PpoConfig {
            adaptive_lr_kl: Some(0.01),
            adaptive_lr_min: 1e-5,
            adaptive_lr_max: 1e-3,
            ..PpoConfig::default()
        };
        let lr = 3e-4;
        assert!((adapt_lr(lr, 0.05, 0.01, &cfg) - lr / 1.5).abs() < 1e-15);
        assert!((adapt_lr(lr, 0.001, 0.01, &cfg) - lr * 1.5).abs() < 1e-15);
        assert_eq!(
            adapt_lr(lr, 0.01, 0.01, &cfg),
            lr,
            "inside [κ/2, 2κ] α stays"
        );
        assert_eq!(adapt_lr(lr, 0.0199, 0.01, &cfg), lr);
        assert_eq!(
            adapt_lr(1.1e-5, 1.0, 0.01, &cfg),
            1e-5,
            "not below the minimum"
        );
        assert_eq!(
            adapt_lr(9e-4, 0.0, 0.01, &cfg),
            1e-3,
            "not above the maximum"
        );
    }
}
