//! The JSON types shared by several areas, and their conversions from the wire.

use actuate_proto::common::v1 as pb;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A box in ℝⁿ with named, unit-carrying dimensions.
#[derive(Debug, Serialize, ToSchema)]
pub struct Space {
    /// Tensor shape.
    pub shape: Vec<u32>,
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
    /// Dimension names.
    pub names: Vec<String>,
    /// Units (`m`, `m/s`, `rad`, `1`).
    pub units: Vec<String>,
}

/// What an env promises about its inputs and outputs.
#[derive(Debug, Serialize, ToSchema)]
pub struct EnvSpec {
    /// Task.
    pub task: String,
    /// Model fidelity.
    pub fidelity: String,
    /// `box` (a vector) or `set` (variable-length items).
    pub observation_kind: String,
    /// The vector's space, or one item's for sets.
    pub observation: Option<Space>,
    /// Most items of a set observation.
    pub max_items: Option<u32>,
    /// The action space.
    pub action: Option<Space>,
    /// Simulated seconds per step.
    pub dt_s: f32,
    /// Steps after which an episode is truncated.
    pub max_episode_steps: u32,
}

fn space(b: pb::BoxSpace) -> Space {
    Space {
        shape: b.shape,
        low: b.low,
        high: b.high,
        names: b.names,
        units: b.units,
    }
}

impl From<pb::EnvSpec> for EnvSpec {
    fn from(s: pb::EnvSpec) -> Self {
        use pb::observation_space::Kind;
        let (kind, observation, max_items) = match s.observation.and_then(|o| o.kind) {
            Some(Kind::Box(b)) => ("box", Some(space(b)), None),
            Some(Kind::Set(set)) => ("set", set.item.map(space), Some(set.max_items)),
            None => ("box", None, None),
        };
        Self {
            task: s.task,
            fidelity: s.fidelity,
            observation_kind: kind.into(),
            observation,
            max_items,
            action: s.action.map(space),
            dt_s: s.dt_s,
            max_episode_steps: s.max_episode_steps,
        }
    }
}

/// One observation: a vector (`item_dim` 0) or a set of `values.len() / item_dim` items.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct Observation {
    /// The values, row-major.
    pub values: Vec<f32>,
    /// Values per item for sets; 0 for vectors.
    #[serde(default)]
    pub item_dim: u32,
}

impl From<pb::Observation> for Observation {
    fn from(o: pb::Observation) -> Self {
        Self {
            values: o.values,
            item_dim: o.item_dim,
        }
    }
}

impl From<Observation> for pb::Observation {
    fn from(o: Observation) -> Self {
        Self {
            values: o.values,
            item_dim: o.item_dim,
        }
    }
}

/// A metric over episodes.
#[derive(Debug, Serialize, ToSchema)]
pub struct MetricSummary {
    /// Name.
    pub name: String,
    /// Mean.
    pub mean: f64,
    /// Half-width of the 95 % interval.
    pub ci95: f64,
    /// Samples.
    pub n: u32,
}

impl From<pb::MetricSummary> for MetricSummary {
    fn from(m: pb::MetricSummary) -> Self {
        Self {
            name: m.name,
            mean: m.mean,
            ci95: m.ci95,
            n: m.n,
        }
    }
}
