//! The insertion scenario (seed 002 §4.1). Every default names its source: the paper where it
//! gives a number, "ours" where it is silent (it gives no part sizes, gains, weights or
//! tolerances).

use serde::{Deserialize, Serialize};

use crate::error::TaskError;
use crate::scenario::check_range;

/// The five environments of seed 002 §4.1 (Figure 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InsertionKind {
    /// A square peg into a square hole in the plane (x, y, rotation about z).
    Box2d,
    /// An L-shaped peg into an L-shaped hole in the plane: down the shaft, then sideways.
    Lshape2d,
    /// A cube into a square hole in full SE(3).
    Box3d,
    /// A stick held by the Franka Panda into a square hole.
    PandaStick,
    /// An L-shaped peg held by the Franka Panda into an L-shaped hole (5 mm clearance).
    PandaLshape,
}

impl InsertionKind {
    /// Every kind, in the paper's order.
    pub const ALL: [Self; 5] = [
        Self::Box2d,
        Self::Lshape2d,
        Self::Box3d,
        Self::PandaStick,
        Self::PandaLshape,
    ];

    /// The name used in configs and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Box2d => "box2d",
            Self::Lshape2d => "lshape2d",
            Self::Box3d => "box3d",
            Self::PandaStick => "panda_stick",
            Self::PandaLshape => "panda_lshape",
        }
    }

    /// Parses a command-line name.
    pub fn from_name(name: &str) -> Result<Self, TaskError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| TaskError::UnknownName {
                field: "env".into(),
                value: name.into(),
                expected: Self::ALL.map(Self::name).join(", "),
            })
    }

    /// Planar (x, y, θ) or spatial (SE(3)).
    pub fn is_planar(self) -> bool {
        matches!(self, Self::Box2d | Self::Lshape2d)
    }

    /// The clearance of seed 002 §4.1: "1mm tolerance" (Box2D, LShape2D, Box3D, PandaStick),
    /// "5mm tolerance" (PandaLShape). We read it as hole width − peg width.
    pub fn paper_clearance_m(self) -> f64 {
        match self {
            Self::PandaLshape => 0.005,
            _ => 0.001,
        }
    }
}

/// Which start region episodes begin in (seed 002 §4.1.4, §5.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Region {
    /// The training region 𝒯: a box above the hole, rotations ±20° per axis.
    #[serde(alias = "t")]
    T,
    /// The generalisation region 𝒢: above 𝒯, rotations ±[30°, 110°] per axis.
    #[serde(alias = "g")]
    G,
}

impl Region {
    /// `T` or `G`.
    pub fn name(self) -> &'static str {
        match self {
            Self::T => "T",
            Self::G => "G",
        }
    }

    /// Parses `T` or `G`.
    pub fn from_name(name: &str) -> Result<Self, TaskError> {
        match name {
            "T" | "t" => Ok(Self::T),
            "G" | "g" => Ok(Self::G),
            other => Err(TaskError::UnknownName {
                field: "region".into(),
                value: other.into(),
                expected: "T, G".into(),
            }),
        }
    }
}

/// An insertion scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsertionConfig {
    /// Always `"insertion"` in a scenario file.
    pub task: String,
    /// Which of the five environments.
    pub env: InsertionKind,
    /// Start region of every episode.
    #[serde(default = "default_region")]
    pub region: Region,
    /// Policy steps per episode before truncation (ours: 100 steps = 5 s at 20 Hz; seed 002
    /// gives none).
    #[serde(default = "default_max_steps")]
    pub max_episode_steps: u32,
    /// Hole width − peg width, metres; default the paper's for the env (see
    /// [`InsertionKind::paper_clearance_m`]).
    #[serde(default)]
    pub clearance_m: Option<f64>,
    /// The controller under the policy.
    #[serde(default)]
    pub control: ControlConfig,
    /// Contact and solver settings.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// Reward weights (eq. 5).
    #[serde(default)]
    pub reward: RewardConfig,
    /// Start regions.
    #[serde(default)]
    pub start: StartConfig,
    /// The Franka Panda (PandaStick, PandaLShape; ignored by the other envs).
    #[serde(default)]
    pub arm: ArmConfig,
}

fn default_region() -> Region {
    Region::T
}
fn default_max_steps() -> u32 {
    100
}

