//! VQF, the versatile quaternion-based orientation filter of D. Laidig and T. Seel
//! (*Information Fusion* 91, 2023), 6D form (gyroscope + accelerometer), with its rest and
//! motion gyroscope-bias estimation. Ours beside the paper's Madgwick [§4.2]: it is the limbfuse
//! method's orientation filter.
//!
//! VQF splits the orientation into a strapdown part and an inclination correction:
//!
//! ```text
//! q_gyr ← q_gyr ⊗ exp(½ (ω − b̂) Δt)                    gyroscope strapdown, almost-inertial frame I
//! a_I    = q_gyr ⊗ a ⊗ q_gyr*,  ā_I = LP_τacc(a_I)      accelerometer low-passed *in I*, τ_acc = 3 s
//! q_acc ← δ(q_acc ā_I q_acc*) ⊗ q_acc                  rotate the filtered "up" onto earth's +z
//! q      = q_acc ⊗ q_gyr                                sensor to earth
//! ```
//!
//! Low-passing in the almost-inertial frame is what makes it robust to fast translation and
//! vibration (where Madgwick's per-sample correction follows the disturbance). The gyroscope
//! bias `b̂` is a small Kalman filter: at rest (gyroscope and accelerometer steady for 1.5 s) it
//! measures the bias directly; in motion the horizontal part of the inclination correction is
//! read as bias, the vertical part being unobservable and forgotten slowly.
//!
//! This is a port of the authors' C++ reference (`vqf.cpp`, MIT), single precision with the
//! filter states in double as its `VQF_SINGLE_PRECISION` build keeps them. It matches the
//! reference's 6D output on its test recording sample by sample (`tests/vqf_reference.rs`).
//! One addition: above [`VqfConfig::max_correction_rate_hz`] the accelerometer step runs on the
//! mean of several samples (each rotated into `I` first, so nothing is lost but aliasing), which
//! keeps a 1 kHz IMU cheap.

use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// Parameters of [`Vqf`]; the defaults are the reference implementation's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VqfConfig {
    /// Time constant of the accelerometer low-pass in the almost-inertial frame, s.
    pub tau_acc_s: f32,
    /// Estimate the gyroscope bias during motion (from the inclination correction).
    pub motion_bias_estimation: bool,
    /// Estimate the gyroscope bias at rest.
    pub rest_bias_estimation: bool,
    /// Standard deviation of the initial bias estimate, °/s.
    pub bias_sigma_init_deg_s: f32,
    /// Time in which the bias uncertainty grows from 0 to 0.1 °/s, s.
    pub bias_forgetting_time_s: f32,
    /// Largest bias estimated, °/s (also clips each bias measurement).
    pub bias_clip_deg_s: f32,
    /// Standard deviation of a motion bias measurement, °/s.
    pub bias_sigma_motion_deg_s: f32,
    /// How much slower the vertical bias (unobservable in motion) is forgotten, (0, 1].
    pub bias_vertical_forgetting_factor: f32,
    /// Standard deviation of a rest bias measurement, °/s.
    pub bias_sigma_rest_deg_s: f32,
    /// Steady this long counts as rest, s.
    pub rest_min_s: f32,
    /// Time constant of the rest detector's low-pass, s.
    pub rest_filter_tau_s: f32,
    /// Largest gyroscope deviation from its low-pass at rest, °/s.
    pub rest_threshold_gyro_deg_s: f32,
    /// Largest accelerometer deviation from its low-pass at rest, m/s².
    pub rest_threshold_accel_m_s2: f32,
    /// The accelerometer step runs at most this often, Hz; faster samples are averaged first.
    /// The reference runs it every sample (its recordings are ≤ 300 Hz: identical there).
    pub max_correction_rate_hz: f32,
}

impl Default for VqfConfig {
    fn default() -> Self {
        VqfConfig {
            tau_acc_s: 3.0,
            motion_bias_estimation: true,
            rest_bias_estimation: true,
            bias_sigma_init_deg_s: 0.5,
            bias_forgetting_time_s: 100.0,
            bias_clip_deg_s: 2.0,
            bias_sigma_motion_deg_s: 0.1,
            bias_vertical_forgetting_factor: 0.0001,
            bias_sigma_rest_deg_s: 0.03,
            rest_min_s: 1.5,
            rest_filter_tau_s: 0.5,
            rest_threshold_gyro_deg_s: 2.0,
            rest_threshold_accel_m_s2: 0.5,
            max_correction_rate_hz: 50.0,
        }
    }
}

