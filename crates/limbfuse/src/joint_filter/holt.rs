//! The Kinect SDK's skeleton smoothing: Holt double-exponential smoothing with jitter removal and a
//! bound on the deviation from the raw data (`NUI_TRANSFORM_SMOOTH_PARAMETERS`).
//!
//! Ported from Microsoft's `KinectJointFilter.cpp`. Per joint, with `x` the raw position, `f` the
//! smoothed level, `b` the trend (per frame) and `S, C, P, J, M` the parameters:
//!
//! ```text
//! inferred joint:   J ← 2J, M ← 2M
//! first frame:      f = x, b = 0
//! second frame:     f = (x + x_prev)/2,  b = C (f − f_prev) + (1 − C) b_prev
//! later frames:     d = |x − f_prev|,  x̃ = d ≤ J ? (d/J) x + (1 − d/J) f_prev : x
//!                   f = (1 − S) x̃ + S (f_prev + b_prev),  b = C (f − f_prev) + (1 − C) b_prev
//! output:           p = f + P b;  if |p − x| > M: p = (M/|p − x|) p + (1 − M/|p − x|) x
//! ```
//!
//! The SDK counts frames; this port counts time. With `k = Δt / frame_period_s` frames elapsed, the
//! trend is extrapolated over `k` frames and divided by `k` when updated, and the smoothing and
//! correction compound over the `k` frames (`S^k`, `1 − (1 − C)^k`), so at a steady 30 Hz it is
//! the SDK's filter exactly, a dropped frame does not double the trend, and a camera at 15 Hz is
//! smoothed over the same time as one at 30 Hz. A gap of more than
//! [`HoltFilter::MAX_GAP_FRAMES`] frames restarts the filter: the trend is stale by then.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::skeleton::TrackingState;

/// Parameters of the Holt filter, as the Kinect SDK names them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoltConfig {
    /// `fSmoothing` in [0, 1]: higher is smoother with more lag; 0 returns the raw data.
    pub smoothing: f32,
    /// `fCorrection` in [0, 1]: how fast the output corrects toward the raw data.
    pub correction: f32,
    /// `fPrediction`, frames (≥ 0): how far ahead to predict.
    pub prediction: f32,
    /// `fJitterRadius`, metres: changes smaller than this are damped.
    pub jitter_radius_m: f32,
    /// `fMaxDeviationRadius`, metres: the output stays within this of the raw data.
    pub max_deviation_radius_m: f32,
    /// The camera's frame period in seconds (1/30 for Kinect v1).
    pub frame_period_s: f64,
}

impl Default for HoltConfig {
    fn default() -> Self {
        HoltConfig::sdk_default()
    }
}

impl HoltConfig {
    /// "Some smoothing with little latency (defaults)": {0.5, 0.5, 0.5, 0.05, 0.04}.
    pub fn sdk_default() -> HoltConfig {
        HoltConfig {
            smoothing: 0.5,
            correction: 0.5,
            prediction: 0.5,
            jitter_radius_m: 0.05,
            max_deviation_radius_m: 0.04,
            frame_period_s: 1.0 / 30.0,
        }
    }

    /// "Smoothed with some latency": {0.5, 0.1, 0.5, 0.1, 0.1}.
    pub fn smoothed() -> HoltConfig {
        HoltConfig {
            smoothing: 0.5,
            correction: 0.1,
            prediction: 0.5,
            jitter_radius_m: 0.1,
            max_deviation_radius_m: 0.1,
            ..HoltConfig::sdk_default()
        }
    }

    /// "Very smooth, a lot of latency": {0.7, 0.3, 1.0, 1.0, 1.0}.
    pub fn very_smooth() -> HoltConfig {
        HoltConfig {
            smoothing: 0.7,
            correction: 0.3,
            prediction: 1.0,
            jitter_radius_m: 1.0,
            max_deviation_radius_m: 1.0,
            ..HoltConfig::sdk_default()
        }
    }

    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(0.0..=1.0).contains(&self.smoothing) {
            return Some(("smoothing", "must be between 0 and 1"));
        }
        if !(0.0..=1.0).contains(&self.correction) {
            return Some(("correction", "must be between 0 and 1"));
        }
        if !(self.prediction >= 0.0 && self.prediction.is_finite()) {
            return Some(("prediction", "must be zero or more frames"));
        }
        if !(self.jitter_radius_m >= 0.0 && self.jitter_radius_m.is_finite()) {
            return Some(("jitter_radius_m", "must be zero or more metres"));
        }
        if !(self.max_deviation_radius_m >= 0.0 && self.max_deviation_radius_m.is_finite()) {
            return Some(("max_deviation_radius_m", "must be zero or more metres"));
        }
        if !(self.frame_period_s > 0.0 && self.frame_period_s.is_finite()) {
            return Some(("frame_period_s", "must be a positive number of seconds"));
        }
        None
    }
}

