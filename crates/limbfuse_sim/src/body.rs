//! The simulated subject: body dimensions, where it stands, and its joint positions and segment
//! orientations at any instant (the ground truth).
//!
//! The body frame has x toward the user's left, y up and z toward the user's forward. Facing the
//! camera (facing angle 0), body x is camera −x, body z is camera −z. A positive facing angle turns
//! the user about the vertical so that the left shoulder moves away from the camera: the left arm
//! is then the far arm, the one the torso hides.
//!
//! Segment frames: x along the bone toward the distal joint, y up in T-pose, z = x × y.

use glam::{DQuat, DVec3};
use limbfuse::{JointId, Side};

use crate::protocol::Protocol;

/// Body dimensions and placement, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subject {
    /// Distance between the shoulder joints (adult mean about 0.38 m).
    pub shoulder_width_m: f64,
    /// Shoulder to elbow (adult mean about 0.30 m).
    pub upper_arm_m: f64,
    /// Elbow to wrist (adult mean about 0.25 m).
    pub forearm_m: f64,
    /// Wrist to the Kinect "hand" joint (about 0.08 m).
    pub hand_m: f64,
    /// Height of the shoulder centre above the camera (camera at about 1 m, shoulders at 1.45 m).
    pub shoulder_height_m: f64,
    /// Distance from the camera to the shoulder centre, along the camera's axis (default 2.0 m).
    pub distance_m: f64,
    /// Amplitude of the body's slow sway, metres (nobody stands perfectly still).
    pub sway_m: f64,
}

impl Default for Subject {
    fn default() -> Self {
        Subject {
            shoulder_width_m: 0.38,
            upper_arm_m: 0.30,
            forearm_m: 0.25,
            hand_m: 0.08,
            shoulder_height_m: 0.45,
            distance_m: 2.0,
            sway_m: 0.01,
        }
    }
}

/// The user's rotation to the camera over the session.
#[derive(Debug, Clone, PartialEq)]
pub enum Facing {
    /// The same angle throughout, degrees.
    Constant(f64),
    /// `(time s, angle degrees)` keyframes, interpolated linearly, held before the first and after
    /// the last.
    Keyframes(Vec<(f64, f64)>),
}

impl Default for Facing {
    fn default() -> Self {
        Facing::Constant(0.0)
    }
}

impl Facing {
    /// The facing angle at `t`, degrees.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Facing::Constant(deg) => *deg,
            Facing::Keyframes(keys) => {
                let Some(first) = keys.first() else {
                    return 0.0;
                };
                if t <= first.0 {
                    return first.1;
                }
                for pair in keys.windows(2) {
                    let ((t0, a0), (t1, a1)) = (pair[0], pair[1]);
                    if t < t1 {
                        let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                        return a0 + (a1 - a0) * f;
                    }
                }
                keys.last().map_or(0.0, |k| k.1)
            }
        }
    }
}

/// The truth of one arm at one instant, camera space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTruth {
    /// Shoulder joint position.
    pub shoulder: DVec3,
    /// Elbow joint position.
    pub elbow: DVec3,
    /// Wrist joint position.
    pub wrist: DVec3,
    /// Kinect's hand joint position.
    pub hand: DVec3,
    /// Upper-arm segment frame to camera space.
    pub upper_arm: DQuat,
    /// Forearm segment frame to camera space.
    pub forearm: DQuat,
}

/// The whole body's truth at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyState {
    /// Time, s.
    pub t: f64,
    /// The facing angle, degrees.
    pub facing_deg: f64,
    /// Body frame to camera space.
    pub body: DQuat,
    /// All 20 Kinect joints, camera space, SDK order.
    pub joints: [DVec3; JointId::COUNT],
    /// Left and right arm, in that order.
    pub arms: [ArmTruth; 2],
}

impl BodyState {
    /// The arm of one side.
    pub fn arm(&self, side: Side) -> &ArmTruth {
        &self.arms[side_index(side)]
    }
}

/// 0 for the left arm, 1 for the right.
pub fn side_index(side: Side) -> usize {
    match side {
        Side::Left => 0,
        Side::Right => 1,
    }
}

/// +1 for the left arm (its T-pose bone axis is body +x), −1 for the right.
pub fn lateral(side: Side) -> f64 {
    match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    }
}

