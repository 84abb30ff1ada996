//! The Panda insertion world in rapier3d (PandaStick, PandaLShape): a 7-DoF Franka Panda as a
//! rapier multibody (reduced coordinates, [`panda`] for every number) with the peg fixed to
//! its flange, the hole the fixed collider of [`super::spatial`].
//!
//! Operational-space control every 240 Hz substep (seed 002 §3.1.1–3.1.2, eqs. 1–3):
//! ẍ = K_P·(x_DES − x) − K_D·ẋ (orientation error the axis-angle feedback log(R_DES·Rᵀ)),
//! u = M_x·ẍ with M_x = (J·M⁻¹·Jᵀ)⁻¹, τ = Jᵀ·u, where J is the geometric Jacobian of the
//! peg's origin and M(q) the joint-space mass matrix of the links and the peg. Gravity is off
//! (§3.1.1: "disabling gravity in the simulation ... removes the need for further correction
//! terms") and there is no null-space task (§5.4) unless [`ArmConfig::null_space_damping`]
//! asks for one. The joint limits are the multibody's joint limits: they bind (§5.4: the
//! paper's Panda failures "got all stuck in the joint limits").
//!
//! Placement: the middle of 𝒯 lies straight under the peg of the arm in its ready pose
//! ([`panda::Q_HOME`]), with the goal frame's axes those of the peg there (z up).
//! [`Physics::place`] solves the inverse kinematics for the requested peg pose and sets the
//! joints there, at rest.

use nalgebra::{Isometry3, Point3, SMatrix, Translation3, UnitQuaternion, Vector3, Vector6};
use rapier3d::prelude::*;

use super::config::{ArmConfig, InsertionConfig};
use super::geometry::{Block, Depenetration, Geometry};
use super::panda::{self, DOF, Inertial};
use super::physics::{Physics, Stepping};
use super::pose::{Pose, log_so3};
use super::spatial::{hole_collider, to_quat, v3};

/// A capsule in the goal frame: end points and radius (for drawing the arm).
pub type Segment = (Vector3<f64>, Vector3<f64>, f64);

/// The rapier bodies of a Panda: the fixed base and links 1–7.
pub struct Arm {
    /// Link 0 (fixed) to link 7.
    pub links: [RigidBodyHandle; DOF + 1],
    /// Links 1–7's indices in the multibody.
    ids: [usize; DOF],
    /// The joint of link 7 (the multibody is reached through it).
    pub joint: MultibodyJointHandle,
}

/// The arm and the peg it holds never collide with each other (the capsules of neighbouring
/// links overlap at the joints; the peg sits against the flange).
const ARM_GROUPS: InteractionGroups = InteractionGroups::new(
    Group::GROUP_1,
    Group::ALL.difference(Group::GROUP_1),
    InteractionTestMode::And,
);

/// Friction of the arm's capsules against the hole (ours: the parts' μ = 0.4 of §4.1).
const ARM_FRICTION: f32 = 0.4;

fn pose_of(t: &Isometry3<f64>) -> rapier3d::math::Pose {
    rapier3d::math::Pose::from_parts(
        v3(&t.translation.vector),
        to_quat(&t.rotation.to_rotation_matrix()),
    )
}

fn mass_properties(i: &Inertial) -> MassProperties {
    // nalgebra and glam both store matrices column by column.
    let columns: Vec<f32> = i.tensor().iter().map(|&v| v as f32).collect();
    let m = rapier3d::math::Matrix::from_cols_slice(&columns);
    MassProperties::with_inertia_matrix(v3(&i.centre()), i.mass as f32, m)
}

