//! One IMU's path from raw sample to segment orientation in camera space.
//!
//! temperature gain (eq. 4) → gyro bias removal (§3) → Madgwick (§4.2) or VQF (ours) → alignment
//! to camera space and to the segment (from the T-pose calibration) → heading correction (ours,
//! optional).
//!
//! A device that fuses its own orientation ([`OrientationSample`]) enters after the filter: its
//! orientation is taken as the filter's would be ([`ImuChannel::update_orientation`]), and
//! everything after it is the same.

use std::collections::VecDeque;

use glam::{Quat, Vec3};

use crate::config::LimbFuseConfig;
use crate::event::ImuPlacement;
use crate::gyro_bias::GyroBiasEstimator;
use crate::imu::{ImuSample, OrientationSample};
use crate::madgwick::Madgwick;
use crate::mounting::MountingSearch;
use crate::temperature::TemperatureCompensation;
use crate::vqf::Vqf;

/// Which orientation filter a channel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrientationFilterKind {
    /// The paper's Madgwick filter [§4.2].
    Madgwick,
    /// VQF (ours), with its own gyroscope-bias estimation.
    Vqf,
}

/// The orientation filter of one channel.
#[derive(Debug, Clone)]
enum OrientationFilter {
    Madgwick(Madgwick),
    Vqf(Box<Vqf>),
}

impl OrientationFilter {
    fn orientation(&self) -> Quat {
        match self {
            OrientationFilter::Madgwick(m) => m.orientation(),
            OrientationFilter::Vqf(v) => v.orientation(),
        }
    }

    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> Quat {
        match self {
            OrientationFilter::Madgwick(m) => m.update(gyro, accel, dt),
            OrientationFilter::Vqf(v) => v.update(gyro, accel, dt),
        }
    }

    /// Starts over from gravity (the first sample, or the first after a gap); returns the
    /// orientation.
    fn restart(&mut self, accel: Vec3) -> Quat {
        match self {
            OrientationFilter::Madgwick(m) => m.level_from_accel(accel),
            // What VQF learnt of the gyroscope's bias still holds.
            OrientationFilter::Vqf(v) => v.restart(accel),
        }
        self.orientation()
    }
}

/// Earth frame (z up, as the orientation filters use) to camera space (y up), before heading.
pub(crate) fn earth_to_camera_tilt() -> Quat {
    Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2)
}

/// How an IMU's orientation maps to its segment in camera space, found at calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuAlignment {
    /// Heading of the filter's earth frame in camera space: rotation about camera +y, radians.
    heading_rad: f32,
    /// `heading_rad` as a rotation, earth frame to camera space (kept: every pose needs it).
    earth_to_camera: Quat,
    /// Sensor frame to segment frame.
    pub sensor_to_segment: Quat,
}

impl ImuAlignment {
    /// An alignment with this heading (radians about camera +y) and sensor-to-segment rotation.
    pub fn new(heading_rad: f32, sensor_to_segment: Quat) -> ImuAlignment {
        ImuAlignment {
            heading_rad,
            earth_to_camera: Quat::from_rotation_y(heading_rad) * earth_to_camera_tilt(),
            sensor_to_segment,
        }
    }

    /// Heading of the filter's earth frame in camera space: rotation about camera +y, radians.
    pub fn heading_rad(&self) -> f32 {
        self.heading_rad
    }

    /// Turns the heading by `delta_rad` about camera +y.
    pub fn turn_heading(&mut self, delta_rad: f32) {
        *self = ImuAlignment::new(self.heading_rad + delta_rad, self.sensor_to_segment);
    }

    /// Earth frame to camera space.
    pub fn earth_to_camera(&self) -> Quat {
        self.earth_to_camera
    }

    /// The segment's orientation (segment frame to camera space) for a filter orientation.
    pub fn segment_orientation(&self, sensor_to_earth: Quat) -> Quat {
        (self.earth_to_camera * sensor_to_earth * self.sensor_to_segment.inverse()).normalize()
    }
}

/// The bone axis in the sensor frame: as calibrated, and as refined since.
#[derive(Debug, Clone, Copy)]
struct Strap {
    calibrated: Quat,
    calibrated_axis: Vec3,
    axis: Vec3,
}

