//! The user's rotation to the camera, α [§2, eq. 1], and the reliability gate on it [§4.1].
//!
//! With the camera's axis `P_Dev = (X, Z) = (−1, 0)` and the shoulder line
//! `P_Sh = (P_ShL.X − P_ShR.X, P_ShL.Z − P_ShR.Z)`, eq. 1 gives
//!
//! ```text
//! α = |atan(P_Sh.Z / P_Sh.X)|   if P_Sh.X ≠ 0
//! α = π/2                       if P_Sh.X = 0
//! ```
//!
//! so α is 0 facing the camera and 90° side-on. Kinect is reliable only while [§4.1]
//! both shoulders are `Tracked`, α < 50°, and the standard deviation of the last 5 α < 1.5°: past
//! about 50° the far arm is self-occluded, and an α that fluctuates is a symptom of that even when
//! it reads below 50° (the paper's fig. 5).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::skeleton::{JointId, SkeletonFrame, TrackingState};

/// α in degrees from the two shoulder positions, `(x, z)` in camera space [eq. 1].
///
/// ```
/// use limbfuse::facing::facing_angle_deg;
///
/// // Facing the camera: the left shoulder is at the smaller x, both at the same depth.
/// assert_eq!(facing_angle_deg((-0.19, 2.0), (0.19, 2.0)), 0.0);
/// // Side-on: both shoulders on the camera's axis.
/// assert_eq!(facing_angle_deg((0.0, 1.8), (0.0, 2.2)), 90.0);
/// ```
pub fn facing_angle_deg(shoulder_left_xz: (f32, f32), shoulder_right_xz: (f32, f32)) -> f32 {
    let sh_x = shoulder_left_xz.0 - shoulder_right_xz.0;
    let sh_z = shoulder_left_xz.1 - shoulder_right_xz.1;
    if sh_x == 0.0 {
        return 90.0;
    }
    (sh_z / sh_x).atan().abs().to_degrees()
}

/// Thresholds of the reliability gate [§4.1]; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FacingConfig {
    /// α at or beyond this, in degrees, is unreliable (paper: 50°).
    pub max_angle_deg: f32,
    /// A standard deviation of the recent α at or beyond this, in degrees, is unreliable (paper: 1.5°).
    pub max_std_dev_deg: f32,
    /// How many recent α values the standard deviation covers (paper: 5).
    pub window: usize,
}

impl Default for FacingConfig {
    fn default() -> Self {
        FacingConfig {
            max_angle_deg: 50.0,
            max_std_dev_deg: 1.5,
            window: 5,
        }
    }
}

impl FacingConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(self.max_angle_deg > 0.0 && self.max_angle_deg <= 90.0) {
            return Some(("max_angle_deg", "must be above 0 and at most 90 degrees"));
        }
        if !(self.max_std_dev_deg > 0.0 && self.max_std_dev_deg.is_finite()) {
            return Some(("max_std_dev_deg", "must be a positive number of degrees"));
        }
        if self.window < 2 {
            return Some(("window", "must hold at least 2 values"));
        }
        None
    }
}

/// What the gate decided for one frame, and why.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FacingDecision {
    /// α of this frame in degrees, when both shoulders have a position.
    pub alpha_deg: Option<f32>,
    /// Standard deviation of the recent α in degrees, once the window is full.
    pub std_dev_deg: Option<f32>,
    /// A shoulder is not `Tracked`.
    pub shoulders_not_tracked: bool,
    /// α is at or beyond the limit (or unknown).
    pub turned_away: bool,
    /// α fluctuates (or the window is not yet full).
    pub unsteady: bool,
}

impl FacingDecision {
    /// Whether Kinect's data for this body can be trusted: no condition failed.
    pub fn is_reliable(&self) -> bool {
        !(self.shoulders_not_tracked || self.turned_away || self.unsteady)
    }
}

