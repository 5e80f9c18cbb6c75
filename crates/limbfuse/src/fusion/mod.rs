//! Limb fusion [§4.3]: Kinect and IMUs together give what neither has alone. The IMUs give each
//! segment's rotation, including the roll along the bone that Kinect cannot see; Kinect gives the
//! heading a 6-axis IMU cannot see, and anchors the chain in space.
//!
//! A [`LimbTracker`] takes the sensor stream of one body in time order and keeps both arms'
//! poses. Six methods are offered, the paper's two among them, so they can be compared on the same
//! data (`limbfuse eval paper`):
//!
//! | method | Kinect path | IMU path | fusion |
//! | --- | --- | --- | --- |
//! | [`FusionMethod::KinectRaw`] | as reported | – | Kinect joints only |
//! | [`FusionMethod::KinectCorrected`] | depth (eq. 3), joint filter | – | Kinect joints only |
//! | [`FusionMethod::ImuOnly`] | calibration only | eq. 4, gyro bias, Madgwick | IMU chain from the calibrated shoulders |
//! | [`FusionMethod::Kalkbrenner`] | as reported | Madgwick | Kalman filter on joint positions, Kinect as the measurement |
//! | [`FusionMethod::Compensated`] | depth (eq. 3), joint filter, facing gate | eq. 4, Madgwick | as Kalkbrenner, with Kinect's weight lowered while the gate says unreliable |
//! | [`FusionMethod::Limbfuse`] | depth (eq. 2 inverted), joint filter, facing gate, hidden shoulder mirrored | eq. 4, VQF (its own gyro bias) | orientation-based: IMU segment directions on the shoulder, which is tracked and brought to the present ([`shoulder`]); each IMU's heading and strap axis refined by Kinect while reliable, compared at Kinect's latency, which is estimated from the data ([`latency`]); bone lengths averaged over the session |
//!
//! Every method calibrates each arm from its first still pose ([`calibration`]): bone lengths,
//! shoulder positions, and each IMU's heading and strap roll. None reads a simulator's truth. An
//! arm without IMUs follows the camera under every method that uses it.

// The stages every method shares, then one module per back end, each owning its per-arm state:
// `kinect_only` (kinect_raw, kinect_corrected), `imu_only`, `kalkbrenner` (kalkbrenner,
// compensated) and `limbfuse`.
pub mod calibration;
pub mod imu_channel;
mod imu_only;
mod kalkbrenner;
mod kinect_only;
pub mod latency;
mod limbfuse;
pub mod position_kalman;
pub mod restart;
pub mod shoulder;
pub mod shoulder_placement;
#[cfg(test)]
mod synthetic;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::arm_sides::{ArmSides, ImuBones};
use crate::config::LimbFuseConfig;
use crate::depth::DepthCorrection;
use crate::event::{ImuPlacement, Segment, SensorEvent};
use crate::facing::{FacingDecision, FacingGate};
use crate::feet::StandingFeet;
use crate::imu::{ImuSample, OrientationSample};
use crate::input::{InputGuard, RejectionCounts};
use crate::joint_filter::SkeletonFilter;
use crate::mounting::Mounting;
use crate::skeleton::{FloorPlane, JointId, Side, SkeletonFrame, TrackingState};

pub use calibration::CalibrationWait;
use calibration::{ArmCalibration, ArmCalibrator, CalibrationStep, align_imu};
pub use imu_channel::OrientationFilterKind;
use imu_channel::{ImuChannel, PendingHeading};
use imu_only::ImuChain;
use kalkbrenner::KalkbrennerArm;
use kinect_only::KinectArm;
pub use kinect_only::bone_rotation;
use limbfuse::{KinectLatency, LimbfuseArm, reflect_hidden_shoulder};
pub use restart::{
    Reset, RestoreError, SavedArm, SavedCalibration, SavedCalibrationCheck, SavedImu,
};
use shoulder_placement::{ArmJointView, CameraDepth, ShoulderFix};

/// The fusion methods limbfuse can run; see the module docs for what each does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum FusionMethod {
    /// Kinect's joints as reported.
    KinectRaw,
    /// Kinect's joints after the paper's Kinect corrections.
    KinectCorrected,
    /// The IMU chain alone, from the shoulders found at calibration.
    ImuOnly,
    /// Kalkbrenner et al.'s position-based fusion, as the paper re-implemented it.
    Kalkbrenner,
    /// The paper's method: Kalkbrenner with the corrections and the facing gate.
    Compensated,
    /// limbfuse's own orientation-based fusion (the default).
    #[default]
    Limbfuse,
}

impl FusionMethod {
    /// Every method, single-device rows first.
    pub const ALL: [FusionMethod; 6] = [
        FusionMethod::KinectRaw,
        FusionMethod::KinectCorrected,
        FusionMethod::ImuOnly,
        FusionMethod::Kalkbrenner,
        FusionMethod::Compensated,
        FusionMethod::Limbfuse,
    ];

    /// The method's name as the CLI and reports spell it, e.g. `"kalkbrenner"`.
    pub fn name(self) -> &'static str {
        match self {
            FusionMethod::KinectRaw => "kinect_raw",
            FusionMethod::KinectCorrected => "kinect_corrected",
            FusionMethod::ImuOnly => "imu_only",
            FusionMethod::Kalkbrenner => "kalkbrenner",
            FusionMethod::Compensated => "compensated",
            FusionMethod::Limbfuse => "limbfuse",
        }
    }

    /// The method named `name`, as [`FusionMethod::name`] spells it.
    pub fn from_name(name: &str) -> Option<FusionMethod> {
        FusionMethod::ALL.into_iter().find(|m| m.name() == name)
    }

    fn stages(self) -> Stages {
        let none = Stages {
            depth: DepthStage::Off,
            joint_filter: false,
            gate: false,
            temperature: false,
            gyro_bias: false,
            orientation: OrientationFilterKind::Madgwick,
            back_end: BackEnd::KinectOnly,
        };
        match self {
            FusionMethod::KinectRaw => none,
            FusionMethod::KinectCorrected => Stages {
                depth: DepthStage::Paper,
                joint_filter: true,
                ..none
            },
            FusionMethod::ImuOnly => Stages {
                // Only the calibration (the shoulder anchor) uses Kinect.
                depth: DepthStage::Inverted,
                temperature: true,
                gyro_bias: true,
                back_end: BackEnd::ImuOnly,
                ..none
            },
            FusionMethod::Kalkbrenner => Stages {
                back_end: BackEnd::Kalkbrenner,
                ..none
            },
            FusionMethod::Compensated => Stages {
                depth: DepthStage::Paper,
                joint_filter: true,
                gate: true,
                temperature: true,
                back_end: BackEnd::Kalkbrenner,
                ..none
            },
            FusionMethod::Limbfuse => Stages {
                depth: DepthStage::Inverted,
                joint_filter: true,
                gate: true,
                temperature: true,
                // VQF estimates the bias itself, at rest and in motion.
                gyro_bias: false,
                orientation: OrientationFilterKind::Vqf,
                back_end: BackEnd::Limbfuse,
            },
        }
    }
}

/// How a method corrects Kinect's depth [§4.1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DepthStage {
    Off,
    /// The paper's eq. 3.
    Paper,
    /// The error model inverted ([`DepthCorrection::inverted_depth`]).
    Inverted,
}

