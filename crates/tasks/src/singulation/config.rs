//! The singulation scenario. Defaults are the singulation paper's public code
//! (reference/singulation-original-setup.md), converted from its code units to SI: the code
//! simulates a 1:5 model in millimetres, so one unit is 5 mm real, with one simulation step per
//! action, and counts speeds in units per step.
//!
//! **Step length (our choice, `dt_s = 0.2`).** Neither the paper nor the code gives seconds per
//! step, yet the paper reports parcels per hour. At 0.2 s a step, U_max = 60 units/step is
//! 1.5 m/s (industrial singulators run at 1.5–2.5 m/s), the code's friction — one Dv of speed
//! change per step at saturation — is 2.5 m/s², i.e. μ·g with μ ≈ 0.25, and the paper's
//! 3,600–5,000 pph is within reach: a stream at U_max with gaps of PI carries
//! U_max / (PI + l) ≈ 4,700 pph of the common 0.4 m parcel, more of smaller ones. At one
//! second per step any controller would be capped near 940 pph. Every speed below is
//! converted with this step; change `dt_s` and the `*_mps` values together.
//! Every default names its source.

use serde::{Deserialize, Serialize};

use crate::conveyor::{SizeDistribution, check_ccd};
use crate::error::TaskError;

/// Seconds per step of the default scenario (see the module docs).
pub const DEFAULT_DT_S: f32 = 0.2;
/// A length of `n` code units in metres (in f64 with the exact unit, so 40 units is 0.2 m).
const fn units(n: f32) -> f32 {
    (n as f64 * 0.005) as f32
}

/// A speed of `units` code units per step, in m/s at the default step.
const fn per_step(units: f32) -> f32 {
    // In f64 with the exact unit, so 60 units/step is 1.5 m/s, not 1.4999999.
    (units as f64 * 0.005 / 0.2) as f32
}
use crate::scenario::check_range;

/// How parcels move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SingulationFidelity {
    /// The authors' code: x-only motion, saturated friction law, touching-on-contact.
    PaperCode,
    /// Planar rigid bodies in rapier2d: rotation from differential belt speeds, contacts.
    Rigid,
}

/// A singulation scenario (seed 000).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SingulationConfig {
    /// Always `"singulation"` in a scenario file.
    pub task: String,
    /// `paper-code` or `rigid`.
    pub fidelity: SingulationFidelity,
    /// Most parcels present at once: the scenario of seed 000 Tables 1–2 (5, 7, 9, 12, 15, 20).
    #[serde(default = "default_max_parcels")]
    pub max_parcels: usize,
    /// Parcels placed at reset (reference: "10–11 at reset" for about 12); default max − 1.
    #[serde(default)]
    pub initial_parcels: Option<usize>,
    /// Steps per episode before truncation (our choice: 1,500 steps = 300 s).
    #[serde(default = "default_max_steps")]
    pub max_episode_steps: u32,
    /// Seconds per step (reference: one step per action; 0.2 s is our choice, see above).
    #[serde(default = "default_dt")]
    pub dt_s: f32,
    /// The belt array.
    #[serde(default)]
    pub array: ArrayConfig,
    /// Belt–parcel friction.
    #[serde(default)]
    pub friction: FrictionConfig,
    /// Reward and jam rule.
    #[serde(default)]
    pub reward: RewardConfig,
    /// Parcel sizes and infeed stacking.
    #[serde(default)]
    pub generator: GeneratorConfig,
    /// Observation normalisation.
    #[serde(default)]
    pub observation: ObservationConfig,
    /// Settings of the `rigid` fidelity.
    #[serde(default)]
    pub rigid: RigidConfig,
    /// Settings of the `greedy` baseline controller (it reads the scenario it runs on).
    #[serde(default)]
    pub greedy: GreedyConfig,
}

