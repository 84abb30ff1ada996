//! The sorting scenario (seed 001). Numbers from the paper where it gives them (§3.2: 0.2 m
//! cells, 5×5, two actions per cell; Table 1: 20 parcels per episode generated every 40–100
//! steps; §3.1: 6,000 pph; §5: two modules in series), our documented choices elsewhere.

use serde::{Deserialize, Serialize};

use crate::conveyor::{SizeDistribution, check_ccd};
use crate::error::TaskError;
use crate::scenario::check_range;

/// How parcels move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SortingFidelity {
    /// Seed 001 Algorithm 1: the cell under the barycentre drives the parcel; lateral
    /// collisions resolved, frontal overlap allowed; no rotation.
    Kinematic,
    /// Planar rigid bodies in rapier2d: friction from each cell's moving surface, rotation,
    /// contacts (for sim-to-sim transfer tests of kinematically trained policies).
    Dynamic,
}

/// A sorting scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SortingConfig {
    /// Always `"sorting"` in a scenario file.
    pub task: String,
    /// `kinematic` or `dynamic`.
    pub fidelity: SortingFidelity,
    /// Steps before truncation (our choice: 2,000 steps = 100 s).
    #[serde(default = "default_max_steps")]
    pub max_episode_steps: u32,
    /// Seconds per step Δt of eq. 1 (our choice: 0.05 s, 20 Hz; the real line runs at the
    /// detector's 16 Hz, §6).
    #[serde(default = "default_dt")]
    pub dt_s: f32,
    /// The AMS module(s).
    #[serde(default)]
    pub module: ModuleConfig,
    /// How parcels arrive.
    #[serde(default)]
    pub arrivals: ArrivalConfig,
    /// Reward of Algorithm 2 and the accuracy rule.
    #[serde(default)]
    pub reward: SortingRewardConfig,
    /// Parcel sizes.
    #[serde(default)]
    pub generator: SortingGeneratorConfig,
    /// Settings of the `dynamic` fidelity.
    #[serde(default)]
    pub dynamic: DynamicConfig,
    /// Settings of the `heuristic` baseline controller (it reads the scenario it runs on).
    #[serde(default)]
    pub heuristic: HeuristicConfig,
}

/// The `heuristic` controller's free choice (seed 001 gives no baseline controller; see
/// `actuate_tasks::controllers`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeuristicConfig {
    /// Gap to the parcel ahead below which a parcel is slowed in proportion, metres (ours:
    /// 0.15).
    pub target_gap_m: f32,
}

impl Default for HeuristicConfig {
    fn default() -> Self {
        Self { target_gap_m: 0.15 }
    }
}

/// Geometry and limits of the AMS matrix. Parcels travel along +y; x is lateral.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModuleConfig {
    /// Rows n along the travel direction (seed 001 §3.2: 5).
    pub rows: usize,
    /// Columns m across (seed 001 §3.2: 5; total width 1 m).
    pub columns: usize,
    /// Side of a square cell (seed 001 §3.2: 0.2 m).
    pub cell_m: f32,
    /// Modules in series, each its own 4N state and 2N actions (seed 001 §5: 2 on the line).
    pub modules: usize,
    /// Top cell speed a_v (our choice: 2 m/s).
    pub speed_max_mps: f32,
    /// Range of the cell direction a_r: 0 drives +x, π/2 straight ahead (+y), π drives −x
    /// (our choice: the forward half-plane).
    pub angle_range_rad: [f32; 2],
    /// Speed of the treadmill feeding parcels from below (seed 001 §3.3 "constant velocity";
    /// our choice: 0.5 m/s).
    pub feed_speed_mps: f32,
    /// Fixed speed in the rewarding area after the module (seed 001 §4.1.5; our choice: 1 m/s).
    pub outfeed_speed_mps: f32,
    /// Length of the rewarding area after the module (seed 001 §4.1.5: 1 m).
    pub reward_area_m: f32,
}

