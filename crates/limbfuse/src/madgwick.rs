//! The Madgwick orientation filter, IMU form (gyroscope + accelerometer) [§4.2].
//!
//! Madgwick's gradient-descent filter, as the paper and Kalkbrenner et al. use it. With `q` the
//! sensor-to-earth quaternion `(q0, q1, q2, q3) = (w, x, y, z)`, `ω` the gyroscope and `â` the
//! normalised accelerometer:
//!
//! ```text
//! f(q, â) = [2(q1q3 − q0q2) − âx,  2(q0q1 + q2q3) − ây,  2(½ − q1² − q2²) − âz]ᵀ
//! J       = [[−2q2, 2q3, −2q0, 2q1], [2q1, 2q0, 2q3, 2q2], [0, −4q1, −4q2, 0]]
//! ∇ = Jᵀ f,   q̇ = ½ q ⊗ (0, ω) − β ∇/|∇|,   q ← normalise(q + q̇ Δt)
//! ```
//!
//! It matches the Python `ahrs` package's `Madgwick` sample by sample, including its habit of
//! leaving the orientation untouched for a sample whose gyroscope reads exactly zero, and of
//! skipping the correction when the accelerometer reads zero. Yaw is unobservable from an
//! accelerometer [§3]: it drifts with the gyroscope's bias.

use glam::{Quat, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// Parameters of [`Madgwick`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MadgwickConfig {
    /// β, the filter gain in rad/s: `√(3/4)` times the gyroscope's error. 0.033 follows the
    /// original article (and the Python `ahrs` package).
    pub gain: f32,
}

impl Default for MadgwickConfig {
    fn default() -> Self {
        MadgwickConfig { gain: 0.033 }
    }
}

impl MadgwickConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(self.gain > 0.0 && self.gain <= 10.0) {
            return Some(("gain", "must be above 0 and at most 10 rad/s"));
        }
        None
    }
}

/// The Madgwick IMU filter for one sensor.
///
/// ```
/// use limbfuse::glam::{Quat, Vec3};
/// use limbfuse::madgwick::{Madgwick, MadgwickConfig};
///
/// let mut filter = Madgwick::new(MadgwickConfig::default());
/// // Lying flat and still: the orientation stays level.
/// for _ in 0..100 {
///     filter.update(Vec3::new(0.0, 0.0, 1e-4), Vec3::new(0.0, 0.0, 9.81), 0.01);
/// }
/// assert!(filter.orientation().angle_between(Quat::IDENTITY) < 0.01);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Madgwick {
    gain: f32,
    // glam's (x, y, z, w) layout; the formulas name the components (q0, q1, q2, q3) = (w, x, y, z).
    q: Quat,
}

impl Madgwick {
    /// A filter starting at the identity orientation (sensor frame = earth frame).
    pub fn new(config: MadgwickConfig) -> Madgwick {
        Madgwick {
            gain: config.gain,
            q: Quat::IDENTITY,
        }
    }

    /// A filter starting at `orientation` (sensor to earth).
    pub fn with_orientation(config: MadgwickConfig, orientation: Quat) -> Madgwick {
        let mut filter = Madgwick::new(config);
        filter.set_orientation(orientation);
        filter
    }

    /// Sets the orientation (sensor to earth), e.g. from a calibration.
    pub fn set_orientation(&mut self, orientation: Quat) {
        let q = orientation.normalize();
        self.q = q;
    }

    /// Levels the filter from one accelerometer reading: the shortest rotation that takes the
    /// measured "up" to the earth's +z. Heading is arbitrary (zero twist about z).
    pub fn level_from_accel(&mut self, accel: Vec3) {
        if let Some(up) = accel.try_normalize() {
            self.set_orientation(Quat::from_rotation_arc(up, Vec3::Z));
        }
    }

    /// The current orientation, sensor frame to earth frame.
    pub fn orientation(&self) -> Quat {
        self.q
    }

