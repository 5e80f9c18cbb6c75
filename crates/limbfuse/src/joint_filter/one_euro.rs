//! The One Euro filter (Casiez, Roussel and Vogel, CHI 2012): a low-pass whose cut-off rises with
//! speed, so a still joint is smooth and a fast one has little lag.
//!
//! As the reference implementation (casiez/OneEuroFilter, after its 2023 fix): the rate comes from
//! the timestamps, and the derivative is taken against the last *filtered* value.
//!
//! ```text
//! α(fc) = 1 / (1 + τ/Te),  τ = 1/(2π fc),  Te = t_i − t_(i−1)
//! dx_i  = (x_i − x̂_(i−1)) / Te,            dx̂_i = α(d_cutoff) dx_i + (1 − α(d_cutoff)) dx̂_(i−1)
//! fc_i  = min_cutoff + β |dx̂_i|,           x̂_i  = α(fc_i) x_i + (1 − α(fc_i)) x̂_(i−1)
//! ```

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::low_pass_alpha;

/// Parameters of the One Euro filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OneEuroConfig {
    /// Cut-off in Hz when still: lower it until a still joint stops jittering.
    pub min_cutoff_hz: f64,
    /// How fast the cut-off rises with speed, in Hz per (m/s): raise it until fast moves stop lagging.
    /// The reference default is 0; 1.5 suits arm joints in metres.
    pub beta: f64,
    /// Cut-off in Hz of the speed estimate.
    pub d_cutoff_hz: f64,
}

impl Default for OneEuroConfig {
    fn default() -> Self {
        OneEuroConfig {
            min_cutoff_hz: 1.0,
            beta: 1.5,
            d_cutoff_hz: 1.0,
        }
    }
}

impl OneEuroConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        if !(self.min_cutoff_hz > 0.0 && self.min_cutoff_hz.is_finite()) {
            return Some(("min_cutoff_hz", "must be a positive number of Hz"));
        }
        if !(self.beta >= 0.0 && self.beta.is_finite()) {
            return Some(("beta", "must be zero or more"));
        }
        if !(self.d_cutoff_hz > 0.0 && self.d_cutoff_hz.is_finite()) {
            return Some(("d_cutoff_hz", "must be a positive number of Hz"));
        }
        None
    }
}

/// The One Euro filter on one scalar.
///
/// ```
/// use limbfuse::joint_filter::{OneEuroConfig, OneEuroFilter};
///
/// let mut filter = OneEuroFilter::new(OneEuroConfig::default());
/// assert_eq!(filter.update(0.0, 1.0), 1.0); // the first sample passes
/// let out = filter.update(1.0 / 30.0, 2.0);
/// assert!(out > 1.0 && out < 2.0);
/// ```
#[derive(Debug, Clone)]
pub struct OneEuroFilter {
    config: OneEuroConfig,
    last: Option<(f64, f64)>,
    speed: f64,
}

impl OneEuroFilter {
    /// A filter with no history.
    pub fn new(config: OneEuroConfig) -> OneEuroFilter {
        OneEuroFilter {
            config,
            last: None,
            speed: 0.0,
        }
    }

    /// Filters `x` measured at `timestamp` s. A timestamp not after the last returns the last output.
    pub fn update(&mut self, timestamp: f64, x: f64) -> f64 {
        let Some((last_t, last_x)) = self.last else {
            self.last = Some((timestamp, x));
            return x;
        };
        let dt = timestamp - last_t;
        if !(dt > 0.0) {
            return last_x;
        }
        let raw_speed = (x - last_x) / dt;
        let a_d = low_pass_alpha(self.config.d_cutoff_hz, dt);
        self.speed = a_d * raw_speed + (1.0 - a_d) * self.speed;
        let cutoff = self.config.min_cutoff_hz + self.config.beta * self.speed.abs();
        let a = low_pass_alpha(cutoff, dt);
        let out = a * x + (1.0 - a) * last_x;
        self.last = Some((timestamp, out));
        out
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.last = None;
        self.speed = 0.0;
    }
}

/// The One Euro filter on a 3D position, one scalar filter per axis (as the reference applies it).
#[derive(Debug, Clone)]
pub struct OneEuroFilter3 {
    axes: [OneEuroFilter; 3],
}

impl OneEuroFilter3 {
    /// A filter with no history.
    pub fn new(config: OneEuroConfig) -> OneEuroFilter3 {
        OneEuroFilter3 {
            axes: [
                OneEuroFilter::new(config),
                OneEuroFilter::new(config),
                OneEuroFilter::new(config),
            ],
        }
    }

    /// Filters a position measured at `timestamp` s.
    pub fn update(&mut self, timestamp: f64, position: Vec3) -> Vec3 {
        let [x, y, z] = &mut self.axes;
        Vec3::new(
            x.update(timestamp, f64::from(position.x)) as f32,
            y.update(timestamp, f64::from(position.y)) as f32,
            z.update(timestamp, f64::from(position.z)) as f32,
        )
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.axes.iter_mut().for_each(OneEuroFilter::reset);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recurrence worked by hand for two steps at 30 Hz.
    #[test]
    fn matches_the_formula_by_hand() {
        let config = OneEuroConfig {
            min_cutoff_hz: 1.0,
            beta: 0.5,
            d_cutoff_hz: 1.0,
        };
        let mut f = OneEuroFilter::new(config);
        let te = 1.0 / 30.0;
        let alpha = |fc: f64| 1.0 / (1.0 + 1.0 / (2.0 * std::f64::consts::PI * fc) / te);
        assert_eq!(f.update(0.0, 0.0), 0.0);
        let dx = 1.0 / te;
        let dxh = alpha(1.0) * dx;
        let x1 = alpha(1.0 + 0.5 * dxh) * 1.0;
        assert!((f.update(te, 1.0) - x1).abs() < 1e-12);
        let dx2 = (1.0 - x1) / te;
        let dxh2 = alpha(1.0) * dx2 + (1.0 - alpha(1.0)) * dxh;
        let a2 = alpha(1.0 + 0.5 * dxh2.abs());
        let x2 = a2 * 1.0 + (1.0 - a2) * x1;
        assert!((f.update(2.0 * te, 1.0) - x2).abs() < 1e-12);
    }

    #[test]
    fn fast_motion_lags_less_than_slow_cutoff_alone() {
        let mut adaptive = OneEuroFilter::new(OneEuroConfig::default());
        let mut fixed = OneEuroFilter::new(OneEuroConfig {
            beta: 0.0,
            ..OneEuroConfig::default()
        });
        let (mut lag_adaptive, mut lag_fixed) = (0.0, 0.0);
        for i in 0..60 {
            let t = i as f64 / 30.0;
            let x = 2.0 * t; // 2 m/s
            lag_adaptive = x - adaptive.update(t, x);
            lag_fixed = x - fixed.update(t, x);
        }
        assert!(
            lag_adaptive < 0.5 * lag_fixed,
            "{lag_adaptive} vs {lag_fixed}"
        );
    }

    #[test]
    fn stale_timestamps_return_the_last_output() {
        let mut f = OneEuroFilter::new(OneEuroConfig::default());
        f.update(1.0, 3.0);
        assert_eq!(f.update(1.0, 9.0), 3.0);
        assert_eq!(f.update(0.0, 9.0), 3.0);
    }
}
