//! Seed 001 Algorithm 1, the kinematic model of the AMS module, and the layout it runs on.
//!
//! For each parcel k, the AMS cell (i, j) under its barycentre b_k gives its speed a_v and
//! direction a_r (eq. 1):
//!
//! p_k,x(t) = p_k,x(t−1) + Δt·a_v,k(t)·cos(a_r,k(t))
//! p_k,y(t) = p_k,y(t−1) + Δt·a_v,k(t)·sin(a_r,k(t))
//!
//! "If lateral_collision then update p_k(t)": a move that would make the parcel overlap
//! another *laterally* (side by side; see [`aabb_lateral_overlap`]) or leave the module's side
//! bounds is shortened — first the lateral component, then, if the overlap comes from the
//! forward motion, the whole move — to the longest collision-free fraction found by bisection
//! (to 1/256 of the move). Frontal overlap is allowed ("to simulate envelopes-parcels overlapping"). No
//! rotation (Remark 2). Parcels below the module ride the feed at its constant speed; past the
//! module they advance at the fixed outfeed speed (§4.1.5). Parcels are updated in order of
//! position, leading first, each against the current positions of all others, so no step can
//! create a lateral overlap.

use crate::conveyor::Parcel;
#[cfg(doc)]
use crate::conveyor::aabb_lateral_overlap;

use super::config::SortingConfig;

/// Geometry of the AMS matrix (all modules in series) and its feed and outfeed.
#[derive(Debug, Clone, PartialEq)]
pub struct AmsLayout {
    /// Module width along x, metres.
    pub width_m: f32,
    /// Cell side, metres.
    pub cell_m: f32,
    /// Rows per module (n).
    pub rows: usize,
    /// Columns (m).
    pub columns: usize,
    /// Modules in series.
    pub modules: usize,
    /// y of the last module's exit, metres.
    pub exit_y_m: f32,
    /// Feed speed, m/s.
    pub feed_speed_mps: f32,
    /// Outfeed speed, m/s.
    pub outfeed_speed_mps: f32,
    /// Fastest any parcel can move (cells, feed, outfeed), m/s.
    pub max_speed_mps: f32,
    inv_cell: f32,
    slots: Vec<u16>,
}

impl AmsLayout {
    /// The layout of a scenario.
    pub fn new(cfg: &SortingConfig) -> Self {
        let m = &cfg.module;
        let mut layout = Self {
            width_m: m.columns as f32 * m.cell_m,
            cell_m: m.cell_m,
            rows: m.rows,
            columns: m.columns,
            modules: m.modules,
            exit_y_m: (m.rows * m.modules) as f32 * m.cell_m,
            feed_speed_mps: m.feed_speed_mps,
            outfeed_speed_mps: m.outfeed_speed_mps,
            max_speed_mps: m
                .speed_max_mps
                .max(m.feed_speed_mps)
                .max(m.outfeed_speed_mps),
            inv_cell: 1.0 / m.cell_m,
            slots: Vec::new(),
        };
        layout.slots = (0..layout.cells())
            .map(|c| layout.compute_slot(c) as u16)
            .collect();
        layout
    }

    /// Cells in all modules.
    pub fn cells(&self) -> usize {
        self.rows * self.columns * self.modules
    }

    /// The cell under (x, y) as `global_row · columns + column`, `None` off the module.
    #[inline]
    pub fn cell_at(&self, x: f32, y: f32) -> Option<usize> {
        if y < 0.0 || y >= self.exit_y_m || x < 0.0 || x >= self.width_m {
            return None;
        }
        let gi = ((y * self.inv_cell) as usize).min(self.rows * self.modules - 1);
        let j = ((x * self.inv_cell) as usize).min(self.columns - 1);
        Some(gi * self.columns + j)
    }

    /// Position of a cell's values in the action vector (2 per cell) and the state (4 per
    /// cell): module by module, and inside a module seed 001 eq. 3, k = i + j·n.
    #[inline]
    pub fn slot(&self, cell: usize) -> usize {
        self.slots[cell] as usize
    }

