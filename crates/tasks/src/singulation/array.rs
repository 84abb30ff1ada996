//! The sparse belt-actuator array of seed 000 (Fig. 2) with the reference code's layout: an
//! infeed belt spanning the full height, `rows × columns` belts with gaps between them (the last
//! column is the alignment belt, always at U_max), and an outfeed at U_max up to and past the
//! goal line. Parcels travel along +x.

use super::config::ArrayConfig;
use crate::conveyor::SurfaceField;
use crate::render::Surface;

/// Geometry of the array and the current speed of every belt.
#[derive(Debug, Clone)]
pub struct BeltArray {
    cfg: ArrayConfig,
    /// Speed per belt: [infeed, belt (r, c) at 1 + r·columns + c ..., outfeed], m/s.
    speeds: Vec<f32>,
    pitch_x: f32,
    pitch_y: f32,
    inv_pitch_x: f32,
    inv_pitch_y: f32,
    array_x0: f32,
    array_x1: f32,
    outfeed_x0: f32,
    height: f32,
}

impl BeltArray {
    /// The array at rest, alignment column and outfeed at U_max.
    pub fn new(cfg: &ArrayConfig) -> Self {
        let pitch_x = cfg.belt_length_m + cfg.gap_x_m;
        let pitch_y = cfg.belt_width_m + cfg.gap_y_m;
        let array_x0 = cfg.infeed_length_m + cfg.gap_x_m;
        let array_x1 = array_x0 + cfg.columns as f32 * pitch_x - cfg.gap_x_m;
        let mut a = Self {
            cfg: cfg.clone(),
            speeds: vec![0.0; 2 + cfg.rows * cfg.columns],
            pitch_x,
            pitch_y,
            inv_pitch_x: 1.0 / pitch_x,
            inv_pitch_y: 1.0 / pitch_y,
            array_x0,
            array_x1,
            outfeed_x0: array_x1 + cfg.gap_x_m,
            height: cfg.rows as f32 * pitch_y - cfg.gap_y_m,
        };
        a.set_actions(&vec![0.0; a.action_dim()]);
        a
    }

    /// Controlled actuators: the infeed plus `rows × (columns − 1)` belts (reference: 25).
    pub fn action_dim(&self) -> usize {
        1 + self.cfg.rows * (self.cfg.columns - 1)
    }

    /// Sets the belt speeds from an action (already clipped to [0, U_max]). Action 0 is the
    /// infeed; action 1 + r·(columns − 1) + c drives the belt in row r, column c (seed 000
    /// Fig. 5: a1…a4 along the first row, a5… the next).
    pub fn set_actions(&mut self, action: &[f32]) {
        let (rows, cols) = (self.cfg.rows, self.cfg.columns);
        self.speeds[0] = action[0];
        for r in 0..rows {
            for c in 0..cols {
                self.speeds[1 + r * cols + c] = if c + 1 == cols {
                    self.cfg.u_max_mps
                } else {
                    action[1 + r * (cols - 1) + c]
                };
            }
        }
        let last = self.speeds.len() - 1;
        self.speeds[last] = self.cfg.u_max_mps;
    }

    /// Speed of the surface at (x, y): a belt's speed, or 0 over gaps and outside.
    #[inline]
    pub fn speed_at(&self, x: f32, y: f32) -> f32 {
        if !(0.0..=self.height).contains(&y) || x < 0.0 {
            return 0.0;
        }
        if x <= self.cfg.infeed_length_m {
            return self.speeds[0];
        }
        if x >= self.outfeed_x0 {
            return self.speeds[self.speeds.len() - 1];
        }
        if x < self.array_x0 || x > self.array_x1 {
            return 0.0;
        }
        let (rx, ry) = (x - self.array_x0, y);
        let (c, r) = (
            (rx * self.inv_pitch_x) as usize,
            (ry * self.inv_pitch_y) as usize,
        );
        if rx - c as f32 * self.pitch_x > self.cfg.belt_length_m
            || ry - r as f32 * self.pitch_y > self.cfg.belt_width_m
        {
            return 0.0;
        }
        self.speeds[1 + r.min(self.cfg.rows - 1) * self.cfg.columns + c.min(self.cfg.columns - 1)]
    }

    /// x of the goal line (reference: 725 units = 3.625 m).
    pub fn goal_x(&self) -> f32 {
        self.array_x1 + self.cfg.goal_offset_m
    }

