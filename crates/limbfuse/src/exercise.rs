//! Rehab exercises: joint angles, a repetition counter, trunk-lean compensation and the session's
//! record, for exercises defined as data ([`ExerciseConfig`], written in RON by users; see
//! `limbfuse_io::exercise` for files and reports).
//!
//! Angles are measured in the body's own frame, built from the trunk: *up* from the hip centre to
//! the shoulder centre, *lateral* from the left to the right shoulder, *forward* = up × lateral.
//!
//! - **shoulder abduction**: the upper arm's angle from the trunk's down axis in the frontal
//!   plane (down and lateral), 0° arm at the side, 90° horizontal to the side, 180° overhead;
//! - **shoulder flexion**: the same in the sagittal plane (down and forward), 90° arm horizontal
//!   in front (each projection is undefined for an arm pointing straight out of its plane);
//! - **elbow flexion**: the angle between upper arm and forearm, 0° straight;
//! - **trunk lean**: the trunk's up axis from vertical (camera +y), the compensation a patient
//!   makes when the shoulder cannot reach (assumes a level camera, as the Kinect SDK's space is
//!   unless its floor plane says otherwise).
//!
//! ```
//! use limbfuse::exercise::{AngleKind, ExerciseConfig, Posture, RepetitionCounter};
//! use limbfuse::glam::Vec3;
//! use limbfuse::Side;
//!
//! let exercise = ExerciseConfig {
//!     angle: AngleKind::ShoulderAbduction,
//!     side: Side::Right,
//!     start_deg: 20.0,
//!     target_deg: 80.0,
//!     hold_s: 0.5,
//!     ..ExerciseConfig::default()
//! };
//! let mut counter = RepetitionCounter::new(exercise);
//! // Right arm down, raised to the side for a second, down again.
//! for i in 0..300 {
//!     let t = i as f64 / 100.0;
//!     let raised = (1.0..2.0).contains(&t);
//!     let arm = if raised { Vec3::new(0.3, 0.0, 0.0) } else { Vec3::new(0.0, -0.3, 0.0) };
//!     let posture = Posture::upright_with_right_arm(arm);
//!     counter.update(t, &posture);
//! }
//! assert_eq!(counter.repetitions().len(), 1);
//! assert!(counter.repetitions()[0].peak_deg > 85.0);
//! ```

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::skeleton::{JointId, Side, SkeletonFrame};

/// The joint angle an exercise tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AngleKind {
    /// Upper arm from the trunk in the frontal plane.
    ShoulderAbduction,
    /// Upper arm from the trunk in the sagittal plane.
    ShoulderFlexion,
    /// Forearm from the upper arm.
    ElbowFlexion,
}

/// One exercise, as a user writes it (`assets/exercises/*.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExerciseConfig {
    /// What the patient sees.
    pub name: String,
    /// The joint angle tracked.
    pub angle: AngleKind,
    /// The arm exercised.
    pub side: Side,
    /// At or below this angle the arm is at rest, degrees: a repetition starts and ends here.
    pub start_deg: f32,
    /// At or above this angle the target is reached, degrees.
    pub target_deg: f32,
    /// How long the target must be held, s.
    pub hold_s: f64,
    /// Repetitions in the set.
    pub repetitions: u32,
    /// Trunk lean beyond this is compensation, degrees.
    pub max_trunk_lean_deg: f32,
}

impl Default for ExerciseConfig {
    fn default() -> Self {
        ExerciseConfig {
            name: "Shoulder abduction".to_string(),
            angle: AngleKind::ShoulderAbduction,
            side: Side::Right,
            start_deg: 20.0,
            target_deg: 90.0,
            hold_s: 1.0,
            repetitions: 10,
            max_trunk_lean_deg: 10.0,
        }
    }
}