impl VqfConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        let positive = [
            (self.tau_acc_s, "tau_acc_s"),
            (self.bias_sigma_init_deg_s, "bias_sigma_init_deg_s"),
            (self.bias_forgetting_time_s, "bias_forgetting_time_s"),
            (self.bias_clip_deg_s, "bias_clip_deg_s"),
            (self.bias_sigma_motion_deg_s, "bias_sigma_motion_deg_s"),
            (self.bias_sigma_rest_deg_s, "bias_sigma_rest_deg_s"),
            (self.rest_min_s, "rest_min_s"),
            (self.rest_filter_tau_s, "rest_filter_tau_s"),
            (self.rest_threshold_gyro_deg_s, "rest_threshold_gyro_deg_s"),
            (self.rest_threshold_accel_m_s2, "rest_threshold_accel_m_s2"),
            (self.max_correction_rate_hz, "max_correction_rate_hz"),
        ];
        for (value, name) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Some((name, "must be a finite number above 0"));
            }
        }
        if !(self.bias_vertical_forgetting_factor > 0.0
            && self.bias_vertical_forgetting_factor <= 1.0)
        {
            return Some(("bias_vertical_forgetting_factor", "must be in (0, 1]"));
        }
        None
    }
}

/// Coefficients of a second-order Butterworth low-pass (`a0 = 1`).
#[derive(Debug, Clone, Copy, Default)]
struct Butterworth {
    b: [f64; 3],
    a: [f64; 2],
}

impl Butterworth {
    /// Cut-off chosen so that the step response's non-oscillating part has time constant `tau`.
    fn new(tau: f64, ts: f64) -> Butterworth {
        let fc = (std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI)) / tau;
        let c = (std::f64::consts::PI * fc * ts).tan();
        let d = c * c + std::f64::consts::SQRT_2 * c + 1.0;
        let b0 = c * c / d;
        Butterworth {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (c * c - 1.0) / d,
                (1.0 - std::f64::consts::SQRT_2 * c + c * c) / d,
            ],
        }
    }
}

/// `N` channels of one low-pass. The first `tau` seconds are averaged, and the filter then starts
/// in steady state at that mean, so that it does not hang on the first sample.
#[derive(Debug, Clone, Copy)]
struct LowPass<const N: usize> {
    state: [[f64; 2]; N],
    warm_up: Option<(u32, [f64; N])>,
}

impl<const N: usize> LowPass<N> {
    fn new() -> Self {
        LowPass {
            state: [[0.0; 2]; N],
            warm_up: Some((0, [0.0; N])),
        }
    }

    /// Whether it has seen no sample yet.
    fn is_empty(&self) -> bool {
        matches!(self.warm_up, Some((0, _)))
    }

    fn update(&mut self, x: [f64; N], filter: &Butterworth, tau: f64, ts: f64) -> [f64; N] {
        let mut out = [0.0; N];
        if let Some((count, sum)) = &mut self.warm_up {
            *count += 1;
            for i in 0..N {
                sum[i] += x[i];
                out[i] = sum[i] / f64::from(*count);
            }
            if f64::from(*count) * ts >= tau {
                // Steady state for a constant input (scipy's `lfilter_zi`).
                for (state, y) in self.state.iter_mut().zip(out) {
                    *state = [y * (1.0 - filter.b[0]), y * (filter.b[2] - filter.a[1])];
                }
                self.warm_up = None;
            }
            return out;
        }
        // Direct form II transposed.
        let Butterworth { b, a } = filter;
        for ((s, x), y) in self.state.iter_mut().zip(x).zip(out.iter_mut()) {
            *y = b[0] * x + s[0];
            s[0] = b[1] * x - a[0] * *y + s[1];
            s[1] = b[2] * x - a[1] * *y;
        }
        out
    }
}

/// What depends on the sampling period.
#[derive(Debug, Clone, Copy, Default)]
struct Coefficients {
    /// Sampling period the coefficients are for, s.
    gyro_ts: f64,
    /// Samples averaged per accelerometer step.
    decimation: u32,
    acc_ts: f64,
    acc_lp: Butterworth,
    rest_gyro_lp: Butterworth,
    rest_acc_lp: Butterworth,
    bias_p0: f32,
    bias_v: f32,
    bias_motion_w: f32,
    bias_vertical_w: f32,
    bias_rest_w: f32,
    tau_acc: f64,
    rest_tau: f64,
    bias_clip: f32,
    rest_gyro_threshold_sq: f32,
    rest_accel_threshold_sq: f32,
}

