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

pub mod calibration;
pub mod imu_channel;
mod imu_only;
mod kalkbrenner;
mod kinect_only;
pub mod latency;
pub mod position_kalman;
pub mod shoulder;
#[cfg(test)]
mod synthetic;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::config::LimbFuseConfig;
use crate::depth::DepthCorrection;
use crate::event::{ImuPlacement, Segment, SensorEvent};
use crate::facing::{FacingDecision, FacingGate};
use crate::imu::ImuSample;
use crate::input::{InputGuard, RejectionCounts};
use crate::joint_filter::SkeletonFilter;
use crate::skeleton::{JointId, Side, SkeletonFrame, TrackingState};

pub use calibration::CalibrationWait;
use calibration::{
    ArmCalibration, ArmCalibrator, CalibrationStep, align_imu, align_with_heading, signed_yaw,
};
pub use imu_channel::OrientationFilterKind;
use imu_channel::{ImuChannel, PendingHeading};
use imu_only::ImuChain;
use kalkbrenner::KalkbrennerArm;
use kinect_only::{KinectArm, bone_rotation};
use latency::{CANDIDATES, LatencyEstimator};
use shoulder::ShoulderTracker;

/// The fusion methods limbfuse can run; see the module docs for what each does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DepthStage {
    Off,
    /// The paper's eq. 3.
    Paper,
    /// The error model inverted ([`DepthCorrection::inverted_depth`]).
    Inverted,
}

