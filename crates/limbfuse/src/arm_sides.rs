//! Which of the camera's arms is which: worn IMUs keep a webcam's left and right.
//!
//! A monocular pose network can take a person's front for their back and then labels every left
//! joint right and every right joint left; on a figure without a face it does so from one frame
//! to the next. Once an arm's IMUs are aligned (calibrated on the camera), each knows its bone's
//! direction in camera space whatever the camera labels. [`ArmSides`] compares the camera's arms
//! with them, straight and crossed, and when the crossed reading fits better for a few frames in
//! a row it takes the camera to have swapped the sides and swaps every left and right joint back
//! until the straight reading fits better again. It counts the swaps the camera made.
//!
//! The IMUs can only keep the sides as they were when they were aligned: a camera that had them
//! swapped then would have aligned them to the swapped arms. So until an IMU is aligned, and
//! whenever the IMUs cannot tell (arms pointing at the camera), the shoulders decide: the arms
//! are calibrated facing the camera (the *face off pose* a Kinect is made for [§2]), and a frame
//! whose shoulders are seen from behind has its sides swapped (a Kinect never labels them so; it
//! assumes the front).

use glam::{Vec2, Vec3};

use crate::{JointId, Side, SkeletonFrame, TrackingState};

/// Every joint with a mirror image on the other side, left first.
const SIDE_PAIRS: [(JointId, JointId); 8] = [
    (JointId::ShoulderLeft, JointId::ShoulderRight),
    (JointId::ElbowLeft, JointId::ElbowRight),
    (JointId::WristLeft, JointId::WristRight),
    (JointId::HandLeft, JointId::HandRight),
    (JointId::HipLeft, JointId::HipRight),
    (JointId::KneeLeft, JointId::KneeRight),
    (JointId::AnkleLeft, JointId::AnkleRight),
    (JointId::FootLeft, JointId::FootRight),
];

/// Swaps every left joint with its right one: the frame as the camera would have labelled it the
/// other way round.
pub fn swap_sides(frame: &mut SkeletonFrame) {
    for (left, right) in SIDE_PAIRS {
        frame.joints.swap(left as usize, right as usize);
    }
}

/// The IMUs' bone directions of one frame (unit, camera space): `[left, right]` of each segment,
/// `None` where the arm has no aligned IMU on it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuBones {
    /// Upper-arm directions, shoulder to elbow.
    pub upper_arm: [Option<Vec3>; 2],
    /// Forearm directions, elbow to wrist.
    pub forearm: [Option<Vec3>; 2],
}

/// Keeps the camera's arms on the sides the IMUs say (see the module docs).
///
/// ```
/// use glam::Vec3;
/// use limbfuse::arm_sides::{ArmSides, ImuBones};
/// use limbfuse::{Joint, JointId, SkeletonFrame};
///
/// // The IMUs say the left arm points to +x (the camera's left), the right arm down.
/// let bones = ImuBones {
///     upper_arm: [Some(Vec3::X), Some(-Vec3::Y)],
///     forearm: [Some(Vec3::X), Some(-Vec3::Y)],
/// };
/// // The camera labels them the other way round.
/// let mut frame = SkeletonFrame::empty(0.0, 1);
/// for (id, p) in [
///     (JointId::ShoulderLeft, Vec3::new(-0.2, 0.0, 2.0)),
///     (JointId::ElbowLeft, Vec3::new(-0.2, -0.3, 2.0)),
///     (JointId::WristLeft, Vec3::new(-0.2, -0.6, 2.0)),
///     (JointId::ShoulderRight, Vec3::new(0.2, 0.0, 2.0)),
///     (JointId::ElbowRight, Vec3::new(0.5, 0.0, 2.0)),
///     (JointId::WristRight, Vec3::new(0.8, 0.0, 2.0)),
/// ] {
///     *frame.joint_mut(id) = Joint::tracked(p);
/// }
/// let mut sides = ArmSides::default();
/// for _ in 0..ArmSides::FRAMES_TO_SWITCH {
///     let mut seen = frame.clone();
///     sides.update(&mut seen, &bones);
/// }
/// assert!(sides.is_swapped());
/// assert_eq!(sides.swaps(), 1);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmSides {
    swapped: bool,
    /// Frames in a row whose reading disagreed with `swapped`.
    streak: u32,
    swaps: u64,
}

