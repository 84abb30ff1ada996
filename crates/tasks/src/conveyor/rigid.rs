//! Planar rigid parcels on moving surfaces, in rapier2d: the `rigid` singulation fidelity and
//! the `dynamic` sorting fidelity.
//!
//! Each parcel's footprint is sampled on a grid; every sample point takes a friction
//! acceleration from the surface under it, linear in the slip below `slip_scale_mps` and
//! saturated (Coulomb, μ·g) above — the friction law of the singulation paper's code
//! (reference/singulation-original-setup.md), extended to 2D slip vectors so differential
//! belt speeds rotate a parcel. Parcel–parcel and parcel–guide contacts are rapier's. The
//! friction update is semi-implicit in its linear part and capped so that it never reverses
//! the mean slip, which keeps it stable at any substep length (our choice).

use rapier2d::prelude::*;

use super::parcel::Parcel;
use crate::error::TaskError;

/// Standard gravity, m/s² (normal force of a parcel lying on the conveyor).
const G_MPS2: f32 = 9.81;

/// The velocity of the conveyor surface at a point (zero over gaps between belts).
pub trait SurfaceField {
    /// Surface velocity (vx, vy) at (x, y), m/s.
    fn surface_velocity(&self, x: f32, y: f32) -> (f32, f32);
}

/// Parameters of the rigid model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidParams {
    /// Physics substeps per env step.
    pub substeps: u32,
    /// Slip below which surface friction is linear in the slip, m/s.
    pub slip_scale_mps: f32,
    /// Multiplies μ·g; 1 is physical Coulomb friction.
    pub friction_scale: f32,
    /// Spacing of the footprint sample grid, metres.
    pub sample_spacing_m: f32,
    /// Friction between parcels and between parcels and guides.
    pub contact_friction: f32,
    /// rapier solver iterations per substep (rapier's default is 4; each of our substeps
    /// already re-solves contacts, so 1 is enough and four times cheaper).
    pub solver_iterations: usize,
    /// rapier's continuous collision detection of fast bodies against the fixed guides
    /// (`max_ccd_substeps` 1, rapier's default) or none (0). A parcel cannot tunnel through a
    /// guide when its travel per substep is below the guide's thickness (0.2 m in both tasks),
    /// so the conveyors run without it (our choice; bench/notes/simulators.md, "Rigid singulation").
    pub ccd: bool,
}

/// Thickness of the fixed guides and walls both conveyors build, metres (ours).
pub const GUIDE_THICKNESS_M: f32 = 0.2;

/// Refuses `ccd = false` (as `key`) where a parcel at `top_speed_mps` would travel a guide's
/// thickness or more in one substep of `dt_s / substeps`: without continuous collision
/// detection it could then pass through a guide between two substeps.
pub fn check_ccd(
    key: &str,
    ccd: bool,
    top_speed_mps: f32,
    dt_s: f32,
    substeps: u32,
) -> Result<(), TaskError> {
    let travel = top_speed_mps * dt_s / substeps.max(1) as f32;
    if ccd || travel < GUIDE_THICKNESS_M {
        return Ok(());
    }
    Err(TaskError::scenario(
        key,
        format!(
            "false lets a parcel at {top_speed_mps} m/s travel {travel:.3} m a substep, as far \
             as the guides are thick ({GUIDE_THICKNESS_M} m), so it could pass through one; \
             turn it on or raise the substeps"
        ),
    ))
}

/// A rapier world holding one rigid body per parcel, plus fixed guides.
pub struct RigidConveyor {
    world: PhysicsWorld,
    handles: Vec<RigidBodyHandle>,
    params: RigidParams,
}

