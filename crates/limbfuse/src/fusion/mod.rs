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
//! | [`FusionMethod::Limbfuse`] | depth (eq. 2 inverted), joint filter, facing gate, hidden shoulder mirrored | eq. 4, gyro bias, Madgwick | orientation-based: IMU segment directions on the Kinect shoulder; each IMU's heading and strap axis refined by Kinect while reliable, compared at Kinect's latency; bone lengths averaged over the session |
//!
//! Every method calibrates from the session's first T-pose ([`calibration`]): bone lengths,
//! shoulder positions, and each IMU's heading and strap roll. None reads a simulator's truth.

pub mod calibration;
pub mod imu_channel;
pub mod position_kalman;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::config::LimbFuseConfig;
use crate::depth::DepthCorrection;
use crate::event::{ImuPlacement, Segment, SensorEvent};
use crate::facing::{FacingDecision, FacingGate};
use crate::imu::ImuSample;
use crate::input::{InputGuard, RejectionCounts};
use crate::joint_filter::{JointFilter, JointFilterConfig, LowPassConfig, SkeletonFilter};
use crate::skeleton::{JointId, Side, SkeletonFrame, TrackingState};

use calibration::{ArmCalibration, TposeCalibration, align_imu, signed_yaw};
use imu_channel::ImuChannel;
pub use imu_channel::OrientationFilterKind;
use position_kalman::JointKalman;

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
            back_end: BackEnd::Kinect,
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
                back_end: BackEnd::Imu,
                ..none
            },
            FusionMethod::Kalkbrenner => Stages {
                back_end: BackEnd::PositionKalman,
                ..none
            },
            FusionMethod::Compensated => Stages {
                depth: DepthStage::Paper,
                joint_filter: true,
                gate: true,
                temperature: true,
                back_end: BackEnd::PositionKalman,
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
                back_end: BackEnd::Orientation,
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
    Kinect,
    Imu,
    PositionKalman,
    Orientation,
}

