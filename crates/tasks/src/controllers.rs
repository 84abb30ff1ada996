//! Baseline controllers, no learning: the floor learners must beat and the proof that the
//! tasks are solvable. Each acts on the observation alone (plus the scenario's geometry), so it
//! can run against a real line fed by the vision service.
//!
//! - singulation `greedy`: after Kim (seed 000 §1, §3, ref. [4]): "adjusting the velocity of
//!   conveyors according to the distance between the aligned area and the parcel with the
//!   highest priority". Our formalisation: parcels are ranked by distance to the alignment
//!   area (the observation's order); the first runs at U_max; each next one runs at
//!   `U_max · clamp(g / (PI·(1 + margin)), 0, 1)`, g being its gap to the nearest
//!   higher-ranked parcel along x, and never faster than that parcel while the gap is short;
//!   every belt takes the speed of the highest-ranked parcel on it; empty belts run at U_max.
//! - sorting `heuristic`: a speed gradient along the travel direction (cells further along
//!   run faster, so parcels accelerate in the order they must leave and gaps stretch), with a
//!   parcel whose gap to the parcel ahead is short slowed in proportion; all cells point
//!   straight ahead.
//! - insertion `linear_attractor`: π_BASE of seed 002 §4.2, Δx with x + Δx = x_GOAL, clipped;
//! - insertion `scripted`: above the opening → align → descend, then sideways for the
//!   L-shapes (the proof that every insertion task is solvable in our physics);
//! - insertion `scripted_slide`: the same, but from 1 cm inside the opening it pushes firmly
//!   toward a point below the goal by the lateral distance left (ours), so an L slides down
//!   the shaft's wall and along the floor under the overhang: the same way in without the
//!   sharp turn at the bottom, a field a smooth policy (the MSVF) can be fitted to (it solves
//!   every simulated task from T but PandaLShape, where the 5 mm clearance lets the peg tilt
//!   ~6° and wedge 3–5 mm above the floor in a tenth to a fifth of the episodes);
//! - insertion `scripted_funnel`: `scripted_slide` with its hold-until-aligned above the
//!   opening made a smooth funnel (descend by exp(−misalignment) of the way);
//! - `random`: uniform in the action box (seeded); `zero`: all zeros.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{EnvSpec, Observation};
use crate::error::TaskError;
use crate::insertion::pose::{linear_attractor, toward};
use crate::insertion::{ControlConfig, Geometry, InsertionConfig, Pose};
use crate::singulation::{BeltArray, SingulationConfig};
use crate::sorting::{AmsLayout, SortingConfig};
use crate::task::Scenario;

/// A policy without learning.
pub trait Controller: Send {
    /// Writes the action for `obs` into `out` (length = action dim).
    fn act(&mut self, obs: &Observation, out: &mut [f32]);
}

/// Names of the controllers that exist for `task`.
pub fn controller_names(task: &str) -> &'static [&'static str] {
    match task {
        "singulation" => &["greedy", "random", "zero"],
        "sorting" => &["heuristic", "random", "zero"],
        "insertion" => &[
            "linear_attractor",
            "scripted",
            "scripted_slide",
            "scripted_funnel",
            "random",
            "zero",
        ],
        "pendulum" => &["random", "zero"],
        _ => &[],
    }
}

/// Builds the controller `name` for a scenario.
pub fn make_controller(
    name: &str,
    scenario: &Scenario,
    spec: &EnvSpec,
    seed: u64,
) -> Result<Box<dyn Controller>, TaskError> {
    Ok(match (name, scenario) {
        ("zero", _) => Box::new(Zero),
        ("random", _) => Box::new(Random {
            rng: ChaCha8Rng::seed_from_u64(seed),
            low: spec.action.low.clone(),
            high: spec.action.high.clone(),
        }),
        ("greedy", Scenario::Singulation(cfg)) => Box::new(Greedy::new(cfg)),
        ("heuristic", Scenario::Sorting(cfg)) => Box::new(Heuristic::new(cfg)),
        ("linear_attractor", Scenario::Insertion(cfg)) => Box::new(LinearAttractor {
            planar: cfg.env.is_planar(),
            control: cfg.control.clone(),
        }),
        ("scripted", Scenario::Insertion(cfg)) => Box::new(ScriptedInsertion::new(cfg)),
        ("scripted_slide", Scenario::Insertion(cfg)) => {
            Box::new(ScriptedInsertion::new(cfg).sliding(1.0))
        }
        ("scripted_funnel", Scenario::Insertion(cfg)) => {
            Box::new(ScriptedInsertion::new(cfg).sliding(1.0).funnel())
        }
        _ => {
            return Err(TaskError::UnknownName {
                field: "controller".into(),
                value: name.into(),
                expected: controller_names(scenario.task()).join(", "),
            });
        }
    })
}

/// All zeros.
pub struct Zero;

impl Controller for Zero {
    fn act(&mut self, _: &Observation, out: &mut [f32]) {
        out.fill(0.0);
    }
}

