//! One reading of a 6-axis IMU (accelerometer, gyroscope, thermometer), e.g. an MPU-6050 [§3],
//! and one orientation from a device that fuses its own (a SlimeVR tracker, a phone).

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// One IMU reading in SI units, in the sensor's own frame.
///
/// Devices that report counts or g are converted at the edge (`limbfuse_io`), never here.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Seconds from the session epoch.
    pub timestamp: f64,
    /// Which IMU produced the sample; each device has its own timestamps and state.
    pub device_id: u32,
    /// Specific force in m/s²: at rest the sensor reads +9.81 m/s² pointing up.
    pub accel: Vec3,
    /// Angular velocity in rad/s.
    pub gyro: Vec3,
    /// Die temperature in °C, where the device reports one.
    pub temperature_c: Option<f32>,
}

/// One orientation from a device that runs its own orientation filter (a SlimeVR tracker, a
/// phone running owoTrack), with what else the device sends.
///
/// Fusion takes [`OrientationSample::orientation`] in place of its own filter for the device's
/// segment; calibration, the heading from the camera and the roll work on it as on a filtered
/// orientation. Devices with frames of their own are converted at the edge (`limbfuse_io`), so
/// that the orientation here follows the crate's convention.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientationSample {
    /// Seconds from the session epoch.
    pub timestamp: f64,
    /// Which device produced the sample (the same id space as [`ImuSample::device_id`]).
    pub device_id: u32,
    /// Unit quaternion, sensor frame to the device's earth frame, earth z up. The heading of
    /// that earth frame is the device's own (arbitrary, as a 6-axis filter's): calibration finds
    /// it from the camera.
    pub orientation: Quat,
    /// Linear acceleration in m/s², sensor frame, gravity removed (what fusing devices send),
    /// where the device sends it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<Vec3>,
    /// Angular velocity in rad/s, sensor frame, where the device sends it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_rate: Option<Vec3>,
}
