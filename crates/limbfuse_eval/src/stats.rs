//! The statistics the evaluations report: a running mean and standard deviation, the mean and
//! RMS of a slice, and a relative change.
//!
//! Each is computed exactly as the command line always computed it (the same operations in the
//! same order), so its printed figures do not move by a last digit.

/// Mean and sample standard deviation of values added one at a time, without keeping them.
///
/// ```
/// use limbfuse_eval::stats::RunningStats;
///
/// let mut s = RunningStats::default();
/// assert!(s.mean().is_nan()); // no value yet: no figure, rather than a zero that reads as perfect
/// s.add(0.5);
/// assert_eq!((s.mean(), s.count()), (0.5, 1));
/// assert!(s.std().is_nan()); // one value has no spread to estimate
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningStats {
    sum: f64,
    sum_sq: f64,
    n: u64,
}

impl RunningStats {
    /// Adds one value.
    pub fn add(&mut self, v: f64) {
        self.sum += v;
        self.sum_sq += v * v;
        self.n += 1;
    }

    /// How many values were added.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The mean, NaN without values.
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }

    /// The sample standard deviation (divided by n − 1), NaN with fewer than two values.
    pub fn std(&self) -> f64 {
        if self.n < 2 {
            return f64::NAN;
        }
        let m = self.mean();
        // The variance from the sums can come out a hair below zero for equal values.
        ((self.sum_sq / self.n as f64 - m * m).max(0.0) * self.n as f64 / (self.n - 1) as f64)
            .sqrt()
    }
}

/// The mean of `values`; 0 for none (the sum over at least one).
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// Mean and root mean square of a set of values (the KERAAL evaluation's angles, degrees).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MeanRms {
    /// The mean.
    pub mean: f64,
    /// The root mean square.
    pub rms: f64,
}

impl MeanRms {
    /// The mean and RMS of `values`; both 0 for none.
    pub fn of(values: &[f64]) -> MeanRms {
        let n = values.len().max(1) as f64;
        MeanRms {
            mean: values.iter().sum::<f64>() / n,
            rms: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        }
    }
}

/// `value` against `baseline`, percent (`+10.0` is 10 % more); `None` unless the baseline is
/// positive, where a percentage would mean nothing.
pub fn percent_change(value: f64, baseline: f64) -> Option<f64> {
    (baseline > 0.0).then(|| 100.0 * (value - baseline) / baseline)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_give_the_sample_mean_and_std_of_known_data() {
        let data = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let mut s = RunningStats::default();
        for v in data {
            s.add(v);
        }
        assert_eq!(s.count(), 8);
        assert_eq!(s.mean(), 5.0);
        // Σ(x − 5)² = 32, over n − 1 = 7.
        assert!(
            (s.std() - (32.0f64 / 7.0).sqrt()).abs() < 1e-12,
            "{}",
            s.std()
        );
    }

    #[test]
    fn equal_values_have_no_spread_and_too_few_have_no_figure() {
        let mut s = RunningStats::default();
        assert!(s.mean().is_nan() && s.std().is_nan());
        for _ in 0..1000 {
            s.add(0.1);
        }
        assert!(s.std() >= 0.0 && s.std() < 1e-6, "{}", s.std());
        let mut one = RunningStats::default();
        one.add(3.0);
        assert!(one.std().is_nan());
    }

    #[test]
    fn mean_and_rms_of_known_data() {
        let m = MeanRms::of(&[3.0, -4.0, 3.0, -4.0]);
        assert_eq!(m.mean, -0.5);
        assert!((m.rms - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(
            MeanRms::of(&[]),
            MeanRms {
                mean: 0.0,
                rms: 0.0
            }
        );
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
        assert_eq!(mean(&[]), 0.0);
    }

    #[test]
    fn percent_change_needs_a_positive_baseline() {
        assert_eq!(percent_change(0.026, 0.026), Some(0.0));
        let c = percent_change(0.032, 0.036).unwrap();
        assert!((c + 11.111).abs() < 1e-3, "{c}");
        assert_eq!(percent_change(1.0, 0.0), None);
        assert_eq!(percent_change(1.0, f64::NAN), None);
    }
}
