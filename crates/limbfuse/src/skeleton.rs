//! The skeleton a Kinect v1 reports: 20 joints in SDK order, each with a tracking state [§2].

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The 20 Kinect v1 skeleton joints, in the SDK's `NUI_SKELETON_POSITION_INDEX` order.
///
/// `JointId::HandRight as usize` is the index of the joint in [`SkeletonFrame::joints`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[allow(missing_docs)] // the names are the SDK's
pub enum JointId {
    HipCenter = 0,
    Spine,
    ShoulderCenter,
    Head,
    ShoulderLeft,
    ElbowLeft,
    WristLeft,
    HandLeft,
    ShoulderRight,
    ElbowRight,
    WristRight,
    HandRight,
    HipLeft,
    KneeLeft,
    AnkleLeft,
    FootLeft,
    HipRight,
    KneeRight,
    AnkleRight,
    FootRight,
}

impl JointId {
    /// Number of joints in a Kinect v1 skeleton.
    pub const COUNT: usize = 20;

    /// Every joint, in SDK order.
    pub const ALL: [JointId; Self::COUNT] = [
        JointId::HipCenter,
        JointId::Spine,
        JointId::ShoulderCenter,
        JointId::Head,
        JointId::ShoulderLeft,
        JointId::ElbowLeft,
        JointId::WristLeft,
        JointId::HandLeft,
        JointId::ShoulderRight,
        JointId::ElbowRight,
        JointId::WristRight,
        JointId::HandRight,
        JointId::HipLeft,
        JointId::KneeLeft,
        JointId::AnkleLeft,
        JointId::FootLeft,
        JointId::HipRight,
        JointId::KneeRight,
        JointId::AnkleRight,
        JointId::FootRight,
    ];

    /// The joint at `index` in SDK order, or `None` past the last joint.
    pub fn from_index(index: usize) -> Option<JointId> {
        Self::ALL.get(index).copied()
    }

    /// The SDK's name for the joint in snake case, e.g. `"shoulder_left"`.
    pub fn name(self) -> &'static str {
        match self {
            JointId::HipCenter => "hip_center",
            JointId::Spine => "spine",
            JointId::ShoulderCenter => "shoulder_center",
            JointId::Head => "head",
            JointId::ShoulderLeft => "shoulder_left",
            JointId::ElbowLeft => "elbow_left",
            JointId::WristLeft => "wrist_left",
            JointId::HandLeft => "hand_left",
            JointId::ShoulderRight => "shoulder_right",
            JointId::ElbowRight => "elbow_right",
            JointId::WristRight => "wrist_right",
            JointId::HandRight => "hand_right",
            JointId::HipLeft => "hip_left",
            JointId::KneeLeft => "knee_left",
            JointId::AnkleLeft => "ankle_left",
            JointId::FootLeft => "foot_left",
            JointId::HipRight => "hip_right",
            JointId::KneeRight => "knee_right",
            JointId::AnkleRight => "ankle_right",
            JointId::FootRight => "foot_right",
        }
    }

    /// The shoulder of one side.
    pub fn shoulder(side: Side) -> JointId {
        match side {
            Side::Left => JointId::ShoulderLeft,
            Side::Right => JointId::ShoulderRight,
        }
    }

    /// The elbow of one side.
    pub fn elbow(side: Side) -> JointId {
        match side {
            Side::Left => JointId::ElbowLeft,
            Side::Right => JointId::ElbowRight,
        }
    }

    /// The wrist of one side.
    pub fn wrist(side: Side) -> JointId {
        match side {
            Side::Left => JointId::WristLeft,
            Side::Right => JointId::WristRight,
        }
    }

    /// The hand of one side.
    pub fn hand(side: Side) -> JointId {
        match side {
            Side::Left => JointId::HandLeft,
            Side::Right => JointId::HandRight,
        }
    }

    /// The leg of one side, hip to foot: hip, knee, ankle, foot.
    ///
    /// ```
    /// use limbfuse::{JointId, Side};
    ///
    /// assert_eq!(JointId::leg(Side::Left)[1], JointId::KneeLeft);
    /// ```
    pub fn leg(side: Side) -> [JointId; 4] {
        match side {
            Side::Left => [
                JointId::HipLeft,
                JointId::KneeLeft,
                JointId::AnkleLeft,
                JointId::FootLeft,
            ],
            Side::Right => [
                JointId::HipRight,
                JointId::KneeRight,
                JointId::AnkleRight,
                JointId::FootRight,
            ],
        }
    }
}

/// The user's left or right side (not the camera's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Side {
    /// The user's left.
    Left,
    /// The user's right.
    Right,
}

impl Side {
    /// The other arm's side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// How the camera obtained a joint's position [§2].
///
/// The paper names the middle state *Interfered*; the SDK calls it `Inferred`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
pub enum TrackingState {
    /// The position can be neither measured nor estimated; ignore it.
    #[default]
    NotTracked,
    /// The position is estimated, not measured (the joint is occluded).
    Inferred,
    /// The joint is fully visible and its position measured directly.
    Tracked,
}

/// One joint of a skeleton frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Joint {
    /// Position in camera space, metres (see the crate docs for the axes).
    pub position: Vec3,
    /// How the position was obtained.
    pub state: TrackingState,
}