/// The stages a method runs: its Kinect path, its IMU path and the back end that fuses them (the
/// module docs' table).
#[derive(Debug, Clone, Copy)]
struct Stages {
    depth: DepthStage,
    /// Kinect's joint filter [§4.1].
    joint_filter: bool,
    /// Whether the facing gate [§4.1] lowers Kinect's weight in the position back end (the
    /// paper's method; the limbfuse back end reads the gate on its own).
    gate: bool,
    /// The accelerometer's temperature gain (eq. 4).
    temperature: bool,
    /// The gyroscope's bias removed at rest [§3].
    gyro_bias: bool,
    /// The orientation filter [§4.2].
    orientation: OrientationFilterKind,
    back_end: BackEnd,
}

/// What fuses the two paths; each back end is a module of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BackEnd {
    /// The camera's arm (`kinect_only`).
    KinectOnly,
    /// The IMU chain on the calibrated shoulder (`imu_only`).
    ImuOnly,
    /// Kalman filters on the joints' positions (`kalkbrenner`).
    Kalkbrenner,
    /// Orientation-based, ours (`limbfuse`).
    Limbfuse,
}

/// Parameters of calibration and fusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// The method.
    pub method: FusionMethod,
    /// How long an arm must be still for its calibration, s (a T-pose is best; any still pose
    /// works). A window still for 80 % of this when the arm moves off calibrates too.
    pub calibration_s: f64,
    /// Standard deviation of a tracked Kinect joint for the Kalman filters, m (Kinect v1: 1–3 cm).
    pub kinect_sigma_m: f32,
    /// Growth of the joint variance between Kinect frames, m²/s (how fast IMU prediction drifts).
    pub process_noise_m2_per_s: f32,
    /// Weight of an `Inferred` joint relative to a `Tracked` one, (0, 1].
    pub inferred_weight: f32,
    /// Weight of Kinect while the facing gate says unreliable, (0, 1] (compensated method).
    pub turned_away_weight: f32,
    /// Kinect's skeleton latency, s: where the limbfuse method starts. It estimates the latency
    /// from the data ([`latency`]) once the arms have moved.
    pub kinect_latency_s: f64,
    /// Time constant with which Kinect corrects each IMU's heading, s (limbfuse method).
    pub heading_tau_s: f64,
    /// Standard deviation of the shoulder's acceleration while the trunk is still, m/s², in the
    /// shoulder's track ([`shoulder`], limbfuse method).
    pub shoulder_still_accel_m_s2: f32,
    /// Standard deviation of the shoulder's acceleration while the trunk moves, m/s².
    pub shoulder_moving_accel_m_s2: f32,
    /// Time constant with which Kinect refines each IMU's strap axis, s (limbfuse method).
    pub axis_tau_s: f64,
    /// How the IMUs are worn: x along the bone (the default), or any way round, found from a
    /// movement after the calibration pose ([`crate::mounting`], limbfuse method).
    pub mounting: Mounting,
    /// Whether the camera measures depth: a webcam's is only guessed, and the limbfuse method
    /// then measures the shoulder's distance again from the arm's IMUs ([`shoulder_placement`]).
    pub camera_depth: CameraDepth,
    /// Read and ignored: session files and configs written before the shoulder track replaced
    /// the shoulder low-pass carry its cut-off, and stay readable.
    #[doc(hidden)]
    #[serde(
        rename = "shoulder_cutoff_hz",
        skip_serializing,
        deserialize_with = "legacy_number"
    )]
    pub legacy_shoulder_cutoff_hz: Option<f64>,
}

/// A plain number, as the old field was written.
fn legacy_number<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    f64::deserialize(d).map(Some)
}

impl Default for FusionConfig {
    fn default() -> Self {
        FusionConfig {
            method: FusionMethod::Limbfuse,
            calibration_s: 2.5,
            kinect_sigma_m: 0.02,
            process_noise_m2_per_s: 0.0025,
            inferred_weight: 0.25,
            turned_away_weight: 0.01,
            kinect_latency_s: 0.06,
            heading_tau_s: 2.0,
            shoulder_still_accel_m_s2: 0.3,
            shoulder_moving_accel_m_s2: 6.0,
            axis_tau_s: 10.0,
            mounting: Mounting::AlongBone,
            camera_depth: CameraDepth::Measured,
            legacy_shoulder_cutoff_hz: None,
        }
    }
}

impl FusionConfig {
    /// The first parameter outside its range, with the reason.
    pub fn invalid_parameter(&self) -> Option<(&'static str, &'static str)> {
        let unit = |w: f32| w > 0.0 && w <= 1.0;
        if !(self.calibration_s > 0.0 && self.calibration_s.is_finite()) {
            return Some(("calibration_s", "must be a positive number of seconds"));
        }
        if !(self.kinect_sigma_m > 0.0 && self.kinect_sigma_m.is_finite()) {
            return Some(("kinect_sigma_m", "must be a positive distance"));
        }
        if !(self.process_noise_m2_per_s > 0.0 && self.process_noise_m2_per_s.is_finite()) {
            return Some(("process_noise_m2_per_s", "must be positive"));
        }
        if !unit(self.inferred_weight) {
            return Some(("inferred_weight", "must be above 0 and at most 1"));
        }
        if !unit(self.turned_away_weight) {
            return Some(("turned_away_weight", "must be above 0 and at most 1"));
        }
        if !(self.kinect_latency_s >= 0.0 && self.kinect_latency_s < 0.3) {
            return Some(("kinect_latency_s", "must be between 0 and 0.3 s"));
        }
        if !(self.heading_tau_s > 0.0 && self.heading_tau_s.is_finite()) {
            return Some(("heading_tau_s", "must be a positive number of seconds"));
        }
        if !(self.axis_tau_s > 0.0 && self.axis_tau_s.is_finite()) {
            return Some(("axis_tau_s", "must be a positive number of seconds"));
        }
        if !(self.shoulder_still_accel_m_s2 > 0.0 && self.shoulder_still_accel_m_s2.is_finite()) {
            return Some((
                "shoulder_still_accel_m_s2",
                "must be a positive acceleration in m/s²",
            ));
        }
        if !(self.shoulder_moving_accel_m_s2 >= self.shoulder_still_accel_m_s2
            && self.shoulder_moving_accel_m_s2.is_finite())
        {
            return Some((
                "shoulder_moving_accel_m_s2",
                "must be a finite acceleration of at least shoulder_still_accel_m_s2",
            ));
        }
        None
    }
}

/// Which sensors an arm's pose rests on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum PoseSource {
    /// Kinect alone.
    Kinect,
    /// The IMUs alone.
    Imu,
    /// Both.
    Fused,
}

/// Which sensors a joint's position rests on, as reported to readers of a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Provenance {
    /// The depth camera alone.
    Kinect,
    /// The IMUs alone (the camera is unreliable or lost).
    Imu,
    /// Both.
    Both,
    /// Neither has spoken for a while: the last estimate, held.
    Predicted,
}

