//! An MPU-6050 strapped to a limb segment: what it measures, and how wrong it is.
//!
//! Figures from the MPU-6000/6050 product specification rev 3.4 (§6.1–6.3) unless stated; see
//! `fusion-methods.md` §6 in the project's notes.
//!
//! - **Gyroscope**: the true angular velocity in the sensor frame, plus a bias (the residual after
//!   the start-up offset calibration that MPU-6050 sketches run, plus a drift with temperature),
//!   plus white noise of 0.005 °/s/√Hz over a bandwidth of half the sample rate.
//! - **Accelerometer**: the specific force of the real segment motion (acceleration minus
//!   gravity, in the sensor frame, not gravity alone), times the paper's gain `1 + β (T − T0)`
//!   (eq. 4, β = 0.0011 /°C, T0 = 25 °C) and a per-axis scale error, plus zero-g offsets that drift
//!   with temperature (datasheet: ±35 mg over 0–70 °C on X and Y), plus white noise of 400 µg/√Hz.
//! - **Temperature**: from room (20 °C) toward body (30 °C) with a time constant of minutes [§3],
//!   read through the `raw/340 + 36.53` register's 1/340 °C resolution.
//! - **Mounting**: x along the bone, a nominal rotation about it, and a small random
//!   misalignment ([`SensorMounting::Aligned`]); or, worn any way round, a uniformly random
//!   rotation ([`SensorMounting::Random`]).
//! - Outputs are clipped to the configured full-scale range and quantised to its resolution.

use glam::{DQuat, DVec3, Vec3};
use limbfuse::{ImuPlacement, ImuSample, STANDARD_GRAVITY, Segment};

use crate::body::{BodyState, side_index};
use crate::rng::SimRng;

/// How the simulated sensors are strapped to their bones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SensorMounting {
    /// x along the bone (the recommended strapping), rolled to the segment's usual side, within
    /// [`ImuModel::misalignment_deg`].
    #[default]
    Aligned,
    /// Each sensor turned by its own uniformly random rotation (seeded), as someone who straps
    /// it any way round.
    Random,
}

/// The MPU-6050 model's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuModel {
    /// Sample rate, Hz (default 100; the MPU-6050 goes to 1 kHz for the accelerometer).
    pub rate_hz: f64,
    /// Gyroscope rate noise density, °/s/√Hz (datasheet: 0.005).
    pub gyro_noise_dps_per_rthz: f64,
    /// Accelerometer noise density, µg/√Hz (datasheet: 400).
    pub accel_noise_ug_per_rthz: f64,
    /// Standard deviation of the gyroscope bias per axis at start, °/s: what remains after the
    /// start-up offset calibration (the raw zero-rate output is ±20 °/s).
    pub gyro_bias_dps: f64,
    /// Standard deviation of the gyroscope bias drift per axis, °/s per °C (datasheet: ±20 °/s
    /// over −40…85 °C is the bound; 0.02 °/s/°C is typical).
    pub gyro_bias_tempco_dps_per_c: f64,
    /// The paper's accelerometer gain factor β, per °C (eq. 4).
    pub accel_gain_beta_per_c: f64,
    /// Temperature at which the gain is nominal, °C (eq. 4's T0).
    pub accel_gain_t0_c: f64,
    /// Standard deviation of each axis's scale error (datasheet: ±3 % initial before calibration).
    pub accel_scale_error: f64,
    /// Standard deviation of the zero-g offset per axis at start, mg (after calibration).
    pub accel_offset_mg: f64,
    /// Standard deviation of the zero-g offset drift per axis, mg per °C (datasheet: ±35 mg over
    /// 70 °C, 0.5 mg/°C).
    pub accel_offset_tempco_mg_per_c: f64,
    /// Temperature when the session starts, °C.
    pub room_c: f64,
    /// Temperature the sensor settles to on the body, °C [§3: about 30 °C].
    pub body_c: f64,
    /// Time constant of the warm-up, s.
    pub warmup_tau_s: f64,
    /// Standard deviation of the mounting misalignment angle, degrees.
    pub misalignment_deg: f64,
    /// How the sensors are strapped.
    pub mounting: SensorMounting,
    /// Gyroscope full scale, °/s (±250/500/1000/2000).
    pub gyro_range_dps: f64,
    /// Accelerometer full scale, g (±2/4/8/16).
    pub accel_range_g: f64,
}

impl Default for ImuModel {
    fn default() -> Self {
        ImuModel {
            rate_hz: 100.0,
            gyro_noise_dps_per_rthz: 0.005,
            accel_noise_ug_per_rthz: 400.0,
            gyro_bias_dps: 0.3,
            gyro_bias_tempco_dps_per_c: 0.02,
            accel_gain_beta_per_c: 0.0011,
            accel_gain_t0_c: 25.0,
            accel_scale_error: 0.005,
            accel_offset_mg: 10.0,
            accel_offset_tempco_mg_per_c: 0.5,
            room_c: 20.0,
            body_c: 30.0,
            warmup_tau_s: 120.0,
            misalignment_deg: 3.0,
            mounting: SensorMounting::Aligned,
            gyro_range_dps: 500.0,
            accel_range_g: 4.0,
        }
    }
}

impl ImuModel {
    /// The sensor's temperature `t` seconds into the session, °C.
    pub fn temperature_at(&self, t: f64) -> f64 {
        self.body_c - (self.body_c - self.room_c) * (-t.max(0.0) / self.warmup_tau_s).exp()
    }
}

