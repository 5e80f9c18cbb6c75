//! Accelerometer temperature compensation `A' = A / (1 + β (T − T0))` [§3, §4.2, eq. 4].
//!
//! A capacitive accelerometer's gain moves with temperature, and a sensor strapped to an arm warms
//! from room temperature to about 30 °C [§3]. The paper fits β = 0.0011 /°C around T0 = 25 °C for
//! its MPU-6050 (fig. 9); the datasheet's typical gain drift is about five times smaller, so fit
//! your own with `limbfuse calibrate temperature` ([`fit_beta`]).
//!
//! What it can and cannot do: a gain shared by all three axes leaves the *direction* of gravity
//! unchanged, so it cannot move the tilt of a filter that normalises the accelerometer (Madgwick
//! does). It matters where magnitudes matter: rest detection, acceleration rejection and gravity
//! removal. It does not correct the zero-g offsets, which drift with temperature too.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::polynomial::{FitError, Polynomial};

/// The gain correction of eq. 4.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::temperature::TemperatureCompensation;
///
/// let eq4 = TemperatureCompensation::default(); // β = 0.0011, T0 = 25 °C
/// let corrected = eq4.update(Vec3::new(0.0, 0.0, 9.81), Some(50.0));
/// assert!((corrected.z - 9.81 / 1.0275).abs() < 1e-5);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TemperatureCompensation {
    /// Whether the stage runs at all.
    pub enabled: bool,
    /// Relative gain change per °C (paper: 0.0011).
    pub beta: f32,
    /// Reference temperature in °C at which the gain is nominal (paper: 25).
    pub t0_c: f32,
}

impl Default for TemperatureCompensation {
    fn default() -> Self {
        TemperatureCompensation {
            enabled: true,
            beta: 0.0011,
            t0_c: 25.0,
        }
    }
}

impl TemperatureCompensation {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(self.beta >= 0.0 && self.beta < 0.01) {
            return Some(("beta", "must be at least 0 and below 0.01 per °C"));
        }
        if !(self.t0_c > -60.0 && self.t0_c < 120.0) {
            return Some(("t0_c", "must be a temperature between -60 and 120 °C"));
        }
        None
    }

    /// The gain factor `1 + β (T − T0)` at `temperature_c`.
    pub fn gain(&self, temperature_c: f32) -> f32 {
        1.0 + self.beta * (temperature_c - self.t0_c)
    }

    /// `A' = A / (1 + β (T − T0))` [eq. 4].
    ///
    /// Without a temperature, with the stage disabled, or at a temperature so far from T0 that the
    /// gain would not be positive, the reading passes unchanged.
    pub fn update(&self, accel: Vec3, temperature_c: Option<f32>) -> Vec3 {
        match temperature_c {
            Some(t) if self.enabled && t.is_finite() => {
                let gain = self.gain(t);
                if gain > 0.1 { accel / gain } else { accel }
            }
            _ => accel,
        }
    }
}

/// β, T0 and the fit quality from a temperature sweep at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BetaFit {
    /// Relative gain change per °C.
    pub beta: f64,
    /// The reference temperature the fit was made around, °C.
    pub t0_c: f64,
    /// The accelerometer magnitude at T0, m/s² (the sensor's gain times gravity).
    pub norm_at_t0: f64,
    /// Root mean square of the model's residual, m/s².
    pub rms_residual: f64,
    /// How many samples the fit used.
    pub samples: usize,
}

