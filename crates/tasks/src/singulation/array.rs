//! The sparse belt-actuator array of seed 000 (Fig. 2) with the reference code's layout: an
//! infeed belt spanning the full height, `rows × columns` belts with gaps between them (the last
//! column is the alignment belt, always at U_max), and an outfeed at U_max up to and past the
//! goal line. Parcels travel along +x.

use super::config::ArrayConfig;
use crate::conveyor::SurfaceField;
use crate::render::Surface;

/// Resolution of the lookup tables of [`BeltArray::speed_at`]: 1 mm, exact for layouts whose
/// edges lie on whole millimetres (the reference's 5 mm units do).
const LUT_M: f32 = 0.001;

/// Geometry of the array and the current speed of every belt.
#[derive(Debug, Clone)]
pub struct BeltArray {
    cfg: ArrayConfig,
    /// Speed per belt: [infeed, belt (r, c) at 1 + r·columns + c ..., outfeed, 0 (no
    /// surface)], m/s.
    speeds: Vec<f32>,
    /// Column code per millimetre of x from `lut_x0`: 0 none, 1 infeed, 2 outfeed, 3 + c.
    x_code: Vec<u8>,
    /// Row code per millimetre of y from 0: 0 gap between rows, 1 + r row r; one past the
    /// height and below 0 is outside.
    y_code: Vec<u8>,
    /// Belt index (into `speeds`) per (column code, row code + 1), row code 0 = outside.
    lut: Vec<u16>,
    lut_x0: f32,
    pitch_x: f32,
    pitch_y: f32,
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
        let height = cfg.rows as f32 * pitch_y - cfg.gap_y_m;
        let outfeed_x0 = array_x1 + cfg.gap_x_m;
        let goal = array_x1 + cfg.goal_offset_m;
        let lut_x0 = -1.0f32;
        let nx = ((goal + 2.0 - lut_x0) / LUT_M).ceil() as usize;
        let x_code: Vec<u8> = (0..nx)
            .map(|i| {
                let x = lut_x0 + (i as f32 + 0.5) * LUT_M;
                if x < 0.0 {
                    0
                } else if x <= cfg.infeed_length_m {
                    1
                } else if x >= outfeed_x0 {
                    2
                } else if x < array_x0 || x > array_x1 {
                    0
                } else {
                    let c = ((x - array_x0) / pitch_x) as usize;
                    if x - array_x0 - c as f32 * pitch_x > cfg.belt_length_m {
                        0
                    } else {
                        3 + c.min(cfg.columns - 1) as u8
                    }
                }
            })
            .collect();
        let ny = (height / LUT_M).ceil() as usize;
        let y_code: Vec<u8> = (0..ny)
            .map(|j| {
                let y = (j as f32 + 0.5) * LUT_M;
                let r = (y / pitch_y) as usize;
                if y - r as f32 * pitch_y > cfg.belt_width_m {
                    0
                } else {
                    1 + r.min(cfg.rows - 1) as u8
                }
            })
            .collect();
        let (n_xc, n_yc) = (3 + cfg.columns, 2 + cfg.rows);
        let none = (2 + cfg.rows * cfg.columns) as u16;
        let mut lut = vec![none; n_xc * n_yc];
        for xc in 0..n_xc {
            for yc in 1..n_yc {
                // yc = 1: inside the height but between rows; yc ≥ 2: row yc − 2.
                lut[xc * n_yc + yc] = match xc {
                    0 => none,
                    1 => 0,
                    2 => (1 + cfg.rows * cfg.columns) as u16,
                    _ if yc == 1 => none,
                    _ => (1 + (yc - 2) * cfg.columns + (xc - 3)) as u16,
                };
            }
        }
        let mut a = Self {
            cfg: cfg.clone(),
            speeds: vec![0.0; 3 + cfg.rows * cfg.columns],
            x_code,
            y_code,
            lut,
            lut_x0,
            pitch_x,
            pitch_y,
            array_x0,
            array_x1,
            outfeed_x0,
            height,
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
        let outfeed = self.speeds.len() - 2;
        self.speeds[outfeed] = self.cfg.u_max_mps;
    }

    /// Speed of the surface at (x, y): a belt's speed, or 0 over gaps and outside. Two table
    /// lookups at 1 mm resolution and no branches (it runs for every footprint sample of every
    /// parcel in every substep).
    #[inline]
    pub fn speed_at(&self, x: f32, y: f32) -> f32 {
        let xi = (((x - self.lut_x0) * (1.0 / LUT_M)) as usize).min(self.x_code.len() - 1);
        let inside = (0.0..=self.height).contains(&y);
        let yi = ((y.max(0.0) * (1.0 / LUT_M)) as usize).min(self.y_code.len() - 1);
        // Row code + 1 inside the height, 0 outside.
        let yc = (self.y_code[yi] as usize + 1) * inside as usize;
        let n_yc = 2 + self.cfg.rows;
        self.speeds[self.lut[self.x_code[xi] as usize * n_yc + yc] as usize]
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

    /// The geometric definition the lookup tables encode.
    fn speed_by_geometry(a: &BeltArray, x: f32, y: f32) -> f32 {
        let c = a.config();
        if !(0.0..=a.height()).contains(&y) || x < 0.0 {
            return 0.0;
        }
        if x <= c.infeed_length_m {
            return a.speeds[0];
        }
        if x >= a.outfeed_x0 {
            return c.u_max_mps;
        }
        let (x0, x1) = a.array_x();
        if x < x0 || x > x1 {
            return 0.0;
        }
        let (px, py) = (c.belt_length_m + c.gap_x_m, c.belt_width_m + c.gap_y_m);
        let (col, row) = (((x - x0) / px) as usize, (y / py) as usize);
        if x - x0 - col as f32 * px > c.belt_length_m || y - row as f32 * py > c.belt_width_m {
            return 0.0;
        }
        a.speeds[1 + row.min(c.rows - 1) * c.columns + col.min(c.columns - 1)]
    }

    #[test]
    fn lookup_tables_match_the_geometry() {
        let mut a = BeltArray::new(&ArrayConfig::default());
        let act: Vec<f32> = (0..25).map(|i| 0.05 * i as f32).collect();
        a.set_actions(&act);
        let mut mismatches = 0;
        let mut total = 0;
        // A grid that avoids the millimetre edges themselves (a measure-zero difference).
        for i in 0..2000 {
            for j in 0..700 {
                let (x, y) = (
                    -0.3 + i as f32 * 0.0023 + 0.0003,
                    -0.1 + j as f32 * 0.0021 + 0.0004,
                );
                total += 1;
                mismatches += (a.speed_at(x, y) != speed_by_geometry(&a, x, y)) as usize;
            }
        }
        assert_eq!(mismatches, 0, "{mismatches} of {total} points differ");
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