/// One simulated IMU on one segment.
#[derive(Debug, Clone)]
pub struct SimImu {
    /// Where it is strapped.
    pub placement: ImuPlacement,
    /// Fraction of the segment's length from its proximal joint.
    pub along: f64,
    /// Sensor frame to segment frame.
    pub mount: DQuat,
    /// Offset of its sample clock, s.
    pub phase_s: f64,
    gyro_bias: DVec3,
    gyro_tempco: DVec3,
    accel_scale: DVec3,
    accel_offset: DVec3,
    accel_tempco: DVec3,
    rng: SimRng,
}

impl SimImu {
    /// Draws one device's errors from the model.
    pub fn new(model: &ImuModel, placement: ImuPlacement, mut rng: SimRng) -> SimImu {
        let mg = STANDARD_GRAVITY as f64 / 1000.0;
        let axis = rng.gaussian3(1.0).try_normalize().unwrap_or(DVec3::Z);
        let misalignment =
            DQuat::from_axis_angle(axis, rng.gaussian() * model.misalignment_deg.to_radians());
        // Nominal straps: the upper-arm sensor on the outer side, the forearm sensor on the back.
        let nominal_roll = match placement.segment {
            Segment::UpperArm => std::f64::consts::FRAC_PI_2,
            Segment::Forearm => 0.0,
        };
        let mut imu = SimImu {
            placement,
            along: match placement.segment {
                Segment::UpperArm => 0.5,
                Segment::Forearm => 0.8,
            },
            mount: DQuat::from_rotation_x(nominal_roll) * misalignment,
            phase_s: rng.uniform() / model.rate_hz,
            gyro_bias: rng.gaussian3(model.gyro_bias_dps.to_radians()),
            gyro_tempco: rng.gaussian3(model.gyro_bias_tempco_dps_per_c.to_radians()),
            accel_scale: DVec3::ONE + rng.gaussian3(model.accel_scale_error),
            accel_offset: rng.gaussian3(model.accel_offset_mg * mg),
            accel_tempco: rng.gaussian3(model.accel_offset_tempco_mg_per_c * mg),
            rng,
        };
        if model.mounting == SensorMounting::Random {
            // Drawn last, so that an aligned sensor's errors are what they always were.
            let (v, w) = (imu.rng.gaussian3(1.0), imu.rng.gaussian());
            let q = DQuat::from_xyzw(v.x, v.y, v.z, w);
            imu.mount = if q.length() > 1e-9 {
                q.normalize()
            } else {
                DQuat::IDENTITY
            };
        }
        imu
    }

    /// The sensor's true position and orientation (sensor to camera) in `body`.
    pub fn pose(&self, body: &BodyState, subject_lengths: (f64, f64)) -> (DVec3, DQuat) {
        let arm = &body.arms[side_index(self.placement.side)];
        let (start, rotation, length) = match self.placement.segment {
            Segment::UpperArm => (arm.shoulder, arm.upper_arm, subject_lengths.0),
            Segment::Forearm => (arm.elbow, arm.forearm, subject_lengths.1),
        };
        (
            start + rotation * DVec3::X * length * self.along,
            rotation * self.mount,
        )
    }

    /// The sample taken at `t`, given the body at `t − h`, `t` and `t + h`.
    pub fn sample(
        &mut self,
        model: &ImuModel,
        t: f64,
        h: f64,
        bodies: [&BodyState; 3],
        lengths: (f64, f64),
    ) -> ImuSample {
        let [(p0, q0), (p1, q1), (p2, q2)] = bodies.map(|b| self.pose(b, lengths));
        // Angular velocity in the sensor frame, and specific force (acceleration minus gravity).
        let omega = (q0.inverse() * q2).to_scaled_axis() / (2.0 * h);
        let accel_world = (p2 - 2.0 * p1 + p0) / (h * h);
        let gravity = DVec3::new(0.0, -(STANDARD_GRAVITY as f64), 0.0);
        let specific_force = q1.inverse() * (accel_world - gravity);

        let temperature = model.temperature_at(t);
        let warming = temperature - model.room_c;
        let bandwidth = model.rate_hz / 2.0;
        let gyro_sigma = (model.gyro_noise_dps_per_rthz * bandwidth.sqrt()).to_radians();
        let accel_sigma =
            model.accel_noise_ug_per_rthz * 1e-6 * STANDARD_GRAVITY as f64 * bandwidth.sqrt();

        let gyro =
            omega + self.gyro_bias + self.gyro_tempco * warming + self.rng.gaussian3(gyro_sigma);
        let gain = 1.0 + model.accel_gain_beta_per_c * (temperature - model.accel_gain_t0_c);
        let accel = specific_force * self.accel_scale * gain
            + self.accel_offset
            + self.accel_tempco * warming
            + self.rng.gaussian3(accel_sigma);

        // Full scale and resolution of a 16-bit register.
        let g_lsb = model.gyro_range_dps.to_radians() / 32768.0;
        let a_lsb = model.accel_range_g * STANDARD_GRAVITY as f64 / 32768.0;
        let quantise = |v: DVec3, lsb: f64| {
            (v / lsb)
                .round()
                .clamp(DVec3::splat(-32768.0), DVec3::splat(32767.0))
                * lsb
        };
        let reading = temperature + 0.05 * self.rng.gaussian();
        ImuSample {
            timestamp: t,
            device_id: self.placement.device_id,
            accel: quantise(accel, a_lsb).as_vec3(),
            gyro: quantise(gyro, g_lsb).as_vec3(),
            temperature_c: Some(((reading * 340.0).round() / 340.0) as f32),
        }
    }

    /// The gyroscope bias this device has at `t`, rad/s (the truth, for tests of bias estimators).
    pub fn gyro_bias_at(&self, model: &ImuModel, t: f64) -> Vec3 {
        (self.gyro_bias + self.gyro_tempco * (model.temperature_at(t) - model.room_c)).as_vec3()
    }
}
