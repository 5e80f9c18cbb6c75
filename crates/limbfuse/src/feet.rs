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
//! A foot on the floor (its ankle no higher than it stood: [`StandingFeet::planted`]) is levelled
//! on it outright: the camera's ankle and foot joints wander by several millimetres each, which
//! over a foot's few centimetres rocks it by several degrees while it stands still.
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

use std::collections::VecDeque;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::skeleton::{FloorPlane, JointId, Side, SkeletonFrame, TrackingState};

/// Frames kept per foot, the latest: a second and a half at Kinect's 30 Hz.
const WINDOW: usize = 45;

/// Frames a foot needs before its slope is kept once the body is calibrated: half a second.
const SETTLED: usize = 15;

/// A leg bent more than this at the knee is not standing, degrees.
const STRAIGHT_KNEE_DEG: f32 = 15.0;

/// An ankle at most this far above where it stood is on the floor, m (the camera's wander of it is
/// a few millimetres).
const PLANTED_M: f32 = 0.02;

/// An ankle this far above where it stood is off the floor, m.
const LIFTED_M: f32 = 0.05;

/// One foot as the user stood, kept across a restart ([`StandingFeet::saved`],
/// [`crate::fusion::SavedCalibration::feet`]): the measurement nearest the median of its window,
/// camera space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SavedStance {
    /// The unit direction from the ankle to the camera's foot joint.
    pub toes: Vec3,
    /// Where the ankle stood.
    pub ankle: Vec3,
}

impl SavedStance {
    /// Whether it is one a camera could have measured: finite, `toes` of unit length.
    pub fn is_valid(&self) -> bool {
        self.ankle.is_finite() && self.toes.is_finite() && (self.toes.length() - 1.0).abs() < 1e-3
    }
}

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
    /// The latest ankle-to-foot directions of a standing leg, camera space, oldest first (at
    /// most [`WINDOW`]): kept as directions, so a floor reported later measures them anew.
    toes: VecDeque<Vec3>,
    /// The ankle's position in the same frames, camera space.
    ankles: VecDeque<Vec3>,
    /// Calibrated with enough frames: `toes` no longer change.
    kept: bool,
    /// The window's median slope and ankle height against the floor's up, taken when the window
    /// or the floor changes (not at every read: the whole body reads them every frame).
    medians: Option<(f32, f32)>,
}

impl FootSlopes {
    fn measure(&mut self, up: Vec3) {
        let slope = median(
            self.toes
                .iter()
                .map(|t| (-t.dot(up)).clamp(-1.0, 1.0).asin()),
        );
        let height = median(self.ankles.iter().map(|a| a.dot(up)));
        self.medians = slope.zip(height);
    }
}

impl StandingFeet {
    /// Measures the slopes against the floor the camera reports from now on (a plane the camera
    /// has not found, or one more than 60° from the camera's up, changes nothing).
    pub fn stand_on(&mut self, floor: &FloorPlane) {
        if let Some((up, _)) = floor.up_and_height() {
            self.up = up;
            for foot in &mut self.feet {
                foot.measure(up);
            }
        }
    }

    /// The floor's up the slopes are measured against, camera space (+y until the camera reports
    /// a floor).
    pub fn floor_up(&self) -> Vec3 {
        self.up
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
            if let Some((ankle, toes)) = standing_toes(frame, side) {
                if foot.toes.len() == WINDOW {
                    foot.toes.pop_front();
                    foot.ankles.pop_front();
                }
                foot.toes.push_back(toes);
                foot.ankles.push_back(ankle);
                foot.measure(self.up);
            }
            foot.kept = calibrated && foot.toes.len() >= SETTLED;
        }
    }

    /// The foot's slope as the user stands, radians: how far the camera's ankle-to-foot line
    /// points below the floor's horizontal (positive: toward the floor). `None` before the leg
    /// was seen straight.
    pub fn slope_rad(&self, side: Side) -> Option<f32> {
        self.feet[side as usize].medians.map(|(slope, _)| slope)
    }

    /// How far the ankle stood above the floor, along the floor's up, camera space (the camera's
    /// origin is 0: only differences mean anything), m. `None` before the leg was seen straight.
    pub fn standing_ankle_height_m(&self, side: Side) -> Option<f32> {
        self.feet[side as usize].medians.map(|(_, height)| height)
    }

    /// How planted the foot whose ankle is at `ankle` (camera space) is, 0 to 1: 1 with the ankle
    /// at most 2 cm above where it stood, 0 from 5 cm up (a foot lifted, or on tiptoe), smoothly
    /// between. A planted foot lies on the floor: [`WholeBody::with_standing_feet`] levels it, so
    /// the camera's wander of the ankle and foot joints (several degrees of pitch) does not rock
    /// it. 0 before the leg was seen straight.
    ///
    /// [`WholeBody::with_standing_feet`]: crate::whole_body::WholeBody::with_standing_feet
    pub fn planted(&self, side: Side, ankle: Vec3) -> f32 {
        let Some(standing) = self.standing_ankle_height_m(side) else {
            return 0.0;
        };
        let raised = ankle.dot(self.up) - standing;
        let t = ((raised - PLANTED_M) / (LIFTED_M - PLANTED_M)).clamp(0.0, 1.0);
        if t.is_finite() {
            1.0 - t * t * (3.0 - 2.0 * t)
        } else {
            0.0
        }
    }

    /// The foot's stance to save, once kept: the measured toes nearest the median slope, and
    /// the ankle nearest the median height.
    pub fn saved(&self, side: Side) -> Option<SavedStance> {
        let foot = &self.feet[side as usize];
        let (slope, height) = foot.medians.filter(|_| foot.kept)?;
        let nearest = |values: &VecDeque<Vec3>, of: &dyn Fn(&Vec3) -> f32, median: f32| {
            values
                .iter()
                .min_by(|a, b| (of(a) - median).abs().total_cmp(&(of(b) - median).abs()))
                .copied()
        };
        let up = self.up;
        Some(SavedStance {
            toes: nearest(&foot.toes, &|t| (-t.dot(up)).clamp(-1.0, 1.0).asin(), slope)?,
            ankle: nearest(&foot.ankles, &|a| a.dot(up), height)?,
        })
    }

    /// Takes a saved stance as the foot's, kept (a restart with a saved calibration).
    pub fn restore(&mut self, side: Side, stance: SavedStance) {
        let foot = &mut self.feet[side as usize];
        *foot = FootSlopes {
            toes: VecDeque::from([stance.toes]),
            ankles: VecDeque::from([stance.ankle]),
            kept: true,
            medians: None,
        };
        foot.measure(self.up);
    }

    /// Whether the foot's slope is kept (measured at calibration; it no longer changes).
    pub fn is_kept(&self, side: Side) -> bool {
        self.feet[side as usize].kept
    }
}