#[derive(Debug, Clone, Copy)]
struct Stages {
    depth: DepthStage,
    joint_filter: bool,
    gate: bool,
    temperature: bool,
    gyro_bias: bool,
    orientation: OrientationFilterKind,
    back_end: BackEnd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BackEnd {
    KinectOnly,
    ImuOnly,
    Kalkbrenner,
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

#[derive(Debug, Clone)]
struct ArmState {
    side: Side,
    /// The arm as Kinect last saw it.
    kinect: Option<KinectArm>,
    calibrator: ArmCalibrator,
    calibration: Option<ArmCalibration>,
    /// Indices into the tracker's IMU channels of the one on the upper arm and on the forearm.
    channels: [Option<usize>; 2],
    shoulder: ShoulderTracker,
    /// The shoulder after the joint filter, tracked lightly: what a still trunk is best seen by.
    settled_shoulder: ShoulderTracker,
    /// Kinect's recent directions of the upper arm and the forearm (unfiltered), for the
    /// latency estimate.
    trails: [BoneTrail; 2],
    lengths: BoneLengths,
    pose: Option<ArmPose>,
    /// An IMU sample arrived at this time since `pose` was computed.
    chain_due: Option<f64>,
    /// What the method's back end keeps of this arm.
    fusion: ArmFusion,
}

/// One arm's state in the method's back end.
#[derive(Debug, Clone)]
enum ArmFusion {
    /// The Kinect-only methods keep nothing beyond the arm Kinect last saw.
    KinectOnly,
    /// The IMU chain, once calibrated.
    ImuOnly(Option<ImuChain>),
    /// The joints' Kalman filters, once calibrated (an arm with both IMUs).
    Kalkbrenner(Option<KalkbrennerArm>),
    Limbfuse,
}

impl ArmState {
    /// Whether both segments wear an IMU (what the position Kalman and the IMU chain need).
    fn has_both_imus(&self) -> bool {
        self.channels.iter().all(Option::is_some)
    }
}

/// The last few directions Kinect gave one bone, with their times.
#[derive(Debug, Clone, Copy, Default)]
struct BoneTrail {
    entries: [(f64, Vec3); BoneTrail::LEN],
    len: usize,
    next: usize,
}

impl BoneTrail {
    /// Frames kept: the span compared is `LEN − 1` frames (0.1 s at 30 Hz).
    const LEN: usize = 4;
    /// A span longer than this, s, has missing frames in it and is not compared.
    const MAX_SPAN_S: f64 = 0.15;

    /// Adds a direction; returns the one `LEN − 1` frames before it, once there is one.
    fn push(&mut self, t: f64, direction: Vec3) -> Option<(f64, Vec3)> {
        self.entries[self.next] = (t, direction);
        self.next = (self.next + 1) % Self::LEN;
        self.len = (self.len + 1).min(Self::LEN);
        // `next` now points at the oldest entry.
        (self.len == Self::LEN).then(|| self.entries[self.next])
    }
}

/// Running means of an arm's bone lengths over every reliable frame since calibration began.
#[derive(Debug, Clone, Copy, Default)]
struct BoneLengths {
    upper_arm_sum: f64,
    forearm_sum: f64,
    frames: u32,
}

impl BoneLengths {
    fn add(&mut self, k: &KinectArm) {
        self.upper_arm_sum += f64::from(k.shoulder.distance(k.elbow));
        self.forearm_sum += f64::from(k.elbow.distance(k.wrist));
        self.frames += 1;
    }

    /// The means, or `fallback` before any frame.
    fn get(&self, fallback: (f32, f32)) -> (f32, f32) {
        if self.frames == 0 {
            return fallback;
        }
        let n = f64::from(self.frames);
        (
            (self.upper_arm_sum / n) as f32,
            (self.forearm_sum / n) as f32,
        )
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
    fusion: FusionConfig,
    guard: InputGuard,
    depth: DepthCorrection,
    filter: SkeletonFilter,
    gate: FacingGate,
    decision: FacingDecision,
    imus: Vec<ImuChannel>,
    calibrated: bool,
    latency: LatencyEstimator,
    /// Which frame of three the latency estimate is next evaluated on, and the time since.
    latency_phase: u8,
    latency_dt: f64,
    last_frame_t: Option<f64>,
    arms: [ArmState; 2],
    /// The paper's Kinect corrections for arms without IMUs, where the method's own Kinect
    /// path has none.
    bare_arm_filter: Option<SkeletonFilter>,
    last_frame: Option<SkeletonFrame>,
    unknown_devices: u64,
}

/// Acceleration noise of the settled shoulder's track, m/s²: large, so that it smooths little
/// more (the joint filter has smoothed it already) and only carries it over the latency.
const SETTLED_SHOULDER_ACCEL_M_S2: f32 = 10.0;

/// The position noise of a Kinect shoulder at depth `z`, m per axis (jitter and wander of a
/// Kinect v1 shoulder, growing with distance); an inferred shoulder counts three times that.
fn shoulder_sigma_m(z: f32, state: TrackingState) -> f32 {
    let sigma = 0.007 * (z / 2.0).max(0.5);
    if state == TrackingState::Tracked {
        sigma
    } else {
        3.0 * sigma
    }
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
                calibrator: ArmCalibrator::new(side),
                calibration: None,
                channels: [find(Segment::UpperArm), find(Segment::Forearm)],
                shoulder: ShoulderTracker::new(
                    config.fusion.shoulder_still_accel_m_s2,
                    config.fusion.shoulder_moving_accel_m_s2,
                ),
                settled_shoulder: ShoulderTracker::new(
                    SETTLED_SHOULDER_ACCEL_M_S2,
                    SETTLED_SHOULDER_ACCEL_M_S2,
                ),
                trails: [BoneTrail::default(); 2],
                lengths: BoneLengths::default(),
                pose: None,
                chain_due: None,
                fusion: match stages.back_end {
                    BackEnd::KinectOnly => ArmFusion::KinectOnly,
                    BackEnd::ImuOnly => ArmFusion::ImuOnly(None),
                    BackEnd::Kalkbrenner => ArmFusion::Kalkbrenner(None),
                    BackEnd::Limbfuse => ArmFusion::Limbfuse,
                },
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
            fusion: config.fusion,
            guard: InputGuard::default(),
            depth: config.depth.clone(),
            filter: SkeletonFilter::new(&config.joint_filter),
            gate: FacingGate::new(config.facing),
            decision: FacingDecision::default(),
            imus,
            calibrated: false,
            latency: LatencyEstimator::new(config.fusion.kinect_latency_s),
            latency_phase: 0,
            latency_dt: 0.0,
            last_frame_t: None,
            arms,
            bare_arm_filter,
            last_frame: None,
            unknown_devices: 0,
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
            .is_estimated()
            .then(|| self.latency.estimate_s())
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

    /// Samples rejected by the input guard, by reason.
    pub fn rejections(&self) -> RejectionCounts {
        self.guard.counts()
    }

    /// IMU samples from devices no placement names.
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
        }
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
            BackEnd::Kalkbrenner if arm.has_both_imus() => {
                self.predict_joints(side, sample.timestamp)
            }
            BackEnd::Kalkbrenner => {}
            // The chain pose is computed when asked for ([`LimbTracker::arm`]) or at the next
            // frame, not on every sample: at 1 kHz most would never be read.
            BackEnd::ImuOnly | BackEnd::Limbfuse => {
                self.arms[side as usize].chain_due = Some(sample.timestamp);
            }
        }
    }