impl Provenance {
    /// Lower-case name, as CSV exports write it: `"kinect"`, `"imu"`, `"both"`, `"predicted"`.
    pub fn name(self) -> &'static str {
        match self {
            Provenance::Kinect => "kinect",
            Provenance::Imu => "imu",
            Provenance::Both => "both",
            Provenance::Predicted => "predicted",
        }
    }
}

/// A pose older than this, s, is reported as [`Provenance::Predicted`].
pub const STALE_S: f64 = 0.25;

/// Without a skeleton frame for this long, s, a fused arm rests on its IMUs alone.
pub const KINECT_STALE_S: f64 = 0.5;

/// One arm's estimated pose, camera space.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct ArmPose {
    /// Time of the newest sample it rests on, s.
    pub timestamp: f64,
    /// Shoulder joint.
    pub shoulder: Vec3,
    /// Elbow joint.
    pub elbow: Vec3,
    /// Wrist joint.
    pub wrist: Vec3,
    /// Hand joint.
    pub hand: Vec3,
    /// Upper-arm segment frame (x along the bone) to camera space; roll from the IMU where fused.
    pub upper_arm: Quat,
    /// Forearm segment frame to camera space.
    pub forearm: Quat,
    /// Which sensors it rests on.
    pub source: PoseSource,
}

impl ArmPose {
    /// The segments `upper_arm` and `forearm` (segment frames to camera space) hung one after the
    /// other on `shoulder`, with the bone lengths `lengths` (upper arm, forearm, hand), m.
    fn chain(
        timestamp: f64,
        shoulder: Vec3,
        upper_arm: Quat,
        forearm: Quat,
        lengths: [f32; 3],
        source: PoseSource,
    ) -> ArmPose {
        let [upper_arm_m, forearm_m, hand_m] = lengths;
        let elbow = shoulder + upper_arm * Vec3::X * upper_arm_m;
        let wrist = elbow + forearm * Vec3::X * forearm_m;
        ArmPose {
            timestamp,
            shoulder,
            elbow,
            wrist,
            hand: wrist + forearm * Vec3::X * hand_m,
            upper_arm,
            forearm,
            source,
        }
    }

    /// Where its joints come from and how far to trust them (0 to 1), at session time `now`,
    /// given whether the camera is reliable (the facing gate).
    pub fn provenance(&self, kinect_reliable: bool, now: f64) -> (Provenance, f32) {
        let stale = now - self.timestamp > STALE_S;
        match (stale, self.source) {
            (true, _) => (Provenance::Predicted, 0.3),
            (false, PoseSource::Kinect) => {
                (Provenance::Kinect, if kinect_reliable { 0.8 } else { 0.4 })
            }
            (false, PoseSource::Imu) => (Provenance::Imu, 0.6),
            (false, PoseSource::Fused) if kinect_reliable => (Provenance::Both, 0.95),
            (false, PoseSource::Fused) => (Provenance::Imu, 0.7),
        }
    }
}

/// What the tracker keeps of one arm, whatever the method, and its back end's own state.
#[derive(Debug, Clone)]
struct ArmState {
    side: Side,
    /// The arm as Kinect last saw it.
    kinect: Option<KinectArm>,
    /// The timestamp of the frame that last showed the arm (`kinect`).
    kinect_at: Option<f64>,
    calibrator: ArmCalibrator,
    calibration: Option<ArmCalibration>,
    /// Indices into the tracker's IMU channels of the one on the upper arm and on the forearm.
    channels: [Option<usize>; 2],
    /// The latest pose, as of the last frame or sample that moved it.
    pose: Option<ArmPose>,
    /// An IMU sample arrived at this time since `pose` was computed.
    chain_due: Option<f64>,
    /// What the method's back end keeps of this arm.
    back_end: ArmBackEnd,
    /// A saved calibration restored for this arm ([`restart`]).
    restoring: Option<restart::Restoring>,
}

/// One arm's state in the method's back end.
#[derive(Debug, Clone)]
enum ArmBackEnd {
    /// The Kinect-only methods keep nothing beyond the arm Kinect last saw.
    KinectOnly,
    /// The IMU chain, once calibrated.
    ImuOnly(Option<ImuChain>),
    /// The joints' Kalman filters, once calibrated (an arm with both IMUs).
    Kalkbrenner(Option<KalkbrennerArm>),
    /// The shoulder's tracks and the bone lengths, from the first frame on.
    Limbfuse(LimbfuseArm),
}

impl ArmState {
    /// Whether both segments wear an IMU (what the position Kalman and the IMU chain need).
    fn has_both_imus(&self) -> bool {
        self.channels.iter().all(Option::is_some)
    }
}

/// Tracks both arms of one body from a time-ordered stream of skeleton frames and IMU samples.
///
/// It takes every frame it is given as this person's, whatever its body id: a camera that
/// re-identifies the person gives them a new id, and the tracker (and its calibration) carries
/// on. With more than one person in view, route each body's frames to its own tracker
/// ([`crate::people::People`] does, and decides who wears the IMUs).
///
/// Each arm calibrates on its own from its first still pose ([`calibration`]), and is tracked
/// with whatever it wears: an arm without IMUs follows the camera under every method that uses
/// it (and has no pose under [`FusionMethod::ImuOnly`]).
///
/// ```
/// use limbfuse::fusion::{CalibrationWait, FusionMethod, LimbTracker};
/// use limbfuse::{ImuPlacement, LimbFuseConfig, Side};
///
/// let mut tracker = LimbTracker::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), &ImuPlacement::both_arms());
/// // Feed it events with `tracker.process(&event)`; until an arm is calibrated, it follows
/// // Kinect alone, and the tracker says what it waits for.
/// assert!(tracker.arm(Side::Left).is_none());
/// assert!(!tracker.is_calibrated());
/// assert_eq!(tracker.calibration_wait(Side::Left), Some(CalibrationWait::ArmNotSeen));
/// ```
#[derive(Debug, Clone)]
pub struct LimbTracker {
    method: FusionMethod,
    stages: Stages,
    config: FusionConfig,
    guard: InputGuard,
    // The Kinect path.
    depth: DepthCorrection,
    joint_filter: SkeletonFilter,
    gate: FacingGate,
    /// The facing gate's decision on the latest frame.
    decision: FacingDecision,
    /// The IMU path, one channel per placement.
    imus: Vec<ImuChannel>,
    /// At least one arm is calibrated.
    calibrated: bool,
    /// Kinect's latency, as the limbfuse method estimates it.
    latency: Option<KinectLatency>,
    last_frame_t: Option<f64>,
    arms: [ArmState; 2],
    /// The paper's Kinect corrections for arms without IMUs, where the method's own Kinect
    /// path has none (Kalkbrenner's).
    bare_arm_filter: Option<SkeletonFilter>,
    /// The latest frame after the Kinect path.
    last_frame: Option<SkeletonFrame>,
    /// Each foot as the user stands, measured at calibration.
    feet: StandingFeet,
    /// IMU samples from devices no placement names.
    unknown_devices: u64,
    /// The camera's left and right, kept as the IMUs say.
    sides: ArmSides,
}

