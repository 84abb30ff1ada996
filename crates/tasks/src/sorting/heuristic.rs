//! The `heuristic` controller: a speed gradient along the travel direction (cells further along
//! run faster, so parcels accelerate in the order they must leave and gaps stretch), with a
//! parcel whose gap to the parcel ahead is short slowed in proportion; all cells point
//! straight ahead.

use crate::controllers::Controller;
use crate::env::Observation;
use crate::sorting::{AmsLayout, SortingConfig};

/// The sorting heuristic (the module docs).
pub struct Heuristic {
    layout: AmsLayout,
    v_min: f32,
    v_max: f32,
    target_gap_m: f32,
    parcels: Vec<(f32, f32, f32, f32)>,
}

impl Heuristic {
    /// The heuristic for a sorting scenario.
    pub fn new(cfg: &SortingConfig) -> Self {
        Self {
            layout: AmsLayout::new(cfg),
            v_min: cfg.module.feed_speed_mps,
            v_max: cfg.module.speed_max_mps,
            target_gap_m: cfg.heuristic.target_gap_m,
            parcels: Vec::new(),
        }
    }
}

impl Controller for Heuristic {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let l = &self.layout;
        let rows_total = (l.rows * l.modules) as f32;
        let straight = std::f32::consts::FRAC_PI_2;
        for cell in 0..l.cells() {
            let gi = (cell / l.columns) as f32;
            let s = 2 * l.slot(cell);
            out[s] = straight;
            out[s + 1] = self.v_min + (self.v_max - self.v_min) * (gi + 1.0) / rows_total;
        }
        self.parcels.clear();
        self.parcels.extend(
            obs.values()
                .chunks_exact(4)
                .filter(|c| c[2] > 0.0)
                .map(|c| (c[0], c[1], c[2], c[3])),
        );
        for &(x, y, _, len) in &self.parcels {
            let gap = self
                .parcels
                .iter()
                .filter(|q| q.1 > y)
                .map(|q| (q.1 - 0.5 * q.3) - (y + 0.5 * len))
                .reduce(f32::min);
            if let (Some(gap), Some(cell)) = (gap, l.cell_at(x, y))
                && gap < self.target_gap_m
            {
                let s = 2 * l.slot(cell) + 1;
                out[s] *= (gap / self.target_gap_m).clamp(0.0, 1.0);
            }
        }
    }
}
