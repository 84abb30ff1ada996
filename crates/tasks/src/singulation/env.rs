//! The singulation environment.
//!
//! **Observation** (a set, reference code): the parcels present, sorted by leading edge
//! (x_max), nearest the goal first — seed 000 Fig. 4, "the parcel near the goal line has a
//! higher priority" — each `[x_min/x_scale, x_max/x_scale, y_min/y_scale, y_max/y_scale,
//! v_x/v_scale]` (3.0 m, 1.25 m, 0.3 m/s by default: 600 units, 250 units, 60 units/step).
//!
//! **Action**: belt speeds in [0, U_max] m/s: the infeed, then `rows × (columns − 1)` belts
//! row by row (seed 000 eq. 1: u_i(t) ≤ U_max, u_test(t) = U_max for the alignment column).
//!
//! **Gap and pass**: when a parcel's trailing edge crosses the goal line, d is the distance from
//! it to the leading edge of the nearest parcel behind, both taken at the crossing instant
//! (linear interpolation inside the step); pass iff d ≥ PI (seed 000 §2.1). With no parcel
//! behind the parcel passes and no gap is recorded.
//!
//! **Reward** (reference code): −0.01 per parcel present each step; at a crossing with d ≥ PI
//! `15 − d/30` (d in units; 10 at PI, floored at 0), with d < PI `20·(d − PI)/PI` (floored at
//! −20); a crossing with nothing behind earns the reward of d = PI. **Jam**: when parcels are
//! present and their summed v_x is below 5 units/step, the episode terminates with −20.
//!
//! **Generation** (reference code): parcels are stacked across y at the infeed's upstream end
//! (x = 0) with random 1–2 unit spacings while the height has room and fewer than
//! `max_parcels` are present; a slot still occupied by a parcel is skipped. With
//! `generator.arrival_pph` set, no more parcels come than that rate has delivered.

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::array::BeltArray;
use super::config::{SingulationConfig, SingulationFidelity};
use crate::conveyor::{
    ConveyorWorld, Crossing, GUIDE_THICKNESS_M, Interval, Parcel, ParcelGenerator, RigidConveyor,
    RigidParams, gap_to_nearest_behind, parcels_intersect,
};
use crate::env::{BoxSpace, Env, EnvSpec, Observation, ObservationSpace, ParcelWorld, Step};
use crate::error::TaskError;
use crate::render::{GoalLine, Scene, Surface};

/// Values per parcel in the observation.
pub const ITEM_DIM: usize = 5;

/// The singulation task.
pub struct SingulationEnv {
    cfg: SingulationConfig,
    spec: EnvSpec,
    array: BeltArray,
    generator: ParcelGenerator,
    rng: ChaCha8Rng,
    world: ConveyorWorld,
    arrival_credit: f32,
    // Scratch buffers, reused every step.
    clipped: Vec<f32>,
    order: Vec<usize>,
    before: Vec<Interval>,
    crossed: Vec<usize>,
    obs: Observation,
    surfaces: Vec<Surface>,
    goal: [GoalLine; 1],
}

impl SingulationEnv {
    /// An env for a checked scenario, reset with `seed`.
    pub fn new(cfg: SingulationConfig, seed: u64) -> Result<Self, TaskError> {
        cfg.validate()?;
        let array = BeltArray::new(&cfg.array);
        let generator = ParcelGenerator::new(&cfg.generator.sizes, "generator.sizes")?;
        let spec = make_spec(&cfg, &array, generator.max_side_m());
        let rigid = (cfg.fidelity == SingulationFidelity::Rigid).then(|| {
            let (h, end) = (array.height(), array.goal_x() + 2.0);
            let t = GUIDE_THICKNESS_M;
            RigidConveyor::new(
                RigidParams {
                    substeps: cfg.rigid.substeps,
                    slip_scale_mps: cfg.friction.slip_scale_mps,
                    friction_scale: cfg.rigid.friction_scale,
                    sample_spacing_m: cfg.rigid.sample_spacing_m,
                    contact_friction: cfg.rigid.contact_friction,
                    solver_iterations: cfg.rigid.solver_iterations as usize,
                    ccd: cfg.rigid.ccd,
                },
                cfg.dt_s,
                // Side guides along the whole conveyor (our choice: real singulators have them).
                &[(-2.0, -t, end, 0.0), (-2.0, h, end, h + t)],
            )
        });
        let goal_x = array.goal_x();
        let goal = [GoalLine {
            from: (goal_x, 0.0),
            to: (goal_x, array.height()),
        }];
        let mut env = Self {
            cfg,
            spec,
            array,
            generator,
            rng: ChaCha8Rng::seed_from_u64(seed),
            world: ConveyorWorld::new(rigid),
            arrival_credit: 0.0,
            clipped: Vec::new(),
            order: Vec::new(),
            before: Vec::new(),
            crossed: Vec::new(),
            obs: Observation::Set {
                item_dim: ITEM_DIM,
                items: Vec::new(),
            },
            surfaces: Vec::new(),
            goal,
        };
        env.reset(seed);
        Ok(env)
    }

