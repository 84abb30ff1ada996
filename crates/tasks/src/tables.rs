//! The seed papers' result tables, as a task's registry entry names them (`Task::TABLES`):
//! which scenarios are the columns, which metrics fill the cells and which baseline
//! controllers stand beside the learned policies. The records fill them: every policy row is
//! the best evaluation of that policy's runs on the column's scenario, every baseline row a
//! controller evaluated on the same episodes (`actuate_rl::eval::evaluate_controller`).

use serde::Serialize;

/// One table of a paper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperTable {
    /// Its key in URLs (`singulation-scenarios`).
    pub id: &'static str,
    /// Its title.
    pub title: &'static str,
    /// Where in the seed it is.
    pub source: &'static str,
    /// The task's metrics in its cells, in order (the first picks a row's best evaluation).
    pub metrics: &'static [&'static str],
    /// Its columns, one scenario each.
    pub columns: &'static [PaperColumn],
    /// The controllers beside the policies (the task's own).
    pub baselines: &'static [&'static str],
    /// What the paper reports in it, to read the records against.
    pub reported: &'static [Reported],
}

/// A row of numbers as the paper prints them: one metric of one method, per column (none
/// where the paper gives no number for that column).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reported {
    /// The method as the paper names it.
    pub label: &'static str,
    /// The metric (one of the table's).
    pub metric: &'static str,
    /// One per column.
    pub values: &'static [Option<f64>],
}

/// A column: a scenario by name, as the scenario catalog resolves it (a file of `configs/`
/// or a built-in variant), with overrides of its keys (`region=G`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PaperColumn {
    /// Its heading.
    pub label: &'static str,
    /// The scenario's name.
    pub scenario: &'static str,
    /// `KEY=VALUE` overrides of the scenario's keys.
    pub overrides: &'static [&'static str],
}

impl PaperColumn {
    /// A column of the scenario `scenario` as it is.
    pub const fn of(label: &'static str, scenario: &'static str) -> Self {
        Self {
            label,
            scenario,
            overrides: &[],
        }
    }
}
