//! Polynomials and their least-squares fit on the normal equations `XᵀX A = XᵀY` [eq. 2].
//!
//! The paper fits both of its sensor models this way: the Kinect depth error against distance
//! (degree 3, §2) and the accelerometer gain against temperature (§3, §4.2).

use std::fmt;

/// The value at `x` of the polynomial with `coefficients` in ascending powers (Horner's scheme).
pub fn horner(coefficients: &[f64], x: f64) -> f64 {
    coefficients.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// The polynomial and its derivative at `x` in one Horner pass: `(p(x), p'(x))`.
///
/// ```
/// use limbfuse::polynomial::horner_with_derivative;
///
/// // p(x) = 1 + 2x + 3x², p(2) = 17, p'(2) = 2 + 6·2 = 14
/// assert_eq!(horner_with_derivative(&[1.0, 2.0, 3.0], 2.0), (17.0, 14.0));
/// ```
pub fn horner_with_derivative(coefficients: &[f64], x: f64) -> (f64, f64) {
    coefficients
        .iter()
        .rev()
        .fold((0.0, 0.0), |(p, dp), &c| (p * x + c, dp * x + p))
}

/// A polynomial `a0 + a1 x + a2 x² + …`, coefficients in ascending powers.
///
/// ```
/// use limbfuse::polynomial::Polynomial;
///
/// let g = Polynomial::new(vec![-0.25, 0.27, -0.11, 0.02]); // the paper's depth error model
/// assert!((g.eval(2.0) - 0.01).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Polynomial {
    coefficients: Vec<f64>,
}

impl Polynomial {
    /// The polynomial with these coefficients, `coefficients[k]` multiplying `x^k`.
    pub fn new(coefficients: Vec<f64>) -> Polynomial {
        Polynomial { coefficients }
    }

