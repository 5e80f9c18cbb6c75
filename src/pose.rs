//! What game code reads: [`FusedLimbPoses`], this frame's pose of every tracked body.

use bevy::math::{Quat, Vec3};
use bevy::prelude::{Component, ReflectComponent, ReflectDefault, ReflectResource, Resource};
use bevy::reflect::Reflect;
use limbfuse::{FloorPlane, Side};

use limbfuse::fusion::ArmPose;
pub use limbfuse::fusion::Provenance;
use limbfuse::whole_body::WholeBody;

/// One joint in the world.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct JointPose {
    /// Position in the Bevy world, metres.
    pub position: Vec3,
    /// How much to trust it, 0 to 1.
    pub confidence: f32,
    /// Which sensors it rests on.
    pub provenance: Provenance,
}

/// One arm of one body, in the Bevy world.
///
/// Segment rotations take the segment frame to the world: their x axis runs along the bone toward
/// the distal joint, their y axis is the segment's "up" in T-pose, and the roll about the bone is
/// the IMU's where an IMU contributes (Kinect alone cannot see it).
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct LimbPose {
    /// Shoulder joint.
    pub shoulder: JointPose,
    /// Elbow joint.
    pub elbow: JointPose,
    /// Wrist joint.
    pub wrist: JointPose,
    /// Hand joint.
    pub hand: JointPose,
    /// Upper-arm rotation.
    pub upper_arm: Quat,
    /// Forearm rotation.
    pub forearm: Quat,
    /// Hand rotation (the forearm's: no sensor sits on the hand).
    pub hand_rotation: Quat,
    /// Time of the newest sample the pose rests on, session seconds.
    pub sample_time: f64,
    /// Whether a sample for this arm arrived this frame.
    pub fresh: bool,
    /// The same arm as the method gave it: camera space, the user's side, never mirrored (for
    /// recorders and exporters that keep the camera's frame).
    pub camera: ArmPose,
}

/// One leg of one body, from the camera alone (no IMU sits on the legs).
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct LegPose {
    /// Hip joint.
    pub hip: JointPose,
    /// Knee joint.
    pub knee: JointPose,
    /// Ankle joint.
    pub ankle: JointPose,
    /// Foot joint.
    pub foot: JointPose,
    /// Thigh rotation (x along the bone; no roll: the camera cannot see it).
    pub thigh: Quat,
    /// Shin rotation.
    pub shin: Quat,
}

/// One tracked body.
#[derive(Reflect, Component, Debug, Clone, PartialEq)]
#[reflect(Component, Debug, PartialEq)]
pub struct BodyPose {
    /// The camera's identifier for the body.
    pub body_id: u32,
    /// Whether the T-pose calibration is done (before it, arms follow Kinect alone).
    pub calibrated: bool,
    /// The facing angle α of the latest frame, degrees, where both shoulders were seen.
    pub facing_deg: Option<f32>,
    /// Whether the camera's data is reliable (the paper's gate: shoulders tracked, α < 50°, α
    /// steady).
    pub kinect_reliable: bool,
    arms: [Option<LimbPose>; 2],
    legs: [Option<LegPose>; 2],
    camera_body: Option<WholeBody>,
}

impl BodyPose {
    /// A body with no arm seen yet.
    pub fn new(body_id: u32) -> BodyPose {
        BodyPose {
            body_id,
            calibrated: false,
            facing_deg: None,
            kinect_reliable: false,
            arms: [None, None],
            legs: [None, None],
            camera_body: None,
        }
    }

    /// The pose's arm `side` (with the sensor's mirror on, the user's other arm).
    pub fn arm(&self, side: Side) -> Option<&LimbPose> {
        self.arms[side as usize].as_ref()
    }

    /// Sets the pose's arm `side`.
    pub fn set_arm(&mut self, side: Side, pose: Option<LimbPose>) {
        self.arms[side as usize] = pose;
    }

    /// The pose's leg `side`, where the camera sees it.
    pub fn leg(&self, side: Side) -> Option<&LegPose> {
        self.legs[side as usize].as_ref()
    }

    /// Sets the pose's leg `side`.
    pub fn set_leg(&mut self, side: Side, pose: Option<LegPose>) {
        self.legs[side as usize] = pose;
    }

    /// Every humanoid bone (torso, neck, head, legs from the camera; arms fused), in the camera's
    /// frame, the user's sides, never mirrored: for characters and exporters that want the whole
    /// body. `None` while the camera does not see the torso.
    pub fn camera_body(&self) -> Option<&WholeBody> {
        self.camera_body.as_ref()
    }

    /// Sets the whole body in the camera's frame.
    pub fn set_camera_body(&mut self, body: Option<WholeBody>) {
        self.camera_body = body;
    }
}

/// This frame's fused pose of every body in view, in one resource, written in
/// `LimbFuseSystems::Publish`: the same poses as the bodies' [`BodyPose`] components (see
/// [`crate::bodies`]), for code that wants them all at once (a recorder, a network sender).
///
/// ```
/// use bevy::prelude::*;
/// use bevy_limbfuse::prelude::*;
///
/// fn follow_the_right_hand(poses: Res<FusedLimbPoses>) {
///     if let Some(hand) = poses.player().and_then(|b| b.arm(LimbSide::Right)).map(|a| a.hand) {
///         if hand.confidence > 0.5 {
///             println!("right hand at {}", hand.position);
///         }
///     }
/// }
/// # App::new().add_systems(Update, follow_the_right_hand);
/// ```
#[derive(Reflect, Resource, Debug, Clone, Default, PartialEq)]
#[reflect(Resource, Debug, Default, PartialEq)]
pub struct FusedLimbPoses {
    /// Every body in view, by ascending body id.
    pub bodies: Vec<BodyPose>,
    /// The player's body id: the wearer of the first IMU set, else the body nearest the camera.
    pub player: Option<u32>,
    /// The session time this frame processed samples up to, seconds.
    pub session_time: f64,
    /// The floor as the camera last reported it, camera space, where it reports one (a Kinect
    /// bridge over UDP, a recorded session): the ground the avatar and the VMC output stand on.
    /// `None` for a camera that reports none; they take the ground from the feet then.
    pub floor: Option<FloorPlane>,
}

impl FusedLimbPoses {
    /// The body with this id.
    pub fn body(&self, body_id: u32) -> Option<&BodyPose> {
        self.bodies.iter().find(|b| b.body_id == body_id)
    }

    /// The player's body (see [`FusedLimbPoses::player`]), for single-player games.
    pub fn player(&self) -> Option<&BodyPose> {
        self.player.and_then(|id| self.body(id))
    }
}
