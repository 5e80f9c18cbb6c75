//! [`TrackingAlert`]: what the app should tell the user, or react to.

use bevy::prelude::Message;

/// A change in tracking the app may want to show (the paper asks for an alert to turn back to the
/// camera, §4.1) or react to. Read with `MessageReader<TrackingAlert>`.
#[derive(Message, Debug, Clone, PartialEq)]
pub enum TrackingAlert {
    /// The user turned too far from the camera, which can no longer be trusted: ask them to turn
    /// back.
    TurnedAway {
        /// The body.
        body_id: u32,
        /// The facing angle α, degrees, where both shoulders were seen.
        alpha_deg: Option<f32>,
    },
    /// The user is back within range.
    BackInRange {
        /// The body.
        body_id: u32,
        /// The facing angle α, degrees.
        alpha_deg: Option<f32>,
    },
    /// No skeleton frame for a while.
    KinectLost,
    /// Skeleton frames again.
    KinectBack,
    /// No sample from this IMU for a while.
    ImuLost {
        /// The IMU.
        device_id: u32,
    },
    /// Samples from this IMU again.
    ImuBack {
        /// The IMU.
        device_id: u32,
    },
    /// A body's T-pose calibration is done.
    CalibrationDone {
        /// The body.
        body_id: u32,
    },
    /// A source failed (its reason is also in `TrackingStatus`).
    SourceFailed {
        /// The source's name.
        source: String,
        /// Why.
        reason: String,
    },
}