impl Default for ModuleConfig {
    fn default() -> Self {
        Self {
            rows: 5,
            columns: 5,
            cell_m: 0.2,
            modules: 1,
            speed_max_mps: 2.0,
            angle_range_rad: [0.0, std::f32::consts::PI],
            feed_speed_mps: 0.5,
            outfeed_speed_mps: 1.0,
            reward_area_m: 1.0,
        }
    }
}

/// Parcel arrivals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ArrivalConfig {
    /// Seed 001 Table 1: a fixed number of parcels per episode, released in batches every
    /// `interval_steps`; the episode terminates when all have left the rewarding area.
    Episode {
        /// Parcels per episode (Table 1: 20).
        #[serde(default = "default_parcels")]
        parcels: u32,
        /// [min, max] steps between releases (Table 1: 40–100).
        #[serde(default = "default_interval")]
        interval_steps: [u32; 2],
        /// [min, max] parcels per release ("parcels enter the sorting system in batches",
        /// §3.1; our choice 1–4).
        #[serde(default = "default_batch")]
        batch: [u32; 2],
    },
    /// A Poisson stream at a mean rate (§3.1: 6,000 pph).
    Stream {
        /// Mean arrivals per hour.
        pph: f32,
    },
    /// Keeps `parcels` on the module by dropping new ones at random free spots of it
    /// (benchmarks: a steady load, not a physical infeed).
    KeepPresent {
        /// Parcels to keep.
        parcels: u32,
    },
}

impl Default for ArrivalConfig {
    fn default() -> Self {
        Self::Episode {
            parcels: default_parcels(),
            interval_steps: default_interval(),
            batch: default_batch(),
        }
    }
}

/// The gain of Algorithm 2's local score `min(10·G·arctan(d) + G, cap)`: the pseudocode
/// writes N (cells of the module), §4.1.5's text writes K (parcels in the rewarding area).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScoreGain {
    /// G = N, the number of AMS cells (Algorithm 2, line 8). Default.
    Cells,
    /// G = K, the parcels in the rewarding area (§4.1.5, step 2).
    Parcels,
    /// A fixed gain.
    Fixed(f32),
}

/// Reward (Algorithm 2) and accuracy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SortingRewardConfig {
    /// Gain G of the local score.
    pub gain: ScoreGain,
    /// Cap of the local score (Algorithm 2: 6).
    pub score_cap: f32,
    /// Bonus when every gap is non-negative (Algorithm 2: 20).
    pub bonus: f32,
    /// Parcels needed in the rewarding area for the bonus (§4.1.5: K ≥ 3).
    pub bonus_min_parcels: usize,
    /// A parcel is sorted correctly iff its gap to the parcel ahead at the module exit exceeds
    /// this (Fig. 1: "a gap between packages at the exit"; our formalisation, 0 m).
    pub min_gap_m: f32,
    /// Parcels on the module that have not moved for this long end the episode as a jam
    /// (our choice: 5 s).
    pub jam_after_s: f32,
}

impl Default for SortingRewardConfig {
    fn default() -> Self {
        Self {
            gain: ScoreGain::Cells,
            score_cap: 6.0,
            bonus: 20.0,
            bonus_min_parcels: 3,
            min_gap_m: 0.0,
            jam_after_s: 5.0,
        }
    }
}

/// Parcel sizes and spacing at the infeed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SortingGeneratorConfig {
    /// Size distribution (§3.1: 5–45 cm, 0.05–2 kg).
    pub sizes: SizeDistribution,
    /// Least gap along y between parcels placed on the feed (our choice: 0.02 m).
    pub min_spacing_m: f32,
}

impl Default for SortingGeneratorConfig {
    fn default() -> Self {
        Self {
            sizes: SizeDistribution::Preset {
                name: "sorting-seed001".into(),
            },
            min_spacing_m: 0.02,
        }
    }
}

