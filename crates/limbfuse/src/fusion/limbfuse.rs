//! The limbfuse back end (`limbfuse`, ours): orientation-based fusion.
//!
//! The paper fuses the two devices to fill in what each lacks: "Kinect – roll – rotation along
//! the bone; IMU – yaw – rotation around gravity vector" [§4.3]. Where Kalkbrenner's method fuses
//! joint positions, this one fuses where the information is: each segment's rotation comes from
//! its IMU (roll included), hung on the shoulder, which only Kinect sees; Kinect supplies what the
//! IMUs cannot, each IMU's heading and the chain's anchor.
//!
//! - **Kinect path**: depth corrected by the error model of eq. 2 inverted (exact where eq. 3's
//!   first-order correction is centimetres off, [`crate::depth::DepthCorrection::inverted_depth`]),
//!   the joint filter and the facing gate [§4.1], and a shoulder Kinect only infers (the far one,
//!   when the user turns away) mirrored from the tracked one ([`reflect_hidden_shoulder`]).
//! - **IMU path**: temperature (eq. 4), then VQF, which estimates the gyroscope's bias itself.
//! - **Fusion**, per arm ([`LimbfuseArm`]): each segment's rotation from its IMU where that IMU is
//!   worn, fresh and aligned, from Kinect's bone otherwise; the shoulder tracked and brought to the
//!   present ([`super::shoulder`]); bone lengths averaged over the session's reliable frames.
//!   While the gate says Kinect is reliable, each IMU's heading and strap axis are turned toward
//!   Kinect's bone ([`correct_heading`]), compared at the instant Kinect shows, which is Kinect's
//!   latency ago: estimated from the data ([`KinectLatency`], [`super::latency`]).

use glam::{Quat, Vec3};

use super::calibration::{ArmCalibration, align_with_axis, align_with_heading, signed_yaw};
use super::imu_channel::ImuChannel;
use super::imu_channel::{ImuAlignment, earth_to_camera_tilt};
use super::kinect_only::{KinectArm, bone_rotation};
use super::latency::{self, CANDIDATES, LatencyEstimator};
use super::shoulder::ShoulderTracker;
use super::shoulder_placement::ShoulderFix;
use super::{ArmPose, FusionConfig, PoseSource};
use crate::event::Segment;
use crate::skeleton::{Joint, JointId, Side, SkeletonFrame, TrackingState};

/// Acceleration noise of the settled shoulder's track, m/s²: large, so that it smooths little
/// more (the joint filter has smoothed it already) and only carries it over the latency.
const SETTLED_SHOULDER_ACCEL_M_S2: f32 = 10.0;

/// The limbfuse back end's state of one arm: what it knows of the shoulder and the bones. It
/// learns from every frame, calibrated or not.
#[derive(Debug, Clone)]
pub(super) struct LimbfuseArm {
    /// The shoulder tracked from Kinect's unfiltered joints.
    shoulder: ShoulderTracker,
    /// The shoulder after the joint filter, tracked lightly: what a still trunk is best seen by.
    settled_shoulder: ShoulderTracker,
    lengths: BoneLengths,
}

impl LimbfuseArm {
    /// An arm not seen yet.
    pub fn new(config: &FusionConfig) -> LimbfuseArm {
        LimbfuseArm {
            shoulder: ShoulderTracker::new(
                config.shoulder_still_accel_m_s2,
                config.shoulder_moving_accel_m_s2,
            ),
            settled_shoulder: ShoulderTracker::new(
                SETTLED_SHOULDER_ACCEL_M_S2,
                SETTLED_SHOULDER_ACCEL_M_S2,
            ),
            lengths: BoneLengths::default(),
        }
    }