/// Builds a Panda with its base at `base` in `world`, joints at `q`, links 1–7 with the
/// mass properties `links` ([`panda::links_with`]). `motors`: position motors
/// (stiffness, damping) holding `q` on every joint, as a position-controlled robot would.
pub fn build_arm(
    world: &mut PhysicsWorld,
    base: &Isometry3<f64>,
    q: &[f64; DOF],
    links_inertial: &[Inertial; DOF],
    motors: Option<(f64, f64)>,
    gravity_scale: f64,
) -> Arm {
    let frames = panda::frames(q);
    let mut links = [RigidBodyHandle::invalid(); DOF + 1];
    links[0] = world.insert_body(RigidBodyBuilder::fixed().pose(pose_of(base)));
    // The joint frames put rapier's free axis (local x) on the DH z axis.
    let align = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
    );
    let mut joint = None;
    for k in 1..=DOF {
        links[k] = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_of(&(base * frames[k - 1])))
                .additional_mass_properties(mass_properties(&links_inertial[k - 1]))
                .gravity_scale(gravity_scale as f32)
                .can_sleep(false),
        );
        let (a, d, alpha) = panda::DH[k - 1];
        let (lo, hi) = panda::Q_LIMITS[k - 1];
        let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(pose_of(&(panda::link(a, d, alpha, 0.0) * align)))
            .local_frame2(pose_of(&align))
            .limits(JointAxis::AngX, [lo as f32, hi as f32])
            .contacts_enabled(false);
        if let Some((stiffness, damping)) = motors {
            builder = builder.motor_position(
                JointAxis::AngX,
                q[k - 1] as f32,
                stiffness as f32,
                damping as f32,
            );
        }
        joint = world.insert_multibody_joint(links[k - 1], links[k], builder.build());
    }
    for &(k, (a, b, r)) in &panda::CAPSULES {
        world.insert_collider(
            ColliderBuilder::capsule_from_endpoints(
                v3(&Vector3::from(a)),
                v3(&Vector3::from(b)),
                r as f32,
            )
            .density(0.0)
            .friction(ARM_FRICTION)
            .collision_groups(ARM_GROUPS),
            Some(links[k]),
        );
    }
    let ids = std::array::from_fn(|k| {
        world
            .multibody_joints
            .rigid_body_link(links[k + 1])
            .expect("every link is in the multibody")
            .id
    });
    let arm = Arm {
        links,
        ids,
        joint: joint.expect("a serial chain from a fixed base is a valid multibody"),
    };
    // No hidden joint damping (rapier adds 0.1 N·m·s/rad per revolute joint by default):
    // the controller's K_D and `ArmConfig::null_space_damping` are the only damping.
    let (mb, _) = world.multibody_joints.get_mut(arm.joint).unwrap();
    mb.damping_mut().fill(0.0);
    arm.set_joints(world, q);
    arm
}

impl Arm {
    /// Joint angles and velocities.
    pub fn joints(&self, world: &PhysicsWorld) -> ([f64; DOF], [f64; DOF]) {
        let (mb, _) = world
            .multibody_joints
            .get(self.joint)
            .expect("the arm's joints are never removed");
        let (mut q, mut qd) = ([0.0; DOF], [0.0; DOF]);
        for (k, &id) in self.ids.iter().enumerate() {
            let link = mb.link(id).expect("the arm's links are never removed");
            q[k] = link.joint().coords()[3] as f64;
            qd[k] = mb.joint_velocity(link)[0] as f64;
        }
        (q, qd)
    }

    /// Puts the joints at `q`, at rest.
    pub fn set_joints(&self, world: &mut PhysicsWorld, q: &[f64; DOF]) {
        self.move_joints(world, q, true);
        for h in &self.links {
            let body = &mut world.bodies[*h];
            body.reset_forces(true);
            body.reset_torques(true);
        }
    }

    /// Moves the joints to `q`, at rest or keeping their velocities.
    fn move_joints(&self, world: &mut PhysicsWorld, q: &[f64; DOF], at_rest: bool) {
        let (now, _) = self.joints(world);
        let (mb, _) = world.multibody_joints.get_mut(self.joint).unwrap();
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (k, &id) in self.ids.iter().enumerate() {
            disp[mb.link(id).unwrap().assembly_id()] = (q[k] - now[k]) as f32;
        }
        mb.apply_displacements(&disp);
        if at_rest {
            mb.generalized_velocity_mut().fill(0.0);
        }
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }

    /// Applies joint torques `tau` (N·m): +τ_k·z_k on link k, −τ_k·z_k on link k − 1, which
    /// the multibody maps to the generalised force τ_k on joint k alone; `axes` are the
    /// joint axes in the world frame.
    pub fn apply_torques(
        &self,
        world: &mut PhysicsWorld,
        axes: &[Vector3<f64>; DOF],
        tau: &[f64; DOF],
    ) {
        for h in &self.links {
            world.bodies[*h].reset_torques(true);
        }
        for k in 0..DOF {
            let t = v3(&(tau[k] * axes[k]));
            world.bodies[self.links[k + 1]].add_torque(t, true);
            if k > 0 {
                world.bodies[self.links[k]].add_torque(-t, true);
            }
        }
    }
}

