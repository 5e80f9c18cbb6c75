//! The whole body as bones: the fused arms hung on the camera's torso and legs.
//!
//! The method tracks arms; characters, BVH files and VMC receivers want every humanoid bone. A
//! [`WholeBody`] is built from the camera's corrected skeleton frame and the fused
//! [`ArmPose`]s: the arms' joints and segment rotations are the method's (with the roll only the
//! IMU sees), the torso, neck, head and legs are the camera's (no roll about a leg's bone: the
//! camera cannot see it).
//!
//! Bones follow the VRM / Unity humanoid naming ([`Bone`]). Each bone has a *segment frame* in
//! camera space, as [`ArmPose`]'s segments do: its x axis runs along the bone from its head to its
//! tail, and its y axis is a fixed reference axis, the one it has in a T-pose:
//!
//! | bones | x in a T-pose | y in a T-pose |
//! | --- | --- | --- |
//! | hips, spine, chest, neck, head | up | forward |
//! | left shoulder, arm and hand | the user's left | up |
//! | right shoulder, arm and hand | the user's right | up |
//! | upper and lower legs | down | forward |
//! | feet | forward | up |
//!
//! [`WholeBody::from_t_pose`] turns a segment frame into the bone's rotation away from the T-pose,
//! which is what BVH channels and VMC's normalised bones carry. A foot's rest is the exception to
//! the table: it slopes toward the floor as the user stood ([`WholeBody::with_standing_feet`],
//! [`WholeBody::rest_direction`]), since a camera's foot joint is not at the toes.
//!
//! ```
//! use limbfuse::whole_body::{Bone, WholeBody};
//! use limbfuse::glam::{Quat, Vec3};
//!
//! let body = WholeBody::t_pose(Vec3::new(0.0, 0.0, 2.5));
//! // Standing in a T-pose, facing the camera: every bone is at rest.
//! for bone in Bone::ALL {
//!     assert!(body.from_t_pose(bone).angle_between(Quat::from_rotation_y(std::f32::consts::PI)) < 1e-5);
//! }
//! ```
//!
//! (Facing the camera is half a turn about y from camera space's own axes, which face away from
//! the sensor; see [`WholeBody::from_t_pose`].)

use glam::{Mat3, Quat, Vec3};

pub use crate::feet::StandingFeet;
use crate::feet::{rest_foot_direction, slope_turn};
use crate::fusion::{ArmPose, LimbTracker};
use crate::skeleton::{JointId, Side, SkeletonFrame};

/// A humanoid bone, named as VRM and Unity's `HumanBodyBones` name it (and VMC sends it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)] // the names are VRM's
pub enum Bone {
    Hips,
    Spine,
    Chest,
    Neck,
    Head,
    LeftShoulder,
    LeftUpperArm,
    LeftLowerArm,
    LeftHand,
    RightShoulder,
    RightUpperArm,
    RightLowerArm,
    RightHand,
    LeftUpperLeg,
    LeftLowerLeg,
    LeftFoot,
    RightUpperLeg,
    RightLowerLeg,
    RightFoot,
}

/// The T-pose axes a bone's segment frame starts from, in the body's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Torso,
    Arm(Side),
    Leg,
    Foot,
}

impl Bone {
    /// Number of bones.
    pub const COUNT: usize = 19;

    /// Every bone, parents before children.
    pub const ALL: [Bone; Bone::COUNT] = [
        Bone::Hips,
        Bone::Spine,
        Bone::Chest,
        Bone::Neck,
        Bone::Head,
        Bone::LeftShoulder,
        Bone::LeftUpperArm,
        Bone::LeftLowerArm,
        Bone::LeftHand,
        Bone::RightShoulder,
        Bone::RightUpperArm,
        Bone::RightLowerArm,
        Bone::RightHand,
        Bone::LeftUpperLeg,
        Bone::LeftLowerLeg,
        Bone::LeftFoot,
        Bone::RightUpperLeg,
        Bone::RightLowerLeg,
        Bone::RightFoot,
    ];

