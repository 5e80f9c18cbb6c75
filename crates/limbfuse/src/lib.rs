//! # limbfuse
//!
//! Engine-agnostic limb tracking that fuses a Kinect-style skeleton camera with wearable IMUs,
//! after G. Glonek and A. Wojciechowski, *Kinect and IMU sensors imprecisions compensation method
//! for human limbs tracking* ("the paper" below). This crate holds the method and nothing else: no
//! devices, no files, no engine. The Bevy plugin `bevy_limbfuse` moves data between these stages
//! and the ECS; `limbfuse_io` reads devices and files; `limbfuse_sim` makes sensor data with a
//! known truth.
//!
//! One module per stage of the paper, each a small type with an `update` method:
//!
//! | stage | module | paper |
//! | --- | --- | --- |
//! | skeleton frames, IMU samples, the stream of both | [`skeleton`], [`imu`], [`event`] | §2, §3 |
//! | input hygiene (NaN, stale timestamps) | [`input`] | – |
//! | depth correction `z' = z + f(z)` | [`depth`] | §4.1, eq. 3 |
//! | least-squares polynomial fit `XᵀX A = XᵀY` | [`polynomial`] | eq. 2 |
//! | joint low-pass, One Euro, Holt filters | [`joint_filter`] | §4.1 |
//! | facing angle α and reliability gate | [`facing`] | §2 eq. 1, §4.1 |
//! | accelerometer temperature gain | [`temperature`] | §3, §4.2, eq. 4 |
//! | gyroscope bias at rest | [`gyro_bias`] | §3 |
//! | Madgwick orientation filter | [`madgwick`] | §4.2 |
//! | VQF orientation filter (Laidig & Seel 2023), the limbfuse method's | [`vqf`] | ours, beside §4.2 |
//! | mounting calibration: an IMU worn any way round, found from the camera | [`mounting`] | ours, beside §3 |
//! | limb fusion: the paper's methods and ours | [`fusion`] | §4.3 |
//! | people in view: a tracker per body, who wears which IMUs | [`people`] | – |
//! | the whole body as humanoid bones, for characters and exporters | [`whole_body`] | – |
//! | every parameter above, with the paper's defaults | [`config`] | – |
//! | rehab exercises: joint angles, repetitions, trunk-lean compensation | [`exercise`] | – |
//!
//! # Coordinates and units
//!
//! Every position in this crate is in **camera space**, the Kinect SDK's skeleton space: metres,
//! right-handed, origin at the sensor, **+z** from the sensor toward the user, **+y** up, **+x** to
//! the sensor's left. A user facing the camera therefore has the left shoulder at a smaller x than
//! the right shoulder. Other conventions (Bevy's world, a dataset's frame) are converted at the
//! edge, by the crate that reads them.
//!
//! Accelerometers are in m/s² (specific force: a sensor at rest reads +9.81 m/s² upward),
//! gyroscopes in rad/s, temperatures in °C, time in seconds as `f64` from a session epoch.
//! Orientations are [`glam::Quat`], sensor frame to earth frame, with the earth frame's z up.
//!
//! # Example
//!
//! ```
//! use limbfuse::depth::DepthCorrection;
//!
//! // The paper's correction moves a joint seen at 4.0 m to 3.65 m (eq. 3).
//! let depth = DepthCorrection::default();
//! assert!((depth.corrected_depth(4.0) - 3.65).abs() < 1e-9);
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it is also true for NaN, which is what
// every range check on outside input needs.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod arm_sides;
pub mod config;
pub mod depth;
pub mod event;
pub mod exercise;
pub mod facing;
pub mod feet;
pub mod fusion;
pub mod gyro_bias;
pub mod imu;
pub mod input;
pub mod joint_filter;
pub mod madgwick;
pub mod mounting;
pub mod people;
pub mod polynomial;
pub mod skeleton;
pub mod temperature;
pub mod vqf;
pub mod whole_body;

pub use glam;

pub use config::{ConfigError, LimbFuseConfig};
pub use event::{ImuPlacement, Segment, SensorEvent};
pub use imu::{ImuSample, OrientationSample};
pub use skeleton::{FloorPlane, Joint, JointId, Side, SkeletonFrame, TrackingState};

/// Standard gravity in m/s², the magnitude an accelerometer at rest reads.
pub const STANDARD_GRAVITY: f32 = 9.806_65;
