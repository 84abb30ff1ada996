//! The sorting environment.
//!
//! **State** (seed 001 §4.1.3, eq. 2): per module, 4N values (N = n·m cells), cell k = i + j·n
//! holding [x, y, w, l] of the parcel whose barycentre lies on it — global barycentre x, y (m),
//! extent along x (w) and along y (l) — or zeros. When two barycentres share a cell the
//! parcel nearer the exit is shown (the paper says "at most one"; our choice).
//!
//! **Action** (eq. 4): per module, per cell in the same order, [a_r (rad), a_v (m/s)].
//!
//! **Reward**: Algorithm 2 over the parcels whose barycentre is in the rewarding area
//! [exit, exit + 1 m) ([`gap_reward`](super::reward::gap_reward)).
//!
//! **Goal line and accuracy**: when a parcel's barycentre crosses the last module's exit, its
//! gap along y to the nearest parcel ahead (all of them already at the fixed outfeed speed, so
//! the gap is final) is recorded; it is sorted correctly iff that gap exceeds `min_gap_m`
//! (the first parcel, with nothing ahead, counts as sorted). Parcels leave the simulation at the
//! end of the rewarding area.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{ArrivalConfig, ScoreGain, SortingConfig, SortingFidelity};
use super::kinematic::{AmsLayout, KinematicScratch, kinematic_step};
use super::reward::gap_reward;
use crate::conveyor::{
    ConveyorWorld, Crossing, GUIDE_THICKNESS_M, Interval, Parcel, ParcelGenerator, RigidConveyor,
    RigidParams, SurfaceField, gap_to_nearest_ahead,
};
use crate::env::{BoxSpace, Env, EnvSpec, Observation, ObservationSpace, ParcelWorld, Step};
use crate::error::TaskError;
use crate::render::{GoalLine, Scene, Surface};

/// Values per cell in the state.
pub const CELL_STATE_DIM: usize = 4;

/// Cell velocities of the dynamic fidelity as a surface field.
struct AmsSurface<'a> {
    layout: &'a AmsLayout,
    cell_v: &'a [(f32, f32)],
}

impl SurfaceField for AmsSurface<'_> {
    fn surface_velocity(&self, x: f32, y: f32) -> (f32, f32) {
        if !(0.0..=self.layout.width_m).contains(&x) {
            return (0.0, 0.0);
        }
        match self.layout.cell_at(x, y) {
            Some(c) => self.cell_v[c],
            None if y < 0.0 => (0.0, self.layout.feed_speed_mps),
            None => (0.0, self.layout.outfeed_speed_mps),
        }
    }
}

/// The sorting task.
pub struct SortingEnv {
    cfg: SortingConfig,
    spec: EnvSpec,
    layout: AmsLayout,
    generator: ParcelGenerator,
    rng: ChaCha8Rng,
    world: ConveyorWorld,
    next_release_step: u32,
    next_arrival_s: f64,
    time_s: f64,
    still_steps: u32,
    scratch: KinematicScratch,
    clipped: Vec<f32>,
    cell_v: Vec<(f32, f32)>,
    before_y: Vec<f32>,
    intervals: Vec<(f32, f32)>,
    obs: Observation,
    surfaces: Vec<Surface>,
    goal: [GoalLine; 2],
}