/// The `dynamic` fidelity (our choices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DynamicConfig {
    /// Physics substeps per step.
    pub substeps: u32,
    /// Slip below which surface friction is linear, m/s.
    pub slip_scale_mps: f32,
    /// Multiplies μ·g.
    pub friction_scale: f32,
    /// Footprint sample spacing, metres.
    pub sample_spacing_m: f32,
    /// Parcel–parcel and parcel–wall friction.
    pub contact_friction: f32,
    /// rapier solver iterations per substep.
    pub solver_iterations: u32,
    /// rapier's continuous collision detection against the side walls (our choice: off; at
    /// ≤ 2 m/s a parcel moves ≤ 25 mm a substep, the walls are 0.2 m thick).
    pub ccd: bool,
}

impl Default for DynamicConfig {
    fn default() -> Self {
        Self {
            substeps: 4,
            slip_scale_mps: 0.05,
            friction_scale: 1.0,
            sample_spacing_m: 0.04,
            contact_friction: 0.3,
            solver_iterations: 1,
            ccd: false,
        }
    }
}

fn default_max_steps() -> u32 {
    2000
}
fn default_dt() -> f32 {
    0.05
}
fn default_parcels() -> u32 {
    20
}
fn default_interval() -> [u32; 2] {
    [40, 100]
}
fn default_batch() -> [u32; 2] {
    [1, 4]
}

impl Default for SortingConfig {
    fn default() -> Self {
        Self {
            task: "sorting".into(),
            fidelity: SortingFidelity::Kinematic,
            max_episode_steps: default_max_steps(),
            dt_s: default_dt(),
            module: ModuleConfig::default(),
            arrivals: ArrivalConfig::default(),
            reward: SortingRewardConfig::default(),
            generator: SortingGeneratorConfig::default(),
            dynamic: DynamicConfig::default(),
            heuristic: HeuristicConfig::default(),
        }
    }
}

