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

use rapier2d::parry::query::contact;
use rapier2d::parry::shape::Cuboid;
use rapier2d::prelude::*;

use super::config::InsertionConfig;
use super::env::Physics;
use super::geometry::{Block, Geometry};
use super::pose::Pose;

/// The peg and hole in rapier2d.
pub struct PlanarWorld {
    world: PhysicsWorld,
    peg: RigidBodyHandle,
    mass: f64,
    inertia: f64,
    gains: [f64; 4],
    /// Controller period, s.
    period: f64,
    max_travel: f64,
    max_internal_steps: u32,
    /// Distance of the peg's farthest point from its origin, metres.
    radius: f64,
    /// Peg parts (offset in the peg frame, shape) and hole parts (world pose, shape), for the
    /// penetration measurement.
    peg_parts: Vec<(Vector, Cuboid)>,
    hole_parts: Vec<(Pose2, Cuboid)>,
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
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        let ip = &mut world.integration_parameters;
        ip.dt = (1.0 / cfg.control.physics_hz) as f32;
        ip.num_solver_iterations = p.solver_iterations;
        ip.length_unit = p.length_unit_m as f32;
        ip.normalized_prediction_distance = (p.prediction_distance_m / p.length_unit_m) as f32;
        let soft = SpringCoefficients::new(
            p.contact_natural_frequency as f32,
            p.contact_damping_ratio as f32,
        );
        ip.contact_softness = soft;
        ip.static_contact_softness = soft;

        let hole = world.insert_body(RigidBodyBuilder::fixed());
        let mut hole_parts = Vec::new();
        for b in &geometry.hole {
            world.insert_collider(
                ColliderBuilder::cuboid(cuboid(b).half_extents.x, cuboid(b).half_extents.y)
                    .translation(centre(b))
                    .friction(p.friction as f32)
                    .restitution(0.0),
                Some(hole),
            );
            hole_parts.push((Pose2::from_translation(centre(b)), cuboid(b)));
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
        let mut peg_parts = Vec::new();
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
            peg_parts.push((centre(b), shape));
        }
        let body = &world.bodies[peg];
        let mass = body.mass() as f64;
        let inertia = body.mass_properties().local_mprops.principal_inertia() as f64;
        let c = &cfg.control;
        Self {
            world,
            peg,
            mass,
            inertia,
            gains: [c.kp_position, c.kd_position, c.kp_rotation, c.kd_rotation],
            period: 1.0 / c.physics_hz,
            max_travel: p.max_travel_per_step_m,
            max_internal_steps: p.max_internal_steps,
            radius: geometry
                .peg
                .iter()
                .flat_map(|b| [b.min, b.max])
                .map(|c| c.x.hypot(c.y))
                .fold(0.0, f64::max),
            peg_parts,
            hole_parts,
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
        let [kp, kd, kpr, kdr] = self.gains;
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
        // As many physics steps as the fastest point of the peg needs to move at most
        // `max_travel` per step (the speed at the start of the period, plus what the
        // commanded acceleration adds over it).
        let speed = v.x.hypot(v.y) as f64
            + body.angvel().abs() as f64 * self.radius
            + self.period * (ax.hypot(ay) + alpha.abs() * self.radius);
        let n = ((speed * self.period / self.max_travel).ceil() as u32)
            .clamp(1, self.max_internal_steps);
        self.world.integration_parameters.dt = (self.period / n as f64) as f32;
        for _ in 0..n {
            self.world.step();
        }
    }

    fn penetration_m(&self) -> f64 {
        let body = &self.world.bodies[self.peg];
        let pose = *body.position();
        let mut deepest = 0.0f32;
        for (offset, shape) in &self.peg_parts {
            let part = pose * Pose2::from_translation(*offset);
            for (wall_pose, wall) in &self.hole_parts {
                if let Ok(Some(c)) = contact(&part, shape, wall_pose, wall, 0.0) {
                    deepest = deepest.max(-c.dist);
                }
            }
        }
        deepest as f64
    }
}

/// An angle wrapped into [−π, π).
pub(crate) fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}