impl RigidConveyor {
    /// An empty world with the given guides: axis-aligned rectangles (x0, y0, x1, y1).
    pub fn new(params: RigidParams, dt_s: f32, guides: &[(f32, f32, f32, f32)]) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = dt_s / params.substeps as f32;
        world.integration_parameters.num_solver_iterations = params.solver_iterations.max(1);
        world.integration_parameters.max_ccd_substeps = params.ccd as usize;
        for &(x0, y0, x1, y1) in guides {
            world.insert(
                RigidBodyBuilder::fixed()
                    .translation(Vector::new(0.5 * (x0 + x1), 0.5 * (y0 + y1))),
                ColliderBuilder::cuboid(0.5 * (x1 - x0), 0.5 * (y1 - y0))
                    .friction(params.contact_friction)
                    .restitution(0.0),
            );
        }
        Self {
            world,
            handles: Vec::new(),
            params,
        }
    }

    /// Removes every parcel body (guides stay).
    pub fn clear(&mut self) {
        for h in self.handles.drain(..) {
            self.world.remove_body_with_colliders(h, true);
        }
    }

    /// Adds a body for `parcel` at the end of the parcel list.
    pub fn push(&mut self, parcel: &Parcel) {
        self.insert(self.handles.len(), parcel);
    }

    /// Adds a body for `parcel` at `index` of the parcel list.
    pub fn insert(&mut self, index: usize, parcel: &Parcel) {
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(parcel.x_m, parcel.y_m))
            .rotation(parcel.angle_rad)
            .linvel(Vector::new(parcel.vx_mps, parcel.vy_mps))
            .angvel(parcel.omega_radps)
            .can_sleep(false);
        let collider = ColliderBuilder::cuboid(0.5 * parcel.size_x_m, 0.5 * parcel.size_y_m)
            .density(parcel.mass_kg / parcel.area_m2())
            .friction(self.params.contact_friction)
            .restitution(0.0);
        let (h, _) = self.world.insert(body, collider);
        self.handles.insert(index, h);
    }

    /// Swaps the bodies at `a` and `b`, for callers that reorder their parcel list.
    pub fn swap(&mut self, a: usize, b: usize) {
        self.handles.swap(a, b);
    }

    /// Removes the body of the parcel at `index` of the parcel list.
    pub fn remove(&mut self, index: usize) {
        let h = self.handles.remove(index);
        self.world.remove_body_with_colliders(h, true);
    }

    /// One env step: friction from `field`, contacts, integration; writes poses and
    /// velocities back into `parcels` (same order as pushed).
    pub fn step<F: SurfaceField>(&mut self, parcels: &mut [Parcel], field: &F) {
        let h = self.world.integration_parameters.dt;
        for _ in 0..self.params.substeps {
            for (p, &handle) in parcels.iter().zip(&self.handles) {
                let body = &mut self.world.bodies[handle];
                let pos = body.translation();
                let (v, w) = (body.linvel(), body.angvel());
                let angle = body.rotation().angle();
                let (dv, dw) = friction_update(
                    p,
                    (pos.x, pos.y, angle),
                    (v.x, v.y, w),
                    field,
                    &self.params,
                    h,
                );
                body.set_linvel(Vector::new(v.x + dv.0, v.y + dv.1), true);
                body.set_angvel(w + dw, true);
            }
            self.world.step();
        }
        for (p, &handle) in parcels.iter_mut().zip(&self.handles) {
            let body = &self.world.bodies[handle];
            let (t, v) = (body.translation(), body.linvel());
            p.x_m = t.x;
            p.y_m = t.y;
            p.angle_rad = body.rotation().angle();
            p.vx_mps = v.x;
            p.vy_mps = v.y;
            p.omega_radps = body.angvel();
        }
    }
}