/// The body at time `t`.
pub fn body_state(subject: &Subject, protocol: &Protocol, facing: &Facing, t: f64) -> BodyState {
    let facing_deg = facing.at(t);
    // Body frame to camera: a half turn about y (facing the camera), then the facing angle.
    let body = DQuat::from_rotation_y(facing_deg.to_radians())
        * DQuat::from_rotation_y(std::f64::consts::PI);
    let sway = DVec3::new(
        (2.0 * std::f64::consts::PI * 0.23 * t).sin(),
        0.3 * (2.0 * std::f64::consts::PI * 0.17 * t).sin(),
        0.6 * (2.0 * std::f64::consts::PI * 0.31 * t + 1.0).sin(),
    ) * subject.sway_m;
    let centre = DVec3::new(0.0, subject.shoulder_height_m, subject.distance_m) + body * sway;
    let to_camera = |local: DVec3| centre + body * local;

    let mut joints = [DVec3::ZERO; JointId::COUNT];
    let half = subject.shoulder_width_m / 2.0;
    let torso: [(JointId, DVec3); 14] = [
        (JointId::ShoulderCenter, DVec3::ZERO),
        (JointId::Head, DVec3::new(0.0, 0.25, 0.0)),
        (JointId::Spine, DVec3::new(0.0, -0.25, 0.0)),
        (JointId::HipCenter, DVec3::new(0.0, -0.5, 0.0)),
        (JointId::HipLeft, DVec3::new(0.1, -0.52, 0.0)),
        (JointId::HipRight, DVec3::new(-0.1, -0.52, 0.0)),
        (JointId::KneeLeft, DVec3::new(0.1, -0.95, 0.02)),
        (JointId::KneeRight, DVec3::new(-0.1, -0.95, 0.02)),
        (JointId::AnkleLeft, DVec3::new(0.1, -1.38, 0.0)),
        (JointId::AnkleRight, DVec3::new(-0.1, -1.38, 0.0)),
        (JointId::FootLeft, DVec3::new(0.1, -1.43, 0.08)),
        (JointId::FootRight, DVec3::new(-0.1, -1.43, 0.08)),
        (JointId::ShoulderLeft, DVec3::new(half, 0.0, 0.0)),
        (JointId::ShoulderRight, DVec3::new(-half, 0.0, 0.0)),
    ];
    for (id, local) in torso {
        joints[id as usize] = to_camera(local);
    }

    let arms = [Side::Left, Side::Right].map(|side| {
        let s = lateral(side);
        let (upper_rel, fore_rel) = protocol.arm_rotations(t, s);
        // T-pose segment frame in the body frame: x along the bone, y up.
        let tpose = if s > 0.0 {
            DQuat::IDENTITY
        } else {
            DQuat::from_rotation_y(std::f64::consts::PI)
        };
        let upper_arm = body * upper_rel * tpose;
        let forearm = body * fore_rel * tpose;
        let shoulder = joints[JointId::shoulder(side) as usize];
        let elbow = shoulder + upper_arm * DVec3::X * subject.upper_arm_m;
        let wrist = elbow + forearm * DVec3::X * subject.forearm_m;
        let hand = wrist + forearm * DVec3::X * subject.hand_m;
        ArmTruth {
            shoulder,
            elbow,
            wrist,
            hand,
            upper_arm,
            forearm,
        }
    });
    for (side, arm) in [Side::Left, Side::Right].into_iter().zip(&arms) {
        joints[JointId::elbow(side) as usize] = arm.elbow;
        joints[JointId::wrist(side) as usize] = arm.wrist;
        joints[JointId::hand(side) as usize] = arm.hand;
    }

    BodyState {
        t,
        facing_deg,
        body,
        joints,
        arms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::ProtocolTiming;

    fn still() -> Subject {
        Subject {
            sway_m: 0.0,
            ..Subject::default()
        }
    }

    #[test]
    fn t_pose_facing_the_camera_is_laid_out_in_camera_space() {
        let p = Protocol::paper(ProtocolTiming::default());
        let b = body_state(&still(), &p, &Facing::default(), 0.0);
        let left = b.arm(Side::Left);
        // The user's left is the camera's −x.
        assert!((left.shoulder - DVec3::new(-0.19, 0.45, 2.0)).length() < 1e-12);
        assert!((left.elbow - DVec3::new(-0.49, 0.45, 2.0)).length() < 1e-12);
        assert!((left.wrist - DVec3::new(-0.74, 0.45, 2.0)).length() < 1e-12);
        let right = b.arm(Side::Right);
        assert!((right.wrist - DVec3::new(0.74, 0.45, 2.0)).length() < 1e-12);
        // Segment y is up in T-pose for both arms.
        assert!((right.upper_arm * DVec3::Y - DVec3::Y).length() < 1e-12);
        assert!((left.forearm * DVec3::Y - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn arms_forward_point_at_the_camera() {
        let p = Protocol::paper(ProtocolTiming::default());
        let b = body_state(
            &still(),
            &p,
            &Facing::default(),
            p.sequences[0].start_s + 3.2,
        );
        for arm in &b.arms {
            assert!((arm.wrist.z - (2.0 - 0.55)).abs() < 1e-9, "{}", arm.wrist);
        }
    }

    #[test]
    fn turning_moves_the_left_shoulder_away() {
        let p = Protocol::paper(ProtocolTiming::default());
        let b = body_state(&still(), &p, &Facing::Constant(60.0), 0.0);
        let (l, r) = (b.arm(Side::Left).shoulder, b.arm(Side::Right).shoulder);
        assert!(l.z > r.z);
        let alpha =
            limbfuse::facing::facing_angle_deg((l.x as f32, l.z as f32), (r.x as f32, r.z as f32));
        assert!((alpha - 60.0).abs() < 1e-3);
    }

    #[test]
    fn facing_keyframes_interpolate() {
        let f = Facing::Keyframes(vec![(10.0, 0.0), (20.0, 70.0)]);
        assert_eq!(f.at(0.0), 0.0);
        assert!((f.at(15.0) - 35.0).abs() < 1e-12);
        assert_eq!(f.at(30.0), 70.0);
    }
}