    /// The coefficients in ascending powers.
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The value at `x` (Horner's scheme).
    pub fn eval(&self, x: f64) -> f64 {
        horner(&self.coefficients, x)
    }

    /// The polynomial with every coefficient negated: the correction that undoes an error model.
    pub fn negated(&self) -> Polynomial {
        Polynomial::new(self.coefficients.iter().map(|c| -c).collect())
    }

    /// Fits a polynomial of `degree` to the points `(xs[i], ys[i])` by least squares [eq. 2].
    ///
    /// Builds `XᵀX` and `XᵀY` from the Vandermonde matrix `X`, scales them so that `XᵀX` has a
    /// unit diagonal (which keeps cubic fits over metres or degrees well conditioned), and
    /// solves by Cholesky decomposition.
    ///
    /// # Errors
    ///
    /// [`FitError::LengthMismatch`] when `xs` and `ys` differ in length,
    /// [`FitError::NonFinite`] for a NaN or infinite point,
    /// [`FitError::TooFewSamples`] with fewer points than coefficients, and
    /// [`FitError::Singular`] when the points cannot determine the coefficients (for example
    /// every `x` the same).
    ///
    /// ```
    /// use limbfuse::polynomial::Polynomial;
    ///
    /// let xs = [0.0, 1.0, 2.0, 3.0];
    /// let ys = [1.0, 3.0, 5.0, 7.0];
    /// let fit = Polynomial::fit(&xs, &ys, 1)?;
    /// assert!((fit.polynomial.coefficients()[1] - 2.0).abs() < 1e-12);
    /// # Ok::<(), limbfuse::polynomial::FitError>(())
    /// ```
    pub fn fit(xs: &[f64], ys: &[f64], degree: usize) -> Result<PolynomialFit, FitError> {
        if xs.len() != ys.len() {
            return Err(FitError::LengthMismatch {
                xs: xs.len(),
                ys: ys.len(),
            });
        }
        if let Some(index) = xs
            .iter()
            .zip(ys)
            .position(|(x, y)| !x.is_finite() || !y.is_finite())
        {
            return Err(FitError::NonFinite { index });
        }
        let n = degree + 1;
        if xs.len() < n {
            return Err(FitError::TooFewSamples {
                needed: n,
                got: xs.len(),
            });
        }

        // Normal equations: (XᵀX)_jk = Σ x^(j+k), (XᵀY)_j = Σ x^j y.
        let mut xtx = vec![0.0; n * n];
        let mut xty = vec![0.0; n];
        let mut powers = vec![0.0; 2 * n - 1];
        for (&x, &y) in xs.iter().zip(ys) {
            let mut p = 1.0;
            for power in powers.iter_mut() {
                *power = p;
                p *= x;
            }
            for j in 0..n {
                xty[j] += powers[j] * y;
                for k in 0..n {
                    xtx[j * n + k] += powers[j + k];
                }
            }
        }

        // Jacobi scaling: solve (D⁻¹ XᵀX D⁻¹)(D A) = D⁻¹ XᵀY with D = sqrt(diag XᵀX).
        let scale: Vec<f64> = (0..n).map(|j| xtx[j * n + j].sqrt()).collect();
        if scale.iter().any(|&s| s == 0.0 || !s.is_finite()) {
            return Err(FitError::Singular);
        }
        for j in 0..n {
            xty[j] /= scale[j];
            for k in 0..n {
                xtx[j * n + k] /= scale[j] * scale[k];
            }
        }
        let scaled = cholesky_solve(&mut xtx, &mut xty, n).ok_or(FitError::Singular)?;
        let coefficients: Vec<f64> = scaled.iter().zip(&scale).map(|(a, s)| a / s).collect();
        let polynomial = Polynomial::new(coefficients);

        let sum_sq: f64 = xs
            .iter()
            .zip(ys)
            .map(|(&x, &y)| (polynomial.eval(x) - y).powi(2))
            .sum();
        Ok(PolynomialFit {
            polynomial,
            rms_residual: (sum_sq / xs.len() as f64).sqrt(),
            samples: xs.len(),
        })
    }
}

/// Solves `M a = b` in place for a symmetric positive-definite `M` (row-major, `n × n`).
///
/// Returns `None` when a pivot is not clearly positive: the system is singular or nearly so.
fn cholesky_solve(m: &mut [f64], b: &mut [f64], n: usize) -> Option<Vec<f64>> {
    // After Jacobi scaling the diagonal is 1, so an absolute threshold is a relative one.
    const MIN_PIVOT: f64 = 1e-12;
    // Lower-triangular L with M = L Lᵀ, stored over M's lower triangle.
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if !(d > MIN_PIVOT) {
            return None;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in (j + 1)..n {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = s / d;
        }
    }
    // Forward substitution L y = b, then back substitution Lᵀ a = y.
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= m[i * n + k] * b[k];
        }
        b[i] = s / m[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= m[k * n + i] * b[k];
        }
        b[i] = s / m[i * n + i];
    }
    Some(b.to_vec())
}

/// The result of [`Polynomial::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct PolynomialFit {
    /// The fitted polynomial.
    pub polynomial: Polynomial,
    /// Root mean square of `p(x_i) − y_i` over the samples, in the units of `y`.
    pub rms_residual: f64,
    /// How many samples the fit used.
    pub samples: usize,
}

/// Why a polynomial could not be fitted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FitError {
    /// `xs` and `ys` have different lengths.
    LengthMismatch {
        /// Length of `xs`.
        xs: usize,
        /// Length of `ys`.
        ys: usize,
    },
    /// The sample at `index` (0-based) holds a NaN or an infinity.
    NonFinite {
        /// Index of the offending sample.
        index: usize,
    },
    /// Fewer samples than coefficients.
    TooFewSamples {
        /// Coefficients to determine (degree + 1).
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// The samples cannot determine the coefficients (too few distinct `x`).
    Singular,
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FitError::LengthMismatch { xs, ys } => {
                write!(f, "{xs} x values but {ys} y values")
            }
            FitError::NonFinite { index } => {
                write!(f, "sample {index} is not a finite number")
            }
            FitError::TooFewSamples { needed, got } => write!(
                f,
                "{got} samples cannot determine {needed} coefficients; give at least {needed}"
            ),
            FitError::Singular => write!(
                f,
                "the samples cannot determine the coefficients (too few distinct x values)"
            ),
        }
    }
}