    /// The bone's VRM / Unity humanoid name, e.g. `"LeftUpperArm"` (what VMC's
    /// `/VMC/Ext/Bone/Pos` carries).
    pub fn name(self) -> &'static str {
        match self {
            Bone::Hips => "Hips",
            Bone::Spine => "Spine",
            Bone::Chest => "Chest",
            Bone::Neck => "Neck",
            Bone::Head => "Head",
            Bone::LeftShoulder => "LeftShoulder",
            Bone::LeftUpperArm => "LeftUpperArm",
            Bone::LeftLowerArm => "LeftLowerArm",
            Bone::LeftHand => "LeftHand",
            Bone::RightShoulder => "RightShoulder",
            Bone::RightUpperArm => "RightUpperArm",
            Bone::RightLowerArm => "RightLowerArm",
            Bone::RightHand => "RightHand",
            Bone::LeftUpperLeg => "LeftUpperLeg",
            Bone::LeftLowerLeg => "LeftLowerLeg",
            Bone::LeftFoot => "LeftFoot",
            Bone::RightUpperLeg => "RightUpperLeg",
            Bone::RightLowerLeg => "RightLowerLeg",
            Bone::RightFoot => "RightFoot",
        }
    }

    /// The bone this one hangs from (`None` for the hips, the root).
    pub fn parent(self) -> Option<Bone> {
        Some(match self {
            Bone::Hips => return None,
            Bone::Spine | Bone::LeftUpperLeg | Bone::RightUpperLeg => Bone::Hips,
            Bone::Chest => Bone::Spine,
            Bone::Neck | Bone::LeftShoulder | Bone::RightShoulder => Bone::Chest,
            Bone::Head => Bone::Neck,
            Bone::LeftUpperArm => Bone::LeftShoulder,
            Bone::LeftLowerArm => Bone::LeftUpperArm,
            Bone::LeftHand => Bone::LeftLowerArm,
            Bone::RightUpperArm => Bone::RightShoulder,
            Bone::RightLowerArm => Bone::RightUpperArm,
            Bone::RightHand => Bone::RightLowerArm,
            Bone::LeftLowerLeg => Bone::LeftUpperLeg,
            Bone::LeftFoot => Bone::LeftLowerLeg,
            Bone::RightLowerLeg => Bone::RightUpperLeg,
            Bone::RightFoot => Bone::RightLowerLeg,
        })
    }

    /// The user's side the bone is on (`None` for the torso, neck and head).
    pub fn side(self) -> Option<Side> {
        match self.kind() {
            Kind::Arm(side) => Some(side),
            _ => match self {
                Bone::LeftUpperLeg | Bone::LeftLowerLeg | Bone::LeftFoot => Some(Side::Left),
                Bone::RightUpperLeg | Bone::RightLowerLeg | Bone::RightFoot => Some(Side::Right),
                _ => None,
            },
        }
    }

    /// The same bone on the other side (itself for the torso, neck and head): what a mirror
    /// swaps.
    pub fn mirrored(self) -> Bone {
        let swap = |bones: [Bone; 2]| {
            if self == bones[0] {
                Some(bones[1])
            } else if self == bones[1] {
                Some(bones[0])
            } else {
                None
            }
        };
        (0..4)
            .find_map(|i| swap([arm_bones(Side::Left)[i], arm_bones(Side::Right)[i]]))
            .or_else(|| {
                (0..3).find_map(|i| swap([leg_bones(Side::Left)[i], leg_bones(Side::Right)[i]]))
            })
            .unwrap_or(self)
    }

    fn kind(self) -> Kind {
        match self {
            Bone::Hips | Bone::Spine | Bone::Chest | Bone::Neck | Bone::Head => Kind::Torso,
            Bone::LeftShoulder | Bone::LeftUpperArm | Bone::LeftLowerArm | Bone::LeftHand => {
                Kind::Arm(Side::Left)
            }
            Bone::RightShoulder | Bone::RightUpperArm | Bone::RightLowerArm | Bone::RightHand => {
                Kind::Arm(Side::Right)
            }
            Bone::LeftFoot | Bone::RightFoot => Kind::Foot,
            _ => Kind::Leg,
        }
    }

    /// The bone's direction, head to tail, in a T-pose, in the body's frame (x the user's left,
    /// y up, z forward).
    pub fn t_pose_direction(self) -> Vec3 {
        self.t_pose_frame() * Vec3::X
    }

    /// The bone's direction at rest, head to tail, in the body's frame: its
    /// [T-pose direction](Bone::t_pose_direction), a foot's sloping `foot_slope_rad` toward the
    /// floor (its rest as the user stood: [`WholeBody::with_standing_feet`]). Other bones ignore
    /// the slope.
    pub fn rest_direction(self, foot_slope_rad: f32) -> Vec3 {
        match self.kind() {
            Kind::Foot => rest_foot_direction(foot_slope_rad),
            _ => self.t_pose_direction(),
        }
    }

    /// The bone's segment frame in a T-pose, in the body's frame (x the user's left, y up, z
    /// forward): see the table in the [module docs](self).
    pub fn t_pose_frame(self) -> Quat {
        let (x, y) = match self.kind() {
            Kind::Torso => (Vec3::Y, Vec3::Z),
            Kind::Arm(Side::Left) => (Vec3::X, Vec3::Y),
            Kind::Arm(Side::Right) => (-Vec3::X, Vec3::Y),
            Kind::Leg => (-Vec3::Y, Vec3::Z),
            Kind::Foot => (Vec3::Z, Vec3::Y),
        };
        Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y)))
    }

    /// The bone whose head is this bone's tail along the body's chains (`None` at a chain's end:
    /// the head, hands and feet).
    pub fn next_in_chain(self) -> Option<Bone> {
        use Bone as B;
        Some(match self {
            B::Hips => B::Spine,
            B::Spine => B::Chest,
            B::Chest => B::Neck,
            B::Neck => B::Head,
            B::LeftShoulder => B::LeftUpperArm,
            B::LeftUpperArm => B::LeftLowerArm,
            B::LeftLowerArm => B::LeftHand,
            B::RightShoulder => B::RightUpperArm,
            B::RightUpperArm => B::RightLowerArm,
            B::RightLowerArm => B::RightHand,
            B::LeftUpperLeg => B::LeftLowerLeg,
            B::LeftLowerLeg => B::LeftFoot,
            B::RightUpperLeg => B::RightLowerLeg,
            B::RightLowerLeg => B::RightFoot,
            B::Head | B::LeftHand | B::RightHand | B::LeftFoot | B::RightFoot => return None,
        })
    }

    /// The arm of one side, shoulder to hand: shoulder, upper arm, lower arm, hand.
    pub fn arm(side: Side) -> [Bone; 4] {
        arm_bones(side)
    }

    /// The leg of one side, hip to foot: upper leg, lower leg, foot.
    pub fn leg(side: Side) -> [Bone; 3] {
        leg_bones(side)
    }

    /// A typical adult's bone length, metres, for a bone the camera did not see.
    pub fn typical_length_m(self) -> f32 {
        match self {
            Bone::Hips => 0.12,
            Bone::Spine => 0.15,
            Bone::Chest => 0.15,
            // The neck's and head's are equal: the camera's head joint is split between them.
            Bone::Neck => 0.11,
            Bone::Head => 0.11,
            Bone::LeftShoulder | Bone::RightShoulder => 0.18,
            Bone::LeftUpperArm | Bone::RightUpperArm => 0.28,
            Bone::LeftLowerArm | Bone::RightLowerArm => 0.25,
            Bone::LeftHand | Bone::RightHand => 0.08,
            Bone::LeftUpperLeg | Bone::RightUpperLeg => 0.42,
            Bone::LeftLowerLeg | Bone::RightLowerLeg => 0.4,
            Bone::LeftFoot | Bone::RightFoot => 0.12,
        }
    }
}

