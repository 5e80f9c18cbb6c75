//! The paper's test protocol [§4.3, fig. 10]: four upper-limb moves, each starting in T-pose and
//! ending in a final pose, each repeated five times.
//!
//! Timing (every value a field of [`ProtocolTiming`]):
//!
//! | phase | default |
//! | --- | --- |
//! | calibration hold in T-pose at the start (the user's calibration) | 3.0 s |
//! | each repetition: hold in T-pose | 1.0 s |
//! | then a minimum-jerk transition to the final pose | 1.5 s |
//! | hold the final pose | 1.5 s |
//! | minimum-jerk transition back to T-pose | 1.5 s |
//! | hold in T-pose after the last repetition | 1.0 s |
//!
//! so one repetition (a *sequence*, the unit the paper averages) lasts 5.5 s and the 20 sequences
//! with the holds 114 s.
//!
//! With [`ProtocolTiming::mounting_raise_s`] set, the user also drops the arms to the sides and
//! raises them back after the calibration (the movement a mounting calibration needs), and every
//! sequence starts that much later.
//!
//! With [`CalibrationPose::Down`] the user calibrates with the arms hanging still at the sides
//! for the whole calibration hold, then raises them into T-pose with a minimum-jerk transition
//! of `calibration_rise_s` (default 1.5 s) before the first sequence. The rise is added, not
//! carved out of the hold: the hold stays as long as a calibration needs, every sequence starts
//! `calibration_rise_s` later (the session lasts 115.5 s) and the 20 sequences are the same moves
//! with the same timing relative to their start. The moves, in order:
//!
//! 1. [`Move::ArmsForward`]: both arms swing horizontally to point at the camera.
//! 2. [`Move::ArmsDown`]: both arms drop to the sides.
//! 3. [`Move::ElbowsBentRoll`]: upper arms stay horizontal and rotate outward 90° about their axis,
//!    elbows bend 90° so the forearms point up, and the forearms roll 60° about their axis (a roll
//!    only the IMU can see).
//! 4. [`Move::ForearmsCrossed`]: upper arms forward and down, elbows bent, forearms crossed before
//!    the chest.

use glam::{DQuat, DVec3};

/// One of the four test moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Move {
    /// Arms forward, pointing at the camera.
    ArmsForward,
    /// Arms down to the sides.
    ArmsDown,
    /// Elbows bent 90° with forearms up, and a forearm roll.
    ElbowsBentRoll,
    /// Forearms crossed before the chest.
    ForearmsCrossed,
}

impl Move {
    /// The four moves in the protocol's order.
    pub const ALL: [Move; 4] = [
        Move::ArmsForward,
        Move::ArmsDown,
        Move::ElbowsBentRoll,
        Move::ForearmsCrossed,
    ];

    /// A short name, e.g. `"arms_forward"`.
    pub fn name(self) -> &'static str {
        match self {
            Move::ArmsForward => "arms_forward",
            Move::ArmsDown => "arms_down",
            Move::ElbowsBentRoll => "elbows_bent_roll",
            Move::ForearmsCrossed => "forearms_crossed",
        }
    }
}

/// Where the arms are while the user holds still for calibration at the start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CalibrationPose {
    /// Arms straight out to the sides, as the paper's subjects calibrate (the default).
    #[default]
    Tpose,
    /// Arms hanging still at the sides, then raised into T-pose before the first sequence (see
    /// the module docs): what a user who skips the T-pose instruction does.
    Down,
}

impl CalibrationPose {
    /// The name the CLI spells, `"tpose"` or `"down"`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationPose::Tpose => "tpose",
            CalibrationPose::Down => "down",
        }
    }
}