/// The peg's mass properties in link 7's frame: its boxes, their share of `mass` by volume,
/// at `peg_in_link7`.
fn peg_inertial(peg: &[Block], mass: f64, peg_in_link7: &Isometry3<f64>) -> Inertial {
    let volume: f64 = peg.iter().map(Block::volume).sum();
    let r = peg_in_link7.rotation.to_rotation_matrix();
    peg.iter()
        .map(|b| {
            let m = mass * b.volume() / volume;
            let d = 2.0 * b.half();
            let local = nalgebra::Matrix3::from_diagonal(&Vector3::new(
                m / 12.0 * (d.y * d.y + d.z * d.z),
                m / 12.0 * (d.x * d.x + d.z * d.z),
                m / 12.0 * (d.x * d.x + d.y * d.y),
            ));
            let t = r.matrix() * local * r.matrix().transpose();
            let c = peg_in_link7
                .transform_point(&Point3::from(b.centre()))
                .coords;
            Inertial::from_tensor(m, &c, &t)
        })
        .reduce(|a, b| a.combined(&b))
        .expect("a peg has at least one part")
}

/// The Panda, the peg on its flange and the hole, in rapier3d.
pub struct PandaWorld {
    world: PhysicsWorld,
    arm: Arm,
    /// The robot base in the goal frame.
    base: Isometry3<f64>,
    /// The peg frame in the flange frame.
    tool: Isometry3<f64>,
    /// Links 1–7 with the peg on link 7 (the model of the OSC's mass matrix).
    links: [Inertial; DOF],
    arm_cfg: ArmConfig,
    stepping: Stepping,
    fix: Option<Depenetration>,
}

impl PandaWorld {
    /// A world for `geometry` with the settings of `cfg`, the arm in its ready pose.
    pub fn new(geometry: &Geometry, cfg: &InsertionConfig) -> Self {
        let mut world = insertion_world!(&cfg.physics, cfg.control.physics_hz, false);
        world.insert_collider(hole_collider(geometry, &cfg.physics), None);
        let (base, tool) = placement(geometry, cfg);
        let peg_in_link7 = panda::flange() * tool;
        let payload = peg_inertial(&geometry.peg, cfg.physics.peg_mass_kg, &peg_in_link7);
        let links = panda::links_with(Some(&payload));
        let arm = build_arm(&mut world, &base, &panda::Q_HOME, &links, None, 0.0);
        for b in &geometry.peg {
            let at = peg_in_link7
                * Isometry3::from_parts(Translation3::from(b.centre()), UnitQuaternion::identity());
            let h = b.half();
            world.insert_collider(
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                    .position(pose_of(&at))
                    .density(0.0)
                    .friction(cfg.physics.friction as f32)
                    .restitution(0.0)
                    .collision_groups(ARM_GROUPS),
                Some(arm.links[DOF]),
            );
        }
        // Soft CCD on the peg's link, as for the free peg of Box3D.
        let link7 = &mut world.bodies[arm.links[DOF]];
        link7.enable_ccd(true);
        link7.set_soft_ccd_prediction(cfg.physics.soft_ccd_m as f32);
        Self {
            world,
            arm,
            base,
            tool,
            links,
            arm_cfg: cfg.arm.clone(),
            stepping: Stepping::new(geometry, cfg),
            fix: Depenetration::configured(geometry, &cfg.physics),
        }
    }

    /// `physics.depenetration` after a physics step: the peg's push Δp through the joints,
    /// Δq = J⁺·(Δp, 0) with J⁺ = Jᵀ·(J·Jᵀ + εI)⁻¹ (orientation kept to first order; two
    /// passes for the linearisation), clamped to the joint limits; velocities are kept.
    fn depenetrate(&mut self) {
        if self.fix.is_none() {
            return;
        }
        let mut moved = false;
        for _ in 0..2 {
            let pose = Physics::pose(self);
            let Some(push) = self.fix.as_ref().and_then(|f| f.push(&pose.p, &pose.r)) else {
                break;
            };
            let (q, _) = self.joints();
            let (_, j, _) = self.peg_kinematics(&q);
            let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-9;
            let Some(inv) = jjt.try_inverse() else { break };
            let dq = j.transpose() * (inv * Vector6::new(push.x, push.y, push.z, 0.0, 0.0, 0.0));
            let to: [f64; DOF] = std::array::from_fn(|k| {
                let (lo, hi) = panda::Q_LIMITS[k];
                (q[k] + dq[k]).clamp(lo, hi)
            });
            self.arm.move_joints(&mut self.world, &to, false);
            moved = true;
        }
        if let (true, Some(fix)) = (moved, &mut self.fix) {
            fix.count();
        }
    }