/// The impedance controller of §3.1.2 and the action limits of §4.1.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Policy rate, Hz (§4.1.2: "updates x_DES at 20 Hz").
    pub policy_hz: f64,
    /// Controller and physics rate, Hz (§4.1.2: "the low-level controller runs at 240 Hz").
    pub physics_hz: f64,
    /// K_P for position, 1/s² (ours: 40 rad/s natural frequency).
    pub kp_position: f64,
    /// K_D for position, 1/s (ours: critically damped, 2·√K_P).
    pub kd_position: f64,
    /// K_P for orientation, 1/s² (ours, as position).
    pub kp_rotation: f64,
    /// K_D for orientation, 1/s (ours, as position).
    pub kd_rotation: f64,
    /// Largest |Δp| per axis, metres (§4.1.2: ±0.1 m).
    pub max_delta_m: f64,
    /// Largest |Δr| per component, radians (§4.1.2: ±45°).
    pub max_delta_rad: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            policy_hz: 20.0,
            physics_hz: 240.0,
            kp_position: 1600.0,
            kd_position: 80.0,
            kp_rotation: 1600.0,
            kd_rotation: 80.0,
            max_delta_m: 0.1,
            max_delta_rad: std::f64::consts::FRAC_PI_4,
        }
    }
}

impl ControlConfig {
    /// Physics substeps per policy step (§4.1.2: twelve).
    pub fn substeps(&self) -> u32 {
        (self.physics_hz / self.policy_hz).round() as u32
    }
}

/// Contact and solver settings of the physics engine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Coulomb friction of peg and hole (§4.1: μ = 0.4, 3D-printed PLA).
    pub friction: f64,
    /// Peg mass, kg (ours: 0.1 kg, a 3D-printed part).
    pub peg_mass_kg: f64,
    /// Natural frequency of the contact constraint, Hz: higher is stiffer (§4.1: "modeled
    /// as stiff"; rapier's default for contacts with fixed bodies is 60). Unset: ours, 1,000
    /// in the plane and 3,000 in space — measured by the penetration tests of
    /// `tests/insertion.rs`: LShape2D pushed down stays under 0.2 mm at 1,000 and reaches
    /// 0.64 mm at 3,000; the arm pressing PandaLShape's peg into the rim sank it 1.3 mm at
    /// 1,000 and 0.2 mm at 3,000.
    pub contact_natural_frequency: Option<f64>,
    /// Damping ratio of the contact constraint (rapier's default: 10).
    pub contact_damping_ratio: f64,
    /// Solver iterations per physics step (rapier's default: 4; ours: 2, enough with the
    /// internal steps below — measured by the penetration test of `tests/insertion.rs`).
    pub solver_iterations: usize,
    /// Typical object size, metres: rapier scales its allowed penetration and prediction
    /// distance by it (ours: 1 cm, so the allowed linear error is 10 µm, well inside the
    /// 1 mm clearance).
    pub length_unit_m: f64,
    /// Contacts are generated this far before the shapes touch, metres (ours: 0.2 mm, under
    /// half the clearance).
    pub prediction_distance_m: f64,
    /// Largest distance any point of the peg may travel in one physics step, metres: each
    /// 240 Hz controller period is split into as many physics steps as the peg's speed needs,
    /// the controller's force held over them (ours: 0.5 mm, with `soft_ccd_m`; at one physics
    /// step per period a peg rotating into the opening's edge at full speed sank up to
    /// 2.8 mm into it before the contact caught it — `tests/insertion.rs` measures it).
    pub max_travel_per_step_m: f64,
    /// Cap on the physics steps per controller period.
    pub max_internal_steps: u32,
    /// Soft-CCD prediction distance of the peg, metres (0: off; ours: 1 cm): speculative
    /// contacts along the peg's motion only, so a fast peg is caught at the surface while
    /// the walls beside a peg sliding down the opening exert nothing. (A plain prediction
    /// distance that large makes every wall within 1 cm a contact and the peg sticks in
    /// the 1 mm clearance: the scripted insertion then fails.)
    pub soft_ccd_m: f64,
    /// How the 3D hole collides (ours: `hulls`; see [`HoleCollision`]).
    pub hole_collision: HoleCollision,
    /// After every physics step, move a peg that overlaps the hole's solid by more than
    /// `depenetration_slop_m` back out along the separating axis (ours: on;
    /// [`Depenetration`](super::geometry::Depenetration)). Rapier's contacts alone let a
    /// tilted, spinning box sink up to 1.5–2.6 mm into the rim in the 3D tasks (bench/notes/insertion.md,
    /// "No tunnelling"). The Panda's peg moves through its joints: Δq = J⁺·(Δp, 0).
    pub depenetration: bool,
    /// The overlap left to the engine's contacts, metres (ours: 0.4 mm: above the deepest
    /// the 2D tasks reach without the correction, 0.27 mm, so it never acts there; under the
    /// 0.5 mm of seed 002's issue).
    pub depenetration_slop_m: f64,
}

