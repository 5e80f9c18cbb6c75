//! The feet as the user stands: the rest a foot bone is measured against.
//!
//! A camera's foot joint is not the toes: Kinect's sits low on the instep, so the line from the
//! ankle to it slopes down by about 30° when the user stands flat-footed. Taken as the foot's
//! rotation against a level rest foot, a standing user's toes dip by that much in every character,
//! BVH file and VMC receiver. [`StandingFeet`] measures each foot's slope while the user stands in
//! the calibration pose, and [`WholeBody::with_standing_feet`](crate::whole_body::WholeBody::with_standing_feet)
//! takes it as the foot's rest: the foot turns from rest only as far as it turns from how the user
//! stands, so toes point down only when the foot really points down.
//!
//! The slope is measured against the floor the camera reports ([`StandingFeet::stand_on`]), or
//! the camera's horizontal where it reports none: the same level the character outputs stand
//! their ground on, so a standing foot is level on it.
//!
//! ```
//! use limbfuse::glam::Vec3;
//! use limbfuse::feet::StandingFeet;
//! use limbfuse::{Joint, JointId, Side, SkeletonFrame};
//!
//! // A standing leg, the camera's foot joint 5 cm below and 8 cm in front of the ankle (a level
//! // camera: forward, for a user facing it, is −z).
//! let mut frame = SkeletonFrame::empty(0.0, 1);
//! for side in [Side::Left, Side::Right] {
//!     let [hip, knee, ankle, foot] = JointId::leg(side);
//!     *frame.joint_mut(hip) = Joint::tracked(Vec3::new(0.0, -0.1, 2.5));
//!     *frame.joint_mut(knee) = Joint::tracked(Vec3::new(0.0, -0.5, 2.5));
//!     *frame.joint_mut(ankle) = Joint::tracked(Vec3::new(0.0, -0.9, 2.5));
//!     *frame.joint_mut(foot) = Joint::tracked(Vec3::new(0.0, -0.95, 2.42));
//! }
//! let mut feet = StandingFeet::default();
//! feet.update(&frame, false);
//! let slope = feet.slope_rad(Side::Left).expect("a standing foot");
//! assert!((slope.to_degrees() - 32.0).abs() < 0.1);
//! ```

use glam::Vec3;

use crate::skeleton::{FloorPlane, JointId, Side, SkeletonFrame, TrackingState};

/// Frames kept per foot, the latest: a second and a half at Kinect's 30 Hz.
const WINDOW: usize = 45;

/// Frames a foot needs before its slope is kept once the body is calibrated: half a second.
const SETTLED: usize = 15;

/// A leg bent more than this at the knee is not standing, degrees.
const STRAIGHT_KNEE_DEG: f32 = 15.0;

/// Each foot's slope as the user stands, measured while the body calibrates and kept from then on.
///
/// Fed every (corrected) skeleton frame with whether the body is calibrated
/// ([`StandingFeet::update`]): until it is, each foot's slope is the median over the latest frames
/// in which its leg is seen straight (hip, knee, ankle and foot tracked, the knee bent less than
/// 15°); once it is, and half a second of such frames is in, the slope is kept. A leg the camera
/// has not seen standing has no slope, and its foot keeps the level rest.
#[derive(Debug, Clone, PartialEq)]
pub struct StandingFeet {
    feet: [FootSlopes; 2],
    /// The floor's up, camera space: the camera's +y until it reports a floor.
    up: Vec3,
}

impl Default for StandingFeet {
    fn default() -> Self {
        StandingFeet {
            feet: Default::default(),
            up: Vec3::Y,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default)]
struct FootSlopes {
    /// The latest slopes, radians, oldest first (at most [`WINDOW`]).
    slopes: Vec<f32>,
    /// Calibrated with enough frames: `slopes` no longer change.
    kept: bool,
}

impl StandingFeet {
    /// Measures the slopes against the floor the camera reports from now on (a plane the camera
    /// has not found, or one more than 60° from the camera's up, changes nothing).
    pub fn stand_on(&mut self, floor: &FloorPlane) {
        let [a, b, c, _] = floor.plane;
        if let Some(up) = Vec3::new(a, b, c).try_normalize().filter(|up| up.y > 0.5)
            && floor.is_found()
        {
            self.up = up;
        }
    }

