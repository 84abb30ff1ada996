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

use super::config::{InsertionKind, PhysicsConfig};
pub use super::solid::{Block, Mesh, solid_around, surface_around};

/// How deep an oriented box (`half` extents, centre `centre`, rotation `r`) and an
/// axis-aligned [`Block`] overlap: the smallest translation that separates them, by the
/// separating-axis test over the 15 axes of two boxes (edge pairs closer to parallel than
/// 1e-9 skipped, their axis being undefined); 0 when apart or touching. In f64 and
/// independent of the physics engine, so it can check it.
pub fn box_overlap(
    centre: &Vector3<f64>,
    r: &nalgebra::Rotation3<f64>,
    half: &Vector3<f64>,
    block: &Block,
) -> f64 {
    box_separation(centre, r, half, block).map_or(0.0, |(depth, _)| depth)
}

/// [`box_overlap`] with its direction: the depth and the unit axis along which moving the box
/// by the depth separates it from the block (pointing away from the block); `None` when
/// apart or touching.
pub fn box_separation(
    centre: &Vector3<f64>,
    r: &nalgebra::Rotation3<f64>,
    half: &Vector3<f64>,
    block: &Block,
) -> Option<(f64, Vector3<f64>)> {
    let ua: [Vector3<f64>; 3] = [0, 1, 2].map(|i| r.matrix().column(i).into_owned());
    let ub = [Vector3::x(), Vector3::y(), Vector3::z()];
    let hb = block.half();
    let d = block.centre() - centre;
    let mut best = (f64::INFINITY, Vector3::zeros());
    let mut test = |axis: Vector3<f64>| {
        let n = axis.norm();
        if n < 1e-9 {
            return true;
        }
        let axis = axis / n;
        let ra: f64 = (0..3).map(|i| half[i] * ua[i].dot(&axis).abs()).sum();
        let rb: f64 = (0..3).map(|i| hb[i] * ub[i].dot(&axis).abs()).sum();
        let along = d.dot(&axis);
        let overlap = ra + rb - along.abs();
        if overlap < best.0 {
            // Away from the block: against the centre-to-centre direction.
            best = (overlap, if along > 0.0 { -axis } else { axis });
        }
        overlap > 0.0
    };
    for a in ua.iter().chain(&ub) {
        if !test(*a) {
            return None;
        }
    }
    for a in &ua {
        for b in &ub {
            if !test(a.cross(b)) {
                return None;
            }
        }
    }
    Some(best)
}

/// Our position correction behind the engine's contacts (`physics.depenetration`): after a
/// physics step, a peg that overlaps the hole's solid by more than the slop is moved out,
/// along the separating axis of its deepest overlap (by [`box_separation`], the exact
/// measure the penetration checks use), until no overlap exceeds the slop — a few
/// Gauss–Seidel passes over the peg's and the hole's boxes, like the position iterations of
/// Box2D or PhysX. Rapier's contacts keep almost every step inside the slop; this catches
/// the rest (bench/notes/insertion.md, "No tunnelling": a tilted, spinning box's edges crossing the
/// rim's, which parry's manifolds miss).
#[derive(Debug, Clone, PartialEq)]
pub struct Depenetration {
    peg: Vec<Block>,
    hole: Vec<Block>,
    slop: f64,
    planar: bool,
    /// A lift that takes the peg's lowest point above the hole from anywhere inside it.
    lift_bound: f64,
    /// Physics steps after which it moved the peg.
    acted: u64,
}

/// Passes of [`Depenetration::push`] over the deepest overlap.
const DEPENETRATION_PASSES: usize = 8;

/// Bisections of a wedged peg's lift: to 2⁻²⁴ of the bound (~10 nm).
const LIFT_BISECTIONS: usize = 24;

impl Depenetration {
    /// The correction `physics` asks for (`physics.depenetration`), if any.
    pub fn configured(geometry: &Geometry, physics: &PhysicsConfig) -> Option<Self> {
        physics
            .depenetration
            .then(|| Self::new(geometry, physics.depenetration_slop_m))
    }

    /// The correction for `geometry`, leaving overlaps up to `slop_m` to the engine.
    pub fn new(geometry: &Geometry, slop_m: f64) -> Self {
        let up = if geometry.planar { 1 } else { 2 };
        let bottom = geometry
            .hole
            .iter()
            .map(|b| b.min[up])
            .fold(f64::INFINITY, f64::min);
        Self {
            peg: geometry.peg.clone(),
            hole: geometry.hole.clone(),
            slop: slop_m,
            planar: geometry.planar,
            lift_bound: (geometry.top - bottom).abs() + 2.0 * geometry.peg_radius(),
            acted: 0,
        }
    }

