//! Kinect depth correction `z' = z + f(z)` [§4.1, eq. 3].
//!
//! Kinect v1 misjudges distance by an amount that depends on the distance: the paper fits the error
//! `g(z) = -0.25 + 0.27 z - 0.11 z² + 0.02 z³` metres [eq. 2] and corrects each joint's depth with
//! its negation `f(z) = -0.02 z³ + 0.11 z² - 0.27 z + 0.25` [eq. 3]. Only `z` changes, as in the
//! paper. The coefficients belong to one camera: fit your own with `limbfuse calibrate depth`
//! (see [`crate::polynomial::Polynomial::fit`]).

use serde::{Deserialize, Serialize};

use crate::polynomial::{Polynomial, horner, horner_with_derivative};
use crate::skeleton::SkeletonFrame;

/// The paper's depth error model `g(z)` [eq. 2], ascending powers `a0..a3`.
pub const PAPER_ERROR_MODEL: [f64; 4] = [-0.25, 0.27, -0.11, 0.02];

/// Adds `f(z)` to every joint's depth [eq. 3].
///
/// ```
/// use limbfuse::depth::DepthCorrection;
///
/// let depth = DepthCorrection::default();
/// // f(2.0) = -0.16 + 0.44 - 0.54 + 0.25 = -0.01
/// assert!((depth.offset(2.0) + 0.01).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthCorrection {
    /// Whether the stage runs at all.
    pub enabled: bool,
    /// Coefficients of the correction `f`, ascending powers: `f(z) = c0 + c1 z + c2 z² + …`.
    /// The default is the paper's, `[0.25, -0.27, 0.11, -0.02]`.
    pub correction: Vec<f64>,
}

impl Default for DepthCorrection {
    fn default() -> Self {
        DepthCorrection {
            enabled: true,
            correction: PAPER_ERROR_MODEL.iter().map(|a| -a).collect(),
        }
    }
}

impl DepthCorrection {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if self.correction.is_empty() || self.correction.len() > 8 {
            return Some(("correction", "must hold 1 to 8 coefficients"));
        }
        if self.correction.iter().any(|c| !c.is_finite()) {
            return Some(("correction", "must hold finite numbers"));
        }
        None
    }

    /// The correction that undoes a fitted error model `g` (eq. 2's `a0..aN`): `f = -g`.
    pub fn from_error_model(error_model: &Polynomial) -> DepthCorrection {
        DepthCorrection {
            enabled: true,
            correction: error_model.negated().coefficients().to_vec(),
        }
    }

    /// `f(z)`: the offset added to a depth of `z` metres.
    pub fn offset(&self, z: f64) -> f64 {
        horner(&self.correction, z)
    }

    /// `z' = z + f(z)` [eq. 3], or `z` unchanged when the stage is disabled.
    pub fn corrected_depth(&self, z: f64) -> f64 {
        if !self.enabled {
            return z;
        }
        z + self.offset(z)
    }

    /// The true depth `z_t` whose measurement would read `z`, solving `z_t − f(z_t) = z`.
    ///
    /// Eq. 3 adds `f(z)` at the *measured* depth, but eq. 2 fitted the error against the *true*
    /// distance; where the error model is steep (beyond 3 m) the two differ by centimetres. This
    /// inverts the model instead (three Newton steps from eq. 3's answer), which the limbfuse
    /// method uses. Falls back to eq. 3 where the model is not invertible.
    ///
    /// ```
    /// use limbfuse::depth::DepthCorrection;
    ///
    /// let depth = DepthCorrection::default();
    /// let g = |z: f64| -0.25 + 0.27 * z - 0.11 * z * z + 0.02 * z * z * z;
    /// let seen = 4.0 + g(4.0); // a joint at 4 m reads 4.35 m
    /// assert!((depth.inverted_depth(seen) - 4.0).abs() < 1e-6);
    /// assert!((depth.corrected_depth(seen) - 4.0).abs() > 0.1); // eq. 3 is 14 cm off here
    /// ```
    pub fn inverted_depth(&self, z: f64) -> f64 {
        if !self.enabled {
            return z;
        }
        let mut estimate = self.corrected_depth(z);
        for _ in 0..3 {
            let (offset, derivative) = horner_with_derivative(&self.correction, estimate);
            let slope = 1.0 - derivative;
            if !(slope.abs() > 0.1) {
                return self.corrected_depth(z);
            }
            let step = (estimate - offset - z) / slope;
            estimate -= step;
            // Newton converges quadratically: most joints are done after two steps.
            if step.abs() < 1e-9 {
                break;
            }
        }
        if estimate.is_finite() && (estimate - z).abs() < 1.0 {
            estimate
        } else {
            self.corrected_depth(z)
        }
    }

    /// Returns `frame` with every joint's depth replaced by [`DepthCorrection::inverted_depth`].
    pub fn update_inverting(&self, frame: &SkeletonFrame) -> SkeletonFrame {
        map_depths(frame, |z| self.inverted_depth(z))
    }

    /// Returns `frame` with the depth of every joint that has a position corrected.
    ///
    /// Joints that are `NotTracked`, or at a depth of zero or less (no measurement), are left alone.
    pub fn update(&self, frame: &SkeletonFrame) -> SkeletonFrame {
        map_depths(frame, |z| self.corrected_depth(z))
    }
}