/// One IMU's processing state.
#[derive(Debug, Clone)]
pub struct ImuChannel {
    /// Where the IMU is strapped.
    pub placement: ImuPlacement,
    temperature: Option<TemperatureCompensation>,
    bias: Option<GyroBiasEstimator>,
    filter: OrientationFilter,
    last_timestamp: Option<f64>,
    history: VecDeque<(f64, Quat)>,
    /// Set by calibration ([`ImuChannel::set_alignment`]).
    pub alignment: Option<ImuAlignment>,
    strap: Option<Strap>,
    /// Samples taken.
    pub samples: u64,
    /// Episodes of a clipping gyroscope seen.
    pub saturations: u64,
    /// Back after a gap, its heading not yet found again from Kinect.
    pub resumed: bool,
    /// Calibrated on a bone too close to vertical for a heading: what is needed to align it
    /// again once Kinect sees the bone away from vertical.
    pub(crate) pending_heading: Option<PendingHeading>,
    /// Worn any way round: the mounting search, while it is finding or refining the mounting
    /// ([`crate::mounting`]).
    pub(crate) mounting: Option<MountingFit>,
    saturation: Saturation,
    stillness: Stillness,
}

/// An alignment found from a near-vertical bone (arms hanging): the heading is provisional, and
/// the segment frame is rebuilt once the heading is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PendingHeading {
    /// The arm's outward direction at calibration (horizontal, camera space).
    pub outward: Vec3,
    /// The filter's orientation at calibration.
    pub sensor_to_earth: Quat,
}

/// A mounting being searched for ([`ImuChannel::find_mounting`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MountingFit {
    pub search: MountingSearch,
    /// Once found: the heading's standard error of the estimate in use, radians. The search
    /// goes on over the next poses, and a better estimate replaces it.
    pub found_sigma_rad: Option<f32>,
    /// The arm's outward direction at calibration (horizontal, camera space).
    pub outward: Vec3,
    /// The filter's orientation the segment frame is defined at (the calibration pose's), in the
    /// filter's present earth frame; `None` after a restart, until the next frame is taken.
    pub reference: Option<Quat>,
    /// A mounting already known (restored, sensor frame to segment): only the heading is fitted.
    pub known: Option<Quat>,
}

/// Whether the sensor is at rest: its accelerometer steady near gravity, its gyroscope slow.
#[derive(Debug, Clone, Copy, Default)]
struct Stillness {
    mean_accel: Option<Vec3>,
    moving_at: f64,
}

impl Stillness {
    /// Nothing known of rest before `t`.
    fn moving_at(t: f64) -> Stillness {
        Stillness {
            mean_accel: None,
            moving_at: t,
        }
    }

    /// Time constant of the accelerometer's running mean, s.
    const TAU_S: f64 = 0.5;
    /// A deviation from that mean beyond this, m/s², is motion (about 3° of tilt).
    const ACCEL_M_S2: f32 = 0.5;
    /// An angular rate beyond this, rad/s, is motion whatever the gyroscope's bias (MPU-6050:
    /// up to ±20 °/s uncalibrated; this is 34 °/s).
    const GYRO_RAD_S: f32 = 0.6;

    fn update(&mut self, t: f64, dt: f64, accel: Vec3, gyro: Vec3) {
        let mean = self.mean_accel.get_or_insert(accel);
        let moving = (accel - *mean).length_squared() > Self::ACCEL_M_S2 * Self::ACCEL_M_S2
            || gyro.length_squared() > Self::GYRO_RAD_S * Self::GYRO_RAD_S
            || (accel.length() - 9.81).abs() > 1.5;
        let k = (dt / Self::TAU_S).clamp(0.0, 1.0) as f32;
        *mean = mean.lerp(accel, k);
        if moving {
            self.moving_at = t;
        }
    }
}

/// Detects a gyroscope at its full-scale limit: a clipped axis repeats its reading exactly, which
/// a moving sensor's noise never does.
#[derive(Debug, Clone, Copy, Default)]
struct Saturation {
    last: Vec3,
    repeats: u32,
    /// When the last clipped sample was seen, while the episode lasts.
    since: Option<f64>,
}

impl Saturation {
    /// Consecutive identical readings on a fast axis that mean clipping.
    const REPEATS: u32 = 5;
    /// Only a fast axis can be clipped, rad/s.
    const FAST: f32 = 0.5;
    /// An episode ends this long after its last clipped sample, s.
    const END_S: f64 = 0.1;