impl ExerciseConfig {
    /// Checks every value against its range.
    ///
    /// # Errors
    ///
    /// The first value out of range, named by its field (`"target_deg"`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field: &str, reason| {
            Err(ConfigError {
                field: field.to_string(),
                reason,
            })
        };
        if !(0.0..=180.0).contains(&self.start_deg) {
            return err("start_deg", "must be between 0 and 180 degrees");
        }
        if !(self.target_deg > self.start_deg && self.target_deg <= 180.0) {
            return err(
                "target_deg",
                "must be above start_deg and at most 180 degrees",
            );
        }
        if !(self.hold_s >= 0.0 && self.hold_s <= 600.0) {
            return err("hold_s", "must be between 0 and 600 s");
        }
        if self.repetitions == 0 || self.repetitions > 1000 {
            return err("repetitions", "must be between 1 and 1000");
        }
        if !(self.max_trunk_lean_deg > 0.0 && self.max_trunk_lean_deg <= 90.0) {
            return err(
                "max_trunk_lean_deg",
                "must be above 0 and at most 90 degrees",
            );
        }
        Ok(())
    }
}

/// The joints an exercise reads, camera space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// Shoulder centre (Kinect's `ShoulderCenter`).
    pub shoulder_centre: Vec3,
    /// Hip centre (Kinect's `HipCenter`).
    pub hip_centre: Vec3,
    /// Shoulder, elbow and wrist of the left arm.
    pub left: [Vec3; 3],
    /// Shoulder, elbow and wrist of the right arm.
    pub right: [Vec3; 3],
}

impl Posture {
    /// The joints of a skeleton frame.
    pub fn from_frame(frame: &SkeletonFrame) -> Posture {
        let p = |id| frame.joint(id).position;
        let arm = |side| {
            [
                p(JointId::shoulder(side)),
                p(JointId::elbow(side)),
                p(JointId::wrist(side)),
            ]
        };
        Posture {
            shoulder_centre: p(JointId::ShoulderCenter),
            hip_centre: p(JointId::HipCenter),
            left: arm(Side::Left),
            right: arm(Side::Right),
        }
    }

    /// An upright user facing the camera 2 m away, left arm down, right upper arm along
    /// `upper_arm` (camera space) and the forearm straight on. For examples and tests.
    pub fn upright_with_right_arm(upper_arm: Vec3) -> Posture {
        let centre = Vec3::new(0.0, 0.5, 2.0);
        let (left, right) = (centre - Vec3::X * 0.18, centre + Vec3::X * 0.18);
        let down = Vec3::new(0.0, -0.3, 0.0);
        Posture {
            shoulder_centre: centre,
            hip_centre: Vec3::new(0.0, 0.0, 2.0),
            left: [left, left + down, left + 2.0 * down],
            right: [right, right + upper_arm, right + 2.0 * upper_arm],
        }
    }

    fn arm(&self, side: Side) -> [Vec3; 3] {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }

    /// The trunk's (up, lateral, forward) axes, or `None` for a degenerate skeleton.
    fn trunk(&self) -> Option<(Vec3, Vec3, Vec3)> {
        let up = (self.shoulder_centre - self.hip_centre).try_normalize()?;
        let across = self.right[0] - self.left[0];
        let lateral = (across - up * across.dot(up)).try_normalize()?;
        Some((up, lateral, up.cross(lateral)))
    }

    /// The tracked angle, degrees; `None` when the joints do not define it.
    pub fn angle_deg(&self, kind: AngleKind, side: Side) -> Option<f32> {
        let [shoulder, elbow, wrist] = self.arm(side);
        let upper = (elbow - shoulder).try_normalize()?;
        let angle = match kind {
            AngleKind::ElbowFlexion => {
                let fore = (wrist - elbow).try_normalize()?;
                upper.angle_between(fore)
            }
            AngleKind::ShoulderAbduction | AngleKind::ShoulderFlexion => {
                let (up, lateral, forward) = self.trunk()?;
                // Outward is +lateral for the right arm, −lateral for the left.
                let outward = match side {
                    Side::Right => lateral,
                    Side::Left => -lateral,
                };
                let across = if kind == AngleKind::ShoulderAbduction {
                    outward
                } else {
                    forward
                };
                upper.dot(across).atan2(-upper.dot(up)).abs()
            }
        };
        angle.is_finite().then(|| angle.to_degrees())
    }