impl SortingEnv {
    /// An env for a checked scenario, reset with `seed`.
    pub fn new(cfg: SortingConfig, seed: u64) -> Result<Self, TaskError> {
        cfg.validate()?;
        let layout = AmsLayout::new(&cfg);
        let generator = ParcelGenerator::new(&cfg.generator.sizes, "generator.sizes")?;
        let spec = make_spec(&cfg, &layout, generator.max_side_m());
        let rigid = (cfg.fidelity == SortingFidelity::Dynamic).then(|| {
            let d = &cfg.dynamic;
            let (w, lo, hi) = (
                layout.width_m,
                -50.0,
                layout.exit_y_m + cfg.module.reward_area_m + 5.0,
            );
            RigidConveyor::new(
                RigidParams {
                    substeps: d.substeps,
                    slip_scale_mps: d.slip_scale_mps,
                    friction_scale: d.friction_scale,
                    sample_spacing_m: d.sample_spacing_m,
                    contact_friction: d.contact_friction,
                    solver_iterations: d.solver_iterations as usize,
                    ccd: d.ccd,
                },
                cfg.dt_s,
                // The module's side walls, continued along feed and outfeed.
                &[
                    (-GUIDE_THICKNESS_M, lo, 0.0, hi),
                    (w, lo, w + GUIDE_THICKNESS_M, hi),
                ],
            )
        });
        let (w, exit) = (layout.width_m, layout.exit_y_m);
        let end = exit + cfg.module.reward_area_m;
        let goal = [
            GoalLine {
                from: (0.0, exit),
                to: (w, exit),
            },
            GoalLine {
                from: (0.0, end),
                to: (w, end),
            },
        ];
        let cells = layout.cells();
        let mut env = Self {
            cfg,
            spec,
            layout,
            generator,
            rng: ChaCha8Rng::seed_from_u64(seed),
            world: ConveyorWorld::new(rigid),
            next_release_step: 0,
            next_arrival_s: 0.0,
            time_s: 0.0,
            still_steps: 0,
            scratch: KinematicScratch::default(),
            clipped: Vec::new(),
            cell_v: vec![(0.0, 0.0); cells],
            before_y: Vec::new(),
            intervals: Vec::new(),
            obs: Observation::Vector(vec![0.0; CELL_STATE_DIM * cells]),
            surfaces: Vec::new(),
            goal,
        };
        env.reset(seed);
        Ok(env)
    }

    /// The scenario.
    pub fn config(&self) -> &SortingConfig {
        &self.cfg
    }

    /// The module layout.
    pub fn layout(&self) -> &AmsLayout {
        &self.layout
    }

    /// Parcels on the module now (barycentre on a cell).
    pub fn parcels_on_module(&self) -> usize {
        self.module_range().len()
    }

    /// The index range of the parcels on the module (parcels are kept sorted by y, leading
    /// first, in both fidelities): those before it are past the exit, those after it on the
    /// feed.
    fn module_range(&self) -> std::ops::Range<usize> {
        let (exit, parcels) = (self.layout.exit_y_m, &self.world.parcels);
        parcels.partition_point(|p| p.y_m >= exit)..parcels.partition_point(|p| p.y_m >= 0.0)
    }

    /// Places one new parcel on the feed at a random lateral position, behind every parcel it
    /// would overlap along x, so it intersects nothing.
    fn spawn_one(&mut self) {
        let d = self.generator.draw(&mut self.rng);
        let (sx, sy) = (d.width_m, d.length_m);
        let hx = 0.5 * sx;
        let x = hx + (self.layout.width_m - sx).max(0.0) * self.rng.random::<f32>();
        let spacing = self.cfg.generator.min_spacing_m;
        let y_max = self
            .world
            .parcels
            .iter()
            .filter(|q| q.x_min() < x + hx && x - hx < q.x_max())
            .map(|q| q.y_min() - spacing)
            .fold(-spacing, f32::min);
        let mut p = Parcel::at_rest(self.world.next_id(), &d, (sx, sy), (x, y_max - 0.5 * sy));
        p.vy_mps = self.layout.feed_speed_mps;
        self.insert(p);
    }

    fn arrivals(&mut self) {
        match self.cfg.arrivals.clone() {
            ArrivalConfig::Episode {
                parcels,
                interval_steps,
                batch,
            } => {
                let parcels_in = self.world.parcels_in();
                if parcels_in < parcels && self.world.steps() >= self.next_release_step {
                    let b = self
                        .rng
                        .random_range(batch[0]..=batch[1])
                        .min(parcels - parcels_in);
                    for _ in 0..b {
                        self.spawn_one();
                    }
                    self.next_release_step = self.world.steps()
                        + self.rng.random_range(interval_steps[0]..=interval_steps[1]);
                }
            }
            ArrivalConfig::Stream { pph } => {
                let mean_gap_s = 3600.0 / pph as f64;
                while self.next_arrival_s <= self.time_s {
                    self.spawn_one();
                    let u: f64 = self.rng.random();
                    self.next_arrival_s += -mean_gap_s * (1.0 - u).ln();
                }
            }
            ArrivalConfig::KeepPresent { parcels } => {
                let mut on_module = self.parcels_on_module() as u32;
                let mut tries = 0;
                // One try per missing parcel a step: a full module refills over the next steps.
                let missing = parcels.saturating_sub(on_module);
                while on_module < parcels && tries < missing {
                    tries += 1;
                    on_module += self.drop_on_module() as u32;
                }
            }
        }
    }