/// Camera space's rotation of the body's frame for a user facing the camera: half a turn about y
/// (the user's left is camera −x, their forward camera −z).
fn facing_the_camera() -> Quat {
    Quat::from_rotation_y(std::f32::consts::PI)
}

/// The whole body at one instant, camera space.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct WholeBody {
    /// Time of the skeleton frame, s.
    pub timestamp: f64,
    heads: [Vec3; Bone::COUNT],
    tails: [Vec3; Bone::COUNT],
    frames: [Quat; Bone::COUNT],
    seen: [bool; Bone::COUNT],
    /// Each foot's rest slope toward the floor, radians, left then right
    /// ([`WholeBody::with_standing_feet`]; 0, a level foot, by default).
    foot_slopes: [f32; 2],
    /// How planted each foot is, 0 to 1 ([`StandingFeet::planted`]; 0 by default).
    foot_planted: [f32; 2],
    /// The floor's up, camera space, that a planted foot is levelled on.
    floor_up: Vec3,
}

impl WholeBody {
    /// The whole body from the camera's (corrected) skeleton frame and the fused arms, each arm
    /// where the method has one (a missing arm is the camera's, with no roll).
    ///
    /// `None` when the torso is not in view: the hip centre, spine, shoulder centre and both
    /// shoulders and hips need positions.
    pub fn from_parts(frame: &SkeletonFrame, arms: [Option<&ArmPose>; 2]) -> Option<WholeBody> {
        use JointId as J;
        let at = |id: J| {
            let joint = frame.joint(id);
            (joint.has_position() && joint.position.is_finite()).then_some(joint.position)
        };
        let hip_center = at(J::HipCenter)?;
        let spine = at(J::Spine)?;
        let shoulder_center = at(J::ShoulderCenter)?;
        let [shoulder_left, shoulder_right] = [Side::Left, Side::Right].map(|side| {
            arms[side as usize]
                .map(|a| a.shoulder)
                .or_else(|| at(J::shoulder(side)))
        });
        let (shoulder_left, shoulder_right) = (shoulder_left?, shoulder_right?);
        let (hip_left, hip_right) = (at(J::HipLeft)?, at(J::HipRight)?);

        let mut body = WholeBody {
            timestamp: frame.timestamp,
            heads: [Vec3::ZERO; Bone::COUNT],
            tails: [Vec3::ZERO; Bone::COUNT],
            frames: [Quat::IDENTITY; Bone::COUNT],
            seen: [false; Bone::COUNT],
            foot_slopes: [0.0; 2],
            foot_planted: [0.0; 2],
            floor_up: Vec3::Y,
        };
        let hips_left = hip_left - hip_right;
        let shoulders_left = shoulder_left - shoulder_right;
        let chest_mid = spine.lerp(shoulder_center, 0.5);
        let head = at(J::Head);
        let neck_top = head.map(|h| shoulder_center.lerp(h, 0.5));

        // The torso: x along the bone, z the user's left.
        body.place(Bone::Hips, hip_center, Some(spine), hips_left);
        body.place(
            Bone::Spine,
            spine,
            Some(chest_mid),
            hips_left.normalize_or_zero() + shoulders_left.normalize_or_zero(),
        );
        body.place(
            Bone::Chest,
            chest_mid,
            Some(shoulder_center),
            shoulders_left,
        );
        body.place(Bone::Neck, shoulder_center, neck_top, shoulders_left);
        body.place(
            Bone::Head,
            neck_top.unwrap_or(shoulder_center),
            head,
            shoulders_left,
        );

        let forward = body.frames[Bone::Chest as usize] * Vec3::Y;
        for side in [Side::Left, Side::Right] {
            let [shoulder_bone, upper, lower, hand] = arm_bones(side);
            // An arm's z is forward on the left and backward on the right (its x points outward).
            let z = match side {
                Side::Left => forward,
                Side::Right => -forward,
            };
            let shoulder = [shoulder_left, shoulder_right][side as usize];
            body.place(shoulder_bone, shoulder_center, Some(shoulder), z);
            match arms[side as usize] {
                Some(arm) => {
                    body.set(upper, arm.shoulder, arm.elbow, arm.upper_arm);
                    body.set(lower, arm.elbow, arm.wrist, arm.forearm);
                    body.set(hand, arm.wrist, arm.hand, arm.forearm);
                }
                None => {
                    let elbow = at(J::elbow(side));
                    let wrist = at(J::wrist(side));
                    body.place(upper, shoulder, elbow, z);
                    let elbow = body.tails[upper as usize];
                    body.place(lower, elbow, wrist, z);
                    let wrist = body.tails[lower as usize];
                    body.place(hand, wrist, at(J::hand(side)), z);
                }
            }
            let [hip, knee, ankle, foot] = JointId::leg(side).map(at);
            let [upper_leg, lower_leg, foot_bone] = leg_bones(side);
            let right = -hips_left;
            body.place(
                upper_leg,
                hip.unwrap_or([hip_left, hip_right][side as usize]),
                knee,
                right,
            );
            let knee = body.tails[upper_leg as usize];
            body.place(lower_leg, knee, ankle, right);
            let ankle = body.tails[lower_leg as usize];
            body.place(foot_bone, ankle, foot, right);
        }
        Some(body)
    }