    /// Physics steps after which the peg was moved ([`moved_to`](Self::moved_to) or
    /// [`count`](Self::count)).
    pub fn acted(&self) -> u64 {
        self.acted
    }

    /// Counts one physics step after which the peg was moved.
    pub fn count(&mut self) {
        self.acted += 1;
    }

    /// Where a free peg at (`p`, `r`) goes after the correction, counted; `None` when it is
    /// within the slop.
    pub fn moved_to(
        &mut self,
        p: &Vector3<f64>,
        r: &nalgebra::Rotation3<f64>,
    ) -> Option<Vector3<f64>> {
        let push = self.push(p, r)?;
        self.count();
        Some(p + push)
    }

    /// The deepest overlap of the peg at (`p`, `r`) with the hole: depth and the direction
    /// out of it.
    fn deepest(&self, p: &Vector3<f64>, r: &nalgebra::Rotation3<f64>) -> (f64, Vector3<f64>) {
        let mut deepest = (0.0, Vector3::zeros());
        for part in &self.peg {
            let centre = r * part.centre() + p;
            for wall in &self.hole {
                if let Some((d, n)) = box_separation(&centre, r, &part.half(), wall)
                    && d > deepest.0
                {
                    deepest = (d, n);
                }
            }
        }
        deepest
    }

    /// The translation that moves the peg at (`p`, `r`) out of the hole to within the slop
    /// (in the plane for the planar tasks); `None` when it is within the slop already.
    ///
    /// A peg wedged across the opening (tilted, touching both sides) has no sideways way
    /// out: the passes then push it back and forth between the walls, so after
    /// [`DEPENETRATION_PASSES`] the push is instead the smallest lift along the up axis that
    /// clears every wall (by bisection; above the hole's top nothing is in the way).
    pub fn push(&self, p: &Vector3<f64>, r: &nalgebra::Rotation3<f64>) -> Option<Vector3<f64>> {
        let mut push = Vector3::zeros();
        for _ in 0..DEPENETRATION_PASSES {
            let (depth, mut n) = self.deepest(&(p + push), r);
            if depth <= self.slop {
                return (push != Vector3::zeros()).then_some(push);
            }
            if self.planar {
                n.z = 0.0;
                let norm = n.norm();
                if norm < 1e-9 {
                    break;
                }
                n /= norm;
            }
            push += (depth - self.slop) * n;
        }
        if self.deepest(&(p + push), r).0 <= self.slop {
            return Some(push);
        }
        let mut up = Vector3::zeros();
        up[if self.planar { 1 } else { 2 }] = 1.0;
        let clear = |h: f64| self.deepest(&(p + h * up), r).0 <= self.slop;
        let mut hi = self.lift_bound;
        if !clear(hi) {
            return Some(hi * up);
        }
        let mut lo = 0.0;
        for _ in 0..LIFT_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if clear(mid) { hi = mid } else { lo = mid }
        }
        Some(hi * up)
    }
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
    /// The hole's surface, in the goal frame (what the 3D physics collides with).
    pub hole_mesh: Mesh,
    /// Where the peg's origin is when it has gone straight down the opening to the bottom
    /// (the goal itself, except for the L-shapes, which then slide sideways to the goal).
    pub entry: Vector3<f64>,
    /// The opening's top surface along the up axis.
    pub top: f64,
    /// How far the peg reaches below its origin, unrotated.
    pub peg_below: f64,
}

impl Geometry {
    /// The distance of the peg's farthest point from its origin (in the plane: within it).
    pub fn peg_radius(&self) -> f64 {
        self.peg
            .iter()
            .flat_map(|b| [b.min, b.max])
            .map(|c| {
                if self.planar {
                    c.x.hypot(c.y)
                } else {
                    c.norm()
                }
            })
            .fold(0.0, f64::max)
    }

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
    let outer = Block {
        min: outer_min,
        max: outer_max,
    };
    let cavity = Block {
        min: cav_min,
        max: cav_max,
    };
    let (hole, hole_mesh) = hole_in_goal_frame(planar, &outer, &[cavity], &goal);
    Geometry {
        planar,
        peg: vec![Block {
            min: -half,
            max: half,
        }],
        hole,
        hole_mesh,
        entry: Vector3::zeros(),
        top: -goal[up],
        peg_below: half[up],
    }
}