    /// The trunk's lean from vertical, degrees.
    pub fn trunk_lean_deg(&self) -> Option<f32> {
        let up = (self.shoulder_centre - self.hip_centre).try_normalize()?;
        Some(up.angle_between(Vec3::Y).to_degrees())
    }
}

/// Where a repetition stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// At or below the start angle.
    Rest,
    /// On the way up (or back down without having held the target).
    Moving,
    /// At the target, the hold timer running.
    Holding,
    /// Held long enough; waiting for the arm to come back to rest.
    Returning,
}

/// One completed attempt: up from rest and back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Repetition {
    /// 1-based, over counted repetitions; 0 for an attempt that did not count.
    pub number: u32,
    /// When the arm left rest, s.
    pub start_s: f64,
    /// When it was back at rest, s.
    pub end_s: f64,
    /// The highest angle reached, degrees.
    pub peak_deg: f32,
    /// The longest time at or above the target, s.
    pub held_s: f64,
    /// The largest trunk lean during it, degrees.
    pub max_trunk_lean_deg: f32,
    /// Whether it counted: target reached and held.
    pub counted: bool,
    /// Whether the trunk leaned beyond the allowed angle.
    pub compensated: bool,
}

/// What [`RepetitionCounter::update`] reports for one posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExerciseState {
    /// The tracked angle now, degrees (the last valid one when this posture had none).
    pub angle_deg: f32,
    /// The trunk's lean now, degrees.
    pub trunk_lean_deg: f32,
    /// Where the repetition stands.
    pub phase: Phase,
    /// The trunk leans beyond the allowed angle right now.
    pub compensating: bool,
    /// Repetitions counted so far.
    pub counted: u32,
    /// An attempt that ended with this posture.
    pub finished: Option<Repetition>,
}

/// Counts an exercise's repetitions from a stream of postures.
///
/// A repetition starts when the angle rises above `start_deg`, counts once it has stayed at or
/// above `target_deg` for `hold_s`, and ends when the angle is back at or below `start_deg`. A
/// 3° hysteresis on both thresholds keeps a jittering joint from flickering between phases. The
/// set starts the first time the arm is at rest: an arm already raised when counting begins (the
/// T-pose held for calibration) is not a repetition.
#[derive(Debug, Clone)]
pub struct RepetitionCounter {
    config: ExerciseConfig,
    phase: Phase,
    current: Option<Repetition>,
    target_since: Option<f64>,
    angle_deg: f32,
    trunk_lean_deg: f32,
    range_deg: Option<(f32, f32)>,
    repetitions: Vec<Repetition>,
    counted: u32,
    samples: Vec<(f64, f32)>,
    /// Whether the arm has been at rest since the counter started: a set starts from rest, so a
    /// raised arm seen first (a T-pose held for calibration, say) is no repetition.
    rested: bool,
}

impl RepetitionCounter {
    /// Hysteresis on the start and target thresholds, degrees.
    pub const HYSTERESIS_DEG: f32 = 3.0;

    /// A counter for one exercise, at rest.
    pub fn new(config: ExerciseConfig) -> RepetitionCounter {
        RepetitionCounter {
            config,
            phase: Phase::Rest,
            current: None,
            target_since: None,
            angle_deg: 0.0,
            trunk_lean_deg: 0.0,
            range_deg: None,
            repetitions: Vec::new(),
            counted: 0,
            samples: Vec::new(),
            rested: false,
        }
    }

    /// The exercise.
    pub fn config(&self) -> &ExerciseConfig {
        &self.config
    }