impl Joint {
    /// A tracked joint at `position`.
    pub fn tracked(position: Vec3) -> Joint {
        Joint {
            position,
            state: TrackingState::Tracked,
        }
    }

    /// Whether the position carries information (`Tracked` or `Inferred`).
    pub fn has_position(&self) -> bool {
        self.state != TrackingState::NotTracked
    }
}

/// The floor as the camera sees it at one instant: the plane `a x + b y + c z + d = 0` in camera
/// space (Kinect's `vFloorClipPlane`: `(a, b, c)` the floor's up, `d` the camera's height above
/// it, m, for a unit normal).
///
/// A camera tilted toward the floor sees the floor's up lean toward it; the character outputs
/// (BVH, VMC, the avatar) take their ground from it where there is one, and from the feet
/// otherwise. A camera that has not found the floor reports all zeros.
///
/// ```
/// use limbfuse::FloorPlane;
///
/// // A camera 1.2 m above a level floor.
/// let floor = FloorPlane { timestamp: 0.5, plane: [0.0, 1.0, 0.0, 1.2] };
/// assert!(floor.is_found());
/// assert!(!FloorPlane { timestamp: 0.5, plane: [0.0; 4] }.is_found());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct FloorPlane {
    /// Seconds from the session epoch.
    pub timestamp: f64,
    /// `[a, b, c, d]`, camera space.
    pub plane: [f32; 4],
}

impl FloorPlane {
    /// The farthest a floor can be from the camera and still be the one the user stands on, m.
    pub const MAX_HEIGHT_M: f32 = 20.0;

    /// The floor's unit up and the camera's height above it, m (`up · p + height = 0` on the
    /// floor), where this is a floor the user can stand on: `None` for the plane a camera reports
    /// before it finds the floor (all zeros), a non-finite one, one whose up is more than 60° from
    /// the camera's (no camera stands that tilted; a Kinect tilts at most 27°), or one more than
    /// [`FloorPlane::MAX_HEIGHT_M`] away.
    ///
    /// ```
    /// use limbfuse::FloorPlane;
    ///
    /// let floor = FloorPlane { timestamp: 0.0, plane: [0.0, 2.0, 0.0, 2.4] };
    /// let (up, height) = floor.up_and_height().expect("a floor");
    /// assert_eq!((up.y, height), (1.0, 1.2));
    /// ```
    pub fn up_and_height(&self) -> Option<(Vec3, f32)> {
        let [a, b, c, d] = self.plane;
        let normal = Vec3::new(a, b, c);
        let length = normal.length();
        if !(length.is_finite() && length > 1e-6 && d.is_finite()) {
            return None;
        }
        let (up, height) = (normal / length, d / length);
        (up.y > 0.5 && height.abs() <= Self::MAX_HEIGHT_M).then_some((up, height))
    }

    /// Whether this is a floor the user can stand on ([`FloorPlane::up_and_height`]).
    pub fn is_found(&self) -> bool {
        self.up_and_height().is_some()
    }
}

/// One skeleton of one body, as the camera reports it at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkeletonFrame {
    /// Seconds from the session epoch.
    pub timestamp: f64,
    /// The camera's identifier for the body; stable while the body stays in view.
    pub body_id: u32,
    /// The joints, indexed by [`JointId`] in SDK order.
    pub joints: [Joint; JointId::COUNT],
}

impl SkeletonFrame {
    /// A frame in which no joint is tracked.
    pub fn empty(timestamp: f64, body_id: u32) -> SkeletonFrame {
        SkeletonFrame {
            timestamp,
            body_id,
            joints: [Joint::default(); JointId::COUNT],
        }
    }

    /// The joint `id`.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id as usize]
    }

    /// The joint `id`, mutably.
    pub fn joint_mut(&mut self, id: JointId) -> &mut Joint {
        &mut self.joints[id as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_order_is_the_sdk_order() {
        assert_eq!(JointId::HipCenter as usize, 0);
        assert_eq!(JointId::ShoulderLeft as usize, 4);
        assert_eq!(JointId::HandRight as usize, 11);
        assert_eq!(JointId::FootRight as usize, 19);
        for (index, id) in JointId::ALL.iter().enumerate() {
            assert_eq!(*id as usize, index);
            assert_eq!(JointId::from_index(index), Some(*id));
        }
        assert_eq!(JointId::from_index(20), None);
    }

    #[test]
    fn side_helpers_pick_the_users_side() {
        assert_eq!(JointId::shoulder(Side::Left), JointId::ShoulderLeft);
        assert_eq!(JointId::elbow(Side::Right), JointId::ElbowRight);
        assert_eq!(JointId::wrist(Side::Left), JointId::WristLeft);
        assert_eq!(JointId::hand(Side::Right), JointId::HandRight);
    }

    #[test]
    fn frame_indexes_joints_by_id() {
        let mut frame = SkeletonFrame::empty(1.0, 7);
        frame.joint_mut(JointId::ElbowLeft).position = Vec3::new(0.1, 0.2, 2.0);
        frame.joint_mut(JointId::ElbowLeft).state = TrackingState::Tracked;
        assert_eq!(frame.joints[5].position, Vec3::new(0.1, 0.2, 2.0));
        assert!(frame.joint(JointId::ElbowLeft).has_position());
        assert!(!frame.joint(JointId::ElbowRight).has_position());
    }
}