    /// Takes one frame's view of the arm, seen by Kinect at `seen_at` (the frame's time less the
    /// latency): its shoulder before the joint filter (`unfiltered_shoulder`), and the arm after
    /// it (`seen`, where the frame has it), whose bones count toward the lengths when the camera
    /// is `reliable` and every joint tracked.
    ///
    /// From a camera that only guesses depth, `placed` is the shoulder the arm's IMUs and its
    /// joints in the picture place ([`super::shoulder_placement`]): it is taken in place of the
    /// camera's, on both tracks.
    pub fn see(
        &mut self,
        unfiltered_shoulder: &Joint,
        seen: Option<&KinectArm>,
        reliable: bool,
        seen_at: f64,
        placed: Option<ShoulderFix>,
    ) {
        if let Some(fix) = placed {
            // The track is one isotropic filter: the depth, the least certain axis, sets it.
            let sigma = fix.depth_sigma_m;
            self.shoulder.update(seen_at, fix.position, sigma);
            self.settled_shoulder.update(seen_at, fix.position, sigma);
        } else if unfiltered_shoulder.has_position() {
            let position = unfiltered_shoulder.position;
            let sigma = shoulder_sigma_m(position.z, unfiltered_shoulder.state);
            self.shoulder.update(seen_at, position, sigma);
        }
        let Some(k) = seen else {
            return;
        };
        if reliable && k.all_tracked() {
            self.lengths.add(k);
        }
        if placed.is_none() {
            let sigma = shoulder_sigma_m(k.shoulder.z, k.shoulder_state);
            self.settled_shoulder.update(seen_at, k.shoulder, sigma);
        }
    }

