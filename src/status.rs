//! [`TrackingStatus`]: how each source is doing, how fast samples arrive, what was rejected.

use std::collections::BTreeMap;

use bevy::prelude::{ReflectDefault, ReflectResource, Resource};
use bevy::reflect::Reflect;
use limbfuse::fusion::{CalibrationWait, SavedCalibrationCheck};
use limbfuse::input::RejectionCounts;

use crate::restart::CalibrationFileStatus;
use crate::source::{SourceId, SourceState};

/// One source's state and counters (defined with the sources in [`limbfuse_io::source`]).
pub use limbfuse_io::source::SourceStatus;

/// The state of tracking, updated every frame in `LimbFuseSystems::Publish`.
#[derive(Reflect, Resource, Debug, Clone, Default, PartialEq)]
#[reflect(Resource, Debug, Default, PartialEq)]
pub struct TrackingStatus {
    /// Every source, in the order they were added, with its id, state, events delivered, events
    /// dropped by a full channel, and malformed input (garbage serial lines, bad datagrams)
    /// counted and skipped. Empty: no source is configured.
    pub sources: Vec<SourceStatus>,
    /// Skeleton frames per second over the last second of session time.
    pub kinect_rate_hz: f32,
    /// Samples per second over the last second, per IMU device id.
    pub imu_rates_hz: BTreeMap<u32, f32>,
    /// Samples rejected before fusion, by reason (NaN, infinity, timestamps out of order).
    pub rejections: RejectionCounts,
    /// IMU samples from devices no placement names.
    pub unknown_devices: u64,
    /// The newest config error (file, line, field), while the previous config stays in force.
    pub config_error: Option<String>,
    /// Configs applied since start (the first is 1).
    pub configs_applied: u32,
    /// Each tracked body's calibration and what the method estimated, in body id order.
    pub bodies: Vec<BodyStatus>,
    /// The saved calibration file, where one is configured
    /// ([`LimbFusePlugins::with_calibration_file`](crate::LimbFusePlugins::with_calibration_file)):
    /// which IMU sets were restored from it, saves, the last problem.
    pub calibration_file: Option<CalibrationFileStatus>,
}

/// One body's tracking state in [`TrackingStatus`].
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct BodyStatus {
    /// The body.
    pub body_id: u32,
    /// The IMU set it wears, if any.
    pub imu_set: Option<usize>,
    /// What each arm's calibration waits for (left, right); `None` once the arm is calibrated.
    pub calibration_wait: [Option<CalibrationWait>; 2],
    /// How each arm's calibration restored from the saved calibration file fared (left, right):
    /// being checked against the camera's bone lengths, kept, or rejected (someone else, or a
    /// moved camera: the arm calibrates from the pose); `None` where nothing was restored.
    pub saved_calibration: [Option<SavedCalibrationCheck>; 2],
    /// Kinect's latency as the method estimated it from the data, s (`None` before the arms have
    /// moved enough, and under methods that do not estimate it).
    pub kinect_latency_s: Option<f64>,
    /// How many times the camera swapped the body's left and right (a webcam's pose network
    /// taking the front for the back) since the arms' IMUs were aligned, each put right by them
    /// (`limbfuse::arm_sides`; needs IMUs on both arms).
    pub camera_side_swaps: u64,
}

impl TrackingStatus {
    /// The source with this id, while it is in [`crate::Sources`].
    pub fn source(&self, id: SourceId) -> Option<&SourceStatus> {
        self.sources.iter().find(|s| s.id == id)
    }

    /// Whether any source is delivering or about to.
    pub fn has_live_source(&self) -> bool {
        self.sources
            .iter()
            .any(|s| matches!(s.state, SourceState::Starting | SourceState::Running))
    }
}
