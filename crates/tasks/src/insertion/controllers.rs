//! The insertion baselines, without learning:
//!
//! - `linear_attractor`: π_BASE of seed 002 §4.2, Δx with x + Δx = x_GOAL, clipped;
//! - `scripted`: above the opening → align → descend, then sideways for the
//!   L-shapes (the proof that every insertion task is solvable in our physics);
//! - `scripted_slide`: the same, but from 1 cm inside the opening it pushes firmly
//!   toward a point below the goal by the lateral distance left (ours), so an L slides down
//!   the shaft's wall and along the floor under the overhang: the same way in without the
//!   sharp turn at the bottom, a field a smooth policy (the MSVF) can be fitted to (it solves
//!   every simulated task from T but PandaLShape, where the 5 mm clearance lets the peg tilt
//!   ~6° and wedge 3–5 mm above the floor in a tenth to a fifth of the episodes);
//! - `scripted_funnel`: `scripted_slide` with its hold-until-aligned above the
//!   opening made a smooth funnel (descend by exp(−misalignment) of the way);

use crate::controllers::Controller;
use crate::env::Observation;
use crate::insertion::pose::{linear_attractor, toward};
use crate::insertion::{ControlConfig, Geometry, InsertionConfig, Pose};

/// π_BASE of seed 002 §4.2 (the module docs).
pub struct LinearAttractor {
    planar: bool,
    control: ControlConfig,
}

impl LinearAttractor {
    /// π_BASE for an insertion scenario.
    pub fn new(cfg: &InsertionConfig) -> Self {
        Self {
            planar: cfg.env.is_planar(),
            control: cfg.control.clone(),
        }
    }
}

impl Controller for LinearAttractor {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let pose = Pose::from_observation(obs.values());
        linear_attractor(&pose, self.planar, &self.control, out);
    }
}

/// The scripted insertion (the module docs). Stateless: the phase follows from the pose.
pub struct ScriptedInsertion {
    geometry: Geometry,
    control: ControlConfig,
    /// Height above the opening at which the peg clears it whatever its rotation, metres.
    clear: f64,
    /// Inside the opening, aim this many times the lateral distance to the goal below it
    /// (0: the sharp turn at the bottom, `scripted`).
    aim_below: f64,
    /// `control` with [`Self::SLIDE_STEP_M`], for the slide.
    slide_control: ControlConfig,
    /// Above the opening, descend by exp(−misalignment) of the way instead of holding until
    /// aligned ([`Self::funnel`]).
    funnel: bool,
}

impl ScriptedInsertion {
    /// Lateral error below which the peg counts as aligned with the opening, metres (ours: a
    /// tenth of the 1 mm clearance, so the unchamfered edges are never hit).
    pub const ALIGNED_M: f64 = 1e-4;
    /// Rotation error below which the peg counts as aligned, radians (ours: 0.1°).
    pub const ALIGNED_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;
    /// Largest move per step, metres (ours: gentler than the action limit of 0.1 m).
    pub const STEP_M: f64 = 0.02;
    /// Largest move per step while sliding, metres (ours: with 2 cm the foot's friction on the
    /// wall tilts the peg across the 1 mm clearance, c/h ≈ 0.025 rad, and the two-point
    /// contact wedges it on the floor with the foot's tip under the overhang's edge in 13 of
    /// 20 LShape2D episodes from T; 5 cm pushes through in all of them).
    pub const SLIDE_STEP_M: f64 = 0.05;
    /// Depth below the opening at which the slide starts, metres (ours: a peg still tilted
    /// as it enters jams on the rim if pushed sideways there; by 1 cm it is aligned).
    pub const SLIDE_DEPTH_M: f64 = 0.01;
    /// The funnel's lateral scale, metres (ours: two clearances).
    pub const FUNNEL_M: f64 = 2e-3;
    /// The funnel's rotation scale, radians (ours: 2°).
    pub const FUNNEL_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

    /// The scripted controller for an insertion scenario.
    pub fn new(cfg: &InsertionConfig) -> Self {
        let geometry = Geometry::new(cfg.env, cfg.clearance());
        let radius = geometry.peg_radius();
        let mut control = cfg.control.clone();
        control.max_delta_m = control.max_delta_m.min(Self::STEP_M);
        let mut slide_control = cfg.control.clone();
        slide_control.max_delta_m = slide_control.max_delta_m.min(Self::SLIDE_STEP_M);
        Self {
            clear: geometry.top + radius + 0.005,
            geometry,
            control,
            aim_below: 0.0,
            slide_control,
            funnel: false,
        }
    }

    /// From [`Self::SLIDE_DEPTH_M`] inside the opening on, aims `c` × the lateral distance
    /// left below the goal, with steps up to [`Self::SLIDE_STEP_M`], instead of descending
    /// to the bottom and turning there (`scripted_slide`: c = 1; with 10 cm steps c = 0.5
    /// pushes at 63° to the vertical and stalls in all of 40 LShape2D episodes, c = 2 gets
    /// in, slower). From the shaft of an L the push then stays within the wall's friction
    /// cone (less than atan(1/μ) from the vertical, 68° at μ = 0.4) while the peg slides
    /// down the wall, and outside the floor's (more than atan(μ), 22°) once it is down:
    /// atan(1/c) = 45° at c = 1. The bottom-of-the-opening turn of `scripted` needs a
    /// field that turns by ~90° within 2 mm; this one bends over centimetres. For straight
    /// holes the goal is below the opening and nothing changes.
    pub fn sliding(mut self, c: f64) -> Self {
        self.aim_below = c;
        self
    }

    /// Above the opening, blends `scripted`'s two targets (hold the height, at least the
    /// clearing height, while aligning; descend to the bottom once aligned within 0.1 mm
    /// and 0.1°) by f = exp(−(e / [`Self::FUNNEL_M`] + θ / [`Self::FUNNEL_RAD`])) of the
    /// way down, e the lateral and θ the rotation error: a funnel, smooth where the switch
    /// is a step (`scripted_funnel`, with the slide).
    pub fn funnel(mut self) -> Self {
        self.funnel = true;
        self
    }
}

impl Controller for ScriptedInsertion {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let g = &self.geometry;
        let up = g.up();
        let pose = Pose::from_observation(obs.values());
        let mut lateral = pose.p - g.entry;
        lateral[up] = 0.0;
        let rot = pose.r.angle();
        let inside = pose.p[up] < g.top + g.peg_below - 1e-3;
        let mut target = Pose::goal();
        if self.aim_below > 0.0 && pose.p[up] < g.top + g.peg_below - Self::SLIDE_DEPTH_M {
            // The slide of [`Self::sliding`].
            let mut to_goal = target.p - pose.p;
            to_goal[up] = 0.0;
            target.p[up] -= self.aim_below * to_goal.norm();
            toward(&pose, &target, g.planar, &self.slide_control, out);
            return;
        }
        if pose.p[up] > g.entry[up] + 2e-3 {
            // Not at the bottom yet: descend when aligned or already in the opening,
            // otherwise align above it first.
            target.p = g.entry;
            let hold = pose.p[up].max(self.clear);
            if self.funnel && !inside {
                let f = (-(lateral.norm() / Self::FUNNEL_M + rot / Self::FUNNEL_RAD)).exp();
                target.p[up] = f * g.entry[up] + (1.0 - f) * hold;
            } else if !(inside || lateral.norm() < Self::ALIGNED_M && rot < Self::ALIGNED_RAD) {
                target.p[up] = hold;
            }
        }
        toward(&pose, &target, g.planar, &self.control, out);
    }
}