/// Fits β of eq. 4 from samples of temperature (°C) and accelerometer magnitude (m/s²) at rest.
///
/// The model is `|A| = |A|_T0 · (1 + β (T − T0))`, a straight line in `T − T0` fitted by least
/// squares [eq. 2]; β is its slope over its intercept. The sweep must cover more than one
/// temperature.
///
/// ```
/// use limbfuse::temperature::fit_beta;
///
/// let temps = [10.0, 20.0, 30.0, 40.0, 50.0];
/// let norms: Vec<f64> = temps.iter().map(|t| 9.81 * (1.0 + 0.0011 * (t - 25.0))).collect();
/// let fit = fit_beta(&temps, &norms, 25.0)?;
/// assert!((fit.beta - 0.0011).abs() < 1e-9);
/// # Ok::<(), limbfuse::polynomial::FitError>(())
/// ```
pub fn fit_beta(temperatures_c: &[f64], norms: &[f64], t0_c: f64) -> Result<BetaFit, FitError> {
    let shifted: Vec<f64> = temperatures_c.iter().map(|t| t - t0_c).collect();
    let fit = Polynomial::fit(&shifted, norms, 1)?;
    let [intercept, slope] = [
        fit.polynomial.coefficients()[0],
        fit.polynomial.coefficients()[1],
    ];
    if !(intercept > 0.0) {
        return Err(FitError::Singular);
    }
    Ok(BetaFit {
        beta: slope / intercept,
        t0_c,
        norm_at_t0: intercept,
        rms_residual: fit.rms_residual,
        samples: fit.samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polynomial::tests::TestNoise;

    #[test]
    fn eq4_at_10_25_and_50_degrees() {
        let eq4 = TemperatureCompensation::default();
        let a = Vec3::new(0.0, 0.0, 9.81);
        // 10 °C: 9.81 / (1 − 0.0165) = 9.974580
        assert!((eq4.update(a, Some(10.0)).z - 9.974_58).abs() < 1e-4);
        // 25 °C: unchanged
        assert_eq!(eq4.update(a, Some(25.0)), a);
        // 50 °C: 9.81 / 1.0275 = 9.547445
        assert!((eq4.update(a, Some(50.0)).z - 9.547_445).abs() < 1e-4);
    }

    #[test]
    fn direction_is_unchanged_only_magnitude_moves() {
        let eq4 = TemperatureCompensation::default();
        let a = Vec3::new(1.0, -2.0, 9.5);
        let c = eq4.update(a, Some(31.0));
        assert!(a.normalize().distance(c.normalize()) < 1e-6);
        assert!(c.length() < a.length());
    }

    #[test]
    fn no_temperature_or_disabled_passes_through() {
        let a = Vec3::new(0.0, 0.0, 9.81);
        assert_eq!(TemperatureCompensation::default().update(a, None), a);
        assert_eq!(
            TemperatureCompensation::default().update(a, Some(f32::NAN)),
            a
        );
        let off = TemperatureCompensation {
            enabled: false,
            ..Default::default()
        };
        assert_eq!(off.update(a, Some(50.0)), a);
    }

    #[test]
    fn beta_is_recovered_from_a_noisy_sweep() {
        let mut noise = TestNoise::new(11);
        let mut temps = Vec::new();
        let mut norms = Vec::new();
        for i in 0..4000 {
            let t = 10.0 + 40.0 * i as f64 / 4000.0;
            temps.push(t + 0.2 * noise.gaussian());
            norms.push(9.79 * (1.0 + 0.0011 * (t - 25.0)) + 0.004 * 9.81 * noise.gaussian());
        }
        let fit = fit_beta(&temps, &norms, 25.0).unwrap();
        assert!((fit.beta - 0.0011).abs() < 0.00005, "beta {}", fit.beta);
        assert!((fit.norm_at_t0 - 9.79).abs() < 0.005);
        assert!((fit.rms_residual - 0.039).abs() < 0.005);
        // Compensating with the fitted β flattens the sweep.
        let eq4 = TemperatureCompensation {
            beta: fit.beta as f32,
            ..Default::default()
        };
        let hot = eq4.update(Vec3::Z * (9.79 * (1.0 + 0.0011 * 25.0)) as f32, Some(50.0));
        assert!((hot.z - 9.79).abs() < 0.02);
    }

    #[test]
    fn a_sweep_at_one_temperature_cannot_give_beta() {
        assert_eq!(
            fit_beta(&[30.0; 10], &[9.8; 10], 25.0).unwrap_err(),
            FitError::Singular
        );
    }
}