/// The reliability gate of §4.1, fed one body's frames in time order.
///
/// ```
/// use limbfuse::facing::{FacingConfig, FacingGate};
/// use limbfuse::glam::Vec3;
/// use limbfuse::{Joint, JointId, SkeletonFrame};
///
/// let mut gate = FacingGate::new(FacingConfig::default());
/// let mut frame = SkeletonFrame::empty(0.0, 1);
/// *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(-0.19, 1.4, 2.0));
/// *frame.joint_mut(JointId::ShoulderRight) = Joint::tracked(Vec3::new(0.19, 1.4, 2.0));
/// let mut decision = gate.update(&frame);
/// for _ in 0..4 {
///     decision = gate.update(&frame);
/// }
/// assert!(decision.is_reliable());
/// ```
#[derive(Debug, Clone)]
pub struct FacingGate {
    config: FacingConfig,
    recent: VecDeque<f32>,
}

impl FacingGate {
    /// A gate with no history.
    pub fn new(config: FacingConfig) -> FacingGate {
        FacingGate {
            config,
            recent: VecDeque::with_capacity(config.window),
        }
    }

    /// Decides whether this frame's Kinect data is reliable.
    ///
    /// α joins the window whenever both shoulders have a position (`Tracked` or `Inferred`), since
    /// the fluctuation of α from inferred shoulders is exactly what the standard-deviation test
    /// looks for. When a shoulder is `NotTracked` there is no α and the window restarts.
    pub fn update(&mut self, frame: &SkeletonFrame) -> FacingDecision {
        let left = frame.joint(JointId::ShoulderLeft);
        let right = frame.joint(JointId::ShoulderRight);
        let shoulders_not_tracked =
            left.state != TrackingState::Tracked || right.state != TrackingState::Tracked;

        let alpha_deg = (left.has_position() && right.has_position()).then(|| {
            facing_angle_deg(
                (left.position.x, left.position.z),
                (right.position.x, right.position.z),
            )
        });
        match alpha_deg {
            Some(alpha) => {
                if self.recent.len() == self.config.window {
                    self.recent.pop_front();
                }
                self.recent.push_back(alpha);
            }
            None => self.recent.clear(),
        }
        let std_dev_deg = (self.recent.len() == self.config.window).then(|| std_dev(&self.recent));

        FacingDecision {
            alpha_deg,
            std_dev_deg,
            shoulders_not_tracked,
            turned_away: alpha_deg.is_none_or(|a| a >= self.config.max_angle_deg),
            unsteady: std_dev_deg.is_none_or(|s| s >= self.config.max_std_dev_deg),
        }
    }

    /// Forgets the recent α values.
    pub fn reset(&mut self) {
        self.recent.clear();
    }
}

