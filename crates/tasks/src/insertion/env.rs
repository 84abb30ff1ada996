//! The insertion env: the policy's 20 Hz step over a physics backend's 240 Hz substeps.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use nalgebra::{Rotation3, Vector3};

use super::arm::PandaWorld;
use super::config::{InsertionConfig, InsertionKind, Region};
use super::geometry::{Geometry, box_overlap};
use super::panda::DOF;
use super::physics::Physics;
use super::planar::PlanarWorld;
use super::pose::{Pose, at_goal, shaped_reward};
use super::spatial::SpatialWorld;
use crate::env::{BoxSpace, Env, EnvSpec, Mirror, Observation, ObservationSpace, Step, TaskInfo};
use crate::error::TaskError;
use crate::render::{Polygon, Scene, Surface};

/// How an episode ended, if it has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Outcome {
    /// Still running (or truncated).
    #[default]
    Running,
    /// The peg reached the bottom of the hole.
    Goal,
    /// The peg left the workspace.
    OutOfBounds,
}

/// The peg's colour in frames.
const PEG_COLOUR: [u8; 3] = [205, 160, 105];

/// How an insertion step ended ([`TaskInfo::Insertion`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct InsertionInfo {
    /// The peg reached the goal this step (the episode terminates).
    pub goal_reached: bool,
    /// The peg left the workspace this step (the episode terminates).
    pub out_of_bounds: bool,
}

/// Peg-in-hole (seed 002): five environments, one code path.
pub struct InsertionEnv {
    cfg: InsertionConfig,
    geometry: Geometry,
    spec: EnvSpec,
    rng: ChaCha8Rng,
    physics: Box<dyn Physics>,
    pose: Pose,
    steps: u32,
    outcome: Outcome,
    done: bool,
    obs: Observation,
    track_penetration: bool,
    max_penetration: f64,
    /// Render scratch: hole blocks, and the peg's parts (and the arm) as polygons.
    surfaces: Vec<Surface>,
    polygons: Vec<Polygon>,
}

impl InsertionEnv {
    /// An env for a checked configuration, reset with `seed`.
    pub fn new(cfg: InsertionConfig, seed: u64) -> Result<Self, TaskError> {
        cfg.validate()?;
        let geometry = Geometry::new(cfg.env, cfg.clearance());
        let spec = spec(&cfg);
        let physics = build_physics(&geometry, &cfg);
        let mut env = Self {
            geometry,
            spec,
            rng: ChaCha8Rng::seed_from_u64(seed),
            physics,
            pose: Pose::goal(),
            steps: 0,
            outcome: Outcome::Running,
            done: false,
            obs: Observation::Vector(Vec::with_capacity(12)),
            track_penetration: false,
            max_penetration: 0.0,
            surfaces: Vec::new(),
            polygons: Vec::new(),
            cfg,
        };
        env.reset(seed);
        Ok(env)
    }

    /// The scenario.
    pub fn config(&self) -> &InsertionConfig {
        &self.cfg
    }

    /// Peg, hole and waypoints.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The peg's pose in the goal frame.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Puts the peg at `pose`, at rest, in the running episode (custom starts, tests); a
    /// non-finite pose is refused and changes nothing. The Panda envs solve the inverse
    /// kinematics: a pose out of the arm's reach gets the closest one within its joint
    /// limits ([`pose`](Self::pose) says where the peg went).
    pub fn place(&mut self, pose: &Pose) -> Result<(), TaskError> {
        if !(pose.p.iter().all(|v| v.is_finite()) && pose.r.matrix().iter().all(|v| v.is_finite()))
        {
            return Err(TaskError::invalid(
                "pose",
                "position and rotation must be finite",
            ));
        }
        self.physics.place(pose);
        self.pose = self.physics.pose();
        if let Observation::Vector(buf) = &mut self.obs {
            self.pose.observation(buf);
        }
        Ok(())
    }

    /// The Panda's joint angles, rad (`None` for the envs without an arm).
    pub fn arm_joints(&self) -> Option<[f64; DOF]> {
        self.physics.arm_joints()
    }

    /// How the episode ended so far.
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// Measure peg–hole penetration after every substep (a parry query per part pair; off by
    /// default). [`max_penetration_m`](Self::max_penetration_m) then reports the deepest.
    pub fn track_penetration(&mut self, on: bool) {
        self.track_penetration = on;
    }

