//! Who else the camera sees, and what it calls them: people who come and go.
//!
//! A skeleton camera gives every body it tracks an id, and a new id whenever it loses a body and
//! finds it again. [`Scene`] ([`crate::SimConfig::scene`], empty by default) adds these cases to
//! a session:
//!
//! - [`Reidentification`]: from a given time on, every frame of the first user carries a new
//!   body id, as when the camera lost them and found them again (by default with no frame
//!   missing; [`Reidentification::gap_s`] leaves the frames before it out, the time the camera
//!   took to find them).
//! - [`SecondUser`]: a second person beside the first, facing the camera, wearing their own four
//!   IMUs (devices 4–7) and playing the protocol their own way: they start it 1.5–3.5 s after
//!   the first user and do the four moves in another order, both drawn from the seed's stream
//!   [`SECOND_USER_STREAM`], so that the two never move alike for long.
//! - [`PasserBy`]: someone with no IMUs walking across the view behind the user for a while
//!   (10 s by default), side-on to the camera, arms swinging and legs stepping ([`Walk`]).
//!
//! People are numbered in that order: person 0 is the first user (the wearer of IMU set 0), then
//! the second user (set 1) when there is one, then the passer-by. Each has their own camera noise
//! (the camera's state is per body, from its own stream) and their own IMUs, so a person's frames
//! and samples are the very same whoever else is in the view: the first user's stream in a scene
//! is bit for bit the stream of the same seed without one (but for the body ids a
//! re-identification gives, and, with a second user who finishes later, the T-pose the first
//! holds until then), and [`crate::SimSession::only`] cuts out any person's session alone. Two bodies seen at the same instant are two
//! [`limbfuse::SkeletonFrame`]s with the same timestamp, in person order.
//!
//! Random streams of the seed ([`crate::rng::SimRng::stream`]): the first user's camera 0, IMUs
//! `1 + device id`, trunk motion 100; the second user's protocol 200 and camera 201; the
//! passer-by's gait 300 and camera 301.
//!
//! Not modelled: the camera's field of view (every body is seen wherever it stands) and one
//! person hiding another in the camera's image. That is why the second user stands 1.7 m to the
//! side by default: the protocol's T-pose spans 1.64 m from hand to hand, so any closer and the
//! two would touch hands, or, a step behind, hide each other's arms, which the camera model
//! cannot show. The passer-by walks 1 m behind the user, so in reality the user would hide
//! them, not the other way round, and it is the passer-by's frames the model leaves too clean.

use glam::{DQuat, DVec3};
use limbfuse::{ImuPlacement, JointId, Side};

use crate::body::{BodyState, Facing, Subject, arm_truth, lateral, place_arms, upper_body_layout};
use crate::protocol::{Move, Protocol, ProtocolTiming};
use crate::rng::SimRng;

/// The seed's stream for the second user's protocol (their camera noise draws from the next).
pub const SECOND_USER_STREAM: u64 = 200;
/// The seed's stream for the passer-by's gait (their camera noise draws from the next).
pub const PASSER_BY_STREAM: u64 = 300;

/// The first user's body id (until a [`Reidentification`]), as a Kinect numbers its first body.
pub const FIRST_BODY_ID: u32 = 1;

/// Who else is in the view, and whether the camera renames the first user. The default is the
/// paper's session: one user, one body id throughout.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The camera gives the first user a new body id at some instant.
    pub reidentification: Option<Reidentification>,
    /// A second user with their own IMUs.
    pub second_user: Option<SecondUser>,
    /// Someone without IMUs walks through the view.
    pub passer_by: Option<PasserBy>,
}

impl Scene {
    /// Whether the scene is the paper's: one user, one body id.
    pub fn is_empty(&self) -> bool {
        *self == Scene::default()
    }
}

/// The camera loses the first user and finds them again under a new body id.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reidentification {
    /// From this instant on, s, every frame of the first user carries `body_id`.
    pub at_s: f64,
    /// The new body id.
    pub body_id: u32,
    /// How long before `at_s` the camera reports no frame of the user at all, s (0: none
    /// missing, the id just changes).
    pub gap_s: f64,
}

