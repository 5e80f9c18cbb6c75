//! The simulator's random numbers: xoshiro256** seeded through SplitMix64, Gaussian by Box–Muller.
//!
//! Written out here rather than taken from a crate so that a seed gives the same session, bit for
//! bit, on every platform and with every future version of the dependencies.

/// A seeded random number generator.
#[derive(Debug, Clone)]
pub struct SimRng {
    state: [u64; 4],
    spare_gaussian: Option<f64>,
}

impl SimRng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> SimRng {
        let mut sm = seed;
        let mut next = || {
            sm = sm.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = sm;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        SimRng {
            state: [next(), next(), next(), next()],
            spare_gaussian: None,
        }
    }

    /// An independent generator derived from this one's seed and a stream number, so that adding
    /// a device does not change the noise of the others.
    pub fn stream(seed: u64, stream: u64) -> SimRng {
        SimRng::new(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03).rotate_left(17))
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    pub fn gaussian(&mut self) -> f64 {
        if let Some(g) = self.spare_gaussian.take() {
            return g;
        }
        let u1 = self.uniform().max(f64::MIN_POSITIVE);
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare_gaussian = Some(r * s);
        r * c
    }

    /// A 3D vector of independent normals with standard deviation `sigma`.
    pub fn gaussian3(&mut self, sigma: f64) -> glam::DVec3 {
        glam::DVec3::new(self.gaussian(), self.gaussian(), self.gaussian()) * sigma
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers() {
        let a: Vec<f64> = (0..5)
            .scan(SimRng::new(9), |r, _| Some(r.gaussian()))
            .collect();
        let b: Vec<f64> = (0..5)
            .scan(SimRng::new(9), |r, _| Some(r.gaussian()))
            .collect();
        assert_eq!(a, b);
        let c: Vec<f64> = (0..5)
            .scan(SimRng::new(10), |r, _| Some(r.gaussian()))
            .collect();
        assert_ne!(a, c);
    }

    #[test]
    fn moments_are_right() {
        let mut r = SimRng::new(1);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| r.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        let u: f64 = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        assert!((u - 0.5).abs() < 0.005);
    }
}