/// The hole's boxes and surface, moved from the hole frame into the goal frame.
fn hole_in_goal_frame(
    planar: bool,
    outer: &Block,
    cavities: &[Block],
    goal: &Vector3<f64>,
) -> (Vec<Block>, Mesh) {
    let hole = solid_around(outer, cavities, planar)
        .iter()
        .map(|b| b.shifted(&-goal))
        .collect();
    let mut mesh = surface_around(outer, cavities);
    for v in &mut mesh.vertices {
        *v -= goal;
    }
    (hole, mesh)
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

    // Goal: peg on the floor, foot pushed into the pocket to c/2 from its end, i.e. the
    // stem centre at x = w/2 + f − c/2 − s/2 − f; entry: peg centred in the shaft.
    let stem_goal_x = 0.5 * w - 0.5 * c - 0.5 * s;
    let stem_entry_x = -0.5 * w + 0.5 * c + 0.5 * s;
    let mut goal = com;
    goal.x += stem_goal_x;
    goal[up] += -0.5 * h;
    let mut entry = Vector3::zeros();
    entry.x = stem_entry_x - stem_goal_x;
    let (hole, hole_mesh) = hole_in_goal_frame(planar, &outer, &[shaft, pocket], &goal);
    Geometry {
        planar,
        peg,
        hole,
        hole_mesh,
        entry,
        top: -goal[up],
        peg_below: 0.5 * h + com[up],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::{InsertionConfig, Region};

    fn overlaps(a: &Block, b: &Block, tol: f64) -> bool {
        (0..3).all(|i| a.min[i] + tol < b.max[i] && b.min[i] + tol < a.max[i])
    }

    fn peg_at(g: &Geometry, origin: &Vector3<f64>) -> Vec<Block> {
        g.peg.iter().map(|b| b.shifted(origin)).collect()
    }

    #[test]
    fn box_overlap_is_the_separating_distance() {
        let block = Block::new([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        let half = Vector3::new(0.1, 0.1, 0.1);
        let id = nalgebra::Rotation3::identity();
        // 3 cm into the top face.
        let d = box_overlap(&Vector3::new(0.5, 0.5, 1.07), &id, &half, &block);
        assert!((d - 0.03).abs() < 1e-12, "{d}");
        assert_eq!(
            box_overlap(&Vector3::new(0.5, 0.5, 1.2), &id, &half, &block),
            0.0
        );
        // Edge-on at 45° over the top: the lowest edge 1 cm deep.
        let r =
            nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_4);
        let c = Vector3::new(0.5, 0.5, 1.0 + 0.1 * 2f64.sqrt() - 0.01);
        let d = box_overlap(&c, &r, &half, &block);
        assert!((d - 0.01).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_separation_points_out_of_the_block_and_its_push_clears_it() {
        let block = Block::new([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        let half = Vector3::new(0.1, 0.1, 0.1);
        let id = nalgebra::Rotation3::identity();
        let (d, n) = box_separation(&Vector3::new(0.5, 0.5, 1.07), &id, &half, &block).unwrap();
        assert!(
            (d - 0.03).abs() < 1e-12 && (n - Vector3::z()).norm() < 1e-12,
            "{d} {n}"
        );
        let (d, n) = box_separation(&Vector3::new(-0.08, 0.5, 0.5), &id, &half, &block).unwrap();
        assert!(
            (d - 0.02).abs() < 1e-12 && (n + Vector3::x()).norm() < 1e-12,
            "{d} {n}"
        );
        // Edge-on at 45°, 1 cm deep: moving along the axis by the depth leaves it touching.
        let r = nalgebra::Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(1.0, 1.0, 0.3)),
            0.7,
        );
        let c = Vector3::new(0.93, 0.95, 1.05);
        let (d, n) = box_separation(&c, &r, &half, &block).unwrap();
        assert!(box_overlap(&(c + d * n), &r, &half, &block) < 1e-9);
        assert!(box_overlap(&(c + 0.5 * d * n), &r, &half, &block) > 0.4 * d);
    }

    #[test]
    fn depenetration_leaves_the_peg_within_the_slop_of_every_wall() {
        for kind in [
            InsertionKind::Box2d,
            InsertionKind::Box3d,
            InsertionKind::PandaLshape,
        ] {
            let clearance = InsertionConfig::new(kind, Region::T).clearance();
            let g = Geometry::new(kind, clearance);
            let fix = Depenetration::new(&g, 3e-4);
            let up = if g.planar { 1 } else { 2 };
            let depth = |p: &Vector3<f64>, r: &nalgebra::Rotation3<f64>| {
                let mut deepest = 0.0f64;
                for part in &g.peg {
                    for wall in &g.hole {
                        deepest = deepest.max(box_overlap(
                            &(r * part.centre() + p),
                            r,
                            &part.half(),
                            wall,
                        ));
                    }
                }
                deepest
            };
            // Tilted and sunk into the rim beside the opening: 2 mm past the clearance, 5 mm low.
            let axis = if g.planar {
                Vector3::z_axis()
            } else {
                nalgebra::Unit::new_normalize(Vector3::new(1.0, 0.5, 0.0))
            };
            let r = nalgebra::Rotation3::from_axis_angle(&axis, 0.05);
            let mut p = g.entry;
            p[0] += clearance + 0.002;
            p[up] = g.top + g.peg_below - 0.005;
            assert!(depth(&p, &r) > 1e-3, "{kind:?}: the start must overlap");
            let push = fix
                .push(&p, &r)
                .expect("an overlap beyond the slop is pushed");
            assert!(
                depth(&(p + push), &r) <= 3e-4 + 1e-9,
                "{kind:?}: {}",
                depth(&(p + push), &r)
            );
            assert!(push.norm() < 0.01, "{kind:?}: a small correction, {push:?}");
            if g.planar {
                assert_eq!(push.z, 0.0);
            }
            // Within the slop already: nothing.
            assert_eq!(
                fix.push(
                    &(g.entry + Vector3::new(0.0, 0.0, 0.0)),
                    &nalgebra::Rotation3::identity()
                ),
                None
            );
        }
    }

    #[test]
    fn each_wall_of_the_planar_l_hole_is_one_box() {
        let g = Geometry::new(InsertionKind::Lshape2d, 0.001);
        // Floor, the left wall from the floor to the top, the overhang's column and the
        // column beside the pocket.
        assert_eq!(g.hole.len(), 4, "{:?}", g.hole);
        let left = g
            .hole
            .iter()
            .min_by(|a, b| a.max.x.total_cmp(&b.max.x))
            .unwrap();
        let floor = g
            .hole
            .iter()
            .min_by(|a, b| a.min.y.total_cmp(&b.min.y))
            .unwrap();
        assert_eq!(left.min.y, floor.max.y, "the left wall starts at the floor");
        assert_eq!(left.max.y, g.top, "and ends at the opening");
        // The 3D holes keep their rows apart: their hulls are the ones every 3D result used.
        for (kind, boxes) in [
            (InsertionKind::Box3d, 7),
            (InsertionKind::PandaStick, 7),
            (InsertionKind::PandaLshape, 11),
        ] {
            let g = Geometry::new(kind, kind.paper_clearance_m());
            assert_eq!(g.hole.len(), boxes, "{kind:?}");
        }
    }

    #[test]
    fn the_surface_is_closed_outward_and_encloses_the_solid() {
        for kind in InsertionKind::ALL {
            let g = Geometry::new(kind, kind.paper_clearance_m());
            let m = &g.hole_mesh;
            // Closed: every directed edge appears once and its reverse once.
            let mut edges = std::collections::HashMap::new();
            for t in &m.triangles {
                for e in 0..3 {
                    *edges.entry((t[e], t[(e + 1) % 3])).or_insert(0) += 1;
                }
            }
            for (&(a, b), &count) in &edges {
                assert_eq!(count, 1, "{kind:?}: edge {a}-{b} used {count} times");
                assert_eq!(edges.get(&(b, a)), Some(&1), "{kind:?}: edge {a}-{b} open");
            }
            // Outward and enclosing: the divergence theorem gives the solid's volume.
            let volume: f64 = m
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                    a.dot(&b.cross(&c)) / 6.0
                })
                .sum();
            let boxes: f64 = g.hole.iter().map(Block::volume).sum();
            assert!(
                (volume - boxes).abs() < 1e-9 * boxes,
                "{kind:?}: {volume} vs {boxes}"
            );
        }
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