    /// Benchmark load: drops a new parcel at a random free spot of the module (no overlap with
    /// any parcel); returns whether it found one.
    fn drop_on_module(&mut self) -> bool {
        let d = self.generator.draw(&mut self.rng);
        let (sx, sy) = (d.width_m, d.length_m);
        let (hx, hy) = (0.5 * sx, 0.5 * sy);
        let x = hx + (self.layout.width_m - sx).max(0.0) * self.rng.random::<f32>();
        let y = hy + (self.layout.exit_y_m - sy).max(0.0) * self.rng.random::<f32>();
        // Apart from q's bounding box (rotation-aware, for the dynamic model).
        let apart = |q: &Parcel| {
            let (qhx, qhy) = q.half_extents();
            (q.x_m - x).abs() >= qhx + hx || (q.y_m - y).abs() >= qhy + hy
        };
        // Sorted by y: only parcels within half a diagonal of the longest side can touch.
        let reach = hy + 0.5 * self.generator.max_side_m() * std::f32::consts::SQRT_2;
        let parcels = &self.world.parcels;
        let lo = parcels.partition_point(|q| q.y_m >= y + reach);
        let hi = parcels.partition_point(|q| q.y_m > y - reach);
        let free = parcels[lo..hi].iter().all(apart);
        if !free {
            return false;
        }
        let p = Parcel::at_rest(self.world.next_id(), &d, (sx, sy), (x, y));
        self.insert(p);
        true
    }

    /// Adds a parcel where it keeps the list sorted by y, leading first.
    fn insert(&mut self, p: Parcel) {
        let at = self.world.parcels.partition_point(|q| q.y_m >= p.y_m);
        self.world.insert(at, p);
    }

    fn write_obs(&mut self) {
        let range = self.module_range();
        let Observation::Vector(v) = &mut self.obs else {
            unreachable!("sorting observations are vectors")
        };
        write_cell_state(&self.layout, &self.world.parcels[range], v);
    }

    fn gain(&self, k: usize) -> f32 {
        match self.cfg.reward.gain {
            ScoreGain::Cells => self.cfg.cells_per_module() as f32,
            ScoreGain::Parcels => k as f32,
            ScoreGain::Fixed(g) => g,
        }
    }

    fn update_surfaces(&mut self) {
        for cell in 0..self.layout.cells() {
            let s = 2 * self.layout.slot(cell);
            self.cell_v[cell] = match self.clipped.get(s..s + 2) {
                Some(&[a, v]) => (v * a.cos(), v * a.sin()),
                _ => (0.0, 0.0),
            };
        }
        let l = &self.layout;
        self.surfaces.clear();
        let w = l.width_m;
        let end = l.exit_y_m + self.cfg.module.reward_area_m;
        self.surfaces.push(Surface::belt(
            (0.0, -1.0, w, 0.0),
            0.0,
            l.feed_speed_mps,
            false,
        ));
        for cell in 0..l.cells() {
            let (gi, j) = (cell / l.columns, cell % l.columns);
            let (x0, y0) = (j as f32 * l.cell_m, gi as f32 * l.cell_m);
            let (vx, vy) = self.cell_v[cell];
            let gap = 0.01 * l.cell_m;
            self.surfaces.push(Surface::belt(
                (x0 + gap, y0 + gap, x0 + l.cell_m - gap, y0 + l.cell_m - gap),
                vx,
                vy,
                true,
            ));
        }
        self.surfaces.push(Surface::belt(
            (0.0, l.exit_y_m, w, end),
            0.0,
            l.outfeed_speed_mps,
            false,
        ));
    }
}

