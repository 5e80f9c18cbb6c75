//! Input hygiene: what reaches the pipeline is finite and in time order.
//!
//! Every sample from outside passes an [`InputGuard`] first. A NaN or infinite reading, or a
//! timestamp that is not after the last one from the same device, is rejected with a counted
//! [`Rejection`] and never passed on. A skeleton joint with a non-finite position is demoted to
//! `NotTracked` (the rest of the frame is still good) and counted.

use std::fmt;

use glam::Vec3;

use crate::imu::ImuSample;
use crate::skeleton::{SkeletonFrame, TrackingState};

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// A field held NaN or an infinity.
    NonFinite {
        /// The field: `"timestamp"`, `"accel"` or `"gyro"`.
        field: &'static str,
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
}

impl RejectionCounts {
    /// Samples and frames dropped altogether.
    pub fn dropped(&self) -> u64 {
        self.non_finite + self.timestamp_not_increasing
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
