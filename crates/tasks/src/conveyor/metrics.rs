//! Measurements both belt tasks need: the gap at a goal line, pass/accuracy rate, throughput in
//! parcels per hour, a gap histogram and jams.

use serde::Serialize;
use serde_json::{Map, Value};

use crate::env::Step;
use crate::metrics::EpisodeRecorder;

/// A parcel's extent along the travel axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Trailing edge (smallest coordinate along travel).
    pub min: f32,
    /// Leading edge.
    pub max: f32,
}

impl Interval {
    fn centre(&self) -> f32 {
        0.5 * (self.min + self.max)
    }
}

/// Seed 000 §2.1: "d is the distance between the left boundary of the parcel which crosses the
/// goal line and the right boundary of the nearest parcel" behind it: `front.min − max(other.max)`
/// over the parcels whose centre is behind `front`'s. Negative when a parcel behind overlaps
/// `front` along travel (side by side). `None` when nothing is behind.
pub fn gap_to_nearest_behind(
    front: Interval,
    others: impl IntoIterator<Item = Interval>,
) -> Option<f32> {
    let c = front.centre();
    others
        .into_iter()
        .filter(|o| o.centre() < c)
        .map(|o| front.min - o.max)
        .reduce(f32::min)
}

/// The gap from `back`'s leading edge to the trailing edge of the nearest parcel ahead of it:
/// `min(other.min) − back.max` over the parcels whose centre is ahead. `None` when none is ahead.
pub fn gap_to_nearest_ahead(
    back: Interval,
    others: impl IntoIterator<Item = Interval>,
) -> Option<f32> {
    let c = back.centre();
    others
        .into_iter()
        .filter(|o| o.centre() > c)
        .map(|o| o.min - back.max)
        .reduce(f32::min)
}

/// Counts of gaps in fixed bins; gaps outside fall in the under/overflow counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapHistogram {
    /// Lower edge of the first bin, metres.
    pub low_m: f32,
    /// Bin width, metres.
    pub bin_m: f32,
    /// Count per bin.
    pub counts: Vec<u64>,
    /// Gaps below `low_m`.
    pub underflow: u64,
    /// Gaps at or above the last bin's upper edge.
    pub overflow: u64,
}

impl GapHistogram {
    /// `bins` bins of `bin_m` from `low_m`.
    pub fn new(low_m: f32, bin_m: f32, bins: usize) -> Self {
        Self {
            low_m,
            bin_m,
            counts: vec![0; bins],
            underflow: 0,
            overflow: 0,
        }
    }

    /// Adds one gap.
    pub fn add(&mut self, gap_m: f32) {
        let pos = (gap_m - self.low_m) / self.bin_m;
        if pos < 0.0 {
            self.underflow += 1;
        } else if (pos as usize) >= self.counts.len() {
            self.overflow += 1;
        } else {
            self.counts[pos as usize] += 1;
        }
    }

    /// Adds every count of `other` (same binning).
    pub fn merge(&mut self, other: &Self) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.underflow += other.underflow;
        self.overflow += other.overflow;
    }
}

/// Accumulates one or more episodes' step infos into task metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    /// Simulated seconds per step.
    pub dt_s: f32,
    /// Steps taken.
    pub steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Goal-line crossings.
    pub parcels_out: u64,
    /// Crossings whose gap met the requirement.
    pub passed: u64,
    /// Sum of the finite gaps, metres.
    pub gap_sum_m: f64,
    /// Number of finite gaps.
    pub gaps: u64,
    /// Episodes that ended in a jam.
    pub jams: u64,
    /// Sum of episode returns.
    pub return_sum: f64,
    /// Return of the episode in progress.
    pub current_return: f64,
    /// Histogram of the gaps.
    pub histogram: GapHistogram,
}

impl EpisodeMetrics {
    /// Metrics for a task stepping `dt_s` seconds; the histogram spans `[-0.5, 2.5)` m in
    /// 5 cm bins.
    pub fn new(dt_s: f32) -> Self {
        Self {
            dt_s,
            steps: 0,
            episodes: 0,
            parcels_out: 0,
            passed: 0,
            gap_sum_m: 0.0,
            gaps: 0,
            jams: 0,
            return_sum: 0.0,
            current_return: 0.0,
            histogram: GapHistogram::new(-0.5, 0.05, 60),
        }
    }

