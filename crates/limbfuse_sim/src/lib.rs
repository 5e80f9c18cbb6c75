//! # limbfuse_sim
//!
//! Sensor data with a known truth, for tests, demos and the evaluation. One call,
//! [`simulate`], plays the paper's protocol (§4.3: four upper-limb moves from T-pose, five
//! repetitions each) on a simulated subject and returns what a Kinect v1 and four MPU-6050s would
//! have reported, in time order, beside the truth at every Kinect frame.
//!
//! - [`body`]: the subject, where it stands and how it is turned, and, if asked, how its trunk
//!   leans, twists and steps; joint positions and segment orientations at any instant.
//! - [`protocol`]: the four moves, their timing, minimum-jerk transitions.
//! - [`kinect`]: the Kinect v1 model (depth error of eq. 2, jitter, wander, occlusion, the far
//!   arm beyond 50° of facing, latency).
//! - [`imu`]: the MPU-6050 model (noise densities, bias drifting with temperature, eq. 4's gain,
//!   warm-up, misalignment, the specific force of the real motion).
//! - [`posed`]: noiseless camera frames of a user standing in a chosen pose (scripted demos).
//! - [`scene`]: who else is in the view, and when the camera renames the user: a
//!   re-identification, a second user with their own IMUs, a passer-by without any.
//! - [`eval`]: the paper's evaluation of every fusion method on simulated sessions.
//!
//! Seeded and deterministic: the same [`SimConfig`] gives the same session, bit for bit.
//!
//! ```
//! use limbfuse_sim::{SimConfig, simulate};
//!
//! let session = simulate(&SimConfig::default());
//! assert_eq!(session.protocol.sequences.len(), 20);
//! assert!(session.events.len() > 40_000); // 4 IMUs at 100 Hz and Kinect at 30 Hz for 114 s
//! ```
#![warn(missing_docs)]

pub mod body;
pub mod eval;
pub mod imu;
pub mod kinect;
pub mod posed;
pub mod protocol;
pub mod rng;
pub mod scene;

use limbfuse::{ImuPlacement, SensorEvent};

use body::{ArmTruth, BodyState, Facing, Subject, TrunkMotion, TrunkPath, moving_body_state};
use imu::{ImuModel, SimImu};
use kinect::{KinectCamera, KinectModel};
use protocol::{Protocol, ProtocolTiming};
use rng::SimRng;
use scene::{FIRST_BODY_ID, PASSER_BY_STREAM, SECOND_USER_STREAM, Scene, Walk};

/// Everything that defines a simulated session.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The seed of every random draw.
    pub seed: u64,
    /// The subject's body and placement.
    pub subject: Subject,
    /// The subject's rotation to the camera over time.
    pub facing: Facing,
    /// The protocol's timing.
    pub timing: ProtocolTiming,
    /// The camera.
    pub kinect: KinectModel,
    /// The IMUs (all share the model; each draws its own errors).
    pub imu: ImuModel,
    /// The IMUs worn: which device is on which segment (default the four of
    /// [`ImuPlacement::both_arms`]). Each device draws its errors from stream `1 + device_id`, so
    /// leaving one out does not change the others.
    pub placements: Vec<ImuPlacement>,
    /// How the first user's trunk moves during the sequences (default `None`: it stands still,
    /// as in the paper; see [`body`]'s docs).
    pub trunk: Option<TrunkMotion>,
    /// Who else is in the view, and whether the camera renames the first user (default: nobody,
    /// never; see [`scene`]). The first user's frames and samples are the same whatever it holds,
    /// but for the body id a re-identification gives.
    pub scene: Scene,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 1,
            subject: Subject::default(),
            facing: Facing::default(),
            timing: ProtocolTiming::default(),
            kinect: KinectModel::default(),
            imu: ImuModel::default(),
            placements: ImuPlacement::both_arms(),
            trunk: None,
            scene: Scene::default(),
        }
    }
}