    /// Takes the posture at session time `t`.
    pub fn update(&mut self, t: f64, posture: &Posture) -> ExerciseState {
        let config = &self.config;
        let measured = posture.angle_deg(config.angle, config.side);
        if let Some(angle) = measured {
            self.angle_deg = angle;
            self.rested |= angle <= config.start_deg;
            // The set, its plot and its range of motion start at the first rest.
            if self.rested {
                self.samples.push((t, angle));
                self.range_deg = Some(match self.range_deg {
                    Some((lo, hi)) => (lo.min(angle), hi.max(angle)),
                    None => (angle, angle),
                });
            }
        }
        if let Some(lean) = posture.trunk_lean_deg() {
            self.trunk_lean_deg = lean;
        }
        let compensating = self.trunk_lean_deg > config.max_trunk_lean_deg;
        let mut finished = None;
        if measured.is_some() && self.rested {
            finished = self.step(t, compensating);
        }
        ExerciseState {
            angle_deg: self.angle_deg,
            trunk_lean_deg: self.trunk_lean_deg,
            phase: self.phase,
            compensating,
            counted: self.counted,
            finished,
        }
    }

    fn step(&mut self, t: f64, compensating: bool) -> Option<Repetition> {
        let (angle, h) = (self.angle_deg, Self::HYSTERESIS_DEG);
        let (start, target, hold) = (
            self.config.start_deg,
            self.config.target_deg,
            self.config.hold_s,
        );
        if self.phase == Phase::Rest {
            if angle <= start + h {
                return None;
            }
            self.phase = Phase::Moving;
            self.current = Some(Repetition {
                number: 0,
                start_s: t,
                end_s: t,
                peak_deg: angle,
                held_s: 0.0,
                max_trunk_lean_deg: self.trunk_lean_deg,
                counted: false,
                compensated: false,
            });
        }
        let current = self.current.as_mut()?;
        current.peak_deg = current.peak_deg.max(angle);
        current.max_trunk_lean_deg = current.max_trunk_lean_deg.max(self.trunk_lean_deg);
        current.compensated |= compensating;
        let at_target = match self.target_since {
            Some(_) => angle >= target - h,
            None => angle >= target,
        };
        if at_target {
            let since = *self.target_since.get_or_insert(t);
            current.held_s = current.held_s.max(t - since);
            if self.phase == Phase::Moving {
                self.phase = Phase::Holding;
            }
            if self.phase == Phase::Holding && current.held_s >= hold {
                self.phase = Phase::Returning;
            }
        } else {
            self.target_since = None;
            if self.phase == Phase::Holding {
                self.phase = Phase::Moving;
            }
        }
        if angle > start {
            return None;
        }
        // Back at rest: the attempt ends.
        let mut done = self.current.take()?;
        done.end_s = t;
        done.counted = self.phase == Phase::Returning;
        if done.counted {
            self.counted += 1;
            done.number = self.counted;
        }
        self.phase = Phase::Rest;
        self.target_since = None;
        self.repetitions.push(done);
        Some(done)
    }

    /// Every attempt so far, counted or not.
    pub fn repetitions(&self) -> &[Repetition] {
        &self.repetitions
    }

    /// Whether the set is done.
    pub fn is_complete(&self) -> bool {
        self.counted >= self.config.repetitions
    }

    /// The lowest and highest angle seen, degrees.
    pub fn range_of_motion_deg(&self) -> Option<(f32, f32)> {
        self.range_deg
    }

    /// The session so far: the exercise, each attempt and the angle over time.
    pub fn report(&self) -> ExerciseReport {
        ExerciseReport {
            exercise: self.config.clone(),
            repetitions: self.repetitions.clone(),
            angle_deg: self.samples.clone(),
            range_of_motion_deg: self.range_deg,
        }
    }
}

