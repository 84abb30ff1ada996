//! What both conveyor envs keep the same way: the parcels present with their rigid bodies
//! (the `rigid` / `dynamic` fidelities), parcel ids, the episode's counters, the end of an
//! episode, and the side information of a step ([`ConveyorInfo`]).

use serde::Serialize;

use super::{Parcel, RigidConveyor};
use crate::env::{Observation, Step};
use crate::error::TaskError;

/// A parcel crossing the goal line this step, with the gap measured there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossing {
    /// Parcel id.
    pub parcel_id: u64,
    /// Gap to the neighbour the task measures against, metres; `None` when there is none.
    pub gap_m: Option<f32>,
    /// Whether the gap meets the task's requirement.
    pub passed: bool,
}

/// A conveyor step's side information ([`crate::TaskInfo::Conveyor`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ConveyorInfo {
    /// Parcels generated so far in this episode.
    pub parcels_in: u32,
    /// Parcels that left the simulated area so far.
    pub parcels_removed: u32,
    /// Parcels present now.
    pub parcels_present: u32,
    /// Goal-line crossings during this step.
    pub crossings: Vec<Crossing>,
    /// The episode ended because the parcels stopped moving.
    pub jammed: bool,
}

/// The parcels of a conveyor env and their bookkeeping. Parcels enter through
/// [`push`](Self::push) / [`insert`](Self::insert) (counted in, the next id used) and leave
/// through [`remove`](Self::remove) / [`remove_front`](Self::remove_front) (counted out); the
/// rigid bodies, where there are any, follow index for index.
pub struct ConveyorWorld {
    /// The parcels present, in the env's order.
    pub parcels: Vec<Parcel>,
    /// Their rigid bodies (the rigid / dynamic fidelities), index for index.
    pub rigid: Option<RigidConveyor>,
    next_id: u64,
    steps: u32,
    parcels_in: u32,
    removed: u32,
    done: bool,
}

impl ConveyorWorld {
    /// An empty world, with rigid bodies when `rigid` is given.
    pub fn new(rigid: Option<RigidConveyor>) -> Self {
        Self {
            parcels: Vec::new(),
            rigid,
            next_id: 0,
            steps: 0,
            parcels_in: 0,
            removed: 0,
            done: false,
        }
    }

    /// Empties the world and its counters for a new episode.
    pub fn reset(&mut self) {
        self.parcels.clear();
        if let Some(r) = &mut self.rigid {
            r.clear();
        }
        self.next_id = 0;
        self.steps = 0;
        self.parcels_in = 0;
        self.removed = 0;
        self.done = false;
    }

    /// The id the next parcel to enter gets.
    pub fn next_id(&self) -> u64 {
        self.next_id
    }

    /// Steps taken in the episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Parcels that entered in the episode.
    pub fn parcels_in(&self) -> u32 {
        self.parcels_in
    }

    /// Adds `parcel` (made with [`next_id`](Self::next_id)) at the end.
    pub fn push(&mut self, parcel: Parcel) {
        self.count_in();
        if let Some(r) = &mut self.rigid {
            r.push(&parcel);
        }
        self.parcels.push(parcel);
    }

    /// Adds `parcel` (made with [`next_id`](Self::next_id)) at `index`.
    pub fn insert(&mut self, index: usize, parcel: Parcel) {
        self.count_in();
        if let Some(r) = &mut self.rigid {
            r.insert(index, &parcel);
        }
        self.parcels.insert(index, parcel);
    }

    fn count_in(&mut self) {
        self.next_id += 1;
        self.parcels_in += 1;
    }

    /// Takes the parcel at `index` out of the world.
    pub fn remove(&mut self, index: usize) {
        self.parcels.remove(index);
        if let Some(r) = &mut self.rigid {
            r.remove(index);
        }
        self.removed += 1;
    }

    /// Takes the first `n` parcels out of the world.
    pub fn remove_front(&mut self, n: usize) {
        self.parcels.drain(..n);
        if let Some(r) = &mut self.rigid {
            for _ in 0..n {
                r.remove(0);
            }
        }
        self.removed += n as u32;
    }

    /// Starts a step: refused once the episode has ended; clears `out`'s crossings.
    pub fn begin_step(&self, out: &mut Step) -> Result<(), TaskError> {
        if self.done {
            return Err(TaskError::NeedsReset);
        }
        out.info.task.conveyor_mut().crossings.clear();
        Ok(())
    }

    /// Counts the step taken; returns the steps of the episode so far.
    pub fn count_step(&mut self) -> u32 {
        self.steps += 1;
        self.steps
    }

    /// Ends a step: the episode ends when it `terminated` or was `truncated`, and `out` gets
    /// the step's results and the counters (its crossings were written during the step).
    pub fn end_step(
        &mut self,
        out: &mut Step,
        obs: &Observation,
        reward: f32,
        (terminated, truncated): (bool, bool),
        jammed: bool,
    ) {
        self.done = terminated || truncated;
        out.fill(obs, reward, terminated, truncated, self.steps);
        let info = out.info.task.conveyor_mut();
        info.parcels_in = self.parcels_in;
        info.parcels_removed = self.removed;
        info.parcels_present = self.parcels.len() as u32;
        info.jammed = jammed;
    }
}