    /// The peg–hole penetration now, metres: the deepest overlap of a peg part with a hole
    /// part, by [`box_overlap`] on the geometry at the physics' pose (independent of the
    /// engine's own contact queries).
    pub fn penetration_m(&self) -> f64 {
        let pose = self.physics.pose();
        let mut deepest = 0.0f64;
        for part in &self.geometry.peg {
            let centre = pose.r * part.centre() + pose.p;
            for wall in &self.geometry.hole {
                deepest = deepest.max(box_overlap(&centre, &pose.r, &part.half(), wall));
            }
        }
        deepest
    }

    /// The deepest penetration seen since the last reset, metres (with tracking on).
    pub fn max_penetration_m(&self) -> f64 {
        self.max_penetration
    }

    /// Physics steps after which `physics.depenetration` moved the peg out of the hole's
    /// solid, this episode.
    pub fn depenetrations(&self) -> u64 {
        self.physics.depenetrations()
    }

    /// A start pose from the configured region (§4.1.4, §5.4).
    fn sample_start(&mut self) -> Pose {
        let s = &self.cfg.start;
        let planar = self.geometry.planar;
        let up = self.geometry.up();
        let shift = match self.cfg.region {
            Region::T => 0.0,
            Region::G => s.g_shift_m,
        };
        let mut p = Vector3::zeros();
        let (lo, hi) = (s.low_m + shift, s.low_m + shift + s.height_m);
        if planar {
            // §4.1.4: "sample the initial coordinates inside the boundaries of these boxes".
            p.x = self.rng.random_range(-s.half_width_m..=s.half_width_m);
            p[up] = self.rng.random_range(lo..=hi);
        } else {
            // §4.1.4: "in 3D the initial states are sampled uniformly from the box's surfaces".
            let w = 2.0 * s.half_width_m;
            let h = s.height_m;
            let (top_bottom, sides) = (w * w, w * h);
            let pick = self.rng.random_range(0.0..2.0 * top_bottom + 4.0 * sides);
            let u = self.rng.random_range(-s.half_width_m..=s.half_width_m);
            let v = self.rng.random_range(-s.half_width_m..=s.half_width_m);
            let z = self.rng.random_range(lo..=hi);
            p = if pick < 2.0 * top_bottom {
                Vector3::new(u, v, if pick < top_bottom { lo } else { hi })
            } else {
                let face = ((pick - 2.0 * top_bottom) / sides) as usize;
                let e = if face.is_multiple_of(2) {
                    -s.half_width_m
                } else {
                    s.half_width_m
                };
                if face < 2 {
                    Vector3::new(e, u, z)
                } else {
                    Vector3::new(u, e, z)
                }
            };
        }
        let mut angle = || -> f64 {
            match self.cfg.region {
                Region::T => {
                    let a = s.t_rotation_deg.to_radians();
                    self.rng.random_range(-a..=a)
                }
                Region::G => {
                    let m = self
                        .rng
                        .random_range(s.g_rotation_min_deg..=s.g_rotation_max_deg)
                        .to_radians();
                    if self.rng.random_bool(0.5) { m } else { -m }
                }
            }
        };
        let r = if planar {
            Rotation3::from_axis_angle(&Vector3::z_axis(), angle())
        } else {
            // "a rotation of ±20° is added for each axis": R = R_z·R_y·R_x.
            let (a, b, c) = (angle(), angle(), angle());
            Rotation3::from_euler_angles(a, b, c)
        };
        Pose { p, r }
    }

    fn out_of_bounds(&self) -> bool {
        let s = &self.cfg.start;
        let up = self.geometry.up();
        let p = &self.pose.p;
        let across_ok = (0..3)
            .filter(|&i| i != up && !(self.geometry.planar && i == 2))
            .all(|i| p[i].abs() <= s.bounds_half_width_m);
        // Below the hole's floor only by tunnelling through it.
        let floor = -(BELOW_GOAL_M);
        !(p.iter().all(|v| v.is_finite()) && across_ok && p[up] <= s.bounds_top_m && p[up] >= floor)
    }
}

/// How far below the goal the peg may be before the episode ends out of bounds (it can only
/// get there through the floor).
const BELOW_GOAL_M: f64 = 0.1;