/// Durations of the protocol's phases, in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolTiming {
    /// Held still at the start, for calibration (in T-pose unless `calibration_pose` says
    /// otherwise).
    pub calibration_hold_s: f64,
    /// The arms' pose during the calibration hold.
    pub calibration_pose: CalibrationPose,
    /// With [`CalibrationPose::Down`]: the minimum-jerk rise from arms down to T-pose after the
    /// hold (unused in T-pose).
    pub calibration_rise_s: f64,
    /// The mounting movement after the calibration hold (and the rise), s: the arms drop to the
    /// sides and rise back to T-pose, each half minimum-jerk, so that IMUs worn any way round
    /// are found ([`limbfuse::mounting`]). 0 (the default): none.
    pub mounting_raise_s: f64,
    /// T-pose held at the start of each repetition.
    pub tpose_hold_s: f64,
    /// Each transition, T-pose to final pose and back.
    pub transition_s: f64,
    /// Final pose held.
    pub final_hold_s: f64,
    /// T-pose held after the last repetition.
    pub end_hold_s: f64,
    /// Repetitions of each move (the paper: 5).
    pub repetitions: usize,
}

impl Default for ProtocolTiming {
    fn default() -> Self {
        ProtocolTiming {
            calibration_hold_s: 3.0,
            calibration_pose: CalibrationPose::Tpose,
            calibration_rise_s: 1.5,
            mounting_raise_s: 0.0,
            tpose_hold_s: 1.0,
            transition_s: 1.5,
            final_hold_s: 1.5,
            end_hold_s: 1.0,
            repetitions: 5,
        }
    }
}

impl ProtocolTiming {
    /// When the first sequence starts: after the calibration hold and, arms down, the rise.
    pub fn first_sequence_s(&self) -> f64 {
        self.mounting_raise_start_s() + self.mounting_raise_s.max(0.0)
    }

    /// When the mounting movement starts: after the calibration hold and, arms down, the rise.
    fn mounting_raise_start_s(&self) -> f64 {
        match self.calibration_pose {
            CalibrationPose::Tpose => self.calibration_hold_s,
            CalibrationPose::Down => self.calibration_hold_s + self.calibration_rise_s,
        }
    }
}

/// One repetition of one move: the unit over which the paper's errors are averaged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sequence {
    /// The move.
    pub movement: Move,
    /// 0-based repetition of this move.
    pub repetition: usize,
    /// Start time, s.
    pub start_s: f64,
    /// End time, s.
    pub end_s: f64,
}

/// The whole protocol: its sequences in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// The timing it was built with.
    pub timing: ProtocolTiming,
    /// The 4 × repetitions sequences, in order.
    pub sequences: Vec<Sequence>,
    /// Total duration, s.
    pub duration_s: f64,
}

impl Protocol {
    /// The paper's protocol with this timing.
    pub fn paper(timing: ProtocolTiming) -> Protocol {
        Protocol::in_order(timing, Move::ALL)
    }

    /// The paper's protocol with this timing and the four moves in another order (each still
    /// repeated `timing.repetitions` times before the next): what a second user in the same
    /// session plays ([`crate::scene::SecondUser`]), so that the two do not move alike.
    pub fn in_order(timing: ProtocolTiming, order: [Move; 4]) -> Protocol {
        let length = timing.tpose_hold_s + 2.0 * timing.transition_s + timing.final_hold_s;
        let mut t = timing.first_sequence_s();
        let mut sequences = Vec::new();
        for movement in order {
            for repetition in 0..timing.repetitions {
                sequences.push(Sequence {
                    movement,
                    repetition,
                    start_s: t,
                    end_s: t + length,
                });
                t += length;
            }
        }
        Protocol {
            timing,
            sequences,
            duration_s: t + timing.end_hold_s,
        }
    }

    /// The index of the sequence under way at `t`, if any.
    pub fn sequence_at(&self, t: f64) -> Option<usize> {
        self.sequences
            .iter()
            .position(|s| t >= s.start_s && t < s.end_s)
    }

    /// The rotations of the upper arm and forearm of one arm at `t`, relative to T-pose, in the
    /// body frame (see [`crate::body`]). `lateral` is +1 for the left arm, −1 for the right.
    pub fn arm_rotations(&self, t: f64, lateral: f64) -> (DQuat, DQuat) {
        let Some(index) = self.sequence_at(t) else {
            return self.before_first_sequence(t, lateral);
        };
        let seq = &self.sequences[index];
        let timing = &self.timing;
        let local = t - seq.start_s;
        let go = timing.tpose_hold_s;
        let hold = go + timing.transition_s;
        let back = hold + timing.final_hold_s;
        let progress = if local < go {
            0.0
        } else if local < hold {
            minimum_jerk((local - go) / timing.transition_s)
        } else if local < back {
            1.0
        } else {
            1.0 - minimum_jerk((local - back) / timing.transition_s)
        };
        let (upper, fore) = final_pose(seq.movement, lateral);
        (
            DQuat::IDENTITY.slerp(upper, progress),
            DQuat::IDENTITY.slerp(fore, progress),
        )
    }

