//! What the insertion env asks of a physics backend (planar, spatial, the Panda): the peg's
//! pose and one controlled 240 Hz period, and how such a period is cut into physics steps.

use nalgebra::Vector3;

use super::arm::Segment;
use super::config::InsertionConfig;
use super::geometry::Geometry;
use super::panda::DOF;
use super::pose::Pose;

/// What an insertion env needs from its physics: the peg's pose, one controlled substep.
pub trait Physics: Send {
    /// Puts the peg at `pose`, at rest.
    fn place(&mut self, pose: &Pose);
    /// The peg's pose in the goal frame.
    fn pose(&self) -> Pose;
    /// One controller period: the impedance law toward `target`, then one physics step.
    fn substep(&mut self, target: &Pose);
    /// ‖q̇‖² of the arm's joints, rad²/s² (0 without an arm).
    fn joint_speed_sq(&self) -> f64 {
        0.0
    }
    /// The arm's collision capsules in the goal frame, for drawing (none without an arm).
    fn arm_segments(&self, _out: &mut Vec<Segment>) {}
    /// The arm's joint angles, rad (`None` without an arm).
    fn arm_joints(&self) -> Option<[f64; DOF]> {
        None
    }
    /// Physics steps after which [`Depenetration`](super::geometry::Depenetration) moved the
    /// peg, since the world was built (every episode builds a new one).
    fn depenetrations(&self) -> u64;
}

/// What the physics backends share: the impedance gains and how a controller period is cut
/// into physics steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepping {
    /// K_P, K_D for position, K_P, K_D for orientation.
    pub gains: [f64; 4],
    /// Controller period, s.
    pub period: f64,
    max_travel: f64,
    max_internal_steps: u32,
    /// The peg's farthest point from its origin, m.
    pub radius: f64,
    /// The hole's bounding box in the goal frame (min, max).
    hole_box: (Vector3<f64>, Vector3<f64>),
    planar: bool,
}

/// Free space: with more than this between the peg and the hole's bounding box, beyond what
/// the peg can travel in the period, one physics step per period is enough (ours).
pub const FREE_SPACE_MARGIN_M: f64 = 0.005;

impl Stepping {
    /// The settings of `cfg` for the peg and hole of `geometry`.
    pub fn new(geometry: &Geometry, cfg: &InsertionConfig) -> Self {
        let c = &cfg.control;
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for b in &geometry.hole {
            lo = lo.inf(&b.min);
            hi = hi.sup(&b.max);
        }
        Self {
            gains: [c.kp_position, c.kd_position, c.kp_rotation, c.kd_rotation],
            period: 1.0 / c.physics_hz,
            max_travel: cfg.physics.max_travel_per_step_m,
            max_internal_steps: cfg.physics.max_internal_steps,
            radius: geometry.peg_radius(),
            hole_box: (lo, hi),
            planar: geometry.planar,
        }
    }

    /// Physics steps for a controller period of a free peg that starts with its origin at
    /// `at`, linear speed `v` and angular speed `w` under linear acceleration `a` and angular
    /// `alpha`: one in free space (no point of the peg can come within
    /// [`FREE_SPACE_MARGIN_M`] of the hole's bounding box in this period), else
    /// [`travel_steps`](Self::travel_steps).
    pub fn steps(&self, at: &Vector3<f64>, v: f64, w: f64, a: f64, alpha: f64) -> u32 {
        let speed = self.peg_speed(v, w, a, alpha);
        let (lo, hi) = &self.hole_box;
        let outside = (lo - at).sup(&(at - hi)).sup(&Vector3::zeros());
        let gap = if self.planar {
            outside.x.hypot(outside.y)
        } else {
            outside.norm()
        } - self.radius;
        if gap > speed * self.period + FREE_SPACE_MARGIN_M {
            1
        } else {
            self.travel_steps(speed)
        }
    }

    /// A bound on the speed of the peg's fastest point over the period.
    pub fn peg_speed(&self, v: f64, w: f64, a: f64, alpha: f64) -> f64 {
        v + w * self.radius + self.period * (a + alpha * self.radius)
    }

    /// Enough physics steps that a point moving at `speed` travels at most
    /// `max_travel_per_step_m` per step, at most `max_internal_steps`.
    pub fn travel_steps(&self, speed: f64) -> u32 {
        ((speed * self.period / self.max_travel).ceil() as u32).clamp(1, self.max_internal_steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::config::{InsertionKind, Region};

    #[test]
    fn free_space_takes_one_physics_step_and_the_hole_s_surroundings_many() {
        let cfg = InsertionConfig::new(InsertionKind::Box3d, Region::T);
        let g = Geometry::new(cfg.env, cfg.clearance());
        let s = Stepping::new(&g, &cfg);
        // 30 cm above the block, fast: one step. Just above the opening, as fast: the
        // travel limit (2 m/s over 1/240 s at 0.5 mm per step: 17, capped at 16).
        assert_eq!(s.steps(&Vector3::new(0.0, 0.0, 0.3), 2.0, 0.0, 0.0, 0.0), 1);
        assert_eq!(
            s.steps(&Vector3::new(0.0, 0.0, 0.05), 2.0, 0.0, 0.0, 0.0),
            16
        );
        // Fast enough to reach the block within the period: split even from afar.
        assert!(s.steps(&Vector3::new(0.0, 0.0, 0.3), 80.0, 0.0, 0.0, 0.0) > 1);
        // Beside the block counts too, not only above it.
        assert_eq!(s.steps(&Vector3::new(0.6, 0.0, 0.0), 2.0, 0.0, 0.0, 0.0), 1);
        assert!(s.steps(&Vector3::new(0.18, 0.0, 0.0), 2.0, 0.0, 0.0, 0.0) > 1);
    }
}