/// The `greedy` controller's one free choice (seed 000 describes Kim's rule in words only;
/// see `actuate_tasks::controllers`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GreedyConfig {
    /// Extra gap over PI asked for before a parcel is released at full speed, as a fraction
    /// of PI (ours: 0.1). Larger: more passes, fewer parcels per hour.
    pub margin: f32,
}

impl Default for GreedyConfig {
    fn default() -> Self {
        Self { margin: 0.1 }
    }
}

/// Layout of the sparse belt-actuator array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArrayConfig {
    /// Rows across the flow (reference: 6).
    pub rows: usize,
    /// Columns along the flow, the last being the uncontrolled alignment column (reference: 5).
    pub columns: usize,
    /// Belt length along x (reference: 100 units = 0.5 m).
    pub belt_length_m: f32,
    /// Belt width along y (reference: 40 units = 0.2 m).
    pub belt_width_m: f32,
    /// Gap between columns (reference: 5 units = 25 mm).
    pub gap_x_m: f32,
    /// Gap between rows (reference: 2 units = 10 mm).
    pub gap_y_m: f32,
    /// Infeed belt length, full height, controlled (reference: 100 units = 0.5 m).
    pub infeed_length_m: f32,
    /// Goal line past the array's end (reference: 725 − 625 = 100 units = 0.5 m). An outfeed
    /// belt at `u_max` carries parcels there (our choice: the code's text leaves it implicit).
    pub goal_offset_m: f32,
    /// Top belt speed U_max (reference: 60 units/step = 1.5 m/s).
    pub u_max_mps: f32,
}

impl Default for ArrayConfig {
    fn default() -> Self {
        Self {
            rows: 6,
            columns: 5,
            belt_length_m: units(100.0),
            belt_width_m: units(40.0),
            gap_x_m: units(5.0),
            gap_y_m: units(2.0),
            infeed_length_m: units(100.0),
            goal_offset_m: units(100.0),
            u_max_mps: per_step(60.0),
        }
    }
}

/// Belt friction (reference: footprint sampled every 8 units, linear below Dv = 20 units/step,
/// saturated above).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrictionConfig {
    /// Slip below which friction is linear (reference Dv: 20 units/step = 0.5 m/s).
    pub slip_scale_mps: f32,
    /// `paper-code`: acceleration at saturation (the code's μ·k). The text gives no value; our
    /// choice, 2.5 m/s² (Dv per step), makes one step of full saturation change the speed by
    /// Dv, so a parcel in the linear regime reaches its belt's speed in one step.
    pub saturated_accel_mps2: f32,
    /// Footprint sample spacing (reference: 8 units = 40 mm).
    pub sample_spacing_m: f32,
}

impl Default for FrictionConfig {
    fn default() -> Self {
        Self {
            slip_scale_mps: per_step(20.0),
            saturated_accel_mps2: (20.0 * 0.005 / (0.2 * 0.2)) as f32,
            sample_spacing_m: units(8.0),
        }
    }
}

/// Reward and jam termination (reference, converted to metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Predefined interval PI: pass iff d ≥ PI (reference: 150 units = 0.75 m).
    pub pass_interval_m: f32,
    /// Per-step cost per parcel on the array (reference: 0.01).
    pub step_cost_per_parcel: f32,
    /// Pass reward 15 − d/30 (d in units): the constant (reference: 15).
    pub pass_reward_at_zero: f32,
    /// Pass reward slope per metre of gap (reference: 1/30 per unit = 6.667 per m).
    pub pass_reward_per_m: f32,
    /// Floor of the pass reward (reference "0 at 450": our reading, it does not go negative).
    pub pass_reward_floor: f32,
    /// Fail reward 20·(d − PI)/PI, floored at −20 (reference: 20).
    pub fail_penalty: f32,
    /// Ours (0 in the reference): a constant subtracted from the fail reward on every miss,
    /// so that even a near miss costs this much more than the reference's 20·(d − PI)/PI.
    /// A training signal that weighs pass rate against throughput; the pass criterion and
    /// every metric stay the reference's.
    pub miss_penalty: f32,
    /// Jam: the summed v_x of all parcels below this ends the episode
    /// (reference: 5 units/step = 0.125 m/s).
    pub jam_speed_sum_mps: f32,
    /// Reward on a jam (reference: −20).
    pub jam_reward: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            pass_interval_m: units(150.0),
            step_cost_per_parcel: 0.01,
            pass_reward_at_zero: 15.0,
            pass_reward_per_m: (1.0 / (30.0 * 0.005)) as f32,
            pass_reward_floor: 0.0,
            fail_penalty: 20.0,
            miss_penalty: 0.0,
            jam_speed_sum_mps: per_step(5.0),
            jam_reward: -20.0,
        }
    }
}