impl LimbTracker {
    /// A tracker running `method` with `config`'s parameters, for IMUs placed as `placements`.
    pub fn new(
        method: FusionMethod,
        config: &LimbFuseConfig,
        placements: &[ImuPlacement],
    ) -> LimbTracker {
        let stages = method.stages();
        let imus: Vec<ImuChannel> = placements
            .iter()
            .map(|p| {
                ImuChannel::new(
                    *p,
                    config,
                    stages.temperature,
                    stages.gyro_bias,
                    stages.orientation,
                )
            })
            .collect();
        let arm = |side| {
            let find = |segment| {
                imus.iter()
                    .position(|c| c.placement.side == side && c.placement.segment == segment)
            };
            ArmState {
                side,
                kinect: None,
                kinect_at: None,
                calibrator: ArmCalibrator::new(side),
                calibration: None,
                channels: [find(Segment::UpperArm), find(Segment::Forearm)],
                pose: None,
                chain_due: None,
                back_end: match stages.back_end {
                    BackEnd::KinectOnly => ArmBackEnd::KinectOnly,
                    BackEnd::ImuOnly => ArmBackEnd::ImuOnly(None),
                    BackEnd::Kalkbrenner => ArmBackEnd::Kalkbrenner(None),
                    BackEnd::Limbfuse => ArmBackEnd::Limbfuse(LimbfuseArm::new(&config.fusion)),
                },
                restoring: None,
            }
        };
        let arms = [arm(Side::Left), arm(Side::Right)];
        let bare_arm = arms.iter().any(|a| !a.has_both_imus());
        let bare_arm_filter =
            (stages.back_end == BackEnd::Kalkbrenner && !stages.joint_filter && bare_arm)
                .then(|| SkeletonFilter::new(&config.joint_filter));
        LimbTracker {
            method,
            stages,
            config: config.fusion,
            guard: InputGuard::default(),
            depth: config.depth.clone(),
            joint_filter: SkeletonFilter::new(&config.joint_filter),
            gate: FacingGate::new(config.facing),
            decision: FacingDecision::default(),
            imus,
            calibrated: false,
            latency: (stages.back_end == BackEnd::Limbfuse)
                .then(|| KinectLatency::new(config.fusion.kinect_latency_s)),
            last_frame_t: None,
            arms,
            bare_arm_filter,
            last_frame: None,
            feet: StandingFeet::default(),
            unknown_devices: 0,
            sides: ArmSides::default(),
        }
    }

    /// The method this tracker runs.
    pub fn method(&self) -> FusionMethod {
        self.method
    }

    /// Whether tracking has begun: at least one arm is calibrated. Each arm's own state is
    /// [`LimbTracker::calibration_wait`].
    pub fn is_calibrated(&self) -> bool {
        self.calibrated
    }

    /// Why the arm `side` is not calibrated yet, or `None` once it is.
    pub fn calibration_wait(&self, side: Side) -> Option<CalibrationWait> {
        let arm = &self.arms[side as usize];
        arm.calibration.is_none().then(|| arm.calibrator.wait())
    }

    /// Kinect's latency as the limbfuse method estimated it from the data, s; `None` before
    /// the arms have moved enough to tell (the configured `kinect_latency_s` is used until then),
    /// and under the other methods, which do not estimate it.
    pub fn kinect_latency_estimate_s(&self) -> Option<f64> {
        self.latency
            .as_ref()
            .filter(|latency| latency.is_estimated())
            .map(KinectLatency::estimate_s)
    }

    /// The latest pose of one arm, once Kinect has seen it: as of the newest sample taken.
    /// Between frames the IMU chain is evaluated here, when asked, rather than on every sample.
    /// `None` under [`FusionMethod::ImuOnly`] for an arm without both IMUs.
    pub fn arm(&self, side: Side) -> Option<ArmPose> {
        let arm = &self.arms[side as usize];
        arm.chain_due
            .and_then(|t| self.chain_pose_at(side, t))
            .or(arm.pose)
    }

    /// The facing gate's decision on the latest frame.
    pub fn facing(&self) -> FacingDecision {
        self.decision
    }

    /// The latest skeleton frame after the method's Kinect corrections (depth, joint filter): the
    /// joints no IMU refines, such as the legs, come from here.
    pub fn corrected_frame(&self) -> Option<&SkeletonFrame> {
        self.last_frame.as_ref()
    }

    /// Each foot as the user stood while the body calibrated: the feet's rest in
    /// [`WholeBody::of_tracker`](crate::whole_body::WholeBody::of_tracker).
    pub fn standing_feet(&self) -> &StandingFeet {
        &self.feet
    }

    /// Samples rejected by the input guard, by reason.
    pub fn rejections(&self) -> RejectionCounts {
        self.guard.counts()
    }

    /// IMU and orientation samples from devices no placement names.
    pub fn unknown_device_samples(&self) -> u64 {
        self.unknown_devices
    }

    /// The IMU channels, in placement order.
    pub fn imus(&self) -> &[ImuChannel] {
        &self.imus
    }

    /// Takes the next event of the stream.
    pub fn process(&mut self, event: &SensorEvent) {
        match event {
            SensorEvent::Skeleton(frame) => self.on_skeleton(frame),
            SensorEvent::Imu(sample) => self.on_imu(sample),
            SensorEvent::Orientation(sample) => self.on_orientation(sample),
            SensorEvent::Floor(floor) => self.on_floor(floor),
        }
    }

    /// Takes the floor the camera reports: the feet's rest is measured against it
    /// ([`StandingFeet::stand_on`]); the limbs do not use it.
    pub fn on_floor(&mut self, floor: &FloorPlane) {
        self.feet.stand_on(floor);
    }

    /// Takes one IMU sample.
    pub fn on_imu(&mut self, sample: &ImuSample) {
        let mut sample = *sample;
        if self.guard.accept_imu(&mut sample).is_err() {
            return;
        }
        let Some(index) = self
            .imus
            .iter()
            .position(|c| c.placement.device_id == sample.device_id)
        else {
            self.unknown_devices += 1;
            return;
        };
        self.imus[index].update(&sample);
        self.after_imu_sample(index, sample.timestamp);
    }

    /// Takes one orientation from a device that fuses its own: the device's channel takes it in
    /// place of its filter's (see [`ImuChannel::update_orientation`]), and the method goes on
    /// as after an IMU sample. Rejected by the input guard like a bad IMU sample when it is not
    /// finite, not a unit quaternion or not after the device's last sample.
    pub fn on_orientation(&mut self, sample: &OrientationSample) {
        let Ok(sample) = self.guard.check_orientation(*sample) else {
            return;
        };
        let Some(index) = self
            .imus
            .iter()
            .position(|c| c.placement.device_id == sample.device_id)
        else {
            self.unknown_devices += 1;
            return;
        };
        self.imus[index].update_orientation(&sample);
        self.after_imu_sample(index, sample.timestamp);
    }

    /// What the method does once channel `index` has taken a sample stamped `timestamp`.
    fn after_imu_sample(&mut self, index: usize, timestamp: f64) {
        if self.stages.back_end == BackEnd::ImuOnly {
            imu_only::go_on_after_gap(&mut self.imus[index]);
        }
        let side = self.imus[index].placement.side;
        let arm = &self.arms[side as usize];
        if arm.calibration.is_none() {
            return;
        }
        match self.stages.back_end {
            BackEnd::KinectOnly => {}
            BackEnd::Kalkbrenner if arm.has_both_imus() => self.predict_joints(side, timestamp),
            BackEnd::Kalkbrenner => {}
            // The chain pose is computed when asked for ([`LimbTracker::arm`]) or at the next
            // frame, not on every sample: at 1 kHz most would never be read.
            BackEnd::ImuOnly | BackEnd::Limbfuse => {
                self.arms[side as usize].chain_due = Some(timestamp);
            }
        }
    }

