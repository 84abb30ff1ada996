//! Axis-aligned boxes, and the solid of a box minus cavities as boxes ([`solid_around`]) or
//! as one closed surface ([`surface_around`]): what the holes of [`super::geometry`] are
//! built from.

use std::collections::HashMap;

use nalgebra::Vector3;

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

    /// The eight corners (bit 0: x, bit 1: y, bit 2: z at max).
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        std::array::from_fn(|k| {
            Vector3::new(
                if k & 1 == 0 { self.min.x } else { self.max.x },
                if k & 2 == 0 { self.min.y } else { self.max.y },
                if k & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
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

/// The grid of every face coordinate of `outer` and `cavities`, each cell solid or not.
struct Grid {
    cuts: [Vec<f64>; 3],
    solid: Vec<bool>,
}

impl Grid {
    fn new(outer: &Block, cavities: &[Block]) -> Self {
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
        let cuts = [cuts(0), cuts(1), cuts(2)];
        let n = [cuts[0].len() - 1, cuts[1].len() - 1, cuts[2].len() - 1];
        let mut solid = Vec::with_capacity(n[0] * n[1] * n[2]);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let mid = Vector3::new(
                        0.5 * (cuts[0][i] + cuts[0][i + 1]),
                        0.5 * (cuts[1][j] + cuts[1][j + 1]),
                        0.5 * (cuts[2][k] + cuts[2][k + 1]),
                    );
                    solid.push(!cavities.iter().any(|c| c.contains_point(&mid)));
                }
            }
        }
        Self { cuts, solid }
    }

    fn cells(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.cuts[a].len() - 1)
    }

    fn is_solid(&self, c: [i64; 3]) -> bool {
        let n = self.cells();
        if (0..3).any(|a| c[a] < 0 || c[a] >= n[a] as i64) {
            return false;
        }
        let [i, j, k] = c.map(|v| v as usize);
        self.solid[(k * n[1] + j) * n[0] + i]
    }
}

/// The solid of `outer` minus the union of `cavities`, as boxes: the grid of every face
/// coordinate, cells outside all cavities kept, runs along x merged; with `merge_rows`, runs
/// of the same x extent in consecutive rows along y also become one box, so that each wall
/// beside a planar cavity is one box with no seam a sliding peg can catch on (bench/notes/insertion.md,
/// "PyBullet, the paper's engine, locks the same way"). The 3D tasks keep the rows apart:
/// their hulls and every 3D result were measured that way.
pub fn solid_around(outer: &Block, cavities: &[Block], merge_rows: bool) -> Vec<Block> {
    let grid = Grid::new(outer, cavities);
    let [nx, ny, nz] = grid.cells();
    let [xs, ys, zs] = &grid.cuts;
    let mut out: Vec<Block> = Vec::new();
    for k in 0..nz {
        // The previous row's runs by their x cells, as indices into `out`.
        let mut below: HashMap<(usize, usize), usize> = HashMap::new();
        for j in 0..ny {
            let mut row = HashMap::new();
            let mut run: Option<usize> = None;
            for i in 0..=nx {
                let solid = i < nx && grid.is_solid([i as i64, j as i64, k as i64]);
                match (solid, run) {
                    (true, None) => run = Some(i),
                    (false, Some(start)) => {
                        let index = match below.get(&(start, i)).filter(|_| merge_rows) {
                            Some(&b) => {
                                out[b].max.y = ys[j + 1];
                                b
                            }
                            None => {
                                out.push(Block::new(
                                    [xs[start], ys[j], zs[k]],
                                    [xs[i], ys[j + 1], zs[k + 1]],
                                ));
                                out.len() - 1
                            }
                        };
                        row.insert((start, i), index);
                        run = None;
                    }
                    _ => {}
                }
            }
            below = row;
        }
    }
    out
}

/// A closed triangle mesh: vertices and counter-clockwise (outward) triangles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Vertices, metres.
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// The boundary surface of [`solid_around`]'s solid, as one watertight mesh on the same grid
/// (every face between a solid cell and a non-solid one, split in two triangles). One mesh
/// instead of touching boxes: a box sliding over the seam between two boxes can take a
/// contact normal from the neighbour's side face and be driven into the solid (rapier's
/// internal-edge problem); the mesh's internal edges are handled by rapier
/// (`FIX_INTERNAL_EDGES`).
pub fn surface_around(outer: &Block, cavities: &[Block]) -> Mesh {
    let grid = Grid::new(outer, cavities);
    let n = grid.cells();
    let mut ids = HashMap::new();
    let mut mesh = Mesh::default();
    let mut vertex = |p: [usize; 3], mesh: &mut Mesh| -> u32 {
        *ids.entry(p).or_insert_with(|| {
            mesh.vertices.push(Vector3::new(
                grid.cuts[0][p[0]],
                grid.cuts[1][p[1]],
                grid.cuts[2][p[2]],
            ));
            (mesh.vertices.len() - 1) as u32
        })
    };
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let c = [i, j, k];
                if !grid.is_solid(c.map(|v| v as i64)) {
                    continue;
                }
                for a in 0..3 {
                    let (b, d) = ((a + 1) % 3, (a + 2) % 3);
                    for side in [0usize, 1] {
                        let mut nb = c.map(|v| v as i64);
                        nb[a] += if side == 1 { 1 } else { -1 };
                        if grid.is_solid(nb) {
                            continue;
                        }
                        // The face's corners, counter-clockwise about +e_a (e_b × e_d = e_a).
                        let corner = |ub: usize, ud: usize| {
                            let mut p = c;
                            p[a] += side;
                            p[b] += ub;
                            p[d] += ud;
                            p
                        };
                        let mut q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                        if side == 0 {
                            q.reverse();
                        }
                        let v = q.map(|p| vertex(p, &mut mesh));
                        mesh.triangles.push([v[0], v[1], v[2]]);
                        mesh.triangles.push([v[0], v[2], v[3]]);
                    }
                }
            }
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overlaps(a: &Block, b: &Block, tol: f64) -> bool {
        (0..3).all(|i| a.min[i] + tol < b.max[i] && b.min[i] + tol < a.max[i])
    }

    #[test]
    fn solid_around_a_slot_is_its_complement() {
        let outer = Block::new([-1.0, -1.0, 0.0], [1.0, 0.0, 1.0]);
        let slot = Block::new([-0.2, -0.5, -1.0], [0.2, 2.0, 2.0]);
        let solid = solid_around(&outer, &[slot], false);
        let vol: f64 = solid.iter().map(Block::volume).sum();
        assert!((vol - (2.0 - 0.4 * 0.5)).abs() < 1e-12, "{vol}");
        assert!(solid.iter().all(|b| !overlaps(b, &slot, 1e-12)));
    }
}