    /// Takes a sample; returns `true` when an episode has just ended.
    fn update(&mut self, t: f64, gyro: Vec3) -> bool {
        let clipped = (0..3).any(|i| gyro[i].abs() > Self::FAST && gyro[i] == self.last[i]);
        self.last = gyro;
        self.repeats = if clipped { self.repeats + 1 } else { 0 };
        if self.repeats >= Self::REPEATS {
            self.since = Some(t);
        }
        match self.since {
            Some(since) if t - since > Self::END_S => {
                self.since = None;
                true
            }
            _ => false,
        }
    }

    fn active(&self) -> bool {
        self.since.is_some()
    }
}

impl ImuChannel {
    /// Keeps this much orientation history, s, for looking up the past (latency compensation).
    const HISTORY_S: f64 = 0.4;
    /// A silence longer than this, s, restarts the filter when samples come back.
    pub const GAP_S: f64 = 1.0;
    /// How far the refined strap axis may turn from the calibrated one, rad (5°).
    pub const MAX_AXIS_REFINEMENT_RAD: f32 = 0.087;
    /// A channel whose newest sample is older than this, s, is not used for the pose.
    pub const STALE_S: f64 = 0.25;

    /// Whether the channel has a recent sample at session time `now`, a valid heading, and a
    /// gyroscope that is not clipping.
    pub fn is_fresh(&self, now: f64) -> bool {
        !self.resumed
            && !self.finding_mounting()
            && !self.saturation.active()
            && self
                .last_timestamp
                .is_some_and(|t| now - t <= Self::STALE_S)
    }

    /// A channel with the stages a method uses.
    pub fn new(
        placement: ImuPlacement,
        config: &LimbFuseConfig,
        temperature: bool,
        bias: bool,
        orientation: OrientationFilterKind,
    ) -> ImuChannel {
        ImuChannel {
            placement,
            temperature: temperature.then_some(config.temperature),
            bias: bias.then(|| GyroBiasEstimator::new(config.gyro_bias)),
            filter: match orientation {
                OrientationFilterKind::Madgwick => {
                    OrientationFilter::Madgwick(Madgwick::new(config.madgwick))
                }
                OrientationFilterKind::Vqf => {
                    OrientationFilter::Vqf(Box::new(Vqf::new(config.vqf)))
                }
            },
            last_timestamp: None,
            history: VecDeque::new(),
            alignment: None,
            strap: None,
            samples: 0,
            resumed: false,
            pending_heading: None,
            mounting: None,
            saturation: Saturation::default(),
            saturations: 0,
            stillness: Stillness::moving_at(f64::NEG_INFINITY),
        }
    }

    /// Takes one (already guarded) sample.
    pub fn update(&mut self, sample: &ImuSample) {
        let accel = match &self.temperature {
            Some(eq4) => eq4.update(sample.accel, sample.temperature_c),
            None => sample.accel,
        };
        let gyro = match &mut self.bias {
            Some(estimator) => estimator.update(sample.timestamp, sample.gyro, accel),
            None => sample.gyro,
        };
        // After a clipped gyroscope the integrated orientation is wrong by what was cut off:
        // start over as after a gap.
        let saturation_ended = self.saturation.update(sample.timestamp, sample.gyro);
        let dt = self
            .last_timestamp
            .map_or(0.0, |last| sample.timestamp - last);
        if self.last_timestamp.is_none() {
            // The first sample: nothing is known to have been still before it.
            self.stillness.moving_at = sample.timestamp;
        }
        self.stillness.update(sample.timestamp, dt, accel, gyro);
        let orientation = match self.last_timestamp {
            None => self.filter.restart(accel),
            Some(_) if saturation_ended => {
                self.saturations += 1;
                self.start_over(sample.timestamp);
                self.filter.restart(accel)
            }
            // Back after a gap (unplugged, out of range): what the filter knew is stale. Level it
            // from gravity again; the heading is found anew from Kinect (see `resumed`).
            Some(last) if sample.timestamp - last > Self::GAP_S => {
                self.start_over(sample.timestamp);
                self.filter.restart(accel)
            }
            Some(last) => self
                .filter
                .update(gyro, accel, (sample.timestamp - last) as f32),
        };
        self.take(sample.timestamp, orientation);
    }