impl PhysicsConfig {
    /// The contact natural frequency in force, Hz (see `contact_natural_frequency`).
    pub fn contact_hz(&self, planar: bool) -> f64 {
        self.contact_natural_frequency
            .unwrap_or(if planar { 1000.0 } else { 3000.0 })
    }
}

/// The 3D hole's collision shape. Both are the solid of `solid::solid_around`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoleCollision {
    /// One convex polyhedron per block (default): a peg pressed tilted onto the opening's
    /// rim stays within 0.5 mm of the surface (`tests/insertion.rs`; 0.3 mm over 30
    /// pushed-down episodes on Box3D and PandaStick).
    Hulls,
    /// One watertight triangle mesh of the solid's surface (`FIX_INTERNAL_EDGES`): no seams
    /// between blocks, but a box pressed tilted onto the rim sinks 2.5–4 mm into it.
    Mesh,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            friction: 0.4,
            peg_mass_kg: 0.1,
            contact_natural_frequency: None,
            contact_damping_ratio: 10.0,
            solver_iterations: 2,
            length_unit_m: 0.01,
            prediction_distance_m: 0.0002,
            max_travel_per_step_m: 0.0005,
            max_internal_steps: 16,
            soft_ccd_m: 0.01,
            hole_collision: HoleCollision::Hulls,
            depenetration: true,
            depenetration_slop_m: 0.0004,
        }
    }
}

/// The reward of seed 002 §4.1.3, eq. 5:
///
/// r(x) = −ω_p·c_POS(x) − ω_r·‖δr‖² − ω_q̇·‖q̇‖²,  c_POS = w·‖δp‖² + v·log(‖δp‖² + α),
///
/// plus `goal_bonus` on reaching the goal and `out_of_bounds` on leaving the workspace.
/// The paper gives the structure and "ω_r > ω_q̇ ≥ ω_p", no values: these are ours, sized so
/// that a whole episode of the largest step costs (≈ 0.56 at 15 cm from the goal) stays
/// under the out-of-bounds penalty: otherwise flying out of the workspace at once is the
/// best return an agent can get (PPO found that within 20k steps at ω_p = 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// ω_p.
    pub omega_p: f64,
    /// ω_r (1/rad²).
    pub omega_r: f64,
    /// ω_q̇ (s²/rad²; Panda tasks only; ours: 0.005). Below the paper's "ω_q̇ ≥ ω_p" on
    /// purpose (§4.1.3: "depending on the number of degrees-of-freedom and number of robot
    /// joints, individual adaptations are needed"): at 0.1 a fast Panda episode costs ~11
    /// per step (‖q̇‖² ≈ 100 rad²/s² when π_BASE moves 0.1 m per step), so leaving the
    /// workspace at once (−100) pays better than trying; 0.005 keeps the worst step under 1.
    pub omega_qdot: f64,
    /// w, the L2 weight of c_POS (1/m²).
    pub w: f64,
    /// v, the Lorentzian (log) weight of c_POS.
    pub v: f64,
    /// α, the funnel width of c_POS (m²; ours: 1 cm squared).
    pub alpha: f64,
    /// Subtract v·log(α) so that c_POS(goal) = 0 and every step costs ≥ 0 (ours). Without
    /// it, c_POS < 0 near the goal, a step there earns more than the one-off goal bonus,
    /// and ending the episode (reaching the goal) is worth less than hovering beside it.
    pub zero_at_goal: bool,
    /// Reward on reaching the goal (§4.1.3: 1).
    pub goal_bonus: f64,
    /// Reward on leaving the workspace (§4.1.3: −100).
    pub out_of_bounds: f64,
    /// Success: position error below this, metres (ours: 2 mm).
    pub success_position_m: f64,
    /// Success: rotation error below this, radians (ours: 0.05 rad ≈ 2.9°).
    pub success_rotation_rad: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            omega_p: 0.1,
            omega_r: 0.2,
            omega_qdot: 0.005,
            w: 10.0,
            v: 1.0,
            alpha: 1e-4,
            zero_at_goal: true,
            goal_bonus: 1.0,
            out_of_bounds: -100.0,
            success_position_m: 0.002,
            success_rotation_rad: 0.05,
        }
    }
}