    /// The tracker's whole body as of its latest frame: [`WholeBody::from_parts`] of its
    /// corrected frame and fused arms, the feet at rest as the user stood at calibration
    /// ([`LimbTracker::standing_feet`]). `None` before a frame shows the torso.
    pub fn of_tracker(tracker: &LimbTracker) -> Option<WholeBody> {
        let arms = [Side::Left, Side::Right].map(|side| tracker.arm(side));
        tracker
            .corrected_frame()
            .and_then(|frame| WholeBody::from_parts(frame, [arms[0].as_ref(), arms[1].as_ref()]))
            .map(|body| body.with_standing_feet(tracker.standing_feet()))
    }

    /// The body with each foot's rest sloping as `feet` measured the user standing: a foot
    /// turns from its rest ([`WholeBody::from_t_pose`]) only as far as it turns from how the user
    /// stood, so a standing user's feet are level in a character however the camera places its
    /// foot joint; a foot on the floor ([`StandingFeet::planted`]) is levelled on it, keeping its
    /// heading. A foot the camera did not see keeps its parent's turn. Given again, the new feet
    /// replace the old.
    pub fn with_standing_feet(mut self, feet: &StandingFeet) -> WholeBody {
        self.floor_up = feet.floor_up();
        for side in [Side::Left, Side::Right] {
            let slope = feet.slope_rad(side).unwrap_or(0.0);
            let foot = leg_bones(side)[2];
            let i = foot as usize;
            let before = std::mem::replace(&mut self.foot_slopes[side as usize], slope);
            self.foot_planted[side as usize] = if self.seen[i] {
                feet.planted(side, self.heads[i])
            } else {
                0.0
            };
            if !self.seen[i] {
                // Placed by its parent's turn from its rest: keep that turn from the new rest.
                let frame = self.frames[i] * slope_turn(before).inverse() * slope_turn(slope);
                self.frames[i] = frame.normalize();
                self.tails[i] = self.heads[i] + frame * Vec3::X * foot.typical_length_m();
            }
        }
        self
    }

