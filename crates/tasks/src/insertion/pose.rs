//! Poses in the goal frame, the observation encoding, errors, actions and the reward.
//!
//! Seed 002 §3.3.3 assumes "the target position and orientation of the insertion are centered
//! in the origin": every pose here is the peg's, relative to its goal pose, so the goal is
//! (0, I). 2D tasks live in the x–y plane and rotate about z.

use nalgebra::{Rotation3, Vector3};

use super::config::{ControlConfig, RewardConfig};

/// The peg's pose in the goal frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position p, metres.
    pub p: Vector3<f64>,
    /// Orientation R.
    pub r: Rotation3<f64>,
}

impl Pose {
    /// The goal (the origin).
    pub fn goal() -> Self {
        Self {
            p: Vector3::zeros(),
            r: Rotation3::identity(),
        }
    }

    /// A planar pose (x, y, θ about z).
    pub fn planar(x: f64, y: f64, theta: f64) -> Self {
        Self {
            p: Vector3::new(x, y, 0.0),
            r: Rotation3::from_axis_angle(&Vector3::z_axis(), theta),
        }
    }

    /// The rotation angle about z of a planar pose, in (−π, π].
    pub fn theta(&self) -> f64 {
        let m = self.r.matrix();
        m[(1, 0)].atan2(m[(0, 0)])
    }

    /// The observation of §4.1.1: position (3) then the rotation matrix, row-major (9).
    pub fn observation(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend(self.p.iter().map(|&v| v as f32));
        let m = self.r.matrix();
        for i in 0..3 {
            for j in 0..3 {
                out.push(m[(i, j)] as f32);
            }
        }
    }

    /// The pose an observation encodes (the rotation re-orthonormalised).
    pub fn from_observation(obs: &[f32]) -> Self {
        let p = Vector3::new(obs[0] as f64, obs[1] as f64, obs[2] as f64);
        let m = nalgebra::Matrix3::from_fn(|i, j| obs[3 + 3 * i + j] as f64);
        Self {
            p,
            r: Rotation3::from_matrix(&m),
        }
    }

    /// δx = x_GOAL ⊖ x (§4.1.3): δp = p_goal − p; δr the axis-angle feedback of Caccavale
    /// et al. (1998), the rotation vector of R_goal·Rᵀ (Rodrigues' formula, world frame).
    pub fn error_to(&self, target: &Pose) -> (Vector3<f64>, Vector3<f64>) {
        let dp = target.p - self.p;
        let dr = log_so3(&(target.r * self.r.inverse()));
        (dp, dr)
    }

    /// x_DES = x + Δx (§4.1.2): p + Δp, and the rotation vector Δr applied in the world frame,
    /// exp(Δr)·R.
    pub fn shifted(&self, dp: &Vector3<f64>, dr: &Vector3<f64>) -> Self {
        Self {
            p: self.p + dp,
            r: Rotation3::from_scaled_axis(*dr) * self.r,
        }
    }

    /// The pose a policy action commands from here, x_DES = x + Δx with Δx the clipped action
    /// ([`action_delta`]): what the env's controller drives toward.
    pub fn commanded(&self, action: &[f32], planar: bool, control: &ControlConfig) -> Self {
        let (dp, dr) = action_delta(action, planar, control);
        self.shifted(&dp, &dr)
    }
}

/// The rotation vector of `r` (the SO(3) log map), accurate near the identity: the axis
/// times sin θ is the skew part of R, θ = atan2(sin θ, cos θ) (acos of the trace loses
/// half the digits at small angles); near π nalgebra's axis-angle.
pub fn log_so3(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    let v = 0.5
        * Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
    let sin = v.norm();
    let cos = 0.5 * (m.trace() - 1.0);
    let theta = sin.atan2(cos);
    if sin < 1e-300 {
        v
    } else if theta < std::f64::consts::PI - 1e-3 {
        v * (theta / sin)
    } else {
        r.scaled_axis()
    }
}

/// The action Δx of §4.1.2 as (Δp, Δr), clipped to ±`max_delta_m` and ±`max_delta_rad`.
/// Planar actions are (Δx, Δy, Δθ); spatial ones (Δp, Δr) with Δr a rotation vector.
pub fn action_delta(
    action: &[f32],
    planar: bool,
    control: &ControlConfig,
) -> (Vector3<f64>, Vector3<f64>) {
    let m = control.max_delta_m;
    let a = control.max_delta_rad;
    let c = |v: f32, lim: f64| (v as f64).clamp(-lim, lim);
    if planar {
        (
            Vector3::new(c(action[0], m), c(action[1], m), 0.0),
            Vector3::new(0.0, 0.0, c(action[2], a)),
        )
    } else {
        (
            Vector3::new(c(action[0], m), c(action[1], m), c(action[2], m)),
            Vector3::new(c(action[3], a), c(action[4], a), c(action[5], a)),
        )
    }
}

/// The linear attractor π_BASE of §4.2: Δx with x + Δx = x_GOAL, clipped as every action.
/// Writes the action (3 values planar, 6 spatial) into `out`.
pub fn linear_attractor(pose: &Pose, planar: bool, control: &ControlConfig, out: &mut [f32]) {
    toward(pose, &Pose::goal(), planar, control, out);
}

/// The clipped action that moves `pose` toward `target` in one step.
pub fn toward(pose: &Pose, target: &Pose, planar: bool, control: &ControlConfig, out: &mut [f32]) {
    let (dp, dr) = pose.error_to(target);
    let m = control.max_delta_m;
    let a = control.max_delta_rad;
    if planar {
        out[0] = dp.x.clamp(-m, m) as f32;
        out[1] = dp.y.clamp(-m, m) as f32;
        out[2] = dr.z.clamp(-a, a) as f32;
    } else {
        for i in 0..3 {
            out[i] = dp[i].clamp(-m, m) as f32;
            out[3 + i] = dr[i].clamp(-a, a) as f32;
        }
    }
}

