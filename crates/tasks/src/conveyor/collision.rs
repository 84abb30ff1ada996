//! Collision tests between parcels. Rotated rectangles go through parry's SAT test (rapier's
//! re-export, no second copy of parry); the kinematic sorting model, whose parcels never
//! rotate, uses the closed-form axis-aligned test it needs millions of times a second.

use rapier2d::parry::math::{Pose, Vector};
use rapier2d::parry::query::intersection_test;
use rapier2d::parry::shape::Cuboid;

use super::parcel::Parcel;

/// Whether two (possibly rotated) parcels' rectangles overlap with positive area.
pub fn parcels_intersect(a: &Parcel, b: &Parcel) -> bool {
    let shape = |p: &Parcel| Cuboid::new(Vector::new(0.5 * p.size_x_m, 0.5 * p.size_y_m));
    let pose = |p: &Parcel| Pose::new(Vector::new(p.x_m, p.y_m), p.angle_rad);
    intersection_test(&pose(a), &shape(a), &pose(b), &shape(b))
        .map(|r| r.intersecting)
        .unwrap_or(false)
}

/// Lateral overlap of two axis-aligned rectangles, as the kinematic sorting model defines it
/// (seed 001 §3.3: "lateral collisions ... resolved; frontal overlap allowed").
///
/// Two rectangles that intersect overlap *frontally* when they are one behind the other along
/// the travel axis y (the overlap is shallower in y than in x) and *laterally* when they are
/// side by side (the overlap is at most as deep in x as in y). Returns the x-penetration depth
/// of a lateral overlap, `None` otherwise. Our formalisation of the paper's words.
#[inline]
pub fn aabb_lateral_overlap(
    (ax, ay, ahx, ahy): (f32, f32, f32, f32),
    (bx, by, bhx, bhy): (f32, f32, f32, f32),
) -> Option<f32> {
    /// Below a micrometre rectangles are touching, not overlapping (float slack).
    const TOUCH_M: f32 = 1e-6;
    let pen_x = ahx + bhx - (ax - bx).abs();
    let pen_y = ahy + bhy - (ay - by).abs();
    (pen_x > TOUCH_M && pen_y > TOUCH_M && pen_x <= pen_y).then_some(pen_x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conveyor::ParcelKind;

    fn parcel(x: f32, y: f32, sx: f32, sy: f32, angle: f32) -> Parcel {
        Parcel {
            id: 0,
            kind: ParcelKind::Box,
            size_x_m: sx,
            size_y_m: sy,
            mass_kg: 1.0,
            friction: 0.5,
            x_m: x,
            y_m: y,
            angle_rad: angle,
            vx_mps: 0.0,
            vy_mps: 0.0,
            omega_radps: 0.0,
        }
    }

    #[test]
    fn rotation_changes_the_answer() {
        let a = parcel(0.0, 0.0, 0.4, 0.1, 0.0);
        let b = parcel(0.0, 0.2, 0.1, 0.1, 0.0);
        assert!(!parcels_intersect(&a, &b));
        let a_rot = parcel(0.0, 0.0, 0.4, 0.1, std::f32::consts::FRAC_PI_2);
        assert!(parcels_intersect(&a_rot, &b));
    }

    #[test]
    fn lateral_versus_frontal() {
        // Side by side, 1 cm into each other in x: lateral.
        let side = aabb_lateral_overlap((0.0, 0.0, 0.1, 0.1), (0.19, 0.0, 0.1, 0.1));
        assert!((side.unwrap() - 0.01).abs() < 1e-6);
        // One behind the other, 1 cm into each other in y: frontal, allowed.
        assert_eq!(
            aabb_lateral_overlap((0.0, 0.0, 0.1, 0.1), (0.0, 0.19, 0.1, 0.1)),
            None
        );
        // Apart.
        assert_eq!(
            aabb_lateral_overlap((0.0, 0.0, 0.1, 0.1), (0.5, 0.0, 0.1, 0.1)),
            None
        );
    }
}