/// Velocity change (Δvx, Δvy) and Δω over `h` seconds from surface friction.
#[inline]
fn friction_update<F: SurfaceField>(
    p: &Parcel,
    (x, y, angle): (f32, f32, f32),
    (vx, vy, w): (f32, f32, f32),
    field: &F,
    params: &RigidParams,
    h: f32,
) -> ((f32, f32), f32) {
    let spacing = params.sample_spacing_m;
    let nx = ((p.size_x_m / spacing).ceil() as usize).max(1);
    let ny = ((p.size_y_m / spacing).ceil() as usize).max(1);
    let (s, c) = angle.sin_cos();
    let a_sat = p.friction * G_MPS2 * params.friction_scale;
    let inv_dv = 1.0 / params.slip_scale_mps;
    let (mut fx, mut fy, mut torque) = (0.0f32, 0.0f32, 0.0f32);
    let (mut sx_mean, mut sy_mean, mut slip_rot, mut r2_sum) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let mut linear_points = 0.0f32;
    let mut linear_r2 = 0.0f32;
    let (du, dvv) = (p.size_x_m / nx as f32, p.size_y_m / ny as f32);
    let dv_slip = params.slip_scale_mps;
    for i in 0..nx {
        let u = (i as f32 + 0.5) * du - 0.5 * p.size_x_m;
        for j in 0..ny {
            let v = (j as f32 + 0.5) * dvv - 0.5 * p.size_y_m;
            let (rx, ry) = (c * u - s * v, s * u + c * v);
            let (ux, uy) = field.surface_velocity(x + rx, y + ry);
            // Slip of the surface relative to the parcel's material point: v + ω × r.
            let (slx, sly) = (ux - (vx - w * ry), uy - (vy + w * rx));
            let mag = (slx * slx + sly * sly).sqrt();
            // Linear below the slip scale, saturated above; branch-free.
            let linear = (mag < dv_slip) as u32 as f32;
            let k = a_sat / mag.max(dv_slip);
            let r2 = rx * rx + ry * ry;
            linear_points += linear;
            linear_r2 += linear * r2;
            fx += k * slx;
            fy += k * sly;
            torque += k * (rx * sly - ry * slx);
            sx_mean += slx;
            sy_mean += sly;
            slip_rot += rx * sly - ry * slx;
            r2_sum += r2;
        }
    }
    let n = (nx * ny) as f32;
    // Per unit mass; the rectangle's inertia per unit mass is (a² + b²)/12.
    let inertia = (p.size_x_m * p.size_x_m + p.size_y_m * p.size_y_m) / 12.0;
    let stiff = a_sat * inv_dv;
    let lin_den = 1.0 + h * stiff * linear_points / n;
    let rot_den = 1.0 + h * stiff * linear_r2 / (n * inertia);
    let (mut dvx, mut dvy) = (h * fx / n / lin_den, h * fy / n / lin_den);
    let mut dw = h * torque / (n * inertia) / rot_den;
    // Never overshoot: the change is at most the mean slip (a parcel on one belt reaches the
    // belt's speed and stops there).
    let (mx, my) = (sx_mean / n, sy_mean / n);
    let cap = (mx * mx + my * my).sqrt();
    let got = (dvx * dvx + dvy * dvy).sqrt();
    if got > cap && got > 0.0 {
        dvx *= cap / got;
        dvy *= cap / got;
    }
    if r2_sum > 0.0 {
        let w_cap = (slip_rot / r2_sum).abs();
        dw = dw.clamp(-w_cap, w_cap);
    }
    ((dvx, dvy), dw)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conveyor::ParcelKind;

    struct Uniform(f32, f32);
    impl SurfaceField for Uniform {
        fn surface_velocity(&self, _: f32, _: f32) -> (f32, f32) {
            (self.0, self.1)
        }
    }
    /// Left half still, right half moving +x: a parcel across the split turns.
    struct Split;
    impl SurfaceField for Split {
        fn surface_velocity(&self, _: f32, y: f32) -> (f32, f32) {
            if y > 0.0 { (0.3, 0.0) } else { (0.0, 0.0) }
        }
    }

    fn parcel() -> Parcel {
        Parcel {
            id: 0,
            kind: ParcelKind::Box,
            size_x_m: 0.4,
            size_y_m: 0.3,
            mass_kg: 1.2,
            friction: 0.5,
            x_m: 0.0,
            y_m: 0.0,
            angle_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            omega_radps: 0.0,
        }
    }

    fn params() -> RigidParams {
        RigidParams {
            substeps: 4,
            slip_scale_mps: 0.1,
            friction_scale: 1.0,
            sample_spacing_m: 0.04,
            contact_friction: 0.3,
            solver_iterations: 1,
            ccd: false,
        }
    }

    #[test]
    fn a_parcel_takes_the_belt_speed_without_overshoot() {
        let mut world = RigidConveyor::new(params(), 0.05, &[]);
        let mut ps = vec![parcel()];
        world.push(&ps[0]);
        let mut max_v = 0.0f32;
        for _ in 0..40 {
            world.step(&mut ps, &Uniform(0.3, 0.0));
            max_v = max_v.max(ps[0].vx_mps);
        }
        assert!((ps[0].vx_mps - 0.3).abs() < 1e-3, "{}", ps[0].vx_mps);
        assert!(max_v <= 0.3 + 1e-4, "overshoot {max_v}");
        assert!(ps[0].angle_rad.abs() < 1e-4);
    }

    /// `ccd` is what stops a body that would cross a thin guide within one substep; the
    /// conveyors' guides are thick enough to run without it.
    #[test]
    fn continuous_collision_detection_stops_a_parcel_at_a_thin_guide() {
        let end_x = |ccd: bool| {
            let p = RigidParams {
                substeps: 1,
                ccd,
                ..params()
            };
            // A 1 cm guide across the path at x = 1 m; the parcel moves 2.5 m a step.
            let mut world = RigidConveyor::new(p, 0.05, &[(1.0, -1.0, 1.01, 1.0)]);
            let mut ps = vec![Parcel {
                vx_mps: 50.0,
                size_x_m: 0.1,
                size_y_m: 0.1,
                ..parcel()
            }];
            world.push(&ps[0]);
            world.step(&mut ps, &Uniform(50.0, 0.0));
            ps[0].x_m
        };
        assert!(end_x(true) < 1.0, "with CCD: {}", end_x(true));
        assert!(end_x(false) > 1.01, "without CCD: {}", end_x(false));
    }

    #[test]
    fn differential_belt_speeds_rotate_the_parcel() {
        let mut world = RigidConveyor::new(params(), 0.05, &[]);
        let mut ps = vec![parcel()];
        world.push(&ps[0]);
        for _ in 0..10 {
            world.step(&mut ps, &Split);
        }
        // The +y half is dragged forward: the parcel turns clockwise (negative angle).
        assert!(ps[0].angle_rad < -0.01, "{}", ps[0].angle_rad);
    }
}
