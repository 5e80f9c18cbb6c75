//! The paper's evaluation [§4.3, Table 1] on simulated sessions.
//!
//! Each method tracks the same session; at every Kinect frame inside one of the 20 sequences the
//! error is the Euclidean distance from the estimated to the true elbow and wrist (both arms).
//! The **mean** is over all those frames of all 20 sequences; the **standard deviation** is that
//! of the 20 per-sequence means (sample standard deviation), as Table 1 reports it.
//!
//! An arm is scored only on the frames where the method gave a pose for it: a method that gives
//! none for an arm (IMU only, on an arm without IMUs) has no figures for that arm, and one that
//! gives none for either arm has no figures at all ([`MethodResult::total`] is `None`: not
//! applicable), rather than a zero that reads as perfect.
//!
//! # Several people
//!
//! The session's events go through [`limbfuse::people::People`], as an app's would, with every
//! IMU set of the session (rule [`limbfuse::people::WearerRule::Auto`]), so the evaluation also
//! scores the routing. Person `p` ([`evaluate_person`]; [`evaluate`] scores the first user) is
//! scored on their own frames (their [`crate::TruthFrame`]s), with the tracker of whoever the
//! router says wears their IMU set: a router that gave the IMUs to somebody else is scored on
//! that person's pose against this one's truth, and a frame while nobody wears the set is not
//! scored (it shows in [`MethodResult::frames`]). Somebody without IMUs is scored with their own
//! body's tracker. With one person in view the router hands every event to that person's
//! tracker, so the figures are those of one [`limbfuse::fusion::LimbTracker`] on the session,
//! to the last bit.

use limbfuse::fusion::{ArmPose, FusionMethod};
use limbfuse::people::{ImuSet, People};
use limbfuse::{ImuPlacement, LimbFuseConfig, SensorEvent, Side};

use crate::body::TrunkMotion;
use crate::imu::SensorMounting;
use crate::protocol::CalibrationPose;
use crate::{SimSession, TruthFrame};

/// Mean and standard deviation of one joint's error, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointError {
    /// Mean over all scored frames.
    pub mean_m: f64,
    /// Standard deviation of the per-sequence means.
    pub std_m: f64,
}

/// One arm's errors, or both arms' together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmResult {
    /// Elbow error.
    pub elbow: JointError,
    /// Wrist error.
    pub wrist: JointError,
    /// Frames scored: each arm's frames counted once, so both arms on 3000 frames are 6000.
    pub arm_frames: usize,
}

/// One method's result on one session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodResult {
    /// The method.
    pub method: FusionMethod,
    /// Elbow and wrist error over every arm with data; `None` when the method gave no pose for
    /// either arm on any scored frame (not applicable).
    pub total: Option<ArmResult>,
    /// Left and right arm on their own; `None` for an arm the method gave no pose for.
    pub arms: [Option<ArmResult>; 2],
    /// Frames scored: the Kinect frames inside a sequence on which the method gave a pose for at
    /// least one arm.
    pub frames: usize,
}

impl MethodResult {
    /// Whether the method produced any figures (a pose for some arm on some scored frame).
    pub fn is_applicable(&self) -> bool {
        self.total.is_some()
    }

