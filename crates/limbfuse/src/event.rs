//! The kinds of sample that enter the pipeline, in one stream ordered by time.

use serde::{Deserialize, Serialize};

use crate::imu::{ImuSample, OrientationSample};
use crate::skeleton::{FloorPlane, Side, SkeletonFrame};

/// A skeleton frame, an IMU sample, an orientation fused by a device, or the floor the camera
/// sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SensorEvent {
    /// A skeleton frame from the camera (boxed: a frame is seven times the size of an IMU
    /// sample, and most events of a stream are IMU samples).
    Skeleton(Box<SkeletonFrame>),
    /// A sample from one IMU.
    Imu(ImuSample),
    /// An orientation from a device that fuses its own (a SlimeVR tracker).
    Orientation(OrientationSample),
    /// The floor as the camera sees it (Kinect's floor clip plane), where the camera reports
    /// one: sent when it changes (and now and then), not with every frame. The limbs' fusion
    /// does not use it; the feet's rest is measured against it ([`crate::feet`]) and the
    /// character outputs stand on it ([`FloorPlane`]).
    Floor(FloorPlane),
}

impl SensorEvent {
    /// The event's timestamp, s.
    pub fn timestamp(&self) -> f64 {
        match self {
            SensorEvent::Skeleton(frame) => frame.timestamp,
            SensorEvent::Imu(sample) => sample.timestamp,
            SensorEvent::Orientation(sample) => sample.timestamp,
            SensorEvent::Floor(floor) => floor.timestamp,
        }
    }

    /// The event's timestamp, to move it (a recording replayed from a later start, a script
    /// shifted in time).
    pub fn timestamp_mut(&mut self) -> &mut f64 {
        match self {
            SensorEvent::Skeleton(frame) => &mut frame.timestamp,
            SensorEvent::Imu(sample) => &mut sample.timestamp,
            SensorEvent::Orientation(sample) => &mut sample.timestamp,
            SensorEvent::Floor(floor) => &mut floor.timestamp,
        }
    }

    /// The device an IMU or orientation sample came from; `None` for a skeleton frame or a
    /// floor.
    pub fn device_id(&self) -> Option<u32> {
        match self {
            SensorEvent::Skeleton(_) | SensorEvent::Floor(_) => None,
            SensorEvent::Imu(sample) => Some(sample.device_id),
            SensorEvent::Orientation(sample) => Some(sample.device_id),
        }
    }
}

/// A limb segment an IMU can be strapped to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Segment {
    /// Shoulder to elbow.
    UpperArm,
    /// Elbow to wrist.
    Forearm,
}

/// Which IMU sits on which segment.
///
/// The sensor is assumed strapped with its x axis along the bone, pointing away from the body
/// (toward the elbow on the upper arm, toward the wrist on the forearm); its rotation about the
/// bone is free, and calibration finds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct ImuPlacement {
    /// The IMU's [`ImuSample::device_id`] (or [`crate::imu::OrientationSample::device_id`]).
    pub device_id: u32,
    /// Which arm.
    pub side: Side,
    /// Which segment of it.
    pub segment: Segment,
}

impl ImuPlacement {
    /// The usual four: left upper arm 0, left forearm 1, right upper arm 2, right forearm 3.
    pub fn both_arms() -> Vec<ImuPlacement> {
        let mut placements = Vec::new();
        for (i, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            for (j, segment) in [Segment::UpperArm, Segment::Forearm]
                .into_iter()
                .enumerate()
            {
                placements.push(ImuPlacement {
                    device_id: (2 * i + j) as u32,
                    side,
                    segment,
                });
            }
        }
        placements
    }
}