    /// The arms outside every sequence: T-pose, except arms down during a
    /// [`CalibrationPose::Down`] hold and the rise that follows it.
    fn before_first_sequence(&self, t: f64, lateral: f64) -> (DQuat, DQuat) {
        let timing = &self.timing;
        let (upper, fore) = final_pose(Move::ArmsDown, lateral);
        let raise_start = timing.mounting_raise_start_s();
        if t >= raise_start {
            // The mounting movement: down and back up, or T-pose after it.
            let half = timing.mounting_raise_s / 2.0;
            let down = if half <= 0.0 || t >= raise_start + 2.0 * half {
                0.0
            } else if t < raise_start + half {
                minimum_jerk((t - raise_start) / half)
            } else {
                1.0 - minimum_jerk((t - raise_start - half) / half)
            };
            return (
                DQuat::IDENTITY.slerp(upper, down),
                DQuat::IDENTITY.slerp(fore, down),
            );
        }
        if timing.calibration_pose == CalibrationPose::Tpose {
            return (DQuat::IDENTITY, DQuat::IDENTITY);
        }
        let rise = if t < timing.calibration_hold_s {
            0.0
        } else {
            minimum_jerk((t - timing.calibration_hold_s) / timing.calibration_rise_s.max(1e-9))
        };
        (
            upper.slerp(DQuat::IDENTITY, rise),
            fore.slerp(DQuat::IDENTITY, rise),
        )
    }
}

