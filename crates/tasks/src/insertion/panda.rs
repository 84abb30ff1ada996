//! Franka Emika Panda kinematics and dynamics: the model behind the PandaStick and
//! PandaLShape tasks (seed 002 §4.1) and their operational-space controller (§3.1.1).
//!
//! Sources of every number:
//! - the Denavit–Hartenberg parameters (Craig's modified convention,
//!   T_i = Rot_x(α_{i−1})·Trans_x(a_{i−1})·Rot_z(θ_i)·Trans_z(d_i)), the joint position and
//!   torque limits are Franka's published robot parameters
//!   ("Control parameters" / "Limits for Panda" of the Franka Control Interface
//!   documentation, frankaemika.github.io/docs). The joint velocity limits are not modelled:
//!   the reward's ‖q̇‖² term (§4.1.3) is what discourages fast joints;
//! - the link masses, centres of mass and inertia tensors ([`LINKS`]) are those of MuJoCo
//!   Menagerie's `franka_emika_panda/panda.xml` (google-deepmind/mujoco_menagerie), given in
//!   the same link frames as the DH frames here (its body offsets are the DH offsets; the
//!   tests check it). Franka publishes no inertias; these are the values most simulators
//!   share. The hand is not modelled: the peg is fixed to the flange (seed 002 §4.1: "an
//!   attached peg");
//! - the collision shapes ([`CAPSULES`]) are ours: one or two capsules per link around the
//!   segment between its joints, radii from the arm's outer dimensions (≈ 6–9 cm tubes).
//!
//! The geometric Jacobian of a point p on link k has columns (z_i × (p − p_i), z_i) for the
//! joints i ≤ k, in the base frame; the joint-space mass matrix is
//! M(q) = Σ_k m_k·J_{v,k}ᵀ·J_{v,k} + J_{ω,k}ᵀ·R_k·I_k·R_kᵀ·J_{ω,k} over the links' centres of
//! mass (Siciliano et al., Robotics, eq. 7.32).

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Matrix6x1, Point3, SMatrix, SVector, Translation3, UnitQuaternion,
    Vector3, Vector6,
};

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

/// Joint torque limits, N·m ("Limits for Panda": τ_max).
pub const TAU_LIMITS: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// A rigid body's mass properties in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, kg·m²: [ixx, iyy, izz, ixy, ixz, iyz].
    pub inertia: [f64; 6],
}

impl Inertial {
    /// The inertia tensor about the centre of mass.
    pub fn tensor(&self) -> Matrix3<f64> {
        let [xx, yy, zz, xy, xz, yz] = self.inertia;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    /// The centre of mass.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::from(self.com)
    }

    /// From a mass, a centre of mass and a (symmetric) inertia tensor about it.
    pub fn from_tensor(mass: f64, com: &Vector3<f64>, t: &Matrix3<f64>) -> Inertial {
        Inertial {
            mass,
            com: [com.x, com.y, com.z],
            inertia: [
                t[(0, 0)],
                t[(1, 1)],
                t[(2, 2)],
                t[(0, 1)],
                t[(0, 2)],
                t[(1, 2)],
            ],
        }
    }

    /// The union of two bodies fixed to one another, in the same frame (parallel-axis
    /// theorem).
    pub fn combined(&self, other: &Inertial) -> Inertial {
        let m = self.mass + other.mass;
        let c = (self.mass * self.centre() + other.mass * other.centre()) / m;
        let shifted = |b: &Inertial| {
            let d = b.centre() - c;
            b.tensor() + b.mass * (d.norm_squared() * Matrix3::identity() - d * d.transpose())
        };
        Inertial::from_tensor(m, &c, &(shifted(self) + shifted(other)))
    }
}