impl Coefficients {
    fn new(config: &VqfConfig, gyro_ts: f64) -> Coefficients {
        let decimation = (1.0 / (gyro_ts * f64::from(config.max_correction_rate_hz)))
            .ceil()
            .clamp(1.0, 64.0) as u32;
        let acc_ts = gyro_ts * f64::from(decimation);
        // The reference's scaling: variances in (0.01 °/s)².
        let bias_p0 = (config.bias_sigma_init_deg_s * 100.0).powi(2);
        let bias_v = (0.1f32 * 100.0).powi(2) * acc_ts as f32 / config.bias_forgetting_time_s;
        let p_motion = (config.bias_sigma_motion_deg_s * 100.0).powi(2);
        let bias_motion_w = p_motion * p_motion / bias_v + p_motion;
        let p_rest = (config.bias_sigma_rest_deg_s * 100.0).powi(2);
        Coefficients {
            gyro_ts,
            decimation,
            acc_ts,
            acc_lp: Butterworth::new(f64::from(config.tau_acc_s), acc_ts),
            rest_gyro_lp: Butterworth::new(f64::from(config.rest_filter_tau_s), acc_ts),
            rest_acc_lp: Butterworth::new(f64::from(config.rest_filter_tau_s), acc_ts),
            bias_p0,
            bias_v,
            bias_motion_w,
            bias_vertical_w: bias_motion_w / config.bias_vertical_forgetting_factor.max(1e-10),
            bias_rest_w: p_rest * p_rest / bias_v + p_rest,
            tau_acc: f64::from(config.tau_acc_s),
            rest_tau: f64::from(config.rest_filter_tau_s),
            bias_clip: config.bias_clip_deg_s.to_radians(),
            rest_gyro_threshold_sq: config.rest_threshold_gyro_deg_s.to_radians().powi(2),
            rest_accel_threshold_sq: config.rest_threshold_accel_m_s2.powi(2),
        }
    }
}

/// The VQF filter for one sensor.
///
/// ```
/// use limbfuse::glam::{Quat, Vec3};
/// use limbfuse::vqf::{Vqf, VqfConfig};
///
/// let mut filter = Vqf::new(VqfConfig::default());
/// // Tilted 90° about x and still: VQF levels from the first sample on.
/// for _ in 0..200 {
///     filter.update(Vec3::ZERO, Vec3::new(0.0, 9.81, 0.0), 0.005);
/// }
/// let up_in_earth = filter.orientation() * Vec3::Y;
/// assert!(up_in_earth.angle_between(Vec3::Z) < 1e-3);
/// ```
#[derive(Debug, Clone)]
pub struct Vqf {
    config: VqfConfig,
    /// Derived from the first sample's period; `None` before it.
    coefficients: Option<Coefficients>,
    /// Smoothed sampling period, s: the coefficients follow it when it moves by more than 5 %.
    period: f64,
    state: State,
}

/// What the filter learns as it runs.
#[derive(Debug, Clone)]
struct State {
    gyro_quat: Quat,
    acc_quat: Quat,
    bias: Vec3,
    /// Bias covariance, in the reference's (0.01 °/s)² units.
    bias_p: Mat3,
    acc_lp: LowPass<3>,
    bias_r_lp: LowPass<9>,
    bias_lp: LowPass<2>,
    rest_gyro_lp: LowPass<3>,
    rest_acc_lp: LowPass<3>,
    rest_gyro: Vec3,
    rest_s: f64,
    at_rest: bool,
    pending: Pending,
}

/// Samples gathered toward the next accelerometer step (sums).
#[derive(Debug, Clone, Copy, Default)]
struct Pending {
    count: u32,
    seconds: f32,
    gyro: Vec3,
    accel: Vec3,
    /// Accelerometer rotated into the almost-inertial frame, each sample by its own q_gyr.
    inertial: Vec3,
}

impl Vqf {
    /// A filter at the identity orientation with no bias estimate.
    pub fn new(config: VqfConfig) -> Vqf {
        Vqf {
            config,
            coefficients: None,
            period: 0.0,
            state: State::new(&config),
        }
    }

    /// The orientation, sensor frame to earth frame (z up; heading as integrated).
    pub fn orientation(&self) -> Quat {
        self.state.orientation()
    }

    /// The gyroscope bias estimate, rad/s.
    pub fn bias(&self) -> Vec3 {
        self.state.bias
    }