    /// Takes one skeleton frame.
    pub fn on_skeleton(&mut self, frame: &SkeletonFrame) {
        let Ok(mut frame) = self.guard.check_skeleton(frame.clone()) else {
            return;
        };
        // A camera that swapped the person's sides (a webcam's pose network taking their front
        // for their back) is put right by the arms' IMUs, once aligned.
        let bones = self.imu_bones(frame.timestamp);
        self.sides.update(&mut frame, &bones);
        // The Kinect path [§4.1]. An arm without IMUs under a method whose own Kinect path is raw (Kalkbrenner) follows
        // the camera corrected, as it would with no fusion at all.
        let bare_arm_frame = self
            .bare_arm_filter
            .as_mut()
            .map(|filter| filter.update(&self.depth.update(&frame)));
        let mut frame = match self.stages.depth {
            DepthStage::Off => frame,
            DepthStage::Paper => self.depth.update(&frame),
            DepthStage::Inverted => self.depth.update_inverting(&frame),
        };
        let limbfuse = self.stages.back_end == BackEnd::Limbfuse;
        // The shoulder track smooths for itself, and the latency is Kinect's own: both take the
        // joints before the joint filter's lag.
        let unfiltered = limbfuse.then(|| {
            let mut unfiltered = frame.clone();
            reflect_hidden_shoulder(&mut unfiltered);
            unfiltered
        });
        if self.stages.joint_filter {
            frame = self.joint_filter.update(&frame);
        }
        self.decision = self.gate.update(&frame);
        if limbfuse {
            reflect_hidden_shoulder(&mut frame);
        }
        let frame_dt = self.last_frame_t.map_or(0.0, |t| frame.timestamp - t);
        self.last_frame_t = Some(frame.timestamp);

        // Each arm as this frame shows it.
        let reliable = self.decision.is_reliable();
        // A camera that guesses depth: both shoulders placed by the arms' IMUs, on one trunk.
        let placed = match (self.config.camera_depth, &self.latency, &unfiltered) {
            (CameraDepth::Guessed, Some(latency), Some(unfiltered)) => {
                let seen_at = frame.timestamp - latency.estimate_s();
                let fix = |side: Side| {
                    guessed_shoulder_fix(&self.arms[side as usize], &self.imus, unfiltered, seen_at)
                };
                let fixes = [fix(Side::Left), fix(Side::Right)];
                let [left, right] = [Side::Left, Side::Right].map(|side| {
                    let shoulder = unfiltered.joint(JointId::shoulder(side));
                    shoulder.has_position().then_some(shoulder.position.z)
                });
                match left.zip(right) {
                    Some((left, right)) => shoulder_placement::on_one_trunk(fixes, right - left),
                    None => fixes,
                }
            }
            _ => [None, None],
        };
        for arm in self.arms.iter_mut() {
            let source = match &bare_arm_frame {
                Some(corrected) if !arm.has_both_imus() => corrected,
                _ => &frame,
            };
            let seen = KinectArm::from_frame(source, arm.side);
            if let (ArmBackEnd::Limbfuse(_), Some(latency), Some(unfiltered)) =
                (&arm.back_end, &self.latency, &unfiltered)
            {
                let seen_at = frame.timestamp - latency.estimate_s();
                let shoulder = unfiltered.joint(JointId::shoulder(arm.side));
                if let ArmBackEnd::Limbfuse(limbfuse) = &mut arm.back_end {
                    let placed = placed[arm.side as usize];
                    limbfuse.see(shoulder, seen.as_ref(), reliable, seen_at, placed);
                }
            }
            if seen.is_some() {
                arm.kinect = seen;
                arm.kinect_at = Some(frame.timestamp);
            }
        }

        // Each arm calibrated, or on with its calibration, through the method's back end.
        for side in [Side::Left, Side::Right] {
            let arm = &self.arms[side as usize];
            let seen = arm
                .kinect
                .filter(|_| arm.kinect_at == Some(frame.timestamp));
            self.follow_restored(side, &frame, seen.as_ref());
            let arm = &self.arms[side as usize];
            let restore_due = arm.restoring.as_ref().is_some_and(|r| !r.applied);
            if arm.calibration.is_none() && !restore_due {
                self.calibrate_arm(side, &frame);
            }
            let arm = &self.arms[side as usize];
            if arm.calibration.is_none() {
                // Kinect alone until calibrated; never under the IMU-only method, which has
                // nothing of its own to show yet.
                let pose = if self.stages.back_end == BackEnd::ImuOnly {
                    None
                } else {
                    arm.kinect.map(|k| k.pose()).or(arm.pose)
                };
                self.arms[side as usize].pose = pose;
                continue;
            }
            let arm = &mut self.arms[side as usize];
            match self.stages.back_end {
                BackEnd::KinectOnly => self.follow_kinect(side),
                BackEnd::ImuOnly if arm.has_both_imus() => self.follow_chain(side, frame.timestamp),
                BackEnd::ImuOnly => {
                    arm.pose = None;
                    arm.chain_due = None;
                }
                BackEnd::Kalkbrenner if arm.has_both_imus() => {
                    self.correct_joints(side, frame.timestamp)
                }
                BackEnd::Kalkbrenner => self.follow_kinect(side),
                BackEnd::Limbfuse => {
                    self.correct_heading(side, frame.timestamp, frame_dt, unfiltered.as_ref());
                    self.follow_chain(side, frame.timestamp);
                }
            }
        }
        // The limbfuse method's latency estimate, from the bones as Kinect saw them.
        if let Some(latency) = self.latency.as_mut() {
            match &unfiltered {
                Some(unfiltered) if reliable => {
                    let (arms, imus) = (&self.arms, &self.imus);
                    let channel = |side, segment| channel_on(&arms[side as usize], imus, segment);
                    latency.update(unfiltered, channel, frame_dt);
                }
                _ => latency.forget_trails(),
            }
        }
        self.feet.update(&frame, self.calibrated);
        self.last_frame = Some(frame);
    }

    /// The latest time an IMU on the arm moved, `Err` with an IMU that has sent nothing;
    /// `Ok(None)` for an arm without IMUs, or a method that does not use them.
    fn imus_moving_at(&self, side: Side) -> Result<Option<f64>, u32> {
        if !self.uses_imus(side) {
            return Ok(None);
        }
        let mut latest = None;
        for &index in self.arms[side as usize].channels.iter().flatten() {
            let channel = &self.imus[index];
            let moved = channel.moving_at().ok_or(channel.placement.device_id)?;
            latest = Some(latest.map_or(moved, |l: f64| l.max(moved)));
        }
        Ok(latest)
    }

