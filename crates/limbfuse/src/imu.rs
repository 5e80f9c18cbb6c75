//! One reading of a 6-axis IMU (accelerometer, gyroscope, thermometer), e.g. an MPU-6050 [§3].

use glam::Vec3;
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
