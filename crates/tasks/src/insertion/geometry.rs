//! Peg and hole shapes. Seed 002 gives the shapes (Figure 2: a square peg, an L-shaped one,
//! a cube, a stick, a 3D L) and the clearances (1 mm; 5 mm for PandaLShape), not the sizes:
//! the sizes here are ours, chosen at the scale of 3D-printed parts. Every part is a box;
//! the hole is the solid around a cavity, cut into boxes ([`solid_around`]), so peg and hole
//! are compound colliders of cuboids (stiff, exact contacts, no mesh).
//!
//! Frames: the hole frame has the opening's top surface at up = 0 (up is y in 2D, z in 3D);
//! the peg frame has its origin at the peg's centre of mass (so the impedance controller's
//! force and torque decouple). Everything returned is in the goal frame of
//! [`super::pose`]: the peg's pose at the bottom of the hole is the origin.

use nalgebra::Vector3;

use super::config::InsertionKind;

/// An axis-aligned box, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Lower corner.
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

impl Block {
    /// The box with corners `min` and `max`.
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        Self {
            min: min.into(),
            max: max.into(),
        }
    }

    /// Centre.
    pub fn centre(&self) -> Vector3<f64> {
        0.5 * (self.min + self.max)
    }

    /// Half-extents.
    pub fn half(&self) -> Vector3<f64> {
        0.5 * (self.max - self.min)
    }

    /// Volume (area × 1 for planar blocks, whose z extent is a unit slab).
    pub fn volume(&self) -> f64 {
        let d = self.max - self.min;
        d.x * d.y * d.z
    }

    /// Moved by `d`.
    pub fn shifted(&self, d: &Vector3<f64>) -> Self {
        Self {
            min: self.min + d,
            max: self.max + d,
        }
    }

    fn contains_point(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| self.min[i] < p[i] && p[i] < self.max[i])
    }
}

/// The solid of `outer` minus the union of `cavities`, as boxes: the grid of every face
/// coordinate, cells outside all cavities kept, runs along x merged.
pub fn solid_around(outer: &Block, cavities: &[Block]) -> Vec<Block> {
    let cuts = |axis: usize| {
        let mut v: Vec<f64> = vec![outer.min[axis], outer.max[axis]];
        for c in cavities {
            v.push(c.min[axis].clamp(outer.min[axis], outer.max[axis]));
            v.push(c.max[axis].clamp(outer.min[axis], outer.max[axis]));
        }
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        v
    };
    let (xs, ys, zs) = (cuts(0), cuts(1), cuts(2));
    let mut out = Vec::new();
    for k in 0..zs.len() - 1 {
        for j in 0..ys.len() - 1 {
            let mut run: Option<usize> = None;
            for i in 0..xs.len() {
                let solid = i + 1 < xs.len() && {
                    let mid = Vector3::new(
                        0.5 * (xs[i] + xs[i + 1]),
                        0.5 * (ys[j] + ys[j + 1]),
                        0.5 * (zs[k] + zs[k + 1]),
                    );
                    !cavities.iter().any(|c| c.contains_point(&mid))
                };
                match (solid, run) {
                    (true, None) => run = Some(i),
                    (false, Some(start)) => {
                        out.push(Block::new(
                            [xs[start], ys[j], zs[k]],
                            [xs[i], ys[j + 1], zs[k + 1]],
                        ));
                        run = None;
                    }
                    _ => {}
                }
            }
        }
    }
    out
}

/// Peg, hole and the waypoints of the scripted insertion, in the goal frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// x–y plane (up = y) or space (up = z).
    pub planar: bool,
    /// The peg's parts in the peg frame (origin at its centre of mass).
    pub peg: Vec<Block>,
    /// The hole's solid parts, in the goal frame.
    pub hole: Vec<Block>,
    /// Where the peg's origin is when it has gone straight down the opening to the bottom
    /// (the goal itself, except for the L-shapes, which then slide sideways to the goal).
    pub entry: Vector3<f64>,
    /// The opening's top surface along the up axis.
    pub top: f64,
    /// How far the peg reaches below its origin, unrotated.
    pub peg_below: f64,
}

impl Geometry {
    /// The up axis: 1 (y) in the plane, 2 (z) in space.
    pub fn up(&self) -> usize {
        if self.planar { 1 } else { 2 }
    }

