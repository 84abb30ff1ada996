//! The conveyor world both belt tasks share: parcels as rectangles, the parcel generator,
//! collision tests (parry, through rapier's re-export), the planar rigid-body world used by the
//! `rigid` / `dynamic` fidelities, the bookkeeping both envs share ([`ConveyorWorld`]), and
//! the measurements (gap at a goal line, throughput, jams).

mod collision;
mod generator;
mod metrics;
mod parcel;
mod rigid;
mod world;

pub use collision::{aabb_lateral_overlap, parcels_intersect};
pub use generator::{
    MixtureComponent, ParcelDraw, ParcelGenerator, SINGULATION_UNIT_M, SizeDistribution, TableEntry,
};
pub use metrics::{
    ConveyorRecorder, EpisodeMetrics, GapHistogram, Interval, RolloutSummary, gap_to_nearest_ahead,
    gap_to_nearest_behind,
};
pub use parcel::{Parcel, ParcelKind};
pub use rigid::{GUIDE_THICKNESS_M, RigidConveyor, RigidParams, SurfaceField, check_ccd};
pub use world::{ConveyorInfo, ConveyorWorld, Crossing};