    /// Takes one (already guarded) orientation from a device that fuses its own, in place of this
    /// channel's filter: the temperature, bias and filter stages are skipped, and the orientation
    /// goes where the filter's would. Rest is told from the device's rotation rate (or, where
    /// it sends none, the turn since its last sample) and its linear acceleration; a silence
    /// longer than [`ImuChannel::GAP_S`] starts over as for raw samples, the heading found anew
    /// from Kinect (a device's earth frame may have turned while it was away).
    pub fn update_orientation(&mut self, sample: &OrientationSample) {
        let orientation = sample.orientation;
        let dt = self
            .last_timestamp
            .map_or(0.0, |last| sample.timestamp - last);
        match self.last_timestamp {
            None => self.stillness.moving_at = sample.timestamp,
            Some(last) if sample.timestamp - last > Self::GAP_S => {
                self.start_over(sample.timestamp)
            }
            Some(_) => {}
        }
        let rotation_rate = sample.rotation_rate.unwrap_or_else(|| {
            match (self.history.back(), dt > 0.0) {
                (Some(&(_, previous)), true) => {
                    let (axis, angle) = (previous.inverse() * orientation).to_axis_angle();
                    // The short way round: q and -q are the same rotation.
                    let angle = if angle > std::f32::consts::PI {
                        angle - std::f32::consts::TAU
                    } else {
                        angle
                    };
                    axis * (angle / dt as f32)
                }
                _ => Vec3::ZERO,
            }
        });
        // What a 6-axis sensor would read: the linear acceleration plus gravity, sensor frame.
        let specific_force = sample.acceleration.unwrap_or(Vec3::ZERO)
            + orientation.inverse() * Vec3::new(0.0, 0.0, 9.81);
        self.stillness
            .update(sample.timestamp, dt, specific_force, rotation_rate);
        self.take(sample.timestamp, orientation);
    }

    /// Records the orientation of a sample taken at `t`.
    fn take(&mut self, t: f64, orientation: Quat) {
        self.last_timestamp = Some(t);
        self.samples += 1;
        self.history.push_back((t, orientation));
        while self
            .history
            .front()
            .is_some_and(|(past, _)| t - past > Self::HISTORY_S)
        {
            self.history.pop_front();
        }
    }

    /// Forgets what the restarted filter's earth frame makes stale: the orientation history, a
    /// calibration orientation awaiting its heading, and whether the sensor was at rest.
    fn start_over(&mut self, t: f64) {
        self.history.clear();
        self.resumed = true;
        self.pending_heading = None;
        if let Some(fit) = self.mounting.as_mut() {
            // What was gathered is in the old earth frame; a mounting found stays found.
            if fit.found_sigma_rad.is_some() {
                self.mounting = None;
            } else {
                fit.search = MountingSearch::default();
                fit.reference = None;
            }
        }
        self.stillness = Stillness::moving_at(t);
    }

    /// Starts finding how the sensor is worn ([`crate::mounting`]): the channel is not used for
    /// the pose (not [`fresh`](ImuChannel::is_fresh)) until a movement tells its mounting and
    /// heading. `outward` is the arm's outward direction at calibration; `calibration`, the
    /// filter's orientation in the calibration pose and the bone's direction Kinect saw then,
    /// the first observation (`None` on a mounting reset, the frame of the reset taken instead).
    pub fn find_mounting(&mut self, outward: Vec3, calibration: Option<(Quat, Vec3)>) {
        let mut search = MountingSearch::default();
        if let Some((sensor_to_earth, bone)) = calibration {
            search.update(earth_to_camera_tilt() * sensor_to_earth, bone, 1.0);
        }
        self.mounting = Some(MountingFit {
            search,
            found_sigma_rad: None,
            outward,
            reference: calibration.map(|(q, _)| q),
            known: None,
        });
        self.set_alignment(None);
        self.pending_heading = None;
        self.resumed = false;
    }