impl SortingConfig {
    /// Parses and checks a scenario file.
    pub fn from_toml(text: &str) -> Result<Self, TaskError> {
        let cfg: Self = crate::scenario::parse(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value, naming the key of the first bad one.
    pub fn validate(&self) -> Result<(), TaskError> {
        if self.task != "sorting" {
            return Err(TaskError::scenario(
                "task",
                format!("expected \"sorting\", got \"{}\"", self.task),
            ));
        }
        check_range("max_episode_steps", self.max_episode_steps as f64, 1.0, 1e7)?;
        check_range("dt_s", self.dt_s as f64, 1e-4, 1.0)?;
        check_range(
            "heuristic.target_gap_m",
            self.heuristic.target_gap_m as f64,
            1e-3,
            10.0,
        )?;
        let m = &self.module;
        check_range("module.rows", m.rows as f64, 1.0, 64.0)?;
        check_range("module.columns", m.columns as f64, 1.0, 64.0)?;
        check_range("module.cell_m", m.cell_m as f64, 0.01, 5.0)?;
        check_range("module.modules", m.modules as f64, 1.0, 8.0)?;
        check_range("module.speed_max_mps", m.speed_max_mps as f64, 1e-3, 20.0)?;
        let [a0, a1] = m.angle_range_rad;
        if !(a0.is_finite()
            && a1.is_finite()
            && a0 < a1
            && a1 - a0 <= 2.0 * std::f32::consts::PI + 1e-6)
        {
            return Err(TaskError::scenario(
                "module.angle_range_rad",
                "need min < max spanning at most 2π",
            ));
        }
        check_range("module.feed_speed_mps", m.feed_speed_mps as f64, 1e-3, 20.0)?;
        check_range(
            "module.outfeed_speed_mps",
            m.outfeed_speed_mps as f64,
            1e-3,
            20.0,
        )?;
        check_range("module.reward_area_m", m.reward_area_m as f64, 0.05, 100.0)?;
        match &self.arrivals {
            ArrivalConfig::Episode {
                parcels,
                interval_steps,
                batch,
            } => {
                check_range("arrivals.parcels", *parcels as f64, 1.0, 1e6)?;
                if interval_steps[0] == 0 || interval_steps[1] < interval_steps[0] {
                    return Err(TaskError::scenario(
                        "arrivals.interval_steps",
                        "need 1 <= min <= max",
                    ));
                }
                if batch[0] == 0 || batch[1] < batch[0] {
                    return Err(TaskError::scenario(
                        "arrivals.batch",
                        "need 1 <= min <= max",
                    ));
                }
            }
            ArrivalConfig::Stream { pph } => check_range("arrivals.pph", *pph as f64, 1.0, 1e6)?,
            ArrivalConfig::KeepPresent { parcels } => {
                check_range("arrivals.parcels", *parcels as f64, 1.0, 1000.0)?
            }
        }
        let r = &self.reward;
        if let ScoreGain::Fixed(g) = r.gain {
            check_range("reward.gain", g as f64, -1e6, 1e6)?;
        }
        check_range("reward.score_cap", r.score_cap as f64, -1e6, 1e6)?;
        check_range("reward.bonus", r.bonus as f64, -1e6, 1e6)?;
        check_range(
            "reward.bonus_min_parcels",
            r.bonus_min_parcels as f64,
            0.0,
            1e6,
        )?;
        check_range("reward.min_gap_m", r.min_gap_m as f64, -10.0, 10.0)?;
        check_range("reward.jam_after_s", r.jam_after_s as f64, 0.0, 1e6)?;
        let sizes = self.generator.sizes.resolve("generator.sizes")?;
        let width = m.columns as f32 * m.cell_m;
        if sizes.max_side_m() > width {
            return Err(TaskError::scenario(
                "generator.sizes",
                format!(
                    "parcels up to {} m do not fit the module's {width} m width",
                    sizes.max_side_m()
                ),
            ));
        }
        check_range(
            "generator.min_spacing_m",
            self.generator.min_spacing_m as f64,
            0.0,
            10.0,
        )?;
        let d = &self.dynamic;
        check_range("dynamic.substeps", d.substeps as f64, 1.0, 100.0)?;
        check_range(
            "dynamic.slip_scale_mps",
            d.slip_scale_mps as f64,
            1e-4,
            10.0,
        )?;
        check_range(
            "dynamic.friction_scale",
            d.friction_scale as f64,
            1e-3,
            100.0,
        )?;
        check_range(
            "dynamic.sample_spacing_m",
            d.sample_spacing_m as f64,
            1e-3,
            1.0,
        )?;
        check_range(
            "dynamic.solver_iterations",
            self.dynamic.solver_iterations as f64,
            1.0,
            64.0,
        )?;
        check_range(
            "dynamic.contact_friction",
            d.contact_friction as f64,
            0.0,
            2.0,
        )?;
        // Cells, feed and outfeed drive the parcels: none is faster than the fastest of them.
        let top = m
            .speed_max_mps
            .max(m.feed_speed_mps)
            .max(m.outfeed_speed_mps);
        if self.fidelity == SortingFidelity::Dynamic {
            check_ccd("dynamic.ccd", d.ccd, top, self.dt_s, d.substeps)?;
        }
        Ok(())
    }

    /// Cells per module, N = n·m.
    pub fn cells_per_module(&self) -> usize {
        self.module.rows * self.module.columns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamic_ccd_off_is_refused_where_a_parcel_could_pass_a_wall_in_one_substep() {
        let mut c = SortingConfig {
            fidelity: SortingFidelity::Dynamic,
            ..SortingConfig::default()
        };
        c.validate().unwrap();
        // The fastest surface (the cells' 2 m/s here) for 0.5 s in 4 substeps: 0.25 m.
        c.dt_s = 0.5;
        c.module.feed_speed_mps = 0.5;
        c.module.outfeed_speed_mps = 0.5;
        assert_eq!(c.validate().unwrap_err().field(), "dynamic.ccd");
        c.dynamic.ccd = true;
        c.validate().unwrap();
        c.dynamic.ccd = false;
        // The feed as the fastest surface: 2.5 m/s × 0.35 s / 4 = 0.22 m (the cells' 0.175).
        c.dt_s = 0.35;
        c.validate().unwrap();
        c.module.feed_speed_mps = 2.5;
        assert_eq!(c.validate().unwrap_err().field(), "dynamic.ccd");
        c.fidelity = SortingFidelity::Kinematic;
        c.validate().unwrap();
    }
}