/// Uniform random actions.
pub struct Random {
    rng: ChaCha8Rng,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl Controller for Random {
    fn act(&mut self, _: &Observation, out: &mut [f32]) {
        for ((o, &lo), &hi) in out.iter_mut().zip(&self.low).zip(&self.high) {
            *o = lo + (hi - lo) * self.rng.random::<f32>();
        }
    }
}

/// Kim's greedy singulation controller (see the module docs).
pub struct Greedy {
    rects: Vec<(f32, f32, f32, f32)>,
    u_max: f32,
    target_gap_m: f32,
    /// Observation normalisation of x and y, metres.
    scale: (f32, f32),
    speeds: Vec<f32>,
    boxes: Vec<(f32, f32, f32, f32)>,
}

impl Greedy {
    /// The greedy controller for a singulation scenario.
    pub fn new(cfg: &SingulationConfig) -> Self {
        let array = BeltArray::new(&cfg.array);
        let o = &cfg.observation;
        Self {
            rects: array.action_rects(),
            u_max: cfg.array.u_max_mps,
            target_gap_m: cfg.reward.pass_interval_m * (1.0 + cfg.greedy.margin),
            scale: (o.x_scale_m, o.y_scale_m),
            speeds: Vec::new(),
            boxes: Vec::new(),
        }
    }
}

impl Controller for Greedy {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let (xs, ys) = self.scale;
        self.boxes.clear();
        self.boxes.extend(
            obs.values()
                .chunks_exact(5)
                .map(|p| (p[0] * xs, p[1] * xs, p[2] * ys, p[3] * ys)),
        );
        self.speeds.clear();
        for i in 0..self.boxes.len() {
            let (_, x_max, _, _) = self.boxes[i];
            // Nearest higher-ranked parcel along x.
            let ahead = (0..i)
                .min_by(|&a, &b| (self.boxes[a].0 - x_max).total_cmp(&(self.boxes[b].0 - x_max)));
            let speed = match ahead {
                None => self.u_max,
                Some(j) => {
                    let gap = self.boxes[j].0 - x_max;
                    let ramp = self.u_max * (gap / self.target_gap_m).clamp(0.0, 1.0);
                    if gap < self.target_gap_m {
                        ramp.min(self.speeds[j])
                    } else {
                        ramp
                    }
                }
            };
            self.speeds.push(speed);
        }
        for (o, &(x0, y0, x1, y1)) in out.iter_mut().zip(&self.rects) {
            *o = self
                .boxes
                .iter()
                .zip(&self.speeds)
                .find(|((a0, a1, b0, b1), _)| *a0 < x1 && x0 < *a1 && *b0 < y1 && y0 < *b1)
                .map_or(self.u_max, |(_, &s)| s);
        }
    }
}

/// The sorting heuristic (see the module docs).
pub struct Heuristic {
    layout: AmsLayout,
    v_min: f32,
    v_max: f32,
    target_gap_m: f32,
    parcels: Vec<(f32, f32, f32, f32)>,
}

impl Heuristic {
    /// The heuristic for a sorting scenario.
    pub fn new(cfg: &SortingConfig) -> Self {
        Self {
            layout: AmsLayout::new(cfg),
            v_min: cfg.module.feed_speed_mps,
            v_max: cfg.module.speed_max_mps,
            target_gap_m: cfg.heuristic.target_gap_m,
            parcels: Vec::new(),
        }
    }
}

impl Controller for Heuristic {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let l = &self.layout;
        let rows_total = (l.rows * l.modules) as f32;
        let straight = std::f32::consts::FRAC_PI_2;
        for cell in 0..l.cells() {
            let gi = (cell / l.columns) as f32;
            let s = 2 * l.slot(cell);
            out[s] = straight;
            out[s + 1] = self.v_min + (self.v_max - self.v_min) * (gi + 1.0) / rows_total;
        }
        self.parcels.clear();
        self.parcels.extend(
            obs.values()
                .chunks_exact(4)
                .filter(|c| c[2] > 0.0)
                .map(|c| (c[0], c[1], c[2], c[3])),
        );
        for &(x, y, _, len) in &self.parcels {
            let gap = self
                .parcels
                .iter()
                .filter(|q| q.1 > y)
                .map(|q| (q.1 - 0.5 * q.3) - (y + 0.5 * len))
                .reduce(f32::min);
            if let (Some(gap), Some(cell)) = (gap, l.cell_at(x, y))
                && gap < self.target_gap_m
            {
                let s = 2 * l.slot(cell) + 1;
                out[s] *= (gap / self.target_gap_m).clamp(0.0, 1.0);
            }
        }
    }
}

/// π_BASE of seed 002 §4.2 (see the module docs).
pub struct LinearAttractor {
    planar: bool,
    control: ControlConfig,
}

impl Controller for LinearAttractor {
    fn act(&mut self, obs: &Observation, out: &mut [f32]) {
        let pose = Pose::from_observation(obs.values());
        linear_attractor(&pose, self.planar, &self.control, out);
    }
}

/// The scripted insertion (see the module docs). Stateless: the phase follows from the pose.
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