/// Links 1–7 in their DH frames (MuJoCo Menagerie `panda.xml`, see the module docs).
pub const LINKS: [Inertial; DOF] = [
    Inertial {
        mass: 4.970684,
        com: [3.875e-3, 2.081e-3, -4.762e-2],
        inertia: [0.70337, 0.70661, 9.117e-3, -1.39e-4, 6.772e-3, 1.9169e-2],
    },
    Inertial {
        mass: 0.646926,
        com: [-3.141e-3, -2.872e-2, 3.495e-3],
        inertia: [7.962e-3, 2.811e-2, 2.5995e-2, -3.925e-3, 1.0254e-2, 7.04e-4],
    },
    Inertial {
        mass: 3.228604,
        com: [2.7518e-2, 3.9252e-2, -6.6502e-2],
        inertia: [
            3.7242e-2, 3.6155e-2, 1.083e-2, -4.761e-3, -1.1396e-2, -1.2805e-2,
        ],
    },
    Inertial {
        mass: 3.587895,
        com: [-5.317e-2, 1.04419e-1, 2.7454e-2],
        inertia: [
            2.5853e-2, 1.9552e-2, 2.8323e-2, 7.796e-3, -1.332e-3, 8.641e-3,
        ],
    },
    Inertial {
        mass: 1.225946,
        com: [-1.1953e-2, 4.1065e-2, -3.8437e-2],
        inertia: [
            3.5549e-2, 2.9474e-2, 8.627e-3, -2.117e-3, -4.037e-3, 2.29e-4,
        ],
    },
    Inertial {
        mass: 1.666555,
        com: [6.0149e-2, -1.4117e-2, -1.0517e-2],
        inertia: [1.964e-3, 4.354e-3, 5.433e-3, 1.09e-4, -1.158e-3, 3.41e-4],
    },
    Inertial {
        mass: 0.735522,
        com: [1.0517e-2, -4.252e-3, 6.1597e-2],
        inertia: [
            1.2516e-2, 1.0027e-2, 4.815e-3, -4.28e-4, -1.196e-3, -7.41e-4,
        ],
    },
];

/// A capsule: segment end points (m, in its link's frame) and radius.
pub type Capsule = ([f64; 3], [f64; 3], f64);

