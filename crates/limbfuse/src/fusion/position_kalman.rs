//! Kalkbrenner et al.'s position fusion: a Kalman filter on a joint's position, predicted by the
//! IMUs and corrected by Kinect.
//!
//! A reconstruction (the paper's full text is not available; see the project's notes §1.2): the
//! state is the joint position with an isotropic variance `P`. Between Kinect frames the IMU
//! orientations move the joint (`x ← x + Δ`, where `Δ` is how far the IMU-predicted joint moved)
//! and the variance grows by `q Δt`; at each Kinect frame the joint is corrected toward Kinect's
//! with gain `K = P / (P + R)`, `R = σ² / w`, where the weight `w` is lowered for inferred joints
//! and, in the paper's compensated method, while the user is turned away.

use glam::Vec3;

/// The filter on one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointKalman {
    /// The position estimate, camera space.
    pub position: Vec3,
    /// Its variance per axis, m².
    pub variance: f32,
}

impl JointKalman {
    /// Starts at a measured position with the measurement's variance.
    pub fn new(position: Vec3, variance: f32) -> JointKalman {
        JointKalman { position, variance }
    }

    /// Moves the estimate by the IMU-predicted displacement and grows the variance by `q dt`.
    pub fn predict(&mut self, displacement: Vec3, q: f32, dt: f32) {
        self.position += displacement;
        self.variance += q * dt.max(0.0);
    }

    /// Corrects toward a measurement of variance `r`; returns the gain used.
    pub fn update(&mut self, measured: Vec3, r: f32) -> f32 {
        let gain = self.variance / (self.variance + r);
        self.position += (measured - self.position) * gain;
        self.variance *= 1.0 - gain;
        gain
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_balances_the_variances() {
        let mut kf = JointKalman::new(Vec3::ZERO, 1.0);
        let gain = kf.update(Vec3::X, 1.0);
        assert_eq!(gain, 0.5);
        assert_eq!(kf.position, Vec3::new(0.5, 0.0, 0.0));
        assert_eq!(kf.variance, 0.5);
        kf.predict(Vec3::Y, 0.1, 2.0);
        assert_eq!(kf.position, Vec3::new(0.5, 1.0, 0.0));
        assert!((kf.variance - 0.7).abs() < 1e-6);
    }

    #[test]
    fn a_down_weighted_measurement_moves_the_estimate_less() {
        let mut trusted = JointKalman::new(Vec3::ZERO, 0.01);
        let mut doubted = trusted;
        trusted.update(Vec3::X, 0.01);
        doubted.update(Vec3::X, 0.01 / 0.01);
        assert!(doubted.position.x < 0.02 * trusted.position.x);
    }
}