impl ArmSides {
    /// Frames in a row the other reading must fit better before the sides switch.
    pub const FRAMES_TO_SWITCH: u32 = 3;
    /// How much better, in summed angle over the bones compared, rad.
    pub const MARGIN_RAD: f32 = 0.6;
    /// How well the better reading must fit, as its mean angle per bone compared, rad (about
    /// 30°): a frame the camera got wrong altogether (the arms collapsed onto the body while
    /// the network lost them) fits neither reading, and decides nothing.
    pub const FIT_RAD: f32 = 0.5;

    /// Reads one frame against the IMUs and swaps its sides in place where the camera swapped
    /// them. Where the IMUs cannot tell (none aligned yet, or the bones pointing along the
    /// camera's axis) the shoulders decide: the arms are calibrated facing the camera [§2], and
    /// a person faces it while it tracks them, so shoulders seen from behind have the sides
    /// swapped. Once an IMU is aligned, a frame that disagrees with the sides as they stand,
    /// before enough in a row switch them, has its arms and shoulders marked `NotTracked`: it may
    /// be the first of a swap, and the fusion goes on from the IMUs meanwhile. A frame with
    /// nothing to compare (the shoulders side-on too) leaves the decision as it was.
    pub fn update(&mut self, frame: &mut SkeletonFrame, bones: &ImuBones) {
        let reading = match costs(frame, bones) {
            Some((straight, crossed, bones)) => {
                let fits = |cost: f32| cost < Self::FIT_RAD * bones as f32;
                if crossed + Self::MARGIN_RAD < straight && fits(crossed) {
                    Some(Reading::Crossed)
                } else if straight + Self::MARGIN_RAD < crossed && fits(straight) {
                    Some(Reading::Straight)
                } else {
                    Some(Reading::Unclear)
                }
            }
            None => shoulders_reading(frame),
        };
        if let Some(reading) = reading {
            let disagrees = match reading {
                Reading::Crossed => !self.swapped,
                Reading::Straight => self.swapped,
                Reading::Unclear => false,
            };
            self.streak = if disagrees { self.streak + 1 } else { 0 };
            if self.streak >= Self::FRAMES_TO_SWITCH {
                self.swapped = !self.swapped;
                self.streak = 0;
                if self.swapped {
                    self.swaps += 1;
                }
            }
        }
        if self.swapped {
            swap_sides(frame);
        }
        // Before any IMU is aligned nothing is fused, and the calibration must see the arms.
        if self.streak > 0 && *bones != ImuBones::default() {
            hold_back_arms(frame);
        }
    }

    /// Whether the camera's sides are swapped now.
    pub fn is_swapped(&self) -> bool {
        self.swapped
    }

    /// How many times the camera swapped the sides.
    pub fn swaps(&self) -> u64 {
        self.swaps
    }
}

/// Marks both shoulders and arms `NotTracked`.
fn hold_back_arms(frame: &mut SkeletonFrame) {
    for side in [Side::Left, Side::Right] {
        for id in [
            JointId::shoulder(side),
            JointId::elbow(side),
            JointId::wrist(side),
            JointId::hand(side),
        ] {
            frame.joint_mut(id).state = TrackingState::NotTracked;
        }
    }
}

/// Which labelling of the camera's arms one frame favours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reading {
    /// As the camera labelled them.
    Straight,
    /// Left for right.
    Crossed,
    /// Neither by a clear margin.
    Unclear,
}

/// The shoulders' reading: facing the camera the left shoulder is at the smaller x (see
/// [`crate::facing`]); within 60° of that it is straight, within 60° of the opposite crossed.
/// `None` while side-on or without both shoulders.
fn shoulders_reading(frame: &SkeletonFrame) -> Option<Reading> {
    let (left, right) = (
        frame.joint(JointId::ShoulderLeft),
        frame.joint(JointId::ShoulderRight),
    );
    if !(left.has_position() && right.has_position()) {
        return None;
    }
    let line = left.position - right.position;
    let across = line.x;
    let length = (line.x * line.x + line.z * line.z).sqrt();
    if length < 0.05 {
        return None;
    }
    if across < -0.5 * length {
        Some(Reading::Straight)
    } else if across > 0.5 * length {
        Some(Reading::Crossed)
    } else {
        None
    }
}

