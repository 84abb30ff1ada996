//! The 2D insertion world in rapier2d: the peg a free planar rigid body driven by the
//! impedance controller, the hole a fixed compound of cuboids.
//!
//! Impedance control (seed 002 §3.1.2, eq. 2), every 240 Hz substep:
//!
//! ẍ = K_P·(x_DES − x) − K_D·ẋ,  u = M·ẍ
//!
//! (the paper prints K_P·(x − x_DES); with positive gains that pushes away from the target,
//! so we read it as the error toward x_DES). For a free body with its origin at the centre of
//! mass, M is diag(m, m, I_z): force m·ẍ_p at the centre of mass and torque I_z·θ̈, with the
//! orientation error the wrapped angle θ_DES − θ (the planar axis-angle feedback). Gravity is
//! off (§3.1.1: "disabling gravity in the simulation").

use rapier2d::parry::shape::Cuboid;
use rapier2d::prelude::*;

use super::config::InsertionConfig;
use super::geometry::{Block, Depenetration, Geometry};
use super::physics::{Physics, Stepping};
use super::pose::Pose;

/// The peg and hole in rapier2d.
pub struct PlanarWorld {
    world: PhysicsWorld,
    peg: RigidBodyHandle,
    mass: f64,
    inertia: f64,
    stepping: Stepping,
    fix: Option<Depenetration>,
}

fn cuboid(b: &Block) -> Cuboid {
    let h = b.half();
    Cuboid::new(Vector::new(h.x as f32, h.y as f32))
}

fn centre(b: &Block) -> Vector {
    let c = b.centre();
    Vector::new(c.x as f32, c.y as f32)
}

impl PlanarWorld {
    /// A world for `geometry` with the settings of `cfg`.
    pub fn new(geometry: &Geometry, cfg: &InsertionConfig) -> Self {
        let p = &cfg.physics;
        let mut world = insertion_world!(&cfg.physics, cfg.control.physics_hz, true);

        let hole = world.insert_body(RigidBodyBuilder::fixed());
        for b in &geometry.hole {
            world.insert_collider(
                ColliderBuilder::cuboid(cuboid(b).half_extents.x, cuboid(b).half_extents.y)
                    .translation(centre(b))
                    .friction(p.friction as f32)
                    .restitution(0.0),
                Some(hole),
            );
        }
        let area: f64 = geometry
            .peg
            .iter()
            .map(|b| {
                let d = b.max - b.min;
                d.x * d.y
            })
            .sum();
        let density = (p.peg_mass_kg / area) as f32;
        let peg = world.insert_body(
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .ccd_enabled(true)
                .soft_ccd_prediction(p.soft_ccd_m as f32)
                .can_sleep(false),
        );
        for b in &geometry.peg {
            let shape = cuboid(b);
            world.insert_collider(
                ColliderBuilder::cuboid(shape.half_extents.x, shape.half_extents.y)
                    .translation(centre(b))
                    .density(density)
                    .friction(p.friction as f32)
                    .restitution(0.0),
                Some(peg),
            );
        }
        let body = &world.bodies[peg];
        let mass = body.mass() as f64;
        let inertia = body.mass_properties().local_mprops.principal_inertia() as f64;
        Self {
            world,
            peg,
            mass,
            inertia,
            stepping: Stepping::new(geometry, cfg),
            fix: Depenetration::configured(geometry, &cfg.physics),
        }
    }

    /// `physics.depenetration` after a physics step.
    fn depenetrate(&mut self) {
        if self.fix.is_none() {
            return;
        }
        let pose = self.pose();
        if let Some(at) = self.fix.as_mut().and_then(|f| f.moved_to(&pose.p, &pose.r)) {
            self.world.bodies[self.peg]
                .set_translation(Vector::new(at.x as f32, at.y as f32), true);
        }
    }
}

impl Physics for PlanarWorld {
    fn place(&mut self, pose: &Pose) {
        let body = &mut self.world.bodies[self.peg];
        body.set_translation(Vector::new(pose.p.x as f32, pose.p.y as f32), true);
        body.set_rotation(Rotation::new(pose.theta() as f32), true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(0.0, true);
        body.reset_forces(true);
        body.reset_torques(true);
    }

    fn pose(&self) -> Pose {
        let body = &self.world.bodies[self.peg];
        let t = body.translation();
        Pose::planar(t.x as f64, t.y as f64, body.rotation().angle() as f64)
    }

    fn substep(&mut self, target: &Pose) {
        let [kp, kd, kpr, kdr] = self.stepping.gains;
        let body = &mut self.world.bodies[self.peg];
        let (t, v) = (body.translation(), body.linvel());
        let theta = body.rotation().angle() as f64;
        let ax = kp * (target.p.x - t.x as f64) - kd * v.x as f64;
        let ay = kp * (target.p.y - t.y as f64) - kd * v.y as f64;
        let e = wrap(target.theta() - theta);
        let alpha = kpr * e - kdr * body.angvel() as f64;
        body.reset_forces(true);
        body.reset_torques(true);
        body.add_force(
            Vector::new((self.mass * ax) as f32, (self.mass * ay) as f32),
            true,
        );
        body.add_torque((self.inertia * alpha) as f32, true);
        let n = self.stepping.steps(
            &nalgebra::Vector3::new(t.x as f64, t.y as f64, 0.0),
            v.x.hypot(v.y) as f64,
            body.angvel().abs() as f64,
            ax.hypot(ay),
            alpha.abs(),
        );
        self.world.integration_parameters.dt = (self.stepping.period / n as f64) as f32;
        for _ in 0..n {
            self.world.step();
            self.depenetrate();
        }
    }

    fn depenetrations(&self) -> u64 {
        self.fix.as_ref().map_or(0, Depenetration::acted)
    }
}

/// An angle wrapped into [−π, π).
pub(crate) fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}