/// The Franka Panda under operational-space control (seed 002 §3.1.1: τ = Jᵀ·u with
/// u = M_x·ẍ, gravity off, no null-space task).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Clip the joint torques to Franka's limits τ_max (ours: on; the paper does not say).
    pub limit_torques: bool,
    /// Joint damping applied in the null space of the task, N·m·s/rad (§5.4: "the OSC was
    /// kept as simple as possible without any null space task": 0).
    pub null_space_damping: f64,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            limit_torques: true,
            null_space_damping: 0.0,
        }
    }
}

/// Start regions and workspace, in the goal frame (goal at the origin; z up in 3D, y up in
/// 2D). Seed 002 §4.1.4 gives the shape ("a box above the hole", rotations ±20°; in 3D
/// positions on the box's surfaces), §5.4 the generalisation region (above 𝒯, ±[30°, 110°]);
/// the sizes are ours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartConfig {
    /// Half-width of 𝒯 across the insertion axis, metres (ours: 5 cm).
    pub half_width_m: f64,
    /// Lowest point of 𝒯 above the goal along the insertion axis, metres (ours: 10 cm).
    pub low_m: f64,
    /// Height of 𝒯 along the insertion axis, metres (ours: 5 cm).
    pub height_m: f64,
    /// Largest rotation per axis in 𝒯, degrees (§4.1.4: 20).
    pub t_rotation_deg: f64,
    /// 𝒢 is 𝒯 shifted this far up, metres (ours: 10 cm).
    pub g_shift_m: f64,
    /// Smallest |rotation| per axis in 𝒢, degrees (§5.4: 30).
    pub g_rotation_min_deg: f64,
    /// Largest |rotation| per axis in 𝒢, degrees (§5.4: 110).
    pub g_rotation_max_deg: f64,
    /// Workspace half-width across the insertion axis, metres: beyond it the episode ends
    /// out of bounds (ours: 30 cm).
    pub bounds_half_width_m: f64,
    /// Workspace top above the goal, metres (ours: 50 cm).
    pub bounds_top_m: f64,
}

impl Default for StartConfig {
    fn default() -> Self {
        Self {
            half_width_m: 0.05,
            low_m: 0.10,
            height_m: 0.05,
            t_rotation_deg: 20.0,
            g_shift_m: 0.10,
            g_rotation_min_deg: 30.0,
            g_rotation_max_deg: 110.0,
            bounds_half_width_m: 0.30,
            bounds_top_m: 0.50,
        }
    }
}

impl InsertionConfig {
    /// The paper's setting of `env` from region `region`.
    pub fn new(env: InsertionKind, region: Region) -> Self {
        Self {
            task: "insertion".into(),
            env,
            region,
            max_episode_steps: default_max_steps(),
            clearance_m: None,
            control: ControlConfig::default(),
            physics: PhysicsConfig::default(),
            reward: RewardConfig::default(),
            start: StartConfig::default(),
            arm: ArmConfig::default(),
        }
    }