/// The minimum-jerk profile `10τ³ − 15τ⁴ + 6τ⁵` on [0, 1].
pub fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Rotations (relative to T-pose, body frame) of the upper arm and forearm in a move's final pose.
///
/// Body frame axes: x = the user's left, y = up, z = the user's forward. In T-pose the left arm's
/// bone axis is +x and the right arm's −x.
pub fn final_pose(movement: Move, lateral: f64) -> (DQuat, DQuat) {
    let bone = DVec3::X * lateral;
    let (up, forward) = (DVec3::Y, DVec3::Z);
    match movement {
        Move::ArmsForward => {
            let q = DQuat::from_rotation_arc(bone, forward);
            (q, q)
        }
        Move::ArmsDown => {
            let q = DQuat::from_rotation_arc(bone, -up);
            (q, q)
        }
        Move::ElbowsBentRoll => {
            // External rotation of the upper arm: its forward-facing side turns up.
            let upper = DQuat::from_axis_angle(bone, lateral * -std::f64::consts::FRAC_PI_2);
            let swing = DQuat::from_rotation_arc(bone, up);
            let roll = DQuat::from_axis_angle(bone, lateral * 60f64.to_radians());
            (upper, swing * roll)
        }
        Move::ForearmsCrossed => {
            let upper_dir = DVec3::new(0.05 * lateral, -0.7, 0.7).normalize();
            let upper = DQuat::from_rotation_arc(bone, upper_dir);
            // The left forearm crosses above the right.
            let fore_dir = DVec3::new(-lateral, 0.05 + 0.08 * lateral, 0.15).normalize();
            let fore = DQuat::from_rotation_arc(upper_dir, fore_dir) * upper;
            (upper, fore)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twenty_sequences_of_five_and_a_half_seconds() {
        let p = Protocol::paper(ProtocolTiming::default());
        assert_eq!(p.sequences.len(), 20);
        assert!((p.duration_s - 114.0).abs() < 1e-9);
        assert_eq!(p.sequence_at(1.0), None);
        assert_eq!(p.sequence_at(3.0), Some(0));
        assert_eq!(p.sequences[5].movement, Move::ArmsDown);
        assert!((p.sequences[19].end_s - 113.0).abs() < 1e-9);
    }

    #[test]
    fn each_sequence_starts_and_ends_in_t_pose_and_reaches_its_final_pose() {
        let p = Protocol::paper(ProtocolTiming::default());
        for s in &p.sequences {
            for side in [1.0, -1.0] {
                let (u, f) = p.arm_rotations(s.start_s + 0.5, side);
                assert!(
                    u.angle_between(DQuat::IDENTITY) < 1e-6
                        && f.angle_between(DQuat::IDENTITY) < 1e-6
                );
                let (u, f) = p.arm_rotations(s.start_s + 3.2, side);
                let (eu, ef) = final_pose(s.movement, side);
                assert!(u.angle_between(eu) < 1e-6 && f.angle_between(ef) < 1e-6);
                let (u, _) = p.arm_rotations(s.end_s - 1e-6, side);
                assert!(u.angle_between(DQuat::IDENTITY) < 1e-6);
            }
        }
    }

    #[test]
    fn final_poses_point_where_the_protocol_says() {
        let bone = |q: DQuat, side: f64| q * (DVec3::X * side);
        for side in [1.0, -1.0] {
            let (u, f) = final_pose(Move::ArmsForward, side);
            assert!(
                bone(u, side).distance(DVec3::Z) < 1e-9 && bone(f, side).distance(DVec3::Z) < 1e-9
            );
            let (u, _) = final_pose(Move::ArmsDown, side);
            assert!(bone(u, side).distance(-DVec3::Y) < 1e-9);
            let (u, f) = final_pose(Move::ElbowsBentRoll, side);
            assert!(
                bone(u, side).distance(DVec3::X * side) < 1e-9,
                "upper arm stays lateral"
            );
            assert!(bone(f, side).distance(DVec3::Y) < 1e-9, "forearm up");
            let (_, f) = final_pose(Move::ForearmsCrossed, side);
            assert!(
                bone(f, side).x * side < -0.9,
                "forearm points across the body"
            );
        }
    }

    #[test]
    fn calibrating_arms_down_holds_them_down_then_rises_and_shifts_the_same_moves() {
        let tpose = Protocol::paper(ProtocolTiming::default());
        let down = Protocol::paper(ProtocolTiming {
            calibration_pose: CalibrationPose::Down,
            ..ProtocolTiming::default()
        });
        assert!((down.duration_s - 115.5).abs() < 1e-9);
        assert_eq!(down.sequences.len(), 20);
        for (a, b) in tpose.sequences.iter().zip(&down.sequences) {
            assert_eq!(a.movement, b.movement);
            assert!((b.start_s - a.start_s - 1.5).abs() < 1e-9);
        }
        for side in [1.0, -1.0] {
            let bone = |q: DQuat| q * (DVec3::X * side);
            // Still and down for the whole hold.
            for t in [0.0, 1.0, 2.99] {
                let (u, f) = down.arm_rotations(t, side);
                assert!(bone(u).distance(-DVec3::Y) < 1e-9 && bone(f).distance(-DVec3::Y) < 1e-9);
            }
            // Halfway up at the rise's middle, in T-pose when the first sequence starts.
            let (u, _) = down.arm_rotations(3.75, side);
            assert!((bone(u).angle_between(-DVec3::Y).to_degrees() - 45.0).abs() < 1e-6);
            let (u, f) = down.arm_rotations(4.5, side);
            assert!(
                u.angle_between(DQuat::IDENTITY) < 1e-9 && f.angle_between(DQuat::IDENTITY) < 1e-9
            );
            // The default protocol is in T-pose from the start.
            let (u, _) = tpose.arm_rotations(0.0, side);
            assert!(u.angle_between(DQuat::IDENTITY) < 1e-12);
        }
    }

    #[test]
    fn minimum_jerk_is_smooth_at_both_ends() {
        assert_eq!(minimum_jerk(0.0), 0.0);
        assert_eq!(minimum_jerk(1.0), 1.0);
        assert!((minimum_jerk(0.5) - 0.5).abs() < 1e-12);
        let h = 1e-4;
        assert!((minimum_jerk(h) - minimum_jerk(0.0)) / h < 1e-6);
    }
}