    /// Records one step (its counts, where it is a conveyor step).
    pub fn record(&mut self, step: &Step) {
        let (done, info) = (step.done(), step.info.task.conveyor());
        self.steps += 1;
        self.current_return += step.reward as f64;
        for c in info.iter().flat_map(|i| &i.crossings) {
            self.parcels_out += 1;
            self.passed += c.passed as u64;
            if let Some(g) = c.gap_m {
                self.gap_sum_m += g as f64;
                self.gaps += 1;
                self.histogram.add(g);
            }
        }
        if done {
            self.episodes += 1;
            self.jams += info.is_some_and(|i| i.jammed) as u64;
            self.return_sum += self.current_return;
            self.current_return = 0.0;
        }
    }

    /// Share of crossings that passed (seed 000's η; seed 001's sorting accuracy).
    pub fn pass_rate(&self) -> f64 {
        if self.parcels_out == 0 {
            0.0
        } else {
            self.passed as f64 / self.parcels_out as f64
        }
    }

    /// Crossings per simulated hour.
    pub fn pph(&self) -> f64 {
        let hours = self.steps as f64 * self.dt_s as f64 / 3600.0;
        if hours == 0.0 {
            0.0
        } else {
            self.parcels_out as f64 / hours
        }
    }

    /// The summary the CLI prints.
    pub fn summary(&self) -> RolloutSummary {
        RolloutSummary {
            episodes: self.episodes,
            steps: self.steps,
            parcels_out: self.parcels_out,
            passed: self.passed,
            pass_rate: self.pass_rate(),
            pph: self.pph(),
            efficiency_pph: self.pph() * self.pass_rate(),
            mean_gap_m: if self.gaps == 0 {
                None
            } else {
                Some(self.gap_sum_m / self.gaps as f64)
            },
            jams: self.jams,
            mean_return: if self.episodes == 0 {
                0.0
            } else {
                self.return_sum / self.episodes as f64
            },
            gap_histogram: self.histogram.clone(),
        }
    }
}

/// Task metrics over a rollout.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RolloutSummary {
    /// Episodes finished.
    pub episodes: u64,
    /// Steps taken.
    pub steps: u64,
    /// Goal-line crossings.
    pub parcels_out: u64,
    /// Crossings that passed.
    pub passed: u64,
    /// `passed / parcels_out`.
    pub pass_rate: f64,
    /// Crossings per simulated hour (seed 000's N_p).
    pub pph: f64,
    /// Seed 000's E = N_p · η, parcels per hour.
    pub efficiency_pph: f64,
    /// Mean finite gap at the goal line, metres.
    pub mean_gap_m: Option<f64>,
    /// Episodes ended by a jam.
    pub jams: u64,
    /// Mean episode return.
    pub mean_return: f64,
    /// Gaps at the goal line.
    pub gap_histogram: GapHistogram,
}

/// The metrics a conveyor task reports per episode ([`EpisodeRecorder`]): its rate of good
/// crossings under the task's name for it, parcels per hour, for singulation the efficiency,
/// and the counts the pooled rate sums.
pub struct ConveyorRecorder {
    /// What is recorded.
    pub metrics: EpisodeMetrics,
    /// The rate's name (`pass_rate`, sorting's `accuracy`).
    rate: &'static str,
    /// Whether the task reports seed 000's efficiency E = N_p · η.
    efficiency: bool,
}

impl ConveyorRecorder {
    /// A recorder for a task stepping `dt_s`, naming its rate `rate`.
    pub fn new(dt_s: f32, rate: &'static str, efficiency: bool) -> Self {
        Self {
            metrics: EpisodeMetrics::new(dt_s),
            rate,
            efficiency,
        }
    }
}

impl EpisodeRecorder for ConveyorRecorder {
    fn record(&mut self, step: &Step) {
        self.metrics.record(step);
    }