/// Parcel sizes and how they are stacked at the infeed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneratorConfig {
    /// Size distribution (reference: the code's parcel table).
    pub sizes: SizeDistribution,
    /// [min, max] spacing between parcels stacked across y (reference: 1–2 units).
    pub stack_spacing_m: [f32; 2],
    /// Mean arrivals per hour at the infeed. Unset (the reference): parcels are stacked
    /// whenever the infeed has room and fewer than `max_parcels` are present. Set: the same
    /// stacking, but no more parcels than this rate has delivered so far.
    pub arrival_pph: Option<f32>,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            sizes: SizeDistribution::Preset {
                name: "singulation-table".into(),
            },
            stack_spacing_m: [units(1.0), units(2.0)],
            arrival_pph: None,
        }
    }
}

/// Observation normalisation: each parcel is
/// [x_min/x_scale, x_max/x_scale, y_min/y_scale, y_max/y_scale, v_x/v_scale].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Reference: 600 units = 3.0 m.
    pub x_scale_m: f32,
    /// Reference: 250 units = 1.25 m.
    pub y_scale_m: f32,
    /// Reference: 60 units/step = 1.5 m/s.
    pub v_scale_mps: f32,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            x_scale_m: units(600.0),
            y_scale_m: units(250.0),
            v_scale_mps: per_step(60.0),
        }
    }
}

/// Settings of the `rigid` fidelity (our choices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigidConfig {
    /// Physics substeps per step: 3 keeps a parcel's travel per substep (≤ 100 mm at 1.5 m/s)
    /// under the smallest parcel's 155 mm, so contacts are never skipped.
    pub substeps: u32,
    /// Multiplies the physical Coulomb friction μ·g of each parcel.
    pub friction_scale: f32,
    /// Friction of parcel–parcel and parcel–guide contacts.
    pub contact_friction: f32,
    /// Footprint sample spacing of the rigid friction integral (our choice: 100 mm, a 5 × 4
    /// grid on the common 0.4 × 0.3 m parcel, two samples across a 0.2 m belt; the paper code's
    /// 40 mm costs six times as much for a smoother but not different motion: greedy's pass
    /// rate moves by about one point).
    pub sample_spacing_m: f32,
    /// rapier solver iterations per substep.
    pub solver_iterations: u32,
    /// rapier's continuous collision detection against the side guides (our choice: off; a
    /// parcel moves ≤ 100 mm a substep, the guides are 0.2 m thick; on, the 12-parcel rigid
    /// benchmark runs ~10 % slower: bench/notes/simulators.md).
    pub ccd: bool,
}

impl Default for RigidConfig {
    fn default() -> Self {
        Self {
            substeps: 3,
            friction_scale: 1.0,
            contact_friction: 0.3,
            sample_spacing_m: units(20.0),
            solver_iterations: 1,
            ccd: false,
        }
    }
}

fn default_max_parcels() -> usize {
    12
}
fn default_max_steps() -> u32 {
    // Our choice: 1,500 steps = 5 simulated minutes.
    1500
}
fn default_dt() -> f32 {
    DEFAULT_DT_S
}