fn make_spec(cfg: &SortingConfig, layout: &AmsLayout, max_side: f32) -> EnvSpec {
    let m = &cfg.module;
    let cells = layout.cells();
    let n_per = cfg.cells_per_module();
    let (mut a_names, mut a_low, mut a_high, mut a_units) = (vec![], vec![], vec![], vec![]);
    let (mut o_names, mut o_low, mut o_high, mut o_units) = (vec![], vec![], vec![], vec![]);
    for slot in 0..cells {
        let (module, k) = (slot / n_per, slot % n_per);
        let (i, j) = (k % m.rows, k / m.rows);
        let cell = format!("m{module}.cell[{k}](i{i},j{j})");
        a_names.extend([format!("{cell}.angle_rad"), format!("{cell}.speed_mps")]);
        a_low.extend([m.angle_range_rad[0], 0.0]);
        a_high.extend([m.angle_range_rad[1], m.speed_max_mps]);
        a_units.extend(["rad".to_string(), "m/s".to_string()]);
        for f in ["x_m", "y_m", "w_m", "l_m"] {
            o_names.push(format!("{cell}.{f}"));
            o_units.push("m".to_string());
        }
        o_low.extend([0.0, 0.0, 0.0, 0.0]);
        o_high.extend([layout.width_m, layout.exit_y_m, max_side, max_side]);
    }
    EnvSpec {
        task: crate::TaskKind::Sorting,
        fidelity: match cfg.fidelity {
            SortingFidelity::Kinematic => "kinematic".into(),
            SortingFidelity::Dynamic => "dynamic".into(),
        },
        observation: ObservationSpace::Box(BoxSpace {
            shape: vec![CELL_STATE_DIM * cells],
            low: o_low,
            high: o_high,
            names: o_names,
            units: o_units,
        }),
        action: BoxSpace {
            shape: vec![2 * cells],
            low: a_low,
            high: a_high,
            names: a_names,
            units: a_units,
        },
        dt_s: cfg.dt_s,
        max_episode_steps: cfg.max_episode_steps,
        mirror: None,
    }
}

impl Env for SortingEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.world.reset();
        self.next_release_step = 0;
        self.next_arrival_s = 0.0;
        self.time_s = 0.0;
        self.still_steps = 0;
        self.cell_v.fill((0.0, 0.0));
        self.clipped.clear();
        self.arrivals();
        self.write_obs();
        self.obs.clone()
    }

    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError> {
        self.world.begin_step(out)?;
        self.spec
            .action
            .validate_clip_into(action, &mut self.clipped)?;
        let dt = self.cfg.dt_s;
        let exit = self.layout.exit_y_m;
        let end = exit + self.cfg.module.reward_area_m;

        let parcels = &mut self.world.parcels;
        match &mut self.world.rigid {
            None => {
                kinematic_step(&self.layout, dt, &self.clipped, parcels, &mut self.scratch);
                // The step reorders parcels; take their previous y in the new order.
                self.scratch.swap_previous_y(&mut self.before_y);
            }
            Some(r) => {
                // Rigid parcels keep their order: their previous y, index for index.
                self.before_y.clear();
                self.before_y.extend(parcels.iter().map(|p| p.y_m));
                for cell in 0..self.layout.cells() {
                    let s = 2 * self.layout.slot(cell);
                    let (sin, cos) = self.clipped[s].sin_cos();
                    self.cell_v[cell] = (self.clipped[s + 1] * cos, self.clipped[s + 1] * sin);
                }
                let field = AmsSurface {
                    layout: &self.layout,
                    cell_v: &self.cell_v,
                };
                r.step(parcels, &field);
                // Keep the list sorted by y, leading first, as the kinematic step does.
                for i in 1..parcels.len() {
                    let mut j = i;
                    while j > 0 && parcels[j - 1].y_m < parcels[j].y_m {
                        parcels.swap(j - 1, j);
                        self.before_y.swap(j - 1, j);
                        r.swap(j - 1, j);
                        j -= 1;
                    }
                }
            }
        }

        // Exits: barycentre crosses the last module's exit; gap to the nearest parcel ahead.
        let parcels = &self.world.parcels;
        let crossings = &mut out.info.task.conveyor_mut().crossings;
        for (p, &y0) in parcels.iter().zip(&self.before_y) {
            if y0 < exit && p.y_m >= exit {
                let me = Interval {
                    min: p.y_min(),
                    max: p.y_max(),
                };
                let ahead = parcels
                    .iter()
                    .filter(|q| q.id != p.id && q.y_m >= exit)
                    .map(|q| Interval {
                        min: q.y_min(),
                        max: q.y_max(),
                    });
                let gap = gap_to_nearest_ahead(me, ahead);
                crossings.push(Crossing {
                    parcel_id: p.id,
                    gap_m: gap,
                    passed: gap.is_none_or(|g| g > self.cfg.reward.min_gap_m),
                });
            }
        }

        // Algorithm 2 over the rewarding area: the parcels are sorted leading first, so taken
        // from the back their intervals come nearly in the order `gap_reward` sorts them to.
        self.intervals.clear();
        self.intervals.extend(
            parcels
                .iter()
                .rev()
                .filter(|p| p.y_m >= exit && p.y_m < end)
                .map(|p| (p.y_min(), p.y_max())),
        );
        let r = &self.cfg.reward;
        let gain = self.gain(self.intervals.len());
        let reward = gap_reward(
            &mut self.intervals,
            gain,
            r.score_cap,
            r.bonus,
            r.bonus_min_parcels,
        );

        // Leave at the end of the rewarding area (a prefix: leading first).
        let gone = self.world.parcels.partition_point(|p| p.y_m >= end);
        self.world.remove_front(gone);

        // Jam: parcels on the module and none of them moving.
        let on_module = &self.world.parcels[self.module_range()];
        let any_on_module = !on_module.is_empty();
        let moving = on_module
            .iter()
            .any(|p| p.vx_mps * p.vx_mps + p.vy_mps * p.vy_mps > 1e-6);
        self.still_steps = if any_on_module && !moving {
            self.still_steps + 1
        } else {
            0
        };
        let jammed = self.cfg.reward.jam_after_s > 0.0
            && self.still_steps as f32 * dt >= self.cfg.reward.jam_after_s;

        let steps = self.world.count_step();
        self.time_s += dt as f64;
        let all_through = matches!(self.cfg.arrivals, ArrivalConfig::Episode { parcels, .. } if self.world.parcels_in() >= parcels)
            && self.world.parcels.is_empty();
        if !jammed && !all_through {
            self.arrivals();
        }
        let terminated = jammed || all_through;
        let truncated = !terminated && steps >= self.cfg.max_episode_steps;
        self.write_obs();
        self.world
            .end_step(out, &self.obs, reward, (terminated, truncated), jammed);
        Ok(())
    }

    fn observe_into(&self, out: &mut Observation) {
        out.clone_from(&self.obs);
    }

    fn parcel_world(&self) -> Option<&dyn ParcelWorld> {
        Some(self)
    }

    fn scene(&mut self) -> Scene<'_> {
        self.update_surfaces();
        let l = &self.layout;
        Scene {
            bounds: (
                -0.05,
                -1.0,
                l.width_m + 0.05,
                l.exit_y_m + self.cfg.module.reward_area_m + 0.05,
            ),
            surfaces: &self.surfaces,
            parcels: &self.world.parcels,
            goal_lines: &self.goal,
            polygons: &[],
            speed_scale_mps: self.cfg.module.speed_max_mps,
        }
    }
}