/// Collision capsules of links 0 (the fixed base) to 7, in their DH frames (ours, see the
/// module docs): base, shoulder column, upper arm, elbow (two), forearm, wrist, flange.
pub const CAPSULES: [(usize, Capsule); 9] = [
    (0, ([-0.04, 0.0, 0.05], [0.0, 0.0, 0.15], 0.09)),
    (1, ([0.0, 0.0, -0.19], [0.0, 0.0, -0.02], 0.07)),
    (2, ([0.0, 0.0, 0.0], [0.0, -0.2, 0.0], 0.07)),
    (3, ([0.0, 0.0, -0.1], [0.0, 0.0, 0.0], 0.065)),
    (3, ([0.0, 0.0, 0.0], [0.0825, 0.0, 0.0], 0.065)),
    (4, ([0.0, 0.0, 0.0], [-0.0825, 0.12, 0.0], 0.065)),
    (5, ([0.0, 0.0, -0.25], [0.0, 0.0, -0.02], 0.055)),
    (6, ([0.0, 0.0, 0.0], [0.088, 0.0, 0.0], 0.05)),
    (7, ([0.0, 0.0, 0.0], [0.0, 0.0, 0.05], 0.045)),
];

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
pub fn link(a: f64, d: f64, alpha: f64, theta: f64) -> Isometry3<f64> {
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

/// The flange in link 7's frame (0.107 m along joint 7's axis).
pub fn flange() -> Isometry3<f64> {
    let (a, d, alpha) = DH[DOF];
    link(a, d, alpha, 0.0)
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

/// The geometric Jacobian (6 × 7, base frame) of the point `point` fixed to link `k`
/// (1–7) for the joint frames `f` ([`frames`]): joints beyond `k` do not move it.
pub fn point_jacobian(
    f: &[Isometry3<f64>; DOF + 1],
    k: usize,
    point: &Vector3<f64>,
) -> SMatrix<f64, 6, DOF> {
    let mut j = SMatrix::<f64, 6, DOF>::zeros();
    for (i, frame) in f.iter().take(k).enumerate() {
        let z = frame.rotation * Vector3::z();
        let lin = z.cross(&(point - frame.translation.vector));
        j.set_column(i, &Matrix6x1::new(lin.x, lin.y, lin.z, z.x, z.y, z.z));
    }
    j
}

/// Links 1–7 with `payload` (in link 7's frame) fixed to link 7.
pub fn links_with(payload: Option<&Inertial>) -> [Inertial; DOF] {
    let mut links = LINKS;
    if let Some(p) = payload {
        links[DOF - 1] = links[DOF - 1].combined(p);
    }
    links
}

/// The joint-space mass matrix M(q) of `links` at the joint frames `f` ([`frames`];
/// Siciliano et al. eq. 7.32).
pub fn mass_matrix(
    f: &[Isometry3<f64>; DOF + 1],
    links: &[Inertial; DOF],
) -> SMatrix<f64, DOF, DOF> {
    let mut m = SMatrix::<f64, DOF, DOF>::zeros();
    for (k, body) in links.iter().enumerate() {
        let frame = &f[k];
        let com = frame.transform_point(&Point3::from(body.centre())).coords;
        let j = point_jacobian(f, k + 1, &com);
        let jv = j.fixed_rows::<3>(0);
        let jw = j.fixed_rows::<3>(3);
        let r = frame.rotation.to_rotation_matrix();
        let inertia = r.matrix() * body.tensor() * r.matrix().transpose();
        m += body.mass * jv.transpose() * jv + jw.transpose() * inertia * jw;
    }
    m
}

/// The operational-space mass matrix M_x = (J·M⁻¹·Jᵀ)⁻¹ (Khatib 1987), or `None` at a
/// singularity (the paper runs the arm "far away from singularities", §3.1.1).
pub fn task_mass(j: &SMatrix<f64, 6, DOF>, m: &SMatrix<f64, DOF, DOF>) -> Option<Matrix6<f64>> {
    let m_inv_jt = m.cholesky()?.solve(&j.transpose());
    (j * m_inv_jt).try_inverse()
}

/// Damped-least-squares inverse kinematics: joint angles within the limits that put
/// `tool` (a frame fixed to the flange) at `target` (base frame), starting from `q0`.
/// Returns the angles and the remaining (position m, rotation rad) error: where the pose is
/// out of reach the arm gets as close as its limits allow.
pub fn inverse_kinematics(
    target: &Isometry3<f64>,
    tool: &Isometry3<f64>,
    q0: &[f64; DOF],
) -> ([f64; DOF], f64, f64) {
    const DAMPING: f64 = 0.05;
    let mut q = *q0;
    let mut err = (f64::INFINITY, f64::INFINITY);
    for _ in 0..200 {
        let f = frames(&q);
        let x = f[DOF] * tool;
        let dp = target.translation.vector - x.translation.vector;
        let dr = crate::insertion::pose::log_so3(
            &(target.rotation * x.rotation.inverse()).to_rotation_matrix(),
        );
        err = (dp.norm(), dr.norm());
        if err.0 < 1e-7 && err.1 < 1e-7 {
            break;
        }
        let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        let j = point_jacobian(&f, DOF, &x.translation.vector);
        let jjt = j * j.transpose() + DAMPING * DAMPING * Matrix6::identity();
        let Some(step) = jjt.cholesky().map(|c| j.transpose() * c.solve(&e)) else {
            break;
        };
        let step: SVector<f64, DOF> = step;
        for (i, (lo, hi)) in Q_LIMITS.iter().enumerate() {
            q[i] = (q[i] + step[i]).clamp(*lo, *hi);
        }
    }
    (q, err.0, err.1)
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
    fn the_inertial_frames_are_the_dh_frames() {
        // Menagerie's body offsets (pos, quat) of links 2–7 are the DH link transforms.
        let offsets = [
            (1, [0.0, 0.0, 0.0], -1.0),
            (2, [0.0, -0.316, 0.0], 1.0),
            (3, [0.0825, 0.0, 0.0], 1.0),
            (4, [-0.0825, 0.384, 0.0], -1.0),
            (5, [0.0, 0.0, 0.0], 1.0),
            (6, [0.088, 0.0, 0.0], 1.0),
        ];
        for (i, pos, sign) in offsets {
            let (a, d, alpha) = DH[i];
            let t = link(a, d, alpha, 0.0);
            assert!(
                (t.translation.vector - Vector3::from(pos)).norm() < 1e-12,
                "link {i}"
            );
            let expected = UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                sign * std::f64::consts::FRAC_PI_2,
            );
            assert!(t.rotation.angle_to(&expected) < 1e-12, "link {i}");
        }
    }

    #[test]
    fn the_mass_matrix_is_symmetric_positive_definite_and_gives_the_kinetic_energy() {
        let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
        let m = mass_matrix(&frames(&q), &LINKS);
        assert!((m - m.transpose()).norm() < 1e-12);
        assert!(m.cholesky().is_some());
        // ½·q̇ᵀMq̇ equals the links' kinetic energy by finite differences of their poses.
        let qd = SVector::<f64, DOF>::from([0.2, -0.1, 0.3, 0.1, -0.4, 0.2, 0.5]);
        let dt = 1e-6;
        let mut q1 = q;
        for i in 0..DOF {
            q1[i] += qd[i] * dt;
        }
        let (f0, f1) = (frames(&q), frames(&q1));
        let mut energy = 0.0;
        for (k, link) in LINKS.iter().enumerate() {
            let c0 = f0[k].transform_point(&Point3::from(link.centre()));
            let c1 = f1[k].transform_point(&Point3::from(link.centre()));
            let v = (c1 - c0) / dt;
            let w = log_so3(&(f1[k].rotation * f0[k].rotation.inverse()).to_rotation_matrix()) / dt;
            let r = f0[k].rotation.to_rotation_matrix();
            let inertia = r.matrix() * link.tensor() * r.matrix().transpose();
            energy += 0.5 * link.mass * v.norm_squared() + 0.5 * w.dot(&(inertia * w));
        }
        let model = 0.5 * qd.dot(&(m * qd));
        assert!((energy - model).abs() < 1e-5 * model, "{energy} vs {model}");
    }

    #[test]
    fn a_payload_combines_by_the_parallel_axis_theorem() {
        let a = Inertial {
            mass: 1.0,
            com: [0.0, 0.0, 0.0],
            inertia: [0.0; 6],
        };
        let b = Inertial {
            com: [0.0, 0.0, 2.0],
            ..a
        };
        let c = a.combined(&b);
        assert_eq!(c.mass, 2.0);
        assert!((c.centre() - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
        // Two point masses 1 m either side of the centre: I_xx = I_yy = 2, I_zz = 0.
        assert!((c.inertia[0] - 2.0).abs() < 1e-12 && (c.inertia[1] - 2.0).abs() < 1e-12);
        assert!(c.inertia[2].abs() < 1e-12);
    }

    #[test]
    fn inverse_kinematics_reaches_a_pose_near_home_and_stays_in_the_limits() {
        let tool = Isometry3::translation(0.0, 0.0, 0.05);
        let home = forward(&Q_HOME) * tool;
        let target = Isometry3::from_parts(
            Translation3::from(home.translation.vector + Vector3::new(0.05, -0.04, -0.1)),
            UnitQuaternion::from_euler_angles(0.2, -0.1, 0.3) * home.rotation,
        );
        let (q, dp, dr) = inverse_kinematics(&target, &tool, &Q_HOME);
        assert!(dp < 1e-6 && dr < 1e-6, "{dp} {dr}");
        assert!(within_limits(&q));
        let reached = forward(&q) * tool;
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-6);
    }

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
        let f = frames(&q);
        let j = point_jacobian(&f, DOF, &f[DOF].translation.vector);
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