    /// Whether this method tracks the arm `side` with its IMUs: the camera-only methods never;
    /// the position Kalman and the IMU chain with both segments' IMUs; ours with any.
    fn uses_imus(&self, side: Side) -> bool {
        let arm = &self.arms[side as usize];
        match self.stages.back_end {
            BackEnd::KinectOnly => false,
            BackEnd::Kalkbrenner | BackEnd::ImuOnly => arm.has_both_imus(),
            BackEnd::Limbfuse => arm.channels.iter().any(Option::is_some),
        }
    }

    /// Feeds the arm's calibrator; once it is done, aligns the arm's IMUs.
    fn calibrate_arm(&mut self, side: Side, frame: &SkeletonFrame) {
        let moving = self.imus_moving_at(side);
        let arm = &mut self.arms[side as usize];
        let CalibrationStep::Done(cal) =
            arm.calibrator
                .update(frame, moving, self.config.calibration_s)
        else {
            return;
        };
        let limbfuse = self.stages.back_end == BackEnd::Limbfuse;
        let find_mounting = self.config.mounting == Mounting::Find;
        let uses_imus = self.uses_imus(side);
        let arm = &mut self.arms[side as usize];
        if uses_imus {
            for (&index, bone) in arm
                .channels
                .iter()
                .zip([cal.upper_arm_direction, cal.forearm_direction])
                .filter_map(|(index, bone)| index.as_ref().map(|i| (i, bone)))
            {
                let channel = &mut self.imus[index];
                // As the sensor was at the end of the still window (the arm may be moving off now).
                let sensor_to_earth = channel.sensor_to_earth_at(cal.still_until_s);
                if limbfuse && find_mounting {
                    // Worn any way round: the arm follows Kinect until a movement tells how
                    // (see `correct_heading`).
                    channel.find_mounting(cal.outward, Some((sensor_to_earth, bone)));
                    continue;
                }
                let aligned = align_imu(bone, cal.outward, sensor_to_earth);
                channel.set_alignment(Some(aligned.alignment));
                // A bone near vertical shows no heading: under ours the segment follows Kinect
                // until the arm is lifted (see `correct_heading`). The other methods have no
                // heading correction: they keep the guess.
                let pending = limbfuse && !aligned.heading_known;
                channel.pending_heading = pending.then_some(PendingHeading {
                    outward: cal.outward,
                    sensor_to_earth,
                });
                channel.resumed = pending;
            }
        }
        arm.calibration = Some(cal);
        match &mut arm.back_end {
            ArmBackEnd::ImuOnly(chain) => *chain = Some(ImuChain::from_calibration(&cal)),
            ArmBackEnd::Kalkbrenner(kalman) if uses_imus => {
                *kalman = arm.kinect.map(|k| KalkbrennerArm::new(&k, &self.config));
            }
            _ => {}
        }
        // Tracking has begun once an arm is tracked: under the IMU-only method, one with IMUs.
        self.calibrated |= self.stages.back_end != BackEnd::ImuOnly || uses_imus;
    }

    /// The channel on one segment of an arm, if one is placed there.
    fn channel(&self, side: Side, segment: Segment) -> Option<&ImuChannel> {
        channel_on(&self.arms[side as usize], &self.imus, segment)
    }

    /// Each arm's bone directions from its aligned IMUs at `t`, for [`ArmSides`].
    fn imu_bones(&self, t: f64) -> ImuBones {
        let direction = |side: Side, segment| {
            self.channel(side, segment)
                .and_then(|channel| channel.bone_direction_at(t))
        };
        ImuBones {
            upper_arm: [Side::Left, Side::Right].map(|side| direction(side, Segment::UpperArm)),
            forearm: [Side::Left, Side::Right].map(|side| direction(side, Segment::Forearm)),
        }
    }

    /// How many times the camera swapped the person's left and right since the arms' IMUs were
    /// aligned ([`crate::arm_sides`]), each put right.
    pub fn camera_side_swaps(&self) -> u64 {
        self.sides.swaps()
    }

    /// Both segments' rotations (segment frame to camera space) from their IMUs now, once
    /// aligned, however old their last samples.
    fn imu_segments(&self, side: Side) -> Option<(Quat, Quat)> {
        let get = |segment| self.channel(side, segment)?.segment_orientation();
        Some((get(Segment::UpperArm)?, get(Segment::Forearm)?))
    }

    /// Each segment's rotation from its IMU, where that IMU is worn, aligned and fresh at
    /// `timestamp` ([`ImuChannel::is_fresh`]).
    fn fresh_imu_segments(&self, side: Side, timestamp: f64) -> (Option<Quat>, Option<Quat>) {
        let get = |segment| {
            self.channel(side, segment)
                .filter(|c| c.is_fresh(timestamp))
                .and_then(ImuChannel::segment_orientation)
        };
        (get(Segment::UpperArm), get(Segment::Forearm))
    }

    /// The Kinect-only pose: the arm as Kinect last saw it, where it has.
    fn follow_kinect(&mut self, side: Side) {
        let arm = &mut self.arms[side as usize];
        if let Some(k) = arm.kinect {
            arm.pose = Some(k.pose());
        }
    }

    /// The IMU chain's pose ([`LimbTracker::chain_pose_at`]), stored; where there is none, the
    /// last pose is left (and ages into `Predicted`).
    fn follow_chain(&mut self, side: Side, timestamp: f64) {
        let arm = &mut self.arms[side as usize];
        arm.chain_due = None;
        if let Some(pose) = self.chain_pose_at(side, timestamp) {
            self.arms[side as usize].pose = Some(pose);
        }
    }

    /// The pose of the chain-based back ends (IMU-only, limbfuse) at `timestamp`, from the
    /// segments' rotations of the IMUs that are fresh then.
    fn chain_pose_at(&self, side: Side, timestamp: f64) -> Option<ArmPose> {
        let segments = self.fresh_imu_segments(side, timestamp);
        let arm = &self.arms[side as usize];
        match &arm.back_end {
            ArmBackEnd::ImuOnly(chain) => chain.as_ref()?.pose(segments.0, segments.1, timestamp),
            ArmBackEnd::Limbfuse(limbfuse) => limbfuse.pose(
                arm.calibration.as_ref()?,
                arm.kinect.as_ref(),
                segments,
                self.kinect_fresh(timestamp),
                timestamp,
            ),
            ArmBackEnd::KinectOnly | ArmBackEnd::Kalkbrenner(_) => None,
        }
    }

    /// Whether a skeleton frame arrived recently at session time `now`.
    fn kinect_fresh(&self, now: f64) -> bool {
        self.last_frame_t.is_some_and(|t| now - t <= KINECT_STALE_S)
    }

    /// Kalkbrenner's prediction, at each IMU sample: the joints move as the IMU chain moves.
    fn predict_joints(&mut self, side: Side, timestamp: f64) {
        let Some(segments) = self.imu_segments(side) else {
            return;
        };
        let q = self.config.process_noise_m2_per_s;
        let arm = &mut self.arms[side as usize];
        let (Some(cal), Some(k), ArmBackEnd::Kalkbrenner(Some(kalman))) =
            (arm.calibration, arm.kinect, &mut arm.back_end)
        else {
            return;
        };
        arm.pose = Some(kalman.predict(&cal, &k, segments, q, timestamp));
    }