impl ParcelWorld for SortingEnv {
    fn parcels(&self) -> &[Parcel] {
        &self.world.parcels
    }

    fn observe_parcels(&self, parcels: &[Parcel]) -> Result<Observation, TaskError> {
        // The parcels on the module (0 ≤ y < exit), leading first, as `module_range` keeps.
        let exit = self.layout.exit_y_m;
        let mut on: Vec<Parcel> = parcels
            .iter()
            .filter(|p| (0.0..exit).contains(&p.y_m))
            .copied()
            .collect();
        on.sort_by(|a, b| b.y_m.total_cmp(&a.y_m));
        let mut v = vec![0.0; self.obs.values().len()];
        write_cell_state(&self.layout, &on, &mut v);
        Ok(Observation::Vector(v))
    }
}

/// Seed 001's fixed 4N cell state of `parcels` (leading first): [x, y, w, l] of the parcel whose
/// barycentre lies in cell k at slot k, zeros for empty cells; where two parcels share a cell
/// the leading one is kept.
fn write_cell_state(layout: &AmsLayout, parcels: &[Parcel], v: &mut [f32]) {
    v.fill(0.0);
    for p in parcels {
        if let Some(cell) = layout.cell_at(p.x_m, p.y_m) {
            let s = CELL_STATE_DIM * layout.slot(cell);
            if v[s + 2] == 0.0 {
                let (hx, hy) = p.half_extents();
                v[s..s + 4].copy_from_slice(&[p.x_m, p.y_m, 2.0 * hx, 2.0 * hy]);
            }
        }
    }
}