/// Population standard deviation.
fn std_dev(values: &VecDeque<f32>) -> f32 {
    let n = values.len() as f32;
    let mean = values.iter().sum::<f32>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;
    use glam::Vec3;

    /// Shoulders 0.38 m apart around (0, 1.4, 2.0), the user turned by `deg` toward their left.
    fn frame_turned(deg: f32, state: TrackingState) -> SkeletonFrame {
        let (s, c) = deg.to_radians().sin_cos();
        let half = 0.19;
        let mut frame = SkeletonFrame::empty(0.0, 1);
        *frame.joint_mut(JointId::ShoulderLeft) = Joint {
            position: Vec3::new(-half * c, 1.4, 2.0 + half * s),
            state,
        };
        *frame.joint_mut(JointId::ShoulderRight) = Joint {
            position: Vec3::new(half * c, 1.4, 2.0 - half * s),
            state,
        };
        frame
    }

    #[test]
    fn alpha_at_known_shoulder_positions() {
        // 45°: the shoulder line runs diagonally, ΔZ = ΔX.
        assert!((facing_angle_deg((-0.1, 2.1), (0.1, 1.9)) - 45.0).abs() < 1e-4);
        // Turned the other way gives the same α: eq. 1 takes the absolute value.
        assert!((facing_angle_deg((-0.1, 1.9), (0.1, 2.1)) - 45.0).abs() < 1e-4);
        // atan(0.2 / 0.3464) = 30°.
        assert!((facing_angle_deg((-0.173_205, 2.1), (0.173_205, 1.9)) - 30.0).abs() < 1e-3);
        // The P_Sh.X = 0 case.
        assert_eq!(facing_angle_deg((0.3, 1.0), (0.3, 3.0)), 90.0);
        for deg in [0.0, 10.0, 49.0, 60.0, 89.0] {
            let f = frame_turned(deg, TrackingState::Tracked);
            let l = f.joint(JointId::ShoulderLeft).position;
            let r = f.joint(JointId::ShoulderRight).position;
            assert!((facing_angle_deg((l.x, l.z), (r.x, r.z)) - deg).abs() < 1e-3);
        }
    }

    #[test]
    fn steady_frontal_user_is_reliable_once_the_window_fills() {
        let mut gate = FacingGate::new(FacingConfig::default());
        let frame = frame_turned(20.0, TrackingState::Tracked);
        for _ in 0..4 {
            let d = gate.update(&frame);
            assert!(d.unsteady && !d.is_reliable(), "window not yet full");
        }
        let d = gate.update(&frame);
        assert!(d.is_reliable(), "{d:?}");
        assert!((d.alpha_deg.unwrap() - 20.0).abs() < 1e-3);
        assert!(d.std_dev_deg.unwrap() < 1e-3);
    }

    #[test]
    fn each_condition_fails_on_its_own() {
        // Condition 1: a shoulder inferred.
        let mut gate = FacingGate::new(FacingConfig::default());
        let mut frame = frame_turned(10.0, TrackingState::Tracked);
        frame.joint_mut(JointId::ShoulderRight).state = TrackingState::Inferred;
        let d = (0..5).map(|_| gate.update(&frame)).last().unwrap();
        assert!(d.shoulders_not_tracked && !d.turned_away && !d.unsteady);

        // Condition 2: α ≥ 50°, steady.
        let mut gate = FacingGate::new(FacingConfig::default());
        let frame = frame_turned(55.0, TrackingState::Tracked);
        let d = (0..5).map(|_| gate.update(&frame)).last().unwrap();
        assert!(!d.shoulders_not_tracked && d.turned_away && !d.unsteady);

        // Condition 3: α below 50° but fluctuating (fig. 5): std of [30, 34, 30, 34, 30] = 1.96°.
        let mut gate = FacingGate::new(FacingConfig::default());
        let mut d = FacingDecision::default();
        for deg in [30.0, 34.0, 30.0, 34.0, 30.0] {
            d = gate.update(&frame_turned(deg, TrackingState::Tracked));
        }
        assert!(!d.shoulders_not_tracked && !d.turned_away && d.unsteady);
        assert!((d.std_dev_deg.unwrap() - 1.9596).abs() < 1e-3);
    }

    #[test]
    fn thresholds_are_configurable() {
        let config = FacingConfig {
            max_angle_deg: 60.0,
            max_std_dev_deg: 3.0,
            window: 3,
        };
        let mut gate = FacingGate::new(config);
        let mut d = FacingDecision::default();
        for deg in [55.0, 58.0, 55.0] {
            d = gate.update(&frame_turned(deg, TrackingState::Tracked));
        }
        assert!(d.is_reliable(), "{d:?}");
    }

    #[test]
    fn lost_shoulder_restarts_the_window() {
        let mut gate = FacingGate::new(FacingConfig::default());
        let good = frame_turned(0.0, TrackingState::Tracked);
        for _ in 0..5 {
            gate.update(&good);
        }
        let lost = frame_turned(0.0, TrackingState::NotTracked);
        let d = gate.update(&lost);
        assert_eq!(d.alpha_deg, None);
        assert!(d.turned_away && d.unsteady && d.shoulders_not_tracked);
        assert!(!gate.update(&good).is_reliable());
    }
}