    /// Fits the heading of a sensor whose mounting is known (`sensor_to_segment`, restored from a
    /// saved calibration) from Kinect's next views of the bone off the vertical: the channel is
    /// not used for the pose until then.
    pub fn fit_heading(&mut self, outward: Vec3, sensor_to_segment: Quat) {
        self.mounting = Some(MountingFit {
            search: MountingSearch::default(),
            found_sigma_rad: None,
            outward,
            reference: None,
            known: Some(sensor_to_segment),
        });
        self.set_alignment(None);
        self.pending_heading = None;
        self.resumed = false;
    }

    /// Carries on from a saved segment orientation (`segment_to_camera`, with the saved mounting
    /// `sensor_to_segment`) for a sensor still where it was: the heading is the one that puts the
    /// segment there now. `false`, leaving the channel as it was, before any sample or when the
    /// sensor's tilt says it has moved (more than 5°).
    pub fn carry_on(&mut self, segment_to_camera: Quat, sensor_to_segment: Quat) -> bool {
        if self.last_timestamp.is_none() {
            return false;
        }
        let tilted = earth_to_camera_tilt() * self.sensor_to_earth();
        // A pure turn about camera +y when the segment is where it was.
        let turn = (segment_to_camera * sensor_to_segment * tilted.inverse()).normalize();
        if (turn * Vec3::Y).angle_between(Vec3::Y) > 5f32.to_radians() {
            return false;
        }
        let forward = turn * Vec3::Z;
        self.mounting = None;
        self.pending_heading = None;
        self.resumed = false;
        self.set_alignment(Some(ImuAlignment::new(
            forward.x.atan2(forward.z),
            sensor_to_segment,
        )));
        true
    }

    /// Whether the channel is still finding how its sensor is worn, or (its mounting known) its
    /// heading: not used for the pose until it is done.
    pub fn finding_mounting(&self) -> bool {
        self.mounting
            .is_some_and(|fit| fit.found_sigma_rad.is_none())
    }

    /// Whether the channel, its mounting known (restored, or kept by a yaw reset), is fitting
    /// only its heading from the camera ([`ImuChannel::fit_heading`]); also
    /// [`finding_mounting`](ImuChannel::finding_mounting) until it is done.
    pub fn fitting_heading(&self) -> bool {
        self.mounting
            .is_some_and(|fit| fit.found_sigma_rad.is_none() && fit.known.is_some())
    }

    /// Whether the mounting search is running: finding the mounting, or refining the one found
    /// over the poses that follow.
    pub fn searching_mounting(&self) -> bool {
        self.mounting.is_some()
    }

    /// The filter's current orientation, sensor to earth.
    pub fn sensor_to_earth(&self) -> Quat {
        self.history
            .back()
            .map_or_else(|| self.filter.orientation(), |(_, q)| *q)
    }

    /// The filter's orientation at `t`: interpolated between the samples around it within the
    /// history (at 40 Hz, samples are 25 ms apart, as much as a latency estimate's resolution),
    /// the nearest one at its ends.
    pub fn sensor_to_earth_at(&self, t: f64) -> Quat {
        // The history is in time order: a binary search, not a walk back through it.
        let after = self.history.partition_point(|(ts, _)| *ts <= t);
        match (
            after.checked_sub(1).and_then(|i| self.history.get(i)),
            self.history.get(after),
        ) {
            (Some(&(t0, q0)), Some(&(t1, q1))) if t1 > t0 => {
                q0.lerp(q1, ((t - t0) / (t1 - t0)) as f32)
            }
            (Some(&(_, q)), _) | (None, Some(&(_, q))) => q,
            (None, None) => self.filter.orientation(),
        }
    }

    /// The bone's direction (unit, camera space) at `t`, once calibrated: the segment's x axis,
    /// computed without building the whole segment rotation.
    pub fn bone_direction_at(&self, t: f64) -> Option<Vec3> {
        let alignment = self.alignment.as_ref()?;
        let axis = self.strap.map_or_else(
            || alignment.sensor_to_segment.inverse() * Vec3::X,
            |s| s.axis,
        );
        Some(alignment.earth_to_camera() * (self.sensor_to_earth_at(t) * axis))
    }

    /// The last time the sensor moved (or `None` before any sample): it has been at rest since.
    pub fn moving_at(&self) -> Option<f64> {
        self.last_timestamp.map(|_| self.stillness.moving_at)
    }

    /// Timestamp of the last sample.
    pub fn last_timestamp(&self) -> Option<f64> {
        self.last_timestamp
    }

