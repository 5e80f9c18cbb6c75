//! Skeleton frames of a user standing in a chosen pose: camera only, noiseless, for scripted
//! demos, screenshots and exercise tests, where a known posture matters more than sensor realism.
//!
//! ```
//! use limbfuse::{JointId, Side};
//! use limbfuse_sim::posed::StandingPose;
//!
//! // The right arm raised 135° to the side, the left hanging down.
//! let pose = StandingPose { right_abduction_deg: 135.0, ..StandingPose::default() };
//! let frame = pose.frame(0.0, 1);
//! let shoulder = frame.joint(JointId::shoulder(Side::Right)).position;
//! let wrist = frame.joint(JointId::wrist(Side::Right)).position;
//! assert!(wrist.y > shoulder.y && wrist.x > shoulder.x); // up, and out to the user's right
//! ```

use glam::{Quat, Vec3};
use limbfuse::{Joint, JointId, SensorEvent, Side, SkeletonFrame, TrackingState};

/// A standing user's posture, in the user's own terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandingPose {
    /// Right arm's angle from hanging down, in the frontal plane, degrees (90: T-pose, 180:
    /// overhead).
    pub right_abduction_deg: f32,
    /// Left arm's angle, likewise.
    pub left_abduction_deg: f32,
    /// Trunk lean toward the user's left, degrees.
    pub lean_deg: f32,
    /// The whole body turned about the vertical through the hips, degrees; positive turns the
    /// user to their left (the right shoulder comes toward the camera). The paper's facing
    /// angle α.
    pub turn_deg: f32,
    /// Distance from the camera, metres.
    pub distance_m: f32,
}

impl Default for StandingPose {
    /// Arms hanging 5° from the sides, upright, 2 m from the camera.
    fn default() -> Self {
        StandingPose {
            right_abduction_deg: 5.0,
            left_abduction_deg: 5.0,
            lean_deg: 0.0,
            turn_deg: 0.0,
            distance_m: 2.0,
        }
    }
}

impl StandingPose {
    /// Arms straight out to the sides (the calibration pose).
    pub fn t_pose() -> StandingPose {
        StandingPose {
            right_abduction_deg: 90.0,
            left_abduction_deg: 90.0,
            ..StandingPose::default()
        }
    }

    /// The frame the camera would see at `timestamp`, every joint tracked (camera space: +x is
    /// the camera's left, the user's right).
    pub fn frame(&self, timestamp: f64, body_id: u32) -> SkeletonFrame {
        let mut f = SkeletonFrame::empty(timestamp, body_id);
        let hip = Vec3::new(0.0, 0.0, self.distance_m);
        let lean = self.lean_deg.to_radians();
        let up = Vec3::new(-lean.sin(), lean.cos(), 0.0);
        // Toward the user's right shoulder (+x when upright).
        let lateral = Vec3::new(up.y, -up.x, 0.0);
        let neck = hip + up * 0.5;
        let mut set = |id: JointId, position: Vec3| {
            *f.joint_mut(id) = Joint {
                position,
                state: TrackingState::Tracked,
            }
        };
        set(JointId::HipCenter, hip);
        set(JointId::Spine, hip + up * 0.25);
        set(JointId::ShoulderCenter, neck);
        set(JointId::Head, neck + up * 0.2);
        for (side, outward, abduction) in [
            (Side::Left, -lateral, self.left_abduction_deg),
            (Side::Right, lateral, self.right_abduction_deg),
        ] {
            let a = abduction.to_radians();
            let arm = outward * a.sin() - up * a.cos();
            let shoulder = neck + outward * 0.18;
            set(JointId::shoulder(side), shoulder);
            set(JointId::elbow(side), shoulder + arm * 0.3);
            set(JointId::wrist(side), shoulder + arm * 0.55);
            set(JointId::hand(side), shoulder + arm * 0.63);
            let [h, k, ankle, foot] = JointId::leg(side);
            // Legs stay vertical under the hips whatever the lean.
            let hip_joint = hip + outward * 0.1;
            set(h, hip_joint);
            set(k, hip_joint - Vec3::Y * 0.45);
            set(ankle, hip_joint - Vec3::Y * 0.85);
            set(foot, hip_joint - Vec3::Y * 0.9 - Vec3::Z * 0.1);
        }
        if self.turn_deg != 0.0 {
            let turn = Quat::from_rotation_y(self.turn_deg.to_radians());
            for joint in f.joints.iter_mut() {
                joint.position = hip + turn * (joint.position - hip);
            }
        }
        f
    }
}

/// Frames at `rate_hz` from 0 to `duration_s`, the pose at each instant given by `pose_at`.
///
/// ```
/// use limbfuse_sim::posed::{StandingPose, script};
///
/// // Arms down, then the right arm up after 2 s.
/// let events = script(4.0, 30.0, |t| StandingPose {
///     right_abduction_deg: if t < 2.0 { 5.0 } else { 150.0 },
///     ..StandingPose::default()
/// });
/// assert_eq!(events.len(), 121);
/// ```
pub fn script(
    duration_s: f64,
    rate_hz: f64,
    pose_at: impl Fn(f64) -> StandingPose,
) -> Vec<SensorEvent> {
    let frames = (duration_s * rate_hz).round() as u64;
    (0..=frames)
        .map(|i| {
            let t = i as f64 / rate_hz;
            SensorEvent::Skeleton(Box::new(pose_at(t).frame(t, 1)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::facing::facing_angle_deg;

    #[test]
    fn the_turn_is_the_facing_angle_and_keeps_the_bones() {
        let upright = StandingPose::t_pose().frame(0.0, 1);
        let turned = StandingPose {
            turn_deg: 60.0,
            ..StandingPose::t_pose()
        }
        .frame(0.0, 1);
        let xz = |f: &SkeletonFrame, side| {
            let p = f.joint(JointId::shoulder(side)).position;
            (p.x, p.z)
        };
        let alpha = |f: &SkeletonFrame| facing_angle_deg(xz(f, Side::Left), xz(f, Side::Right));
        assert!(alpha(&upright).abs() < 1e-3);
        assert!(
            (alpha(&turned).abs() - 60.0).abs() < 0.01,
            "{}",
            alpha(&turned)
        );
        // The right shoulder comes toward the camera (smaller z).
        assert!(xz(&turned, Side::Right).1 < xz(&upright, Side::Right).1);
        for side in [Side::Left, Side::Right] {
            let bone = |f: &SkeletonFrame| {
                f.joint(JointId::shoulder(side))
                    .position
                    .distance(f.joint(JointId::wrist(side)).position)
            };
            assert!((bone(&turned) - bone(&upright)).abs() < 1e-5);
        }
    }

    #[test]
    fn abduction_and_lean_are_what_they_say() {
        let frame = StandingPose {
            right_abduction_deg: 90.0,
            lean_deg: 10.0,
            ..StandingPose::default()
        }
        .frame(0.0, 1);
        let shoulder = frame.joint(JointId::shoulder(Side::Right)).position;
        let elbow = frame.joint(JointId::elbow(Side::Right)).position;
        let spine = frame.joint(JointId::ShoulderCenter).position
            - frame.joint(JointId::HipCenter).position;
        // 90° from the trunk's down direction, whatever the lean.
        assert!(((elbow - shoulder).angle_between(-spine).to_degrees() - 90.0).abs() < 0.01);
        assert!((spine.angle_between(Vec3::Y).to_degrees() - 10.0).abs() < 0.01);
        // Leaning to the user's left is toward camera −x.
        assert!(spine.x < 0.0);
    }
}