    /// Forgets the slopes (a full reset: the next still pose may be someone else's stance); the
    /// floor stays.
    pub fn forget(&mut self) {
        self.feet = Default::default();
    }

    /// Takes one frame's feet: the slope of each straight leg's foot, until the slope is kept.
    pub fn update(&mut self, frame: &SkeletonFrame, calibrated: bool) {
        for side in [Side::Left, Side::Right] {
            let foot = &mut self.feet[side as usize];
            if foot.kept {
                continue;
            }
            if let Some(slope) = standing_slope(frame, side, self.up) {
                if foot.slopes.len() == WINDOW {
                    foot.slopes.remove(0);
                }
                foot.slopes.push(slope);
            }
            foot.kept = calibrated && foot.slopes.len() >= SETTLED;
        }
    }

    /// The foot's slope as the user stands, radians: how far the camera's ankle-to-foot line
    /// points below the floor's horizontal (positive: toward the floor). `None` before the leg
    /// was seen straight.
    pub fn slope_rad(&self, side: Side) -> Option<f32> {
        let slopes = &self.feet[side as usize].slopes;
        if slopes.is_empty() {
            return None;
        }
        let mut sorted = slopes.clone();
        sorted.sort_by(f32::total_cmp);
        Some(sorted[sorted.len() / 2])
    }

    /// Whether the foot's slope is kept (measured at calibration; it no longer changes).
    pub fn is_kept(&self, side: Side) -> bool {
        self.feet[side as usize].kept
    }