    /// Joint angles and velocities.
    pub fn joints(&self) -> ([f64; DOF], [f64; DOF]) {
        self.arm.joints(&self.world)
    }

    /// Puts the joints at `q`, at rest.
    pub fn set_joints(&mut self, q: &[f64; DOF]) {
        self.arm.set_joints(&mut self.world, q);
    }

    /// The peg frame (base frame) and its Jacobian (goal frame) at `q`.
    fn peg_kinematics(
        &self,
        q: &[f64; DOF],
    ) -> (
        Isometry3<f64>,
        SMatrix<f64, 6, DOF>,
        [Isometry3<f64>; DOF + 1],
    ) {
        let f = panda::frames(q);
        let peg = f[DOF] * self.tool;
        let mut j = panda::point_jacobian(&f, DOF, &peg.translation.vector);
        let r = self.base.rotation.to_rotation_matrix();
        for mut col in j.column_iter_mut() {
            let lin = r * Vector3::new(col[0], col[1], col[2]);
            let ang = r * Vector3::new(col[3], col[4], col[5]);
            col.copy_from(&Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z));
        }
        (peg, j, f)
    }

    /// The arm's capsules in the goal frame.
    pub fn segments(&self, out: &mut Vec<Segment>) {
        let (q, _) = self.joints();
        let f = panda::frames(&q);
        for &(k, (a, b, r)) in &panda::CAPSULES {
            let frame = if k == 0 {
                self.base
            } else {
                self.base * f[k - 1]
            };
            let p = |v: [f64; 3]| frame.transform_point(&Point3::from(v)).coords;
            out.push((p(a), p(b), r));
        }
    }
}

/// The robot base in the goal frame and the peg frame in the flange frame (see the module
/// docs): the peg hangs from the flange with its up axis along the arm (−z of the flange),
/// its top face on the flange.
fn placement(geometry: &Geometry, cfg: &InsertionConfig) -> (Isometry3<f64>, Isometry3<f64>) {
    let top = geometry
        .peg
        .iter()
        .map(|b| b.max.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let tool = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, top),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let s = &cfg.start;
    let home_peg = panda::forward(&panda::Q_HOME) * tool;
    let goal_in_base = home_peg * Isometry3::translation(0.0, 0.0, -(s.low_m + 0.5 * s.height_m));
    (goal_in_base.inverse(), tool)
}

fn to_iso(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(p.p),
        UnitQuaternion::from_rotation_matrix(&p.r),
    )
}

impl Physics for PandaWorld {
    fn place(&mut self, pose: &Pose) {
        let target = self.base.inverse() * to_iso(pose);
        let (q, _, _) = panda::inverse_kinematics(&target, &self.tool, &panda::Q_HOME);
        self.set_joints(&q);
    }

    fn pose(&self) -> Pose {
        let (q, _) = self.joints();
        let peg = self.base * panda::forward(&q) * self.tool;
        Pose {
            p: peg.translation.vector,
            r: peg.rotation.to_rotation_matrix(),
        }
    }

