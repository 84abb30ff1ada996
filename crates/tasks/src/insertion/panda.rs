//! Franka Emika Panda kinematics: the groundwork of the PandaStick and PandaLShape tasks
//! (seed 002 §4.1; the arm's multibody dynamics and operational-space control come next).
//!
//! Sources: the Denavit–Hartenberg parameters (Craig's modified convention,
//! T_i = Rot_x(α_{i−1})·Trans_x(a_{i−1})·Rot_z(θ_i)·Trans_z(d_i)) and the joint position and
//! velocity limits are Franka's published robot parameters ("Robot and interface
//! specifications" / "Control parameters" of the Franka Control Interface documentation,
//! frankaemika.github.io/docs). The geometric Jacobian follows from the chain: column i is
//! (z_i × (p_flange − p_i), z_i) in the base frame.

use nalgebra::{Isometry3, Matrix6x1, SMatrix, Translation3, UnitQuaternion, Vector3};

/// Revolute joints.
pub const DOF: usize = 7;

/// (a_{i−1}, d_i, α_{i−1}) per joint, then the flange (metres, radians).
pub const DH: [(f64, f64, f64); DOF + 1] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.316, std::f64::consts::FRAC_PI_2),
    (0.0825, 0.0, std::f64::consts::FRAC_PI_2),
    (-0.0825, 0.384, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.0, std::f64::consts::FRAC_PI_2),
    (0.088, 0.0, std::f64::consts::FRAC_PI_2),
    // Flange: 0.107 m along joint 7's axis.
    (0.0, 0.107, 0.0),
];

/// Joint position limits, radians (lower, upper).
pub const Q_LIMITS: [(f64, f64); DOF] = [
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
];

/// Joint velocity limits, rad/s.
pub const QDOT_LIMITS: [f64; DOF] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];

/// The usual "ready" pose (franka_ros, libfranka examples): [0, −π/4, 0, −3π/4, 0, π/2, π/4].
pub const Q_HOME: [f64; DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// One modified-DH link transform.
fn link(a: f64, d: f64, alpha: f64, theta: f64) -> Isometry3<f64> {
    let rx = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha),
    );
    let tx = Isometry3::translation(a, 0.0, 0.0);
    let rz = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta),
    );
    let tz = Isometry3::translation(0.0, 0.0, d);
    rx * tx * rz * tz
}

/// The frames of joints 1..7 (their z axes are the joint axes) and of the flange, in the
/// base frame.
pub fn frames(q: &[f64; DOF]) -> [Isometry3<f64>; DOF + 1] {
    let mut out = [Isometry3::identity(); DOF + 1];
    let mut t = Isometry3::identity();
    for (i, &(a, d, alpha)) in DH.iter().enumerate() {
        let theta = if i < DOF { q[i] } else { 0.0 };
        t *= link(a, d, alpha, theta);
        out[i] = t;
    }
    out
}

/// The flange pose in the base frame.
pub fn forward(q: &[f64; DOF]) -> Isometry3<f64> {
    frames(q)[DOF]
}

/// The flange's geometric Jacobian (6 × 7: linear velocity over angular velocity, base frame).
pub fn jacobian(q: &[f64; DOF]) -> SMatrix<f64, 6, DOF> {
    let f = frames(q);
    let p = f[DOF].translation.vector;
    let mut j = SMatrix::<f64, 6, DOF>::zeros();
    for (i, frame) in f.iter().take(DOF).enumerate() {
        let z = frame.rotation * Vector3::z();
        let lin = z.cross(&(p - frame.translation.vector));
        j.set_column(i, &Matrix6x1::new(lin.x, lin.y, lin.z, z.x, z.y, z.z));
    }
    j
}

/// Whether every joint is within its limits.
pub fn within_limits(q: &[f64; DOF]) -> bool {
    q.iter()
        .zip(&Q_LIMITS)
        .all(|(&v, &(lo, hi))| (lo..=hi).contains(&v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::pose::log_so3;

    #[test]
    fn the_flange_at_zero_is_where_franka_puts_it() {
        // All joints at 0: the flange 88 mm ahead of the base axis, 926 mm up, pointing down.
        let t = forward(&[0.0; DOF]);
        let p = t.translation.vector;
        assert!(
            (p - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-12,
            "{p:?}"
        );
        let down = t.rotation * Vector3::z();
        assert!((down + Vector3::z()).norm() < 1e-12, "{down:?}");
    }

    #[test]
    fn the_flange_at_home_points_down_over_the_table() {
        // The ready pose puts the flange at (0.307, 0, 0.590) pointing down (with the Franka
        // hand the end effector is 0.1034 m lower, at z ≈ 0.487, as libfranka reports).
        let t = forward(&Q_HOME);
        let p = t.translation.vector;
        assert!(
            (p - Vector3::new(0.30689, 0.0, 0.59028)).norm() < 1e-5,
            "{p:?}"
        );
        assert!((t.rotation * Vector3::z() + Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn home_is_within_the_limits_and_zero_is_not() {
        assert!(within_limits(&Q_HOME));
        // Joint 4 must stay bent: q4 = 0 is outside [−3.0718, −0.0698].
        assert!(!within_limits(&[0.0; DOF]));
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
        let j = jacobian(&q);
        let t0 = forward(&q);
        let eps = 1e-7;
        for i in 0..DOF {
            let mut dq = q;
            dq[i] += eps;
            let t1 = forward(&dq);
            let v = (t1.translation.vector - t0.translation.vector) / eps;
            let w = log_so3(&(t1.rotation * t0.rotation.inverse()).to_rotation_matrix()) / eps;
            for r in 0..3 {
                assert!(
                    (j[(r, i)] - v[r]).abs() < 1e-5,
                    "J[{r},{i}] {} vs {}",
                    j[(r, i)],
                    v[r]
                );
                assert!((j[(3 + r, i)] - w[r]).abs() < 1e-5, "J[{},{i}]", 3 + r);
            }
        }
    }
}
