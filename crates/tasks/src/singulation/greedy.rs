//! The `greedy` controller, after Kim (seed 000 §1, §3, ref. [4]): "adjusting the velocity of
//! conveyors according to the distance between the aligned area and the parcel with the
//! highest priority". Our formalisation: parcels are ranked by distance to the alignment
//! area (the observation's order); the first runs at U_max; each next one runs at
//! `U_max · clamp(g / (PI·(1 + margin)), 0, 1)`, g being its gap to the nearest
//! higher-ranked parcel along x, and never faster than that parcel while the gap is short;
//! every belt takes the speed of the highest-ranked parcel on it; empty belts run at U_max.

use crate::controllers::Controller;
use crate::env::Observation;
use crate::singulation::{BeltArray, SingulationConfig};

/// Kim's greedy singulation controller (the module docs).
pub struct Greedy {
    rects: Vec<(f32, f32, f32, f32)>,
    u_max: f32,
    target_gap_m: f32,
    /// Observation normalisation of x and y, metres.
    scale: (f32, f32),
    speeds: Vec<f32>,
    boxes: Vec<(f32, f32, f32, f32)>,
}

impl Greedy {
    /// The greedy controller for a singulation scenario.
    pub fn new(cfg: &SingulationConfig) -> Self {
        let array = BeltArray::new(&cfg.array);
        let o = &cfg.observation;
        Self {
            rects: array.action_rects(),
            u_max: cfg.array.u_max_mps,
            target_gap_m: cfg.reward.pass_interval_m * (1.0 + cfg.greedy.margin),
            scale: (o.x_scale_m, o.y_scale_m),
            speeds: Vec::new(),
            boxes: Vec::new(),
        }
    }
}

impl Controller for Greedy {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let (xs, ys) = self.scale;
        self.boxes.clear();
        self.boxes.extend(
            obs.values()
                .chunks_exact(5)
                .map(|p| (p[0] * xs, p[1] * xs, p[2] * ys, p[3] * ys)),
        );
        self.speeds.clear();
        for i in 0..self.boxes.len() {
            let (_, x_max, _, _) = self.boxes[i];
            // Nearest higher-ranked parcel along x.
            let ahead = (0..i)
                .min_by(|&a, &b| (self.boxes[a].0 - x_max).total_cmp(&(self.boxes[b].0 - x_max)));
            let speed = match ahead {
                None => self.u_max,
                Some(j) => {
                    let gap = self.boxes[j].0 - x_max;
                    let ramp = self.u_max * (gap / self.target_gap_m).clamp(0.0, 1.0);
                    if gap < self.target_gap_m {
                        ramp.min(self.speeds[j])
                    } else {
                        ramp
                    }
                }
            };
            self.speeds.push(speed);
        }
        for (o, &(x0, y0, x1, y1)) in out.iter_mut().zip(&self.rects) {
            *o = self
                .boxes
                .iter()
                .zip(&self.speeds)
                .find(|((a0, a1, b0, b1), _)| *a0 < x1 && x0 < *a1 && *b0 < y1 && y0 < *b1)
                .map_or(self.u_max, |(_, &s)| s);
        }
    }
}