    /// The segment orientation in camera space now, once calibrated.
    pub fn segment_orientation(&self) -> Option<Quat> {
        self.alignment
            .map(|a| a.segment_orientation(self.sensor_to_earth()))
    }

    /// The segment orientation in camera space at `t`, once calibrated.
    pub fn segment_orientation_at(&self, t: f64) -> Option<Quat> {
        self.alignment
            .map(|a| a.segment_orientation(self.sensor_to_earth_at(t)))
    }

    /// Sets the alignment found at calibration.
    pub fn set_alignment(&mut self, alignment: Option<ImuAlignment>) {
        self.alignment = alignment;
        self.strap = alignment.map(|a| {
            let axis = a.sensor_to_segment.inverse() * Vec3::X;
            Strap {
                calibrated: a.sensor_to_segment,
                calibrated_axis: axis,
                axis,
            }
        });
    }

    /// Turns the bone axis assumed in the sensor frame a step toward where Kinect saw the bone.
    ///
    /// `seen` is Kinect's bone direction (unit, camera space) at time `at`; `rate` in (0, 1] is
    /// how far to move. The sensor's strap is never exactly along the bone; over varied poses the
    /// directions Kinect reports, brought into the sensor frame, average to the true axis.
    pub fn refine_axis(&mut self, seen: Vec3, at: f64, rate: f32) {
        let q = self.sensor_to_earth_at(at);
        let (Some(alignment), Some(strap)) = (self.alignment.as_mut(), self.strap.as_mut()) else {
            return;
        };
        let seen_in_sensor = (alignment.earth_to_camera() * q).inverse() * seen;
        let axis = strap
            .axis
            .lerp(seen_in_sensor, rate)
            .normalize_or(strap.axis);
        // A strap sits within a few degrees of the bone. Kept inside that cone, the refinement
        // cannot wander off in a long run of one pose (where heading and axis errors trade off
        // unseen) and come back slowly when the pose changes.
        let angle = axis.angle_between(strap.calibrated_axis);
        strap.axis = if angle > Self::MAX_AXIS_REFINEMENT_RAD {
            Quat::from_rotation_arc(strap.calibrated_axis, axis)
                .slerp(Quat::IDENTITY, 1.0 - Self::MAX_AXIS_REFINEMENT_RAD / angle)
                * strap.calibrated_axis
        } else {
            axis
        };
        // Recomputed from the calibration each time: small steps would vanish in f32.
        let turn = Quat::from_rotation_arc(strap.calibrated_axis, strap.axis);
        alignment.sensor_to_segment = (strap.calibrated * turn.inverse()).normalize();
    }

    /// The gyroscope bias estimate, rad/s, where the channel estimates one (the rest estimator
    /// of §3, or VQF's own).
    pub fn gyro_bias(&self) -> Option<Vec3> {
        match (&self.bias, &self.filter) {
            (Some(estimator), _) => Some(estimator.bias()),
            (None, OrientationFilter::Vqf(vqf)) => Some(vqf.bias()),
            (None, OrientationFilter::Madgwick(_)) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clipped_axis_is_saturation_and_a_noisy_one_is_not() {
        let mut s = Saturation::default();
        // Fast but changing: never saturation, even with repeats on a slow axis.
        for i in 0..100 {
            let g = Vec3::new(2.0 + 1e-4 * i as f32, 0.1, 0.1);
            assert!(!s.update(f64::from(i) * 0.001, g));
            assert!(!s.active());
        }
        // Clipped at 4.36 rad/s (±250 °/s): detected after five repeats, over 0.1 s later.
        let mut ended = false;
        for i in 100..200 {
            let g = if i < 150 {
                Vec3::new(4.36, 0.3, 0.0)
            } else {
                Vec3::new(3.0 - 1e-3 * i as f32, 0.3, 0.0)
            };
            ended |= s.update(f64::from(i) * 0.001, g);
            if i == 110 {
                assert!(s.active());
            }
        }
        assert!(
            !ended,
            "the episode lasts 0.1 s after the last clipped sample"
        );
        for i in 200..400 {
            ended |= s.update(f64::from(i) * 0.001, Vec3::new(1e-3 * i as f32, 0.3, 0.0));
        }
        assert!(ended && !s.active());
    }
}
