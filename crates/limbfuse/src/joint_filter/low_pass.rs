//! The paper's joint filter: a first-order low-pass that rejects improbable jumps [§4.1].
//!
//! "The Kinect camera works with the average frequency of 30 Hz so rapid, extensive joint position
//! changes between two consecutive frames is improbable. If such phenomena appears, LPF will remove
//! such measurement." A jump is a measurement that would need the joint to move faster than
//! `max_speed_m_s`; it is dropped and the last output held. A real fast move keeps the measurements
//! far away, so after `max_hold_s` the filter gives in and restarts at the measurement.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::low_pass_alpha;

/// Parameters of [`JumpRejectingLowPass`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LowPassConfig {
    /// Cut-off frequency in Hz. Arm motion has little above 5 Hz; 6 Hz adds about 27 ms of lag.
    pub cutoff_hz: f64,
    /// A measurement implying a faster joint than this, in m/s, is an improbable jump.
    pub max_speed_m_s: f64,
    /// After rejecting measurements for this long, in s, accept the next one and restart.
    pub max_hold_s: f64,
}

impl Default for LowPassConfig {
    fn default() -> Self {
        LowPassConfig {
            cutoff_hz: 6.0,
            max_speed_m_s: 5.0,
            max_hold_s: 0.25,
        }
    }
}

impl LowPassConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(self.cutoff_hz > 0.0 && self.cutoff_hz.is_finite()) {
            return Some(("cutoff_hz", "must be a positive number of Hz"));
        }
        if !(self.max_speed_m_s > 0.0) {
            return Some(("max_speed_m_s", "must be a positive speed in m/s"));
        }
        if !(self.max_hold_s >= 0.0 && self.max_hold_s.is_finite()) {
            return Some(("max_hold_s", "must be zero or more seconds"));
        }
        None
    }
}

/// First-order low-pass on a 3D position with rejection of improbable jumps.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::joint_filter::{JumpRejectingLowPass, LowPassConfig};
///
/// let mut filter = JumpRejectingLowPass::new(LowPassConfig::default());
/// filter.update(0.0, Vec3::new(0.0, 1.0, 2.0));
/// // 50 cm in one 30 Hz frame is 15 m/s: rejected, the last position is held.
/// let out = filter.update(1.0 / 30.0, Vec3::new(0.5, 1.0, 2.0));
/// assert_eq!(out, Vec3::new(0.0, 1.0, 2.0));
/// assert!(filter.rejected_last());
/// ```
#[derive(Debug, Clone)]
pub struct JumpRejectingLowPass {
    config: LowPassConfig,
    state: Option<(f64, Vec3)>,
    holding_since: Option<f64>,
    rejected_last: bool,
    rejected_total: u64,
}

impl JumpRejectingLowPass {
    /// A filter with no history.
    pub fn new(config: LowPassConfig) -> JumpRejectingLowPass {
        JumpRejectingLowPass {
            config,
            state: None,
            holding_since: None,
            rejected_last: false,
            rejected_total: 0,
        }
    }

    /// Filters a position measured at `timestamp` s and returns the filtered position.
    ///
    /// A timestamp that is not after the previous one returns the previous output unchanged.
    pub fn update(&mut self, timestamp: f64, position: Vec3) -> Vec3 {
        self.rejected_last = false;
        let Some((last_t, last)) = self.state else {
            self.state = Some((timestamp, position));
            return position;
        };
        let dt = timestamp - last_t;
        if !(dt > 0.0) {
            return last;
        }
        let speed = f64::from(position.distance(last)) / dt;
        if speed > self.config.max_speed_m_s {
            let since = *self.holding_since.get_or_insert(last_t);
            if timestamp - since <= self.config.max_hold_s {
                self.rejected_last = true;
                self.rejected_total += 1;
                return last;
            }
            // Held too long: the joint really is over there.
            self.holding_since = None;
            self.state = Some((timestamp, position));
            return position;
        }
        self.holding_since = None;
        let alpha = low_pass_alpha(self.config.cutoff_hz, dt) as f32;
        let out = last + (position - last) * alpha;
        self.state = Some((timestamp, out));
        out
    }

