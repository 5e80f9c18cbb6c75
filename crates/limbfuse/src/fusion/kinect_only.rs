//! The Kinect-only back end (`kinect_raw`, `kinect_corrected`): the arm as the camera saw it.
//!
//! The two methods differ only in their Kinect path, which the tracker runs before any back end:
//! `kinect_raw` takes the joints as reported, `kinect_corrected` after the paper's depth
//! correction (eq. 3) and joint low-pass filter [§4.1]. What remains is the arm of the latest
//! frame: its joints, and a rotation per bone built from the joints alone, which can have no roll
//! about the bone [§2: "lack of information about rotation along the bone"].
//!
//! The back end keeps nothing of its own: its state is the arm Kinect last saw, a [`KinectArm`],
//! which every back end keeps (the others fall back on it, and calibrate from it).

use glam::{Mat3, Quat, Vec3};

use super::{ArmPose, PoseSource};
use crate::event::Segment;
use crate::skeleton::{JointId, Side, SkeletonFrame, TrackingState};

/// One arm as one skeleton frame shows it, after the method's Kinect path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct KinectArm {
    /// The frame that saw it, s.
    pub timestamp: f64,
    pub shoulder: Vec3,
    pub shoulder_state: TrackingState,
    pub elbow: Vec3,
    pub wrist: Vec3,
    /// The hand, or the wrist where the frame has no hand (the least reliable joint).
    pub hand: Vec3,
    pub elbow_state: TrackingState,
    pub wrist_state: TrackingState,
}

impl KinectArm {
    /// The arm `side` of `frame`, where its shoulder, elbow and wrist have positions.
    pub fn from_frame(frame: &SkeletonFrame, side: Side) -> Option<KinectArm> {
        let shoulder = frame.joint(JointId::shoulder(side));
        let elbow = frame.joint(JointId::elbow(side));
        let wrist = frame.joint(JointId::wrist(side));
        let hand = frame.joint(JointId::hand(side));
        if !(shoulder.has_position() && elbow.has_position() && wrist.has_position()) {
            return None;
        }
        Some(KinectArm {
            timestamp: frame.timestamp,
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

    /// Whether the shoulder, elbow and wrist were all tracked (none inferred).
    pub fn all_tracked(&self) -> bool {
        self.elbow_state == TrackingState::Tracked
            && self.wrist_state == TrackingState::Tracked
            && self.shoulder_state == TrackingState::Tracked
    }

    /// The bone of `segment` (not normalised), and whether the camera tracked its far end: the
    /// elbow for the upper arm, elbow and wrist for the forearm.
    pub fn bone(&self, segment: Segment) -> (Vec3, bool) {
        match segment {
            Segment::UpperArm => (
                self.elbow - self.shoulder,
                self.elbow_state == TrackingState::Tracked,
            ),
            Segment::Forearm => (
                self.wrist - self.elbow,
                self.elbow_state == TrackingState::Tracked
                    && self.wrist_state == TrackingState::Tracked,
            ),
        }
    }

    /// The Kinect-only pose: the joints as seen, stamped with the frame's time (so an arm gone
    /// from view ages into [`super::Provenance::Predicted`]), each segment rotated by
    /// [`bone_rotation`].
    pub fn pose(&self) -> ArmPose {
        ArmPose {
            timestamp: self.timestamp,
            shoulder: self.shoulder,
            elbow: self.elbow,
            wrist: self.wrist,
            hand: self.hand,
            upper_arm: bone_rotation(self.elbow - self.shoulder),
            forearm: bone_rotation(self.wrist - self.elbow),
            source: PoseSource::Kinect,
        }
    }
}

/// A segment rotation from a bone vector alone (what Kinect can give): x along the bone, y as
/// close to up as the bone allows (the segment's up in T-pose); no roll information.
///
/// ```
/// use limbfuse::fusion::bone_rotation;
/// use limbfuse::glam::Vec3;
///
/// let forward = bone_rotation(Vec3::new(0.0, 0.0, -0.3));
/// assert!((forward * Vec3::X).distance(Vec3::NEG_Z) < 1e-6);
/// assert!((forward * Vec3::Y).distance(Vec3::Y) < 1e-6);
/// ```
pub fn bone_rotation(bone: Vec3) -> Quat {
    let Some(x) = bone.try_normalize() else {
        return Quat::IDENTITY;
    };
    match (Vec3::Y - x * x.dot(Vec3::Y)).try_normalize() {
        Some(y) if x.dot(Vec3::Y).abs() < 0.99 => {
            Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y)))
        }
        // Straight up or down, "as close to up" is no direction: the shortest turn onto the bone.
        _ => Quat::from_rotation_arc(Vec3::X, x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LimbFuseConfig;
    use crate::depth::DepthCorrection;
    use crate::fusion::synthetic::{self, ArmTruth, Synthetic};
    use crate::fusion::{FusionMethod, LimbTracker};
    use crate::skeleton::Joint;
    use crate::{ImuPlacement, SensorEvent};

    #[test]
    fn bone_rotation_points_x_along_the_bone_and_y_as_near_up_as_it_can() {
        let bone = Vec3::new(-0.3, 0.1, -0.2);
        let q = bone_rotation(bone);
        assert!((q * Vec3::X).distance(bone.normalize()) < 1e-6);
        let y = q * Vec3::Y;
        // Perpendicular to the bone, in the vertical plane through it, pointing up.
        assert!(y.dot(bone).abs() < 1e-6);
        assert!(y.dot(bone.cross(Vec3::Y).normalize()).abs() < 1e-6);
        assert!(y.y > 0.9);
        // Straight down has no "up" to pick: the shortest turn onto it.
        let down = bone_rotation(Vec3::NEG_Y * 0.3);
        assert_eq!(down, Quat::from_rotation_arc(Vec3::X, Vec3::NEG_Y));
        assert_eq!(bone_rotation(Vec3::ZERO), Quat::IDENTITY);
    }

    fn arm_frame() -> SkeletonFrame {
        let mut frame = SkeletonFrame::empty(1.5, 1);
        *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(-0.2, 0.4, 2.0));
        *frame.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(-0.45, 0.25, 1.95));
        *frame.joint_mut(JointId::WristLeft) = Joint {
            position: Vec3::new(-0.5, 0.0, 1.9),
            state: TrackingState::Inferred,
        };
        *frame.joint_mut(JointId::HandLeft) = Joint::tracked(Vec3::new(-0.52, -0.08, 1.9));
        frame
    }