    fn compute_slot(&self, cell: usize) -> usize {
        let (gi, j) = (cell / self.columns, cell % self.columns);
        let (module, i) = (gi / self.rows, gi % self.rows);
        module * self.rows * self.columns + i + j * self.rows
    }
}

/// Reusable buffers of the kinematic step: the previous y of every parcel, a
/// structure-of-arrays copy of the boxes for the vectorisable overlap test, and the lazily
/// evaluated cell velocities.
#[derive(Debug, Default, Clone)]
pub struct KinematicScratch {
    prev_y: Vec<f32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    hxs: Vec<f32>,
    hys: Vec<f32>,
    cell_v: Vec<(f32, f32)>,
    cell_stamp: Vec<u32>,
    stamp: u32,
}

impl KinematicScratch {
    /// After [`kinematic_step`]: each parcel's y before the step, in the parcels' new order.
    pub fn previous_y(&self) -> &[f32] {
        &self.prev_y
    }

    /// Swaps [`previous_y`](Self::previous_y) with `other` (the next step refills it): the
    /// previous positions without a copy.
    pub fn swap_previous_y(&mut self, other: &mut Vec<f32>) {
        std::mem::swap(&mut self.prev_y, other);
    }
}

/// Below a micrometre rectangles are touching, not overlapping (float slack); the same rule
/// as [`aabb_lateral_overlap`].
const TOUCH_M: f32 = 1e-6;

/// Bisection steps when a move must be shortened: 1/256 of the move.
const BISECTIONS: usize = 8;

/// Whether a box at (x, y) with half extents (hx, hy) overlaps any stored box laterally.
/// Branch-free over all boxes so the compiler vectorises it; a box whose x is NaN is skipped.
#[inline]
fn blocked(
    x: f32,
    y: f32,
    hx: f32,
    hy: f32,
    s: &KinematicScratch,
    window: std::ops::Range<usize>,
) -> bool {
    let mut hit = false;
    let (xs, ys) = (&s.xs[window.clone()], &s.ys[window.clone()]);
    let (hxs, hys) = (&s.hxs[window.clone()], &s.hys[window]);
    for (((&qx, &qy), &qhx), &qhy) in xs.iter().zip(ys).zip(hxs).zip(hys) {
        let pen_x = hx + qhx - (x - qx).abs();
        let pen_y = hy + qhy - (y - qy).abs();
        hit |= (pen_x > TOUCH_M) & (pen_y > TOUCH_M) & (pen_x <= pen_y);
    }
    hit
}

/// The longest collision-free part of the move (x0, y0) → (x1, y1) against the boxes in
/// `window`: first shorten only the lateral component, then, if the forward motion itself is
/// blocked, the whole move. (x0, y0) is free by the invariant.
fn shorten_move(
    (x0, y0): (f32, f32),
    (x1, y1): (f32, f32),
    (hx, hy): (f32, f32),
    s: &KinematicScratch,
    window: std::ops::Range<usize>,
) -> (f32, f32) {
    let free = |x: f32, y: f32| !blocked(x, y, hx, hy, s, window.clone());
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    if free(x0, y1) {
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if free(x0 + mid * (x1 - x0), y1) {
                lo = mid
            } else {
                hi = mid
            }
        }
        (x0 + lo * (x1 - x0), y1)
    } else {
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if free(x0 + mid * (x1 - x0), y0 + mid * (y1 - y0)) {
                lo = mid
            } else {
                hi = mid
            }
        }
        (x0 + lo * (x1 - x0), y0 + lo * (y1 - y0))
    }
}

