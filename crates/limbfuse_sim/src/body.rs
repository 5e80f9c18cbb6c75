//! The simulated subject: body dimensions, where it stands, and its joint positions and segment
//! orientations at any instant (the ground truth).
//!
//! The body frame has x toward the user's left, y up and z toward the user's forward. Facing the
//! camera (facing angle 0), body x is camera −x, body z is camera −z. A positive facing angle turns
//! the user about the vertical so that the left shoulder moves away from the camera: the left arm
//! is then the far arm, the one the torso hides.
//!
//! Segment frames: x along the bone toward the distal joint, y up in T-pose, z = x × y.
//!
//! # Trunk motion
//!
//! The paper's subjects stand still and only move their arms. People doing rehab exercises or
//! playing do not: they lean, twist, sway and step. [`TrunkMotion`] (off by default, see
//! [`crate::SimConfig::trunk`]) moves the upper body as they do, and [`TrunkPath`] is one seeded
//! draw of that motion:
//!
//! - **Lean**: the upper body (spine, shoulder centre, head, shoulders and the arms on them)
//!   rotates about a pivot at the hip centre, 0.5 m below the shoulder centre, so the shoulders
//!   travel: a 30° lean moves them about 0.25 m. Forward lean up to 30°, backward up to 10°, side
//!   lean up to 30° either way, the combined tilt from vertical capped at 30°.
//! - **Twist** about the vertical up to ±30°, above the pelvis (the legs do not turn).
//! - **Step** toward or away from the camera (along the body's forward axis), up to 0.3 m from
//!   the starting spot; the whole body moves.
//! - **Sway**: a slow wobble of ±2° on lean and twist, two sinusoids per axis at 0.05–0.35 Hz,
//!   on top of the moves (and on top of the small sway every subject has, [`Subject::sway_m`]).
//! - **Seated** ([`TrunkMotion::seated`]): the shoulder centre 0.45 m lower, thighs forward and
//!   shins down as on a chair; the trunk still leans, twists and sways, but nobody steps.
//!
//! The path is a chain of moves from posture to posture: each move draws a new target (a quarter
//! of them back to upright; a step in about a third of them), holds 0.3–2 s, then goes there on
//! a minimum-jerk profile whose duration makes the shoulders' peak speed 60–100 % of
//! [`TrunkMotion::peak_shoulder_speed_m_s`] (0.95 m/s by default; never shorter than 0.8 s, so
//! small moves are slower). Every draw comes from the seed's stream 100 ([`crate::rng::SimRng`];
//! the camera uses 0 and the IMUs 1–4), so the same seed gives the same path. The motion starts
//! only with the first sequence, after the calibration hold (the user calibrates standing still),
//! and ramps in: the first move starts from rest and lasts at least 1 s, and the sway's amplitude
//! rises on a minimum-jerk profile over that second. The arms' motion from the protocol is in
//! the trunk's frame, so the arms ride along, and the simulated IMUs, which difference the body
//! at t ± h, feel the trunk's motion too.
//!
//! Where the numbers come from: trunk compensation in shoulder rehabilitation, the trunk
//! flexing forward or leaning sideways instead of the shoulder lifting, is usually described in
//! the 10–30° range; the 30° caps sit at the top of that range. The 10° backward lean, the ±30°
//! twist, the 0.3 m step, the 0.95 m/s peak shoulder speed (a brisk lunge or duck in an
//! exergame, not a sprint or a dodge), the sway and the hold times are chosen as plausible for
//! exercise and play, not fitted to recordings. The seated drop of 0.45 m is roughly the
//! difference between standing and sitting shoulder heights of an adult.

use glam::{DQuat, DVec3};
use limbfuse::{JointId, Side};

use crate::protocol::{Protocol, minimum_jerk};
use crate::rng::SimRng;

/// The hip centre below the shoulder centre, body frame: the pivot the trunk leans about.
const PIVOT: DVec3 = DVec3::new(0.0, -0.5, 0.0);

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
    /// Where the shoulder centre stands across the view, camera x (default 0: on the camera's
    /// axis; positive is the camera's left, the right of a user facing it).
    pub lateral_m: f64,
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
            lateral_m: 0.0,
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