    /// Whether the sensor has been steady for [`VqfConfig::rest_min_s`].
    pub fn is_at_rest(&self) -> bool {
        self.state.at_rest
    }

    /// Starts the orientation over, levelled on one accelerometer reading (heading zero), and
    /// keeps the bias estimate: for a sensor back after a gap, whose orientation is stale but
    /// whose bias is not. The next samples refine the level as after [`Vqf::new`].
    pub fn restart(&mut self, accel: Vec3) {
        let fresh = State::new(&self.config);
        self.state = State {
            bias: self.state.bias,
            bias_p: self.state.bias_p,
            ..fresh
        };
        if let Some(up) = accel.try_normalize() {
            self.state.acc_quat = Quat::from_rotation_arc(up, Vec3::Z);
        }
    }

    /// Takes one sample (gyroscope rad/s, accelerometer m/s²) over `dt` seconds and returns the
    /// new orientation. A `dt` that is not positive or a non-finite input changes nothing.
    pub fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> Quat {
        // One check for both vectors: the sum is finite exactly when both are (bar overflow).
        if !(dt > 0.0) || !(gyro + accel).is_finite() {
            return self.orientation();
        }
        let Some(c) = &self.coefficients else {
            self.period = f64::from(dt);
            self.coefficients = Some(Coefficients::new(&self.config, self.period));
            return self.update(gyro, accel, dt);
        };
        let state = &mut self.state;
        state.update_gyro(gyro, dt);
        let pending = &mut state.pending;
        pending.count += 1;
        pending.seconds += dt;
        pending.gyro += gyro;
        pending.accel += accel;
        pending.inertial += state.gyro_quat * accel;
        // The first sample levels the filter at once, as the reference does.
        if pending.count >= c.decimation || state.acc_lp.is_empty() {
            let n = pending.count as f32;
            let (gyro, accel, inertial) =
                (pending.gyro / n, pending.accel / n, pending.inertial / n);
            let mean_dt = f64::from(pending.seconds / n);
            state.pending = Pending::default();
            state.gyro_quat = state.gyro_quat.normalize();
            if self.config.rest_bias_estimation {
                state.detect_gyro_motion(gyro, c);
            }
            if accel != Vec3::ZERO {
                state.update_accel(accel, inertial, c, &self.config);
            }
            self.follow_period(mean_dt);
        }
        self.state.orientation()
    }

    /// Follows a sampling rate that changes (a device reconfigured, a serial link that slows):
    /// the coefficients are derived again when the smoothed period moves by more than 5 %.
    fn follow_period(&mut self, dt: f64) {
        self.period += (dt - self.period) / 8.0;
        if let Some(c) = &self.coefficients
            && (self.period - c.gyro_ts).abs() > 0.05 * c.gyro_ts
        {
            self.coefficients = Some(Coefficients::new(&self.config, self.period));
        }
    }
}

fn to_f64<const N: usize>(v: [f32; N]) -> [f64; N] {
    v.map(f64::from)
}

fn to_f32<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

impl State {
    fn new(config: &VqfConfig) -> State {
        let p0 = (config.bias_sigma_init_deg_s * 100.0).powi(2);
        State {
            gyro_quat: Quat::IDENTITY,
            acc_quat: Quat::IDENTITY,
            bias: Vec3::ZERO,
            bias_p: Mat3::from_diagonal(Vec3::splat(p0)),
            acc_lp: LowPass::new(),
            bias_r_lp: LowPass::new(),
            bias_lp: LowPass::new(),
            rest_gyro_lp: LowPass::new(),
            rest_acc_lp: LowPass::new(),
            rest_gyro: Vec3::ZERO,
            rest_s: 0.0,
            at_rest: false,
            pending: Pending::default(),
        }
    }

    /// Both factors are unit to f32 precision, and so is their product.
    fn orientation(&self) -> Quat {
        self.acc_quat * self.gyro_quat
    }

    /// The gyroscope half of rest detection, on the step's mean gyroscope reading.
    fn detect_gyro_motion(&mut self, gyro: Vec3, c: &Coefficients) {
        let lp = self.rest_gyro_lp.update(
            to_f64(gyro.to_array()),
            &c.rest_gyro_lp,
            c.rest_tau,
            c.acc_ts,
        );
        let lp = Vec3::from_array(to_f32(lp));
        self.rest_gyro = lp;
        if (gyro - lp).length_squared() >= c.rest_gyro_threshold_sq
            || lp.abs().max_element() > c.bias_clip
        {
            self.rest_s = 0.0;
            self.at_rest = false;
        }
    }