    /// How planted the foot is, 0 (in the air, or not known) to 1 (on the floor, levelled): see
    /// [`WholeBody::with_standing_feet`].
    pub fn foot_planted(&self, side: Side) -> f32 {
        self.foot_planted[side as usize]
    }

    /// The foot's rest slope toward the floor, radians (0 for a level rest foot): see
    /// [`WholeBody::with_standing_feet`].
    pub fn foot_slope_rad(&self, side: Side) -> f32 {
        self.foot_slopes[side as usize]
    }

    /// The bone's direction at rest, head to tail, in the body's frame (x the user's left, y up, z
    /// forward): [`Bone::t_pose_direction`], a foot sloping by its rest slope.
    pub fn rest_direction(&self, bone: Bone) -> Vec3 {
        bone.rest_direction(self.rest_slope(bone))
    }

    /// A foot's rest slope, 0 for any other bone.
    fn rest_slope(&self, bone: Bone) -> f32 {
        match (bone.kind(), bone.side()) {
            (Kind::Foot, Some(side)) => self.foot_slopes[side as usize],
            _ => 0.0,
        }
    }

    /// A user standing in a T-pose facing the camera with the hip centre at `hips`, typical bone
    /// lengths: a reference pose for tests and rest skeletons.
    pub fn t_pose(hips: Vec3) -> WholeBody {
        let mut body = WholeBody {
            timestamp: 0.0,
            heads: [hips; Bone::COUNT],
            tails: [hips; Bone::COUNT],
            frames: [Quat::IDENTITY; Bone::COUNT],
            seen: [true; Bone::COUNT],
            foot_slopes: [0.0; 2],
            foot_planted: [0.0; 2],
            floor_up: Vec3::Y,
        };
        for bone in Bone::ALL {
            let frame = facing_the_camera() * bone.t_pose_frame();
            let head = match bone {
                Bone::Hips => hips,
                Bone::LeftUpperLeg | Bone::RightUpperLeg => {
                    let out = if bone == Bone::LeftUpperLeg {
                        1.0
                    } else {
                        -1.0
                    };
                    hips + facing_the_camera() * Vec3::new(0.09 * out, -0.05, 0.0)
                }
                Bone::LeftShoulder | Bone::RightShoulder => body.tails[Bone::Chest as usize],
                _ => bone.parent().map_or(hips, |p| body.tails[p as usize]),
            };
            body.set(
                bone,
                head,
                head + frame * Vec3::X * bone.typical_length_m(),
                frame,
            );
        }
        body
    }

    /// Where the bone starts (the joint it turns about), camera space, m.
    pub fn head(&self, bone: Bone) -> Vec3 {
        self.heads[bone as usize]
    }

    /// Where the bone ends (its child's head, or its end), camera space, m.
    pub fn tail(&self, bone: Bone) -> Vec3 {
        self.tails[bone as usize]
    }

    /// The bone's length in this pose, m.
    pub fn length(&self, bone: Bone) -> f32 {
        self.head(bone).distance(self.tail(bone))
    }

    /// The bone's segment frame (x along the bone) to camera space (see the [module
    /// docs](self)).
    pub fn segment(&self, bone: Bone) -> Quat {
        self.frames[bone as usize]
    }

    /// Whether the camera (or the fused arm) placed both ends of the bone; where it did not, the
    /// bone keeps its T-pose turn relative to its parent and a typical length.
    pub fn seen(&self, bone: Bone) -> bool {
        self.seen[bone as usize]
    }