/// c_POS of §4.1.3: w·‖δp‖² + v·log(‖δp‖² + α), minus v·log(α) when `zero_at_goal`.
pub fn position_cost(cfg: &RewardConfig, dp_sq: f64) -> f64 {
    let shift = if cfg.zero_at_goal {
        cfg.v * cfg.alpha.ln()
    } else {
        0.0
    };
    cfg.w * dp_sq + cfg.v * (dp_sq + cfg.alpha).ln() - shift
}

/// The shaped part of eq. 5: −ω_p·c_POS − ω_r·‖δr‖² − ω_q̇·‖q̇‖².
pub fn shaped_reward(cfg: &RewardConfig, pose: &Pose, qdot_sq: f64) -> f64 {
    let (dp, dr) = pose.error_to(&Pose::goal());
    -cfg.omega_p * position_cost(cfg, dp.norm_squared())
        - cfg.omega_r * dr.norm_squared()
        - cfg.omega_qdot * qdot_sq
}

/// Success: within the position and rotation tolerances of the goal.
pub fn at_goal(cfg: &RewardConfig, pose: &Pose) -> bool {
    let (dp, dr) = pose.error_to(&Pose::goal());
    dp.norm() <= cfg.success_position_m && dr.norm() <= cfg.success_rotation_rad
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn observation_round_trips_and_is_twelve_values() {
        let pose = Pose {
            p: Vector3::new(0.1, -0.2, 0.3),
            r: Rotation3::from_euler_angles(0.3, -0.2, 1.1),
        };
        let mut obs = Vec::new();
        pose.observation(&mut obs);
        assert_eq!(obs.len(), 12);
        let back = Pose::from_observation(&obs);
        assert!((back.p - pose.p).norm() < 1e-6);
        assert!(back.r.angle_to(&pose.r) < 1e-5);
    }

    #[test]
    fn the_log_map_matches_axis_angle_and_is_exact_near_the_identity() {
        for (axis, angle) in [
            (Vector3::new(1.0, 2.0, -0.5), 1e-9),
            (Vector3::new(0.0, 0.0, 1.0), 0.3),
            (Vector3::new(1.0, -1.0, 1.0), 2.5),
            (Vector3::new(0.2, 1.0, 0.0), std::f64::consts::PI - 1e-5),
        ] {
            let w = axis.normalize() * angle;
            let back = log_so3(&Rotation3::from_scaled_axis(w));
            assert!(
                (back - w).norm() < 1e-9 * angle.max(1e-3),
                "{w:?} -> {back:?}"
            );
        }
    }

    #[test]
    fn planar_theta_round_trips() {
        for theta in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            assert!((Pose::planar(0.0, 0.0, theta).theta() - theta).abs() < 1e-12);
        }
    }

    #[test]
    fn funnel_cost_is_zero_at_the_goal_and_grows() {
        let cfg = RewardConfig::default();
        assert!(position_cost(&cfg, 0.0).abs() < 1e-12);
        let mut last = 0.0;
        for d in [1e-4, 1e-3, 1e-2, 0.1, 0.3] {
            let c = position_cost(&cfg, d * d);
            assert!(c > last, "c_POS({d}) = {c} not above {last}");
            last = c;
        }
        // Without the shift the formula is the paper's verbatim: negative near the goal.
        let raw = RewardConfig {
            zero_at_goal: false,
            ..cfg
        };
        assert!((position_cost(&raw, 0.0) - raw.alpha.ln()).abs() < 1e-12);
    }

    #[test]
    fn reward_is_highest_at_the_goal() {
        let cfg = RewardConfig::default();
        let best = shaped_reward(&cfg, &Pose::goal(), 0.0);
        assert_eq!(best, 0.0);
        let off = Pose::planar(0.01, 0.0, 0.1);
        assert!(shaped_reward(&cfg, &off, 0.0) < best);
        assert!(shaped_reward(&cfg, &Pose::goal(), 1.0) < best);
        assert!(at_goal(&cfg, &Pose::planar(0.001, 0.0, 0.01)));
        assert!(!at_goal(&cfg, &Pose::planar(0.003, 0.0, 0.0)));
        assert!(!at_goal(&cfg, &Pose::planar(0.0, 0.0, 0.1)));
    }

    proptest! {
        /// π_BASE reaches the goal in one step whenever the goal is within the action box.
        #[test]
        fn linear_attractor_lands_on_the_goal_within_the_box(
            x in -0.09f64..0.09, y in -0.09f64..0.09, z in -0.09f64..0.09,
            a in -0.4f64..0.4, b in -0.4f64..0.4, c in -0.4f64..0.4,
        ) {
            let control = ControlConfig::default();
            let pose = Pose { p: Vector3::new(x, y, z), r: Rotation3::from_euler_angles(a, b, c) };
            let mut act = [0.0f32; 6];
            linear_attractor(&pose, false, &control, &mut act);
            let next = pose.commanded(&act, false, &control);
            prop_assert!(next.p.norm() < 1e-6);
            prop_assert!(log_so3(&next.r).norm() < 1e-6);
        }

        /// Actions are always clipped to the box of §4.1.2.
        #[test]
        fn actions_are_clipped(v in proptest::collection::vec(-10.0f32..10.0, 6)) {
            let control = ControlConfig::default();
            let (dp, dr) = action_delta(&v, false, &control);
            prop_assert!(dp.iter().all(|d| d.abs() <= control.max_delta_m));
            prop_assert!(dr.iter().all(|d| d.abs() <= control.max_delta_rad));
        }
    }
}