    /// Strapdown integration of one gyroscope sample.
    fn update_gyro(&mut self, gyro: Vec3, dt: f32) {
        let rate = gyro - self.bias;
        let norm_sq = rate.length_squared();
        if norm_sq > f32::EPSILON * f32::EPSILON {
            let h2 = 0.25 * norm_sq * dt * dt;
            // exp(½ω Δt) = (ω/|ω| sin h, cos h), h = ½|ω|Δt. The series is exact in f32 for the
            // small angles of one sample, and needs no square root.
            let (s, c) = if h2 < 0.0025 {
                (
                    0.5 * dt * (1.0 - h2 / 6.0 + h2 * h2 / 120.0),
                    1.0 - h2 / 2.0 + h2 * h2 / 24.0,
                )
            } else {
                let norm = norm_sq.sqrt();
                let (s, c) = (0.5 * norm * dt).sin_cos();
                (s / norm, c)
            };
            let step = Quat::from_xyzw(s * rate.x, s * rate.y, s * rate.z, c);
            // Normalised at each accelerometer step (every sample at the reference's rates);
            // a few unit-quaternion products in between stay unit to f32 precision.
            self.gyro_quat *= step;
        }
    }

    fn update_accel(&mut self, accel: Vec3, inertial: Vec3, c: &Coefficients, config: &VqfConfig) {
        if config.rest_bias_estimation {
            let lp = self.rest_acc_lp.update(
                to_f64(accel.to_array()),
                &c.rest_acc_lp,
                c.rest_tau,
                c.acc_ts,
            );
            if (accel - Vec3::from_array(to_f32(lp))).length_squared() >= c.rest_accel_threshold_sq
            {
                self.rest_s = 0.0;
                self.at_rest = false;
            } else {
                self.rest_s += c.acc_ts;
                if self.rest_s >= f64::from(config.rest_min_s) {
                    self.at_rest = true;
                }
            }
        }

        let filtered =
            self.acc_lp
                .update(to_f64(inertial.to_array()), &c.acc_lp, c.tau_acc, c.acc_ts);
        let up = (self.acc_quat * Vec3::from_array(to_f32(filtered))).normalize_or(Vec3::Z);

        // The rotation taking `up` onto +z, about a horizontal axis.
        let qw = ((up.z + 1.0) / 2.0).max(0.0).sqrt();
        let correction = if qw > 1e-6 {
            Quat::from_xyzw(0.5 * up.y / qw, -0.5 * up.x / qw, 0.0, qw)
        } else {
            Quat::from_xyzw(1.0, 0.0, 0.0, 0.0)
        };
        self.acc_quat = (correction * self.acc_quat).normalize();

        if config.motion_bias_estimation || config.rest_bias_estimation {
            self.update_bias(up, c, config);
        }
    }

