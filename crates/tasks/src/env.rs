//! The environment API, in the Gymnasium shape: `reset(seed)`, `step(&action)`, `spec()`.
//!
//! Observations that are sets of parcels are first-class ([`Observation::Set`]): the env
//! emits the parcels present now, in a documented order, and fixed-size encodings are left to
//! the learner. What only the tasks made of parcels have (the parcels, observations of
//! detected parcels, and for the S3 padding of seed 000 set items as the env's own parcel
//! generator would produce them) is a capability, [`Env::parcel_world`] → [`ParcelWorld`].

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::conveyor::{ConveyorInfo, Parcel};
use crate::error::TaskError;
use crate::insertion::InsertionInfo;
use crate::render::Scene;
use crate::task::TaskKind;

/// A box in ℝⁿ with named, unit-carrying dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    /// Shape of the tensor (flat vectors have one entry).
    pub shape: Vec<usize>,
    /// Lower bound per dimension.
    pub low: Vec<f32>,
    /// Upper bound per dimension.
    pub high: Vec<f32>,
    /// Name of each dimension, e.g. `cell[3].speed_mps`.
    pub names: Vec<String>,
    /// Unit of each dimension (`m`, `m/s`, `rad`, `1` for normalised values).
    pub units: Vec<String>,
}

impl BoxSpace {
    /// Number of scalar values.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Checks length and finiteness; returns the first problem, naming the index.
    pub fn validate(&self, values: &[f32]) -> Result<(), TaskError> {
        if values.len() != self.dim() {
            return Err(TaskError::ActionLength {
                expected: self.dim(),
                got: values.len(),
            });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TaskError::ActionNotFinite {
                index,
                name: self.names[index].clone(),
                value,
            });
        }
        Ok(())
    }

    /// Clamps `value` of dimension `i` into the box.
    #[inline]
    pub fn clip(&self, i: usize, value: f32) -> f32 {
        value.clamp(self.low[i], self.high[i])
    }

    /// Checks `values` like [`validate`](Self::validate) and writes them, clipped into the
    /// box, to `out` (one pass; `out` is scratch and may be partly written on error).
    pub fn validate_clip_into(&self, values: &[f32], out: &mut Vec<f32>) -> Result<(), TaskError> {
        if values.len() != self.dim() {
            return Err(TaskError::ActionLength {
                expected: self.dim(),
                got: values.len(),
            });
        }
        out.clear();
        let mut finite = true;
        out.extend(
            values
                .iter()
                .zip(self.low.iter().zip(&self.high))
                .map(|(&v, (&lo, &hi))| {
                    finite &= v.is_finite();
                    v.clamp(lo, hi)
                }),
        );
        if finite {
            Ok(())
        } else {
            self.validate(values)
        }
    }
}

/// The observation space of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObservationSpace {
    /// A fixed-size vector.
    Box(BoxSpace),
    /// A variable-length set of items, each a point of `item`; at most `max_items` at once.
    Set {
        /// The space of one item.
        item: BoxSpace,
        /// The most items that can be present (the scenario's cap).
        max_items: usize,
    },
}

/// What an env promises about its inputs and outputs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvSpec {
    /// The task.
    pub task: TaskKind,
    /// Model fidelity (`paper-code`, `rigid`, `kinematic`, `dynamic`).
    pub fidelity: String,
    /// Observation space.
    pub observation: ObservationSpace,
    /// Action space; actions outside the box are clipped, non-finite ones refused.
    pub action: BoxSpace,
    /// Simulated seconds per `step`.
    pub dt_s: f32,
    /// Steps after which an episode is truncated.
    pub max_episode_steps: u32,
    /// A reflection that maps the task onto itself, if it has one ([`Mirror`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mirror: Option<Mirror>,
}

/// A mirror symmetry of a task: reflecting the state maps trajectories onto trajectories, so
/// (observation ⊙ `observation_sign`, action ⊙ `action_sign`) is as valid a transition, with
/// the same reward, as the one it mirrors. Learners may use it to double their data
/// (`ppo.mirror_augment`). Only sign flips: every reflection here keeps each component in
/// place, and the action box is symmetric where a sign flips.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mirror {
    /// What is reflected, in words (`x ↦ −x`).
    pub about: String,
    /// +1 or −1 per observation component.
    pub observation_sign: Vec<f32>,
    /// +1 or −1 per action component.
    pub action_sign: Vec<f32>,
}

impl Mirror {
    /// Mirrors `rows` of `sign.len()` values each in place.
    pub fn apply(sign: &[f32], rows: &mut [f32]) {
        for row in rows.chunks_exact_mut(sign.len()) {
            for (v, s) in row.iter_mut().zip(sign) {
                *v *= s;
            }
        }
    }
}

/// One observation.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Observation {
    /// A fixed-size vector.
    Vector(Vec<f32>),
    /// `items.len() / item_dim` items of `item_dim` values each, row-major, in the order the
    /// task documents (singulation: nearest the goal first).
    Set {
        /// Values per item.
        item_dim: usize,
        /// The items, flattened.
        items: Vec<f32>,
    },
}

impl Observation {
    /// The flat values (vector or all items).
    pub fn values(&self) -> &[f32] {
        match self {
            Self::Vector(v) => v,
            Self::Set { items, .. } => items,
        }
    }

    /// Number of items of a set observation (1 for a vector).
    pub fn len_items(&self) -> usize {
        match self {
            Self::Vector(_) => 1,
            Self::Set { item_dim, items } => items.len() / item_dim,
        }
    }
}