    /// One arm's result.
    pub fn arm(&self, side: Side) -> Option<&ArmResult> {
        self.arms[side as usize].as_ref()
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    elbow: f64,
    wrist: f64,
    count: usize,
}

impl Sums {
    fn add(&mut self, other: &Sums) {
        self.elbow += other.elbow;
        self.wrist += other.wrist;
        self.count += other.count;
    }
}

/// Mean over every frame, standard deviation of the per-sequence means; `None` without data.
fn summarise(per_sequence: &[Sums]) -> Option<ArmResult> {
    let total = per_sequence.iter().fold(Sums::default(), |mut a, s| {
        a.add(s);
        a
    });
    if total.count == 0 {
        return None;
    }
    let stats = |pick: fn(&Sums) -> f64| {
        let means: Vec<f64> = per_sequence
            .iter()
            .filter(|s| s.count > 0)
            .map(|s| pick(s) / s.count as f64)
            .collect();
        let n = means.len() as f64;
        let centre = means.iter().sum::<f64>() / n.max(1.0);
        let var = means.iter().map(|m| (m - centre).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        JointError {
            mean_m: pick(&total) / total.count as f64,
            std_m: var.sqrt(),
        }
    };
    Some(ArmResult {
        elbow: stats(|s| s.elbow),
        wrist: stats(|s| s.wrist),
        arm_frames: total.count,
    })
}

/// The router an app would run on `session`: every IMU set of it, worn by rule `Auto`, the
/// wearers tracked with `method`.
pub fn router(session: &SimSession, method: FusionMethod, config: &LimbFuseConfig) -> People {
    let sets = session
        .imu_sets
        .iter()
        .map(|set| ImuSet::new(set.clone()))
        .collect();
    People::new(method, config, sets)
}

/// Runs `method` over `session` and scores the first user (person 0, the wearer of IMU set 0).
pub fn evaluate(
    session: &SimSession,
    method: FusionMethod,
    config: &LimbFuseConfig,
) -> MethodResult {
    evaluate_person(session, method, config, 0)
}

/// Runs `method` over `session`, routed as an app would route it ([`router`]), and scores
/// `person` (an index into [`SimSession::people`]; see the module docs).
///
/// # Panics
///
/// When `person` is not one of the session's people.
pub fn evaluate_person(
    session: &SimSession,
    method: FusionMethod,
    config: &LimbFuseConfig,
    person: usize,
) -> MethodResult {
    let sequences = session.people[person]
        .protocol
        .as_ref()
        .map_or(0, |protocol| protocol.sequences.len());
    // Per sequence: both arms in the order they come (the totals, summed as they always were so
    // the figures stay the same to the last bit), and each arm alone.
    let mut per_sequence = vec![Sums::default(); sequences];
    let mut per_arm = [
        vec![Sums::default(); sequences],
        vec![Sums::default(); sequences],
    ];
    let mut frames = 0;
    for_each_scored_frame(session, method, config, person, |truth, sequence, arms| {
        let mut any = false;
        for side in [Side::Left, Side::Right] {
            let Some(pose) = &arms[side as usize] else {
                continue;
            };
            any = true;
            let arm = &truth.arms[side as usize];
            let (elbow, wrist) = (
                pose.elbow.as_dvec3().distance(arm.elbow),
                pose.wrist.as_dvec3().distance(arm.wrist),
            );
            for sums in [
                &mut per_sequence[sequence],
                &mut per_arm[side as usize][sequence],
            ] {
                sums.elbow += elbow;
                sums.wrist += wrist;
                sums.count += 1;
            }
        }
        frames += usize::from(any);
    });
    MethodResult {
        method,
        total: summarise(&per_sequence),
        arms: [summarise(&per_arm[0]), summarise(&per_arm[1])],
        frames,
    }
}

/// Runs `method` over `session` as [`evaluate_person`] does and hands `visit` every frame it
/// scores for `person`: the truth, the sequence it falls in, and the method's two arms (left,
/// right; `None` where it gave none).
///
/// # Panics
///
/// When `person` is not one of the session's people.
pub fn for_each_scored_frame(
    session: &SimSession,
    method: FusionMethod,
    config: &LimbFuseConfig,
    person: usize,
    mut visit: impl FnMut(&TruthFrame, usize, [Option<ArmPose>; 2]),
) {
    let who = &session.people[person];
    let mut people = router(session, method, config);
    let mut frame = 0;
    for event in &session.events {
        people.process(event);
        if !matches!(event, SensorEvent::Skeleton(_)) {
            continue;
        }
        let truth = &session.truth[frame];
        frame += 1;
        if truth.person != person {
            continue;
        }
        let Some(sequence) = truth.sequence else {
            continue;
        };
        let body = match who.imu_set {
            Some(set) => people.wearer(set),
            None => Some(truth.body_id),
        };
        let Some(tracker) = body.and_then(|id| people.tracker(id)) else {
            continue;
        };
        visit(
            truth,
            sequence,
            [tracker.arm(Side::Left), tracker.arm(Side::Right)],
        );
    }
}

/// The scored frames of the first user on which `method` had the arms the wrong way round: both
/// arms given, and their elbows and wrists together nearer the other arm's truth than their own.
pub fn left_right_swaps(
    session: &SimSession,
    method: FusionMethod,
    config: &LimbFuseConfig,
) -> usize {
    let mut swaps = 0;
    for_each_scored_frame(session, method, config, 0, |truth, _, arms| {
        let [Some(left), Some(right)] = arms else {
            return;
        };
        let distance = |pose: &ArmPose, arm: &crate::body::ArmTruth| {
            pose.elbow.as_dvec3().distance(arm.elbow) + pose.wrist.as_dvec3().distance(arm.wrist)
        };
        let [true_left, true_right] = &truth.arms;
        let kept = distance(&left, true_left) + distance(&right, true_right);
        let swapped = distance(&left, true_right) + distance(&right, true_left);
        swaps += usize::from(swapped < kept);
    });
    swaps
}

/// Every method on one session.
pub fn evaluate_all(session: &SimSession, config: &LimbFuseConfig) -> Vec<MethodResult> {
    FusionMethod::ALL
        .iter()
        .map(|&m| evaluate(session, m, config))
        .collect()
}

/// Whether and how the trunk moves in [`PaperConditions`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum TrunkCondition {
    /// Still, as in the paper (the default).
    #[default]
    Off,
    /// Leaning, twisting, swaying and stepping while standing ([`TrunkMotion::default`]).
    Standing,
    /// Leaning, twisting and swaying on a chair ([`TrunkMotion::seated`]).
    Seated,
}

impl TrunkCondition {
    /// The name the CLI and reports spell: `"off"`, `"standing"` or `"seated"`.
    pub fn name(self) -> &'static str {
        match self {
            TrunkCondition::Off => "off",
            TrunkCondition::Standing => "standing",
            TrunkCondition::Seated => "seated",
        }
    }