    /// The bias Kalman filter: `P ← P + V`; `K = P Rᵀ (W + R P Rᵀ)⁻¹`; `b̂ ← b̂ + K e`; `P ← P − K R P`.
    fn update_bias(&mut self, up: Vec3, c: &Coefficients, config: &VqfConfig) {
        // Linearised about this sample's corrected orientation, as the reference does.
        let r = Mat3::from_quat(self.orientation());
        let rb = r * self.bias;
        let r_lp = self
            .bias_r_lp
            .update(to_f64(r.to_cols_array()), &c.acc_lp, c.tau_acc, c.acc_ts);
        let r_lp = Mat3::from_cols_array(&to_f32(r_lp));
        let b_lp = self.bias_lp.update(
            [f64::from(rb.x), f64::from(rb.y)],
            &c.acc_lp,
            c.tau_acc,
            c.acc_ts,
        );

        let measurement = if self.at_rest && config.rest_bias_estimation {
            Some((
                self.rest_gyro - self.bias,
                Mat3::IDENTITY,
                Vec3::splat(c.bias_rest_w),
            ))
        } else if config.motion_bias_estimation {
            let acc_ts = c.acc_ts as f32;
            let rlb = r_lp * self.bias;
            Some((
                Vec3::new(
                    -up.y / acc_ts + b_lp[0] as f32 - rlb.x,
                    up.x / acc_ts + b_lp[1] as f32 - rlb.y,
                    -rlb.z,
                ),
                r_lp,
                Vec3::new(c.bias_motion_w, c.bias_motion_w, c.bias_vertical_w),
            ))
        } else {
            None
        };

        // P ← P + V, also without a measurement, up to the initial uncertainty.
        for i in 0..3 {
            if self.bias_p.col(i)[i] < c.bias_p0 {
                self.bias_p.col_mut(i)[i] += c.bias_v;
            }
        }
        let Some((e, r, w)) = measurement else {
            return;
        };
        let clip = Vec3::splat(c.bias_clip);
        let e = e.clamp(-clip, clip);
        let p = self.bias_p;
        let p_rt = p * r.transpose();
        let k = p_rt * (Mat3::from_diagonal(w) + r * p_rt).inverse();
        if !k.is_finite() {
            return;
        }
        self.bias = (self.bias + k * e).clamp(-clip, clip);
        self.bias_p = p - k * (r * p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_has_unit_dc_gain() {
        let f = Butterworth::new(3.0, 0.005);
        let gain = (f.b[0] + f.b[1] + f.b[2]) / (1.0 + f.a[0] + f.a[1]);
        assert!((gain - 1.0).abs() < 1e-9);
    }

    #[test]
    fn low_pass_averages_its_warm_up_then_starts_in_steady_state() {
        let f = Butterworth::new(0.1, 0.01);
        let mut lp = LowPass::<1>::new();
        assert_eq!(lp.update([2.0], &f, 0.1, 0.01), [2.0]);
        assert_eq!(lp.update([4.0], &f, 0.1, 0.01), [3.0]);
        for _ in 0..8 {
            lp.update([3.0], &f, 0.1, 0.01);
        }
        assert!(lp.warm_up.is_none());
        // Steady at the warm-up mean: a constant input stays put.
        let y = lp.update([3.0], &f, 0.1, 0.01)[0];
        assert!((y - 3.0).abs() < 1e-9, "{y}");
    }

    #[test]
    fn estimates_a_constant_gyro_bias_at_rest() {
        let bias = Vec3::new(0.01, -0.005, 0.008);
        let mut filter = Vqf::new(VqfConfig::default());
        for _ in 0..(200 * 20) {
            filter.update(bias, Vec3::new(0.0, 0.0, 9.81), 0.005);
        }
        assert!(filter.is_at_rest());
        assert!((filter.bias() - bias).length() < 1e-4, "{}", filter.bias());
    }

    #[test]
    fn decimation_keeps_the_answer() {
        // A tilting motion at 1 kHz: averaging four samples per step changes little.
        let run = |max_rate: f32| {
            let mut filter = Vqf::new(VqfConfig {
                max_correction_rate_hz: max_rate,
                ..VqfConfig::default()
            });
            let mut truth = Quat::IDENTITY;
            let dt = 0.001f32;
            for i in 0..20_000 {
                let t = i as f32 * dt;
                let omega = Vec3::new((t * 2.0).sin(), (t * 1.3).cos() * 0.7, 0.2);
                truth = (truth * Quat::from_scaled_axis(omega * dt)).normalize();
                let accel = truth.inverse() * Vec3::new(0.0, 0.0, 9.81);
                filter.update(omega, accel, dt);
            }
            let err = filter.orientation() * truth.inverse();
            let up = err * Vec3::Z;
            up.angle_between(Vec3::Z).to_degrees()
        };
        let full = run(2000.0);
        let decimated = run(300.0);
        assert!(full < 0.1, "{full}");
        assert!((decimated - full).abs() < 0.05, "{full} {decimated}");
    }

    #[test]
    fn non_finite_input_changes_nothing() {
        let mut filter = Vqf::new(VqfConfig::default());
        filter.update(Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.0, 9.81), 0.01);
        let before = filter.orientation();
        filter.update(Vec3::NAN, Vec3::Z, 0.01);
        filter.update(Vec3::X, Vec3::new(f32::INFINITY, 0.0, 0.0), 0.01);
        filter.update(Vec3::X, Vec3::Z, -1.0);
        assert_eq!(filter.orientation(), before);
    }

    #[test]
    fn every_parameter_is_range_checked() {
        assert!(VqfConfig::default().invalid_parameter().is_none());
        let bad = VqfConfig {
            tau_acc_s: 0.0,
            ..VqfConfig::default()
        };
        assert_eq!(bad.invalid_parameter().map(|p| p.0), Some("tau_acc_s"));
        let bad = VqfConfig {
            bias_vertical_forgetting_factor: 2.0,
            ..VqfConfig::default()
        };
        assert_eq!(
            bad.invalid_parameter().map(|p| p.0),
            Some("bias_vertical_forgetting_factor")
        );
    }
}