    /// The scenario.
    pub fn config(&self) -> &SingulationConfig {
        &self.cfg
    }

    /// The belt array with its current speeds.
    pub fn array(&self) -> &BeltArray {
        &self.array
    }

    /// Stacks a column of parcels across y with its trailing edge at `x_min`; returns how
    /// many were placed.
    fn spawn_column(&mut self, x_min: f32, limit: usize) -> usize {
        let height = self.array.height();
        let [s0, s1] = self.cfg.generator.stack_spacing_m;
        let mut y = s0 + (s1 - s0) * self.rng.random::<f32>();
        let mut placed = 0;
        while self.world.parcels.len() < self.cfg.max_parcels && placed < limit {
            let d = self.generator.draw(&mut self.rng);
            if y + d.width_m > height {
                break;
            }
            let p = Parcel::at_rest(
                self.world.next_id(),
                &d,
                (d.length_m, d.width_m),
                (x_min + 0.5 * d.length_m, y + 0.5 * d.width_m),
            );
            y += d.width_m + s0 + (s1 - s0) * self.rng.random::<f32>();
            let blocked = self.world.parcels.iter().any(|q| {
                q.x_min() < p.x_max()
                    && p.x_min() < q.x_max()
                    && q.y_min() < p.y_max()
                    && p.y_min() < q.y_max()
                    && parcels_intersect(&p, q)
            });
            if blocked {
                continue;
            }
            self.world.push(p);
            placed += 1;
        }
        placed
    }

    /// The reference code's motion: x only, saturated friction from the belts under the
    /// footprint, and a parcel that would run into the one ahead in its y-band set touching
    /// it at its speed. Parcels are updated front to back.
    fn step_paper_code(&mut self) {
        let dt = self.cfg.dt_s;
        let f = &self.cfg.friction;
        let (inv_dv, dv_step) = (1.0 / f.slip_scale_mps, f.saturated_accel_mps2 * dt);
        self.order.clear();
        self.order.extend(0..self.world.parcels.len());
        let parcels = &self.world.parcels;
        self.order
            .sort_by(|&a, &b| parcels[b].x_max().total_cmp(&parcels[a].x_max()));
        for rank in 0..self.order.len() {
            let i = self.order[rank];
            let p = self.world.parcels[i];
            let nx = ((p.size_x_m / f.sample_spacing_m).ceil() as usize).max(1);
            let ny = ((p.size_y_m / f.sample_spacing_m).ceil() as usize).max(1);
            let mut sat = 0.0f32;
            for a in 0..nx {
                let x = p.x_min() + (a as f32 + 0.5) * p.size_x_m / nx as f32;
                for b in 0..ny {
                    let y = p.y_min() + (b as f32 + 0.5) * p.size_y_m / ny as f32;
                    sat += ((self.array.speed_at(x, y) - p.vx_mps) * inv_dv).clamp(-1.0, 1.0);
                }
            }
            let mut v = p.vx_mps + dv_step * sat / (nx * ny) as f32;
            let half = 0.5 * p.size_x_m;
            let mut x = p.x_m + v * dt;
            for &j in &self.order[..rank] {
                let q = &self.world.parcels[j];
                let same_band = q.y_min() < p.y_max() && p.y_min() < q.y_max();
                if same_band
                    && self.before[j].min >= self.before[i].max - 1e-6
                    && x + half > q.x_min()
                {
                    x = q.x_min() - half;
                    v = q.vx_mps;
                }
            }
            let p = &mut self.world.parcels[i];
            p.x_m = x;
            p.vx_mps = v;
        }
    }