/// Summed angles between the camera's bones and the IMUs', read straight and crossed, and how
/// many bones were compared, in the image plane: a webcam's depth is a guess (an arm pointing at
/// it may read as pointing to the side), the image is what it sees. A bone within about 25° of
/// the camera's axis, by either reading, has no direction in the image and is left out. `None`
/// unless a bone of each arm can be compared: with IMUs on one arm only, the other arm may well
/// point where it does (both arms doing the same move), and a swap cannot be told.
fn costs(frame: &SkeletonFrame, bones: &ImuBones) -> Option<(f32, f32, usize)> {
    let bone = |from: JointId, to: JointId| -> Option<Vec2> {
        let (a, b) = (frame.joint(from), frame.joint(to));
        (a.has_position() && b.has_position())
            .then(|| in_image(b.position - a.position))
            .flatten()
    };
    let camera = |side: usize| {
        let s = [Side::Left, Side::Right][side];
        [
            bone(JointId::shoulder(s), JointId::elbow(s)),
            bone(JointId::elbow(s), JointId::wrist(s)),
        ]
    };
    let seen = [camera(0), camera(1)];
    let (mut straight, mut crossed, mut compared) = (0.0, 0.0, [0; 2]);
    for side in 0..2 {
        let imu = [bones.upper_arm[side], bones.forearm[side]];
        for segment in 0..2 {
            let (Some(imu), Some(same), Some(other)) = (
                imu[segment].and_then(in_image),
                seen[side][segment],
                seen[1 - side][segment],
            ) else {
                continue;
            };
            straight += imu.angle_to(same).abs();
            crossed += imu.angle_to(other).abs();
            compared[side] += 1;
        }
    }
    (compared[0] > 0 && compared[1] > 0).then_some((straight, crossed, compared[0] + compared[1]))
}