impl std::error::Error for FitError {}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small deterministic generator for test noise (SplitMix64 and Box–Muller).
    pub(crate) struct TestNoise(u64);

    impl TestNoise {
        pub(crate) fn new(seed: u64) -> TestNoise {
            TestNoise(seed)
        }

        pub(crate) fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        }

        pub(crate) fn gaussian(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
    }

    #[test]
    fn horner_matches_the_paper_polynomial_by_hand() {
        let g = Polynomial::new(vec![-0.25, 0.27, -0.11, 0.02]);
        // g(2) = -0.25 + 0.54 - 0.44 + 0.16
        assert!((g.eval(2.0) - 0.01).abs() < 1e-12);
        // g(4) = -0.25 + 1.08 - 1.76 + 1.28
        assert!((g.eval(4.0) - 0.35).abs() < 1e-12);
        assert!((g.negated().eval(4.0) + 0.35).abs() < 1e-12);
    }

    #[test]
    fn exact_cubic_is_recovered() {
        let truth = Polynomial::new(vec![-0.25, 0.27, -0.11, 0.02]);
        let xs: Vec<f64> = (0..30).map(|i| 0.8 + 0.11 * i as f64).collect();
        let ys: Vec<f64> = xs.iter().map(|&x| truth.eval(x)).collect();
        let fit = Polynomial::fit(&xs, &ys, 3).unwrap();
        for (a, b) in fit
            .polynomial
            .coefficients()
            .iter()
            .zip(truth.coefficients())
        {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        assert!(fit.rms_residual < 1e-12);
        assert_eq!(fit.samples, 30);
    }

    #[test]
    fn noisy_cubic_is_recovered_within_its_noise() {
        let truth = Polynomial::new(vec![-0.25, 0.27, -0.11, 0.02]);
        let mut noise = TestNoise::new(42);
        let xs: Vec<f64> = (0..2000).map(|_| 0.8 + 3.2 * noise.uniform()).collect();
        let ys: Vec<f64> = xs
            .iter()
            .map(|&x| truth.eval(x) + 0.005 * noise.gaussian())
            .collect();
        let fit = Polynomial::fit(&xs, &ys, 3).unwrap();
        // The fitted curve stays within a few millimetres of the true one over the whole range.
        for i in 0..=32 {
            let x = 0.8 + 0.1 * i as f64;
            assert!(
                (fit.polynomial.eval(x) - truth.eval(x)).abs() < 0.002,
                "at {x}"
            );
        }
        assert!((fit.rms_residual - 0.005).abs() < 0.0005);
    }

    #[test]
    fn higher_degrees_work() {
        let truth = Polynomial::new(vec![1.0, -2.0, 0.5, 0.25, -0.125, 0.0625]);
        let xs: Vec<f64> = (0..50).map(|i| -2.0 + 0.08 * i as f64).collect();
        let ys: Vec<f64> = xs.iter().map(|&x| truth.eval(x)).collect();
        let fit = Polynomial::fit(&xs, &ys, 5).unwrap();
        for (a, b) in fit
            .polynomial
            .coefficients()
            .iter()
            .zip(truth.coefficients())
        {
            assert!((a - b).abs() < 1e-7, "{a} vs {b}");
        }
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let err = Polynomial::fit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 3).unwrap_err();
        assert_eq!(err, FitError::TooFewSamples { needed: 4, got: 3 });
        assert!(err.to_string().contains("at least 4"));
    }

    #[test]
    fn singular_systems_are_rejected() {
        // Four samples, one distinct x: a cubic is undetermined.
        let err = Polynomial::fit(&[2.0; 4], &[1.0, 1.1, 0.9, 1.0], 3).unwrap_err();
        assert_eq!(err, FitError::Singular);
        // Two distinct x values cannot fix a parabola either.
        let err = Polynomial::fit(&[1.0, 1.0, 2.0, 2.0], &[0.0, 0.0, 1.0, 1.0], 2).unwrap_err();
        assert_eq!(err, FitError::Singular);
        // All zero x: the scaling itself detects it.
        let err = Polynomial::fit(&[0.0; 5], &[1.0; 5], 1).unwrap_err();
        assert_eq!(err, FitError::Singular);
    }

    #[test]
    fn bad_input_is_rejected() {
        assert_eq!(
            Polynomial::fit(&[1.0, f64::NAN], &[1.0, 2.0], 1).unwrap_err(),
            FitError::NonFinite { index: 1 }
        );
        assert_eq!(
            Polynomial::fit(&[1.0, 2.0], &[1.0], 1).unwrap_err(),
            FitError::LengthMismatch { xs: 2, ys: 1 }
        );
    }
}
