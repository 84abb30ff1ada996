//! Reference scenes for comparing our physics set-up with PyBullet's, step for step
//! (reference/peer-results.md: PyBullet 3.2.7 at 240 Hz, one thread).
//!
//! - `box_on_plane`: a 6 cm cube (0.1 kg) resting on a fixed ground box, gravity on, one
//!   rapier3d step per 1/240 s tick with the insertion's solver and contact settings
//!   ([`PhysicsConfig`]; PyBullet: ~155,000 steps/s). The cube never sleeps, so every step
//!   detects and solves the resting contact.
//! - `panda_home`: the same plane and cube, and a Franka Panda ([`super::arm`]: a rapier
//!   multibody with capsule colliders) on the plane holding its ready pose under gravity with
//!   position-controlled joints (rapier's implicit joint motors, as PyBullet's
//!   `POSITION_CONTROL`; PyBullet with pybullet_data's `panda.urdf`: ~20,500 steps/s).

use nalgebra::Isometry3;
use rapier3d::prelude::*;

use super::arm::{Arm, build_arm};
use super::config::{ControlConfig, PhysicsConfig};
use super::panda;

/// A rapier3d world with one dynamic body to watch (and an arm, in the Panda scene).
pub struct ReferenceScene {
    world: PhysicsWorld,
    body: RigidBodyHandle,
    arm: Option<Arm>,
}

/// Joint position motors of the Panda scene: stiffness N·m/rad, damping N·m·s/rad (ours:
/// stiff enough that gravity bends no joint by more than 0.01 rad).
pub const PANDA_MOTOR: (f64, f64) = (1.0e4, 2.0e2);

impl ReferenceScene {
    /// The 6 cm cube resting on a ground plane, at the controller rate of `control`.
    pub fn box_on_plane(physics: &PhysicsConfig, control: &ControlConfig) -> Self {
        let mut world = insertion_world!(physics, control.physics_hz, false);
        let body = plane_and_box(&mut world, physics, Vector::new(0.0, 0.0, 0.03));
        Self {
            world,
            body,
            arm: None,
        }
    }

    /// The Panda on the plane in its ready pose, the cube 45 cm in front of it.
    pub fn panda_home(physics: &PhysicsConfig, control: &ControlConfig) -> Self {
        let mut world = insertion_world!(physics, control.physics_hz, false);
        let body = plane_and_box(&mut world, physics, Vector::new(0.45, 0.0, 0.03));
        let arm = build_arm(
            &mut world,
            &Isometry3::identity(),
            &panda::Q_HOME,
            &panda::LINKS,
            Some(PANDA_MOTOR),
            1.0,
        );
        Self {
            world,
            body,
            arm: Some(arm),
        }
    }

    /// The largest joint deviation from the ready pose, rad (`None` without an arm).
    pub fn arm_deviation(&self) -> Option<f64> {
        self.arm.as_ref().map(|arm| {
            let (q, _) = arm.joints(&self.world);
            q.iter()
                .zip(&panda::Q_HOME)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
    }

    /// The flange's height, metres (`None` without an arm).
    pub fn flange_height(&self) -> Option<f64> {
        self.arm.as_ref().map(|arm| {
            let (q, _) = arm.joints(&self.world);
            panda::forward(&q).translation.vector.z
        })
    }
}

/// Gravity on, a fixed ground box with its top at z = 0, a 6 cm cube of 0.1 kg at `at`.
fn plane_and_box(world: &mut PhysicsWorld, physics: &PhysicsConfig, at: Vector) -> RigidBodyHandle {
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)),
        ColliderBuilder::cuboid(5.0, 5.0, 0.5).friction(physics.friction as f32),
    );
    let (body, _) = world.insert(
        // Awake throughout: every step solves the resting contact (a sleeping body would
        // cost nothing and measure nothing).
        RigidBodyBuilder::dynamic().translation(at).can_sleep(false),
        ColliderBuilder::cuboid(0.03, 0.03, 0.03)
            .mass(0.1)
            .friction(physics.friction as f32),
    );
    body
}

impl ReferenceScene {
    /// One physics step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// The watched body's height, metres.
    pub fn height(&self) -> f64 {
        self.world.bodies[self.body].translation().z as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_stays_at_rest_on_the_plane() {
        let mut s =
            ReferenceScene::box_on_plane(&PhysicsConfig::default(), &ControlConfig::default());
        for _ in 0..2400 {
            s.step();
        }
        // Ten simulated seconds later it still rests on the plane (within 0.1 mm).
        assert!((s.height() - 0.03).abs() < 1e-4, "height {}", s.height());
    }

    #[test]
    fn the_panda_holds_its_ready_pose_under_gravity() {
        let mut s =
            ReferenceScene::panda_home(&PhysicsConfig::default(), &ControlConfig::default());
        let start = s.flange_height().unwrap();
        for _ in 0..2400 {
            s.step();
        }
        assert!(
            s.arm_deviation().unwrap() < 0.01,
            "deviation {} rad",
            s.arm_deviation().unwrap()
        );
        let end = s.flange_height().unwrap();
        assert!((end - start).abs() < 5e-3, "flange {start} → {end}");
        assert!(
            (s.height() - 0.03).abs() < 1e-4,
            "box height {}",
            s.height()
        );
    }
}