/// The median (the upper of the middle two) of at most [`WINDOW`] values, `None` of nothing;
/// sorted on the stack.
fn median(values: impl Iterator<Item = f32>) -> Option<f32> {
    let mut sorted = [0.0f32; WINDOW];
    let mut n = 0;
    for (slot, value) in sorted.iter_mut().zip(values) {
        *slot = value;
        n += 1;
    }
    let sorted = &mut sorted[..n];
    sorted.sort_unstable_by(f32::total_cmp);
    sorted.get(n / 2).copied()
}

/// The ankle and the unit direction from it to the foot joint, in a frame where the leg is
/// straight and its four joints tracked (not inferred: an inferred foot is a guess).
fn standing_toes(frame: &SkeletonFrame, side: Side) -> Option<(Vec3, Vec3)> {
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
    Some((ankle, toes))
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
    fn a_foot_at_its_standing_height_is_planted_and_a_lifted_one_is_not() {
        let mut feet = StandingFeet::default();
        let ankle = standing(0.05, 0.0).joint(JointId::AnkleLeft).position;
        assert_eq!(
            feet.planted(Side::Left, ankle),
            0.0,
            "not seen standing yet"
        );
        feet.update(&standing(0.05, 0.0), false);
        let up = |m: f32| ankle + Vec3::Y * m;
        assert_eq!(feet.planted(Side::Left, up(0.0)), 1.0);
        assert_eq!(feet.planted(Side::Left, up(-0.03)), 1.0);
        assert_eq!(feet.planted(Side::Left, up(0.02)), 1.0);
        assert!((feet.planted(Side::Left, up(0.035)) - 0.5).abs() < 1e-4);
        assert_eq!(feet.planted(Side::Left, up(0.05)), 0.0);
        assert_eq!(feet.planted(Side::Left, Vec3::NAN), 0.0);
    }

    #[test]
    fn a_kept_stance_is_saved_and_restores_as_kept() {
        let mut feet = StandingFeet::default();
        feet.update(&standing(0.05, 0.0), false);
        assert_eq!(feet.saved(Side::Left), None, "not kept yet");
        for _ in 0..SETTLED {
            feet.update(&standing(0.05, 0.0), true);
        }
        let stance = feet.saved(Side::Left).expect("kept");
        assert!(stance.is_valid());
        let mut restored = StandingFeet::default();
        restored.restore(Side::Left, stance);
        assert!(restored.is_kept(Side::Left) && !restored.is_kept(Side::Right));
        assert_eq!(restored.slope_rad(Side::Left), feet.slope_rad(Side::Left));
        let ankle = standing(0.05, 0.0).joint(JointId::AnkleLeft).position;
        assert_eq!(restored.planted(Side::Left, ankle), 1.0);
        let bad = SavedStance {
            toes: Vec3::new(0.0, 2.0, 0.0),
            ..stance
        };
        assert!(!bad.is_valid());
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
        // Told of the floor only after the slope was kept: the kept stance is measured anew.
        let mut late = StandingFeet::default();
        for _ in 0..SETTLED {
            late.update(&tilted, true);
        }
        assert!(late.is_kept(Side::Left));
        late.stand_on(&FloorPlane {
            timestamp: 0.0,
            plane: [up.x, up.y, up.z, 1.0],
        });
        let late_slope = late.slope_rad(Side::Left).expect("kept").to_degrees();
        assert!((late_slope - 32.005).abs() < 0.01, "{late_slope}");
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
