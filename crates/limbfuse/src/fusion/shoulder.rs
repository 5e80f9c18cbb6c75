//! The shoulder brought to the present (ours).
//!
//! The IMUs give each segment's direction now; the chain hangs on the shoulder, which only Kinect
//! sees, and Kinect shows it as it was a latency ago (60 ms for Kinect v1). A shoulder that moves
//! at 0.8 m/s, as in a lunge, a lean or a patient's trunk compensation, is then 5 cm behind, and a
//! low-pass on it only adds lag. So the shoulder is tracked, not filtered: each Kinect shoulder is
//! taken at the instant it was seen (frame time minus the estimated latency, [`super::latency`])
//! and the track is read at the present, its velocity carrying it over the latency.
//!
//! A user stands nearly still most of the time and then lunges: no single motion model suits
//! both. Two constant-velocity Kalman filters run side by side, one for a still trunk (small
//! acceleration noise: it smooths Kinect's jitter away) and one for a moving trunk (large: it
//! keeps up), mixed as an interacting multiple model (IMM; Blom & Bar-Shalom, IEEE TAC 1988): each
//! frame, each model's weight follows how well it predicted the measurement.
//!
//! Each model: discrete white-noise acceleration, per axis (the three axes share one covariance),
//! `x' = x + v·dt`, `v' = v`, process noise `σa²·[[dt⁴/4, dt³/2], [dt³/2, dt²]]`, measurement
//! `z = x + n`, `n ~ N(0, σ²)`. A measurement more than [`ShoulderTracker::GATE_SIGMA`] standard
//! deviations from the moving model's prediction (a Kinect glitch) is dropped; a few in a row
//! restart the track there.

use glam::Vec3;

/// Tracks one shoulder's position and velocity from delayed Kinect positions.
///
/// ```
/// use limbfuse::fusion::shoulder::ShoulderTracker;
/// use limbfuse::glam::Vec3;
///
/// let mut shoulder = ShoulderTracker::new(0.3, 6.0);
/// // A shoulder moving at 0.5 m/s along x, seen 60 ms late at 30 Hz.
/// for k in 0..60 {
///     let seen_at = k as f64 / 30.0 - 0.06;
///     shoulder.update(seen_at, Vec3::new(0.5 * seen_at as f32, 0.4, 2.0), 0.005);
/// }
/// let now = 59.0 / 30.0;
/// let at_now = shoulder.at(now).unwrap();
/// assert!((at_now.x - 0.5 * now as f32).abs() < 0.005, "{at_now}");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShoulderTracker {
    accel_sigma: [f32; 2],
    t: f64,
    models: Option<[Model; 2]>,
    /// Each model's probability.
    weights: [f32; 2],
    rejected_in_row: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Model {
    position: Vec3,
    velocity: Vec3,
    /// Covariance `[[pp, pv], [pv, vv]]`, the same for each axis.
    pp: f32,
    pv: f32,
    vv: f32,
}

impl ShoulderTracker {
    /// A measurement further than this many standard deviations from the prediction is dropped.
    pub const GATE_SIGMA: f32 = 5.0;
    /// This many dropped in a row restart the track at the measurement.
    pub const RESTART_AFTER: u32 = 4;
    /// The track is not extrapolated further than this from its last measurement, s.
    pub const MAX_EXTRAPOLATION_S: f64 = 0.3;
    /// Mean time between switches of motion model, s (the IMM's transition probabilities).
    pub const SWITCH_TAU_S: f64 = 1.0;
    /// Initial velocity variance, (m/s)².
    const INITIAL_VV: f32 = 0.25;

    /// A tracker whose shoulder accelerates with standard deviation `still_m_s2` while the
    /// trunk is still and `moving_m_s2` while it moves (m/s²).
    pub fn new(still_m_s2: f32, moving_m_s2: f32) -> ShoulderTracker {
        ShoulderTracker {
            accel_sigma: [still_m_s2, moving_m_s2],
            t: 0.0,
            models: None,
            weights: [0.5, 0.5],
            rejected_in_row: 0,
        }
    }

