//! The 3D insertion world in rapier3d (Box3D): the peg a free rigid body in SE(3) driven by
//! the impedance controller, the hole a fixed compound of cuboids.
//!
//! Impedance control (seed 002 §3.1.2, eq. 2) every 240 Hz substep, as in [`super::planar`]:
//! ẍ = K_P·(x_DES − x) − K_D·ẋ and u = M·ẍ, with M = diag(m·I₃, I_world) for a free body
//! whose origin is its centre of mass: force m·p̈ and torque I_world·ω̇, the orientation error
//! the axis-angle feedback log(R_DES·Rᵀ) of Caccavale et al. (1998) (seed 002 §4.1.3).

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::config::{HoleCollision, InsertionConfig, PhysicsConfig};
use super::geometry::{Block, Depenetration, Geometry};
use super::physics::{Physics, Stepping};
use super::pose::{Pose, log_so3};

/// The peg and hole in rapier3d.
pub struct SpatialWorld {
    world: PhysicsWorld,
    peg: RigidBodyHandle,
    mass: f64,
    stepping: Stepping,
    fix: Option<Depenetration>,
}

pub(crate) fn v3(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A box as a collider shape.
fn shape(b: &Block) -> SharedShape {
    let h = b.half();
    SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32)
}

/// nalgebra rotation → rapier's (glam) quaternion.
pub(crate) fn to_quat(r: &Rotation3<f64>) -> Rotation {
    let q = UnitQuaternion::from_rotation_matrix(r);
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// rapier's quaternion → nalgebra rotation.
pub(crate) fn from_quat(q: &Rotation) -> Rotation3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
    .to_rotation_matrix()
}

/// The hole as one fixed collider in the goal frame: convex blocks or one mesh
/// ([`HoleCollision`]).
pub(crate) fn hole_collider(geometry: &Geometry, p: &PhysicsConfig) -> Collider {
    let builder = match p.hole_collision {
        HoleCollision::Hulls => {
            let parts = geometry
                .hole
                .iter()
                .map(|b| {
                    let corners: Vec<Vector> = b.corners().iter().map(v3).collect();
                    let hull = SharedShape::convex_hull(&corners)
                        .expect("a box's corners span a convex polyhedron");
                    (rapier3d::math::Pose::IDENTITY, hull)
                })
                .collect();
            ColliderBuilder::compound(parts)
        }
        HoleCollision::Mesh => {
            let mesh = &geometry.hole_mesh;
            ColliderBuilder::trimesh_with_flags(
                mesh.vertices.iter().map(v3).collect(),
                mesh.triangles.clone(),
                TriMeshFlags::FIX_INTERNAL_EDGES | TriMeshFlags::ORIENTED,
            )
            .expect("the hole surface is a valid closed mesh (geometry tests)")
        }
    };
    builder.friction(p.friction as f32).restitution(0.0).build()
}

impl SpatialWorld {
    /// A world for `geometry` with the settings of `cfg`.
    pub fn new(geometry: &Geometry, cfg: &InsertionConfig) -> Self {
        let p = &cfg.physics;
        let mut world = insertion_world!(&cfg.physics, cfg.control.physics_hz, false);

        world.insert_collider(hole_collider(geometry, p), None);
        let volume: f64 = geometry.peg.iter().map(Block::volume).sum();
        let density = (p.peg_mass_kg / volume) as f32;
        let peg = world.insert_body(
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .ccd_enabled(true)
                .soft_ccd_prediction(p.soft_ccd_m as f32)
                .can_sleep(false),
        );
        for b in &geometry.peg {
            world.insert_collider(
                ColliderBuilder::new(shape(b))
                    .translation(v3(&b.centre()))
                    .density(density)
                    .friction(p.friction as f32)
                    .restitution(0.0),
                Some(peg),
            );
        }
        let mass = world.bodies[peg].mass() as f64;
        Self {
            world,
            peg,
            mass,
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
            self.world.bodies[self.peg].set_translation(v3(&at), true);
        }
    }
}

impl Physics for SpatialWorld {
    fn place(&mut self, pose: &Pose) {
        let body = &mut self.world.bodies[self.peg];
        body.set_translation(v3(&pose.p), true);
        body.set_rotation(to_quat(&pose.r), true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(Vector::ZERO, true);
        body.reset_forces(true);
        body.reset_torques(true);
    }

    fn pose(&self) -> Pose {
        let body = &self.world.bodies[self.peg];
        let t = body.translation();
        Pose {
            p: Vector3::new(t.x as f64, t.y as f64, t.z as f64),
            r: from_quat(body.rotation()),
        }
    }

    fn substep(&mut self, target: &Pose) {
        let [kp, kd, kpr, kdr] = self.stepping.gains;
        let pose = self.pose();
        let body = &mut self.world.bodies[self.peg];
        let (v, w) = (body.linvel(), body.angvel());
        let v = Vector3::new(v.x as f64, v.y as f64, v.z as f64);
        let w = Vector3::new(w.x as f64, w.y as f64, w.z as f64);
        let a = kp * (target.p - pose.p) - kd * v;
        let e = log_so3(&(target.r * pose.r.inverse()));
        let alpha = kpr * e - kdr * w;
        let inertia = body
            .mass_properties()
            .effective_world_inv_inertia
            .inverse_unchecked();
        let torque = inertia * v3(&alpha);
        body.reset_forces(true);
        body.reset_torques(true);
        body.add_force(v3(&(self.mass * a)), true);
        body.add_torque(torque, true);
        let n = self
            .stepping
            .steps(&pose.p, v.norm(), w.norm(), a.norm(), alpha.norm());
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