impl Default for SingulationConfig {
    fn default() -> Self {
        Self {
            task: "singulation".into(),
            fidelity: SingulationFidelity::PaperCode,
            max_parcels: default_max_parcels(),
            initial_parcels: None,
            max_episode_steps: default_max_steps(),
            dt_s: default_dt(),
            array: ArrayConfig::default(),
            friction: FrictionConfig::default(),
            reward: RewardConfig::default(),
            generator: GeneratorConfig::default(),
            observation: ObservationConfig::default(),
            rigid: RigidConfig::default(),
            greedy: GreedyConfig::default(),
        }
    }
}

impl SingulationConfig {
    /// Parses and checks a scenario file.
    pub fn from_toml(text: &str) -> Result<Self, TaskError> {
        let cfg: Self = crate::scenario::parse(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value, naming the key of the first bad one.
    pub fn validate(&self) -> Result<(), TaskError> {
        if self.task != "singulation" {
            return Err(TaskError::scenario(
                "task",
                format!("expected \"singulation\", got \"{}\"", self.task),
            ));
        }
        check_range("max_parcels", self.max_parcels as f64, 1.0, 200.0)?;
        if let Some(n) = self.initial_parcels {
            check_range("initial_parcels", n as f64, 0.0, self.max_parcels as f64)?;
        }
        check_range("max_episode_steps", self.max_episode_steps as f64, 1.0, 1e7)?;
        check_range("dt_s", self.dt_s as f64, 1e-4, 10.0)?;
        check_range("greedy.margin", self.greedy.margin as f64, 0.0, 10.0)?;
        let a = &self.array;
        check_range("array.rows", a.rows as f64, 1.0, 64.0)?;
        check_range("array.columns", a.columns as f64, 1.0, 64.0)?;
        check_range("array.belt_length_m", a.belt_length_m as f64, 0.01, 10.0)?;
        check_range("array.belt_width_m", a.belt_width_m as f64, 0.01, 10.0)?;
        check_range("array.gap_x_m", a.gap_x_m as f64, 0.0, 1.0)?;
        check_range("array.gap_y_m", a.gap_y_m as f64, 0.0, 1.0)?;
        check_range(
            "array.infeed_length_m",
            a.infeed_length_m as f64,
            0.01,
            10.0,
        )?;
        check_range("array.goal_offset_m", a.goal_offset_m as f64, 0.0, 10.0)?;
        check_range("array.u_max_mps", a.u_max_mps as f64, 1e-3, 10.0)?;
        let f = &self.friction;
        check_range(
            "friction.slip_scale_mps",
            f.slip_scale_mps as f64,
            1e-4,
            10.0,
        )?;
        check_range(
            "friction.saturated_accel_mps2",
            f.saturated_accel_mps2 as f64,
            1e-4,
            1e3,
        )?;
        check_range(
            "friction.sample_spacing_m",
            f.sample_spacing_m as f64,
            1e-3,
            1.0,
        )?;
        let r = &self.reward;
        check_range(
            "reward.pass_interval_m",
            r.pass_interval_m as f64,
            0.0,
            100.0,
        )?;
        for (k, v) in [
            ("reward.step_cost_per_parcel", r.step_cost_per_parcel),
            ("reward.pass_reward_at_zero", r.pass_reward_at_zero),
            ("reward.pass_reward_per_m", r.pass_reward_per_m),
            ("reward.pass_reward_floor", r.pass_reward_floor),
            ("reward.fail_penalty", r.fail_penalty),
            ("reward.miss_penalty", r.miss_penalty),
            ("reward.jam_speed_sum_mps", r.jam_speed_sum_mps),
            ("reward.jam_reward", r.jam_reward),
        ] {
            check_range(k, v as f64, -1e6, 1e6)?;
        }
        let g = &self.generator;
        let s = g.stack_spacing_m;
        if !(s[0] >= 0.0 && s[1] >= s[0] && s[1] < 1.0) {
            return Err(TaskError::scenario(
                "generator.stack_spacing_m",
                "need 0 <= min <= max < 1",
            ));
        }
        if let Some(pph) = g.arrival_pph {
            check_range("generator.arrival_pph", pph as f64, 1.0, 1e6)?;
        }
        let sizes = g.sizes.resolve("generator.sizes")?;
        let height = a.rows as f32 * a.belt_width_m + (a.rows as f32 - 1.0) * a.gap_y_m;
        if sizes.max_side_m() > height {
            return Err(TaskError::scenario(
                "generator.sizes",
                format!(
                    "parcels up to {} m do not fit the array's {height} m height",
                    sizes.max_side_m()
                ),
            ));
        }
        let o = &self.observation;
        check_range("observation.x_scale_m", o.x_scale_m as f64, 1e-3, 1e3)?;
        check_range("observation.y_scale_m", o.y_scale_m as f64, 1e-3, 1e3)?;
        check_range("observation.v_scale_mps", o.v_scale_mps as f64, 1e-3, 1e3)?;
        check_range("rigid.substeps", self.rigid.substeps as f64, 1.0, 100.0)?;
        check_range(
            "rigid.friction_scale",
            self.rigid.friction_scale as f64,
            1e-3,
            100.0,
        )?;
        check_range(
            "rigid.solver_iterations",
            self.rigid.solver_iterations as f64,
            1.0,
            64.0,
        )?;
        check_range(
            "rigid.sample_spacing_m",
            self.rigid.sample_spacing_m as f64,
            1e-3,
            1.0,
        )?;
        check_range(
            "rigid.contact_friction",
            self.rigid.contact_friction as f64,
            0.0,
            2.0,
        )?;
        // The belts drive the parcels, so none is faster than their top speed.
        let r = &self.rigid;
        if self.fidelity == SingulationFidelity::Rigid {
            check_ccd("rigid.ccd", r.ccd, a.u_max_mps, self.dt_s, r.substeps)?;
        }
        Ok(())
    }

    /// Parcels placed at reset.
    pub fn initial_parcels(&self) -> usize {
        self.initial_parcels
            .unwrap_or(self.max_parcels.saturating_sub(1).max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference_numbers_in_si() {
        let c = SingulationConfig::default();
        c.validate().unwrap();
        assert_eq!(c.array.u_max_mps, 1.5); // 60 units/step
        assert_eq!(c.friction.slip_scale_mps, 0.5); // Dv = 20 units/step
        assert_eq!(c.friction.saturated_accel_mps2, 2.5); // one Dv per step
        assert_eq!(c.reward.jam_speed_sum_mps, 0.125); // 5 units/step
        assert_eq!(c.reward.pass_interval_m, 0.75); // 150 units
        assert_eq!(c.initial_parcels(), 11); // "10–11 at reset" of 12
        // The scenario file spells out the same defaults.
        let file = include_str!("../../../../configs/singulation-s12-paper-code.toml");
        assert_eq!(
            SingulationConfig::from_toml(file).unwrap(),
            SingulationConfig {
                initial_parcels: Some(11),
                ..c
            }
        );
    }

    #[test]
    fn rigid_ccd_off_is_refused_where_a_parcel_could_pass_a_guide_in_one_substep() {
        // 1.5 m/s × 0.2 s in one substep is 0.3 m, more than the guides' 0.2 m.
        let mut c = SingulationConfig {
            fidelity: SingulationFidelity::Rigid,
            dt_s: 0.2,
            ..SingulationConfig::default()
        };
        c.rigid.substeps = 1;
        assert_eq!(c.validate().unwrap_err().field(), "rigid.ccd");
        c.rigid.substeps = 2; // 0.15 m a substep
        c.validate().unwrap();
        c.rigid.substeps = 1;
        c.rigid.ccd = true;
        c.validate().unwrap();
        // The paper-code fidelity has no guides to pass.
        c.rigid.ccd = false;
        c.fidelity = SingulationFidelity::PaperCode;
        c.validate().unwrap();
    }
}