    /// Kalkbrenner's correction, at each frame: Kinect as the measurement, down-weighted under
    /// the paper's method while the user is turned away.
    fn correct_joints(&mut self, side: Side, timestamp: f64) {
        let turned_away = self.stages.gate && !self.decision.is_reliable();
        let config = self.config;
        let segments = self.imu_segments(side);
        let arm = &mut self.arms[side as usize];
        let (Some(cal), Some(k), ArmBackEnd::Kalkbrenner(Some(kalman))) =
            (arm.calibration, arm.kinect, &mut arm.back_end)
        else {
            return;
        };
        let variance = |state| kalkbrenner::measurement_variance(&config, state, turned_away);
        if let Some(pose) = kalman.correct(&cal, &k, variance, segments, timestamp) {
            arm.pose = Some(pose);
        }
    }

    /// limbfuse's heading correction, while Kinect is reliable: each IMU's heading turned toward
    /// the bone Kinect saw, compared with the IMU's at the same (delayed) instant.
    ///
    /// A channel whose mounting is searched for feeds the search with the bones before the joint
    /// filter (`unfiltered`).
    fn correct_heading(
        &mut self,
        side: Side,
        timestamp: f64,
        frame_dt: f64,
        unfiltered: Option<&SkeletonFrame>,
    ) {
        if !self.decision.is_reliable() || frame_dt <= 0.0 {
            return;
        }
        let arm = &self.arms[side as usize];
        // Only a bone this frame shows: the last one seen of an arm now out of sight (behind the
        // body, out of the picture) is no longer where the arm is.
        if arm.kinect_at != Some(timestamp) {
            return;
        }
        let (Some(k), Some(latency)) = (arm.kinect, &self.latency) else {
            return;
        };
        let seen_at = timestamp - latency.estimate_s();
        let rate = (frame_dt / self.config.heading_tau_s).min(1.0) as f32;
        let axis_rate = (frame_dt / self.config.axis_tau_s).min(1.0) as f32;
        let unfiltered = unfiltered.and_then(|f| KinectArm::from_frame(f, side));
        for segment in [Segment::UpperArm, Segment::Forearm] {
            let Some(index) = self.arms[side as usize].channels[segment_index(segment)] else {
                continue;
            };
            if self.imus[index].searching_mounting() {
                // The search takes the bones before the joint filter, whose lag while the arm
                // moves would be read as a mounting; a bone much longer or shorter than
                // calibrated is a glitch of Kinect's, which would pull the least squares off.
                let calibrated_m = self.arms[side as usize].calibration.map(|c| match segment {
                    Segment::UpperArm => c.upper_arm_m,
                    Segment::Forearm => c.forearm_m,
                });
                let raw = unfiltered.as_ref().map(|raw| raw.bone(segment));
                if let (Some((bone, true)), Some(m)) = (raw, calibrated_m)
                    && (bone.length() - m).abs() <= 0.15 * m
                {
                    limbfuse::find_mounting(&mut self.imus[index], bone, seen_at);
                }
                if self.imus[index].finding_mounting() {
                    continue;
                }
            }
            let (bone, tracked) = k.bone(segment);
            if !tracked {
                continue;
            }
            limbfuse::correct_heading(&mut self.imus[index], bone, seen_at, rate, axis_rate);
        }
    }
}

/// Where `arm`'s shoulder is by its IMUs and the camera's `frame`, seen at `seen_at`, under the
/// limbfuse method from a camera that guesses depth: placed ([`arm_shoulder_fix`]) once the arm
/// is calibrated and its joints are in the picture, else the camera's with the guess's
/// uncertainty.
fn guessed_shoulder_fix(
    arm: &ArmState,
    imus: &[ImuChannel],
    frame: &SkeletonFrame,
    seen_at: f64,
) -> Option<ShoulderFix> {
    let placed = match (&arm.back_end, &arm.calibration) {
        (ArmBackEnd::Limbfuse(limbfuse), Some(cal)) => {
            let bone = |segment| channel_on(arm, imus, segment)?.bone_direction_at(seen_at);
            arm_shoulder_fix(
                frame,
                arm.side,
                limbfuse.bone_lengths(cal),
                bone(Segment::UpperArm),
                bone(Segment::Forearm),
            )
        }
        _ => None,
    };
    placed.or_else(|| {
        let shoulder = frame.joint(JointId::shoulder(arm.side));
        shoulder.has_position().then(|| {
            let z = shoulder.position.z.abs();
            ShoulderFix {
                position: shoulder.position,
                depth_sigma_m: shoulder_placement::GUESSED_DEPTH_SIGMA * z,
                image_plane_sigma_m: shoulder_placement::SHOULDER_LANDMARK_SIGMA * z,
            }
        })
    })
}

/// What the arm's joints in `frame` and its IMUs' bone directions (`upper`, `fore`, camera space,
/// at the instant the frame shows) place the shoulder ([`shoulder_placement`]): from the
/// elbow with an upper-arm IMU, and the wrist too with both.
fn arm_shoulder_fix(
    frame: &SkeletonFrame,
    side: Side,
    (upper_m, fore_m): (f32, f32),
    upper: Option<Vec3>,
    fore: Option<Vec3>,
) -> Option<ShoulderFix> {
    let tracked = |id| {
        let joint = frame.joint(id);
        (joint.state == TrackingState::Tracked).then_some(joint.position)
    };
    let shoulder = tracked(JointId::shoulder(side))?;
    let upper = upper?;
    let elbow_offset = upper * upper_m;
    let elbow = tracked(JointId::elbow(side)).map(|seen| ArmJointView {
        seen,
        offset: elbow_offset,
        reach_m: upper_m,
    });
    let wrist = fore
        .zip(tracked(JointId::wrist(side)))
        .map(|(fore, seen)| ArmJointView {
            seen,
            offset: elbow_offset + fore * fore_m,
            reach_m: upper_m + fore_m,
        });
    match (elbow, wrist) {
        (Some(elbow), Some(wrist)) => shoulder_placement::place_shoulder(shoulder, &[elbow, wrist]),
        (Some(one), None) | (None, Some(one)) => {
            shoulder_placement::place_shoulder(shoulder, &[one])
        }
        (None, None) => shoulder_placement::place_shoulder(shoulder, &[]),
    }
}

/// The channel worn on `segment` of `arm`, if one is placed there.
fn channel_on<'a>(
    arm: &ArmState,
    imus: &'a [ImuChannel],
    segment: Segment,
) -> Option<&'a ImuChannel> {
    imus.get(arm.channels[segment_index(segment)]?)
}