fn build_physics(geometry: &Geometry, cfg: &InsertionConfig) -> Box<dyn Physics> {
    match cfg.env {
        InsertionKind::Box2d | InsertionKind::Lshape2d => Box::new(PlanarWorld::new(geometry, cfg)),
        InsertionKind::Box3d => Box::new(SpatialWorld::new(geometry, cfg)),
        InsertionKind::PandaStick | InsertionKind::PandaLshape => {
            Box::new(PandaWorld::new(geometry, cfg))
        }
    }
}

fn spec(cfg: &InsertionConfig) -> EnvSpec {
    let c = &cfg.control;
    let (m, a) = (c.max_delta_m as f32, c.max_delta_rad as f32);
    let action = if cfg.env.is_planar() {
        BoxSpace {
            shape: vec![3],
            low: vec![-m, -m, -a],
            high: vec![m, m, a],
            names: vec!["dx".into(), "dy".into(), "dtheta".into()],
            units: vec!["m".into(), "m".into(), "rad".into()],
        }
    } else {
        BoxSpace {
            shape: vec![6],
            low: vec![-m, -m, -m, -a, -a, -a],
            high: vec![m, m, m, a, a, a],
            names: ["dx", "dy", "dz", "drx", "dry", "drz"]
                .map(String::from)
                .to_vec(),
            units: ["m", "m", "m", "rad", "rad", "rad"]
                .map(String::from)
                .to_vec(),
        }
    };
    let s = &cfg.start;
    let b = s.bounds_half_width_m.max(s.bounds_top_m) as f32;
    let mut names: Vec<String> = ["x", "y", "z"].map(String::from).to_vec();
    let mut units: Vec<String> = vec!["m".into(); 3];
    for i in 0..3 {
        for j in 0..3 {
            names.push(format!("R{i}{j}"));
            units.push("1".into());
        }
    }
    let mut low = vec![-b; 3];
    low.extend([-1.0f32; 9]);
    let mut high = vec![b; 3];
    high.extend([1.0f32; 9]);
    EnvSpec {
        task: crate::TaskKind::Insertion,
        fidelity: cfg.env.name().into(),
        observation: ObservationSpace::Box(BoxSpace {
            shape: vec![12],
            low,
            high,
            names,
            units,
        }),
        action,
        dt_s: (1.0 / c.policy_hz) as f32,
        max_episode_steps: cfg.max_episode_steps,
        mirror: mirror_x(cfg.env),
    }
}

/// The reflection x ↦ −x (M = diag(−1, 1, 1)) for the envs it maps onto themselves: the
/// square pegs and holes, centred on x = 0, with start regions symmetric in x (Box2D,
/// Box3D). Not the L-shapes (the L points one way) nor the Panda (its base stands aside).
/// Position (−x, y, z); rotation M·R·M, which flips R_ij where exactly one of i, j is x;
/// action Δp ↦ M·Δp and the rotation (Δθ in 2D, a rotation vector in 3D, an axial vector)
/// ↦ det(M)·M·Δr = (Δr_x, −Δr_y, −Δr_z).
fn mirror_x(kind: InsertionKind) -> Option<Mirror> {
    let mut observation_sign = vec![-1.0, 1.0, 1.0];
    for i in 0..3 {
        for j in 0..3 {
            observation_sign.push(if (i == 0) != (j == 0) { -1.0 } else { 1.0 });
        }
    }
    let action_sign = match kind {
        InsertionKind::Box2d => vec![-1.0, 1.0, -1.0],
        InsertionKind::Box3d => vec![-1.0, 1.0, 1.0, 1.0, -1.0, -1.0],
        _ => return None,
    };
    Some(Mirror {
        about: "x ↦ −x".into(),
        observation_sign,
        action_sign,
    })
}

