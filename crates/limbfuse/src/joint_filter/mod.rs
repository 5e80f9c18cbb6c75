//! Joint position filters for 30 Hz skeleton frames [§4.1].
//!
//! The paper low-pass filters joint positions and rejects "rapid, extensive joint position changes
//! between two consecutive frames" as improbable. Users know two more filters, and each lives in
//! its own file:
//!
//! | filter | file | when |
//! | --- | --- | --- |
//! | first-order low-pass with jump rejection (the paper's) | [`low_pass`] | outliers matter more than lag |
//! | One Euro (Casiez et al., CHI 2012) | [`one_euro`] | least lag when moving fast |
//! | Kinect SDK Holt double exponential, three presets | [`holt`] | default: least error in our evaluation |
//!
//! Every filter takes the sample's timestamp, so a dropped frame stretches the step instead of
//! distorting the output. A [`SkeletonFilter`] runs one filter per joint of a skeleton.

pub mod holt;
pub mod low_pass;
pub mod one_euro;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::skeleton::{JointId, SkeletonFrame, TrackingState};

pub use holt::{HoltConfig, HoltFilter};
pub use low_pass::{JumpRejectingLowPass, LowPassConfig};
pub use one_euro::{OneEuroConfig, OneEuroFilter, OneEuroFilter3};

/// Which filter smooths joint positions, with its parameters.
///
/// In RON: `LowPass((cutoff_hz: 6.0, max_speed_m_s: 5.0, max_hold_s: 0.25))`,
/// `OneEuro((min_cutoff_hz: 1.0, beta: 1.5, d_cutoff_hz: 1.0))`, `Holt((smoothing: 0.5, …))` or
/// `Passthrough`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum JointFilterConfig {
    /// No filtering: positions pass unchanged.
    Passthrough,
    /// The paper's low-pass with rejection of improbable jumps.
    LowPass(LowPassConfig),
    /// The One Euro filter.
    OneEuro(OneEuroConfig),
    /// The Kinect SDK's Holt double-exponential filter.
    Holt(HoltConfig),
}

impl Default for JointFilterConfig {
    /// The Kinect SDK's default smoothing. On the simulated protocol it beats the paper's
    /// low-pass, whose lag costs more than its smoothing gains (`limbfuse eval paper`).
    fn default() -> Self {
        JointFilterConfig::Holt(HoltConfig::sdk_default())
    }
}

impl JointFilterConfig {
    /// The name of the first parameter outside its valid range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        match self {
            JointFilterConfig::Passthrough => None,
            JointFilterConfig::LowPass(c) => c.invalid_parameter(),
            JointFilterConfig::OneEuro(c) => c.invalid_parameter(),
            JointFilterConfig::Holt(c) => c.invalid_parameter(),
        }
    }
}

/// One joint's filter, whichever kind the configuration chose.
#[derive(Debug, Clone)]
pub enum JointFilter {
    /// Positions pass unchanged.
    Passthrough,
    /// See [`JumpRejectingLowPass`].
    LowPass(JumpRejectingLowPass),
    /// See [`OneEuroFilter3`].
    OneEuro(OneEuroFilter3),
    /// See [`HoltFilter`].
    Holt(HoltFilter),
}

impl JointFilter {
    /// A fresh filter of the kind `config` names.
    pub fn new(config: &JointFilterConfig) -> JointFilter {
        match config {
            JointFilterConfig::Passthrough => JointFilter::Passthrough,
            JointFilterConfig::LowPass(c) => JointFilter::LowPass(JumpRejectingLowPass::new(*c)),
            JointFilterConfig::OneEuro(c) => JointFilter::OneEuro(OneEuroFilter3::new(*c)),
            JointFilterConfig::Holt(c) => JointFilter::Holt(HoltFilter::new(*c)),
        }
    }

    /// Filters one position measured at `timestamp` seconds.
    pub fn update(&mut self, timestamp: f64, position: Vec3, state: TrackingState) -> Vec3 {
        match self {
            JointFilter::Passthrough => position,
            JointFilter::LowPass(f) => f.update(timestamp, position),
            JointFilter::OneEuro(f) => f.update(timestamp, position),
            JointFilter::Holt(f) => f.update(timestamp, position, state),
        }
    }

    /// Forgets the history, so the next position starts the filter afresh.
    pub fn reset(&mut self) {
        match self {
            JointFilter::Passthrough => {}
            JointFilter::LowPass(f) => f.reset(),
            JointFilter::OneEuro(f) => f.reset(),
            JointFilter::Holt(f) => f.reset(),
        }
    }
}

