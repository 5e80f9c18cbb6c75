//! Gyroscope bias: detect rest, estimate the bias there, remove it [§3].
//!
//! The paper: the gyroscope "suffers mostly from a constant, long-term bias", a low-frequency
//! signal to remove with a high-pass filter. The MPU-6050's bias is up to ±20 °/s out of the box,
//! so rest cannot be told from the raw rate's magnitude. Instead (as VQF does) the sensor is at
//! rest when the gyroscope and accelerometer stay close to their own low-passed values for
//! `min_rest_s`; while at rest the bias follows the low-passed gyroscope with time constant
//! `rest_tau_s`. An optional very slow high-pass (`motion_tau_s`) also tracks the bias during
//! motion, which assumes a limb's mean rotation rate is zero over that time.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Parameters of [`GyroBiasEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroBiasConfig {
    /// Whether the stage runs at all.
    pub enabled: bool,
    /// Time constant of the low-pass the rest test compares against, s.
    pub rest_filter_tau_s: f64,
    /// Largest deviation of the gyroscope from its low-pass at rest, rad/s (2 °/s).
    pub rest_gyro_threshold_rad_s: f32,
    /// Largest deviation of the accelerometer from its low-pass at rest, m/s².
    pub rest_accel_threshold_m_s2: f32,
    /// How long both must stay below their thresholds before the sensor counts as at rest, s.
    pub min_rest_s: f64,
    /// Time constant with which the bias follows the gyroscope at rest, s.
    pub rest_tau_s: f64,
    /// Time constant of the high-pass during motion, s; `None` turns it off.
    pub motion_tau_s: Option<f64>,
}

impl Default for GyroBiasConfig {
    fn default() -> Self {
        GyroBiasConfig {
            enabled: true,
            rest_filter_tau_s: 0.5,
            rest_gyro_threshold_rad_s: 2f32.to_radians(),
            rest_accel_threshold_m_s2: 0.5,
            min_rest_s: 1.5,
            rest_tau_s: 1.0,
            motion_tau_s: None,
        }
    }
}

impl GyroBiasConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(self.rest_filter_tau_s) {
            return Some(("rest_filter_tau_s", "must be a positive number of seconds"));
        }
        if !(self.rest_gyro_threshold_rad_s > 0.0) {
            return Some(("rest_gyro_threshold_rad_s", "must be a positive rate"));
        }
        if !(self.rest_accel_threshold_m_s2 > 0.0) {
            return Some((
                "rest_accel_threshold_m_s2",
                "must be a positive acceleration",
            ));
        }
        if !(self.min_rest_s >= 0.0 && self.min_rest_s.is_finite()) {
            return Some(("min_rest_s", "must be zero or more seconds"));
        }
        if !positive(self.rest_tau_s) {
            return Some(("rest_tau_s", "must be a positive number of seconds"));
        }
        if self.motion_tau_s.is_some_and(|t| !positive(t)) {
            return Some(("motion_tau_s", "must be a positive number of seconds"));
        }
        None
    }
}

/// Estimates and removes one IMU's gyroscope bias.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::gyro_bias::{GyroBiasConfig, GyroBiasEstimator};
///
/// let mut estimator = GyroBiasEstimator::new(GyroBiasConfig::default());
/// let bias = Vec3::new(0.02, -0.01, 0.03); // rad/s
/// let mut corrected = Vec3::ZERO;
/// for i in 0..1000 {
///     // 10 s at rest, 100 Hz.
///     corrected = estimator.update(i as f64 * 0.01, bias, Vec3::new(0.0, 0.0, 9.81));
/// }
/// assert!(estimator.is_at_rest());
/// assert!(corrected.length() < 1e-3);
/// ```
#[derive(Debug, Clone)]
pub struct GyroBiasEstimator {
    config: GyroBiasConfig,
    last_timestamp: Option<f64>,
    gyro_lp: Vec3,
    accel_lp: Vec3,
    still_for_s: f64,
    bias: Vec3,
}

impl GyroBiasEstimator {
    /// An estimator that assumes no bias until it has seen rest.
    pub fn new(config: GyroBiasConfig) -> GyroBiasEstimator {
        GyroBiasEstimator {
            config,
            last_timestamp: None,
            gyro_lp: Vec3::ZERO,
            accel_lp: Vec3::ZERO,
            still_for_s: 0.0,
            bias: Vec3::ZERO,
        }
    }