/// How the trunk moves, when it moves ([`crate::SimConfig::trunk`]; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrunkMotion {
    /// Sitting on a chair instead of standing: shoulders lower, legs bent, no steps.
    pub seated: bool,
    /// Largest tilt of the trunk from vertical, forward and sideways lean together, degrees.
    pub max_lean_deg: f64,
    /// Largest backward lean, degrees (people lean back less than forward).
    pub max_backward_lean_deg: f64,
    /// Largest twist about the vertical, either way, degrees.
    pub max_twist_deg: f64,
    /// Farthest step from the starting spot, toward or away from the camera, metres.
    pub max_step_m: f64,
    /// The shoulders' peak speed in the fastest moves, m/s (each move draws 60–100 % of it).
    pub peak_shoulder_speed_m_s: f64,
    /// Amplitude of the slow sway on lean and twist, degrees (inside the caps above).
    pub sway_deg: f64,
    /// How much lower the shoulder centre is when seated, metres.
    pub seated_drop_m: f64,
    /// How long the motion takes to ramp in after the calibration, s.
    pub ramp_in_s: f64,
}

impl Default for TrunkMotion {
    /// Standing, with the ranges of the module docs.
    fn default() -> Self {
        TrunkMotion {
            seated: false,
            max_lean_deg: 30.0,
            max_backward_lean_deg: 10.0,
            max_twist_deg: 30.0,
            max_step_m: 0.3,
            peak_shoulder_speed_m_s: 0.95,
            sway_deg: 2.0,
            seated_drop_m: 0.45,
            ramp_in_s: 1.0,
        }
    }
}

impl TrunkMotion {
    /// The same motion, seated.
    pub fn seated() -> TrunkMotion {
        TrunkMotion {
            seated: true,
            ..TrunkMotion::default()
        }
    }
}

/// The trunk's posture at one instant, relative to standing upright where the session began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrunkPose {
    /// Forward lean (flexion), radians; negative leans back.
    pub forward_lean: f64,
    /// Side lean toward the user's left, radians; negative leans right.
    pub side_lean: f64,
    /// Twist about the vertical, radians, the way a positive facing angle turns (the left
    /// shoulder goes back).
    pub twist: f64,
    /// Step along the body's forward axis (toward the camera when facing it), metres.
    pub step_m: f64,
}

impl TrunkPose {
    /// Standing upright on the starting spot.
    pub const UPRIGHT: TrunkPose = TrunkPose {
        forward_lean: 0.0,
        side_lean: 0.0,
        twist: 0.0,
        step_m: 0.0,
    };

    /// The upper body's rotation in the body frame: side lean, then forward lean, then twist
    /// about the vertical.
    pub fn rotation(&self) -> DQuat {
        DQuat::from_rotation_y(self.twist)
            * DQuat::from_rotation_x(self.forward_lean)
            * DQuat::from_rotation_z(-self.side_lean)
    }

    /// The trunk's tilt from vertical, radians.
    pub fn tilt(&self) -> f64 {
        (self.rotation() * DVec3::Y).angle_between(DVec3::Y)
    }

    fn lerp(&self, to: &TrunkPose, f: f64) -> TrunkPose {
        let mix = |a: f64, b: f64| a + (b - a) * f;
        TrunkPose {
            forward_lean: mix(self.forward_lean, to.forward_lean),
            side_lean: mix(self.side_lean, to.side_lean),
            twist: mix(self.twist, to.twist),
            step_m: mix(self.step_m, to.step_m),
        }
    }