/// Filters every joint of one body's skeleton frames.
///
/// A joint that is `NotTracked` passes through and restarts its filter, so a joint that comes back
/// after occlusion is not dragged from where it was lost.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::joint_filter::{JointFilterConfig, SkeletonFilter};
/// use limbfuse::{Joint, JointId, SkeletonFrame};
///
/// let mut filter = SkeletonFilter::new(&JointFilterConfig::default());
/// let mut frame = SkeletonFrame::empty(0.0, 1);
/// *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(0.1, 1.0, 2.0));
/// let smoothed = filter.update(&frame);
/// assert_eq!(smoothed.joint(JointId::WristLeft).position, Vec3::new(0.1, 1.0, 2.0));
/// ```
#[derive(Debug, Clone)]
pub struct SkeletonFilter {
    joints: Vec<JointFilter>,
}

impl SkeletonFilter {
    /// One fresh filter per joint.
    pub fn new(config: &JointFilterConfig) -> SkeletonFilter {
        SkeletonFilter {
            joints: (0..JointId::COUNT)
                .map(|_| JointFilter::new(config))
                .collect(),
        }
    }

    /// Returns `frame` with every joint that has a position filtered.
    pub fn update(&mut self, frame: &SkeletonFrame) -> SkeletonFrame {
        let mut filtered = frame.clone();
        for (joint, filter) in filtered.joints.iter_mut().zip(self.joints.iter_mut()) {
            if joint.has_position() {
                joint.position = filter.update(frame.timestamp, joint.position, joint.state);
            } else {
                filter.reset();
            }
        }
        filtered
    }

    /// Forgets every joint's history.
    pub fn reset(&mut self) {
        self.joints.iter_mut().for_each(JointFilter::reset);
    }
}

/// The smoothing factor of a first-order low-pass with cut-off `cutoff_hz` over a step `dt` s.
pub(crate) fn low_pass_alpha(cutoff_hz: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn not_tracked_joints_restart_their_filter() {
        let mut filter = SkeletonFilter::new(&JointFilterConfig::default());
        let mut frame = SkeletonFrame::empty(0.0, 1);
        *frame.joint_mut(JointId::HandRight) = Joint::tracked(Vec3::new(0.0, 1.0, 2.0));
        filter.update(&frame);
        frame.timestamp = 1.0 / 30.0;
        frame.joint_mut(JointId::HandRight).state = TrackingState::NotTracked;
        filter.update(&frame);
        // Back 1 m away: a fresh filter starts at the new position instead of rejecting a jump.
        frame.timestamp = 2.0 / 30.0;
        *frame.joint_mut(JointId::HandRight) = Joint::tracked(Vec3::new(1.0, 1.0, 2.0));
        let out = filter.update(&frame);
        assert_eq!(
            out.joint(JointId::HandRight).position,
            Vec3::new(1.0, 1.0, 2.0)
        );
    }

    #[test]
    fn every_kind_smooths_a_noisy_still_joint() {
        let configs = [
            JointFilterConfig::LowPass(LowPassConfig::default()),
            JointFilterConfig::OneEuro(OneEuroConfig::default()),
            JointFilterConfig::Holt(HoltConfig::sdk_default()),
        ];
        for config in configs {
            let mut filter = JointFilter::new(&config);
            let mut noise = crate::polynomial::tests::TestNoise::new(3);
            let (mut raw_sq, mut out_sq) = (0.0, 0.0);
            for i in 0..300 {
                let jitter = Vec3::new(
                    noise.gaussian() as f32,
                    noise.gaussian() as f32,
                    noise.gaussian() as f32,
                ) * 0.01;
                let truth = Vec3::new(0.2, 1.0, 2.0);
                let out = filter.update(i as f64 / 30.0, truth + jitter, TrackingState::Tracked);
                if i >= 30 {
                    raw_sq += jitter.length_squared();
                    out_sq += (out - truth).length_squared();
                }
            }
            assert!(out_sq < 0.7 * raw_sq, "{config:?}: {out_sq} vs {raw_sq}");
        }
    }

    #[test]
    fn passthrough_is_the_identity() {
        let mut f = JointFilter::new(&JointFilterConfig::Passthrough);
        let p = Vec3::new(1.0, 2.0, 3.0);
        assert_eq!(f.update(0.0, p, TrackingState::Tracked), p);
    }
}