/// The truth at one Kinect frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthFrame {
    /// The frame's timestamp, s.
    pub timestamp: f64,
    /// The protocol sequence under way, if any (in the protocol of the person seen, see
    /// [`SimPerson::protocol`]).
    pub sequence: Option<usize>,
    /// The facing angle, degrees.
    pub facing_deg: f64,
    /// Left and right arm.
    pub arms: [ArmTruth; 2],
    /// Whose frame it is: an index into [`SimSession::people`] (0, the first user, in a session
    /// without a [`Scene`]).
    pub person: usize,
    /// The body id the frame carries.
    pub body_id: u32,
}

/// What part someone plays in a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Plays the protocol, wearing IMUs.
    User,
    /// Walks through the view, without IMUs.
    PasserBy,
}

/// Someone the camera sees in a session.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPerson {
    /// What part they play.
    pub role: Role,
    /// The protocol they play: [`TruthFrame::sequence`] indexes its sequences (`None` for a
    /// passer-by).
    pub protocol: Option<Protocol>,
    /// The IMU set they wear, an index into [`SimSession::imu_sets`] (`None` for a passer-by).
    pub imu_set: Option<usize>,
    /// The body ids the camera gives them, each with the time from which it does, in time order.
    pub body_ids: Vec<(f64, u32)>,
}

impl SimPerson {
    /// The body id the camera gives them at `t`.
    pub fn body_id_at(&self, t: f64) -> u32 {
        let later = self.body_ids.partition_point(|(from, _)| *from <= t);
        self.body_ids[later.saturating_sub(1)].1
    }
}

/// A simulated session: the sensor stream and the truth.
#[derive(Debug, Clone)]
pub struct SimSession {
    /// The protocol the first user plays.
    pub protocol: Protocol,
    /// Which IMU the first user wears on which segment: IMU set 0, the set the paper's
    /// evaluation scores.
    pub placements: Vec<ImuPlacement>,
    /// Every IMU set in the session, set `i` worn by the person whose [`SimPerson::imu_set`] is
    /// `i`: set 0 is [`SimSession::placements`], set 1 the [`scene::SecondUser`]'s.
    pub imu_sets: Vec<Vec<ImuPlacement>>,
    /// Everyone the camera sees: the first user, then the second user, then the passer-by, as
    /// far as the [`Scene`] has them ([`TruthFrame::person`] indexes this).
    pub people: Vec<SimPerson>,
    /// Every skeleton frame and IMU sample, in timestamp order.
    pub events: Vec<SensorEvent>,
    /// The truth at each skeleton frame, in the same order as the frames.
    pub truth: Vec<TruthFrame>,
    /// The simulated devices of every set, with their drawn errors.
    pub imus: Vec<SimImu>,
    /// The first user's trunk path, when the trunk moves.
    pub trunk: Option<TrunkPath>,
    /// How long the camera and the IMUs run, s: the longest protocol (the first user's but for a
    /// second user who starts later; whoever has finished holds the T-pose).
    pub duration_s: f64,
}

impl SimSession {
    /// The session `person` would have given alone in the view: their frames, the samples of
    /// the IMUs they wear and their truth, all else left out. They become person 0 and their IMU
    /// set set 0, so [`eval::evaluate`] scores them. Every person's frames and samples come from
    /// their own random streams, so this is bit for bit what the simulator gives with that
    /// person alone (for the first user: the same seed with no [`Scene`], but for the body ids of
    /// a re-identification and the time the session runs).
    ///
    /// # Panics
    ///
    /// When `person` is not one of [`SimSession::people`].
    pub fn only(&self, person: usize) -> SimSession {
        let who = &self.people[person];
        let set = who
            .imu_set
            .map(|s| self.imu_sets[s].clone())
            .unwrap_or_default();
        let worn = |id: u32| set.iter().any(|p| p.device_id == id);
        let mut frame = 0;
        let events = self
            .events
            .iter()
            .filter(|e| match e {
                SensorEvent::Skeleton(_) => {
                    let theirs = self.truth[frame].person == person;
                    frame += 1;
                    theirs
                }
                SensorEvent::Imu(sample) => worn(sample.device_id),
                SensorEvent::Orientation(sample) => worn(sample.device_id),
                // Everyone stands on the camera's floor.
                SensorEvent::Floor(_) => true,
            })
            .cloned()
            .collect();
        SimSession {
            protocol: who
                .protocol
                .clone()
                .unwrap_or_else(|| self.protocol.clone()),
            placements: set.clone(),
            imu_sets: if who.imu_set.is_some() {
                vec![set.clone()]
            } else {
                Vec::new()
            },
            people: vec![SimPerson {
                imu_set: who.imu_set.map(|_| 0),
                ..who.clone()
            }],
            events,
            truth: self
                .truth
                .iter()
                .filter(|t| t.person == person)
                .map(|t| TruthFrame {
                    person: 0,
                    ..t.clone()
                })
                .collect(),
            imus: self
                .imus
                .iter()
                .filter(|i| worn(i.placement.device_id))
                .cloned()
                .collect(),
            trunk: if person == 0 {
                self.trunk.clone()
            } else {
                None
            },
            duration_s: self.duration_s,
        }
    }
}