    /// The bone's rotation away from its T-pose, camera space: the rotation that takes the bone,
    /// as a user in a T-pose *facing the camera* holds it, to where it is. A user in a T-pose
    /// facing the camera has half a turn about y here for every bone (camera space's axes face
    /// away from the sensor); conjugate by that turn for a frame that faces the user's way (BVH's,
    /// a character's). A foot's is from its rest ([`WholeBody::rest_direction`]), which slopes
    /// as the user stood: applied to that direction it gives the foot's direction.
    pub fn from_t_pose(&self, bone: Bone) -> Quat {
        (self.posed_frame(bone) * bone.t_pose_frame().inverse()).normalize()
    }

    /// The frame the bone's T-pose frame is turned to, camera space: its [segment
    /// frame](WholeBody::segment), except a foot's, which is turned back by the foot's rest slope
    /// (so a foot standing as the user stood has a level posed frame). What a character's bone is
    /// turned by: [`WholeBody::from_t_pose`] is this against the T-pose frame.
    pub fn posed_frame(&self, bone: Bone) -> Quat {
        let (Kind::Foot, Some(side)) = (bone.kind(), bone.side()) else {
            return self.segment(bone);
        };
        let posed = (self.segment(bone) * slope_turn(self.rest_slope(bone)).inverse()).normalize();
        let planted = self.foot_planted[side as usize];
        if planted <= 0.0 {
            return posed;
        }
        // On the floor: level, heading kept (x forward on the floor, y the floor's up).
        let up = self.floor_up;
        let forward = posed * Vec3::X;
        let on_floor = forward - up * forward.dot(up);
        segment_frame(on_floor, on_floor.cross(up))
            .map_or(posed, |level| posed.slerp(level, planted).normalize())
    }

    fn set(&mut self, bone: Bone, head: Vec3, tail: Vec3, frame: Quat) {
        let i = bone as usize;
        self.heads[i] = head;
        self.tails[i] = tail;
        self.frames[i] = frame.normalize();
        self.seen[i] = true;
    }

    /// Places `bone` from `head` to `tail` with its z axis as near `z_hint` as the bone allows;
    /// with no tail (or a degenerate one) it keeps its parent's T-pose relation.
    fn place(&mut self, bone: Bone, head: Vec3, tail: Option<Vec3>, z_hint: Vec3) {
        let frame = tail.and_then(|tail| segment_frame(tail - head, z_hint));
        match (tail, frame) {
            (Some(tail), Some(frame)) => self.set(bone, head, tail, frame),
            _ => {
                let rest = bone.t_pose_frame();
                let frame = match bone.parent() {
                    Some(parent) => self.segment(parent) * parent.t_pose_frame().inverse() * rest,
                    None => facing_the_camera() * rest,
                };
                self.set(
                    bone,
                    head,
                    head + frame * Vec3::X * bone.typical_length_m(),
                    frame,
                );
                self.seen[bone as usize] = false;
            }
        }
    }
}

fn arm_bones(side: Side) -> [Bone; 4] {
    match side {
        Side::Left => [
            Bone::LeftShoulder,
            Bone::LeftUpperArm,
            Bone::LeftLowerArm,
            Bone::LeftHand,
        ],
        Side::Right => [
            Bone::RightShoulder,
            Bone::RightUpperArm,
            Bone::RightLowerArm,
            Bone::RightHand,
        ],
    }
}

fn leg_bones(side: Side) -> [Bone; 3] {
    match side {
        Side::Left => [Bone::LeftUpperLeg, Bone::LeftLowerLeg, Bone::LeftFoot],
        Side::Right => [Bone::RightUpperLeg, Bone::RightLowerLeg, Bone::RightFoot],
    }
}