    /// Whether the last measurement was rejected as a jump.
    pub fn rejected_last(&self) -> bool {
        self.rejected_last
    }

    /// How many measurements were rejected as jumps since the filter was made.
    pub fn rejected_total(&self) -> u64 {
        self.rejected_total
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.state = None;
        self.holding_since = None;
        self.rejected_last = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_follows_the_first_order_law() {
        let mut f = JumpRejectingLowPass::new(LowPassConfig {
            max_speed_m_s: 1e9,
            ..LowPassConfig::default()
        });
        f.update(0.0, Vec3::ZERO);
        let dt = 1.0 / 30.0;
        let out = f.update(dt, Vec3::X);
        let tau = 1.0 / (2.0 * std::f64::consts::PI * 6.0);
        let alpha = dt / (dt + tau);
        assert!((f64::from(out.x) - alpha).abs() < 1e-6);
    }

    #[test]
    fn a_missed_frame_stretches_the_step() {
        let config = LowPassConfig {
            max_speed_m_s: 1e9,
            ..LowPassConfig::default()
        };
        // Two frames 2/30 s apart move the output as far as one update with the doubled step.
        let mut skipped = JumpRejectingLowPass::new(config);
        skipped.update(0.0, Vec3::ZERO);
        let out = skipped.update(2.0 / 30.0, Vec3::X);
        let expected = low_pass_alpha(6.0, 2.0 / 30.0);
        assert!((f64::from(out.x) - expected).abs() < 1e-6);
    }

    #[test]
    fn jumps_are_rejected_then_accepted_when_they_persist() {
        let mut f = JumpRejectingLowPass::new(LowPassConfig::default());
        let dt = 1.0 / 30.0;
        f.update(0.0, Vec3::ZERO);
        // A one-frame glitch is dropped, and the next good frame continues smoothly.
        assert_eq!(f.update(dt, Vec3::new(0.6, 0.0, 0.0)), Vec3::ZERO);
        assert!(f.rejected_last());
        let out = f.update(2.0 * dt, Vec3::new(0.01, 0.0, 0.0));
        assert!(!f.rejected_last() && out.x > 0.0 && out.x < 0.01);
        // A displacement that stays becomes plausible as time passes: 0.6 m since the last
        // accepted frame is under 5 m/s after 4 frames, and the filter then moves toward it.
        let first_accepted = (3..20).find(|&k| {
            f.update(k as f64 * dt, Vec3::new(0.6, 0.0, 0.0));
            !f.rejected_last()
        });
        assert_eq!(first_accepted, Some(6));
        assert_eq!(f.rejected_total(), 4);
    }

    #[test]
    fn an_implausible_jump_that_persists_is_accepted_after_max_hold() {
        let mut f = JumpRejectingLowPass::new(LowPassConfig::default());
        let dt = 1.0 / 30.0;
        f.update(0.0, Vec3::ZERO);
        // 5 m stays implausible for a second, so max_hold_s (0.25 s = 7.5 frames) decides.
        let far = Vec3::new(5.0, 0.0, 0.0);
        let accepted_at = (1..40).find(|&k| f.update(k as f64 * dt, far) == far);
        assert_eq!(accepted_at, Some(8));
        assert_eq!(f.rejected_total(), 7);
    }

    #[test]
    fn repeated_timestamps_change_nothing() {
        let mut f = JumpRejectingLowPass::new(LowPassConfig::default());
        f.update(1.0, Vec3::ZERO);
        assert_eq!(f.update(1.0, Vec3::X * 0.01), Vec3::ZERO);
        assert_eq!(f.update(0.5, Vec3::X * 0.01), Vec3::ZERO);
    }
}