    /// The geometry of `kind` with hole width − peg width = `clearance` metres.
    pub fn new(kind: InsertionKind, clearance: f64) -> Self {
        let c = clearance;
        match kind {
            // A 4 cm square into a 4 cm deep slot (ours).
            InsertionKind::Box2d => square(true, [0.04, 0.04, 0.0], 0.04, c),
            // A 4 cm cube into a 4 cm deep square hole (ours).
            InsertionKind::Box3d => square(false, [0.04, 0.04, 0.04], 0.04, c),
            // A 2 cm × 2 cm × 10 cm stick into a 5 cm deep hole (ours).
            InsertionKind::PandaStick => square(false, [0.02, 0.02, 0.10], 0.05, c),
            // Stem 2 × 6 cm, foot 2 × 2 cm (ours).
            InsertionKind::Lshape2d => lshape(
                true,
                LShape {
                    stem: 0.02,
                    foot: 0.02,
                    height: 0.06,
                    foot_height: 0.02,
                    thickness: 0.0,
                },
                c,
            ),
            // Stem 3 × 3 × 8 cm, foot 3 × 3 × 3 cm (ours).
            InsertionKind::PandaLshape => lshape(
                false,
                LShape {
                    stem: 0.03,
                    foot: 0.03,
                    height: 0.08,
                    foot_height: 0.03,
                    thickness: 0.03,
                },
                c,
            ),
        }
    }
}

/// Half-width of the hole's block around the opening, and its depth below the cavity (ours).
const BLOCK_HALF_M: f64 = 0.15;
const BLOCK_FLOOR_M: f64 = 0.03;

/// The z slab of planar parts (their z extent is irrelevant; unit volume per area).
const SLAB: (f64, f64) = (-0.5, 0.5);

/// A box peg of `size` into a hole `depth` deep with `c` clearance across.
fn square(planar: bool, size: [f64; 3], depth: f64, c: f64) -> Geometry {
    let up = if planar { 1 } else { 2 };
    let mut half = Vector3::from(size) * 0.5;
    let mut cav_half = half.add_scalar(0.5 * c);
    let mut outer_half = Vector3::repeat(BLOCK_HALF_M);
    if planar {
        half.z = 0.5 * (SLAB.1 - SLAB.0);
        cav_half.z = 1.0;
        outer_half.z = half.z;
    }
    // Hole frame: the opening's top at up = 0; the peg rests on the floor at −depth.
    let mut cav_min = -cav_half;
    let mut cav_max = cav_half;
    cav_min[up] = -depth;
    cav_max[up] = 1.0; // open to the top (clamped to the block)
    let mut outer_min = -outer_half;
    let mut outer_max = outer_half;
    outer_min[up] = -depth - BLOCK_FLOOR_M;
    outer_max[up] = 0.0;
    let mut goal = Vector3::zeros();
    goal[up] = -depth + half[up];
    let hole = solid_around(
        &Block {
            min: outer_min,
            max: outer_max,
        },
        &[Block {
            min: cav_min,
            max: cav_max,
        }],
    );
    Geometry {
        planar,
        peg: vec![Block {
            min: -half,
            max: half,
        }],
        hole: hole.iter().map(|b| b.shifted(&-goal)).collect(),
        entry: Vector3::zeros(),
        top: -goal[up],
        peg_below: half[up],
    }
}

/// Sizes of an L-shaped peg: a stem with a foot at its bottom, sticking out along +x.
struct LShape {
    stem: f64,
    foot: f64,
    height: f64,
    foot_height: f64,
    /// Depth along y of the 3D L (ignored in the plane).
    thickness: f64,
}