/// Parameters of calibration and fusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// The method.
    pub method: FusionMethod,
    /// Length of the T-pose calibration at the start of tracking, s.
    pub calibration_s: f64,
    /// Standard deviation of a tracked Kinect joint for the Kalman filters, m (Kinect v1: 1–3 cm).
    pub kinect_sigma_m: f32,
    /// Growth of the joint variance between Kinect frames, m²/s (how fast IMU prediction drifts).
    pub process_noise_m2_per_s: f32,
    /// Weight of an `Inferred` joint relative to a `Tracked` one, (0, 1].
    pub inferred_weight: f32,
    /// Weight of Kinect while the facing gate says unreliable, (0, 1] (compensated method).
    pub turned_away_weight: f32,
    /// Kinect's skeleton latency, s, compensated by the limbfuse method.
    pub kinect_latency_s: f64,
    /// Time constant with which Kinect corrects each IMU's heading, s (limbfuse method).
    pub heading_tau_s: f64,
    /// Cut-off of the extra low-pass on the shoulders, Hz (limbfuse method).
    pub shoulder_cutoff_hz: f64,
    /// Time constant with which Kinect refines each IMU's strap axis, s (limbfuse method).
    pub axis_tau_s: f64,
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
            shoulder_cutoff_hz: 2.0,
            axis_tau_s: 10.0,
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
        if !(self.shoulder_cutoff_hz > 0.0 && self.shoulder_cutoff_hz.is_finite()) {
            return Some(("shoulder_cutoff_hz", "must be a positive number of Hz"));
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

#[derive(Debug, Clone, Copy)]
struct KinectArm {
    shoulder: Vec3,
    shoulder_state: TrackingState,
    elbow: Vec3,
    wrist: Vec3,
    hand: Vec3,
    elbow_state: TrackingState,
    wrist_state: TrackingState,
}

#[derive(Debug, Clone)]
struct ArmState {
    side: Side,
    kinect: Option<KinectArm>,
    calibration: Option<ArmCalibration>,
    elbow_kf: Option<JointKalman>,
    wrist_kf: Option<JointKalman>,
    last_directions: Option<(Vec3, Vec3, f64)>,
    shoulder_filter: JointFilter,
    shoulder: Option<Vec3>,
    lengths: BoneLengths,
    pose: Option<ArmPose>,
    /// An IMU sample arrived at this time since `pose` was computed.
    chain_due: Option<f64>,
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
/// ```
/// use limbfuse::fusion::{FusionMethod, LimbTracker};
/// use limbfuse::{ImuPlacement, LimbFuseConfig, Side};
///
/// let mut tracker = LimbTracker::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), &ImuPlacement::both_arms());
/// // Feed it events with `tracker.process(&event)`; until the T-pose calibration is done, the
/// // arms follow Kinect alone.
/// assert!(tracker.arm(Side::Left).is_none());
/// assert!(!tracker.is_calibrated());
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
    calibration: TposeCalibration,
    calibration_start: Option<f64>,
    calibrated: bool,
    body_id: Option<u32>,
    last_frame_t: Option<f64>,
    arms: [ArmState; 2],
    last_frame: Option<SkeletonFrame>,
    unknown_devices: u64,
}

impl LimbTracker {
    /// A tracker running `method` with `config`'s parameters, for IMUs placed as `placements`.
    pub fn new(
        method: FusionMethod,
        config: &LimbFuseConfig,
        placements: &[ImuPlacement],
    ) -> LimbTracker {
        let stages = method.stages();
        let shoulder_filter = JointFilterConfig::LowPass(LowPassConfig {
            cutoff_hz: config.fusion.shoulder_cutoff_hz,
            ..LowPassConfig::default()
        });
        let arm = |side| ArmState {
            side,
            kinect: None,
            calibration: None,
            elbow_kf: None,
            wrist_kf: None,
            last_directions: None,
            shoulder_filter: JointFilter::new(&shoulder_filter),
            shoulder: None,
            lengths: BoneLengths::default(),
            pose: None,
            chain_due: None,
        };
        LimbTracker {
            method,
            stages,
            fusion: config.fusion,
            guard: InputGuard::default(),
            depth: config.depth.clone(),
            filter: SkeletonFilter::new(&config.joint_filter),
            gate: FacingGate::new(config.facing),
            decision: FacingDecision::default(),
            imus: placements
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
                .collect(),
            calibration: TposeCalibration::default(),
            calibration_start: None,
            calibrated: false,
            body_id: None,
            last_frame_t: None,
            arms: [arm(Side::Left), arm(Side::Right)],
            last_frame: None,
            unknown_devices: 0,
        }
    }

    /// The method this tracker runs.
    pub fn method(&self) -> FusionMethod {
        self.method
    }

    /// Whether the T-pose calibration is done.
    pub fn is_calibrated(&self) -> bool {
        self.calibrated
    }

    /// The latest pose of one arm, once Kinect has seen it: as of the newest sample taken.
    /// Between frames the IMU chain is evaluated here, when asked, rather than on every sample.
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
        if !self.calibrated {
            return;
        }
        let side = self.imus[index].placement.side;
        match self.stages.back_end {
            BackEnd::Kinect => {}
            BackEnd::PositionKalman => self.predict_joints(side, sample.timestamp),
            // The chain pose is computed when asked for ([`LimbTracker::arm`]) or at the next
            // frame, not on every sample: at 1 kHz most would never be read.
            BackEnd::Imu | BackEnd::Orientation => {
                self.arms[side as usize].chain_due = Some(sample.timestamp);
            }
        }
    }

    /// Takes one skeleton frame.
    pub fn on_skeleton(&mut self, frame: &SkeletonFrame) {
        let Ok(frame) = self.guard.check_skeleton(frame.clone()) else {
            return;
        };
        // One body: the first one seen.
        if *self.body_id.get_or_insert(frame.body_id) != frame.body_id {
            return;
        }
        let mut frame = frame;
        frame = match self.stages.depth {
            DepthStage::Off => frame,
            DepthStage::Paper => self.depth.update(&frame),
            DepthStage::Inverted => self.depth.update_inverting(&frame),
        };
        if self.stages.joint_filter {
            frame = self.filter.update(&frame);
        }
        self.decision = self.gate.update(&frame);
        if self.stages.back_end == BackEnd::Orientation {
            reflect_hidden_shoulder(&mut frame);
        }
        self.last_frame = Some(frame.clone());
        let frame_dt = self.last_frame_t.map_or(0.0, |t| frame.timestamp - t);
        self.last_frame_t = Some(frame.timestamp);

        let reliable = self.decision.is_reliable();
        for arm in self.arms.iter_mut() {
            if let Some(k) = kinect_arm(&frame, arm.side) {
                arm.kinect = Some(k);
                let all_tracked = k.elbow_state == TrackingState::Tracked
                    && k.wrist_state == TrackingState::Tracked
                    && k.shoulder_state == TrackingState::Tracked;
                if self.stages.back_end == BackEnd::Orientation && reliable && all_tracked {
                    arm.lengths.add(&k);
                }
                arm.shoulder = Some(if self.stages.back_end == BackEnd::Orientation {
                    arm.shoulder_filter
                        .update(frame.timestamp, k.shoulder, TrackingState::Tracked)
                } else {
                    k.shoulder
                });
            }
        }

        if !self.calibrated {
            self.calibrate(&frame);
            if !self.calibrated {
                for side in [Side::Left, Side::Right] {
                    self.kinect_pose(side, frame.timestamp);
                }
                return;
            }
        }
        for side in [Side::Left, Side::Right] {
            match self.stages.back_end {
                BackEnd::Kinect => self.kinect_pose(side, frame.timestamp),
                BackEnd::Imu => self.chain_pose(side, frame.timestamp),
                BackEnd::PositionKalman => self.correct_joints(side, frame.timestamp),
                BackEnd::Orientation => {
                    self.correct_heading(side, frame.timestamp, frame_dt);
                    self.chain_pose(side, frame.timestamp);
                }
            }
        }
    }

    fn calibrate(&mut self, frame: &SkeletonFrame) {
        let start = *self.calibration_start.get_or_insert(frame.timestamp);
        self.calibration.add(frame);
        if frame.timestamp - start < self.fusion.calibration_s {
            return;
        }
        let min_frames = 10;
        for arm in self.arms.iter_mut() {
            arm.calibration = self.calibration.arm(arm.side, min_frames);
        }
        // IMU alignment needs the arm's bone direction and a running filter.
        for channel in self.imus.iter_mut() {
            let Some(cal) = self.arms[channel.placement.side as usize].calibration else {
                continue;
            };
            if channel.samples == 0 {
                continue;
            }
            let bone = match channel.placement.segment {
                Segment::UpperArm => cal.upper_arm_direction,
                Segment::Forearm => cal.forearm_direction,
            };
            channel.set_alignment(align_imu(bone, channel.sensor_to_earth()));
        }
        // An arm is ready with both its IMUs aligned, or with none placed on it (it is then
        // tracked by Kinect alone, as an arm whose IMU is unplugged).
        let ready = |side: Side| {
            let placed = self.imus.iter().any(|c| c.placement.side == side);
            self.arms[side as usize].calibration.is_some()
                && (self.stages.back_end == BackEnd::Kinect
                    || !placed
                    || [Segment::UpperArm, Segment::Forearm].iter().all(|s| {
                        self.channel(side, *s)
                            .is_some_and(|c| c.alignment.is_some())
                    }))
        };
        if !(ready(Side::Left) && ready(Side::Right)) {
            // Not a usable T-pose (arms missing, IMUs silent): keep collecting, from now.
            self.calibration = TposeCalibration::default();
            self.calibration_start = Some(frame.timestamp);
            return;
        }
        self.calibrated = true;
        let variance = self.fusion.kinect_sigma_m.powi(2);
        for arm in self.arms.iter_mut() {
            if let Some(k) = arm.kinect {
                arm.elbow_kf = Some(JointKalman::new(k.elbow, variance));
                arm.wrist_kf = Some(JointKalman::new(k.wrist, variance));
            }
        }
    }

    fn channel(&self, side: Side, segment: Segment) -> Option<&ImuChannel> {
        self.imus
            .iter()
            .find(|c| c.placement.side == side && c.placement.segment == segment)
    }

    /// Both segments' orientations at `t` (or now), once aligned.
    fn segments(&self, side: Side, at: Option<f64>) -> Option<(Quat, Quat)> {
        let get = |segment| {
            let channel = self.channel(side, segment)?;
            match at {
                Some(t) => channel.segment_orientation_at(t),
                None => channel.segment_orientation(),
            }
        };
        Some((get(Segment::UpperArm)?, get(Segment::Forearm)?))
    }

    fn kinect_pose(&mut self, side: Side, timestamp: f64) {
        if let Some(pose) = self.kinect_pose_at(side, timestamp) {
            self.arms[side as usize].pose = Some(pose);
        }
    }

    fn kinect_pose_at(&self, side: Side, timestamp: f64) -> Option<ArmPose> {
        let k = self.arms[side as usize].kinect?;
        Some(ArmPose {
            timestamp,
            shoulder: k.shoulder,
            elbow: k.elbow,
            wrist: k.wrist,
            hand: k.hand,
            upper_arm: bone_rotation(k.elbow - k.shoulder),
            forearm: bone_rotation(k.wrist - k.elbow),
            source: PoseSource::Kinect,
        })
    }

    /// The IMU chain: segment directions from the IMUs hung on a shoulder position. Stores the
    /// pose (or Kinect's, with an IMU gone quiet); leaves the last one where there is neither.
    fn chain_pose(&mut self, side: Side, timestamp: f64) {
        let arm = &mut self.arms[side as usize];
        arm.chain_due = None;
        if let Some(pose) = self.chain_pose_at(side, timestamp) {
            self.arms[side as usize].pose = Some(pose);
        }
    }

    /// [`LimbTracker::chain_pose`]'s pose, computed without storing it.
    fn chain_pose_at(&self, side: Side, timestamp: f64) -> Option<ArmPose> {
        let imu_only = self.stages.back_end == BackEnd::Imu;
        // An IMU gone quiet (or just back, its heading not yet found) is not used: the arm
        // follows Kinect until it is back.
        let fresh = [Segment::UpperArm, Segment::Forearm]
            .iter()
            .all(|&s| self.channel(side, s).is_some_and(|c| c.is_fresh(timestamp)));
        if !fresh {
            return (!imu_only && self.kinect_fresh(timestamp))
                .then(|| self.kinect_pose_at(side, timestamp))
                .flatten();
        }
        let kinect_fresh = self.kinect_fresh(timestamp);
        let (upper, fore) = self.segments(side, None)?;
        let arm = &self.arms[side as usize];
        let cal = arm.calibration?;
        let shoulder = if imu_only {
            cal.shoulder
        } else {
            arm.shoulder.unwrap_or(cal.shoulder)
        };
        let (upper_m, fore_m) = if imu_only {
            (cal.upper_arm_m, cal.forearm_m)
        } else {
            arm.lengths.get((cal.upper_arm_m, cal.forearm_m))
        };
        let elbow = shoulder + upper * Vec3::X * upper_m;
        let wrist = elbow + fore * Vec3::X * fore_m;
        Some(ArmPose {
            timestamp,
            shoulder,
            elbow,
            wrist,
            hand: wrist + fore * Vec3::X * cal.hand_m,
            upper_arm: upper,
            forearm: fore,
            source: if imu_only || !kinect_fresh {
                PoseSource::Imu
            } else {
                PoseSource::Fused
            },
        })
    }

    /// Whether a skeleton frame arrived recently at session time `now`.
    fn kinect_fresh(&self, now: f64) -> bool {
        self.last_frame_t.is_some_and(|t| now - t <= KINECT_STALE_S)
    }

    /// Kalkbrenner's prediction: move the joints as the IMU chain moves.
    fn predict_joints(&mut self, side: Side, timestamp: f64) {
        let Some((upper, fore)) = self.segments(side, None) else {
            return;
        };
        let q = self.fusion.process_noise_m2_per_s;
        let arm = &mut self.arms[side as usize];
        let Some(cal) = arm.calibration else { return };
        let (u, f) = (upper * Vec3::X, fore * Vec3::X);
        if let Some((u0, f0, t0)) = arm.last_directions {
            let dt = (timestamp - t0) as f32;
            let d_elbow = (u - u0) * cal.upper_arm_m;
            let d_wrist = d_elbow + (f - f0) * cal.forearm_m;
            if let Some(kf) = arm.elbow_kf.as_mut() {
                kf.predict(d_elbow, q, dt);
            }
            if let Some(kf) = arm.wrist_kf.as_mut() {
                kf.predict(d_wrist, q, dt);
            }
        }
        arm.last_directions = Some((u, f, timestamp));
        Self::kalman_pose(arm, upper, fore, timestamp);
    }

    /// Kalkbrenner's correction: Kinect as the measurement, then back onto the bone lengths.
    fn correct_joints(&mut self, side: Side, timestamp: f64) {
        let sigma2 = self.fusion.kinect_sigma_m.powi(2);
        let mut weight = 1.0;
        if self.stages.gate && !self.decision.is_reliable() {
            weight *= self.fusion.turned_away_weight;
        }
        let inferred = self.fusion.inferred_weight;
        let segments = self.segments(side, None);
        let arm = &mut self.arms[side as usize];
        let (Some(k), Some(cal)) = (arm.kinect, arm.calibration) else {
            return;
        };
        let r = |state: TrackingState| match state {
            TrackingState::Tracked => Some(sigma2 / weight),
            TrackingState::Inferred => Some(sigma2 / (weight * inferred)),
            TrackingState::NotTracked => None,
        };
        if let (Some(kf), Some(r)) = (arm.elbow_kf.as_mut(), r(k.elbow_state)) {
            kf.update(k.elbow, r);
        }
        if let (Some(kf), Some(r)) = (arm.wrist_kf.as_mut(), r(k.wrist_state)) {
            kf.update(k.wrist, r);
        }
        // Bone lengths stay those of the calibration.
        if let (Some(e), Some(w)) = (arm.elbow_kf.as_mut(), arm.wrist_kf.as_mut()) {
            e.position =
                k.shoulder + (e.position - k.shoulder).normalize_or_zero() * cal.upper_arm_m;
            w.position = e.position + (w.position - e.position).normalize_or_zero() * cal.forearm_m;
        }
        if let Some((upper, fore)) = segments {
            Self::kalman_pose(arm, upper, fore, timestamp);
        }
    }

    fn kalman_pose(arm: &mut ArmState, upper: Quat, fore: Quat, timestamp: f64) {
        let (Some(k), Some(cal), Some(e), Some(w)) =
            (arm.kinect, arm.calibration, arm.elbow_kf, arm.wrist_kf)
        else {
            return;
        };
        arm.pose = Some(ArmPose {
            timestamp,
            shoulder: k.shoulder,
            elbow: e.position,
            wrist: w.position,
            hand: w.position + fore * Vec3::X * cal.hand_m,
            upper_arm: upper,
            forearm: fore,
            source: PoseSource::Fused,
        });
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
        let seen_at = timestamp - self.fusion.kinect_latency_s;
        let rate = (frame_dt / self.fusion.heading_tau_s).min(1.0) as f32;
        let axis_rate = (frame_dt / self.fusion.axis_tau_s).min(1.0) as f32;
        for segment in [Segment::UpperArm, Segment::Forearm] {
            let (bone, tracked) = match segment {
                Segment::UpperArm => (
                    k.elbow - k.shoulder,
                    k.elbow_state == TrackingState::Tracked,
                ),
                Segment::Forearm => (
                    k.wrist - k.elbow,
                    k.elbow_state == TrackingState::Tracked
                        && k.wrist_state == TrackingState::Tracked,
                ),
            };
            if !tracked {
                continue;
            }
            let Some(channel) = self
                .imus
                .iter_mut()
                .find(|c| c.placement.side == side && c.placement.segment == segment)
            else {
                continue;
            };
            let Some(imu_bone) = channel.segment_orientation_at(seen_at).map(|q| q * Vec3::X)
            else {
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
            if weight < 0.1 {
                continue;
            }
            if channel.resumed {
                // Back after a gap: take Kinect's heading at once, then refine as usual.
                if let Some(alignment) = channel.alignment.as_mut() {
                    alignment.turn_heading(signed_yaw(from, to));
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

fn kinect_arm(frame: &SkeletonFrame, side: Side) -> Option<KinectArm> {
    let shoulder = frame.joint(JointId::shoulder(side));
    let elbow = frame.joint(JointId::elbow(side));
    let wrist = frame.joint(JointId::wrist(side));
    let hand = frame.joint(JointId::hand(side));
    if !(shoulder.has_position() && elbow.has_position() && wrist.has_position()) {
        return None;
    }
    Some(KinectArm {
        shoulder: shoulder.position,
        shoulder_state: shoulder.state,
        elbow: elbow.position,
        wrist: wrist.position,
        hand: if hand.has_position() {
            hand.position
        } else {
            wrist.position
        },
        elbow_state: elbow.state,
        wrist_state: wrist.state,
    })
}

/// A segment rotation from a bone vector alone (what Kinect can give): x along the bone, y as
/// close to up as the bone allows (the segment's up in T-pose); no roll information.
fn bone_rotation(bone: Vec3) -> Quat {
    let Some(x) = bone.try_normalize() else {
        return Quat::IDENTITY;
    };
    match (Vec3::Y - x * x.dot(Vec3::Y)).try_normalize() {
        Some(y) if x.dot(Vec3::Y).abs() < 0.99 => {
            Quat::from_mat3(&glam::Mat3::from_cols(x, y, x.cross(y)))
        }
        _ => Quat::from_rotation_arc(Vec3::X, x),
    }
}