#[derive(Debug, Clone, Copy)]
struct HoltState {
    timestamp: f64,
    raw: Vec3,
    level: Vec3,
    trend: Vec3,
    frames: u32,
    output: Vec3,
}

/// The Kinect SDK's Holt double-exponential joint filter, on timestamps.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::joint_filter::{HoltConfig, HoltFilter};
/// use limbfuse::TrackingState;
///
/// let mut filter = HoltFilter::new(HoltConfig::sdk_default());
/// let p = Vec3::new(0.1, 1.0, 2.0);
/// assert_eq!(filter.update(0.0, p, TrackingState::Tracked), p);
/// ```
#[derive(Debug, Clone)]
pub struct HoltFilter {
    config: HoltConfig,
    state: Option<HoltState>,
}

impl HoltFilter {
    /// A gap longer than this many frames restarts the filter.
    pub const MAX_GAP_FRAMES: f64 = 10.0;

    /// A filter with no history.
    pub fn new(config: HoltConfig) -> HoltFilter {
        HoltFilter {
            config,
            state: None,
        }
    }

    /// Filters a joint position measured at `timestamp` s.
    ///
    /// A position of exactly zero (the SDK's "no joint") restarts the filter, as the SDK does.
    pub fn update(&mut self, timestamp: f64, raw: Vec3, state: TrackingState) -> Vec3 {
        let c = &self.config;
        let (mut jitter, mut max_dev) = (c.jitter_radius_m, c.max_deviation_radius_m);
        if state == TrackingState::Inferred {
            jitter *= 2.0;
            max_dev *= 2.0;
        }
        let jitter = jitter.max(1e-4);

        let previous = match self.state {
            Some(prev) if raw != Vec3::ZERO => {
                let frames = (timestamp - prev.timestamp) / c.frame_period_s;
                if !(frames > 0.0) {
                    return prev.output;
                }
                (frames <= Self::MAX_GAP_FRAMES).then_some((prev, frames as f32))
            }
            _ => None,
        };

        let (level, trend, frames) = match previous {
            None => (raw, Vec3::ZERO, 1),
            Some((prev, k)) if prev.frames == 1 => {
                let correction = 1.0 - (1.0 - c.correction).powf(k);
                let level = (raw + prev.raw) * 0.5;
                let trend = (level - prev.level) / k * correction + prev.trend * (1.0 - correction);
                (level, trend, 2)
            }
            Some((prev, k)) => {
                let d = raw.distance(prev.level);
                let dejittered = if d <= jitter {
                    raw * (d / jitter) + prev.level * (1.0 - d / jitter)
                } else {
                    raw
                };
                let level =
                    dejittered * (1.0 - c.smoothing) + (prev.level + prev.trend * k) * c.smoothing;
                let trend =
                    (level - prev.level) / k * c.correction + prev.trend * (1.0 - c.correction);
                (level, trend, prev.frames.saturating_add(1))
            }
        };
        let mut predicted = level + trend * c.prediction;
        let deviation = predicted.distance(raw);
        if deviation > max_dev {
            let pull = max_dev / deviation;
            predicted = predicted * pull + raw * (1.0 - pull);
        }
        self.state = Some(HoltState {
            timestamp,
            raw,
            level,
            trend,
            frames,
            output: predicted,
        });
        predicted
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.state = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SDK's frame-counting algorithm, written out literally, for comparison.
    fn sdk_reference(config: HoltConfig, xs: &[Vec3]) -> Vec<Vec3> {
        let (s, c, p, j, m) = (
            config.smoothing,
            config.correction,
            config.prediction,
            config.jitter_radius_m.max(1e-4),
            config.max_deviation_radius_m,
        );
        let (mut x_prev, mut f_prev, mut b_prev) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
        let mut out = Vec::new();
        for (n, &x) in xs.iter().enumerate() {
            let (f, b) = match n {
                0 => (x, Vec3::ZERO),
                1 => {
                    let f = (x + x_prev) * 0.5;
                    (f, (f - f_prev) * c + b_prev * (1.0 - c))
                }
                _ => {
                    let d = (x - f_prev).length();
                    let xt = if d <= j {
                        x * (d / j) + f_prev * (1.0 - d / j)
                    } else {
                        x
                    };
                    let f = xt * (1.0 - s) + (f_prev + b_prev) * s;
                    (f, (f - f_prev) * c + b_prev * (1.0 - c))
                }
            };
            let mut pr = f + b * p;
            let e = (pr - x).length();
            if e > m {
                pr = pr * (m / e) + x * (1.0 - m / e);
            }
            out.push(pr);
            (x_prev, f_prev, b_prev) = (x, f, b);
        }
        out
    }

    #[test]
    fn matches_the_sdk_at_a_steady_frame_rate() {
        let xs: Vec<Vec3> = (0..90)
            .map(|i| {
                let t = i as f32 / 30.0;
                Vec3::new(
                    (3.0 * t).sin() * 0.3,
                    1.0 + 0.02 * (17.0 * t).cos(),
                    2.0 + 0.1 * t,
                )
            })
            .collect();
        for config in [
            HoltConfig::sdk_default(),
            HoltConfig::smoothed(),
            HoltConfig::very_smooth(),
        ] {
            let expected = sdk_reference(config, &xs);
            let mut filter = HoltFilter::new(config);
            for (i, (&x, e)) in xs.iter().zip(&expected).enumerate() {
                let got = filter.update(i as f64 / 30.0, x, TrackingState::Tracked);
                assert!(got.distance(*e) < 1e-5, "frame {i}: {got} vs {e}");
            }
        }
    }

    #[test]
    fn a_dropped_frame_does_not_double_the_trend() {
        // A joint moving at constant speed: with a frame missing, the output still lands on the line.
        let config = HoltConfig {
            prediction: 0.0,
            jitter_radius_m: 0.0,
            max_deviation_radius_m: 10.0,
            ..HoltConfig::sdk_default()
        };
        let mut filter = HoltFilter::new(config);
        let speed = Vec3::new(0.03, 0.0, 0.0); // per frame
        let mut last = Vec3::ZERO;
        for i in (0..60).filter(|&i| i != 40) {
            last = filter.update(
                i as f64 / 30.0,
                Vec3::ONE + speed * i as f32,
                TrackingState::Tracked,
            );
        }
        let expected = Vec3::ONE + speed * 59.0;
        assert!(last.distance(expected) < 0.005, "{last} vs {expected}");
    }

    #[test]
    fn presets_are_the_documented_ones() {
        let d = HoltConfig::sdk_default();
        assert_eq!((d.smoothing, d.correction, d.prediction), (0.5, 0.5, 0.5));
        assert_eq!((d.jitter_radius_m, d.max_deviation_radius_m), (0.05, 0.04));
        let m = HoltConfig::smoothed();
        assert_eq!((m.smoothing, m.correction, m.prediction), (0.5, 0.1, 0.5));
        assert_eq!((m.jitter_radius_m, m.max_deviation_radius_m), (0.1, 0.1));
        let a = HoltConfig::very_smooth();
        assert_eq!((a.smoothing, a.correction, a.prediction), (0.7, 0.3, 1.0));
        assert_eq!((a.jitter_radius_m, a.max_deviation_radius_m), (1.0, 1.0));
    }

    #[test]
    fn output_stays_within_the_max_deviation_of_raw() {
        let mut filter = HoltFilter::new(HoltConfig::sdk_default());
        for i in 0..30 {
            let raw = Vec3::new(if i % 2 == 0 { 0.0 } else { 0.3 }, 1.0, 2.0);
            let out = filter.update(i as f64 / 30.0, raw, TrackingState::Tracked);
            assert!(out.distance(raw) <= 0.04 + 1e-6);
        }
    }
}