/// An L peg into an L hole: a shaft wide enough for stem + foot, and at its bottom a pocket
/// reaching `foot` further along +x under an overhang; the goal has the foot in the pocket.
fn lshape(planar: bool, l: LShape, c: f64) -> Geometry {
    let up = if planar { 1 } else { 2 };
    let (s, f, h, hf) = (l.stem, l.foot, l.height, l.foot_height);
    // Across-axis extent of the 3D L along y (the plane's parts are unit slabs in z).
    let (t0, t1) = if planar {
        SLAB
    } else {
        (-0.5 * l.thickness, 0.5 * l.thickness)
    };
    let span = |x0: f64, x1: f64, u0: f64, u1: f64, y0: f64, y1: f64| {
        if planar {
            Block::new([x0, u0, y0], [x1, u1, y1])
        } else {
            Block::new([x0, y0, u0], [x1, y1, u1])
        }
    };
    // Peg, stem-centred: stem [−s/2, s/2] × [−h/2, h/2], foot [s/2, s/2 + f] × [−h/2, −h/2 + hf].
    let stem = span(-0.5 * s, 0.5 * s, -0.5 * h, 0.5 * h, t0, t1);
    let foot = span(0.5 * s, 0.5 * s + f, -0.5 * h, -0.5 * h + hf, t0, t1);
    let com = (stem.centre() * stem.volume() + foot.centre() * foot.volume())
        / (stem.volume() + foot.volume());
    let peg: Vec<Block> = [stem, foot].iter().map(|b| b.shifted(&-com)).collect();
    // Hole frame: shaft [−w/2, w/2] × [−h + hf + c, 0] with w = s + f + c, pocket
    // [−w/2, w/2 + f] × [−h, −h + hf + c]; across y (3D) the cavity is thickness + c wide.
    let w = s + f + c;
    let (ty0, ty1) = (t0 - 0.5 * c, t1 + 0.5 * c);
    let (cy0, cy1) = if planar { (-1.0, 1.0) } else { (ty0, ty1) };
    let shaft = span(-0.5 * w, 0.5 * w, -h + hf + c, 1.0, cy0, cy1);
    let pocket = span(-0.5 * w, 0.5 * w + f, -h, -h + hf + c, cy0, cy1);
    let (oy0, oy1) = if planar {
        SLAB
    } else {
        (-BLOCK_HALF_M, BLOCK_HALF_M)
    };
    let outer = span(
        -BLOCK_HALF_M,
        BLOCK_HALF_M,
        -h - BLOCK_FLOOR_M,
        0.0,
        oy0,
        oy1,
    );
    let hole = solid_around(&outer, &[shaft, pocket]);
    // Goal: peg on the floor, foot pushed into the pocket to c/2 from its end, i.e. the
    // stem centre at x = w/2 + f − c/2 − s/2 − f; entry: peg centred in the shaft.
    let stem_goal_x = 0.5 * w - 0.5 * c - 0.5 * s;
    let stem_entry_x = -0.5 * w + 0.5 * c + 0.5 * s;
    let mut goal = com;
    goal.x += stem_goal_x;
    goal[up] += -0.5 * h;
    let mut entry = Vector3::zeros();
    entry.x = stem_entry_x - stem_goal_x;
    Geometry {
        planar,
        peg,
        hole: hole.iter().map(|b| b.shifted(&-goal)).collect(),
        entry,
        top: -goal[up],
        peg_below: 0.5 * h + com[up],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overlaps(a: &Block, b: &Block, tol: f64) -> bool {
        (0..3).all(|i| a.min[i] + tol < b.max[i] && b.min[i] + tol < a.max[i])
    }

    fn peg_at(g: &Geometry, origin: &Vector3<f64>) -> Vec<Block> {
        g.peg.iter().map(|b| b.shifted(origin)).collect()
    }

    #[test]
    fn solid_around_a_slot_is_its_complement() {
        let outer = Block::new([-1.0, -1.0, 0.0], [1.0, 0.0, 1.0]);
        let slot = Block::new([-0.2, -0.5, -1.0], [0.2, 2.0, 2.0]);
        let solid = solid_around(&outer, &[slot]);
        let vol: f64 = solid.iter().map(Block::volume).sum();
        assert!((vol - (2.0 - 0.4 * 0.5)).abs() < 1e-12, "{vol}");
        assert!(solid.iter().all(|b| !overlaps(b, &slot, 1e-12)));
    }

    #[test]
    fn every_peg_fits_its_hole_at_the_goal_and_at_the_entry() {
        for kind in InsertionKind::ALL {
            let g = Geometry::new(kind, kind.paper_clearance_m());
            for origin in [Vector3::zeros(), g.entry] {
                for part in peg_at(&g, &origin) {
                    for wall in &g.hole {
                        assert!(
                            !overlaps(&part, wall, 1e-9),
                            "{kind:?}: peg at {origin:?} overlaps {wall:?}"
                        );
                    }
                }
            }
            // The peg rests on the floor at the goal: moving it down by a bit collides.
            let mut down = Vector3::zeros();
            down[g.up()] = -1e-4;
            assert!(
                peg_at(&g, &down)
                    .iter()
                    .any(|p| g.hole.iter().any(|w| overlaps(p, w, 0.0))),
                "{kind:?}: nothing under the peg at the goal"
            );
            // The fit is tight: 0.6 clearance sideways from the goal collides.
            let mut side = Vector3::zeros();
            side.x = kind.paper_clearance_m() * 0.6;
            assert!(
                peg_at(&g, &side)
                    .iter()
                    .any(|p| g.hole.iter().any(|w| overlaps(p, w, 0.0))),
                "{kind:?}: clearance larger than configured"
            );
        }
    }

    #[test]
    fn the_l_shape_cannot_go_straight_to_its_goal() {
        for kind in [InsertionKind::Lshape2d, InsertionKind::PandaLshape] {
            let g = Geometry::new(kind, kind.paper_clearance_m());
            assert!(g.entry.x < -0.01, "{kind:?}: entry {:?}", g.entry);
            // Straight down onto the goal x from above: blocked by the overhang.
            let mut above = Vector3::zeros();
            above[g.up()] = 0.5 * g.top;
            assert!(
                peg_at(&g, &above)
                    .iter()
                    .any(|p| g.hole.iter().any(|w| overlaps(p, w, 0.0))),
                "{kind:?}: the overhang does not block the straight path"
            );
        }
    }
}