    fn reward_for_gap(&self, gap_m: Option<f32>) -> f32 {
        let r = &self.cfg.reward;
        let d = gap_m.unwrap_or(r.pass_interval_m);
        if d >= r.pass_interval_m {
            (r.pass_reward_at_zero - r.pass_reward_per_m * d).max(r.pass_reward_floor)
        } else if r.pass_interval_m > 0.0 {
            (r.fail_penalty * (d - r.pass_interval_m) / r.pass_interval_m).max(-r.fail_penalty)
                - r.miss_penalty
        } else {
            0.0
        }
    }

    fn write_obs(&mut self) {
        let Observation::Set { items, .. } = &mut self.obs else {
            unreachable!("singulation observations are sets")
        };
        write_set(
            &self.cfg.observation,
            &self.world.parcels,
            &mut self.order,
            items,
        );
    }
}

/// The observation set of `parcels`: nearest the goal first (largest x_max, ties by id), each
/// [x_min, x_max, y_min, y_max, v_x] normalised as the paper's code does; `order` is scratch.
fn write_set(
    o: &super::config::ObservationConfig,
    parcels: &[Parcel],
    order: &mut Vec<usize>,
    items: &mut Vec<f32>,
) {
    items.clear();
    order.clear();
    order.extend(0..parcels.len());
    order.sort_by(|&a, &b| {
        parcels[b]
            .x_max()
            .total_cmp(&parcels[a].x_max())
            .then(parcels[a].id.cmp(&parcels[b].id))
    });
    for &i in order.iter() {
        let p = &parcels[i];
        items.extend_from_slice(&[
            p.x_min() / o.x_scale_m,
            p.x_max() / o.x_scale_m,
            p.y_min() / o.y_scale_m,
            p.y_max() / o.y_scale_m,
            p.vx_mps / o.v_scale_mps,
        ]);
    }
}

fn make_spec(cfg: &SingulationConfig, array: &BeltArray, max_side: f32) -> EnvSpec {
    let a = &cfg.array;
    let mut names = vec!["infeed.speed_mps".to_string()];
    for r in 0..a.rows {
        for c in 0..a.columns - 1 {
            names.push(format!("belt[r{r}][c{c}].speed_mps"));
        }
    }
    let n = names.len();
    let o = &cfg.observation;
    let (xs, ys, vs) = (o.x_scale_m, o.y_scale_m, o.v_scale_mps);
    let x_hi = (array.goal_x() + max_side) / xs;
    EnvSpec {
        task: crate::TaskKind::Singulation,
        fidelity: match cfg.fidelity {
            SingulationFidelity::PaperCode => "paper-code".into(),
            SingulationFidelity::Rigid => "rigid".into(),
        },
        observation: ObservationSpace::Set {
            item: BoxSpace {
                shape: vec![ITEM_DIM],
                low: vec![
                    -max_side / xs,
                    -max_side / xs,
                    -max_side / ys,
                    -max_side / ys,
                    -a.u_max_mps / vs,
                ],
                high: vec![
                    x_hi,
                    x_hi,
                    (array.height() + max_side) / ys,
                    (array.height() + max_side) / ys,
                    2.0 * a.u_max_mps / vs,
                ],
                names: ["x_min", "x_max", "y_min", "y_max", "v_x"]
                    .map(String::from)
                    .to_vec(),
                units: vec!["1".into(); ITEM_DIM],
            },
            max_items: cfg.max_parcels,
        },
        action: BoxSpace {
            shape: vec![n],
            low: vec![0.0; n],
            high: vec![a.u_max_mps; n],
            names,
            units: vec!["m/s".into(); n],
        },
        dt_s: cfg.dt_s,
        max_episode_steps: cfg.max_episode_steps,
        mirror: None,
    }
}