impl Env for InsertionEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        // A fresh world per episode: no contact caches or warm starts carry over, so an
        // episode depends on its seed alone.
        self.physics = build_physics(&self.geometry, &self.cfg);
        let start = self.sample_start();
        self.physics.place(&start);
        self.pose = self.physics.pose();
        self.steps = 0;
        self.outcome = Outcome::Running;
        self.done = false;
        self.max_penetration = 0.0;
        if let Observation::Vector(buf) = &mut self.obs {
            self.pose.observation(buf);
        }
        self.obs.clone()
    }

    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError> {
        if self.done {
            return Err(TaskError::NeedsReset);
        }
        self.spec.action.validate(action)?;
        let target = self
            .pose
            .commanded(action, self.geometry.planar, &self.cfg.control);
        for _ in 0..self.cfg.control.substeps() {
            self.physics.substep(&target);
            if self.track_penetration {
                self.max_penetration = self.max_penetration.max(self.penetration_m());
            }
        }
        self.pose = self.physics.pose();
        self.steps += 1;
        let r = &self.cfg.reward;
        let mut reward = shaped_reward(r, &self.pose, self.physics.joint_speed_sq());
        self.outcome = if self.out_of_bounds() {
            reward += r.out_of_bounds;
            Outcome::OutOfBounds
        } else if at_goal(r, &self.pose) {
            reward += r.goal_bonus;
            Outcome::Goal
        } else {
            Outcome::Running
        };
        let terminated = self.outcome != Outcome::Running;
        let truncated = !terminated && self.steps >= self.cfg.max_episode_steps;
        self.done = terminated || truncated;
        if let Observation::Vector(buf) = &mut self.obs {
            self.pose.observation(buf);
        }
        out.fill(&self.obs, reward as f32, terminated, truncated, self.steps);
        out.info.task = TaskInfo::Insertion(InsertionInfo {
            goal_reached: self.outcome == Outcome::Goal,
            out_of_bounds: self.outcome == Outcome::OutOfBounds,
        });
        Ok(())
    }

    fn observe_into(&self, out: &mut Observation) {
        out.clone_from(&self.obs);
    }

    /// 2D tasks: the x–y plane, hole blocks as surfaces, peg parts as rotated boxes. 3D tasks:
    /// an orthographic front view (x right, z up; looking along +y), the hole as its section
    /// at y = 0 and each peg part as the convex hull of its projected corners, drawn over
    /// the hole so the peg stays visible inside it.
    fn scene(&mut self) -> Scene<'_> {
        self.surfaces.clear();
        self.polygons.clear();
        if self.geometry.planar {
            self.planar_scene();
        } else {
            self.front_view();
        }
        let s = &self.cfg.start;
        let w = s.bounds_half_width_m.min(0.25) as f32;
        let top = (s.low_m + s.height_m + s.g_shift_m + 0.05) as f32;
        let mut bounds: (f32, f32, f32, f32) = (-w, -0.1, w, top);
        // The arm, if any, stays in the picture.
        for p in self.polygons.iter().flat_map(|p| &p.points) {
            bounds.0 = bounds.0.min(p.0 - 0.02);
            bounds.1 = bounds.1.min(p.1 - 0.02);
            bounds.2 = bounds.2.max(p.0 + 0.02);
            bounds.3 = bounds.3.max(p.1 + 0.02);
        }
        Scene {
            bounds,
            surfaces: &self.surfaces,
            parcels: &[],
            goal_lines: &[],
            polygons: &self.polygons,
            speed_scale_mps: 1.0,
        }
    }
}

impl InsertionEnv {
    fn planar_scene(&mut self) {
        self.surfaces.extend(self.geometry.hole.iter().map(|b| {
            let r = (
                b.min.x as f32,
                b.min.y as f32,
                b.max.x as f32,
                b.max.y as f32,
            );
            Surface::belt(r, 0.0, 0.0, false)
        }));
        for b in &self.geometry.peg {
            let corners = b
                .corners()
                .iter()
                .map(|c| {
                    let w = self.pose.r * c + self.pose.p;
                    (w.x as f32, w.y as f32)
                })
                .collect();
            self.polygons.push(Polygon::hull(corners, PEG_COLOUR));
        }
    }