/// Side information of a step (metrics inputs; not for the policy): the step count every
/// task keeps, and what the task's family adds ([`TaskInfo`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StepInfo {
    /// Steps taken in this episode, including this one.
    pub step: u32,
    /// The task family's side information.
    pub task: TaskInfo,
}

/// The side information of a task family. A task without any (Pendulum) leaves it `None`;
/// a new family adds a variant here and its message to the wire's `oneof`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(tag = "family", rename_all = "snake_case")]
pub enum TaskInfo {
    /// Nothing beyond the step count.
    #[default]
    None,
    /// The conveyor tasks (singulation, sorting): parcel counts and goal-line crossings.
    Conveyor(ConveyorInfo),
    /// Insertion: how the episode ended.
    Insertion(InsertionInfo),
}

impl TaskInfo {
    /// The conveyor counters, if this is a conveyor step.
    pub fn conveyor(&self) -> Option<&ConveyorInfo> {
        match self {
            Self::Conveyor(c) => Some(c),
            _ => None,
        }
    }

    /// The conveyor counters to write, made so when the info was of another family (a
    /// reused [`Step`]; its crossings buffer is kept across steps).
    pub fn conveyor_mut(&mut self) -> &mut ConveyorInfo {
        if !matches!(self, Self::Conveyor(_)) {
            *self = Self::Conveyor(ConveyorInfo::default());
        }
        match self {
            Self::Conveyor(c) => c,
            _ => unreachable!("set just above"),
        }
    }

    /// The insertion outcome, if this is an insertion step.
    pub fn insertion(&self) -> Option<&InsertionInfo> {
        match self {
            Self::Insertion(i) => Some(i),
            _ => None,
        }
    }

    /// Whether the step reached the task's goal (insertion: the peg is in; false for tasks
    /// without one).
    pub fn goal_reached(&self) -> bool {
        self.insertion().is_some_and(|i| i.goal_reached)
    }
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    /// Observation after the step.
    pub obs: Observation,
    /// Reward for the step.
    pub reward: f32,
    /// The episode reached a terminal state (jam, all parcels through).
    pub terminated: bool,
    /// The episode was cut at the time limit.
    pub truncated: bool,
    /// Metrics inputs.
    pub info: StepInfo,
}

impl Step {
    /// An empty step to be filled by [`Env::step_into`].
    pub fn empty() -> Self {
        Self {
            obs: Observation::Vector(Vec::new()),
            reward: 0.0,
            terminated: false,
            truncated: false,
            info: StepInfo::default(),
        }
    }

    /// Writes a finished step's results (every task fills its steps this way; the family's
    /// [`TaskInfo`] is the task's to write).
    pub fn fill(
        &mut self,
        obs: &Observation,
        reward: f32,
        terminated: bool,
        truncated: bool,
        step: u32,
    ) {
        self.obs.clone_from(obs);
        self.reward = reward;
        self.terminated = terminated;
        self.truncated = truncated;
        self.info.step = step;
    }

    /// Terminated or truncated.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A simulated task. One seed gives one trajectory, bit for bit.
pub trait Env: Send {
    /// Spaces, units and limits.
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode from `seed` and returns its first observation.
    fn reset(&mut self, seed: u64) -> Observation;

    /// Advances one step, writing into `out` (buffers are reused: no allocation once warm).
    /// On error nothing in the env has changed.
    fn step_into(&mut self, action: &[f32], out: &mut Step) -> Result<(), TaskError>;

    /// Advances one step.
    fn step(&mut self, action: &[f32]) -> Result<Step, TaskError> {
        let mut out = Step::empty();
        self.step_into(action, &mut out)?;
        Ok(out)
    }

    /// The current observation (as the last `reset`/`step` returned it).
    fn observe_into(&self, out: &mut Observation);

    /// The parcel world of a conveyor task (singulation, sorting): its parcels, and their
    /// observation as the env encodes it. `None` for the tasks without parcels (the default).
    fn parcel_world(&self) -> Option<&dyn ParcelWorld> {
        None
    }

    /// Everything a renderer needs: surfaces with their current speeds, parcels, goal lines
    /// (built on demand, so stepping never pays for it).
    fn scene(&mut self) -> Scene<'_>;
}

/// What the tasks made of parcels offer beyond [`Env`]: the parcels themselves, observations
/// of other parcels (detected in a camera frame) encoded as the env's own, and, where the
/// observation is a set, set items drawn as the env's parcel generator would make them.
pub trait ParcelWorld {
    /// The parcels present, in world coordinates.
    fn parcels(&self) -> &[Parcel];

    /// The observation this env would give if `parcels` (world coordinates, e.g. detected in
    /// a camera frame) were the parcels present, encoded by the same code as its own.
    fn observe_parcels(&self, parcels: &[Parcel]) -> Result<Observation, TaskError>;

    /// Appends `count` set items drawn as the env's parcel generator would produce them at the
    /// infeed, encoded like observation items (the S3 padding of seed 000, §2.2). Fails where
    /// the observation is not a set (the default).
    fn sample_set_items(
        &self,
        _rng: &mut dyn RngCore,
        _count: usize,
        _out: &mut Vec<f32>,
    ) -> Result<(), TaskError> {
        Err(TaskError::invalid(
            "observation",
            "the observations are fixed-size vectors, not sets",
        ))
    }
}