/// A right-handed frame with x along `along` and z as near `z_hint` as x allows; `None` when
/// either is degenerate or they are parallel.
fn segment_frame(along: Vec3, z_hint: Vec3) -> Option<Quat> {
    let x = along.try_normalize()?;
    let y = z_hint.cross(x).try_normalize()?;
    let z = x.cross(y);
    Some(Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    /// A frame of the T-pose body (its joints where the bones put them).
    fn frame_of(body: &WholeBody) -> SkeletonFrame {
        use JointId as J;
        let mut frame = SkeletonFrame::empty(1.0, 7);
        let mut put = |id: J, p: Vec3| *frame.joint_mut(id) = Joint::tracked(p);
        put(J::HipCenter, body.head(Bone::Hips));
        put(J::Spine, body.head(Bone::Spine));
        put(J::ShoulderCenter, body.head(Bone::Neck));
        put(J::Head, body.tail(Bone::Head));
        for side in [Side::Left, Side::Right] {
            let [shoulder, upper, lower, hand] = arm_bones(side);
            put(J::shoulder(side), body.tail(shoulder));
            put(J::elbow(side), body.tail(upper));
            put(J::wrist(side), body.tail(lower));
            put(J::hand(side), body.tail(hand));
            let [upper_leg, lower_leg, foot] = leg_bones(side);
            let [hip, knee, ankle, toe] = JointId::leg(side);
            put(hip, body.head(upper_leg));
            put(knee, body.tail(upper_leg));
            put(ankle, body.tail(lower_leg));
            put(toe, body.tail(foot));
        }
        frame
    }

    #[test]
    fn a_t_pose_seen_by_the_camera_is_at_rest_everywhere() {
        let truth = WholeBody::t_pose(Vec3::new(0.1, -0.2, 2.4));
        let seen = WholeBody::from_parts(&frame_of(&truth), [None, None]).expect("torso in view");
        for bone in Bone::ALL {
            assert!(seen.seen(bone), "{bone:?}");
            let turn = seen.from_t_pose(bone).angle_between(facing_the_camera());
            assert!(turn < 1e-3, "{bone:?} is {turn} rad from rest");
            assert!(
                seen.tail(bone).distance(truth.tail(bone)) < 1e-5,
                "{bone:?}"
            );
        }
    }

    #[test]
    fn turning_the_body_turns_every_bone_by_the_same_rotation() {
        let hips = Vec3::new(0.0, 0.0, 2.5);
        let truth = WholeBody::t_pose(hips);
        let turn = Quat::from_rotation_y(0.6) * Quat::from_rotation_x(0.2);
        let mut frame = frame_of(&truth);
        for joint in frame.joints.iter_mut() {
            joint.position = hips + turn * (joint.position - hips);
        }
        let seen = WholeBody::from_parts(&frame, [None, None]).expect("torso in view");
        for bone in Bone::ALL {
            let expected = turn * facing_the_camera();
            let error = seen.from_t_pose(bone).angle_between(expected);
            assert!(error < 1e-3, "{bone:?}: {error} rad");
        }
    }

    #[test]
    fn fused_arms_keep_their_roll_and_joints() {
        let truth = WholeBody::t_pose(Vec3::new(0.0, 0.0, 2.5));
        let frame = frame_of(&truth);
        // The user's left arm forward with the forearm rolled a quarter turn: what only an IMU
        // sees.
        let upper = facing_the_camera() * Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2);
        let forearm = upper * Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let shoulder = truth.tail(Bone::LeftShoulder);
        let elbow = shoulder + upper * Vec3::X * 0.3;
        let wrist = elbow + forearm * Vec3::X * 0.25;
        let arm = ArmPose {
            timestamp: 1.0,
            shoulder,
            elbow,
            wrist,
            hand: wrist + forearm * Vec3::X * 0.08,
            upper_arm: upper,
            forearm,
            source: crate::fusion::PoseSource::Fused,
        };
        let body = WholeBody::from_parts(&frame, [Some(&arm), None]).expect("torso in view");
        assert_eq!(body.segment(Bone::LeftLowerArm), forearm.normalize());
        assert_eq!(body.tail(Bone::LeftUpperArm), elbow);
        // Forward, in camera space, is toward the sensor.
        let direction = body.segment(Bone::LeftUpperArm) * Vec3::X;
        assert!(direction.distance(-Vec3::Z) < 1e-5, "{direction}");
        // The forearm is rolled a quarter turn about the bone against the upper arm.
        let (upper_y, fore_y) = (
            body.segment(Bone::LeftUpperArm) * Vec3::Y,
            body.segment(Bone::LeftLowerArm) * Vec3::Y,
        );
        assert!(upper_y.dot(fore_y).abs() < 1e-5, "{upper_y} {fore_y}");
    }

    /// The T-pose body's frame with each foot joint `slope_deg` below the ankle's horizontal.
    fn frame_with_feet_down(slope_deg: f32) -> SkeletonFrame {
        frame_with_feet_down_raised(slope_deg, 0.0)
    }

    /// As [`frame_with_feet_down`], each ankle `raised_m` higher than it stands (the shank along).
    fn frame_with_feet_down_raised(slope_deg: f32, raised_m: f32) -> SkeletonFrame {
        let truth = WholeBody::t_pose(Vec3::new(0.1, -0.2, 2.4));
        let mut frame = frame_of(&truth);
        let down = slope_deg.to_radians();
        for side in [Side::Left, Side::Right] {
            let [_, _, ankle, foot] = JointId::leg(side);
            frame.joint_mut(ankle).position.y += raised_m;
            let at = frame.joint(ankle).position;
            // Forward, for a user facing the camera, is camera −z.
            *frame.joint_mut(foot) =
                Joint::tracked(at + Vec3::new(0.0, -down.sin(), -down.cos()) * 0.1);
        }
        frame
    }

    #[test]
    fn a_foot_standing_as_at_calibration_is_at_rest_and_turns_from_there() {
        let standing = frame_with_feet_down(30.0);
        let mut feet = StandingFeet::default();
        feet.update(&standing, false);
        let level = WholeBody::from_parts(&standing, [None, None]).expect("torso in view");
        // Without the standing feet the camera's sloping foot joint dips the toes 30°.
        let dipped = level
            .from_t_pose(Bone::LeftFoot)
            .angle_between(facing_the_camera());
        assert!((dipped.to_degrees() - 30.0).abs() < 0.01, "{dipped}");
        let body = level.with_standing_feet(&feet);
        for foot in [Bone::LeftFoot, Bone::RightFoot] {
            let turn = body.from_t_pose(foot).angle_between(facing_the_camera());
            assert!(turn.to_degrees() < 0.01, "{foot:?}: {}°", turn.to_degrees());
            // The rest foot slopes as the camera's did: at rest its tail is the camera's foot.
            let rest = body.rest_direction(foot);
            assert!((rest.angle_between(Vec3::Z).to_degrees() - 30.0).abs() < 0.01);
        }
        // The camera's foot joint rocked 5° down, the ankle where it stood: a foot on the floor,
        // level.
        let rocked = WholeBody::from_parts(&frame_with_feet_down(35.0), [None, None])
            .expect("torso in view")
            .with_standing_feet(&feet);
        assert_eq!(rocked.foot_planted(Side::Left), 1.0);
        let turn = rocked
            .from_t_pose(Bone::LeftFoot)
            .angle_between(facing_the_camera());
        assert!(turn.to_degrees() < 0.01, "{}°", turn.to_degrees());
        // On tiptoe, the toes 25° further down and the ankle 8 cm up: the foot turns 25° from
        // rest, toes down (its forward axis below the horizontal).
        let down = WholeBody::from_parts(&frame_with_feet_down_raised(55.0, 0.08), [None, None])
            .expect("torso in view")
            .with_standing_feet(&feet);
        assert_eq!(down.foot_planted(Side::Right), 0.0);
        let turn = down.from_t_pose(Bone::RightFoot) * facing_the_camera().inverse();
        assert!((turn.angle_between(Quat::IDENTITY).to_degrees() - 25.0).abs() < 0.01);
        let forward = down.from_t_pose(Bone::RightFoot) * Vec3::Z;
        assert!(forward.y < -0.4, "{forward}");
    }

    #[test]
    fn missing_limbs_keep_their_parents_turn_and_a_missing_torso_is_none() {
        let truth = WholeBody::t_pose(Vec3::new(0.0, 0.0, 2.5));
        let mut frame = frame_of(&truth);
        *frame.joint_mut(JointId::KneeRight) = Joint::default();
        let body = WholeBody::from_parts(&frame, [None, None]).expect("torso in view");
        assert!(!body.seen(Bone::RightUpperLeg));
        let rest = body.from_t_pose(Bone::RightUpperLeg);
        assert!(rest.angle_between(facing_the_camera()) < 1e-3);
        assert!(body.tail(Bone::RightUpperLeg).is_finite());
        *frame.joint_mut(JointId::Spine) = Joint::default();
        assert!(WholeBody::from_parts(&frame, [None, None]).is_none());
    }

    #[test]
    fn bones_mirror_onto_their_other_side() {
        for bone in Bone::ALL {
            let other = bone.mirrored();
            assert_eq!(other.mirrored(), bone);
            assert_eq!(other.side().map(Side::other), bone.side());
            let plain = |b: Bone| {
                let name = b.name();
                name.strip_prefix("Left")
                    .or_else(|| name.strip_prefix("Right"))
                    .unwrap_or(name)
            };
            assert_eq!(plain(other), plain(bone));
        }
        assert_eq!(Bone::LeftFoot.mirrored(), Bone::RightFoot);
        assert_eq!(Bone::RightHand.mirrored(), Bone::LeftHand);
    }
}