    /// The arm at `timestamp`: each segment's rotation from its IMU (`imu_segments`, where that
    /// IMU is worn, fresh and aligned), from Kinect's last view of it (`kinect`) otherwise (an arm
    /// with an IMU on the forearm only, or one just back after a gap), on the shoulder brought to
    /// `timestamp`. Where a segment needs Kinect and Kinect is not `kinect_fresh`, `None`: the
    /// last pose is held (and ages into `Predicted`).
    pub fn pose(
        &self,
        cal: &ArmCalibration,
        kinect: Option<&KinectArm>,
        imu_segments: (Option<Quat>, Option<Quat>),
        kinect_fresh: bool,
        timestamp: f64,
    ) -> Option<ArmPose> {
        let (upper, fore) = match (imu_segments.0, imu_segments.1, kinect) {
            (Some(u), Some(f), _) => (u, f),
            // No IMU to go on: Kinect, while it is there.
            (None, None, _) | (_, _, None) => {
                return kinect_fresh.then(|| kinect.map(KinectArm::pose)).flatten();
            }
            _ if !kinect_fresh => return None,
            (u, f, Some(k)) => (
                u.unwrap_or_else(|| bone_rotation(k.elbow - k.shoulder)),
                f.unwrap_or_else(|| bone_rotation(k.wrist - k.elbow)),
            ),
        };
        let (upper_m, fore_m) = self.lengths.get((cal.upper_arm_m, cal.forearm_m));
        Some(ArmPose::chain(
            timestamp,
            self.shoulder_at(timestamp).unwrap_or(cal.shoulder),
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

    /// The bone lengths (upper arm, forearm) the pose uses: the session's means, or the
    /// calibration's before any reliable frame.
    pub fn bone_lengths(&self, cal: &ArmCalibration) -> (f32, f32) {
        self.lengths.get((cal.upper_arm_m, cal.forearm_m))
    }

    /// Starts the bone lengths' means from saved ones ([`super::restart`]), weighted as
    /// [`SEEDED_LENGTH_FRAMES`] frames.
    pub fn seed_lengths(&mut self, upper_arm_m: f32, forearm_m: f32) {
        let n = f64::from(SEEDED_LENGTH_FRAMES);
        self.lengths = BoneLengths {
            upper_arm_sum: f64::from(upper_arm_m) * n,
            forearm_sum: f64::from(forearm_m) * n,
            frames: SEEDED_LENGTH_FRAMES,
        };
    }

    /// Takes a saved shoulder position ([`super::restart`]) as a precise view at `seen_at`: the
    /// arm carries on from where it was.
    pub fn seed_shoulder(&mut self, seen_at: f64, shoulder: Vec3) {
        const SAVED_SIGMA_M: f32 = 0.001;
        self.shoulder.update(seen_at, shoulder, SAVED_SIGMA_M);
        self.settled_shoulder
            .update(seen_at, shoulder, SAVED_SIGMA_M);
    }

    /// The shoulder at `t`, once seen: a still trunk is best seen through the joint filter, a
    /// moving one by the track; mixed by how likely the track thinks the trunk is moving.
    fn shoulder_at(&self, t: f64) -> Option<Vec3> {
        let moving = self.shoulder.moving_probability();
        match (self.settled_shoulder.at(t), self.shoulder.at(t)) {
            (Some(settled), Some(tracked)) => Some(settled.lerp(tracked, moving)),
            (settled, tracked) => tracked.or(settled),
        }
    }
}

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

/// Saved bone lengths count as this many frames (a minute at 30 Hz) in the means after a restart.
const SEEDED_LENGTH_FRAMES: u32 = 1800;

/// Running means of an arm's bone lengths over every reliable frame since the session began.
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

    /// The means (upper arm, forearm), or `fallback` before any frame.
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

/// The heading correction, at each frame while Kinect is reliable: turns the IMU `channel`'s
/// heading toward the bone Kinect saw at `seen_at` (`seen_bone`, not normalised), compared with
/// the IMU's direction at that same (delayed) instant, by the fraction `rate` of the error
/// (clamped at 20°); and its strap axis by `axis_rate` ([`ImuChannel::refine_axis`]).
///
/// Heading is only observable from a bone that is far from vertical, and weighs by how far. A
/// channel back after a gap, or calibrated on a hanging arm (its heading never known), takes
/// Kinect's heading at once, the first time the bone is clearly lifted.
pub(super) fn correct_heading(
    channel: &mut ImuChannel,
    seen_bone: Vec3,
    seen_at: f64,
    rate: f32,
    axis_rate: f32,
) {
    let Some(imu_bone) = channel.bone_direction_at(seen_at) else {
        return;
    };
    let Some(seen) = seen_bone.try_normalize() else {
        return;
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
        return;
    }
    if channel.resumed {
        // Back after a gap, or never known: take Kinect's heading at once, then refine as usual.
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
        return;
    }
    let error = signed_yaw(from, to).clamp(-0.35, 0.35);
    if let Some(alignment) = channel.alignment.as_mut() {
        alignment.turn_heading(error * weight * rate);
    }
    channel.refine_axis(seen, seen_at, axis_rate);
}

/// The mounting search ([`crate::mounting`]), at each frame while Kinect is reliable: takes the
/// bone Kinect saw at `seen_at` (`seen_bone`, before the joint filter) with the filter's
/// orientation then. Once the search tells the mounting, the channel is aligned with it, the
/// segment frame defined as at calibration; the search goes on, and an estimate with half the
/// heading error replaces the one in use, until the error is below
/// [`REFINED_MOUNTING_SIGMA_RAD`] or [`MOUNTING_SEARCH_FRAMES`] frames were taken (the filter's
/// heading drifts, slowly: the search assumes it still).
pub(super) fn find_mounting(channel: &mut ImuChannel, seen_bone: Vec3, seen_at: f64) {
    let sensor_to_earth = channel.sensor_to_earth_at(seen_at);
    let Some(fit) = channel.mounting.as_mut() else {
        return;
    };
    fit.search
        .update(earth_to_camera_tilt() * sensor_to_earth, seen_bone, 1.0);
    let reference = *fit.reference.get_or_insert(sensor_to_earth);
    if let Some(sensor_to_segment) = fit.known {
        // A saved mounting: only the heading is fitted, once the bone has been seen off the
        // vertical for a while.
        let axis = sensor_to_segment.inverse() * Vec3::X;
        if fit.search.weight() < RESTORED_HEADING_FRAMES
            || fit.search.horizontal_weight() < 0.5 * RESTORED_HEADING_FRAMES
        {
            return;
        }
        if let Some(heading) = fit.search.heading_for_axis(axis) {
            channel.mounting = None;
            channel.set_alignment(Some(ImuAlignment::new(heading, sensor_to_segment)));
        }
        return;
    }
    let Some(found) = fit.search.estimate() else {
        return;
    };
    let better = fit
        .found_sigma_rad
        .is_none_or(|sigma| found.heading_sigma_rad < 0.9 * sigma);
    let done = found.heading_sigma_rad < REFINED_MOUNTING_SIGMA_RAD
        || fit.search.weight() >= MOUNTING_SEARCH_FRAMES;
    let outward = fit.outward;
    if better {
        fit.found_sigma_rad = Some(found.heading_sigma_rad);
        // The search's heading is as good as Kinect's first view of a lifted arm.
        channel.pending_heading = None;
        channel.resumed = false;
        channel.set_alignment(Some(align_with_axis(
            found.heading_rad,
            found.axis,
            outward,
            reference,
        )));
    }
    if done {
        channel.mounting = None;
    }
}

/// A restored mounting's heading is fitted over this many frames.
pub(super) const RESTORED_HEADING_FRAMES: f64 = 45.0;

/// The mounting search stops refining once its heading's error is below this, radians (0.5°).
pub(super) const REFINED_MOUNTING_SIGMA_RAD: f32 = 0.0087;
/// … or after this many frames (30 s at 30 Hz).
pub(super) const MOUNTING_SEARCH_FRAMES: f64 = 900.0;

/// A shoulder Kinect only infers (the far one, when the user turns away) is rebuilt as the mirror
/// of the tracked one about the tracked shoulder centre, which Kinect places midway between them.
pub(super) fn reflect_hidden_shoulder(frame: &mut SkeletonFrame) {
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

/// Kinect's latency, estimated from the data ([`super::latency`]): each tracked bone Kinect saw
/// in a reliable frame, against its IMU's direction at every candidate latency.
#[derive(Debug, Clone)]
pub(super) struct KinectLatency {
    estimator: LatencyEstimator,
    /// Which frame of three the estimate is next evaluated on, and the time since it last was.
    phase: u8,
    dt: f64,
    /// Kinect's recent directions of each arm's upper arm and forearm (unfiltered), by side.
    trails: [[BoneTrail; 2]; 2],
}

impl KinectLatency {
    /// An estimate that starts from `prior_s` (the configured latency).
    pub fn new(prior_s: f64) -> KinectLatency {
        KinectLatency {
            estimator: LatencyEstimator::new(prior_s),
            phase: 0,
            dt: 0.0,
            trails: [[BoneTrail::default(); 2]; 2],
        }
    }

    /// The estimate, s: the prior until the arms have moved enough to tell.
    pub fn estimate_s(&self) -> f64 {
        self.estimator.estimate_s()
    }

    /// Whether the estimate comes from the data.
    pub fn is_estimated(&self) -> bool {
        self.estimator.is_estimated()
    }

    /// Takes a reliable frame before the joint filter (`unfiltered`), `frame_dt` after the last;
    /// `channel(side, segment)` is the IMU worn there.
    pub fn update<'a>(
        &mut self,
        unfiltered: &SkeletonFrame,
        channel: impl Fn(Side, Segment) -> Option<&'a ImuChannel>,
        frame_dt: f64,
    ) {
        if frame_dt <= 0.0 {
            return;
        }
        let timestamp = unfiltered.timestamp;
        // The latency changes slowly and its evidence piles up over tens of seconds: every third
        // frame is enough, at a third of the cost.
        self.dt += frame_dt;
        self.phase = (self.phase + 1) % 3;
        let evaluate = self.phase == 0;
        let mut errors = [0.0f32; CANDIDATES];
        let mut motion = 0.0f32;
        let believed =
            ((self.estimator.estimate_s() / latency::STEP_S).round() as usize).min(CANDIDATES - 1);
        for side in [Side::Left, Side::Right] {
            let seen = KinectArm::from_frame(unfiltered, side);
            for segment in [Segment::UpperArm, Segment::Forearm] {
                let trail = &mut self.trails[side as usize][super::segment_index(segment)];
                let bone = seen.and_then(|k| {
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
                let Some(channel) = channel(side, segment).filter(|c| c.is_fresh(timestamp)) else {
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
            self.estimator.add(&errors, motion, self.dt);
        }
        self.dt = 0.0;
    }

    /// Forgets the bones' recent directions: a trail must span consecutive reliable frames.
    pub fn forget_trails(&mut self) {
        self.trails = [[BoneTrail::default(); 2]; 2];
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LimbFuseConfig;
    use crate::fusion::synthetic::{self, ArmTruth, Synthetic};
    use crate::fusion::{FusionMethod, LimbTracker};
    use crate::{ImuPlacement, SensorEvent};

    fn tracker() -> LimbTracker {
        LimbTracker::new(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            &ImuPlacement::both_arms(),
        )
    }

    fn t_pose_arm(t: f64) -> KinectArm {
        let [shoulder, elbow, wrist, hand] = ArmTruth::t_pose(Side::Left).joints(Side::Left);
        KinectArm {
            timestamp: t,
            shoulder,
            shoulder_state: TrackingState::Tracked,
            elbow,
            wrist,
            hand,
            elbow_state: TrackingState::Tracked,
            wrist_state: TrackingState::Tracked,
        }
    }

    fn calibration() -> ArmCalibration {
        ArmCalibration {
            shoulder: synthetic::shoulder(Side::Left),
            upper_arm_m: 0.3,
            forearm_m: 0.25,
            hand_m: 0.08,
            upper_arm_direction: Vec3::NEG_X,
            forearm_direction: Vec3::NEG_X,
            outward: Vec3::NEG_X,
            still_until_s: 0.0,
        }
    }

    #[test]
    fn the_pose_takes_each_segment_from_its_imu_or_from_kinect() {
        let cal = calibration();
        let arm = LimbfuseArm::new(&FusionConfig::default());
        let k = t_pose_arm(1.0);
        let down = synthetic::lowered(Side::Left, 90.0);
        let out = synthetic::t_pose_segment(Side::Left);
        // Both IMUs: the chain on the calibrated shoulder (no shoulder seen yet).
        let pose = arm.pose(&cal, Some(&k), (Some(out), Some(down)), true, 1.2);
        let pose = pose.unwrap();
        assert_eq!((pose.timestamp, pose.source), (1.2, PoseSource::Fused));
        assert_eq!(pose.shoulder, cal.shoulder);
        assert!(pose.wrist.distance(k.elbow + Vec3::NEG_Y * 0.25) < 1e-6);
        // The forearm's IMU silent: its segment from Kinect's bone, the upper arm's from its IMU.
        let pose = arm
            .pose(&cal, Some(&k), (Some(down), None), true, 1.2)
            .unwrap();
        assert_eq!(pose.upper_arm, down);
        assert_eq!(pose.forearm, bone_rotation(k.wrist - k.elbow));
        // ...but only while Kinect is there: otherwise the last pose is held.
        assert_eq!(
            arm.pose(&cal, Some(&k), (Some(down), None), false, 1.2),
            None
        );
        // Both IMUs quiet: Kinect's arm, while Kinect is there.
        assert_eq!(
            arm.pose(&cal, Some(&k), (None, None), true, 1.2),
            Some(k.pose())
        );
        assert_eq!(arm.pose(&cal, Some(&k), (None, None), false, 1.2), None);
        // Kinect gone: the IMUs alone.
        let pose = arm
            .pose(&cal, Some(&k), (Some(out), Some(out)), false, 1.2)
            .unwrap();
        assert_eq!(pose.source, PoseSource::Imu);
    }

    #[test]
    fn bone_lengths_are_the_means_of_the_reliable_fully_tracked_frames() {
        let mut arm = LimbfuseArm::new(&FusionConfig::default());
        let cal = calibration();
        let shoulder = Joint::tracked(cal.shoulder);
        let mut k = t_pose_arm(0.0);
        // Forearms of 0.24 and 0.28 m seen reliably, one of 0.5 m while turned away, one with an
        // inferred wrist: the mean is 0.26 m.
        for (i, (forearm, reliable, wrist_state)) in [
            (0.24, true, TrackingState::Tracked),
            (0.5, false, TrackingState::Tracked),
            (0.5, true, TrackingState::Inferred),
            (0.28, true, TrackingState::Tracked),
        ]
        .into_iter()
        .enumerate()
        {
            k.wrist = k.elbow + Vec3::NEG_X * forearm;
            k.wrist_state = wrist_state;
            arm.see(
                &shoulder,
                Some(&k),
                reliable,
                f64::from(i as u32) / 30.0,
                None,
            );
        }
        assert_eq!(arm.lengths.frames, 2);
        let (upper, fore) = arm.lengths.get((cal.upper_arm_m, cal.forearm_m));
        assert!(
            (upper - 0.3).abs() < 1e-6 && (fore - 0.26).abs() < 1e-6,
            "{fore}"
        );
        let out = synthetic::t_pose_segment(Side::Left);
        let pose = arm
            .pose(&cal, Some(&k), (Some(out), Some(out)), true, 0.1)
            .unwrap();
        assert!((pose.wrist.distance(pose.elbow) - 0.26).abs() < 1e-6);
        assert_eq!(BoneLengths::default().get((0.3, 0.25)), (0.3, 0.25));
    }

    #[test]
    fn a_trail_gives_the_direction_three_frames_back() {
        let mut trail = BoneTrail::default();
        let direction = |i: u32| Vec3::new(i as f32, 0.0, 0.0);
        for i in 0..3 {
            assert_eq!(trail.push(f64::from(i), direction(i)), None);
        }
        for i in 3..7 {
            assert_eq!(
                trail.push(f64::from(i), direction(i)),
                Some((f64::from(i - 3), direction(i - 3)))
            );
        }
    }

    #[test]
    fn a_hidden_shoulder_is_mirrored_about_the_shoulder_centre() {
        let mut frame = SkeletonFrame::empty(0.0, 1);
        *frame.joint_mut(JointId::ShoulderCenter) = Joint::tracked(Vec3::new(0.0, 0.45, 2.0));
        *frame.joint_mut(JointId::ShoulderRight) = Joint::tracked(Vec3::new(0.1, 0.45, 1.85));
        *frame.joint_mut(JointId::ShoulderLeft) = Joint {
            position: Vec3::new(-0.05, 0.4, 2.3),
            state: TrackingState::Inferred,
        };
        let mut mirrored = frame.clone();
        reflect_hidden_shoulder(&mut mirrored);
        let left = mirrored.joint(JointId::ShoulderLeft);
        assert!(left.position.distance(Vec3::new(-0.1, 0.45, 2.15)) < 1e-6);
        assert_eq!(left.state, TrackingState::Inferred);
        assert_eq!(
            mirrored.joint(JointId::ShoulderRight),
            frame.joint(JointId::ShoulderRight)
        );
        // Without a tracked centre there is nothing to mirror about.
        frame.joint_mut(JointId::ShoulderCenter).state = TrackingState::Inferred;
        let mut untouched = frame.clone();
        reflect_hidden_shoulder(&mut untouched);
        assert_eq!(untouched, frame);
    }

    #[test]
    fn the_shoulder_noise_grows_with_distance_and_triples_when_inferred() {
        assert_eq!(shoulder_sigma_m(2.0, TrackingState::Tracked), 0.007);
        assert_eq!(shoulder_sigma_m(0.8, TrackingState::Tracked), 0.0035);
        assert!((shoulder_sigma_m(4.0, TrackingState::Inferred) - 0.042).abs() < 1e-7);
    }

    /// Runs `events` through a limbfuse tracker, calling `each` after every event.
    fn run(events: &[SensorEvent], mut each: impl FnMut(&mut LimbTracker, &SensorEvent)) {
        let mut tracker = tracker();
        for event in events {
            tracker.process(event);
            each(&mut tracker, event);
        }
    }

    #[test]
    fn a_silent_imus_segment_is_handed_to_kinect() {
        // Calibrated in T-pose; the left forearm's IMU (device 1) falls silent at 3 s; from
        // 3.5 s to 5 s both forearms are lowered 90°.
        let session = Synthetic::new(|t| {
            let deg = 90.0 * synthetic::ramp(t, 3.5, 5.0);
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, deg),
                ..ArmTruth::t_pose(side)
            })
        });
        let mut events = session.events(6.0);
        events
            .retain(|e| !matches!(e, SensorEvent::Imu(s) if s.device_id == 1 && s.timestamp > 3.0));
        let mut checked = 0;
        run(&events, |tracker, event| {
            let t = event.timestamp();
            let Some(pose) = tracker.arm(Side::Left).filter(|_| t > 2.9) else {
                return;
            };
            let [upper, fore] = [0, 1].map(|i| tracker.imus[i].segment_orientation().unwrap());
            assert_eq!(pose.upper_arm, upper, "the upper arm from its IMU at {t}");
            if t < 3.0 {
                assert_eq!(pose.forearm, fore, "the forearm from its IMU at {t}");
            } else if t > 3.0 + ImuChannel::STALE_S {
                let k = tracker.arms[0].kinect.unwrap();
                assert_eq!(
                    pose.forearm,
                    bone_rotation(k.wrist - k.elbow),
                    "from Kinect at {t}"
                );
                assert_eq!(pose.source, PoseSource::Fused);
                checked += 1;
            }
            if t == 6.0 {
                assert!(synthetic::angle_deg(pose.forearm * Vec3::X, Vec3::NEG_Y) < 3.0);
                let right = tracker.arm(Side::Right).unwrap();
                assert!(synthetic::angle_deg(right.forearm * Vec3::X, Vec3::NEG_Y) < 3.0);
            }
        });
        assert!(checked > 500, "{checked}");
    }

    #[test]
    fn kinect_turns_a_wrong_heading_back_with_its_time_constant() {
        // A still T-pose; at 3 s the left upper arm's heading is knocked 0.3 rad (17°) off.
        let events = Synthetic::new(synthetic::still).events(12.0);
        let mut error_deg = Vec::new();
        run(&events, |tracker, event| {
            let SensorEvent::Skeleton(frame) = event else {
                return;
            };
            if (frame.timestamp - 3.0).abs() < 1e-9 {
                let alignment = tracker.imus[0].alignment.as_mut().unwrap();
                alignment.turn_heading(0.3);
            }
            if frame.timestamp >= 3.0 {
                let bone = tracker.imus[0].bone_direction_at(frame.timestamp).unwrap();
                error_deg.push(synthetic::angle_deg(bone, Vec3::NEG_X));
            }
        });
        // The heading turns with τ = 2 s and the strap axis, within its 5° cone, with 10 s: the
        // error decays as exp(−t (1/2 + 1/10)), e^−1.2 after 2 s; after 8 s under 2 % is left.
        let start = error_deg[0];
        assert!((start - 17.19).abs() < 0.1, "{start}");
        let after_2_s = error_deg[60] / start;
        assert!((after_2_s - (-1.2f32).exp()).abs() < 0.02, "{after_2_s}");
        assert!(error_deg[240] < 0.02 * start, "{}", error_deg[240]);
    }

    #[test]
    fn a_heading_unknown_from_a_hanging_arm_is_found_when_the_arm_is_lifted() {
        // Calibrated with the arms hanging, then lifted into T-pose from 4 s to 5.5 s.
        let session = Synthetic::new(|t| {
            let deg = 90.0 * (1.0 - synthetic::ramp(t, 4.0, 5.5));
            [Side::Left, Side::Right].map(|side| ArmTruth {
                upper_arm: synthetic::lowered(side, deg),
                forearm: synthetic::lowered(side, deg),
            })
        });
        let mut waited = false;
        run(&session.events(7.0), |tracker, event| {
            let t = event.timestamp();
            if (3.5..4.0).contains(&t) && tracker.arm(Side::Left).is_some() {
                // Calibrated, the heading pending: the segments follow Kinect.
                assert!(tracker.imus[0].pending_heading.is_some() && tracker.imus[0].resumed);
                let k = tracker.arms[0].kinect.unwrap();
                let pose = tracker.arm(Side::Left).unwrap();
                assert_eq!(pose.upper_arm, bone_rotation(k.elbow - k.shoulder));
                waited = true;
            }
            if t == 7.0 {
                let channel = &tracker.imus[0];
                assert!(channel.pending_heading.is_none() && !channel.resumed);
                let pose = tracker.arm(Side::Left).unwrap();
                assert_eq!(pose.upper_arm, channel.segment_orientation().unwrap());
                assert!(synthetic::angle_deg(pose.upper_arm * Vec3::X, Vec3::NEG_X) < 2.0);
                // The roll too: the segment's y is the T-pose's up.
                assert!(synthetic::angle_deg(pose.upper_arm * Vec3::Y, Vec3::Y) < 3.0);
            }
        });
        assert!(waited);
    }

    #[test]
    fn the_latency_is_estimated_from_swinging_arms() {
        // The camera 120 ms late (the method starts from 60 ms); the forearms swing up and down.
        let mut session = Synthetic::new(|t| {
            let deg = 45.0 + 35.0 * (2.5 * t).sin() as f32 * synthetic::ramp(t, 3.0, 4.0);
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, deg),
                ..ArmTruth::t_pose(side)
            })
        });
        session.kinect_latency_s = 0.12;
        let mut estimate = None;
        run(&session.events(40.0), |tracker, _| {
            estimate = tracker.kinect_latency_estimate_s();
        });
        let estimate = estimate.expect("estimated");
        assert!((estimate - 0.12).abs() < 0.01, "{estimate}");
    }

    #[test]
    fn an_arm_out_of_sight_is_not_corrected_toward_where_it_was_last_seen() {
        // Calibrated in T-pose; from 3.5 s the camera sees the body but not the left elbow,
        // wrist and hand; from 4 s to 4.6 s the left forearm is lowered 60°, which only its IMU
        // sees. The heading and strap corrections must not pull it back toward the last bone seen.
        let session = Synthetic::new(|t| {
            let deg = 60.0 * synthetic::ramp(t, 4.0, 4.6);
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, deg),
                ..ArmTruth::t_pose(side)
            })
        });
        let mut events = session.events(8.0);
        for event in &mut events {
            if let SensorEvent::Skeleton(frame) = event
                && frame.timestamp >= 3.5
            {
                for id in [JointId::ElbowLeft, JointId::WristLeft, JointId::HandLeft] {
                    frame.joint_mut(id).state = TrackingState::NotTracked;
                }
            }
        }
        let mut last = None;
        run(&events, |tracker, _| last = tracker.arm(Side::Left));
        let pose = last.expect("tracked");
        let truth = synthetic::lowered(Side::Left, 60.0) * Vec3::X;
        let error = synthetic::angle_deg(pose.forearm * Vec3::X, truth);
        assert!(error < 0.5, "{error}° off after 3.4 s out of sight");
    }

    #[test]
    fn orientations_fused_by_the_devices_track_the_arm_as_raw_samples_do() {
        // The forearms are lowered 60° from 3 s to 4.5 s. Each device sends its own orientation,
        // with its own heading, in place of raw samples; the left forearm's sends no acceleration.
        let session = Synthetic::new(|t| {
            let deg = 60.0 * synthetic::ramp(t, 3.0, 4.5);
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, deg),
                ..ArmTruth::t_pose(side)
            })
        });
        let events: Vec<SensorEvent> = session
            .events(6.0)
            .into_iter()
            .map(|e| match e {
                SensorEvent::Imu(raw) => {
                    let placement = ImuPlacement::both_arms()[raw.device_id as usize];
                    let heading = 0.7 * raw.device_id as f32 - 1.0;
                    let mut sample = session.orientation(placement, raw.timestamp, heading);
                    if raw.device_id == 1 {
                        sample.acceleration = None;
                    }
                    SensorEvent::Orientation(sample)
                }
                other => other,
            })
            .collect();
        let mut last_t = 0.0;
        run(&events, |tracker, event| {
            last_t = event.timestamp();
            if last_t != 6.0 {
                return;
            }
            assert_eq!(tracker.rejections().dropped(), 0);
            assert_eq!(tracker.unknown_device_samples(), 0);
            for side in [Side::Left, Side::Right] {
                let pose = tracker.arm(side).expect("tracked");
                let truth = ArmTruth {
                    forearm: synthetic::lowered(side, 60.0),
                    ..ArmTruth::t_pose(side)
                };
                let [_, elbow, wrist, _] = truth.joints(side);
                // From the devices' orientations: the forearm's IMU channel is the pose's.
                let channel = &tracker.imus[2 * side as usize + 1];
                assert_eq!(pose.forearm, channel.segment_orientation().unwrap());
                assert!(
                    synthetic::angle_deg(pose.forearm * Vec3::X, truth.forearm * Vec3::X) < 1.0
                );
                assert!(pose.elbow.distance(elbow) < 0.01, "{side:?} {}", pose.elbow);
                assert!(pose.wrist.distance(wrist) < 0.01, "{side:?} {}", pose.wrist);
            }
        });
        assert_eq!(last_t, 6.0);
    }

    #[test]
    fn other_methods_estimate_no_latency() {
        let session = Synthetic::new(synthetic::still);
        let mut tracker = LimbTracker::new(
            FusionMethod::Compensated,
            &LimbFuseConfig::default(),
            &ImuPlacement::both_arms(),
        );
        session.events(3.0).iter().for_each(|e| tracker.process(e));
        assert!(tracker.latency.is_none());
        assert_eq!(tracker.kinect_latency_estimate_s(), None);
    }
}