impl Env for SingulationEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Observation {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.world.reset();
        self.arrival_credit = 0.0;
        self.array.set_actions(&vec![0.0; self.array.action_dim()]);
        // Fill the infeed and the first belts with columns, back to front (our reading of
        // "10–11 at reset" for about 12 present).
        let target = self.cfg.initial_parcels();
        let [s0, s1] = self.cfg.generator.stack_spacing_m;
        let mut x = 0.0;
        while self.world.parcels.len() < target {
            let before = self.world.parcels.len();
            if self.spawn_column(x, usize::MAX) == 0 {
                break;
            }
            x = self.world.parcels[before..]
                .iter()
                .map(Parcel::x_max)
                .fold(x, f32::max)
                + s0
                + (s1 - s0) * self.rng.random::<f32>();
            if x > self.array.alignment_x() {
                break;
            }
        }
        self.write_obs();
        self.obs.clone()
    }

    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError> {
        self.world.begin_step(out)?;
        self.spec
            .action
            .validate_clip_into(action, &mut self.clipped)?;
        self.array.set_actions(&self.clipped);

        self.before.clear();
        self.before
            .extend(self.world.parcels.iter().map(|p| Interval {
                min: p.x_min(),
                max: p.x_max(),
            }));
        match &mut self.world.rigid {
            None => self.step_paper_code(),
            Some(r) => r.step(&mut self.world.parcels, &self.array),
        }

        // Goal-line crossings, measured at the crossing instant.
        let goal = self.array.goal_x();
        let mut reward = 0.0;
        let crossings = &mut out.info.task.conveyor_mut().crossings;
        self.crossed.clear();
        for (i, p) in self.world.parcels.iter().enumerate() {
            let (old, new) = (self.before[i].min, p.x_min());
            if old < goal && new >= goal {
                self.crossed.push(i);
            }
        }
        for &i in &self.crossed {
            let p = &self.world.parcels[i];
            let (old, new) = (
                self.before[i],
                Interval {
                    min: p.x_min(),
                    max: p.x_max(),
                },
            );
            let t = ((goal - old.min) / (new.min - old.min)).clamp(0.0, 1.0);
            let lerp = |a: Interval, b: Interval| Interval {
                min: a.min + t * (b.min - a.min),
                max: a.max + t * (b.max - a.max),
            };
            let at_crossing = lerp(old, new);
            let others = self
                .world
                .parcels
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(j, q)| {
                    lerp(
                        self.before[j],
                        Interval {
                            min: q.x_min(),
                            max: q.x_max(),
                        },
                    )
                });
            let gap = gap_to_nearest_behind(at_crossing, others);
            let passed = gap.is_none_or(|d| d >= self.cfg.reward.pass_interval_m);
            reward += self.reward_for_gap(gap);
            crossings.push(Crossing {
                parcel_id: p.id,
                gap_m: gap,
                passed,
            });
        }
        for &i in self.crossed.iter().rev() {
            self.world.remove(i);
        }

        let parcels = &self.world.parcels;
        let speed_sum: f32 = parcels.iter().map(|p| p.vx_mps).sum();
        let jammed = !parcels.is_empty() && speed_sum < self.cfg.reward.jam_speed_sum_mps;
        if jammed {
            reward += self.cfg.reward.jam_reward;
        } else if parcels.len() < self.cfg.max_parcels {
            let limit = match self.cfg.generator.arrival_pph {
                None => usize::MAX,
                Some(pph) => {
                    self.arrival_credit = (self.arrival_credit + pph * self.cfg.dt_s / 3600.0)
                        .min(self.cfg.max_parcels as f32);
                    self.arrival_credit as usize
                }
            };
            let placed = self.spawn_column(0.0, limit);
            self.arrival_credit -= placed as f32;
        }
        reward -= self.cfg.reward.step_cost_per_parcel * self.world.parcels.len() as f32;

        let steps = self.world.count_step();
        let truncated = !jammed && steps >= self.cfg.max_episode_steps;
        self.write_obs();
        self.world
            .end_step(out, &self.obs, reward, (jammed, truncated), jammed);
        Ok(())
    }

    fn observe_into(&self, out: &mut Observation) {
        out.clone_from(&self.obs);
    }

    fn parcel_world(&self) -> Option<&dyn ParcelWorld> {
        Some(self)
    }

    fn scene(&mut self) -> Scene<'_> {
        self.array.surfaces(&mut self.surfaces);
        let goal = self.array.goal_x();
        Scene {
            bounds: (-0.1, -0.1, goal + 0.4, self.array.height() + 0.1),
            surfaces: &self.surfaces,
            parcels: &self.world.parcels,
            goal_lines: &self.goal,
            polygons: &[],
            speed_scale_mps: self.cfg.array.u_max_mps,
        }
    }
}