    /// Takes one skeleton frame.
    pub fn on_skeleton(&mut self, frame: &SkeletonFrame) {
        let Ok(frame) = self.guard.check_skeleton(frame.clone()) else {
            return;
        };
        // An arm without IMUs under a method whose own Kinect path is raw (Kalkbrenner) follows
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
        let orientation = self.stages.back_end == BackEnd::Limbfuse;
        // The shoulder track smooths for itself, and the latency is Kinect's own: both take the
        // joints before the joint filter's lag.
        let mut unfiltered_shoulders = [None; 2];
        let mut unfiltered_arms = [None; 2];
        if orientation {
            let mut unfiltered = frame.clone();
            reflect_hidden_shoulder(&mut unfiltered);
            for side in [Side::Left, Side::Right] {
                let joint = unfiltered.joint(JointId::shoulder(side));
                if joint.has_position() {
                    unfiltered_shoulders[side as usize] = Some((joint.position, joint.state));
                }
                unfiltered_arms[side as usize] = KinectArm::from_frame(&unfiltered, side);
            }
        }
        if self.stages.joint_filter {
            frame = self.filter.update(&frame);
        }
        self.decision = self.gate.update(&frame);
        if orientation {
            reflect_hidden_shoulder(&mut frame);
        }
        let frame_dt = self.last_frame_t.map_or(0.0, |t| frame.timestamp - t);
        self.last_frame_t = Some(frame.timestamp);

        let reliable = self.decision.is_reliable();
        let seen_at = frame.timestamp - self.latency.estimate_s();
        for arm in self.arms.iter_mut() {
            if let Some((position, state)) = unfiltered_shoulders[arm.side as usize] {
                let sigma = shoulder_sigma_m(position.z, state);
                arm.shoulder.update(seen_at, position, sigma);
            }
            let source = match &bare_arm_frame {
                Some(corrected) if !arm.has_both_imus() => corrected,
                _ => &frame,
            };
            let Some(k) = KinectArm::from_frame(source, arm.side) else {
                continue;
            };
            arm.kinect = Some(k);
            if orientation && reliable && k.all_tracked() {
                arm.lengths.add(&k);
            }
            if orientation {
                let sigma = shoulder_sigma_m(k.shoulder.z, k.shoulder_state);
                arm.settled_shoulder.update(seen_at, k.shoulder, sigma);
            }
        }

        for side in [Side::Left, Side::Right] {
            if self.arms[side as usize].calibration.is_none() {
                self.calibrate_arm(side, &frame);
            }
            let arm = &self.arms[side as usize];
            if arm.calibration.is_none() {
                // Kinect alone until calibrated; never under the IMU-only method, which has
                // nothing of its own to show yet.
                let pose = if self.stages.back_end == BackEnd::ImuOnly {
                    None
                } else {
                    self.kinect_pose_at(side).or(arm.pose)
                };
                self.arms[side as usize].pose = pose;
                continue;
            }
            let arm = &mut self.arms[side as usize];
            match self.stages.back_end {
                BackEnd::KinectOnly => self.kinect_pose(side),
                BackEnd::ImuOnly if arm.has_both_imus() => self.chain_pose(side, frame.timestamp),
                BackEnd::ImuOnly => {
                    arm.pose = None;
                    arm.chain_due = None;
                }
                BackEnd::Kalkbrenner if arm.has_both_imus() => {
                    self.correct_joints(side, frame.timestamp)
                }
                BackEnd::Kalkbrenner => self.kinect_pose(side),
                BackEnd::Limbfuse => {
                    self.correct_heading(side, frame.timestamp, frame_dt);
                    self.chain_pose(side, frame.timestamp);
                }
            }
        }
        if orientation && reliable {
            self.estimate_latency(&unfiltered_arms, frame.timestamp, frame_dt);
        } else {
            // A trail must span consecutive reliable frames.
            for arm in self.arms.iter_mut() {
                arm.trails = [BoneTrail::default(); 2];
            }
        }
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
                .update(frame, moving, self.fusion.calibration_s)
        else {
            return;
        };
        let orientation = self.stages.back_end == BackEnd::Limbfuse;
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
                let aligned = align_imu(bone, cal.outward, sensor_to_earth);
                channel.set_alignment(Some(aligned.alignment));
                // A bone near vertical shows no heading: under ours the segment follows Kinect
                // until the arm is lifted (see `correct_heading`). The other methods have no
                // heading correction: they keep the guess.
                let pending = orientation && !aligned.heading_known;
                channel.pending_heading = pending.then_some(PendingHeading {
                    outward: cal.outward,
                    sensor_to_earth,
                });
                channel.resumed = pending;
            }
        }
        arm.calibration = Some(cal);
        match &mut arm.fusion {
            ArmFusion::ImuOnly(chain) => *chain = Some(ImuChain::from_calibration(&cal)),
            ArmFusion::Kalkbrenner(kalman) if uses_imus => {
                *kalman = arm.kinect.map(|k| KalkbrennerArm::new(&k, &self.fusion));
            }
            _ => {}
        }
        // Tracking has begun once an arm is tracked: under the IMU-only method, one with IMUs.
        self.calibrated |= self.stages.back_end != BackEnd::ImuOnly || uses_imus;
    }

    /// The channel on one segment of an arm, if one is placed there.
    fn channel(&self, side: Side, segment: Segment) -> Option<&ImuChannel> {
        let index = self.arms[side as usize].channels[segment_index(segment)]?;
        self.imus.get(index)
    }

    /// Both segments' orientations now, once aligned.
    fn segments(&self, side: Side) -> Option<(Quat, Quat)> {
        let get = |segment| self.channel(side, segment)?.segment_orientation();
        Some((get(Segment::UpperArm)?, get(Segment::Forearm)?))
    }

    fn kinect_pose(&mut self, side: Side) {
        if let Some(pose) = self.kinect_pose_at(side) {
            self.arms[side as usize].pose = Some(pose);
        }
    }

    /// The arm as Kinect last saw it, stamped with that frame's time (so an arm gone from view
    /// ages into `Predicted`).
    fn kinect_pose_at(&self, side: Side) -> Option<ArmPose> {
        self.arms[side as usize]
            .kinect
            .as_ref()
            .map(KinectArm::pose)
    }

    /// The IMU chain: segment directions from the IMUs hung on a shoulder position. Stores the
    /// pose (or Kinect's, with the IMUs gone quiet); leaves the last one where there is neither.
    fn chain_pose(&mut self, side: Side, timestamp: f64) {
        let arm = &mut self.arms[side as usize];
        arm.chain_due = None;
        if let Some(pose) = self.chain_pose_at(side, timestamp) {
            self.arms[side as usize].pose = Some(pose);
        }
    }

    /// [`LimbTracker::chain_pose`]'s pose, computed without storing it: each segment's rotation
    /// from its IMU where that IMU is worn, fresh and aligned.
    fn chain_pose_at(&self, side: Side, timestamp: f64) -> Option<ArmPose> {
        let imu_segment = |segment| {
            self.channel(side, segment)
                .filter(|c| c.is_fresh(timestamp))
                .and_then(ImuChannel::segment_orientation)
        };
        let (upper, fore) = (
            imu_segment(Segment::UpperArm),
            imu_segment(Segment::Forearm),
        );
        match &self.arms[side as usize].fusion {
            ArmFusion::ImuOnly(chain) => chain.as_ref()?.pose(upper, fore, timestamp),
            ArmFusion::Limbfuse => self.limbfuse_pose_at(side, upper, fore, timestamp),
            ArmFusion::KinectOnly | ArmFusion::Kalkbrenner(_) => None,
        }
    }

    /// Under the limbfuse method each segment takes its IMU's direction where that IMU is worn,
    /// fresh and aligned, and Kinect's otherwise (an arm with an IMU on the forearm only, or one
    /// just back after a gap); the shoulder is its track brought to `timestamp`.
    fn limbfuse_pose_at(
        &self,
        side: Side,
        upper: Option<Quat>,
        fore: Option<Quat>,
        timestamp: f64,
    ) -> Option<ArmPose> {
        let kinect_fresh = self.kinect_fresh(timestamp);
        let arm = &self.arms[side as usize];
        let cal = arm.calibration?;
        let (upper, fore) = match (upper, fore, arm.kinect) {
            (Some(u), Some(f), _) => (u, f),
            (None, None, _) | (_, _, None) => {
                // No IMU to go on: Kinect, while it is there.
                return kinect_fresh.then(|| self.kinect_pose_at(side)).flatten();
            }
            // One segment from Kinect: only while Kinect is there; otherwise the last pose is
            // held (and ages into `Predicted`).
            _ if !kinect_fresh => return None,
            (u, f, Some(k)) => (
                u.unwrap_or_else(|| bone_rotation(k.elbow - k.shoulder)),
                f.unwrap_or_else(|| bone_rotation(k.wrist - k.elbow)),
            ),
        };
        // A still trunk is best seen through the joint filter; a moving one by the track.
        let moving = arm.shoulder.moving_probability();
        let shoulder = match (
            arm.settled_shoulder.at(timestamp),
            arm.shoulder.at(timestamp),
        ) {
            (Some(settled), Some(tracked)) => settled.lerp(tracked, moving),
            (settled, tracked) => tracked.or(settled).unwrap_or(cal.shoulder),
        };
        let (upper_m, fore_m) = arm.lengths.get((cal.upper_arm_m, cal.forearm_m));
        Some(ArmPose::chain(
            timestamp,
            shoulder,
            upper,
            fore,
            [upper_m, fore_m, cal.hand_m],
            if kinect_fresh {
                PoseSource::Fused
            } else {
                PoseSource::Imu
            },
        ))
    }

    /// Whether a skeleton frame arrived recently at session time `now`.
    fn kinect_fresh(&self, now: f64) -> bool {
        self.last_frame_t.is_some_and(|t| now - t <= KINECT_STALE_S)
    }

    /// Kalkbrenner's prediction, at each IMU sample: the joints move as the IMU chain moves.
    fn predict_joints(&mut self, side: Side, timestamp: f64) {
        let Some(segments) = self.segments(side) else {
            return;
        };
        let q = self.fusion.process_noise_m2_per_s;
        let arm = &mut self.arms[side as usize];
        let (Some(cal), Some(k), ArmFusion::Kalkbrenner(Some(kalman))) =
            (arm.calibration, arm.kinect, &mut arm.fusion)
        else {
            return;
        };
        arm.pose = Some(kalman.predict(&cal, &k, segments, q, timestamp));
    }

    /// Kalkbrenner's correction, at each frame: Kinect as the measurement, down-weighted under
    /// the paper's method while the user is turned away.
    fn correct_joints(&mut self, side: Side, timestamp: f64) {
        let turned_away = self.stages.gate && !self.decision.is_reliable();
        let config = self.fusion;
        let segments = self.segments(side);
        let arm = &mut self.arms[side as usize];
        let (Some(cal), Some(k), ArmFusion::Kalkbrenner(Some(kalman))) =
            (arm.calibration, arm.kinect, &mut arm.fusion)
        else {
            return;
        };
        let variance = |state| kalkbrenner::measurement_variance(&config, state, turned_away);
        if let Some(pose) = kalman.correct(&cal, &k, variance, segments, timestamp) {
            arm.pose = Some(pose);
        }
    }

    /// limbfuse's latency estimate ([`latency`]): each tracked bone of an arm seen in this frame,
    /// against its IMU's direction at every candidate latency.
    fn estimate_latency(&mut self, seen: &[Option<KinectArm>; 2], timestamp: f64, frame_dt: f64) {
        if frame_dt <= 0.0 {
            return;
        }
        // The latency changes slowly and its evidence piles up over tens of seconds: every third
        // frame is enough, at a third of the cost.
        self.latency_dt += frame_dt;
        self.latency_phase = (self.latency_phase + 1) % 3;
        let evaluate = self.latency_phase == 0;
        let mut errors = [0.0f32; CANDIDATES];
        let mut motion = 0.0f32;
        let believed =
            ((self.latency.estimate_s() / latency::STEP_S).round() as usize).min(CANDIDATES - 1);
        for side in [Side::Left, Side::Right] {
            for segment in [Segment::UpperArm, Segment::Forearm] {
                let trail = &mut self.arms[side as usize].trails[segment_index(segment)];
                let bone = seen[side as usize].and_then(|k| {
                    let (bone, tracked) = k.bone(segment);
                    bone.try_normalize().filter(|_| tracked)
                });
                let Some(bone) = bone else {
                    *trail = BoneTrail::default();
                    continue;
                };
                let before = trail.push(timestamp, bone);
                // A gap in the frames would compare a long turn with the IMU's short history.
                let Some((then, bone_then)) =
                    before.filter(|(then, _)| evaluate && timestamp - then < BoneTrail::MAX_SPAN_S)
                else {
                    continue;
                };
                let channel = self.channel(side, segment);
                let Some(channel) = channel.filter(|c| c.is_fresh(timestamp)) else {
                    continue;
                };
                // How the bone turned over the trail's span, as Kinect saw it and as the IMU
                // did, shifted by each candidate latency: constant offsets cancel.
                let turned = bone - bone_then;
                let imu_turned = |i: usize| {
                    let lag = LatencyEstimator::candidate_s(i);
                    Some(
                        channel.bone_direction_at(timestamp - lag)?
                            - channel.bone_direction_at(then - lag)?,
                    )
                };
                // Weighted by how far the bone turned (a still bone says nothing), as the IMU saw
                // it at the latency believed now: the same instant Kinect shows.
                let Some(moved) = imu_turned(believed).map(Vec3::length_squared) else {
                    continue;
                };
                for (i, error) in errors.iter_mut().enumerate() {
                    if let Some(d) = imu_turned(i) {
                        *error += moved * (d - turned).length_squared();
                    }
                }
                motion += moved;
            }
        }
        if !evaluate {
            return;
        }
        if motion > 0.0 {
            for error in errors.iter_mut() {
                *error /= motion;
            }
            self.latency.add(&errors, motion, self.latency_dt);
        }
        self.latency_dt = 0.0;
    }

    /// limbfuse's heading correction: where Kinect is reliable, turn each IMU's heading toward
    /// the bone direction Kinect saw, compared with the IMU's at the same (delayed) instant.
    fn correct_heading(&mut self, side: Side, timestamp: f64, frame_dt: f64) {
        if !self.decision.is_reliable() || frame_dt <= 0.0 {
            return;
        }
        let Some(k) = self.arms[side as usize].kinect else {
            return;
        };
        let seen_at = timestamp - self.latency.estimate_s();
        let rate = (frame_dt / self.fusion.heading_tau_s).min(1.0) as f32;
        let axis_rate = (frame_dt / self.fusion.axis_tau_s).min(1.0) as f32;
        for segment in [Segment::UpperArm, Segment::Forearm] {
            let (bone, tracked) = k.bone(segment);
            if !tracked {
                continue;
            }
            let Some(index) = self.arms[side as usize].channels[segment_index(segment)] else {
                continue;
            };
            let channel = &mut self.imus[index];
            let Some(imu_bone) = channel.bone_direction_at(seen_at) else {
                continue;
            };
            let Some(seen) = bone.try_normalize() else {
                continue;
            };
            let (from, to) = (
                Vec3::new(imu_bone.x, 0.0, imu_bone.z),
                Vec3::new(seen.x, 0.0, seen.z),
            );
            // Heading is only observable from a bone that is far from vertical.
            let weight = from.length() * to.length();
            // A heading never found (calibrated hanging) waits for a clearly lifted arm.
            let needed = if channel.pending_heading.is_some() {
                0.5
            } else {
                0.1
            };
            if weight < needed {
                continue;
            }
            if channel.resumed {
                // Back after a gap, or never known: take Kinect's heading at once, then refine
                // as usual.
                if let Some(alignment) = channel.alignment.as_mut() {
                    alignment.turn_heading(signed_yaw(from, to));
                    let heading = alignment.heading_rad();
                    if let Some(pending) = channel.pending_heading.take() {
                        // The segment frame of the calibration, rebuilt with the heading now known.
                        channel.set_alignment(Some(align_with_heading(
                            heading,
                            pending.outward,
                            pending.sensor_to_earth,
                        )));
                    }
                }
                channel.resumed = false;
                continue;
            }
            let error = signed_yaw(from, to).clamp(-0.35, 0.35);
            if let Some(alignment) = channel.alignment.as_mut() {
                alignment.turn_heading(error * weight * rate);
            }
            channel.refine_axis(seen, seen_at, axis_rate);
        }
    }
}

/// 0 for the upper arm, 1 for the forearm.
fn segment_index(segment: Segment) -> usize {
    match segment {
        Segment::UpperArm => 0,
        Segment::Forearm => 1,
    }
}

/// A shoulder Kinect only infers (the far one, when the user turns away) is rebuilt as the mirror
/// of the tracked one about the tracked shoulder centre, which Kinect places midway between them.
fn reflect_hidden_shoulder(frame: &mut SkeletonFrame) {
    let centre = *frame.joint(JointId::ShoulderCenter);
    if centre.state != TrackingState::Tracked {
        return;
    }
    for (hidden, seen) in [(Side::Left, Side::Right), (Side::Right, Side::Left)] {
        let other = *frame.joint(JointId::shoulder(seen));
        let joint = frame.joint_mut(JointId::shoulder(hidden));
        if joint.state != TrackingState::Tracked && other.state == TrackingState::Tracked {
            joint.position = centre.position * 2.0 - other.position;
            joint.state = TrackingState::Inferred;
        }
    }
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