    /// The simulator's trunk motion for this condition.
    pub fn motion(self) -> Option<TrunkMotion> {
        match self {
            TrunkCondition::Off => None,
            TrunkCondition::Standing => Some(TrunkMotion::default()),
            TrunkCondition::Seated => Some(TrunkMotion::seated()),
        }
    }
}

/// Which arms wear IMUs (two each, upper arm and forearm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ArmsWithImus {
    /// Both arms, the four IMUs of the paper (the default).
    #[default]
    Both,
    /// The left arm only (devices 0 and 1).
    Left,
    /// The right arm only (devices 2 and 3).
    Right,
    /// No IMU at all: Kinect alone.
    None,
}

impl ArmsWithImus {
    /// The name the CLI and reports spell: `"both"`, `"left"`, `"right"` or `"none"`.
    pub fn name(self) -> &'static str {
        match self {
            ArmsWithImus::Both => "both",
            ArmsWithImus::Left => "left",
            ArmsWithImus::Right => "right",
            ArmsWithImus::None => "none",
        }
    }

    /// Whether the arm of `side` wears IMUs.
    pub fn includes(self, side: Side) -> bool {
        match self {
            ArmsWithImus::Both => true,
            ArmsWithImus::Left => side == Side::Left,
            ArmsWithImus::Right => side == Side::Right,
            ArmsWithImus::None => false,
        }
    }

    /// The IMUs worn, numbered as [`ImuPlacement::both_arms`] numbers them whichever are left
    /// out (left upper arm 0, left forearm 1, right upper arm 2, right forearm 3).
    pub fn placements(self) -> Vec<ImuPlacement> {
        ImuPlacement::both_arms()
            .into_iter()
            .filter(|p| self.includes(p.side))
            .collect()
    }
}

/// The mounting movement's duration under [`PaperConditions::mounting`], s: 1.5 s down, 1.5 s up.
pub const MOUNTING_RAISE_S: f64 = 3.0;

/// The conditions of one run of the paper's protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperConditions {
    /// Seed of the simulated session.
    pub seed: u64,
    /// Distance from the camera to the subject, m.
    pub distance_m: f64,
    /// The subject's rotation to the camera during the 20 sequences, degrees. The subject
    /// calibrates facing the camera, as a user is told to, and turns to this angle in the half
    /// second before the first sequence.
    pub facing_deg: f64,
    /// The IMUs' sample rate, Hz.
    pub imu_rate_hz: f64,
    /// Whether the trunk moves during the sequences (see [`crate::body`]).
    pub trunk_motion: TrunkCondition,
    /// The camera's latency, s (sets [`crate::kinect::KinectModel::latency_s`]; the fusion
    /// methods are not told, they run with their configured latency).
    pub kinect_latency_s: f64,
    /// Which arms wear IMUs.
    pub imus: ArmsWithImus,
    /// The arms' pose during the calibration hold.
    pub calibration_pose: CalibrationPose,
    /// How the IMUs are worn, and whether the user makes the mounting movement: `None` (the
    /// paper's protocol, sensors aligned), or either mounting with the arms dropped and raised
    /// again after calibration ([`crate::protocol::ProtocolTiming::mounting_raise_s`], 3 s).
    pub mounting: Option<SensorMounting>,
}