impl ParcelWorld for SingulationEnv {
    fn parcels(&self) -> &[Parcel] {
        &self.world.parcels
    }

    fn observe_parcels(&self, parcels: &[Parcel]) -> Result<Observation, TaskError> {
        let cap = self.cfg.max_parcels;
        if parcels.len() > cap {
            return Err(TaskError::invalid(
                "parcels",
                format!(
                    "{} parcels is more than the scenario's {cap}",
                    parcels.len()
                ),
            ));
        }
        let (mut order, mut items) = (Vec::new(), Vec::new());
        write_set(&self.cfg.observation, parcels, &mut order, &mut items);
        Ok(Observation::Set {
            item_dim: ITEM_DIM,
            items,
        })
    }

    /// Parcels as the generator stacks them at the infeed (x_min = 0, at rest), column after
    /// column — the S3 padding of seed 000 §2.2 ("padding-state can be considered as a series
    /// of samples of newly generated input-state at next steps").
    fn sample_set_items(
        &self,
        rng: &mut dyn RngCore,
        count: usize,
        out: &mut Vec<f32>,
    ) -> Result<(), TaskError> {
        let o = &self.cfg.observation;
        let [s0, s1] = self.cfg.generator.stack_spacing_m;
        let height = self.array.height();
        let mut y = s0 + (s1 - s0) * rng.random::<f32>();
        let mut made = 0;
        while made < count {
            let d = self.generator.draw(rng);
            if y + d.width_m > height {
                y = s0 + (s1 - s0) * rng.random::<f32>();
                if y + d.width_m > height {
                    continue;
                }
            }
            out.extend_from_slice(&[
                0.0,
                d.length_m / o.x_scale_m,
                y / o.y_scale_m,
                (y + d.width_m) / o.y_scale_m,
                0.0,
            ]);
            y += d.width_m + s0 + (s1 - s0) * rng.random::<f32>();
            made += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_with(reward: super::super::config::RewardConfig) -> SingulationEnv {
        let cfg = SingulationConfig {
            reward,
            ..SingulationConfig::default()
        };
        SingulationEnv::new(cfg, 0).unwrap()
    }

    /// The reference's gap reward (units of 0.005 m): 15 − d/30 for a pass (10 at PI = 150,
    /// 0 from 450 on), 20·(d − 150)/150 for a miss (down to −20), a missing gap counted as PI.
    #[test]
    fn gap_reward_is_the_references_and_the_miss_penalty_only_shifts_misses() {
        let env = env_with(Default::default());
        let pi = env.cfg.reward.pass_interval_m;
        let close = |a: f32, b: f32| assert!((a - b).abs() < 1e-4, "{a} != {b}");
        close(env.reward_for_gap(Some(pi)), 10.0);
        close(env.reward_for_gap(Some(3.0 * pi)), 0.0);
        close(env.reward_for_gap(Some(5.0 * pi)), 0.0);
        close(env.reward_for_gap(Some(0.5 * pi)), -10.0);
        close(env.reward_for_gap(Some(0.0)), -20.0);
        close(env.reward_for_gap(None), 10.0);

        let env = env_with(super::super::config::RewardConfig {
            miss_penalty: 5.0,
            ..Default::default()
        });
        close(env.reward_for_gap(Some(pi)), 10.0);
        close(env.reward_for_gap(Some(2.0 * pi)), 5.0);
        close(env.reward_for_gap(Some(0.999 * pi)), -5.02);
        close(env.reward_for_gap(Some(0.0)), -25.0);
    }
}