    #[test]
    fn the_pose_is_the_frames_joints_with_rotations_from_the_bones() {
        let frame = arm_frame();
        let k = KinectArm::from_frame(&frame, Side::Left).unwrap();
        let pose = k.pose();
        assert_eq!(pose.timestamp, 1.5);
        assert_eq!(pose.shoulder, Vec3::new(-0.2, 0.4, 2.0));
        assert_eq!(pose.elbow, Vec3::new(-0.45, 0.25, 1.95));
        assert_eq!(pose.wrist, Vec3::new(-0.5, 0.0, 1.9));
        assert_eq!(pose.hand, Vec3::new(-0.52, -0.08, 1.9));
        assert_eq!(pose.upper_arm, bone_rotation(pose.elbow - pose.shoulder));
        assert_eq!(pose.forearm, bone_rotation(pose.wrist - pose.elbow));
        assert_eq!(pose.source, PoseSource::Kinect);
        assert!(!k.all_tracked(), "the wrist is inferred");
        assert_eq!(
            k.bone(Segment::UpperArm),
            (pose.elbow - pose.shoulder, true)
        );
        assert_eq!(k.bone(Segment::Forearm), (pose.wrist - pose.elbow, false));

        // No hand: the wrist stands in. No wrist: no arm. The other arm was never in the frame.
        let mut handless = frame.clone();
        handless.joint_mut(JointId::HandLeft).state = TrackingState::NotTracked;
        let k = KinectArm::from_frame(&handless, Side::Left).unwrap();
        assert_eq!(k.hand, k.wrist);
        let mut wristless = frame.clone();
        wristless.joint_mut(JointId::WristLeft).state = TrackingState::NotTracked;
        assert_eq!(KinectArm::from_frame(&wristless, Side::Left), None);
        assert_eq!(KinectArm::from_frame(&frame, Side::Right), None);
    }

    /// The camera sees a still T-pose 3.5 m away, where eq. 3 moves depth by 8 cm, while the
    /// IMUs say both forearms hang down: the camera-only methods must show the camera's arm.
    fn run(method: FusionMethod) -> (LimbTracker, SkeletonFrame) {
        let away = Vec3::new(0.0, 0.0, 1.5);
        let camera = Synthetic::new(synthetic::still);
        let imus = Synthetic::new(|_| {
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, 90.0),
                ..ArmTruth::t_pose(side)
            })
        });
        let mut tracker = LimbTracker::new(
            method,
            &LimbFuseConfig::default(),
            &ImuPlacement::both_arms(),
        );
        let mut events: Vec<SensorEvent> = imus.events(4.0);
        events.retain(|e| matches!(e, SensorEvent::Imu(_)));
        for event in camera.events(4.0) {
            if let SensorEvent::Skeleton(mut frame) = event {
                frame.joints.iter_mut().for_each(|j| j.position += away);
                events.push(SensorEvent::Skeleton(frame));
            }
        }
        synthetic::in_time_order(&mut events);
        let mut last = None;
        for event in &events {
            tracker.process(event);
            if let SensorEvent::Skeleton(frame) = event {
                last = Some(frame.as_ref().clone());
            }
        }
        assert!(tracker.is_calibrated());
        (tracker, last.unwrap())
    }

    #[test]
    fn kinect_raw_returns_the_camera_bones_as_reported() {
        let (tracker, raw) = run(FusionMethod::KinectRaw);
        let pose = tracker.arm(Side::Left).unwrap();
        let expected = KinectArm::from_frame(&raw, Side::Left).unwrap().pose();
        assert_eq!(pose, expected);
        assert!(synthetic::angle_deg(pose.forearm * Vec3::X, Vec3::NEG_X) < 1e-3);
        assert_eq!(tracker.corrected_frame(), Some(&raw));
    }

    #[test]
    fn kinect_corrected_returns_the_corrected_camera_bones() {
        let (tracker, raw) = run(FusionMethod::KinectCorrected);
        let corrected = tracker.corrected_frame().unwrap();
        for side in [Side::Left, Side::Right] {
            let pose = tracker.arm(side).unwrap();
            assert_eq!(pose, KinectArm::from_frame(corrected, side).unwrap().pose());
            // Eq. 3 on the depth (the joint filter has settled on the still arm).
            let raw_z = f64::from(raw.joint(JointId::wrist(side)).position.z);
            let expected = DepthCorrection::default().corrected_depth(raw_z) as f32;
            assert!(
                (raw_z as f32 - expected).abs() > 0.05,
                "a correction to see"
            );
            assert!(
                (pose.wrist.z - expected).abs() < 1e-4,
                "{} {expected}",
                pose.wrist.z
            );
            assert!(synthetic::angle_deg(pose.forearm * Vec3::X, pose.upper_arm * Vec3::X) < 0.5);
        }
    }
}
