//! Reference scenes for comparing our physics set-up with PyBullet's, step for step
//! (reference/peer-results.md: PyBullet 3.2.7 at 240 Hz, one thread).
//!
//! - `box_on_plane`: a 6 cm cube (0.1 kg) resting on a fixed ground box, gravity on, one
//!   rapier3d step per 1/240 s tick with the insertion's solver and contact settings
//!   ([`PhysicsConfig`]; PyBullet: ~155,000 steps/s). The cube never sleeps, so every step
//!   detects and solves the resting contact.

use rapier3d::prelude::*;

use super::config::{ControlConfig, PhysicsConfig};

/// A rapier3d world with one dynamic body to watch.
pub struct ReferenceScene {
    world: PhysicsWorld,
    body: RigidBodyHandle,
}

impl ReferenceScene {
    /// The 6 cm cube resting on a ground plane, at the controller rate of `control`.
    pub fn box_on_plane(physics: &PhysicsConfig, control: &ControlConfig) -> Self {
        let mut world = insertion_world!(physics, control.physics_hz);
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)),
            ColliderBuilder::cuboid(5.0, 5.0, 0.5).friction(physics.friction as f32),
        );
        let (body, _) = world.insert(
            // Awake throughout: every step solves the resting contact (a sleeping body would
            // cost nothing and measure nothing).
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, 0.03))
                .can_sleep(false),
            ColliderBuilder::cuboid(0.03, 0.03, 0.03)
                .mass(0.1)
                .friction(physics.friction as f32),
        );
        Self { world, body }
    }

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
}