    /// Takes one sample (gyroscope rad/s, accelerometer m/s²) and returns the gyroscope with the
    /// bias removed. A timestamp not after the last one changes no state.
    pub fn update(&mut self, timestamp: f64, gyro: Vec3, accel: Vec3) -> Vec3 {
        if !self.config.enabled {
            return gyro;
        }
        let Some(last) = self.last_timestamp else {
            self.last_timestamp = Some(timestamp);
            self.gyro_lp = gyro;
            self.accel_lp = accel;
            return gyro - self.bias;
        };
        let dt = timestamp - last;
        if !(dt > 0.0) {
            return gyro - self.bias;
        }
        self.last_timestamp = Some(timestamp);

        let k = smoothing(dt, self.config.rest_filter_tau_s);
        self.gyro_lp += (gyro - self.gyro_lp) * k;
        self.accel_lp += (accel - self.accel_lp) * k;
        let still = gyro.distance(self.gyro_lp) < self.config.rest_gyro_threshold_rad_s
            && accel.distance(self.accel_lp) < self.config.rest_accel_threshold_m_s2;
        self.still_for_s = if still { self.still_for_s + dt } else { 0.0 };

        if self.is_at_rest() {
            let k = smoothing(dt, self.config.rest_tau_s);
            self.bias += (self.gyro_lp - self.bias) * k;
        } else if let Some(tau) = self.config.motion_tau_s {
            let k = smoothing(dt, tau);
            self.bias += (gyro - self.bias) * k;
        }
        gyro - self.bias
    }

    /// Whether the sensor has been still for at least `min_rest_s`.
    pub fn is_at_rest(&self) -> bool {
        self.still_for_s >= self.config.min_rest_s
    }

    /// The current bias estimate, rad/s.
    pub fn bias(&self) -> Vec3 {
        self.bias
    }

    /// Starts from a known bias (e.g. from a calibration), rad/s.
    pub fn set_bias(&mut self, bias: Vec3) {
        self.bias = bias;
    }
}

/// The fraction of the way a first-order filter with time constant `tau` moves in `dt`.
fn smoothing(dt: f64, tau: f64) -> f32 {
    (1.0 - (-dt / tau).exp()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polynomial::tests::TestNoise;

    fn noisy(noise: &mut TestNoise, sigma: f32) -> Vec3 {
        Vec3::new(
            noise.gaussian() as f32,
            noise.gaussian() as f32,
            noise.gaussian() as f32,
        ) * sigma
    }

    #[test]
    fn a_large_bias_is_learned_at_rest_despite_noise() {
        // 15 °/s of bias, beyond any magnitude threshold; MPU-6050 noise at 100 Hz.
        let bias = Vec3::new(15f32.to_radians(), -8f32.to_radians(), 3f32.to_radians());
        let gyro_sigma = (0.005f32 * 10.0).to_radians(); // 0.005 °/s/√Hz × √100
        let accel_sigma = 400e-6 * 9.81 * 10.0;
        let mut noise = TestNoise::new(5);
        let mut est = GyroBiasEstimator::new(GyroBiasConfig::default());
        for i in 0..1000 {
            let gyro = bias + noisy(&mut noise, gyro_sigma);
            let accel = Vec3::new(0.0, 0.0, 9.81) + noisy(&mut noise, accel_sigma);
            est.update(i as f64 * 0.01, gyro, accel);
        }
        assert!(est.is_at_rest());
        assert!(
            est.bias().distance(bias) < 0.05f32.to_radians(),
            "{}",
            est.bias()
        );
    }

    #[test]
    fn motion_is_not_rest_and_leaves_the_bias_alone() {
        let mut est = GyroBiasEstimator::new(GyroBiasConfig::default());
        est.set_bias(Vec3::new(0.01, 0.0, 0.0));
        for i in 0..1000 {
            let t = i as f64 * 0.01;
            let swing = Vec3::new(0.0, (2.0 * t).sin() as f32 * 2.0, 0.0);
            est.update(t, swing, Vec3::new(0.0, 0.0, 9.81));
            assert!(!est.is_at_rest() || i < 50, "at rest during motion at {t}");
        }
        assert_eq!(est.bias(), Vec3::new(0.01, 0.0, 0.0));
    }

    #[test]
    fn rest_needs_the_minimum_duration() {
        let mut est = GyroBiasEstimator::new(GyroBiasConfig::default());
        let at_rest_after: Vec<bool> = (0..200)
            .map(|i| {
                est.update(i as f64 * 0.01, Vec3::ZERO, Vec3::Z * 9.81);
                est.is_at_rest()
            })
            .collect();
        assert!(!at_rest_after[140]);
        assert!(at_rest_after[160]);
    }

    #[test]
    fn the_motion_high_pass_tracks_a_bias_under_zero_mean_motion() {
        let config = GyroBiasConfig {
            motion_tau_s: Some(60.0),
            ..GyroBiasConfig::default()
        };
        let mut est = GyroBiasEstimator::new(config);
        let bias = Vec3::new(0.0, 0.0, 0.05);
        for i in 0..30_000 {
            let t = i as f64 * 0.01;
            let swing = Vec3::new(0.0, (3.0 * t).sin() as f32 * 0.5, 0.0);
            est.update(
                t,
                swing + bias,
                Vec3::new(0.0, (3.0 * t).cos() as f32, 9.81),
            );
        }
        assert!(est.bias().distance(bias) < 0.01, "{}", est.bias());
    }

    #[test]
    fn disabled_passes_through() {
        let mut est = GyroBiasEstimator::new(GyroBiasConfig {
            enabled: false,
            ..GyroBiasConfig::default()
        });
        assert_eq!(est.update(0.0, Vec3::ONE, Vec3::Z), Vec3::ONE);
    }
}
