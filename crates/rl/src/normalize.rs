//! Running mean and variance (Chan et al.'s parallel update, as SB3's `RunningMeanStd`), for
//! observation and reward normalisation; saved with the model so a policy sees at serving time
//! what it saw in training.

use serde::{Deserialize, Serialize};

/// Per-dimension running statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per dimension.
    pub mean: Vec<f64>,
    /// Variance per dimension.
    pub var: Vec<f64>,
    /// Samples seen (starts at 1e-4, as SB3).
    pub count: f64,
}

impl RunningMeanStd {
    /// Zero mean, unit variance, `dim` dimensions.
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Adds a batch of rows of `mean.len()` values: with δ = batch mean − mean and n, m the
    /// counts, mean += δ·m/(n+m), var = (var·n + var_b·m + δ²·n·m/(n+m))/(n+m).
    pub fn update(&mut self, rows: &[f32]) {
        let d = self.mean.len();
        let m = (rows.len() / d) as f64;
        if m == 0.0 {
            return;
        }
        for j in 0..d {
            let col = rows.iter().skip(j).step_by(d).map(|&v| v as f64);
            let bm = col.clone().sum::<f64>() / m;
            let bv = col.map(|v| (v - bm).powi(2)).sum::<f64>() / m;
            let n = self.count;
            let tot = n + m;
            let delta = bm - self.mean[j];
            self.mean[j] += delta * m / tot;
            self.var[j] = (self.var[j] * n + bv * m + delta * delta * n * m / tot) / tot;
        }
        self.count += m;
    }

    /// (x − mean)/√(var + 1e-8), clipped to ±`clip`, in place.
    pub fn normalize(&self, rows: &mut [f32], clip: f32) {
        let d = self.mean.len();
        for row in rows.chunks_exact_mut(d) {
            for (j, v) in row.iter_mut().enumerate() {
                let z = (*v as f64 - self.mean[j]) / (self.var[j] + 1e-8).sqrt();
                *v = (z as f32).clamp(-clip, clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_give_the_moments_of_all_data() {
        let data: Vec<f32> = (0..40)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 + i as f32 * 0.1)
            .collect();
        let mut rms = RunningMeanStd::new(2);
        for chunk in data.chunks(6) {
            rms.update(chunk);
        }
        for j in 0..2 {
            let col: Vec<f64> = data.iter().skip(j).step_by(2).map(|&v| v as f64).collect();
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
            assert!((rms.mean[j] - mean).abs() < 1e-4, "{} {mean}", rms.mean[j]);
            assert!(
                (rms.var[j] - var).abs() < 1e-3 * var.max(1.0),
                "{} {var}",
                rms.var[j]
            );
        }
    }
}
