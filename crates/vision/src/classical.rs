//! The classical detector: colour segmentation, connected components, moments.

use image::RgbImage;

use crate::Detection;

/// Thresholds of the classical detector.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// Smallest component kept, pixels.
    pub min_area_px: usize,
    /// Cardboard: red exceeds blue by at least this (0–255 levels).
    pub warm_margin: u8,
    /// Cardboard: green at least this fraction of red (goal lines are red, not cardboard).
    pub min_green_over_red: f32,
    /// Cardboard: red at least this (the darkened rim of a parcel is left out, so touching
    /// parcels stay apart).
    pub min_red: u8,
    /// Envelopes: every channel at least this.
    pub min_white: u8,
    /// Pixels the renderer darkens at each parcel's rim, added back to the box's extents.
    pub rim_px: f32,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            min_area_px: 12,
            warm_margin: 40,
            min_green_over_red: 0.55,
            min_red: 135,
            min_white: 200,
            rim_px: 1.5,
        }
    }
}

/// Parcels by colour, components and moments.
#[derive(Debug, Clone, Default)]
pub struct ClassicalDetector {
    /// Its thresholds.
    pub config: DetectorConfig,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    None,
    Box,
    Envelope,
}

impl ClassicalDetector {
    /// The name reported with detections.
    pub const NAME: &'static str = "classical-colour-components";

    fn classify(&self, [r, g, b]: [u8; 3]) -> Class {
        let c = &self.config;
        if r.min(g).min(b) >= c.min_white {
            Class::Envelope
        } else if r >= c.min_red
            && r.saturating_sub(b) >= c.warm_margin
            && f32::from(g) >= c.min_green_over_red * f32::from(r)
        {
            Class::Box
        } else {
            Class::None
        }
    }

    /// The parcels in `image`, highest score first.
    pub fn detect(&self, image: &RgbImage) -> Vec<Detection> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let class: Vec<Class> = image.pixels().map(|p| self.classify(p.0)).collect();
        let mut label = vec![0u32; w * h];
        let mut detections = Vec::new();
        let mut stack = Vec::new();
        let mut next = 0u32;
        for start in 0..w * h {
            if class[start] == Class::None || label[start] != 0 {
                continue;
            }
            next += 1;
            let kind = class[start];
            // Flood fill (4-connected) with running moments.
            let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) =
                (0f64, 0f64, 0f64, 0f64, 0f64, 0f64);
            label[start] = next;
            stack.push(start);
            while let Some(i) = stack.pop() {
                let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                n += 1.0;
                sx += x;
                sy += y;
                sxx += x * x;
                syy += y * y;
                sxy += x * y;
                let (px, py) = (i % w, i / w);
                let neighbours = [
                    (px > 0).then(|| i - 1),
                    (px + 1 < w).then(|| i + 1),
                    (py > 0).then(|| i - w),
                    (py + 1 < h).then(|| i + w),
                ];
                for j in neighbours.into_iter().flatten() {
                    if label[j] == 0 && class[j] == kind {
                        label[j] = next;
                        stack.push(j);
                    }
                }
            }
            if (n as usize) < self.config.min_area_px {
                continue;
            }
            detections.push(self.oriented_box(n, sx, sy, sxx, syy, sxy, kind));
        }
        detections.sort_by(|a, b| b.score.total_cmp(&a.score));
        detections
    }

    /// The box of a component from its moments: a filled rectangle of sides a, b has
    /// variances a²/12 and b²/12 along its axes.
    #[allow(clippy::too_many_arguments)]
    fn oriented_box(
        &self,
        n: f64,
        sx: f64,
        sy: f64,
        sxx: f64,
        syy: f64,
        sxy: f64,
        kind: Class,
    ) -> Detection {
        let (cx, cy) = (sx / n, sy / n);
        let (vxx, vyy, vxy) = (sxx / n - cx * cx, syy / n - cy * cy, sxy / n - cx * cy);
        // Eigen-decomposition of the 2×2 covariance.
        let half_trace = 0.5 * (vxx + vyy);
        let root = (0.25 * (vxx - vyy).powi(2) + vxy * vxy).sqrt();
        let (l1, l2) = (half_trace + root, (half_trace - root).max(0.0));
        // Screen angle (y down): the major axis direction.
        let theta = 0.5 * (2.0 * vxy).atan2(vxx - vyy);
        let rim = 2.0 * f64::from(self.config.rim_px);
        let (a, b) = ((12.0 * l1).sqrt() + rim, (12.0 * l2).sqrt() + rim);
        // A component that fills its box is a parcel; blobs of other shapes score lower.
        let fill = (n / ((a - rim).max(1.0) * (b - rim).max(1.0))).min(1.0);
        Detection {
            cx: cx as f32,
            cy: cy as f32,
            width: a as f32,
            height: b as f32,
            // Counter-clockwise as seen on screen is clockwise in image coordinates.
            angle: (-theta) as f32,
            score: fill as f32,
            label: if kind == Class::Envelope {
                "envelope"
            } else {
                "box"
            },
        }
    }
}