    fn substep(&mut self, target: &Pose) {
        let [kp, kd, kpr, kdr] = self.stepping.gains;
        let (q, qd) = self.joints();
        let (peg, j, f) = self.peg_kinematics(&q);
        let x = self.base * peg;
        let qd = SMatrix::<f64, DOF, 1>::from(qd);
        let xd = j * qd;
        let (v, w) = (xd.fixed_rows::<3>(0), xd.fixed_rows::<3>(3));
        let a = kp * (target.p - x.translation.vector) - kd * v;
        let e = log_so3(&(target.r * x.rotation.to_rotation_matrix().inverse()));
        let alpha = kpr * e - kdr * w;
        let acc = Vector6::new(a.x, a.y, a.z, alpha.x, alpha.y, alpha.z);
        let m = panda::mass_matrix(&f, &self.links);
        let mx = panda::task_mass(&j, &m);
        // Near a singularity M_x does not exist: fall back to τ = Jᵀ·ẍ (unit task mass).
        let u = mx.map_or(acc, |mx| mx * acc);
        let mut tau = j.transpose() * u;
        let d = self.arm_cfg.null_space_damping;
        if let (true, Some(mx), Some(chol)) = (d > 0.0, mx, m.cholesky()) {
            // τ₀ = −d·q̇ projected by (I − Jᵀ·J̄ᵀ), J̄ = M⁻¹·Jᵀ·M_x (Khatib's dynamically
            // consistent null space).
            let jbar = chol.solve(&j.transpose()) * mx;
            let n = SMatrix::<f64, DOF, DOF>::identity() - j.transpose() * jbar.transpose();
            tau += n * (-d * qd);
        }
        let mut torques = [0.0; DOF];
        for (k, t) in torques.iter_mut().enumerate() {
            *t = if self.arm_cfg.limit_torques {
                tau[k].clamp(-panda::TAU_LIMITS[k], panda::TAU_LIMITS[k])
            } else {
                tau[k]
            };
        }
        let axes: [Vector3<f64>; DOF] =
            std::array::from_fn(|k| self.base.rotation * (f[k].rotation * Vector3::z()));
        self.arm.apply_torques(&mut self.world, &axes, &torques);
        // The travel limit in every period, with no free-space shortcut: with one physics
        // step per period away from the hole, PandaStick's deepest penetration over 1,000
        // pushed-down random episodes went from 1.3 mm to 5.0 mm (the links, not only the
        // peg, move fast and meet the hole's block).
        let n = self.stepping.travel_steps(self.stepping.peg_speed(
            v.norm(),
            w.norm(),
            a.norm(),
            alpha.norm(),
        ));
        self.world.integration_parameters.dt = (self.stepping.period / n as f64) as f32;
        for _ in 0..n {
            self.world.step();
            self.depenetrate();
        }
    }

    fn depenetrations(&self) -> u64 {
        self.fix.as_ref().map_or(0, Depenetration::acted)
    }

    fn joint_speed_sq(&self) -> f64 {
        let (_, qd) = self.joints();
        qd.iter().map(|v| v * v).sum()
    }

    fn arm_segments(&self, out: &mut Vec<Segment>) {
        self.segments(out);
    }