/// 0 for the upper arm, 1 for the forearm.
fn segment_index(segment: Segment) -> usize {
    match segment {
        Segment::UpperArm => 0,
        Segment::Forearm => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::synthetic::{self, Synthetic};

    #[test]
    fn every_method_is_found_by_its_name() {
        for method in FusionMethod::ALL {
            assert_eq!(FusionMethod::from_name(method.name()), Some(method));
        }
        assert_eq!(FusionMethod::from_name("kalman"), None);
        assert_eq!(FusionMethod::default(), FusionMethod::Limbfuse);
    }

    #[test]
    fn the_papers_method_is_kalkbrenners_with_its_corrections() {
        let kalkbrenner = FusionMethod::Kalkbrenner.stages();
        let compensated = FusionMethod::Compensated.stages();
        // Kalkbrenner as the paper re-implemented it: raw Kinect, Madgwick, position fusion.
        assert_eq!(kalkbrenner.depth, DepthStage::Off);
        assert!(!kalkbrenner.joint_filter && !kalkbrenner.gate && !kalkbrenner.temperature);
        assert_eq!(kalkbrenner.orientation, OrientationFilterKind::Madgwick);
        // §4.3: "adding IMU temperature and Kinect distance corrections as well as decreasing
        // importance of Kinect measurements if user was considerably rotated to the camera".
        assert_eq!(compensated.depth, DepthStage::Paper);
        assert!(compensated.joint_filter && compensated.gate && compensated.temperature);
        assert_eq!(compensated.orientation, OrientationFilterKind::Madgwick);
        assert_eq!(compensated.back_end, kalkbrenner.back_end);
        // The camera-only rows differ in their Kinect path alone.
        let raw = FusionMethod::KinectRaw.stages();
        let corrected = FusionMethod::KinectCorrected.stages();
        assert_eq!(
            (raw.back_end, corrected.back_end),
            (BackEnd::KinectOnly, BackEnd::KinectOnly)
        );
        assert_eq!(
            (raw.depth, corrected.depth),
            (DepthStage::Off, DepthStage::Paper)
        );
        // Ours: VQF, which removes the gyroscope's bias itself.
        let ours = FusionMethod::Limbfuse.stages();
        assert_eq!(ours.orientation, OrientationFilterKind::Vqf);
        assert!(!ours.gyro_bias && FusionMethod::ImuOnly.stages().gyro_bias);
    }

    #[test]
    fn the_default_config_is_valid_and_a_bad_parameter_is_named() {
        assert_eq!(FusionConfig::default().invalid_parameter(), None);
        let bad = |change: fn(&mut FusionConfig)| {
            let mut config = FusionConfig::default();
            change(&mut config);
            config.invalid_parameter().map(|(field, _)| field)
        };
        assert_eq!(bad(|c| c.calibration_s = f64::NAN), Some("calibration_s"));
        assert_eq!(bad(|c| c.kinect_sigma_m = 0.0), Some("kinect_sigma_m"));
        assert_eq!(bad(|c| c.inferred_weight = 1.5), Some("inferred_weight"));
        assert_eq!(
            bad(|c| c.turned_away_weight = 0.0),
            Some("turned_away_weight")
        );
        assert_eq!(bad(|c| c.kinect_latency_s = 0.3), Some("kinect_latency_s"));
        assert_eq!(bad(|c| c.axis_tau_s = -1.0), Some("axis_tau_s"));
        assert_eq!(
            bad(|c| c.shoulder_moving_accel_m_s2 = 0.1),
            Some("shoulder_moving_accel_m_s2")
        );
    }

    #[test]
    fn provenance_says_what_a_pose_rests_on_and_ages_it() {
        let pose = |source| ArmPose {
            timestamp: 10.0,
            shoulder: Vec3::ZERO,
            elbow: Vec3::ZERO,
            wrist: Vec3::ZERO,
            hand: Vec3::ZERO,
            upper_arm: Quat::IDENTITY,
            forearm: Quat::IDENTITY,
            source,
        };
        let fused = pose(PoseSource::Fused);
        assert_eq!(fused.provenance(true, 10.1), (Provenance::Both, 0.95));
        assert_eq!(fused.provenance(false, 10.1), (Provenance::Imu, 0.7));
        assert_eq!(
            fused.provenance(true, 10.0 + STALE_S + 0.01).0,
            Provenance::Predicted
        );
        assert_eq!(
            pose(PoseSource::Kinect).provenance(false, 10.1),
            (Provenance::Kinect, 0.4)
        );
        assert_eq!(
            pose(PoseSource::Imu).provenance(true, 10.1),
            (Provenance::Imu, 0.6)
        );
    }

    fn tracker(method: FusionMethod, placements: &[ImuPlacement]) -> LimbTracker {
        LimbTracker::new(method, &LimbFuseConfig::default(), placements)
    }

    #[test]
    fn until_calibrated_an_arm_follows_kinect_but_under_imu_only() {
        let events = Synthetic::new(synthetic::still).events(1.0);
        for method in FusionMethod::ALL {
            let mut tracker = tracker(method, &ImuPlacement::both_arms());
            events.iter().for_each(|e| tracker.process(e));
            assert!(!tracker.is_calibrated());
            let seen = KinectArm::from_frame(tracker.corrected_frame().unwrap(), Side::Left);
            let expected = (method != FusionMethod::ImuOnly).then(|| seen.unwrap().pose());
            assert_eq!(tracker.arm(Side::Left), expected, "{}", method.name());
        }
    }

    #[test]
    fn without_imus_only_the_imu_only_method_never_begins() {
        let events = Synthetic::new(synthetic::still).events(4.0);
        for method in FusionMethod::ALL {
            let mut tracker = tracker(method, &[]);
            events.iter().for_each(|e| tracker.process(e));
            let imu_only = method == FusionMethod::ImuOnly;
            assert_eq!(tracker.is_calibrated(), !imu_only, "{}", method.name());
            assert_eq!(tracker.calibration_wait(Side::Left), None);
            assert_eq!(tracker.arm(Side::Left).is_none(), imu_only);
            assert_eq!(
                tracker.unknown_device_samples(),
                4 * 401,
                "every sample unplaced"
            );
        }
    }

    #[test]
    fn between_frames_the_chain_is_brought_to_the_newest_sample_when_asked() {
        let events = Synthetic::new(synthetic::still).events(4.0);
        for method in [FusionMethod::ImuOnly, FusionMethod::Limbfuse] {
            let mut tracker = tracker(method, &ImuPlacement::both_arms());
            let mut last_frame_t = 0.0;
            for event in &events {
                tracker.process(event);
                let t = event.timestamp();
                if let SensorEvent::Skeleton(_) = event {
                    last_frame_t = t;
                }
                // The right arm's own samples, and the frames, bring it forward.
                let right_arm = !matches!(event, SensorEvent::Imu(s) if s.device_id < 2);
                if t > 3.0 && right_arm {
                    let pose = tracker.arm(Side::Right).unwrap();
                    assert_eq!(pose.timestamp, t, "{}", method.name());
                    // Stored as of the last frame; the samples since are evaluated on demand.
                    let stored = tracker.arms[1].pose.unwrap();
                    assert_eq!(stored.timestamp, last_frame_t);
                }
            }
        }
    }

    #[test]
    fn bad_samples_are_counted_not_taken() {
        let mut tracker = tracker(FusionMethod::Limbfuse, &ImuPlacement::both_arms());
        let sample = ImuSample {
            timestamp: 1.0,
            device_id: 0,
            accel: Vec3::new(0.0, 0.0, 9.81),
            gyro: Vec3::ZERO,
            temperature_c: None,
        };
        tracker.on_imu(&sample);
        tracker.on_imu(&sample);
        tracker.on_imu(&ImuSample {
            accel: Vec3::NAN,
            timestamp: 2.0,
            ..sample
        });
        assert_eq!(tracker.imus()[0].samples, 1);
        let rejections = tracker.rejections();
        assert_eq!(
            (rejections.timestamp_not_increasing, rejections.non_finite),
            (1, 1)
        );
    }
}