    /// A shoulder's position in the body frame, relative to the upright shoulder centre.
    fn shoulder(&self, half_width: f64, lateral: f64) -> DVec3 {
        let local = DVec3::new(half_width * lateral, 0.0, 0.0);
        DVec3::new(0.0, 0.0, self.step_m) + PIVOT + self.rotation() * (local - PIVOT)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct TrunkMove {
    start_s: f64,
    end_s: f64,
    from: TrunkPose,
    to: TrunkPose,
}

/// One seeded draw of [`TrunkMotion`] over a session: the moves and the sway.
#[derive(Debug, Clone, PartialEq)]
pub struct TrunkPath {
    motion: TrunkMotion,
    start_s: f64,
    moves: Vec<TrunkMove>,
    /// Per axis (forward lean, side lean, twist): two (frequency Hz, phase rad, weight) terms.
    sway: [[(f64, f64, f64); 2]; 3],
}

/// The shortest move, s: anything quicker is a jerk, not a lean.
const MIN_MOVE_S: f64 = 0.8;

impl TrunkPath {
    /// Draws the path from `start_s` to `end_s` for `subject` (whose shoulder width sets how
    /// fast the shoulders go), from `rng` (the simulator uses the seed's stream 100).
    pub fn new(
        motion: &TrunkMotion,
        subject: &Subject,
        start_s: f64,
        end_s: f64,
        mut rng: SimRng,
    ) -> TrunkPath {
        let tau = std::f64::consts::TAU;
        let sway = [(); 3].map(|_| {
            [(0.05, 0.2, 0.6), (0.15, 0.35, 0.4)]
                .map(|(lo, hi, weight)| (rng.range(lo, hi), rng.range(0.0, tau), weight))
        });
        let sway_deg = motion.sway_deg.max(0.0);
        // Targets stay inside the caps less the sway, so that target plus sway stays inside them
        // (the sway tilts at most √2 · sway_deg, forward and sideways together).
        let lean_cap = (motion.max_lean_deg - std::f64::consts::SQRT_2 * sway_deg)
            .max(0.0)
            .to_radians();
        let back_cap = (motion.max_backward_lean_deg - sway_deg)
            .clamp(0.0, motion.max_lean_deg.max(0.0))
            .to_radians();
        let twist_cap = (motion.max_twist_deg - sway_deg).max(0.0).to_radians();
        let step_cap = if motion.seated {
            0.0
        } else {
            motion.max_step_m.max(0.0)
        };
        let half_width = subject.shoulder_width_m / 2.0;

        let mut moves = Vec::new();
        let mut current = TrunkPose::UPRIGHT;
        let mut t = start_s;
        while t < end_s {
            if !moves.is_empty() {
                t += rng.range(0.3, 2.0);
            }
            // Every draw is made whatever is kept, so one choice does not shift the others.
            let upright = rng.uniform() < 0.25;
            let (mut forward, mut side) = (
                rng.range(-back_cap, lean_cap),
                rng.range(-lean_cap, lean_cap),
            );
            let twist = rng.range(-twist_cap, twist_cap);
            let steps = rng.uniform() < 0.35;
            let step = rng.range(-step_cap, step_cap);
            let speed = motion.peak_shoulder_speed_m_s * rng.range(0.6, 1.0);
            let tilt = forward.hypot(side);
            if tilt > lean_cap {
                forward *= lean_cap / tilt;
                side *= lean_cap / tilt;
            }
            let mut target = if upright {
                TrunkPose {
                    step_m: current.step_m,
                    ..TrunkPose::UPRIGHT
                }
            } else {
                TrunkPose {
                    forward_lean: forward,
                    side_lean: side,
                    twist,
                    step_m: current.step_m,
                }
            };
            if steps {
                target.step_m = step;
            }
            // The shoulders' peak speed over this move if it took 1 s: the profile's shape does
            // not depend on the duration, so the duration follows from the speed wanted.
            let samples = 200;
            let mut unit_peak: f64 = 0.0;
            let at = |k: usize| {
                let pose = current.lerp(&target, minimum_jerk(k as f64 / samples as f64));
                [
                    pose.shoulder(half_width, 1.0),
                    pose.shoulder(half_width, -1.0),
                ]
            };
            let mut previous = at(0);
            for k in 1..=samples {
                let next = at(k);
                for (a, b) in previous.iter().zip(&next) {
                    unit_peak = unit_peak.max(a.distance(*b) * samples as f64);
                }
                previous = next;
            }
            let shortest = if moves.is_empty() {
                motion.ramp_in_s.max(MIN_MOVE_S)
            } else {
                MIN_MOVE_S
            };
            let duration = if speed > 0.0 {
                (unit_peak / speed).max(shortest)
            } else {
                shortest
            };
            moves.push(TrunkMove {
                start_s: t,
                end_s: t + duration,
                from: current,
                to: target,
            });
            t += duration;
            current = target;
        }
        TrunkPath {
            motion: *motion,
            start_s,
            moves,
            sway,
        }
    }

    /// The motion this path draws.
    pub fn motion(&self) -> &TrunkMotion {
        &self.motion
    }

    /// When the motion starts, s.
    pub fn start_s(&self) -> f64 {
        self.start_s
    }

    /// The trunk's posture at `t` (upright before the start).
    pub fn pose_at(&self, t: f64) -> TrunkPose {
        if t <= self.start_s {
            return TrunkPose::UPRIGHT;
        }
        let index = self.moves.partition_point(|m| m.start_s <= t);
        let mut pose = match index.checked_sub(1).map(|i| &self.moves[i]) {
            None => TrunkPose::UPRIGHT,
            Some(m) if t < m.end_s => m
                .from
                .lerp(&m.to, minimum_jerk((t - m.start_s) / (m.end_s - m.start_s))),
            Some(m) => m.to,
        };
        let ramp = minimum_jerk((t - self.start_s) / self.motion.ramp_in_s.max(1e-9));
        let amplitude = self.motion.sway_deg.max(0.0).to_radians() * ramp;
        let wobble = |axis: &[(f64, f64, f64); 2]| {
            axis.iter()
                .map(|(f, phase, w)| w * (std::f64::consts::TAU * f * t + phase).sin())
                .sum::<f64>()
                * amplitude
        };
        pose.forward_lean += wobble(&self.sway[0]);
        pose.side_lean += wobble(&self.sway[1]);
        pose.twist += wobble(&self.sway[2]);
        pose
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
    /// Body frame (the pelvis and legs) to camera space.
    pub body: DQuat,
    /// Upper-body frame (spine, shoulders, the arms' T-pose) to camera space: `body` turned by
    /// the trunk's lean and twist, `body` itself without trunk motion.
    pub trunk: DQuat,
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

/// The body at time `t`, the trunk still (the paper's protocol).
pub fn body_state(subject: &Subject, protocol: &Protocol, facing: &Facing, t: f64) -> BodyState {
    moving_body_state(subject, protocol, facing, None, t)
}

/// The body at time `t`, the trunk moving along `trunk` if given ([`body_state`] if not).
pub fn moving_body_state(
    subject: &Subject,
    protocol: &Protocol,
    facing: &Facing,
    trunk: Option<&TrunkPath>,
    t: f64,
) -> BodyState {
    // Standing still before the motion starts is the still body, bit for bit, so a session with
    // trunk motion calibrates on exactly the data of one without.
    let trunk = trunk.filter(|path| path.motion.seated || t > path.start_s);
    let pose = trunk.map(|path| path.pose_at(t));
    let seated = trunk.is_some_and(|path| path.motion.seated);
    let facing_deg = facing.at(t);
    // Body frame to camera: a half turn about y (facing the camera), then the facing angle.
    let body = DQuat::from_rotation_y(facing_deg.to_radians())
        * DQuat::from_rotation_y(std::f64::consts::PI);
    let sway = DVec3::new(
        (2.0 * std::f64::consts::PI * 0.23 * t).sin(),
        0.3 * (2.0 * std::f64::consts::PI * 0.17 * t).sin(),
        0.6 * (2.0 * std::f64::consts::PI * 0.31 * t + 1.0).sin(),
    ) * subject.sway_m;
    let centre = DVec3::new(
        subject.lateral_m,
        subject.shoulder_height_m,
        subject.distance_m,
    ) + body * sway;
    // Without trunk motion every joint is `centre + body * local`, the arithmetic of the sessions
    // recorded before trunk motion existed, so they stay the same bit for bit.
    let (base, rotation) = match (trunk, pose) {
        (Some(path), Some(pose)) => {
            let drop = if seated {
                path.motion.seated_drop_m
            } else {
                0.0
            };
            (
                centre + body * DVec3::new(0.0, -drop, pose.step_m),
                Some(pose.rotation()),
            )
        }
        _ => (centre, None),
    };
    let lower = |local: DVec3| base + body * local;
    let upper = |local: DVec3| match rotation {
        None => base + body * local,
        Some(r) => base + body * (PIVOT + r * (local - PIVOT)),
    };

    let mut joints = [DVec3::ZERO; JointId::COUNT];
    let standing: [(JointId, DVec3); 9] = [
        (JointId::HipCenter, PIVOT),
        (JointId::HipLeft, DVec3::new(0.1, -0.52, 0.0)),
        (JointId::HipRight, DVec3::new(-0.1, -0.52, 0.0)),
        (JointId::KneeLeft, DVec3::new(0.1, -0.95, 0.02)),
        (JointId::KneeRight, DVec3::new(-0.1, -0.95, 0.02)),
        (JointId::AnkleLeft, DVec3::new(0.1, -1.38, 0.0)),
        (JointId::AnkleRight, DVec3::new(-0.1, -1.38, 0.0)),
        (JointId::FootLeft, DVec3::new(0.1, -1.43, 0.08)),
        (JointId::FootRight, DVec3::new(-0.1, -1.43, 0.08)),
    ];
    // On a chair: thighs forward at hip height, shins down to the floor the standing feet were on
    // (0.45 m lower shoulders leave 0.98 m from shoulder centre to floor).
    let sitting: [(JointId, DVec3); 9] = [
        (JointId::HipCenter, PIVOT),
        (JointId::HipLeft, DVec3::new(0.1, -0.52, 0.0)),
        (JointId::HipRight, DVec3::new(-0.1, -0.52, 0.0)),
        (JointId::KneeLeft, DVec3::new(0.1, -0.52, 0.43)),
        (JointId::KneeRight, DVec3::new(-0.1, -0.52, 0.43)),
        (JointId::AnkleLeft, DVec3::new(0.1, -0.93, 0.43)),
        (JointId::AnkleRight, DVec3::new(-0.1, -0.93, 0.43)),
        (JointId::FootLeft, DVec3::new(0.1, -0.98, 0.51)),
        (JointId::FootRight, DVec3::new(-0.1, -0.98, 0.51)),
    ];
    for (id, local) in upper_body_layout(subject) {
        joints[id as usize] = upper(local);
    }
    for (id, local) in if seated { sitting } else { standing } {
        joints[id as usize] = lower(local);
    }

    // The arms move in the trunk's frame, so they ride along with it.
    let trunk_frame = rotation.map_or(body, |r| body * r);
    let arms = [Side::Left, Side::Right].map(|side| {
        let rotations = protocol.arm_rotations(t, lateral(side));
        arm_truth(subject, side, trunk_frame, rotations, &joints)
    });
    place_arms(&mut joints, &arms);

    BodyState {
        t,
        // The shoulder line's facing, which is what the camera's occlusions follow.
        facing_deg: pose.map_or(facing_deg, |p| facing_deg + p.twist.to_degrees()),
        body,
        trunk: trunk_frame,
        joints,
        arms,
    }
}

/// The upper body's joints in the body frame, relative to the shoulder centre: head, spine and
/// the shoulders (the shoulder width is the subject's).
pub(crate) fn upper_body_layout(subject: &Subject) -> [(JointId, DVec3); 5] {
    let half = subject.shoulder_width_m / 2.0;
    [
        (JointId::ShoulderCenter, DVec3::ZERO),
        (JointId::Head, DVec3::new(0.0, 0.25, 0.0)),
        (JointId::Spine, DVec3::new(0.0, -0.25, 0.0)),
        (JointId::ShoulderLeft, DVec3::new(half, 0.0, 0.0)),
        (JointId::ShoulderRight, DVec3::new(-half, 0.0, 0.0)),
    ]
}

/// One arm from its segments' rotations relative to T-pose (`(upper arm, forearm)`, in the frame
/// `trunk_frame` turns to camera space), hung from the shoulder already placed in `joints`.
pub(crate) fn arm_truth(
    subject: &Subject,
    side: Side,
    trunk_frame: DQuat,
    (upper_rel, fore_rel): (DQuat, DQuat),
    joints: &[DVec3; JointId::COUNT],
) -> ArmTruth {
    // T-pose segment frame in the body frame: x along the bone, y up.
    let tpose = if lateral(side) > 0.0 {
        DQuat::IDENTITY
    } else {
        DQuat::from_rotation_y(std::f64::consts::PI)
    };
    let upper_arm = trunk_frame * upper_rel * tpose;
    let forearm = trunk_frame * fore_rel * tpose;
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
}

/// Writes both arms' elbows, wrists and hands into `joints`.
pub(crate) fn place_arms(joints: &mut [DVec3; JointId::COUNT], arms: &[ArmTruth; 2]) {
    for (side, arm) in [Side::Left, Side::Right].into_iter().zip(arms) {
        joints[JointId::elbow(side) as usize] = arm.elbow;
        joints[JointId::wrist(side) as usize] = arm.wrist;
        joints[JointId::hand(side) as usize] = arm.hand;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::ProtocolTiming;
    use crate::rng::SimRng;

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

    fn protocol() -> Protocol {
        Protocol::paper(ProtocolTiming::default())
    }

    fn path(seed: u64, motion: &TrunkMotion) -> TrunkPath {
        let p = protocol();
        TrunkPath::new(
            motion,
            &Subject::default(),
            p.timing.first_sequence_s(),
            p.duration_s,
            SimRng::stream(seed, crate::TRUNK_STREAM),
        )
    }

    /// Over the whole protocol at 100 Hz: largest tilt and twist (degrees), step (m), the
    /// shoulders' peak speed (m/s) and farthest travel from where they started (m).
    fn ranges(motion: &TrunkMotion, seed: u64) -> (f64, f64, f64, f64, f64) {
        let p = protocol();
        let trunk = path(seed, motion);
        let subject = Subject::default();
        let state = |t| moving_body_state(&subject, &p, &Facing::default(), Some(&trunk), t);
        let shoulders = |b: &BodyState| [b.arms[0].shoulder, b.arms[1].shoulder];
        let start = shoulders(&state(0.0));
        let (mut tilt, mut twist, mut step, mut speed, mut travel) = (0f64, 0f64, 0f64, 0f64, 0f64);
        let dt = 0.01;
        let mut previous = start;
        for k in 1..(p.duration_s / dt) as usize {
            let t = k as f64 * dt;
            let b = state(t);
            let pose = trunk.pose_at(t);
            tilt = tilt.max((b.trunk * DVec3::Y).angle_between(DVec3::Y).to_degrees());
            twist = twist.max(pose.twist.abs().to_degrees());
            step = step.max(pose.step_m.abs());
            let now = shoulders(&b);
            for i in 0..2 {
                speed = speed.max(now[i].distance(previous[i]) / dt);
                travel = travel.max(now[i].distance(start[i]));
            }
            previous = now;
        }
        (tilt, twist, step, speed, travel)
    }

    #[test]
    fn trunk_motion_stays_in_its_ranges_and_moves_the_shoulders_at_human_speeds() {
        for motion in [TrunkMotion::default(), TrunkMotion::seated()] {
            for seed in 1..=4 {
                let (tilt, twist, step, speed, travel) = ranges(&motion, seed);
                let label = format!("seated {} seed {seed}", motion.seated);
                assert!(tilt <= 30.01 && tilt > 15.0, "{label}: tilt {tilt}°");
                assert!(
                    twist <= 30.0 + 1e-9 && twist > 15.0,
                    "{label}: twist {twist}°"
                );
                assert!(
                    (0.5..=1.1).contains(&speed),
                    "{label}: shoulder speed {speed} m/s"
                );
                assert!(travel > 0.2, "{label}: the shoulders travel {travel} m");
                if motion.seated {
                    assert_eq!(step, 0.0, "{label}: nobody steps seated");
                } else {
                    assert!(step <= 0.3 && step > 0.1, "{label}: step {step} m");
                }
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_trunk_path_and_another_seed_another() {
        let motion = TrunkMotion::default();
        assert_eq!(path(3, &motion), path(3, &motion));
        let (a, b) = (path(3, &motion), path(4, &motion));
        assert_ne!(a, b);
        assert!((a.pose_at(40.0).forward_lean - b.pose_at(40.0).forward_lean).abs() > 1e-6);
    }

    #[test]
    fn the_trunk_is_still_during_the_calibration_and_ramps_in_smoothly() {
        let p = protocol();
        let trunk = path(5, &TrunkMotion::default());
        let start = p.timing.first_sequence_s();
        assert_eq!(trunk.start_s(), start);
        for t in [0.0, 1.0, 2.9, start] {
            let moving = moving_body_state(&still(), &p, &Facing::default(), Some(&trunk), t);
            assert_eq!(
                moving,
                body_state(&still(), &p, &Facing::default(), t),
                "t = {t}"
            );
        }
        // A tenth of a second in, it has hardly moved (minimum-jerk from rest).
        let early = trunk.pose_at(start + 0.1);
        assert!(early.tilt().to_degrees() < 0.5 && early.twist.abs().to_degrees() < 0.5);
    }

    #[test]
    fn the_arms_ride_along_the_leaning_trunk() {
        let p = protocol();
        let trunk = path(6, &TrunkMotion::default());
        // Find a moment well into a lean, during an arm move.
        let t = (0..2000)
            .map(|k| 10.0 + k as f64 * 0.05)
            .find(|&t| trunk.pose_at(t).tilt().to_degrees() > 15.0 && p.sequence_at(t).is_some())
            .expect("the trunk leans past 15° at some point");
        let b = moving_body_state(&still(), &p, &Facing::default(), Some(&trunk), t);
        for side in [Side::Left, Side::Right] {
            let (upper_rel, _) = p.arm_rotations(t, lateral(side));
            let arm = b.arm(side);
            // The upper arm's direction in the trunk's frame is the protocol's.
            let in_trunk = b.trunk.inverse() * (arm.elbow - arm.shoulder).normalize();
            let expected = upper_rel * (DVec3::X * lateral(side));
            assert!(
                in_trunk.distance(expected) < 1e-9,
                "{side:?}: {in_trunk} vs {expected}"
            );
        }
        // The shoulder centre swung about the hips (a 15° lean moves it 0.13 m), and the hips
        // moved only by the step.
        let upright = body_state(&still(), &p, &Facing::default(), t);
        let joint = |s: &BodyState, id: JointId| s.joints[id as usize];
        let spine =
            |s: &BodyState| joint(s, JointId::ShoulderCenter) - joint(s, JointId::HipCenter);
        assert!(spine(&b).distance(spine(&upright)) > 0.12);
        let step = trunk.pose_at(t).step_m.abs();
        let hips = joint(&b, JointId::HipCenter).distance(joint(&upright, JointId::HipCenter));
        assert!((hips - step).abs() < 1e-9);
    }

    #[test]
    fn seated_lowers_the_shoulders_and_bends_the_legs() {
        let p = protocol();
        let trunk = path(7, &TrunkMotion::seated());
        let b = moving_body_state(&still(), &p, &Facing::default(), Some(&trunk), 0.0);
        let standing = body_state(&still(), &p, &Facing::default(), 0.0);
        let at = |s: &BodyState, id: JointId| s.joints[id as usize];
        let drop = at(&standing, JointId::ShoulderCenter).y - at(&b, JointId::ShoulderCenter).y;
        assert!((drop - 0.45).abs() < 1e-9, "{drop}");
        // The knees are forward of the hips (toward the camera, smaller z), the feet on the
        // standing floor.
        assert!(at(&b, JointId::KneeLeft).z < at(&b, JointId::HipLeft).z - 0.3);
        assert!((at(&b, JointId::FootLeft).y - at(&standing, JointId::FootLeft).y).abs() < 1e-9);
    }

    #[test]
    fn facing_keyframes_interpolate() {
        let f = Facing::Keyframes(vec![(10.0, 0.0), (20.0, 70.0)]);
        assert_eq!(f.at(0.0), 0.0);
        assert!((f.at(15.0) - 35.0).abs() < 1e-12);
        assert_eq!(f.at(30.0), 70.0);
    }
}
