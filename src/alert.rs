//! [`TrackingAlert`]: what the app should tell the user, or react to.

use bevy::prelude::Message;
use bevy::reflect::Reflect;
use limbfuse::Side;
use limbfuse::fusion::CalibrationWait;
use limbfuse_io::source::SourceId;

/// A change in tracking the app may want to show (the paper asks for an alert to turn back to the
/// camera, §4.1) or react to. Read with `MessageReader<TrackingAlert>`.
#[derive(Reflect, Message, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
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
    /// A body's calibration is done: at least one arm is calibrated and tracked.
    CalibrationDone {
        /// The body.
        body_id: u32,
    },
    /// An arm's calibration waits for something the user can do: to be seen by the camera, to
    /// hold still, or for an IMU to send. Sent for the body that wears the IMUs, once a new reason
    /// has lasted half a second; `TrackingStatus::bodies` has the reason at every frame.
    CalibrationWaiting {
        /// The body.
        body_id: u32,
        /// The arm.
        side: Side,
        /// What for ([`CalibrationWait::describe`] says it in words).
        reason: CalibrationWait,
    },
    /// An arm is calibrated but an IMU on it is finding how it is worn
    /// (`mounting: Find`, or after a mounting reset): ask the user to drop the arm to the side and
    /// raise it again. The arm follows the camera until then. Sent once each time, for the body
    /// that wears the IMUs.
    MountingWaiting {
        /// The body.
        body_id: u32,
        /// The arm.
        side: Side,
    },
    /// An IMU set is now worn by `body_id`: bound by its rule, taken over on the motion
    /// evidence, or followed through a camera re-identification (`from` the old id).
    ImusWorn {
        /// The set's index in [`ImuSets`](crate::ImuSets).
        set: usize,
        /// Who wears it now.
        body_id: u32,
        /// Who wore it before, if anybody.
        from: Option<u32>,
    },
    /// A source failed (its reason is also in `TrackingStatus`).
    SourceFailed {
        /// The source's id in [`Sources`](crate::Sources).
        id: SourceId,
        /// The source's name.
        source: String,
        /// Why.
        reason: String,
    },
    /// A camera source's frames stopped giving a pose: no person in view, the person left the
    /// frame, a corrupt frame, the camera gone (`reason` says which). Sent once when it starts
    /// or its reason changes; tracking resumes by itself when a person is seen again, with
    /// [`TrackingAlert::CameraSeesPerson`].
    CameraSeesNoPerson {
        /// The source's id in [`Sources`](crate::Sources).
        id: SourceId,
        /// The source's name.
        source: String,
        /// Why, e.g. "no person in view".
        reason: String,
    },
    /// A camera source gives a pose again after [`TrackingAlert::CameraSeesNoPerson`].
    CameraSeesPerson {
        /// The source's id in [`Sources`](crate::Sources).
        id: SourceId,
        /// The source's name.
        source: String,
    },
}
