//! What every learner needs around the envs: observations turned into network rows (encoding
//! plus optional running normalisation) and per-episode returns for the progress reports.

use std::collections::VecDeque;

use actuate_tasks::{Env, Observation, VecEnv};
use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::normalize::RunningMeanStd;
use crate::state::StateEncoder;

/// Encodes observations and, optionally, normalises them with running statistics. Only the
/// encoder's value columns are normalised (a DeepSet row's presence mask stays 0/1).
#[derive(Debug, Clone)]
pub struct Observer {
    encoder: StateEncoder,
    /// Running statistics and the clip, when normalising.
    norm: Option<(RunningMeanStd, f32)>,
    scratch: Observation,
}

/// Normalises the first `stats.mean.len()` values of every `width`-wide row.
fn normalize_rows(stats: &RunningMeanStd, rows: &mut [f32], width: usize, clip: f32) {
    let k = stats.mean.len();
    for row in rows.chunks_exact_mut(width) {
        stats.normalize(&mut row[..k], clip);
    }
}

impl Observer {
    /// An observer; `normalize_clip = Some(c)` normalises and clips to ±c.
    pub fn new(encoder: StateEncoder, normalize_clip: Option<f32>) -> Self {
        let dim = encoder.value_dim();
        Self {
            norm: normalize_clip.map(|c| (RunningMeanStd::new(dim), c)),
            encoder,
            scratch: Observation::Vector(Vec::new()),
        }
    }

    /// Values per row.
    pub fn dim(&self) -> usize {
        self.encoder.encoded_dim()
    }

    /// The normalisation statistics, if any.
    pub fn statistics(&self) -> Option<&RunningMeanStd> {
        self.norm.as_ref().map(|(s, _)| s)
    }

    /// Replaces the normalisation statistics (from a checkpoint).
    pub fn set_statistics(&mut self, stats: RunningMeanStd) {
        if let Some((s, _)) = &mut self.norm {
            *s = stats;
        }
    }

    /// Rows of the current observations of all envs; `update` adds them to the statistics
    /// first (SB3's `VecNormalize` in training).
    pub fn observe_all(
        &mut self,
        envs: &VecEnv,
        rng: &mut dyn RngCore,
        update: bool,
    ) -> Result<Vec<f32>> {
        let mut rows = Vec::with_capacity(envs.len() * self.dim());
        for i in 0..envs.len() {
            envs.env(i).observe_into(&mut self.scratch);
            self.encoder
                .encode(&self.scratch, envs.env(i), rng, &mut rows)?;
        }
        let width = self.dim();
        if let Some((stats, clip)) = &mut self.norm {
            if update {
                let k = stats.mean.len();
                let values: Vec<f32> = rows
                    .chunks_exact(width)
                    .flat_map(|r| r[..k].iter().copied())
                    .collect();
                stats.update(&values);
            }
            normalize_rows(stats, &mut rows, width, *clip);
        }
        Ok(rows)
    }

    /// The row of one observation (statistics unchanged).
    pub fn observe_one(
        &self,
        obs: &Observation,
        env: &dyn Env,
        rng: &mut dyn RngCore,
    ) -> Result<Vec<f32>> {
        let mut row = Vec::with_capacity(self.dim());
        self.encoder.encode(obs, env, rng, &mut row)?;
        if let Some((stats, clip)) = &self.norm {
            normalize_rows(stats, &mut row, self.dim(), *clip);
        }
        Ok(row)
    }
}

/// Undiscounted episode returns and lengths as envs finish them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTracker {
    running: Vec<(f64, u32)>,
    /// The last finished episodes' (return, length), newest last (at most 100, as SB3's
    /// `ep_info_buffer`).
    pub recent: VecDeque<(f64, u32)>,
    /// Episodes finished in the run.
    pub finished: u64,
}

impl EpisodeTracker {
    /// For `num_envs` envs.
    pub fn new(num_envs: usize) -> Self {
        Self {
            running: vec![(0.0, 0); num_envs],
            ..Self::default()
        }
    }

    /// Adds env `i`'s reward; `done` closes its episode.
    pub fn record(&mut self, i: usize, reward: f32, done: bool) {
        let r = &mut self.running[i];
        r.0 += reward as f64;
        r.1 += 1;
        if done {
            if self.recent.len() == 100 {
                self.recent.pop_front();
            }
            self.recent.push_back(*r);
            self.finished += 1;
            *r = (0.0, 0);
        }
    }

    /// Mean return of the recent episodes (`None` before the first ends).
    pub fn mean_return(&self) -> Option<f64> {
        (!self.recent.is_empty())
            .then(|| self.recent.iter().map(|e| e.0).sum::<f64>() / self.recent.len() as f64)
    }
}
