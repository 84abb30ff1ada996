//! The interval estimators every report uses, so `actuate eval`, the API and the dashboard
//! give the same numbers: Student's t for means, Wilson's score interval for rates.

use serde::Serialize;

/// Mean and 95 % confidence half-width (Student's t over the samples: episodes of an
/// evaluation, seeds of a group).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Sample mean.
    pub mean: f64,
    /// Half-width of the 95 % interval: t₀.₉₇₅(n − 1)·s/√n (0 for one sample).
    pub ci95: f64,
}

impl Estimate {
    /// Of `xs` (at least one value).
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        if xs.len() < 2 {
            return Self { mean, ci95: 0.0 };
        }
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        Self {
            mean,
            ci95: t_975(xs.len() - 1) * (var / n).sqrt(),
        }
    }
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (table to 30, then the
/// normal 1.96).
pub fn t_975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    T.get(df.wrapping_sub(1)).copied().unwrap_or(1.96)
}

/// Wilson's 95 % score interval `(low, high)` of a rate `p` observed over `n` trials:
/// (p + z²/2n ± z·√(p(1−p)/n + z²/4n²)) / (1 + z²/n), z = 1.96. Unlike p ± 1.96·√(p(1−p)/n)
/// it stays inside [0, 1] and is not zero-width at 0 % or 100 %. `None` for `n = 0`.
pub fn wilson(p: f64, n: u64) -> Option<(f64, f64)> {
    if n == 0 || !p.is_finite() {
        return None;
    }
    const Z: f64 = 1.96;
    let (p, n) = (p.clamp(0.0, 1.0), n as f64);
    let z2 = Z * Z;
    let centre = p + z2 / (2.0 * n);
    let spread = Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    let scale = 1.0 + z2 / n;
    Some((
        ((centre - spread) / scale).max(0.0),
        ((centre + spread) / scale).min(1.0),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_interval_by_hand() {
        // 1, 2, 3: mean 2, s = 1, t(2) = 4.303 → 4.303/√3 = 2.4843.
        let e = Estimate::of(&[1.0, 2.0, 3.0]);
        assert!((e.mean - 2.0).abs() < 1e-12);
        assert!((e.ci95 - 2.4843).abs() < 1e-3, "{}", e.ci95);
        assert_eq!(Estimate::of(&[5.0]).ci95, 0.0);
    }

    #[test]
    fn wilson_interval_by_hand() {
        // 8 of 10: (0.8 + 0.19208 ± 1.96·√(0.016 + 0.009604)) / 1.38416 = [0.4902, 0.9433].
        let (lo, hi) = wilson(0.8, 10).unwrap();
        assert!(
            (lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4,
            "{lo} {hi}"
        );
        // 0 of 20 is not [0, 0]: up to 3.84/23.84 = 0.1611.
        let (lo, hi) = wilson(0.0, 20).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-4, "{hi}");
        let (lo, hi) = wilson(1.0, 20).unwrap();
        assert!(
            (lo - 0.8389).abs() < 1e-4 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0.5, 0), None);
    }
}