impl Reidentification {
    /// The id changes to `body_id` at `at_s`, no frame missing.
    pub fn at(at_s: f64, body_id: u32) -> Reidentification {
        Reidentification {
            at_s,
            body_id,
            gap_s: 0.0,
        }
    }
}

/// A second user beside the first, with their own IMUs (see the module docs for how their
/// protocol differs).
#[derive(Debug, Clone, PartialEq)]
pub struct SecondUser {
    /// Their body and where they stand (`lateral_m` puts them beside the first user).
    pub subject: Subject,
    /// Their rotation to the camera over time.
    pub facing: Facing,
    /// The camera's id for them.
    pub body_id: u32,
    /// The IMUs they wear: device ids must differ from the first user's (each device draws its
    /// errors from stream `1 + device_id`, so keep them below 99, clear of the other streams).
    pub placements: Vec<ImuPlacement>,
}

impl Default for SecondUser {
    /// A slightly smaller adult 1.7 m to the first user's right (camera +x), at the same
    /// distance, facing the camera, wearing devices 4–7 as [`ImuPlacement::both_arms`] places
    /// 0–3, body id 2.
    fn default() -> Self {
        SecondUser {
            subject: Subject {
                shoulder_width_m: 0.36,
                upper_arm_m: 0.28,
                forearm_m: 0.24,
                hand_m: 0.075,
                shoulder_height_m: 0.4,
                lateral_m: 1.7,
                ..Subject::default()
            },
            facing: Facing::default(),
            body_id: 2,
            placements: ImuPlacement::both_arms()
                .into_iter()
                .map(|p| ImuPlacement {
                    device_id: p.device_id + 4,
                    ..p
                })
                .collect(),
        }
    }
}

impl SecondUser {
    /// The protocol they play in a session of `seed` whose first user plays `timing`: the same
    /// phases, started 1.5–3.5 s later (a longer calibration hold), the four moves in another
    /// order (never the first user's), both drawn from stream [`SECOND_USER_STREAM`].
    pub fn protocol(&self, timing: ProtocolTiming, seed: u64) -> Protocol {
        let mut rng = SimRng::stream(seed, SECOND_USER_STREAM);
        let delay = rng.range(1.5, 3.5);
        let mut order = Move::ALL;
        // Fisher–Yates; the three draws are made whatever they give.
        for i in (1..order.len()).rev() {
            let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
            order.swap(i, j);
        }
        if order == Move::ALL {
            order.rotate_left(1);
        }
        Protocol::in_order(
            ProtocolTiming {
                calibration_hold_s: timing.calibration_hold_s + delay,
                ..timing
            },
            order,
        )
    }
}

/// Someone without IMUs walking across the view, camera only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PasserBy {
    /// When the camera first sees them, s.
    pub start_s: f64,
    /// How long it sees them, s.
    pub duration_s: f64,
    /// The camera's id for them.
    pub body_id: u32,
    /// Their body, and how far from the camera they walk (`distance_m`; `lateral_m` is unused,
    /// the walk sets it).
    pub subject: Subject,
    /// Where they are across the view when the camera first sees them, camera x, m.
    pub from_x_m: f64,
    /// Where they are when it last sees them, camera x, m; they walk there in a straight line at
    /// a steady pace.
    pub to_x_m: f64,
}

impl Default for PasserBy {
    /// Someone strolling 1 m behind the user (3 m from the camera) from the camera's right to
    /// its left, across the 3 m Kinect v1's 57° view spans at that distance, for 10 s (0.3 m/s,
    /// someone ambling past and watching), from 40 s into the session; body id 3.
    fn default() -> Self {
        PasserBy {
            start_s: 40.0,
            duration_s: 10.0,
            body_id: 3,
            subject: Subject {
                distance_m: 3.0,
                shoulder_height_m: 0.5,
                shoulder_width_m: 0.4,
                upper_arm_m: 0.31,
                forearm_m: 0.26,
                hand_m: 0.085,
                ..Subject::default()
            },
            from_x_m: -1.5,
            to_x_m: 1.5,
        }
    }
}

impl PasserBy {
    /// Whether the camera sees them at `t`.
    pub fn in_view(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }

    /// Their walking speed, m/s.
    pub fn speed_m_s(&self) -> f64 {
        (self.to_x_m - self.from_x_m).abs() / self.duration_s.max(1e-9)
    }
}