    /// Both slopes, left then right, `0` where none is measured (the level rest).
    pub fn slopes_rad(&self) -> [f32; 2] {
        [Side::Left, Side::Right].map(|side| self.slope_rad(side).unwrap_or(0.0))
    }
}

/// The foot's slope below the horizontal square to `up`, in a frame where the leg is straight and
/// its four joints tracked (not inferred: an inferred foot is a guess).
fn standing_slope(frame: &SkeletonFrame, side: Side, up: Vec3) -> Option<f32> {
    let [hip, knee, ankle, foot] = JointId::leg(side).map(|id| {
        let joint = frame.joint(id);
        (joint.state == TrackingState::Tracked && joint.position.is_finite())
            .then_some(joint.position)
    });
    let (hip, knee, ankle, foot) = (hip?, knee?, ankle?, foot?);
    let thigh = (knee - hip).try_normalize()?;
    let shank = (ankle - knee).try_normalize()?;
    let toes = (foot - ankle).try_normalize()?;
    if thigh.angle_between(shank).to_degrees() > STRAIGHT_KNEE_DEG {
        return None;
    }
    Some((-toes.dot(up)).clamp(-1.0, 1.0).asin())
}

/// The slope as a rotation of the foot's segment frame: about its z axis (the user's right in a
/// T-pose), toes down for a positive slope.
pub(crate) fn slope_turn(slope_rad: f32) -> glam::Quat {
    glam::Quat::from_rotation_z(-slope_rad)
}

/// The direction of a rest foot sloping `slope_rad` toward the floor, in the body's frame (x
/// left, y up, z forward): forward for a level foot.
pub fn rest_foot_direction(slope_rad: f32) -> Vec3 {
    Vec3::new(0.0, -slope_rad.sin(), slope_rad.cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn standing(foot_drop: f32, knee_bend_deg: f32) -> SkeletonFrame {
        let mut frame = SkeletonFrame::empty(0.0, 1);
        let bend = knee_bend_deg.to_radians();
        for side in [Side::Left, Side::Right] {
            let [hip, knee, ankle, foot] = JointId::leg(side);
            let k = Vec3::new(0.0, -0.5, 2.5);
            let a = k + Vec3::new(0.0, -bend.cos(), -bend.sin()) * 0.4;
            *frame.joint_mut(hip) = Joint::tracked(Vec3::new(0.0, -0.1, 2.5));
            *frame.joint_mut(knee) = Joint::tracked(k);
            *frame.joint_mut(ankle) = Joint::tracked(a);
            *frame.joint_mut(foot) = Joint::tracked(a + Vec3::new(0.0, -foot_drop, -0.08));
        }
        frame
    }

    #[test]
    fn the_slope_is_kept_once_calibrated_with_half_a_second_of_standing() {
        let mut feet = StandingFeet::default();
        assert_eq!(feet.slope_rad(Side::Left), None);
        assert_eq!(feet.slopes_rad(), [0.0, 0.0]);
        for _ in 0..SETTLED - 1 {
            feet.update(&standing(0.05, 0.0), true);
        }
        assert!(!feet.is_kept(Side::Left));
        feet.update(&standing(0.05, 0.0), true);
        assert!(feet.is_kept(Side::Left) && feet.is_kept(Side::Right));
        let kept = feet.slope_rad(Side::Right).expect("measured");
        assert!(
            (kept.to_degrees() - 32.005).abs() < 0.01,
            "{}",
            kept.to_degrees()
        );
        // Toes down later change nothing: the rest is how the user stood.
        feet.update(&standing(0.2, 0.0), true);
        assert_eq!(feet.slope_rad(Side::Right), Some(kept));
    }

    #[test]
    fn a_bent_knee_or_an_inferred_foot_is_not_standing() {
        let mut feet = StandingFeet::default();
        feet.update(&standing(0.05, 40.0), false);
        assert_eq!(feet.slope_rad(Side::Left), None);
        let mut frame = standing(0.05, 0.0);
        frame.joint_mut(JointId::FootLeft).state = TrackingState::Inferred;
        feet.update(&frame, false);
        assert_eq!(feet.slope_rad(Side::Left), None);
        assert!(feet.slope_rad(Side::Right).is_some());
    }

    #[test]
    fn the_slope_is_against_the_floor_the_camera_reports() {
        // The same standing foot seen by a camera pitched 10° down: its floor's up leans toward
        // the camera (−z), and the foot's slope against it is the level camera's.
        let pitch = glam::Quat::from_rotation_x(-10f32.to_radians());
        let mut tilted = standing(0.05, 0.0);
        for joint in tilted.joints.iter_mut() {
            joint.position = pitch * joint.position;
        }
        let mut feet = StandingFeet::default();
        feet.update(&tilted, false);
        let unaware = feet.slope_rad(Side::Left).expect("measured").to_degrees();
        assert!((unaware - 42.0).abs() < 0.1, "{unaware}");
        let up = pitch * Vec3::Y;
        let mut feet = StandingFeet::default();
        feet.stand_on(&FloorPlane {
            timestamp: 0.0,
            plane: [up.x, up.y, up.z, 1.0],
        });
        feet.update(&tilted, false);
        let slope = feet.slope_rad(Side::Left).expect("measured").to_degrees();
        assert!((slope - 32.005).abs() < 0.01, "{slope}");
        // A full reset forgets the stance, not the floor.
        feet.forget();
        assert_eq!(feet.slope_rad(Side::Left), None);
        feet.update(&tilted, false);
        assert_eq!(feet.slope_rad(Side::Left).map(f32::to_degrees), Some(slope));
    }

    #[test]
    fn until_calibrated_the_median_of_the_latest_frames_is_the_slope() {
        let mut feet = StandingFeet::default();
        feet.update(&standing(0.3, 0.0), false);
        for _ in 0..WINDOW {
            feet.update(&standing(0.0, 0.0), false);
        }
        // The one steep frame has left the window.
        assert!(feet.slope_rad(Side::Left).expect("measured").abs() < 1e-6);
        assert!(!feet.is_kept(Side::Left));
    }
}
