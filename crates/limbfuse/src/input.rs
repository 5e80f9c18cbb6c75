//! Input hygiene: what reaches the pipeline is finite and in time order.
//!
//! Every sample from outside passes an [`InputGuard`] first. A NaN or infinite reading, or a
//! timestamp that is not after the last one from the same device, is rejected with a counted
//! [`Rejection`] and never passed on. A skeleton joint with a non-finite position is demoted to
//! `NotTracked` (the rest of the frame is still good) and counted. An orientation from a device
//! that fuses its own is also rejected when its quaternion is not of unit length.

use std::fmt;

use glam::Vec3;

use crate::imu::{ImuSample, OrientationSample};
use crate::skeleton::{SkeletonFrame, TrackingState};

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// A field held NaN or an infinity.
    NonFinite {
        /// The field: `"timestamp"`, `"accel"` or `"gyro"`; for an orientation sample
        /// `"orientation"`, `"acceleration"` or `"rotation_rate"`.
        field: &'static str,
    },
    /// An orientation's quaternion is too far from unit length to be a rotation.
    NotUnit {
        /// Its length.
        length: f32,
    },
    /// The timestamp is not after the last accepted one from the same device.
    TimestampNotIncreasing {
        /// The last accepted timestamp, s.
        last: f64,
        /// This sample's timestamp, s.
        got: f64,
    },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::NonFinite { field } => write!(f, "{field} is not a finite number"),
            Rejection::NotUnit { length } => {
                write!(f, "the orientation's length is {length}, not 1")
            }
            Rejection::TimestampNotIncreasing { last, got } => write!(
                f,
                "timestamp {got} s is not after the last accepted one, {last} s"
            ),
        }
    }
}

/// How many samples were rejected or repaired, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct RejectionCounts {
    /// IMU samples or skeleton frames dropped for a non-finite timestamp or reading.
    pub non_finite: u64,
    /// Samples or frames dropped because their timestamp was not after the last one.
    pub timestamp_not_increasing: u64,
    /// Skeleton joints demoted to `NotTracked` for a non-finite position.
    pub non_finite_joints: u64,
    /// IMU temperatures dropped (set to `None`) for being non-finite.
    pub non_finite_temperatures: u64,
    /// Orientation samples dropped for a quaternion not of unit length.
    pub non_unit_orientations: u64,
}

impl RejectionCounts {
    /// Samples and frames dropped altogether.
    pub fn dropped(&self) -> u64 {
        self.non_finite + self.timestamp_not_increasing + self.non_unit_orientations
    }
}

/// Checks samples from outside before the pipeline sees them, per device.
///
/// ```
/// use limbfuse::glam::Vec3;
/// use limbfuse::input::{InputGuard, Rejection};
/// use limbfuse::ImuSample;
///
/// let mut guard = InputGuard::default();
/// let sample = ImuSample {
///     timestamp: 1.0,
///     device_id: 0,
///     accel: Vec3::new(0.0, 0.0, 9.81),
///     gyro: Vec3::ZERO,
///     temperature_c: Some(25.0),
/// };
/// assert!(guard.check_imu(sample).is_ok());
/// // The same timestamp again is rejected and counted.
/// assert!(matches!(guard.check_imu(sample), Err(Rejection::TimestampNotIncreasing { .. })));
/// assert_eq!(guard.counts().timestamp_not_increasing, 1);
/// ```
#[derive(Debug, Clone, Default)]
pub struct InputGuard {
    // (device or body id, last timestamp): a handful of devices, searched faster than hashed.
    last_imu: Vec<(u32, f64)>,
    last_skeleton: Vec<(u32, f64)>,
    counts: RejectionCounts,
}

impl InputGuard {
    /// Accepts an IMU sample, possibly with its temperature dropped, or rejects it.
    pub fn check_imu(&mut self, mut sample: ImuSample) -> Result<ImuSample, Rejection> {
        self.accept_imu(&mut sample)?;
        Ok(sample)
    }

    /// [`InputGuard::check_imu`] in place: on `Ok` the sample is accepted (its temperature
    /// dropped if it was not finite); on `Err` it is rejected and left as it was.
    pub fn accept_imu(&mut self, sample: &mut ImuSample) -> Result<(), Rejection> {
        let non_finite = if !sample.timestamp.is_finite() {
            Some("timestamp")
        } else if !sample.accel.is_finite() {
            Some("accel")
        } else if !sample.gyro.is_finite() {
            Some("gyro")
        } else {
            None
        };
        if let Some(field) = non_finite {
            self.counts.non_finite += 1;
            return Err(Rejection::NonFinite { field });
        }
        check_order(
            &mut self.last_imu,
            &mut self.counts,
            sample.device_id,
            sample.timestamp,
        )?;
        if sample.temperature_c.is_some_and(|t| !t.is_finite()) {
            sample.temperature_c = None;
            self.counts.non_finite_temperatures += 1;
        }
        Ok(())
    }