/// Advances `parcels` (sorted by y, leading first) by one step under `actions` (clipped,
/// `[a_r, a_v]` per cell in [`AmsLayout::slot`] order); keeps them sorted.
pub fn kinematic_step(
    layout: &AmsLayout,
    dt: f32,
    actions: &[f32],
    parcels: &mut [Parcel],
    scratch: &mut KinematicScratch,
) {
    let n = parcels.len();
    let s = &mut *scratch;
    s.prev_y.clear();
    s.prev_y.extend(parcels.iter().map(|p| p.y_m));
    s.ys.clear();
    s.ys.extend_from_slice(&s.prev_y);
    s.xs.clear();
    s.xs.extend(parcels.iter().map(|p| p.x_m));
    s.hxs.clear();
    s.hxs.extend(parcels.iter().map(|p| 0.5 * p.size_x_m));
    s.hys.clear();
    s.hys.extend(parcels.iter().map(|p| 0.5 * p.size_y_m));
    if scratch.cell_stamp.len() != layout.cells() {
        scratch.cell_stamp = vec![0; layout.cells()];
        scratch.cell_v = vec![(0.0, 0.0); layout.cells()];
    }
    scratch.stamp = scratch.stamp.wrapping_add(1);
    if scratch.stamp == 0 {
        scratch.cell_stamp.fill(0);
        scratch.stamp = 1;
    }

    // Past the module (a prefix: leading first) every parcel advances at the same fixed
    // speed: it moves in lockstep with those ahead and away from all behind, so it cannot
    // collide.
    let past = parcels.partition_point(|p| p.y_m >= layout.exit_y_m);
    let (dy, vy) = (dt * layout.outfeed_speed_mps, layout.outfeed_speed_mps);
    for (p, y) in parcels[..past].iter_mut().zip(&mut scratch.ys[..past]) {
        p.y_m += dy;
        p.vx_mps = 0.0;
        p.vy_mps = vy;
        *y = p.y_m;
    }

    let max_hy = scratch.hys.iter().copied().fold(0.0, f32::max);
    let max_disp = dt * layout.max_speed_mps;
    let reach = 2.0 * max_hy + 2.0 * max_disp;
    let (mut lo, mut hi) = (0usize, 0usize);
    #[allow(clippy::needless_range_loop)] // k indexes the parcels and the scratch arrays alike
    for k in past..n {
        let p = parcels[k];
        let (hx, hy) = (0.5 * p.size_x_m, 0.5 * p.size_y_m);
        let (vx, vy) = match layout.cell_at(p.x_m, p.y_m) {
            Some(cell) => {
                // Evaluate each cell's velocity once per step, and only where a parcel is.
                if scratch.cell_stamp[cell] != scratch.stamp {
                    let s = 2 * layout.slot(cell);
                    let (sin, cos) = actions[s].sin_cos();
                    scratch.cell_v[cell] = (actions[s + 1] * cos, actions[s + 1] * sin);
                    scratch.cell_stamp[cell] = scratch.stamp;
                }
                scratch.cell_v[cell]
            }
            None => (0.0, layout.feed_speed_mps),
        };
        let (x0, y0) = (p.x_m, p.y_m);
        let x1 = (x0 + dt * vx).clamp(hx, layout.width_m - hx);
        let y1 = y0 + dt * vy;
        // Exclude the parcel itself from the test.
        scratch.xs[k] = f32::NAN;
        // Only parcels whose start-of-step y is within reach can touch this one: `prev_y` is
        // sorted (leading first) and nobody has moved more than `max_disp` since.
        // With one reach for all, the window only slides forward: two pointers, O(n) a step.
        let key = scratch.prev_y[k];
        while scratch.prev_y[lo] - key >= reach {
            lo += 1;
        }
        hi = hi.max(k + 1);
        while hi < n && key - scratch.prev_y[hi] < reach {
            hi += 1;
        }
        let (x, y) = if !blocked(x1, y1, hx, hy, scratch, lo..hi) {
            (x1, y1)
        } else {
            shorten_move((x0, y0), (x1, y1), (hx, hy), scratch, lo..hi)
        };
        scratch.xs[k] = x;
        scratch.ys[k] = y;
        let p = &mut parcels[k];
        p.x_m = x;
        p.y_m = y;
        p.vx_mps = (x - x0) / dt;
        p.vy_mps = (y - y0) / dt;
    }
    // Insertion sort by y, leading first (nearly sorted already: O(n) in practice).
    for i in 1..n {
        let mut j = i;
        while j > 0 && parcels[j - 1].y_m < parcels[j].y_m {
            parcels.swap(j - 1, j);
            scratch.prev_y.swap(j - 1, j);
            j -= 1;
        }
    }
}