    /// Takes the shoulder Kinect saw at `seen_at` (s), with the standard deviation of its
    /// position `sigma_m` (m, per axis). Measurements older than the track's are ignored.
    pub fn update(&mut self, seen_at: f64, measured: Vec3, sigma_m: f32) {
        if !measured.is_finite() || !seen_at.is_finite() {
            return;
        }
        let r = sigma_m * sigma_m;
        let Some(models) = self.models else {
            self.restart(seen_at, measured, r);
            return;
        };
        let dt = (seen_at - self.t) as f32;
        if dt < 0.0 {
            return;
        }
        // Mixing: each model starts from the others' estimates, weighted by how likely a switch
        // between them is.
        let switch = (1.0 - (-f64::from(dt) / Self::SWITCH_TAU_S).exp()) as f32;
        let pi = |i: usize, j: usize| if i == j { 1.0 - switch } else { switch };
        let mut mixed = models;
        let mut prior = [0.0f32; 2];
        for (j, mix) in mixed.iter_mut().enumerate() {
            prior[j] = (0..2)
                .map(|i| pi(i, j) * self.weights[i])
                .sum::<f32>()
                .max(1e-12);
            let w = |i: usize| pi(i, j) * self.weights[i] / prior[j];
            let position = models[0].position * w(0) + models[1].position * w(1);
            let velocity = models[0].velocity * w(0) + models[1].velocity * w(1);
            let (mut pp, mut pv, mut vv) = (0.0, 0.0, 0.0);
            for (i, m) in models.iter().enumerate() {
                let (dx, dv) = (m.position - position, m.velocity - velocity);
                pp += w(i) * (m.pp + dx.length_squared() / 3.0);
                pv += w(i) * (m.pv + dx.dot(dv) / 3.0);
                vv += w(i) * (m.vv + dv.length_squared() / 3.0);
            }
            *mix = Model {
                position,
                velocity,
                pp,
                pv,
                vv,
            };
        }
        // Predict each model, gate on the moving one (the wider), then correct both.
        let predicted = [0, 1].map(|j| mixed[j].predict(dt, self.accel_sigma[j]));
        let moving = predicted[1];
        let gate_var = moving.pp + r;
        if (measured - moving.position).length_squared() > Self::GATE_SIGMA.powi(2) * 3.0 * gate_var
        {
            self.rejected_in_row += 1;
            if self.rejected_in_row >= Self::RESTART_AFTER {
                self.restart(seen_at, measured, r);
            }
            return;
        }
        self.rejected_in_row = 0;
        let mut log_likelihood = [0.0f32; 2];
        let mut corrected = predicted;
        for j in 0..2 {
            let (model, ll) = predicted[j].correct(measured, r);
            corrected[j] = model;
            log_likelihood[j] = ll;
        }
        let best = log_likelihood[0].max(log_likelihood[1]);
        let unnormalised = [0, 1].map(|j| prior[j] * (log_likelihood[j] - best).exp());
        let total = unnormalised[0] + unnormalised[1];
        if total > 0.0 && total.is_finite() {
            // Neither model is ever ruled out for good.
            self.weights = unnormalised.map(|u| (u / total).clamp(1e-4, 1.0 - 1e-4));
        }
        self.models = Some(corrected);
        self.t = seen_at;
    }

    fn restart(&mut self, t: f64, position: Vec3, r: f32) {
        self.rejected_in_row = 0;
        let model = Model {
            position,
            velocity: Vec3::ZERO,
            pp: r,
            pv: 0.0,
            vv: Self::INITIAL_VV,
        };
        self.models = Some([model; 2]);
        self.weights = [0.5, 0.5];
        self.t = t;
    }

    /// The shoulder at session time `t`: the track carried forward at its velocity (at most
    /// [`ShoulderTracker::MAX_EXTRAPOLATION_S`] past its last measurement). `None` before any.
    pub fn at(&self, t: f64) -> Option<Vec3> {
        let models = self.models?;
        let ahead = (t - self.t).clamp(0.0, Self::MAX_EXTRAPOLATION_S) as f32;
        let at = |m: &Model| m.position + m.velocity * ahead;
        Some(at(&models[0]) * self.weights[0] + at(&models[1]) * self.weights[1])
    }

    /// The estimated velocity, m/s. `None` before any measurement.
    pub fn velocity(&self) -> Option<Vec3> {
        let m = self.models?;
        Some(m[0].velocity * self.weights[0] + m[1].velocity * self.weights[1])
    }