    fn front_view(&mut self) {
        const HOLE: [u8; 3] = [70, 72, 80];
        const ARM: [u8; 3] = [150, 170, 195];
        // The arm first (behind the hole's section and the peg): each capsule as the hull
        // of its end circles, projected.
        let mut segments = Vec::new();
        self.physics.arm_segments(&mut segments);
        for (a, b, r) in segments {
            let points = [a, b]
                .iter()
                .flat_map(|c| {
                    (0..12).map(move |k| {
                        let t = k as f64 * std::f64::consts::TAU / 12.0;
                        ((c.x + r * t.cos()) as f32, (c.z + r * t.sin()) as f32)
                    })
                })
                .collect();
            self.polygons.push(Polygon::hull(points, ARM));
        }
        // The hole as its section through the goal (y = 0), so the opening shows.
        for b in self
            .geometry
            .hole
            .iter()
            .filter(|b| b.min.y <= 0.0 && 0.0 <= b.max.y)
        {
            let (x0, z0, x1, z1) = (
                b.min.x as f32,
                b.min.z as f32,
                b.max.x as f32,
                b.max.z as f32,
            );
            self.polygons.push(Polygon {
                points: vec![(x0, z0), (x1, z0), (x1, z1), (x0, z1)],
                colour: HOLE,
            });
        }
        for b in &self.geometry.peg {
            let corners: Vec<(f32, f32)> = b
                .corners()
                .iter()
                .map(|c| {
                    let w = self.pose.r * c + self.pose.p;
                    (w.x as f32, w.z as f32)
                })
                .collect();
            self.polygons.push(Polygon::hull(corners, PEG_COLOUR));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insertion::config::InsertionKind;

    fn env(kind: InsertionKind) -> InsertionEnv {
        InsertionEnv::new(InsertionConfig::new(kind, Region::T), 7).unwrap()
    }

    #[test]
    fn a_peg_sunk_into_the_rim_is_moved_out_to_the_slop() {
        for kind in [
            InsertionKind::Box2d,
            InsertionKind::Box3d,
            InsertionKind::PandaStick,
        ] {
            for on in [true, false] {
                let mut cfg = InsertionConfig::new(kind, Region::T);
                cfg.physics.depenetration = on;
                let slop = cfg.physics.depenetration_slop_m;
                let clearance = cfg.clearance();
                let mut env = InsertionEnv::new(cfg, 0).unwrap();
                let g = env.geometry().clone();
                let up = if g.planar { 1 } else { 2 };
                // 2 mm past the clearance aside, its bottom 2 mm below the rim's top.
                let mut p = g.entry;
                p[0] += clearance + 0.002;
                p[up] = g.top + g.peg_below - 0.002;
                env.place(&Pose {
                    p,
                    r: Rotation3::identity(),
                })
                .unwrap();
                assert!(env.penetration_m() > 1.5e-3, "{kind:?}");
                let zero = vec![0.0; env.spec().action.dim()];
                env.step(&zero).unwrap();
                if on {
                    assert!(env.depenetrations() > 0, "{kind:?}");
                    assert!(
                        env.penetration_m() <= slop + 1e-6,
                        "{kind:?}: {:.3} mm",
                        env.penetration_m() * 1e3
                    );
                } else {
                    assert_eq!(env.depenetrations(), 0, "{kind:?}");
                }
            }
        }
    }

    #[test]
    fn one_seed_one_trajectory() {
        let mut a = env(InsertionKind::Box2d);
        let mut b = env(InsertionKind::Box2d);
        // Different histories before the episode must not matter.
        a.reset(99);
        a.step(&[0.05, -0.05, 0.2]).unwrap();
        let (oa, ob) = (a.reset(3), b.reset(3));
        assert_eq!(oa, ob);
        for t in 0..30 {
            let act = [0.03 * (t as f32).sin(), -0.04, 0.1 * (t as f32).cos()];
            let (sa, sb) = (a.step(&act).unwrap(), b.step(&act).unwrap());
            assert_eq!(sa, sb, "step {t}");
            if sa.done() {
                break;
            }
        }
    }

    /// The declared mirror is a symmetry of the physics: from a start and its reflection,
    /// reflected actions give reflected observations and the same rewards — the scripted
    /// insertion to the bottom of the hole, and the first steps of random actions (every
    /// action component at random). Random actions pressed onto the block diverge after the
    /// first touch: contact rounding grows chaotically, up to ~1 cm within 60 steps.
    #[test]
    fn mirrored_starts_and_actions_give_mirrored_trajectories() {
        use crate::controllers::make_controller;
        for kind in [InsertionKind::Box2d, InsertionKind::Box3d] {
            let scenario = crate::Scenario::Insertion(InsertionConfig::new(kind, Region::T));
            let (mut a, mut b) = (env(kind), env(kind));
            let m = a
                .spec()
                .mirror
                .clone()
                .expect("Box2D and Box3D declare x ↦ −x");
            assert_eq!(m.observation_sign.len(), 12);
            assert_eq!(m.action_sign.len(), a.spec().action.dim());
            let (mut compared, mut goals) = (0, 0);
            for name in ["scripted", "random"] {
                let mut ctl = make_controller(name, &scenario, a.spec(), 0).unwrap();
                let mut action = vec![0.0f32; m.action_sign.len()];
                for seed in 0..5 {
                    let mut oa = a.reset(seed).values().to_vec();
                    b.reset(seed);
                    let mut start = oa.clone();
                    Mirror::apply(&m.observation_sign, &mut start);
                    b.place(&Pose::from_observation(&start)).unwrap();
                    let steps = if name == "random" { 2 } else { 60 };
                    for _ in 0..steps {
                        ctl.act(&Observation::Vector(oa.clone()), &mut action);
                        let mut mirrored = action.clone();
                        Mirror::apply(&m.action_sign, &mut mirrored);
                        let (sa, sb) = (a.step(&action).unwrap(), b.step(&mirrored).unwrap());
                        let mut ob = sb.obs.values().to_vec();
                        Mirror::apply(&m.observation_sign, &mut ob);
                        oa = sa.obs.values().to_vec();
                        for (x, y) in oa.iter().zip(&ob) {
                            assert!(
                                (x - y).abs() < 1e-4,
                                "{kind:?} {name} seed {seed}: {oa:?} vs {ob:?}"
                            );
                        }
                        assert!(
                            (sa.reward - sb.reward).abs() < 1e-4,
                            "{kind:?} {name} seed {seed}"
                        );
                        assert_eq!(sa.done(), sb.done(), "{kind:?} {name} seed {seed}");
                        compared += 1;
                        if sa.done() {
                            goals += sa.info.task.goal_reached() as usize;
                            break;
                        }
                    }
                }
            }
            assert_eq!(goals, 5, "{kind:?}: the scripted insertions succeed");
            assert!(compared > 50, "{kind:?}: {compared} steps compared");
        }
    }

    #[test]
    fn starts_lie_in_the_regions() {
        for region in [Region::T, Region::G] {
            let cfg = InsertionConfig::new(InsertionKind::Lshape2d, region);
            let s = cfg.start.clone();
            let mut e = InsertionEnv::new(cfg, 0).unwrap();
            for seed in 0..200 {
                e.reset(seed);
                let p = e.pose();
                let shift = if region == Region::G {
                    s.g_shift_m
                } else {
                    0.0
                };
                assert!(p.p.x.abs() <= s.half_width_m + 1e-9);
                assert!(p.p.y >= s.low_m + shift - 1e-9);
                assert!(p.p.y <= s.low_m + shift + s.height_m + 1e-9);
                let deg = p.theta().to_degrees().abs();
                match region {
                    Region::T => assert!(deg <= s.t_rotation_deg + 1e-6),
                    Region::G => assert!(
                        (s.g_rotation_min_deg - 1e-6..=s.g_rotation_max_deg + 1e-6).contains(&deg)
                    ),
                }
            }
        }
    }

    #[test]
    fn a_free_peg_tracks_its_target() {
        // Nothing in the way: from the start, hold a pose 2 cm up and 1 cm aside.
        let mut e = env(InsertionKind::Box2d);
        e.reset(1);
        let start = e.pose();
        let target = Pose::planar(start.p.x + 0.01, start.p.y + 0.02, 0.0);
        for _ in 0..10 {
            let mut act = [0.0f32; 3];
            crate::insertion::pose::toward(&e.pose(), &target, true, &e.cfg.control, &mut act);
            e.step(&act).unwrap();
        }
        let (dp, dr) = e.pose().error_to(&target);
        assert!(dp.norm() < 1e-3, "position error {}", dp.norm());
        assert!(dr.norm() < 1e-2, "rotation error {}", dr.norm());
    }

    #[test]
    fn bad_actions_are_refused_and_change_nothing() {
        let mut e = env(InsertionKind::Box2d);
        let before = e.pose();
        assert!(matches!(
            e.step(&[0.0, 0.0]),
            Err(TaskError::ActionLength { .. })
        ));
        let err = e.step(&[0.0, f32::NAN, 0.0]).unwrap_err();
        assert_eq!(err.field(), "action[1]");
        let nan = Pose::planar(f64::NAN, 0.0, 0.0);
        assert_eq!(e.place(&nan).unwrap_err().field(), "pose");
        assert_eq!(e.pose(), before);
    }

    #[test]
    fn flying_off_ends_the_episode_out_of_bounds() {
        let mut e = env(InsertionKind::Box2d);
        let mut last = None;
        for _ in 0..40 {
            let s = e.step(&[0.1, 0.1, 0.0]).unwrap();
            if s.done() {
                last = Some(s);
                break;
            }
        }
        let s = last.expect("left the workspace within 40 steps");
        let outcome = s.info.task.insertion().copied().unwrap();
        assert!(s.terminated && outcome.out_of_bounds && !outcome.goal_reached);
        assert!(s.reward < -99.0);
        assert_eq!(e.outcome(), Outcome::OutOfBounds);
        assert!(matches!(e.step(&[0.0; 3]), Err(TaskError::NeedsReset)));
    }

    #[test]
    fn frames_show_the_peg_where_it_is() {
        use crate::render::Renderer;
        for kind in [
            InsertionKind::Box2d,
            InsertionKind::Lshape2d,
            InsertionKind::Box3d,
        ] {
            let mut e = env(kind);
            let r = Renderer::new(200, 160);
            let peg_pixels = |img: &image::RgbImage| {
                let bg = img.get_pixel(0, 0).0;
                let hole = img.get_pixel(100, 150).0;
                img.pixels().filter(|p| p.0 != bg && p.0 != hole).count()
            };
            let before = r.render(&e.scene());
            assert!(peg_pixels(&before) > 10, "{kind:?}: no peg drawn");
            let dim = e.spec().action.dim();
            let mut act = vec![0.0f32; dim];
            act[0] = 0.05;
            for _ in 0..5 {
                e.step(&act).unwrap();
            }
            let after = r.render(&e.scene());
            assert_ne!(before, after, "{kind:?}: the frame did not follow the peg");
        }
    }

    #[test]
    fn panda_frames_show_the_arm_the_peg_and_the_hole() {
        use crate::render::Renderer;
        let mut e = env(InsertionKind::PandaLshape);
        let r = Renderer::new(320, 320);
        let count = |img: &image::RgbImage, c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        let before = r.render(&e.scene());
        for (what, colour) in [
            ("arm", [150, 170, 195]),
            ("peg", [205, 160, 105]),
            ("hole", [70, 72, 80]),
        ] {
            assert!(count(&before, colour) > 20, "no {what} drawn");
        }
        for _ in 0..5 {
            e.step(&[0.05, 0.0, 0.05, 0.0, 0.0, 0.0]).unwrap();
        }
        assert_ne!(
            before,
            r.render(&e.scene()),
            "the frame did not follow the arm"
        );
    }

    #[test]
    fn a_panda_step_costs_less_than_leaving_the_workspace_per_step() {
        // The reward trap of `RewardConfig`: if an episode of step costs exceeded the −100
        // out-of-bounds penalty, flying out at once would pay best. π_BASE moves the arm as
        // fast as the action box allows; no step of it may cost 1 (= 100 / 100 steps).
        let mut e = env(InsertionKind::PandaStick);
        let limit = -e.cfg.reward.out_of_bounds / e.cfg.max_episode_steps as f64;
        for seed in 0..3 {
            let mut obs = e.reset(seed);
            let mut act = [0.0f32; 6];
            loop {
                let pose = Pose::from_observation(obs.values());
                crate::insertion::pose::linear_attractor(&pose, false, &e.cfg.control, &mut act);
                let s = e.step(&act).unwrap();
                if s.done() {
                    break;
                }
                assert!(f64::from(s.reward) > -limit, "a step cost {}", -s.reward);
                obs = s.obs;
            }
        }
    }

    #[test]
    fn box3d_starts_on_the_surfaces_of_its_region() {
        let cfg = InsertionConfig::new(InsertionKind::Box3d, Region::T);
        let s = cfg.start.clone();
        let mut e = InsertionEnv::new(cfg, 0).unwrap();
        for seed in 0..100 {
            e.reset(seed);
            let p = e.pose().p;
            // The physics holds poses in f32: faces to within 1 µm.
            let on_face = (p.x.abs() - s.half_width_m).abs() < 1e-6
                || (p.y.abs() - s.half_width_m).abs() < 1e-6
                || (p.z - s.low_m).abs() < 1e-6
                || (p.z - s.low_m - s.height_m).abs() < 1e-6;
            assert!(on_face, "{p:?} not on a face of 𝒯");
            assert!(p.x.abs() <= s.half_width_m + 1e-6 && p.y.abs() <= s.half_width_m + 1e-6);
        }
    }
}
