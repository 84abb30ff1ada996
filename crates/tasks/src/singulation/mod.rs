//! Singulation (seed 000): a sparse 2D array of belt actuators spaces out a dense parcel
//! stream so that parcels cross the goal line at least PI apart.
//!
//! - [`config`]: the scenario, with the reference code's numbers in SI units;
//! - [`array`]: the belt layout and speeds ([`BeltArray`]);
//! - [`env`]: the environment ([`SingulationEnv`]) with its two fidelities;
//! - [`greedy`]: Kim's greedy controller, the baseline;
//! - [`Singulation`]: the task's registry entry, with its metrics.

pub mod array;
pub mod config;
pub mod env;
pub mod greedy;

pub use array::BeltArray;
pub use config::{SingulationConfig, SingulationFidelity};
pub use env::SingulationEnv;
pub use greedy::Greedy;

use crate::controllers::Controller;
use crate::conveyor::ConveyorRecorder;
use crate::env::{Env, EnvSpec};
use crate::error::TaskError;
use crate::metrics::{Aggregate, EpisodeRecorder, MetricDef};
use crate::tables::{PaperColumn, PaperTable, Reported};
use crate::task::Task;

/// The registry's entry.
pub struct Singulation;

impl Task for Singulation {
    type Config = SingulationConfig;
    const NAME: &'static str = "singulation";
    const SUMMARY: &'static str =
        "a 2D array of belt actuators spaces out a dense parcel stream (seed 000)";
    const FIDELITIES: &'static [&'static str] = &["paper-code", "rigid"];
    const CONTROLLERS: &'static [&'static str] = &["greedy"];
    /// Seed 000 §4: the pass rate η, throughput N_p and efficiency E = N_p·η.
    const METRICS: &'static [MetricDef] = &[
        MetricDef::mean(
            "pass_rate",
            "Pass rate",
            "1",
            true,
            "share of the parcels crossing the goal line with a gap d ≥ PI (seed 000 §2.1, η)",
        ),
        MetricDef {
            name: "pooled_pass_rate",
            display: "Pooled pass rate",
            unit: "1",
            description: "parcels passed over parcels out across all episodes (one short \
                          jammed episode weighs as little as its parcels)",
            selectable: true,
            aggregate: Aggregate::Pooled {
                of: "pass_rate",
                numerator: "passed",
                denominator: "parcels_out",
            },
        },
        MetricDef::mean(
            "efficiency_pph",
            "Efficiency",
            "parcels/h",
            true,
            "E = N_p · η, passed parcels per hour (seed 000 §4)",
        ),
        MetricDef::mean(
            "pph",
            "Throughput",
            "parcels/h",
            true,
            "parcels crossing the goal line per simulated hour (seed 000's N_p)",
        ),
        MetricDef::mean(
            "passed",
            "Passed",
            "parcels",
            false,
            "parcels that crossed with a gap of at least PI",
        ),
        MetricDef::mean(
            "parcels_out",
            "Parcels out",
            "parcels",
            false,
            "parcels that crossed the goal line",
        ),
    ];

    /// Seed 000 Tables 1–2: pass rate η, throughput N_p and efficiency E per scenario (at most
    /// 5, 7, 9, 12, 15 and 20 parcels present), each policy beside the greedy controller.
    const TABLES: &'static [PaperTable] = &[PaperTable {
        id: "singulation-scenarios",
        title: "Pass rate, throughput and efficiency per scenario",
        source: "seed 000 Tables 1–2",
        metrics: &["pass_rate", "pph", "efficiency_pph"],
        columns: &[
            PaperColumn::of("5", "singulation-s05-paper-code"),
            PaperColumn::of("7", "singulation-s07-paper-code"),
            PaperColumn::of("9", "singulation-s09-paper-code"),
            PaperColumn::of("12", "singulation-s12-paper-code"),
            PaperColumn::of("15", "singulation-s15-paper-code"),
            PaperColumn::of("20", "singulation-s20-paper-code"),
        ],
        baselines: &["greedy"],
        // Seed 000 Table 1 (pass rate) and Table 2 (efficiency, pph), verbatim.
        reported: &[
            Reported {
                label: "Greedy method",
                metric: "pass_rate",
                values: &[
                    Some(0.8558),
                    Some(0.8528),
                    Some(0.8503),
                    Some(0.8709),
                    Some(0.8627),
                    Some(0.8531),
                ],
            },
            Reported {
                label: "Greedy method",
                metric: "efficiency_pph",
                values: &[
                    Some(3590.0),
                    Some(3600.0),
                    Some(3600.0),
                    Some(3691.0),
                    Some(3619.0),
                    Some(3653.0),
                ],
            },
            Reported {
                label: "Zero-padding-SAC",
                metric: "pass_rate",
                values: &[
                    Some(0.9682),
                    Some(0.9627),
                    Some(0.9738),
                    Some(0.9646),
                    Some(0.9797),
                    Some(0.9677),
                ],
            },
            Reported {
                label: "Zero-padding-SAC",
                metric: "efficiency_pph",
                values: &[
                    Some(4136.0),
                    Some(4279.0),
                    Some(4242.0),
                    Some(4374.0),
                    Some(4222.0),
                    Some(4398.0),
                ],
            },
            Reported {
                label: "Deep set-SAC",
                metric: "pass_rate",
                values: &[
                    Some(0.9712),
                    Some(0.9713),
                    Some(0.9757),
                    Some(0.9875),
                    Some(0.9750),
                    Some(0.9792),
                ],
            },
            Reported {
                label: "Deep set-SAC",
                metric: "efficiency_pph",
                values: &[
                    Some(4363.0),
                    Some(4392.0),
                    Some(4435.0),
                    Some(4550.0),
                    Some(4483.0),
                    Some(4512.0),
                ],
            },
            Reported {
                label: "S3-SAC",
                metric: "pass_rate",
                values: &[
                    Some(0.9873),
                    Some(0.9915),
                    Some(0.9871),
                    Some(0.9924),
                    Some(0.9902),
                    Some(0.9913),
                ],
            },
            Reported {
                label: "S3-SAC",
                metric: "efficiency_pph",
                values: &[
                    Some(4997.0),
                    Some(5045.0),
                    Some(5026.0),
                    Some(4992.0),
                    Some(5011.0),
                    Some(5040.0),
                ],
            },
        ],
    }];

    fn default_config() -> SingulationConfig {
        SingulationConfig::default()
    }

    fn config_from_toml(text: &str) -> Result<SingulationConfig, TaskError> {
        SingulationConfig::from_toml(text)
    }

    fn build(config: &SingulationConfig, seed: u64) -> Result<Box<dyn Env>, TaskError> {
        Ok(Box::new(SingulationEnv::new(config.clone(), seed)?))
    }

    fn controller(name: &str, config: &SingulationConfig) -> Option<Box<dyn Controller>> {
        (name == "greedy").then(|| Box::new(Greedy::new(config)) as Box<dyn Controller>)
    }

    fn recorder(spec: &EnvSpec) -> Box<dyn EpisodeRecorder> {
        Box::new(ConveyorRecorder::new(spec.dt_s, "pass_rate", true))
    }
}