    /// The probability that the trunk is moving (the moving model's weight), 0 to 1.
    pub fn moving_probability(&self) -> f32 {
        self.weights[1]
    }
}

impl Model {
    fn predict(&self, dt: f32, accel_sigma: f32) -> Model {
        let q = accel_sigma * accel_sigma;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        Model {
            position: self.position + self.velocity * dt,
            velocity: self.velocity,
            pp: self.pp + 2.0 * dt * self.pv + dt2 * self.vv + q * dt4 / 4.0,
            pv: self.pv + dt * self.vv + q * dt3 / 2.0,
            vv: self.vv + q * dt2,
        }
    }

    /// The corrected model and the measurement's log-likelihood under it (less a constant).
    fn correct(&self, measured: Vec3, r: f32) -> (Model, f32) {
        let innovation = measured - self.position;
        let s = self.pp + r;
        let (kp, kv) = (self.pp / s, self.pv / s);
        let log_likelihood = -1.5 * s.ln() - innovation.length_squared() / (2.0 * s);
        (
            Model {
                position: self.position + innovation * kp,
                velocity: self.velocity + innovation * kv,
                pp: (1.0 - kp) * self.pp,
                pv: (1.0 - kp) * self.pv,
                vv: self.vv - kv * self.pv,
            },
            log_likelihood,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_shoulder_is_smoothed_and_stays_put() {
        let mut s = ShoulderTracker::new(0.3, 6.0);
        let mut noise = 0.37f32;
        for k in 0..300 {
            // Deterministic ±5 mm noise.
            noise = (noise * 3.9 * (1.0 - noise)).clamp(0.01, 0.99);
            let z = Vec3::new(0.2, 0.4, 2.0) + Vec3::splat((noise - 0.5) * 0.01);
            s.update(k as f64 / 30.0, z, 0.005);
        }
        let p = s.at(10.0).unwrap();
        assert!(p.distance(Vec3::new(0.2, 0.4, 2.0)) < 0.004, "{p}");
    }

    #[test]
    fn a_moving_shoulder_is_brought_to_the_present() {
        let mut s = ShoulderTracker::new(0.3, 6.0);
        let truth = |t: f64| Vec3::new((0.8 * (2.0 * t).sin()) as f32 * 0.4, 0.4, 2.0);
        let latency = 0.06;
        let (mut lagged, mut tracked) = (0.0f32, 0.0f32);
        for k in 0..300 {
            let t = k as f64 / 30.0;
            s.update(t - latency, truth(t - latency), 0.003);
            if k > 60 {
                tracked += s.at(t).unwrap().distance(truth(t));
                lagged += truth(t - latency).distance(truth(t));
            }
        }
        // The raw delayed shoulder is 2.4 cm behind on average; the track a third of that.
        assert!(
            lagged / 239.0 > 0.02 && tracked < 0.35 * lagged,
            "lagged {lagged}, tracked {tracked}"
        );
    }

    #[test]
    fn a_glitch_is_dropped_and_a_real_jump_is_followed() {
        let mut s = ShoulderTracker::new(0.3, 6.0);
        let frame = |k: u32| f64::from(k) / 30.0;
        for k in 0..60 {
            s.update(frame(k), Vec3::new(0.0, 0.4, 2.0), 0.005);
        }
        // One frame 30 cm off, then back.
        s.update(frame(60), Vec3::new(0.3, 0.4, 2.0), 0.005);
        for k in 61..70 {
            s.update(frame(k), Vec3::new(0.0, 0.4, 2.0), 0.005);
            let x = s.at(frame(k)).unwrap().x;
            assert!(
                x.abs() < 0.01,
                "the glitch moved the track to {x} at frame {k}"
            );
        }
        // The user really moved 30 cm: followed within a second.
        for k in 70..100 {
            s.update(frame(k), Vec3::new(0.3, 0.4, 2.0), 0.005);
        }
        let x = s.at(frame(99)).unwrap().x;
        assert!((x - 0.3).abs() < 0.01, "{x}");
        s.update(5.0, Vec3::splat(f32::NAN), 0.005);
        s.update(1.0, Vec3::ZERO, 0.005);
        assert!(s.at(6.0).unwrap().is_finite());
        assert!(
            (s.at(frame(99)).unwrap().x - 0.3).abs() < 0.01,
            "old and NaN samples ignored"
        );
    }
}