/// The seed's stream for the trunk's motion (the camera draws from 0, the IMUs from 1 + device
/// id; [`scene`] lists the streams of the other people).
pub const TRUNK_STREAM: u64 = 100;

/// Simulates the paper's protocol, with whoever else the [`Scene`] puts in the view.
///
/// # Panics
///
/// When two people of the scene would share a body id, or two IMUs a device id: a session where
/// the camera or the IMUs cannot tell people apart is not one the simulator can make.
pub fn simulate(config: &SimConfig) -> SimSession {
    let scene = &config.scene;
    let protocol = Protocol::paper(config.timing);
    let subject = &config.subject;
    let trunk = config.trunk.as_ref().map(|motion| {
        TrunkPath::new(
            motion,
            subject,
            protocol.timing.first_sequence_s(),
            protocol.duration_s,
            SimRng::stream(config.seed, TRUNK_STREAM),
        )
    });
    let state = |t: f64| moving_body_state(subject, &protocol, &config.facing, trunk.as_ref(), t);
    let second = scene
        .second_user
        .as_ref()
        .map(|user| (user, user.protocol(config.timing, config.seed)));
    let second_state = |t: f64| {
        second
            .as_ref()
            .map(|(user, p)| moving_body_state(&user.subject, p, &user.facing, None, t))
    };
    let passer_by = scene.passer_by.as_ref().map(|p| {
        (
            p,
            Walk::new(p, SimRng::stream(config.seed, PASSER_BY_STREAM)),
        )
    });
    let duration_s = second.as_ref().map_or(protocol.duration_s, |(_, p)| {
        protocol.duration_s.max(p.duration_s)
    });

    let mut people = vec![SimPerson {
        role: Role::User,
        protocol: Some(protocol.clone()),
        imu_set: Some(0),
        body_ids: std::iter::once((0.0, FIRST_BODY_ID))
            .chain(scene.reidentification.map(|r| (r.at_s, r.body_id)))
            .collect(),
    }];
    let mut imu_sets = vec![config.placements.clone()];
    if let Some((user, p)) = &second {
        people.push(SimPerson {
            role: Role::User,
            protocol: Some(p.clone()),
            imu_set: Some(1),
            body_ids: vec![(0.0, user.body_id)],
        });
        imu_sets.push(user.placements.clone());
    }
    if let Some((p, _)) = &passer_by {
        people.push(SimPerson {
            role: Role::PasserBy,
            protocol: None,
            imu_set: None,
            body_ids: vec![(p.start_s, p.body_id)],
        });
    }
    let mut ids: Vec<u32> = people
        .iter()
        .flat_map(|p| p.body_ids.iter().map(|(_, id)| *id))
        .collect();
    ids.sort_unstable();
    assert!(
        ids.windows(2).all(|w| w[0] != w[1]),
        "two people of the scene share a body id: {ids:?}"
    );
    let mut devices: Vec<u32> = imu_sets.iter().flatten().map(|p| p.device_id).collect();
    devices.sort_unstable();
    assert!(
        devices.windows(2).all(|w| w[0] != w[1]),
        "two IMUs share a device id: {devices:?}"
    );
    let second_person = second.as_ref().map(|_| 1);
    let passer_person = people.len() - 1;

    let mut events = Vec::new();
    let mut truth = Vec::new();
    // One camera state per body: each person's noise comes from their own stream, so nobody's
    // frames change with who else is in the view.
    let mut camera = KinectCamera::new(config.kinect.clone(), SimRng::stream(config.seed, 0));
    let mut second_camera = KinectCamera::new(
        config.kinect.clone(),
        SimRng::stream(config.seed, SECOND_USER_STREAM + 1),
    );
    let mut passer_camera = KinectCamera::new(
        config.kinect.clone(),
        SimRng::stream(config.seed, PASSER_BY_STREAM + 1),
    );
    let latency = config.kinect.latency_s;
    let frames = (duration_s * config.kinect.rate_hz).floor() as usize;
    let mut see = |camera: &mut KinectCamera,
                   t: f64,
                   seen: &BodyState,
                   now: &BodyState,
                   person: usize,
                   sequence: Option<usize>| {
        let body_id = people[person].body_id_at(t);
        let mut frame = camera.frame(t, seen);
        frame.body_id = body_id;
        events.push(SensorEvent::Skeleton(Box::new(frame)));
        truth.push(TruthFrame {
            timestamp: t,
            sequence,
            facing_deg: now.facing_deg,
            arms: now.arms,
            person,
            body_id,
        });
    };
    for k in 0..frames {
        let t = k as f64 / config.kinect.rate_hz;
        let lost = scene
            .reidentification
            .is_some_and(|r| t >= r.at_s - r.gap_s && t < r.at_s);
        if !lost {
            let (seen, now) = (state(t - latency), state(t));
            see(&mut camera, t, &seen, &now, 0, protocol.sequence_at(t));
        }
        if let (Some(person), Some(seen), Some(now)) =
            (second_person, second_state(t - latency), second_state(t))
        {
            let sequence = second.as_ref().and_then(|(_, p)| p.sequence_at(t));
            see(&mut second_camera, t, &seen, &now, person, sequence);
        }
        if let Some((p, walk)) = &passer_by
            && p.in_view(t)
        {
            let (seen, now) = (walk.state_at(t - latency), walk.state_at(t));
            see(&mut passer_camera, t, &seen, &now, passer_person, None);
        }
    }

    let placements = config.placements.clone();
    let mut imus = Vec::new();
    let mut sample_all =
        |set: &[ImuPlacement], lengths: (f64, f64), state: &dyn Fn(f64) -> BodyState| {
            let mut worn: Vec<SimImu> = set
                .iter()
                .map(|p| {
                    let stream = SimRng::stream(config.seed, 1 + u64::from(p.device_id));
                    SimImu::new(&config.imu, *p, stream)
                })
                .collect();
            let h = 0.002;
            for imu in worn.iter_mut() {
                let count = ((duration_s - imu.phase_s) * config.imu.rate_hz).floor() as usize;
                for i in 0..count {
                    let t = imu.phase_s + i as f64 / config.imu.rate_hz;
                    let bodies = [state(t - h), state(t), state(t + h)];
                    let sample = imu.sample(
                        &config.imu,
                        t,
                        h,
                        [&bodies[0], &bodies[1], &bodies[2]],
                        lengths,
                    );
                    events.push(SensorEvent::Imu(sample));
                }
            }
            imus.extend(worn);
        };
    sample_all(
        &placements,
        (subject.upper_arm_m, subject.forearm_m),
        &state,
    );
    if let Some((user, p)) = &second {
        let state = |t: f64| moving_body_state(&user.subject, p, &user.facing, None, t);
        sample_all(
            &user.placements,
            (user.subject.upper_arm_m, user.subject.forearm_m),
            &state,
        );
    }
    // Stable: a skeleton frame and an IMU sample at the same instant keep that order, and frames
    // of the same instant stay in person order.
    events.sort_by(|a, b| a.timestamp().total_cmp(&b.timestamp()));

    SimSession {
        protocol,
        placements,
        imu_sets,
        people,
        events,
        truth,
        imus,
        trunk,
        duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_session_bit_for_bit() {
        let a = simulate(&SimConfig::default());
        let b = simulate(&SimConfig::default());
        assert_eq!(a.events, b.events);
        let c = simulate(&SimConfig {
            seed: 2,
            ..SimConfig::default()
        });
        assert_ne!(a.events, c.events);
    }

    #[test]
    fn trunk_motion_keeps_the_calibration_and_moves_what_every_sensor_sees_after_it() {
        let still = simulate(&SimConfig::default());
        let config = SimConfig {
            trunk: Some(TrunkMotion::default()),
            ..SimConfig::default()
        };
        let moving = simulate(&config);
        assert_eq!(moving.events.len(), still.events.len());
        let start = moving.protocol.timing.first_sequence_s();
        let split = |s: &SimSession| s.events.partition_point(|e| e.timestamp() < start - 0.1);
        assert_eq!(split(&moving), split(&still));
        let n = split(&still);
        assert_eq!(moving.events[..n], still.events[..n]);
        // After it, the camera and every IMU see something else.
        for device in 0..4 {
            let differs = moving.events[n..]
                .iter()
                .zip(&still.events[n..])
                .any(|(a, b)| {
                    matches!((a, b), (SensorEvent::Imu(x), SensorEvent::Imu(y))
                    if x.device_id == device && y.device_id == device && x.gyro != y.gyro)
                });
            assert!(differs, "IMU {device} feels the trunk");
        }
        assert_eq!(simulate(&config).events, moving.events);
        let other = simulate(&SimConfig {
            seed: 2,
            ..config.clone()
        });
        assert_ne!(other.trunk, moving.trunk);
    }

    #[test]
    fn the_imus_worn_are_the_ones_simulated_with_their_own_noise() {
        let both = simulate(&SimConfig::default());
        let right: Vec<ImuPlacement> = ImuPlacement::both_arms()
            .into_iter()
            .filter(|p| p.side == limbfuse::Side::Right)
            .collect();
        let only = simulate(&SimConfig {
            placements: right.clone(),
            ..SimConfig::default()
        });
        assert_eq!(only.placements, right);
        let imu = |s: &SimSession, id: u32| -> Vec<SensorEvent> {
            s.events
                .iter()
                .filter(|e| matches!(e, SensorEvent::Imu(i) if i.device_id == id))
                .cloned()
                .collect()
        };
        assert!(imu(&only, 0).is_empty() && imu(&only, 1).is_empty());
        // Devices 2 and 3 keep their ids and their noise.
        assert_eq!(imu(&only, 2), imu(&both, 2));
        assert_eq!(imu(&only, 3), imu(&both, 3));
    }

    #[test]
    #[should_panic(expected = "share a body id")]
    fn a_scene_whose_people_share_a_body_id_is_refused() {
        simulate(&SimConfig {
            scene: Scene {
                reidentification: Some(scene::Reidentification::at(10.0, 2)),
                second_user: Some(scene::SecondUser::default()),
                ..Scene::default()
            },
            ..SimConfig::default()
        });
    }

    #[test]
    fn the_body_id_follows_the_reidentification() {
        let person = SimPerson {
            role: Role::User,
            protocol: None,
            imu_set: Some(0),
            body_ids: vec![(0.0, 1), (40.0, 2)],
        };
        assert_eq!(person.body_id_at(0.0), 1);
        assert_eq!(person.body_id_at(39.99), 1);
        assert_eq!(person.body_id_at(40.0), 2);
        assert_eq!(person.body_id_at(100.0), 2);
    }

    #[test]
    fn events_are_in_time_order_and_rates_are_right() {
        let s = simulate(&SimConfig::default());
        assert!(
            s.events
                .windows(2)
                .all(|w| w[0].timestamp() <= w[1].timestamp())
        );
        let frames = s
            .events
            .iter()
            .filter(|e| matches!(e, SensorEvent::Skeleton(_)))
            .count();
        assert_eq!(frames, 114 * 30);
        assert_eq!(s.truth.len(), frames);
        let imu0 = s
            .events
            .iter()
            .filter(|e| matches!(e, SensorEvent::Imu(i) if i.device_id == 0))
            .count();
        assert!((11_399..=11_400).contains(&imu0), "{imu0}");
    }
}
