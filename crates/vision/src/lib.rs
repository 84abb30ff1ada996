//! Parcel detection in top-down frames of the belt and AMS scenes, and detections turned
//! into a task's observation.
//!
//! Until a learned detector (YOLOv8-n, seed 001 §4.2) is trained, [`ClassicalDetector`]
//! serves: parcels are told from the belt by colour (cardboard is warm, envelopes are
//! near-white, belts and floor are grey), the mask's connected components are parcels, and
//! each component's second moments give its oriented box. Its thresholds are set for the
//! renderer's default look (the look the simulation service streams), where
//! `tests/detect.rs` measures it on rendered frames against the simulator's ground truth;
//! the randomised look (`Appearance::randomized`: darker boxes, blur, noise) is not
//! measured and would need thresholds of its own.

mod classical;
mod observe;

pub use classical::{ClassicalDetector, DetectorConfig};
pub use observe::{Layout, detections_to_parcels};

/// An oriented box in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Centre, pixels from the left.
    pub cx: f32,
    /// Centre, pixels from the top.
    pub cy: f32,
    /// Extent along the box's first axis, pixels.
    pub width: f32,
    /// Extent along its second axis, pixels.
    pub height: f32,
    /// Angle of the first axis, radians counter-clockwise from +x on screen (image y down,
    /// so counter-clockwise as seen).
    pub angle: f32,
    /// Confidence in [0, 1].
    pub score: f32,
    /// `box` or `envelope`.
    pub label: &'static str,
}