    fn values(&self) -> Vec<(&'static str, f64)> {
        let s = self.metrics.summary();
        let mut v = vec![(self.rate, s.pass_rate)];
        if self.efficiency {
            v.push(("efficiency_pph", s.efficiency_pph));
        }
        v.push(("pph", s.pph));
        v.extend([
            ("passed", s.passed as f64),
            ("parcels_out", s.parcels_out as f64),
        ]);
        v
    }

    fn summary(&self) -> Map<String, Value> {
        let s = self.metrics.summary();
        let mut m = Map::new();
        let mut put = |k: &str, v: Value| {
            m.insert(k.to_string(), v);
        };
        put("episodes", s.episodes.into());
        put("steps", s.steps.into());
        put("parcels_out", s.parcels_out.into());
        put("passed", s.passed.into());
        put(self.rate, s.pass_rate.into());
        put("pph", s.pph.into());
        put("efficiency_pph", s.efficiency_pph.into());
        put("mean_gap_m", s.mean_gap_m.into());
        put("jams", s.jams.into());
        put("mean_return", s.mean_return.into());
        put(
            "gap_histogram",
            serde_json::to_value(&s.gap_histogram).unwrap_or_default(),
        );
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iv(min: f32, max: f32) -> Interval {
        Interval { min, max }
    }

    #[test]
    fn gap_behind_picks_the_nearest_parcel_behind() {
        let front = iv(7.25, 7.65);
        let others = [iv(6.0, 6.5), iv(6.2, 6.9), iv(8.0, 8.4)];
        let g = gap_to_nearest_behind(front, others).unwrap();
        assert!((g - 0.35).abs() < 1e-6, "{g}");
        assert_eq!(gap_to_nearest_behind(front, [iv(8.0, 8.4)]), None);
        // A parcel beside it (overlapping along travel) gives a negative gap.
        let g = gap_to_nearest_behind(front, [iv(7.0, 7.5)]).unwrap();
        assert!((g + 0.25).abs() < 1e-6);
    }

    #[test]
    fn gap_ahead_mirrors_gap_behind() {
        let back = iv(0.0, 0.3);
        let others = [iv(0.5, 0.9), iv(0.4, 0.6), iv(-1.0, -0.5)];
        assert!((gap_to_nearest_ahead(back, others).unwrap() - 0.1).abs() < 1e-6);
        // Symmetry: the gap from a behind b equals the gap from b ahead of a.
        let (a, b) = (iv(1.0, 1.4), iv(0.2, 0.7));
        assert_eq!(gap_to_nearest_behind(a, [b]), gap_to_nearest_ahead(b, [a]));
    }

    #[test]
    fn histogram_bins_and_rates() {
        let mut h = GapHistogram::new(0.0, 0.1, 3);
        for g in [-0.1, 0.05, 0.15, 0.15, 0.29, 0.3, 5.0] {
            h.add(g);
        }
        assert_eq!(h.counts, vec![1, 2, 1]);
        assert_eq!((h.underflow, h.overflow), (1, 2));

        let mut m = EpisodeMetrics::new(1.0);
        let mut step = Step::empty();
        let info = step.info.task.conveyor_mut();
        info.crossings = vec![
            crate::conveyor::Crossing {
                parcel_id: 0,
                gap_m: Some(1.0),
                passed: true,
            },
            crate::conveyor::Crossing {
                parcel_id: 1,
                gap_m: Some(0.1),
                passed: false,
            },
        ];
        step.reward = 1.0;
        m.record(&step);
        let info = step.info.task.conveyor_mut();
        info.crossings.clear();
        info.jammed = true;
        step.terminated = true;
        m.record(&step);
        let s = m.summary();
        assert_eq!((s.parcels_out, s.passed, s.jams, s.episodes), (2, 1, 1, 1));
        assert!((s.pass_rate - 0.5).abs() < 1e-12);
        // 2 crossings in 2 s = 3600 per hour.
        assert!((s.pph - 3600.0).abs() < 1e-9);
        assert!((s.mean_return - 2.0).abs() < 1e-12);
    }
}