    /// Parses and checks a scenario file.
    pub fn from_toml(text: &str) -> Result<Self, TaskError> {
        let cfg: Self = crate::scenario::parse(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The clearance in force.
    pub fn clearance(&self) -> f64 {
        self.clearance_m
            .unwrap_or_else(|| self.env.paper_clearance_m())
    }

    /// Checks every value, naming the key of the first bad one.
    pub fn validate(&self) -> Result<(), TaskError> {
        if self.task != "insertion" {
            return Err(TaskError::scenario(
                "task",
                format!("expected \"insertion\", got \"{}\"", self.task),
            ));
        }
        check_range("max_episode_steps", self.max_episode_steps as f64, 1.0, 1e6)?;
        if let Some(c) = self.clearance_m {
            check_range("clearance_m", c, 1e-4, 0.02)?;
        }
        let c = &self.control;
        check_range("control.policy_hz", c.policy_hz, 0.1, 1e3)?;
        check_range("control.physics_hz", c.physics_hz, c.policy_hz, 1e5)?;
        let ratio = c.physics_hz / c.policy_hz;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return Err(TaskError::scenario(
                "control.physics_hz",
                format!(
                    "must be a whole multiple of control.policy_hz ({}), got {}",
                    c.policy_hz, c.physics_hz
                ),
            ));
        }
        check_range("control.kp_position", c.kp_position, 0.0, 1e7)?;
        check_range("control.kd_position", c.kd_position, 0.0, 1e5)?;
        check_range("control.kp_rotation", c.kp_rotation, 0.0, 1e7)?;
        check_range("control.kd_rotation", c.kd_rotation, 0.0, 1e5)?;
        check_range("control.max_delta_m", c.max_delta_m, 1e-4, 1.0)?;
        check_range(
            "control.max_delta_rad",
            c.max_delta_rad,
            1e-4,
            std::f64::consts::PI,
        )?;
        let p = &self.physics;
        check_range("physics.friction", p.friction, 0.0, 10.0)?;
        check_range("physics.peg_mass_kg", p.peg_mass_kg, 1e-4, 100.0)?;
        check_range(
            "physics.contact_natural_frequency",
            p.contact_hz(false),
            1.0,
            1e5,
        )?;
        check_range(
            "physics.contact_damping_ratio",
            p.contact_damping_ratio,
            0.0,
            1e3,
        )?;
        check_range(
            "physics.solver_iterations",
            p.solver_iterations as f64,
            1.0,
            100.0,
        )?;
        check_range("physics.length_unit_m", p.length_unit_m, 1e-4, 10.0)?;
        check_range(
            "physics.prediction_distance_m",
            p.prediction_distance_m,
            0.0,
            1.0,
        )?;
        check_range(
            "physics.max_travel_per_step_m",
            p.max_travel_per_step_m,
            1e-5,
            1.0,
        )?;
        check_range(
            "physics.max_internal_steps",
            p.max_internal_steps as f64,
            1.0,
            256.0,
        )?;
        check_range("physics.soft_ccd_m", p.soft_ccd_m, 0.0, 1.0)?;
        check_range(
            "physics.depenetration_slop_m",
            p.depenetration_slop_m,
            0.0,
            0.01,
        )?;
        let r = &self.reward;
        for (key, value) in [
            ("reward.omega_p", r.omega_p),
            ("reward.omega_r", r.omega_r),
            ("reward.omega_qdot", r.omega_qdot),
            ("reward.w", r.w),
            ("reward.v", r.v),
        ] {
            check_range(key, value, 0.0, 1e6)?;
        }
        check_range("reward.alpha", r.alpha, 1e-12, 1e3)?;
        check_range("reward.goal_bonus", r.goal_bonus, -1e6, 1e6)?;
        check_range("reward.out_of_bounds", r.out_of_bounds, -1e6, 1e6)?;
        check_range("reward.success_position_m", r.success_position_m, 1e-5, 0.1)?;
        check_range(
            "reward.success_rotation_rad",
            r.success_rotation_rad,
            1e-5,
            1.0,
        )?;
        let a = &self.arm;
        check_range("arm.null_space_damping", a.null_space_damping, 0.0, 1e3)?;
        let s = &self.start;
        check_range("start.half_width_m", s.half_width_m, 0.0, 1.0)?;
        check_range("start.low_m", s.low_m, 0.05, 1.0)?;
        check_range("start.height_m", s.height_m, 0.0, 1.0)?;
        check_range("start.t_rotation_deg", s.t_rotation_deg, 0.0, 180.0)?;
        check_range("start.g_shift_m", s.g_shift_m, 0.0, 1.0)?;
        check_range("start.g_rotation_min_deg", s.g_rotation_min_deg, 0.0, 180.0)?;
        check_range(
            "start.g_rotation_max_deg",
            s.g_rotation_max_deg,
            s.g_rotation_min_deg,
            180.0,
        )?;
        check_range(
            "start.bounds_half_width_m",
            s.bounds_half_width_m,
            s.half_width_m + 0.05,
            10.0,
        )?;
        let top = s.low_m + s.height_m + s.g_shift_m + 0.05;
        check_range("start.bounds_top_m", s.bounds_top_m, top, 10.0)?;
        Ok(())
    }
}