/// One seeded draw of a passer-by's gait: where they are and how their limbs swing at any
/// instant.
///
/// The gait follows walking speed as people's does: cadence `1.0 + 0.6 v` steps/s (1.2 steps/s
/// at 0.3 m/s, 1.8 at 1.3 m/s), ±5 % drawn; the thighs swing `10° + 8° v` either side of
/// vertical, the knee bends up to `20° + 20° v` while its leg swings forward; the upper arms
/// swing `8° + 8° v` either side, against the leg of their side, hanging 6° out from the body,
/// the elbows bent 15° and a little more as the arm comes forward; the body bobs `0.5 + 2 v` cm
/// twice a stride. The gait's phase is drawn (stream [`PASSER_BY_STREAM`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walk {
    passer_by: PasserBy,
    stride_hz: f64,
    phase: f64,
}

impl Walk {
    /// Draws the gait of `passer_by` from `rng`.
    pub fn new(passer_by: &PasserBy, mut rng: SimRng) -> Walk {
        let speed = passer_by.speed_m_s();
        let cadence = (1.0 + 0.6 * speed) * rng.range(0.95, 1.05);
        Walk {
            passer_by: *passer_by,
            stride_hz: cadence / 2.0,
            phase: rng.range(0.0, std::f64::consts::TAU),
        }
    }