/// `frame` with `depth` applied to the z of every joint that was measured.
fn map_depths(frame: &SkeletonFrame, depth: impl Fn(f64) -> f64) -> SkeletonFrame {
    let mut corrected = frame.clone();
    for joint in corrected.joints.iter_mut() {
        if joint.has_position() && joint.position.z > 0.0 {
            joint.position.z = depth(f64::from(joint.position.z)) as f32;
        }
    }
    corrected
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Joint, JointId, TrackingState};
    use glam::Vec3;

    #[test]
    fn paper_values_worked_by_hand() {
        let depth = DepthCorrection::default();
        assert_eq!(depth.correction, vec![0.25, -0.27, 0.11, -0.02]);
        // f(1) = -0.02 + 0.11 - 0.27 + 0.25 = 0.07
        assert!((depth.offset(1.0) - 0.07).abs() < 1e-12);
        // f(2) = -0.16 + 0.44 - 0.54 + 0.25 = -0.01
        assert!((depth.offset(2.0) + 0.01).abs() < 1e-12);
        // f(4) = -1.28 + 1.76 - 1.08 + 0.25 = -0.35
        assert!((depth.offset(4.0) + 0.35).abs() < 1e-12);
        assert!((depth.corrected_depth(2.0) - 1.99).abs() < 1e-12);
        assert!((depth.corrected_depth(4.0) - 3.65).abs() < 1e-12);
    }

    #[test]
    fn correction_undoes_the_error_model_it_came_from() {
        let g = Polynomial::new(PAPER_ERROR_MODEL.to_vec());
        let depth = DepthCorrection::from_error_model(&g);
        assert_eq!(depth, DepthCorrection::default());
    }

    #[test]
    fn frame_correction_touches_only_measured_depths() {
        let mut frame = SkeletonFrame::empty(0.0, 1);
        *frame.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(0.3, 1.0, 4.0));
        *frame.joint_mut(JointId::WristLeft) = Joint {
            position: Vec3::new(0.4, 1.0, 2.0),
            state: TrackingState::Inferred,
        };
        *frame.joint_mut(JointId::HandLeft) = Joint {
            position: Vec3::new(0.0, 0.0, 4.0),
            state: TrackingState::NotTracked,
        };
        let corrected = DepthCorrection::default().update(&frame);
        let elbow = corrected.joint(JointId::ElbowLeft).position;
        assert!((elbow.z - 3.65).abs() < 1e-6);
        assert_eq!((elbow.x, elbow.y), (0.3, 1.0));
        assert!((corrected.joint(JointId::WristLeft).position.z - 1.99).abs() < 1e-6);
        assert_eq!(corrected.joint(JointId::HandLeft).position.z, 4.0);
        assert_eq!(corrected.joint(JointId::Head).position, Vec3::ZERO);
    }

    #[test]
    fn disabled_stage_is_the_identity() {
        let depth = DepthCorrection {
            enabled: false,
            ..DepthCorrection::default()
        };
        assert_eq!(depth.corrected_depth(4.0), 4.0);
    }
}