impl Default for PaperConditions {
    fn default() -> Self {
        PaperConditions {
            seed: 1,
            distance_m: 2.0,
            facing_deg: 0.0,
            imu_rate_hz: 100.0,
            trunk_motion: TrunkCondition::Off,
            kinect_latency_s: crate::kinect::KinectModel::default().latency_s,
            imus: ArmsWithImus::Both,
            calibration_pose: CalibrationPose::Tpose,
            mounting: None,
        }
    }
}

impl PaperConditions {
    /// The simulator configuration for these conditions (every other parameter at its default).
    pub fn sim_config(&self) -> crate::SimConfig {
        let mut config = crate::SimConfig {
            seed: self.seed,
            ..crate::SimConfig::default()
        };
        config.timing.calibration_pose = self.calibration_pose;
        if let Some(mounting) = self.mounting {
            config.timing.mounting_raise_s = MOUNTING_RAISE_S;
            config.imu.mounting = mounting;
        }
        let first = config.timing.first_sequence_s();
        config.facing = if self.facing_deg == 0.0 {
            crate::body::Facing::Constant(0.0)
        } else {
            crate::body::Facing::Keyframes(vec![(first - 0.5, 0.0), (first, self.facing_deg)])
        };
        config.subject.distance_m = self.distance_m;
        config.imu.rate_hz = self.imu_rate_hz;
        config.kinect.latency_s = self.kinect_latency_s;
        config.placements = self.imus.placements();
        config.trunk = self.trunk_motion.motion();
        config
    }
}

/// Simulates the protocol under `conditions` and scores every method on it.
///
/// With sensors worn at random ([`PaperConditions::mounting`]), the limbfuse method is told so
/// ([`limbfuse::mounting::Mounting::Find`]); the paper's methods have no mounting calibration and
/// assume x along the bone.
pub fn run_paper(conditions: &PaperConditions, config: &LimbFuseConfig) -> Vec<MethodResult> {
    let session = crate::simulate(&conditions.sim_config());
    let mut config = config.clone();
    if conditions.mounting == Some(SensorMounting::Random) {
        config.fusion.mounting = limbfuse::mounting::Mounting::Find;
    }
    evaluate_all(&session, &config)
}

/// One point of a sweep: its conditions and every method's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// The conditions.
    pub conditions: PaperConditions,
    /// Every method's result, in [`FusionMethod::ALL`] order.
    pub results: Vec<MethodResult>,
}

/// Runs the protocol at every combination of `distances_m` and `facings_deg`, on as many threads
/// as the machine has (the results do not depend on how many).
pub fn run_sweep(
    base: &PaperConditions,
    distances_m: &[f64],
    facings_deg: &[f64],
    config: &LimbFuseConfig,
) -> Vec<SweepPoint> {
    let grid: Vec<PaperConditions> = distances_m
        .iter()
        .flat_map(|&d| {
            facings_deg.iter().map(move |&f| PaperConditions {
                distance_m: d,
                facing_deg: f,
                ..*base
            })
        })
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(grid.len().max(1));
    let mut points: Vec<Option<SweepPoint>> = vec![None; grid.len()];
    std::thread::scope(|scope| {
        for (worker, chunk) in points
            .chunks_mut(grid.len().div_ceil(threads).max(1))
            .enumerate()
        {
            let grid = &grid;
            scope.spawn(move || {
                let start = worker * grid.len().div_ceil(threads).max(1);
                for (offset, slot) in chunk.iter_mut().enumerate() {
                    let conditions = grid[start + offset];
                    *slot = Some(SweepPoint {
                        conditions,
                        results: run_paper(&conditions, config),
                    });
                }
            });
        }
    });
    points.into_iter().flatten().collect()
}