    /// The walker's body at `t` (their path goes on in a straight line before and after the
    /// time the camera sees them).
    pub fn state_at(&self, t: f64) -> BodyState {
        let p = &self.passer_by;
        let subject = &p.subject;
        let v = p.speed_m_s();
        let progress = (t - p.start_s) / p.duration_s.max(1e-9);
        let x = p.from_x_m + (p.to_x_m - p.from_x_m) * progress;
        let phase = std::f64::consts::TAU * self.stride_hz * (t - p.start_s) + self.phase;
        let bob = (0.005 + 0.02 * v) * (2.0 * phase).cos();
        // Side-on, facing where they go: a negative facing angle turns the body's forward toward
        // camera +x (see `crate::body`).
        let facing_deg: f64 = if p.to_x_m >= p.from_x_m { -90.0 } else { 90.0 };
        let body = DQuat::from_rotation_y(facing_deg.to_radians())
            * DQuat::from_rotation_y(std::f64::consts::PI);
        let centre = DVec3::new(x, subject.shoulder_height_m + bob, subject.distance_m);
        let at = |local: DVec3| centre + body * local;

        let mut joints = [DVec3::ZERO; JointId::COUNT];
        for (id, local) in upper_body_layout(subject) {
            joints[id as usize] = at(local);
        }
        joints[JointId::HipCenter as usize] = at(DVec3::new(0.0, -0.5, 0.0));
        // Forward is body +z: a limb at angle a forward of hanging straight down points
        // (0, −cos a, sin a).
        let down_at = |a: f64| DVec3::new(0.0, -a.cos(), a.sin());
        let thigh_amplitude = (10.0 + 8.0 * v).to_radians();
        let knee_bend = (20.0 + 20.0 * v).to_radians();
        for side in [Side::Left, Side::Right] {
            // The legs swing in antiphase, the left forward first.
            let s = if side == Side::Left { 1.0 } else { -1.0 };
            let thigh = thigh_amplitude * s * phase.sin();
            // The knee bends while its leg swings forward (the thigh angle rising).
            let bend = knee_bend * (s * phase.cos()).max(0.0);
            let hip = DVec3::new(0.1 * lateral(side), -0.52, 0.0);
            let knee = hip + down_at(thigh) * 0.43;
            let ankle = knee + down_at(thigh - bend) * 0.43;
            let foot = ankle + DVec3::new(0.0, -0.05, 0.08);
            let [h, k, a, f] = JointId::leg(side);
            for (id, local) in [(h, hip), (k, knee), (a, ankle), (f, foot)] {
                joints[id as usize] = at(local);
            }
        }

        let arm_amplitude = (8.0 + 8.0 * v).to_radians();
        let arms = [Side::Left, Side::Right].map(|side| {
            let l = lateral(side);
            // Each arm swings forward with the other side's leg.
            let s = if side == Side::Left { -1.0 } else { 1.0 };
            let swing = arm_amplitude * s * phase.sin();
            let elbow = (15.0f64 + 5.0 * (swing / arm_amplitude.max(1e-9)).max(0.0)).to_radians();
            let out = 6f64.to_radians();
            let hanging =
                DQuat::from_rotation_arc(DVec3::X * l, DVec3::new(l * out.sin(), -out.cos(), 0.0));
            // A rotation about body x by −a swings a hanging limb forward by a.
            let upper = DQuat::from_rotation_x(-swing) * hanging;
            let fore = DQuat::from_rotation_x(-(swing + elbow)) * hanging;
            arm_truth(subject, side, body, (upper, fore), &joints)
        });
        place_arms(&mut joints, &arms);
        BodyState {
            t,
            facing_deg,
            body,
            trunk: body,
            joints,
            arms,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_second_user_plays_the_protocol_later_and_in_another_order() {
        let timing = ProtocolTiming::default();
        let first = Protocol::paper(timing);
        for seed in 1..=20 {
            let second = SecondUser::default().protocol(timing, seed);
            let delay = second.sequences[0].start_s - first.sequences[0].start_s;
            assert!((1.5..3.5).contains(&delay), "seed {seed}: {delay}");
            assert_eq!(second.sequences.len(), 20);
            let order: Vec<Move> = second
                .sequences
                .iter()
                .step_by(5)
                .map(|s| s.movement)
                .collect();
            assert_ne!(order, Move::ALL.to_vec(), "seed {seed}");
            assert_eq!(second, SecondUser::default().protocol(timing, seed));
        }
        assert_ne!(
            SecondUser::default().protocol(timing, 1),
            SecondUser::default().protocol(timing, 2)
        );
    }

    #[test]
    fn the_passer_by_walks_across_swinging_arms_and_legs_at_walking_rates() {
        let passer = PasserBy::default();
        let walk = Walk::new(&passer, SimRng::stream(1, PASSER_BY_STREAM));
        let start = walk.state_at(passer.start_s);
        let end = walk.state_at(passer.start_s + passer.duration_s);
        let centre = |s: &BodyState| s.joints[JointId::ShoulderCenter as usize];
        assert!((centre(&start).x - passer.from_x_m).abs() < 1e-9);
        assert!((centre(&end).x - passer.to_x_m).abs() < 1e-9);
        assert!((centre(&start).z - 3.0).abs() < 1e-9);
        // Side-on, walking toward camera +x: the body's forward is +x.
        assert!((start.body * DVec3::Z - DVec3::X).length() < 1e-9);
        assert_eq!(start.facing_deg, -90.0);
        // Over the walk the wrists swing forward and back along the walking direction, relative
        // to the shoulders, by a hand's breadth or more, and the feet take turns in front.
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        let mut left_ahead = (false, false);
        for k in 0..1000 {
            let t = passer.start_s + k as f64 * 0.01;
            let s = walk.state_at(t);
            for (i, arm) in s.arms.iter().enumerate() {
                let rel = arm.wrist.x - arm.shoulder.x;
                lo[i] = lo[i].min(rel);
                hi[i] = hi[i].max(rel);
            }
            let foot = |id: JointId| s.joints[id as usize].x;
            if foot(JointId::FootLeft) > foot(JointId::FootRight) + 0.1 {
                left_ahead.0 = true;
            }
            if foot(JointId::FootRight) > foot(JointId::FootLeft) + 0.1 {
                left_ahead.1 = true;
            }
            // Bones keep their lengths.
            let arm = &s.arms[0];
            assert!((arm.elbow.distance(arm.shoulder) - passer.subject.upper_arm_m).abs() < 1e-9);
        }
        for i in 0..2 {
            assert!(hi[i] - lo[i] > 0.1, "arm {i} swings {} m", hi[i] - lo[i]);
            assert!(hi[i] - lo[i] < 0.4, "arm {i} swings {} m", hi[i] - lo[i]);
        }
        assert!(left_ahead.0 && left_ahead.1, "the feet take turns");
        // About 1.2 steps per second at 0.3 m/s.
        assert!(
            (walk.stride_hz * 2.0 - 1.18).abs() < 0.07,
            "{}",
            walk.stride_hz
        );
    }
}