    fn arm_joints(&self) -> Option<[f64; DOF]> {
        Some(self.joints().0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::config::{InsertionKind, Region};
    use crate::insertion::spatial::from_quat;

    /// The peg pose the physics world holds for link 7 (tests: the rapier body agrees with the
    /// model's forward kinematics).
    fn link7_pose(world: &PandaWorld) -> Pose {
        let body = &world.world.bodies[world.arm.links[DOF]];
        let t = body.translation();
        let iso = Isometry3::from_parts(
            Translation3::new(t.x as f64, t.y as f64, t.z as f64),
            UnitQuaternion::from_rotation_matrix(&from_quat(body.rotation())),
        ) * panda::flange()
            * world.tool;
        Pose {
            p: iso.translation.vector,
            r: iso.rotation.to_rotation_matrix(),
        }
    }

    fn world(kind: InsertionKind) -> (PandaWorld, InsertionConfig) {
        let cfg = InsertionConfig::new(kind, Region::T);
        let geometry = Geometry::new(kind, cfg.clearance());
        (PandaWorld::new(&geometry, &cfg), cfg)
    }

    #[test]
    fn the_rapier_links_follow_the_model_kinematics() {
        let (mut w, _) = world(InsertionKind::PandaStick);
        let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
        w.set_joints(&q);
        let (got, qd) = w.joints();
        for k in 0..DOF {
            assert!(
                (got[k] - q[k]).abs() < 1e-6,
                "joint {k}: {} vs {}",
                got[k],
                q[k]
            );
            assert_eq!(qd[k], 0.0);
        }
        let (model, body) = (w.pose(), link7_pose(&w));
        assert!(
            (model.p - body.p).norm() < 1e-5,
            "{:?} vs {:?}",
            model.p,
            body.p
        );
        assert!(log_so3(&(model.r * body.r.inverse())).norm() < 1e-5);
    }

    #[test]
    fn joint_torques_accelerate_the_arm_as_the_mass_matrix_says() {
        // τ = M(q)·q̈ from rest, gravity off: rapier's multibody must produce q̈ — this checks
        // the link inertias, the payload, the torque mapping and M(q) against each other.
        let (mut w, _) = world(InsertionKind::PandaStick);
        let q = panda::Q_HOME;
        w.set_joints(&q);
        let want = SMatrix::<f64, DOF, 1>::from([0.5, -0.3, 0.4, 0.6, -0.8, 0.7, 1.0]);
        let tau = panda::mass_matrix(&panda::frames(&q), &w.links) * want;
        let f = panda::frames(&q);
        let axes: [Vector3<f64>; DOF] =
            std::array::from_fn(|k| w.base.rotation * (f[k].rotation * Vector3::z()));
        w.arm.apply_torques(&mut w.world, &axes, &tau.into());
        let dt = 1e-4;
        w.world.integration_parameters.dt = dt as f32;
        w.world.step();
        let (_, qd) = w.joints();
        for k in 0..DOF {
            let got = qd[k] / dt;
            assert!(
                (got - want[k]).abs() < 0.02 * want.amax(),
                "joint {k}: q̈ {got} vs {}",
                want[k]
            );
        }
    }

    #[test]
    fn the_peg_tracks_a_commanded_pose_within_a_millimetre_and_half_a_degree() {
        // Nothing in the way: 5 cm aside, 3 cm up, rotated 10° about a tilted axis.
        let (mut w, _) = world(InsertionKind::PandaStick);
        let start = w.pose();
        let target = Pose {
            p: start.p + Vector3::new(0.05, -0.03, 0.03),
            r: nalgebra::Rotation3::from_scaled_axis(
                Vector3::new(0.1, -0.12, 0.08).normalize() * 10f64.to_radians(),
            ) * start.r,
        };
        // Two seconds at 240 Hz.
        for _ in 0..480 {
            w.substep(&target);
        }
        let (dp, dr) = w.pose().error_to(&target);
        // bench/notes/insertion.md quotes this line (`cargo test -p actuate-tasks --lib tracks --
        // --nocapture`).
        println!(
            "tracking error after 2 s: {:.4} mm, {:.5}°",
            dp.norm() * 1e3,
            dr.norm().to_degrees()
        );
        assert!(dp.norm() < 1e-3, "position error {} m", dp.norm());
        assert!(
            dr.norm().to_degrees() < 0.5,
            "rotation error {}°",
            dr.norm().to_degrees()
        );
    }

    #[test]
    fn joint_limits_bind() {
        // Twisting the peg about the vertical by 45° every policy step asks for unbounded
        // rotation: the wrist (joint 7) runs into its limit, where it stops and stays.
        let (mut w, cfg) = world(InsertionKind::PandaStick);
        let tolerance = 0.01;
        let twist = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -45f64.to_radians());
        let mut at_limit = 0;
        for _ in 0..40 {
            let pose = w.pose();
            let target = Pose {
                p: pose.p,
                r: twist * pose.r,
            };
            for _ in 0..cfg.control.substeps() {
                w.substep(&target);
                let (q, _) = w.joints();
                for (k, (lo, hi)) in panda::Q_LIMITS.iter().enumerate() {
                    assert!(
                        q[k] > lo - tolerance && q[k] < hi + tolerance,
                        "joint {} at {} beyond [{lo}, {hi}]",
                        k + 1,
                        q[k]
                    );
                }
            }
            let (q, _) = w.joints();
            let (_, hi) = panda::Q_LIMITS[6];
            if (q[6] - hi).abs() < tolerance {
                at_limit += 1;
            }
        }
        // It got there early and stayed for most of the two seconds.
        assert!(
            at_limit >= 20,
            "joint 7 at its limit after {at_limit} of 40 steps"
        );
    }

    #[test]
    fn placing_the_peg_solves_the_inverse_kinematics() {
        let (mut w, _) = world(InsertionKind::PandaLshape);
        let target = Pose {
            p: Vector3::new(0.03, -0.02, 0.12),
            r: nalgebra::Rotation3::from_euler_angles(0.2, -0.15, 0.3),
        };
        w.place(&target);
        let (dp, dr) = w.pose().error_to(&target);
        assert!(dp.norm() < 1e-5 && dr.norm() < 1e-5, "{dp:?} {dr:?}");
        assert!(panda::within_limits(&w.joints().0));
        assert_eq!(w.joint_speed_sq(), 0.0);
    }
}
