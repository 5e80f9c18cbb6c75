//! Kinect's latency, estimated from the data (ours).
//!
//! A skeleton frame shows the body as it was some tens of milliseconds before the frame's
//! timestamp; how long depends on the camera, its driver and the bridge that forwards it, so the
//! method is not told: it finds out. The IMUs see every bone's direction with no delay worth
//! speaking of, and Kinect sees the same bones late. The tracker compares how far each bone
//! turned over the last 0.1 s as Kinect saw it (unfiltered) with how far it turned in the IMU's
//! history `L` earlier, for each candidate latency `L` on a grid; comparing turns rather than
//! directions cancels what is constant (a heading or strap error, Kinect's slow wander). For each
//! candidate the estimator keeps a running cost: those squared differences, weighted by how much
//! the bone was moving (a still bone says nothing about delay) and forgotten with a time constant.
//! The estimate follows the cost's minimum, refined between grid points by a parabola through its
//! neighbours, so it lies between 0 and 240 ms.

/// Spacing of the candidate latencies, s.
pub const STEP_S: f64 = 0.02;
/// Number of candidates: 0, 20, …, 240 ms.
pub const CANDIDATES: usize = 13;

/// Running estimate of the camera's latency.
///
/// ```
/// use limbfuse::fusion::latency::{CANDIDATES, LatencyEstimator, STEP_S};
///
/// let mut latency = LatencyEstimator::new(0.06);
/// assert_eq!(latency.estimate_s(), 0.06); // the prior, before any motion
/// // A bone swinging as sin(3t), seen by the camera 100 ms late.
/// for k in 0..300 {
///     let t = k as f64 / 30.0;
///     let seen = (3.0 * (t - 0.1)).sin() as f32;
///     let errors: [f32; CANDIDATES] = std::array::from_fn(|i| {
///         let imu = (3.0 * (t - i as f64 * STEP_S)).sin() as f32;
///         (imu - seen).powi(2)
///     });
///     let motion = ((3.0 * t).sin() - (3.0 * (t - 0.24)).sin()).powi(2) as f32;
///     latency.add(&errors, motion, 1.0 / 30.0);
/// }
/// assert!((latency.estimate_s() - 0.1).abs() < 0.005, "{}", latency.estimate_s());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyEstimator {
    prior_s: f64,
    cost: [f32; CANDIDATES],
    evidence: f32,
    estimate_s: Option<f64>,
}

impl LatencyEstimator {
    /// Time constant of the forgetting, s.
    pub const FORGET_TAU_S: f64 = 30.0;
    /// Motion-weighted evidence needed before the estimate replaces the prior.
    pub const MIN_EVIDENCE: f32 = 2.0;
    /// Time constant with which the estimate follows the cost's minimum, s.
    pub const SMOOTHING_TAU_S: f64 = 3.0;

    /// An estimator that reports `prior_s` until the data has spoken.
    pub fn new(prior_s: f64) -> LatencyEstimator {
        LatencyEstimator {
            prior_s,
            cost: [0.0; CANDIDATES],
            evidence: 0.0,
            estimate_s: None,
        }
    }

    /// The latency of candidate `i`, s.
    pub fn candidate_s(i: usize) -> f64 {
        i as f64 * STEP_S
    }

    /// Takes one comparison: `errors[i]` is the squared difference between what Kinect saw and
    /// what the IMU saw at candidate latency `i`; `motion` how far the bone moved (its weight);
    /// `dt` the time since the last comparison, s.
    pub fn add(&mut self, errors: &[f32; CANDIDATES], motion: f32, dt: f64) {
        if !(motion.is_finite() && motion > 0.0) || errors.iter().any(|e| !e.is_finite()) {
            return;
        }
        let keep = (-dt.max(0.0) / Self::FORGET_TAU_S).exp() as f32;
        for (cost, error) in self.cost.iter_mut().zip(errors) {
            *cost = *cost * keep + motion * error;
        }
        self.evidence = self.evidence * keep + motion;
        if self.evidence >= Self::MIN_EVIDENCE {
            // The cost's minimum, followed smoothly: one unlucky stretch of motion does not move
            // the latency every other stage leans on.
            let minimum = self.minimum();
            let k = (dt.max(0.0) / Self::SMOOTHING_TAU_S).min(1.0);
            self.estimate_s = Some(self.estimate_s.map_or(minimum, |e| e + (minimum - e) * k));
        }
    }

    fn minimum(&self) -> f64 {
        let (best, _) =
            self.cost
                .iter()
                .enumerate()
                .fold(
                    (0, f32::INFINITY),
                    |(bi, bc), (i, &c)| {
                        if c < bc { (i, c) } else { (bi, bc) }
                    },
                );
        let mut at = best as f64;
        if best > 0 && best + 1 < CANDIDATES {
            let (a, b, c) = (self.cost[best - 1], self.cost[best], self.cost[best + 1]);
            let curvature = a - 2.0 * b + c;
            if curvature > 0.0 {
                at += f64::from((0.5 * (a - c) / curvature).clamp(-0.5, 0.5));
            }
        }
        at * STEP_S
    }

    /// The latency estimate, s: the prior until enough motion has been seen.
    pub fn estimate_s(&self) -> f64 {
        self.estimate_s.unwrap_or(self.prior_s)
    }

    /// Whether the estimate comes from the data (not the prior).
    pub fn is_estimated(&self) -> bool {
        self.estimate_s.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(latency: f64) -> LatencyEstimator {
        let mut est = LatencyEstimator::new(0.06);
        for k in 0..900 {
            let t = k as f64 / 30.0;
            // Bursts of motion with near-rests between them, and a constant offset (a heading
            // error).
            let bone =
                |t: f64| (2.5 * t).sin() * (0.5 - 0.5 * (std::f64::consts::TAU * t / 6.0).cos());
            // As the tracker compares them: how far the bone turned over 0.1 s, as the camera
            // saw it (with a constant offset, which cancels) and as the IMU did at each lag.
            let seen = |t: f64| bone(t - latency) as f32 + 0.05;
            let turned = seen(t) - seen(t - 0.1);
            let errors = std::array::from_fn(|i| {
                let lag = LatencyEstimator::candidate_s(i);
                ((bone(t - lag) - bone(t - 0.1 - lag)) as f32 - turned).powi(2)
            });
            let motion = (bone(t) - bone(t - 0.1)).powi(2) as f32;
            est.add(&errors, motion, 1.0 / 30.0);
        }
        est
    }

    #[test]
    fn finds_latencies_on_and_between_the_grid() {
        for latency in [0.03, 0.06, 0.12, 0.17] {
            let est = run(latency);
            assert!(est.is_estimated());
            assert!(
                (est.estimate_s() - latency).abs() < 0.008,
                "{latency}: {}",
                est.estimate_s()
            );
        }
    }

    #[test]
    fn keeps_the_prior_without_motion() {
        let mut est = LatencyEstimator::new(0.08);
        for _ in 0..1000 {
            est.add(&[0.01; CANDIDATES], 0.0, 1.0 / 30.0);
        }
        assert_eq!(est.estimate_s(), 0.08);
        est.add(&[f32::NAN; CANDIDATES], 1.0, 1.0 / 30.0);
        assert!(!est.is_estimated());
    }
}