/// A session's record of one exercise, for the report files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExerciseReport {
    /// The exercise.
    pub exercise: ExerciseConfig,
    /// Every attempt, counted or not.
    pub repetitions: Vec<Repetition>,
    /// `(session time s, angle degrees)` at every posture that had the angle.
    pub angle_deg: Vec<(f64, f32)>,
    /// The lowest and highest angle seen, degrees.
    pub range_of_motion_deg: Option<(f32, f32)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm_at(angle_deg: f32, kind: AngleKind) -> Posture {
        let a = angle_deg.to_radians();
        // Down is −y; outward (right arm) is +x; forward (toward the camera) is −z.
        let dir = match kind {
            AngleKind::ShoulderAbduction => Vec3::new(a.sin(), -a.cos(), 0.0),
            _ => Vec3::new(0.0, -a.cos(), -a.sin()),
        };
        Posture::upright_with_right_arm(dir * 0.3)
    }

    #[test]
    fn angles_by_hand() {
        for deg in [0.0f32, 30.0, 90.0, 150.0] {
            let p = arm_at(deg, AngleKind::ShoulderAbduction);
            let a = p
                .angle_deg(AngleKind::ShoulderAbduction, Side::Right)
                .unwrap();
            assert!((a - deg).abs() < 0.01, "abduction {deg}: {a}");
            let p = arm_at(deg, AngleKind::ShoulderFlexion);
            let f = p
                .angle_deg(AngleKind::ShoulderFlexion, Side::Right)
                .unwrap();
            assert!((f - deg).abs() < 0.01, "flexion {deg}: {f}");
        }
        // Flexing forward is not abduction (the projection is undefined at exactly 90°, so 45°),
        // and the left arm (down) reads 0.
        let p = arm_at(45.0, AngleKind::ShoulderFlexion);
        assert!(
            p.angle_deg(AngleKind::ShoulderAbduction, Side::Right)
                .unwrap()
                < 0.01
        );
        assert!(
            p.angle_deg(AngleKind::ShoulderAbduction, Side::Left)
                .unwrap()
                < 0.01
        );
        // Elbow: straight arm 0°, a right angle 90°.
        let mut p = Posture::upright_with_right_arm(Vec3::new(0.3, 0.0, 0.0));
        assert!(p.angle_deg(AngleKind::ElbowFlexion, Side::Right).unwrap() < 0.01);
        p.right[2] = p.right[1] + Vec3::new(0.0, 0.25, 0.0);
        let e = p.angle_deg(AngleKind::ElbowFlexion, Side::Right).unwrap();
        assert!((e - 90.0).abs() < 0.01);
    }

    #[test]
    fn trunk_lean_and_degenerate_skeletons() {
        let mut p = Posture::upright_with_right_arm(Vec3::new(0.0, -0.3, 0.0));
        assert!(p.trunk_lean_deg().unwrap() < 0.01);
        p.shoulder_centre += Vec3::new(0.5f32.tan() * 0.5, 0.0, 0.0);
        assert!((p.trunk_lean_deg().unwrap() - 0.5f32.to_degrees()).abs() < 0.01);
        let nothing = Posture {
            shoulder_centre: Vec3::ZERO,
            hip_centre: Vec3::ZERO,
            left: [Vec3::ZERO; 3],
            right: [Vec3::ZERO; 3],
        };
        assert!(nothing.trunk_lean_deg().is_none());
        assert!(
            nothing
                .angle_deg(AngleKind::ShoulderAbduction, Side::Left)
                .is_none()
        );
    }

    fn run(config: ExerciseConfig, profile: impl Fn(f64) -> (f32, f32)) -> RepetitionCounter {
        let mut counter = RepetitionCounter::new(config);
        for i in 0..2000 {
            let t = f64::from(i) / 100.0;
            let (angle, lean) = profile(t);
            let mut p = arm_at(angle, AngleKind::ShoulderAbduction);
            p.shoulder_centre.x += lean.to_radians().tan() * 0.5;
            counter.update(t, &p);
        }
        counter
    }

    #[test]
    fn counts_held_repetitions_only() {
        let config = ExerciseConfig {
            target_deg: 80.0,
            hold_s: 1.0,
            repetitions: 2,
            ..ExerciseConfig::default()
        };
        // Three raises to 90°: held 2 s, held 0.5 s (too short), held 1.5 s.
        let counter = run(config, |t| {
            let up =
                (1.0..3.0).contains(&t) || (6.0..6.5).contains(&t) || (10.0..11.5).contains(&t);
            (if up { 90.0 } else { 5.0 }, 0.0)
        });
        let reps = counter.repetitions();
        assert_eq!(reps.len(), 3);
        assert_eq!(
            reps.iter()
                .map(|r| (r.counted, r.number))
                .collect::<Vec<_>>(),
            vec![(true, 1), (false, 0), (true, 2)]
        );
        assert!((reps[0].held_s - 1.99).abs() < 0.02, "{}", reps[0].held_s);
        assert!((reps[0].start_s - 1.0).abs() < 0.02 && (reps[0].end_s - 3.0).abs() < 0.02);
        assert!(counter.is_complete());
        assert_eq!(
            counter.range_of_motion_deg().map(|r| r.1.round()),
            Some(90.0)
        );
    }

    #[test]
    fn an_arm_raised_before_the_first_rest_is_no_repetition() {
        // The calibration T-pose for 3 s, down, then one held raise to 80°.
        let config = ExerciseConfig {
            target_deg: 70.0,
            ..ExerciseConfig::default()
        };
        let counter = run(config, |t| {
            let angle = match t {
                t if t < 3.0 => 90.0,
                t if (5.0..7.0).contains(&t) => 80.0,
                _ => 5.0,
            };
            (angle, 0.0)
        });
        let reps = counter.repetitions();
        assert_eq!(reps.len(), 1, "{reps:?}");
        assert!(reps[0].counted && (reps[0].start_s - 5.0).abs() < 0.02);
        // Nor is it in the range of motion or the plot.
        assert_eq!(
            counter.range_of_motion_deg().map(|r| r.1.round()),
            Some(80.0)
        );
    }

    #[test]
    fn jitter_at_a_threshold_does_not_count_twice() {
        // Hovering around the target with ±2° noise, then down: one repetition.
        let counter = run(
            ExerciseConfig {
                hold_s: 2.0,
                ..ExerciseConfig::default()
            },
            |t| {
                if (1.0..5.0).contains(&t) {
                    (90.0 + 2.0 * (t as f32 * 37.0).sin(), 0.0)
                } else {
                    (5.0, 0.0)
                }
            },
        );
        assert_eq!(counter.repetitions().len(), 1);
        assert!(counter.repetitions()[0].counted);
    }

    #[test]
    fn leaning_is_compensation() {
        let counter = run(ExerciseConfig::default(), |t| {
            if (1.0..4.0).contains(&t) {
                (95.0, 15.0)
            } else {
                (5.0, 0.0)
            }
        });
        let rep = counter.repetitions()[0];
        assert!(rep.counted && rep.compensated);
        assert!((rep.max_trunk_lean_deg - 15.0).abs() < 0.1);
    }

    #[test]
    fn every_field_is_range_checked() {
        assert!(ExerciseConfig::default().validate().is_ok());
        let cases = [
            (
                ExerciseConfig {
                    target_deg: 10.0,
                    ..ExerciseConfig::default()
                },
                "target_deg",
            ),
            (
                ExerciseConfig {
                    start_deg: f32::NAN,
                    ..ExerciseConfig::default()
                },
                "start_deg",
            ),
            (
                ExerciseConfig {
                    hold_s: -1.0,
                    ..ExerciseConfig::default()
                },
                "hold_s",
            ),
            (
                ExerciseConfig {
                    repetitions: 0,
                    ..ExerciseConfig::default()
                },
                "repetitions",
            ),
            (
                ExerciseConfig {
                    max_trunk_lean_deg: 0.0,
                    ..ExerciseConfig::default()
                },
                "max_trunk_lean_deg",
            ),
        ];
        for (config, field) in cases {
            assert_eq!(config.validate().unwrap_err().field, field);
        }
    }
}