    /// Height of the array across the flow (reference: 250 units = 1.25 m).
    pub fn height(&self) -> f32 {
        self.height
    }

    /// The array's x range of controlled belts and alignment column.
    pub fn array_x(&self) -> (f32, f32) {
        (self.array_x0, self.array_x1)
    }

    /// x where the alignment column starts.
    pub fn alignment_x(&self) -> f32 {
        self.array_x0 + (self.cfg.columns - 1) as f32 * self.pitch_x
    }

    /// Column and row of the belt under (x, y): `None` over the infeed, gaps, outfeed.
    pub fn belt_at(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        if x < self.array_x0 || x > self.array_x1 || !(0.0..=self.height).contains(&y) {
            return None;
        }
        let (rx, ry) = (x - self.array_x0, y);
        let (c, r) = ((rx / self.pitch_x) as usize, (ry / self.pitch_y) as usize);
        (rx - c as f32 * self.pitch_x <= self.cfg.belt_length_m
            && ry - r as f32 * self.pitch_y <= self.cfg.belt_width_m)
            .then_some((r.min(self.cfg.rows - 1), c.min(self.cfg.columns - 1)))
    }

    /// Rectangles (x0, y0, x1, y1) of the belts the action drives, in action order.
    pub fn action_rects(&self) -> Vec<(f32, f32, f32, f32)> {
        let c = &self.cfg;
        let mut out = vec![(0.0, 0.0, c.infeed_length_m, self.height)];
        for r in 0..c.rows {
            for col in 0..c.columns - 1 {
                let x0 = self.array_x0 + col as f32 * self.pitch_x;
                let y0 = r as f32 * self.pitch_y;
                out.push((x0, y0, x0 + c.belt_length_m, y0 + c.belt_width_m));
            }
        }
        out
    }

    /// The layout.
    pub fn config(&self) -> &ArrayConfig {
        &self.cfg
    }

    /// Every belt as a renderable surface with its current speed.
    pub fn surfaces(&self, out: &mut Vec<Surface>) {
        out.clear();
        let c = &self.cfg;
        out.push(Surface::belt(
            (0.0, 0.0, c.infeed_length_m, self.height),
            self.speeds[0],
            0.0,
            true,
        ));
        for r in 0..c.rows {
            for col in 0..c.columns {
                let x0 = self.array_x0 + col as f32 * self.pitch_x;
                let y0 = r as f32 * self.pitch_y;
                out.push(Surface::belt(
                    (x0, y0, x0 + c.belt_length_m, y0 + c.belt_width_m),
                    self.speeds[1 + r * c.columns + col],
                    0.0,
                    col + 1 < c.columns,
                ));
            }
        }
        let end = self.goal_x() + 0.5 * c.belt_length_m;
        out.push(Surface::belt(
            (self.outfeed_x0, 0.0, end, self.height),
            self.cfg.u_max_mps,
            0.0,
            false,
        ));
    }
}

impl SurfaceField for BeltArray {
    #[inline]
    fn surface_velocity(&self, x: f32, y: f32) -> (f32, f32) {
        (self.speed_at(x, y), 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_layout() {
        let a = BeltArray::new(&ArrayConfig::default());
        assert_eq!(a.action_dim(), 25);
        // 725 units × 5 mm.
        assert!((a.goal_x() - 3.625).abs() < 1e-5, "{}", a.goal_x());
        assert!((a.height() - 1.25).abs() < 1e-5);
        // Alignment column (x in [525, 625] units) runs at U_max whatever the action.
        assert!((a.speed_at(2.8, 0.1) - 1.5).abs() < 1e-6);
        // A gap between columns (205..210 units) is still.
        assert_eq!(a.speed_at(1.035, 0.1), 0.0);
    }

    #[test]
    fn actions_map_row_major_with_the_infeed_first() {
        let mut a = BeltArray::new(&ArrayConfig::default());
        let mut act = vec![0.0; 25];
        act[0] = 0.1; // infeed
        act[1 + 4 + 2] = 0.2; // row 1, column 2
        a.set_actions(&act);
        assert_eq!(a.speed_at(0.25, 1.0), 0.1);
        // Row 1 spans y in [0.21, 0.41]; column 2 spans x in [1.575, 2.075].
        assert_eq!(a.speed_at(1.8, 0.3), 0.2);
        assert_eq!(a.speed_at(1.8, 0.1), 0.0);
        assert_eq!(a.belt_at(1.8, 0.3), Some((1, 2)));
    }
}