    /// A quaternion's length may be off 1 by this much, for the rounding of a device's `f32`
    /// arithmetic and encoding (SlimeVR sends `f32`; its trackers' lengths are within 1e-6);
    /// beyond it the sample is no rotation. Accepted ones are normalised.
    pub const UNIT_TOLERANCE: f32 = 1e-3;

    /// Accepts an orientation sample, its quaternion normalised, or rejects it: a non-finite
    /// field, a quaternion whose length is off 1 by more than [`InputGuard::UNIT_TOLERANCE`], or
    /// a timestamp not after the device's last (orientation and IMU samples share the order
    /// check of their device id).
    pub fn check_orientation(
        &mut self,
        mut sample: OrientationSample,
    ) -> Result<OrientationSample, Rejection> {
        let non_finite = if !sample.timestamp.is_finite() {
            Some("timestamp")
        } else if !sample.orientation.is_finite() {
            Some("orientation")
        } else if sample.acceleration.is_some_and(|a| !a.is_finite()) {
            Some("acceleration")
        } else if sample.rotation_rate.is_some_and(|w| !w.is_finite()) {
            Some("rotation_rate")
        } else {
            None
        };
        if let Some(field) = non_finite {
            self.counts.non_finite += 1;
            return Err(Rejection::NonFinite { field });
        }
        let length = sample.orientation.length();
        if !((length - 1.0).abs() <= Self::UNIT_TOLERANCE) {
            self.counts.non_unit_orientations += 1;
            return Err(Rejection::NotUnit { length });
        }
        check_order(
            &mut self.last_imu,
            &mut self.counts,
            sample.device_id,
            sample.timestamp,
        )?;
        sample.orientation = sample.orientation.normalize();
        Ok(sample)
    }

    /// Accepts a skeleton frame, with non-finite joints demoted to `NotTracked`, or rejects it.
    pub fn check_skeleton(&mut self, mut frame: SkeletonFrame) -> Result<SkeletonFrame, Rejection> {
        if !frame.timestamp.is_finite() {
            self.counts.non_finite += 1;
            return Err(Rejection::NonFinite { field: "timestamp" });
        }
        check_order(
            &mut self.last_skeleton,
            &mut self.counts,
            frame.body_id,
            frame.timestamp,
        )?;
        for joint in frame.joints.iter_mut() {
            if !joint.position.is_finite() {
                joint.position = Vec3::ZERO;
                joint.state = TrackingState::NotTracked;
                self.counts.non_finite_joints += 1;
            }
        }
        Ok(frame)
    }

    /// What was rejected so far.
    pub fn counts(&self) -> RejectionCounts {
        self.counts
    }
}

/// Devices (and bodies) whose timestamps are checked for order.
const MAX_IDS: usize = 64;