    /// Takes one sample (gyroscope rad/s, accelerometer in any unit) over `dt` seconds and returns
    /// the new orientation. A zero gyroscope reading, a `dt` that is not positive, or a non-finite
    /// input leave the orientation unchanged.
    pub fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> Quat {
        // One check for both vectors: the sum is finite exactly when both are (bar overflow).
        if gyro == Vec3::ZERO || !(dt > 0.0) || !(gyro + accel).is_finite() {
            return self.orientation();
        }
        let [q1, q2, q3, q0] = self.q.to_array();
        // ½ q ⊗ (0, ω)
        let mut q_dot = Vec4::from(self.q * Quat::from_xyzw(gyro.x, gyro.y, gyro.z, 0.0)) * 0.5;
        if let Some(a) = accel.try_normalize() {
            let f = Vec3::new(
                2.0 * (q1 * q3 - q0 * q2) - a.x,
                2.0 * (q0 * q1 + q2 * q3) - a.y,
                2.0 * (0.5 - q1 * q1 - q2 * q2) - a.z,
            );
            // Jᵀ f / 2 (the factor vanishes in the normalisation), (x, y, z, w) layout:
            // ∇1 = fx q3 + fy q0 − 2 fz q1, ∇2 = −fx q0 + fy q3 − 2 fz q2, ∇3 = fx q1 + fy q2,
            // ∇0 = −fx q2 + fy q1.
            let gradient = f.x * Vec4::new(q3, -q0, q1, -q2)
                + f.y * Vec4::new(q0, q3, q2, q1)
                + f.z * Vec4::new(-2.0 * q1, -2.0 * q2, 0.0, 0.0);
            if let Some(direction) = gradient.try_normalize() {
                q_dot -= self.gain * direction;
            }
        }
        if let Some(q) = (Vec4::from(self.q) + q_dot * dt).try_normalize() {
            self.q = Quat::from_vec4(q);
        }
        self.q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_round_trips_through_the_wxyz_layout() {
        let q = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.2, 1.1);
        let filter = Madgwick::with_orientation(MadgwickConfig::default(), q);
        assert!(filter.orientation().angle_between(q) < 1e-6);
    }

    #[test]
    fn pure_rotation_integrates_the_gyroscope() {
        // Accelerometer along +z while rotating about z: the correction is zero, so the filter
        // integrates 90°/s for 1 s exactly.
        let mut filter = Madgwick::new(MadgwickConfig::default());
        for _ in 0..1000 {
            filter.update(
                Vec3::new(0.0, 0.0, std::f32::consts::FRAC_PI_2),
                Vec3::Z,
                0.001,
            );
        }
        let expected = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        assert!(filter.orientation().angle_between(expected) < 1e-3);
    }

    #[test]
    fn tilt_converges_to_gravity_at_the_gain_rate() {
        // Start 20° off: the correction turns the estimate at most β·2 rad/s ≈ 3.8 °/s.
        let start = Quat::from_rotation_x(20f32.to_radians());
        let mut filter = Madgwick::with_orientation(MadgwickConfig::default(), start);
        let tilt = |f: &Madgwick| {
            (f.orientation() * Vec3::Z)
                .angle_between(Vec3::Z)
                .to_degrees()
        };
        for _ in 0..100 {
            filter.update(Vec3::new(1e-6, 0.0, 0.0), Vec3::Z * 9.81, 0.01);
        }
        let after_1s = tilt(&filter);
        assert!(after_1s > 14.0 && after_1s < 17.5, "{after_1s}");
        for _ in 0..1000 {
            filter.update(Vec3::new(1e-6, 0.0, 0.0), Vec3::Z * 9.81, 0.01);
        }
        assert!(tilt(&filter) < 0.2);
    }

    #[test]
    fn degenerate_samples_change_nothing() {
        let mut filter = Madgwick::new(MadgwickConfig::default());
        let q = filter.orientation();
        assert_eq!(filter.update(Vec3::ZERO, Vec3::X, 0.01), q);
        assert_eq!(filter.update(Vec3::X, Vec3::Z, 0.0), q);
        assert_eq!(
            filter.update(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Z, 0.01),
            q
        );
        assert_eq!(
            filter.update(Vec3::X, Vec3::new(0.0, f32::INFINITY, 0.0), 0.01),
            q
        );
    }

    #[test]
    fn level_from_accel_points_up() {
        let mut filter = Madgwick::new(MadgwickConfig::default());
        let accel = Vec3::new(0.0, 9.81, 0.0); // sensor's +y up
        filter.level_from_accel(accel);
        let up_in_earth = filter.orientation() * accel.normalize();
        assert!(up_in_earth.distance(Vec3::Z) < 1e-6);
    }
}
