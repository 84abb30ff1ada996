//! Sorting / gap creation (seed 001): an n×m matrix of AMS cells, each with a speed and a
//! direction, opens gaps along the travel direction between parcels fed from below.
//!
//! - [`config`]: the scenario;
//! - [`kinematic`]: Algorithm 1 and the module layout;
//! - [`reward`]: Algorithm 2;
//! - [`env`]: the environment ([`SortingEnv`]), kinematic or dynamic;
//! - [`heuristic`]: the speed-gradient controller, the baseline;
//! - [`Sorting`]: the task's registry entry, with its metrics.

pub mod config;
pub mod env;
pub mod heuristic;
pub mod kinematic;
pub mod reward;

pub use config::{ArrivalConfig, ScoreGain, SortingConfig, SortingFidelity};
pub use env::SortingEnv;
pub use heuristic::Heuristic;
pub use kinematic::{AmsLayout, KinematicScratch, kinematic_step};
pub use reward::gap_reward;

use crate::controllers::Controller;
use crate::conveyor::ConveyorRecorder;
use crate::env::{Env, EnvSpec};
use crate::error::TaskError;
use crate::metrics::{Aggregate, EpisodeRecorder, MetricDef};
use crate::tables::{PaperColumn, PaperTable, Reported};
use crate::task::Task;

/// The registry's entry.
pub struct Sorting;

impl Task for Sorting {
    type Config = SortingConfig;
    const NAME: &'static str = "sorting";
    const SUMMARY: &'static str =
        "an n×m matrix of AMS cells opens gaps between parcels (seed 001)";
    const FIDELITIES: &'static [&'static str] = &["kinematic", "dynamic"];
    const CONTROLLERS: &'static [&'static str] = &["heuristic"];
    /// Seed 001 §5: sorting accuracy and throughput.
    const METRICS: &'static [MetricDef] = &[
        MetricDef::mean(
            "accuracy",
            "Sorting accuracy",
            "1",
            true,
            "share of the parcels leaving the module with a gap above min_gap_m to the one \
             ahead (seed 001 §5)",
        ),
        MetricDef {
            name: "pooled_accuracy",
            display: "Pooled accuracy",
            unit: "1",
            description: "parcels sorted over parcels out across all episodes",
            selectable: true,
            aggregate: Aggregate::Pooled {
                of: "accuracy",
                numerator: "passed",
                denominator: "parcels_out",
            },
        },
        MetricDef::mean(
            "pph",
            "Throughput",
            "parcels/h",
            true,
            "parcels leaving the module per simulated hour (seed 001: 6,000 pph)",
        ),
        MetricDef::mean(
            "passed",
            "Sorted",
            "parcels",
            false,
            "parcels that left with a large enough gap",
        ),
        MetricDef::mean(
            "parcels_out",
            "Parcels out",
            "parcels",
            false,
            "parcels that left the module",
        ),
    ];

    /// Seed 001: accuracy and throughput on the training setting (its Table 1), the 6,000 pph
    /// stream of the line's specification (§3.1, §4.1.7), the dynamic model (§6) and the
    /// mixed flow with envelopes (§5.2), each policy beside the heuristic.
    const TABLES: &'static [PaperTable] = &[PaperTable {
        id: "sorting-scenarios",
        title: "Accuracy and throughput per scenario",
        source: "seed 001 §4.1.7, §5.2, §6",
        metrics: &["accuracy", "pph"],
        columns: &[
            PaperColumn::of("6,000 pph stream", "sorting-stream-6000pph"),
            PaperColumn::of("Table 1 setting", "sorting-table1"),
            PaperColumn::of("Dynamic model", "sorting-dynamic"),
            PaperColumn::of("Envelopes", "sorting-envelopes-mixed"),
        ],
        baselines: &["heuristic"],
        // Seed 001: ≈ 97 % in simulation at ≈ 6,000 pph (§4.1.7), ≈ 94 % with envelopes on the
        // real line (§5.2; in simulation it gives none); no number for the other two.
        reported: &[
            Reported {
                label: "PPO",
                metric: "accuracy",
                values: &[Some(0.97), None, None, Some(0.94)],
            },
            Reported {
                label: "PPO",
                metric: "pph",
                values: &[Some(6000.0), None, None, Some(6000.0)],
            },
        ],
    }];

    fn default_config() -> SortingConfig {
        SortingConfig::default()
    }

    fn config_from_toml(text: &str) -> Result<SortingConfig, TaskError> {
        SortingConfig::from_toml(text)
    }

    fn build(config: &SortingConfig, seed: u64) -> Result<Box<dyn Env>, TaskError> {
        Ok(Box::new(SortingEnv::new(config.clone(), seed)?))
    }

    fn controller(name: &str, config: &SortingConfig) -> Option<Box<dyn Controller>> {
        (name == "heuristic").then(|| Box::new(Heuristic::new(config)) as Box<dyn Controller>)
    }

    fn recorder(spec: &EnvSpec) -> Box<dyn EpisodeRecorder> {
        Box::new(ConveyorRecorder::new(spec.dt_s, "accuracy", false))
    }
}