fn check_order(
    last: &mut Vec<(u32, f64)>,
    counts: &mut RejectionCounts,
    device: u32,
    timestamp: f64,
) -> Result<(), Rejection> {
    match last.iter_mut().find(|(id, _)| *id == device) {
        Some((_, previous)) if timestamp <= *previous => {
            counts.timestamp_not_increasing += 1;
            Err(Rejection::TimestampNotIncreasing {
                last: *previous,
                got: timestamp,
            })
        }
        Some((_, previous)) => {
            *previous = timestamp;
            Ok(())
        }
        None => {
            // Ids past the limit are not order-checked; a stream inventing ids cannot grow this.
            if last.len() < MAX_IDS {
                last.push((device, timestamp));
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Joint, JointId};
    use glam::Quat;

    fn imu(t: f64, device: u32) -> ImuSample {
        ImuSample {
            timestamp: t,
            device_id: device,
            accel: Vec3::new(0.0, 0.0, 9.81),
            gyro: Vec3::ZERO,
            temperature_c: Some(25.0),
        }
    }

    #[test]
    fn non_finite_imu_fields_are_rejected_and_named() {
        let mut guard = InputGuard::default();
        let mut s = imu(f64::NAN, 0);
        assert_eq!(
            guard.check_imu(s),
            Err(Rejection::NonFinite { field: "timestamp" })
        );
        s = imu(1.0, 0);
        s.accel.y = f32::INFINITY;
        assert_eq!(
            guard.check_imu(s),
            Err(Rejection::NonFinite { field: "accel" })
        );
        s = imu(1.0, 0);
        s.gyro.z = f32::NEG_INFINITY;
        assert_eq!(
            guard.check_imu(s),
            Err(Rejection::NonFinite { field: "gyro" })
        );
        assert_eq!(guard.counts().non_finite, 3);
        // Rejected samples did not advance the device's clock.
        assert!(guard.check_imu(imu(0.5, 0)).is_ok());
    }

    #[test]
    fn a_bad_temperature_is_dropped_not_the_sample() {
        let mut guard = InputGuard::default();
        let mut s = imu(1.0, 0);
        s.temperature_c = Some(f32::NAN);
        assert_eq!(guard.check_imu(s).unwrap().temperature_c, None);
        assert_eq!(guard.counts().non_finite_temperatures, 1);
        assert_eq!(guard.counts().dropped(), 0);
    }

    #[test]
    fn time_order_is_per_device() {
        let mut guard = InputGuard::default();
        assert!(guard.check_imu(imu(2.0, 0)).is_ok());
        assert!(
            guard.check_imu(imu(1.0, 1)).is_ok(),
            "another device has its own clock"
        );
        assert!(guard.check_imu(imu(1.5, 0)).is_err());
        assert!(guard.check_imu(imu(2.0, 0)).is_err());
        assert!(guard.check_imu(imu(2.01, 0)).is_ok());
        assert_eq!(guard.counts().timestamp_not_increasing, 2);
    }

    fn orientation(t: f64, q: Quat) -> OrientationSample {
        OrientationSample {
            timestamp: t,
            device_id: 7,
            orientation: q,
            acceleration: None,
            rotation_rate: None,
        }
    }

    #[test]
    fn orientations_must_be_finite_unit_and_in_order() {
        let mut guard = InputGuard::default();
        let turned = Quat::from_rotation_z(0.5);
        // Slightly off unit (f32 rounding): accepted, normalised.
        let ok = guard
            .check_orientation(orientation(1.0, turned * 1.0005))
            .unwrap();
        assert!((ok.orientation.length() - 1.0).abs() < 1e-6);
        assert!(ok.orientation.angle_between(turned) < 1e-3);
        let err = guard.check_orientation(orientation(2.0, turned * 1.01));
        assert!(matches!(err, Err(Rejection::NotUnit { .. })), "{err:?}");
        let zero = guard.check_orientation(orientation(2.0, Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)));
        assert!(matches!(zero, Err(Rejection::NotUnit { .. })));
        let nan = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
        assert_eq!(
            guard.check_orientation(orientation(2.0, nan)),
            Err(Rejection::NonFinite {
                field: "orientation"
            })
        );
        let mut s = orientation(2.0, turned);
        s.rotation_rate = Some(Vec3::new(0.0, f32::INFINITY, 0.0));
        assert_eq!(
            guard.check_orientation(s),
            Err(Rejection::NonFinite {
                field: "rotation_rate"
            })
        );
        s.rotation_rate = None;
        s.acceleration = Some(Vec3::NAN);
        assert_eq!(
            guard.check_orientation(s),
            Err(Rejection::NonFinite {
                field: "acceleration"
            })
        );
        // The device's clock is shared with its IMU samples.
        assert!(guard.check_imu(imu(3.0, 7)).is_ok());
        assert!(guard.check_orientation(orientation(2.5, turned)).is_err());
        assert!(guard.check_orientation(orientation(3.5, turned)).is_ok());
        let counts = guard.counts();
        assert_eq!(counts.non_unit_orientations, 2);
        assert_eq!(counts.non_finite, 3);
        assert_eq!(counts.timestamp_not_increasing, 1);
        assert_eq!(counts.dropped(), 6);
    }

    #[test]
    fn skeleton_frames_keep_their_good_joints() {
        let mut guard = InputGuard::default();
        let mut frame = SkeletonFrame::empty(1.0, 3);
        *frame.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(f32::NAN, 1.0, 2.0));
        *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(0.1, 1.0, 2.0));
        let ok = guard.check_skeleton(frame.clone()).unwrap();
        assert_eq!(
            ok.joint(JointId::ElbowLeft).state,
            TrackingState::NotTracked
        );
        assert!(ok.joint(JointId::ElbowLeft).position.is_finite());
        assert_eq!(ok.joint(JointId::WristLeft).state, TrackingState::Tracked);
        assert_eq!(guard.counts().non_finite_joints, 1);
        assert!(guard.check_skeleton(frame).is_err(), "same timestamp again");
    }
}