/// A bone's direction in the image plane (camera x and y), `None` where it points within about
/// 25° of the camera's axis.
fn in_image(bone: Vec3) -> Option<Vec2> {
    let length = bone.length();
    let flat = Vec2::new(bone.x, bone.y);
    (length > 0.0 && flat.length() > 0.4 * length).then(|| flat.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Joint;

    fn frame(left_dir: Vec3, right_dir: Vec3) -> SkeletonFrame {
        let mut frame = SkeletonFrame::empty(0.0, 1);
        let arm = |frame: &mut SkeletonFrame, s: crate::Side, shoulder: Vec3, dir: Vec3| {
            *frame.joint_mut(JointId::shoulder(s)) = Joint::tracked(shoulder);
            *frame.joint_mut(JointId::elbow(s)) = Joint::tracked(shoulder + dir * 0.3);
            *frame.joint_mut(JointId::wrist(s)) = Joint::tracked(shoulder + dir * 0.6);
        };
        arm(&mut frame, Side::Left, Vec3::new(-0.2, 0.0, 2.0), left_dir);
        arm(&mut frame, Side::Right, Vec3::new(0.2, 0.0, 2.0), right_dir);
        frame
    }

    fn held_back(frame: &SkeletonFrame) -> SkeletonFrame {
        let mut frame = frame.clone();
        hold_back_arms(&mut frame);
        frame
    }

    fn bones(left: Vec3, right: Vec3) -> ImuBones {
        ImuBones {
            upper_arm: [Some(left), Some(right)],
            forearm: [Some(left), Some(right)],
        }
    }

    #[test]
    fn a_camera_that_agrees_is_left_alone() {
        let mut sides = ArmSides::default();
        let truth = frame(Vec3::X, -Vec3::Y);
        for _ in 0..10 {
            let mut seen = truth.clone();
            sides.update(&mut seen, &bones(Vec3::X, -Vec3::Y));
            assert_eq!(seen, truth);
        }
        assert_eq!(sides.swaps(), 0);
    }

    #[test]
    fn a_swap_is_undone_after_a_few_frames_and_counted_once() {
        let mut sides = ArmSides::default();
        let imu = bones(Vec3::X, -Vec3::Y);
        let mut swapped = frame(Vec3::X, -Vec3::Y);
        swap_sides(&mut swapped);
        let mut out = Vec::new();
        for _ in 0..5 {
            let mut seen = swapped.clone();
            sides.update(&mut seen, &imu);
            out.push(seen);
        }
        // Two frames held back (their arms not tracked), then put right.
        assert_eq!(out[1], held_back(&swapped));
        assert_eq!(out[2], frame(Vec3::X, -Vec3::Y));
        assert_eq!(sides.swaps(), 1);
        // The camera comes right again: the swap is dropped, not counted again.
        for _ in 0..3 {
            let mut seen = frame(Vec3::X, -Vec3::Y);
            sides.update(&mut seen, &imu);
        }
        assert!(!sides.is_swapped());
        assert_eq!(sides.swaps(), 1);
    }

    #[test]
    fn with_imus_on_one_arm_the_shoulders_decide() {
        let mut sides = ArmSides::default();
        let mut swapped = frame(Vec3::X, -Vec3::Y);
        swap_sides(&mut swapped);
        let one_arm = ImuBones {
            upper_arm: [Some(Vec3::X), None],
            forearm: [Some(Vec3::X), None],
        };
        for _ in 0..10 {
            let mut seen = swapped.clone();
            sides.update(&mut seen, &one_arm);
        }
        // The swapped frame shows the shoulders from behind.
        assert!(sides.is_swapped());
        assert_eq!(sides.swaps(), 1);
    }

    #[test]
    fn arms_pointing_alike_decide_nothing() {
        let mut sides = ArmSides::default();
        let mut swapped = frame(-Vec3::Y, -Vec3::Y);
        swap_sides(&mut swapped);
        for _ in 0..10 {
            let mut seen = swapped.clone();
            sides.update(&mut seen, &bones(-Vec3::Y, -Vec3::Y));
        }
        assert_eq!(sides.swaps(), 0);
    }

    #[test]
    fn a_frame_that_disagrees_is_held_back_until_the_sides_switch() {
        let mut sides = ArmSides::default();
        let truth = frame(Vec3::X, -Vec3::Y);
        let mut swapped = truth.clone();
        swap_sides(&mut swapped);
        let imu = bones(Vec3::X, -Vec3::Y);
        let mut seen = swapped.clone();
        sides.update(&mut seen, &imu);
        assert_eq!(seen, held_back(&swapped));
        // The camera comes right again: its frames go through as they are.
        let mut seen = truth.clone();
        sides.update(&mut seen, &imu);
        assert_eq!(seen, truth);
        assert_eq!(sides.swaps(), 0);
        // Before the IMUs are aligned a disagreeing frame goes through: the calibration needs
        // the arms.
        let mut seen = swapped.clone();
        sides.update(&mut seen, &ImuBones::default());
        assert_eq!(seen, swapped);
    }

    #[test]
    fn before_the_imus_are_aligned_a_back_view_is_taken_for_swapped_sides() {
        // The person faces the camera; the camera labels them as seen from behind.
        let truth = frame(Vec3::X, -Vec3::Y);
        let mut swapped = truth.clone();
        swap_sides(&mut swapped);
        let mut sides = ArmSides::default();
        for _ in 0..ArmSides::FRAMES_TO_SWITCH {
            let mut seen = swapped.clone();
            sides.update(&mut seen, &ImuBones::default());
        }
        assert!(sides.is_swapped());
        // The IMUs, aligned to the arms as put right, keep them so.
        for _ in 0..10 {
            let mut seen = swapped.clone();
            sides.update(&mut seen, &bones(Vec3::X, -Vec3::Y));
            assert_eq!(seen, truth);
        }
        assert_eq!(sides.swaps(), 1);
    }

    #[test]
    fn a_frame_that_fits_neither_reading_decides_nothing() {
        // The network lost the arms: both collapse onto the body, pointing down and in.
        let imu = bones(Vec3::X, -Vec3::X);
        let mut lost = frame(Vec3::new(0.3, -1.0, 0.0), Vec3::new(-0.3, -1.0, 0.0));
        swap_sides(&mut lost);
        let mut sides = ArmSides::default();
        for _ in 0..10 {
            let mut seen = lost.clone();
            sides.update(&mut seen, &imu);
        }
        assert_eq!(sides.swaps(), 0);
    }

    #[test]
    fn shoulders_side_on_decide_nothing() {
        let mut side_on = frame(-Vec3::Y, -Vec3::Y);
        *side_on.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(0.0, 0.0, 2.2));
        *side_on.joint_mut(JointId::ShoulderRight) = Joint::tracked(Vec3::new(0.05, 0.0, 1.8));
        let mut sides = ArmSides::default();
        for _ in 0..10 {
            let mut seen = side_on.clone();
            sides.update(&mut seen, &ImuBones::default());
            assert_eq!(seen, side_on);
        }
        assert_eq!(sides.swaps(), 0);
    }
}
