//! Consistency and accuracy figures of a fusion method over a session file (`limbfuse eval
//! session`), each user routed through [`People`] as an app would route them.
//!
//! The figures, per method and per user (the wearer of one IMU set): the standard deviation of
//! the upper-arm and forearm lengths over frames (a rigid arm has 0), the mean frame-to-frame
//! movement of elbow and wrist (jitter and motion together), and, where the file carries truth,
//! the mean distance from the true joint in the protocol's sequences, the T-pose calibration
//! left out as [`limbfuse_sim::eval`] leaves it out. On a simulated session the errors are those
//! of [`limbfuse_sim::eval::evaluate_person`].

use std::fmt;

use limbfuse::fusion::FusionMethod;
use limbfuse::glam::{DQuat, DVec3, Quat, Vec3};
use limbfuse::people::{ImuSet, People, PeopleChange};
use limbfuse::{ImuPlacement, SensorEvent, Side};
use limbfuse_io::session::Session;

use crate::stats::RunningStats;

/// Turns every IMU of `session` by its own uniformly random rotation (seeded by `seed` and the
/// device id), as if each had been strapped any way round, and tells the session's config to
/// find the mountings ([`limbfuse::mounting::Mounting::Find`]): what `limbfuse eval session
/// --mounting random` runs, so that mounting calibration is tried on real IMU signals. Raw
/// samples have their accelerometer and gyroscope turned into the new sensor frame; device
/// orientations are turned on the sensor side (`q · M`), their acceleration and rotation rate as
/// raw samples. Returns each device's rotation (new sensor frame to the recorded one).
pub fn remount_at_random(session: &mut Session, seed: u64) -> Vec<(u32, Quat)> {
    let mut mounts: Vec<(u32, Quat)> = Vec::new();
    let mut mount_of = |device_id: u32| -> Quat {
        if let Some(&(_, m)) = mounts.iter().find(|(d, _)| *d == device_id) {
            return m;
        }
        let mut rng = limbfuse_sim::rng::SimRng::stream(seed, u64::from(device_id));
        let (v, w) = (rng.gaussian3(1.0), rng.gaussian());
        let q = DQuat::from_xyzw(v.x, v.y, v.z, w);
        let m = if q.length() > 1e-9 {
            q.normalize().as_quat()
        } else {
            Quat::IDENTITY
        };
        mounts.push((device_id, m));
        m
    };
    for event in &mut session.events {
        match event {
            SensorEvent::Imu(sample) => {
                let back = mount_of(sample.device_id).inverse();
                sample.accel = back * sample.accel;
                sample.gyro = back * sample.gyro;
            }
            SensorEvent::Orientation(sample) => {
                let m = mount_of(sample.device_id);
                sample.orientation = (sample.orientation * m).normalize();
                sample.acceleration = sample.acceleration.map(|a| m.inverse() * a);
                sample.rotation_rate = sample.rotation_rate.map(|r| m.inverse() * r);
            }
            SensorEvent::Skeleton(_) | SensorEvent::Floor(_) => {}
        }
    }
    session.header.config.fusion.mounting = limbfuse::mounting::Mounting::Find;
    mounts.sort_by_key(|(d, _)| *d);
    mounts
}

/// Why a method has no figures for a user.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotApplicable {
    /// The method needs IMU samples and the session has none from the user's IMUs.
    NoImuSamples,
    /// IMU only needs samples from an IMU placed on an arm, and the session has none.
    NoArmImuSamples,
}

impl NotApplicable {
    /// The reason in words, as `limbfuse eval session` prints it.
    pub fn reason(self) -> &'static str {
        match self {
            NotApplicable::NoImuSamples => "needs IMU samples; the session has none",
            NotApplicable::NoArmImuSamples => {
                "needs IMU samples from an arm's IMUs; the session has none"
            }
        }
    }
}

impl fmt::Display for NotApplicable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.reason())
    }
}

impl std::error::Error for NotApplicable {}

/// Per-session consistency and accuracy figures for one method and one user, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionFigures {
    /// Shoulder–elbow distance, every scored arm of every scored frame.
    pub upper_arm: RunningStats,
    /// Elbow–wrist distance.
    pub forearm: RunningStats,
    /// Elbow movement since the arm's previous scored frame.
    pub elbow_jitter: RunningStats,
    /// Wrist movement since the arm's previous scored frame.
    pub wrist_jitter: RunningStats,
    /// Distance from the true elbow, on frames inside a protocol sequence (sessions with truth).
    pub elbow_error: RunningStats,
    /// Distance from the true wrist.
    pub wrist_error: RunningStats,
    /// The user's frames scored (after the calibration, on sessions with truth), whether or not
    /// the method gave a pose on them.
    pub frames: u64,
    /// The arms scored, left and right: both, except for IMU only, which is scored only on the
    /// arms with IMU samples ([`arms_with_imu_samples`]).
    pub arms: [bool; 2],
    /// What the router saw happen, with when (s).
    pub changes: Vec<(f64, PeopleChange)>,
    /// The camera's latency as the method estimated it by the session's end, s
    /// ([`limbfuse::fusion::LimbTracker::kinect_latency_estimate_s`]); `None` under the methods
    /// that do not estimate it, or where the arms never moved enough to tell.
    pub camera_latency_estimate_s: Option<f64>,
}

/// Whether `method` needs IMU samples for a pose of its own (the Kinect-only methods do not).
pub fn needs_imus(method: FusionMethod) -> bool {
    matches!(
        method,
        FusionMethod::ImuOnly
            | FusionMethod::Kalkbrenner
            | FusionMethod::Compensated
            | FusionMethod::Limbfuse
    )
}

/// Which arms (left, right) have at least one sample (raw or an orientation) from an IMU of
/// `set` placed on them.
pub fn arms_with_imu_samples(session: &Session, set: &[ImuPlacement]) -> [bool; 2] {
    let mut arms = [false; 2];
    for event in &session.events {
        if let Some(device_id) = event.device_id()
            && let Some(p) = set.iter().find(|p| p.device_id == device_id)
        {
            arms[p.side as usize] = true;
        }
    }
    arms
}

/// Why `method` has no figures for the wearer of `set`, if it has none: a method that needs
/// IMUs without a sample from the set's IMUs, or IMU only without a sample from an IMU of the set
/// on either arm, would otherwise be scored on what it made up (or on Kinect), and its figures
/// would mislead.
pub fn not_applicable(
    session: &Session,
    method: FusionMethod,
    set: &[ImuPlacement],
) -> Option<NotApplicable> {
    let any_imu = session.events.iter().any(|e| {
        e.device_id()
            .is_some_and(|id| set.iter().any(|p| p.device_id == id))
    });
    if needs_imus(method) && !any_imu {
        return Some(NotApplicable::NoImuSamples);
    }
    if method == FusionMethod::ImuOnly && arms_with_imu_samples(session, set) == [false, false] {
        return Some(NotApplicable::NoArmImuSamples);
    }
    None
}

/// Whether the camera reports more than one body id in `session` (a re-identification, a
/// passer-by, a second user).
pub fn several_bodies(session: &Session) -> bool {
    let mut first = None;
    session.events.iter().any(|e| match e {
        SensorEvent::Skeleton(frame) => *first.get_or_insert(frame.body_id) != frame.body_id,
        SensorEvent::Imu(_) | SensorEvent::Orientation(_) | SensorEvent::Floor(_) => false,
    })
}

/// Whether the router's choices matter in `session`: several body ids, or several IMU sets.
/// Without either, [`router`] hands every event to one tracker, as one
/// [`limbfuse::fusion::LimbTracker`] on the whole stream would.
pub fn has_several_people(session: &Session) -> bool {
    several_bodies(session) || session.header.imu_sets().len() > 1
}

/// The router an app would run on `session`: every IMU set of its header (set 0, the player's,
/// first), worn by rule [`limbfuse::people::WearerRule::Auto`], the wearers tracked with
/// `method` and the session's configuration.
pub fn router(session: &Session, method: FusionMethod) -> People {
    let sets = session
        .header
        .imu_sets()
        .into_iter()
        .map(ImuSet::new)
        .collect();
    People::new(method, &session.header.config, sets)
}

/// Runs `method` over `session`, routed through [`router`], and measures the wearer of IMU set
/// `set` (the user, person `set` of a simulated session), on every skeleton frame of theirs
/// after calibration; `Err` with the reason where the method is not applicable to them. IMU
/// only is measured only on the arms that have IMU samples.
///
/// A frame is the user's when its truth record says so (simulated sessions: the figures show a
/// router that gave the IMUs to somebody else, scored against the user's truth), else when it
/// carries the body id the router says wears the set. With one person and one set this is one
/// tracker on every frame.
pub fn measure(
    session: &Session,
    method: FusionMethod,
    set: usize,
) -> Result<SessionFigures, NotApplicable> {
    let sets = session.header.imu_sets();
    let placements = sets.get(set).map_or(&[][..], Vec::as_slice);
    if let Some(reason) = not_applicable(session, method, placements) {
        return Err(reason);
    }
    let scored = if method == FusionMethod::ImuOnly {
        arms_with_imu_samples(session, placements)
    } else {
        [true, true]
    };
    let mut people = router(session, method);
    let mut f = SessionFigures {
        upper_arm: RunningStats::default(),
        forearm: RunningStats::default(),
        elbow_jitter: RunningStats::default(),
        wrist_jitter: RunningStats::default(),
        elbow_error: RunningStats::default(),
        wrist_error: RunningStats::default(),
        frames: 0,
        arms: scored,
        changes: Vec::new(),
        camera_latency_estimate_s: None,
    };
    let mut previous: [Option<(Vec3, Vec3)>; 2] = [None, None];
    // The first truth record not before the frame being scored.
    let mut next_truth = 0;
    let start = session.events.first().map_or(0.0, |e| e.timestamp());
    // Simulated sessions are scored as `eval paper` scores them, after the T-pose; real recordings
    // (often a few seconds long, with no T-pose) on every frame.
    let skip = if session.header.has_truth {
        session.header.config.fusion.calibration_s + 0.5
    } else {
        0.0
    };
    for event in &session.events {
        people.process(event);
        f.changes.extend(
            people
                .take_changes()
                .into_iter()
                .map(|c| (event.timestamp(), c)),
        );
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        let truth = &session.truth;
        while truth
            .get(next_truth)
            .is_some_and(|t| t.timestamp < frame.timestamp)
        {
            next_truth += 1;
        }
        // Several bodies share an instant: the frame's own record is the one of its body.
        let here = truth[next_truth.min(truth.len())..]
            .iter()
            .take_while(|t| t.timestamp == frame.timestamp)
            .find(|t| t.body_id == frame.body_id);
        let wearer = people.wearer(set);
        let theirs = match here {
            Some(t) => t.person as usize == set,
            None => wearer == Some(frame.body_id),
        };
        if !theirs || frame.timestamp - start < skip {
            continue;
        }
        f.frames += 1;
        let Some(tracker) = wearer.and_then(|id| people.tracker(id)) else {
            continue;
        };
        for side in [Side::Left, Side::Right] {
            if !scored[side as usize] {
                continue;
            }
            let Some(arm) = tracker.arm(side) else {
                continue;
            };
            f.upper_arm.add(f64::from(arm.shoulder.distance(arm.elbow)));
            f.forearm.add(f64::from(arm.elbow.distance(arm.wrist)));
            if let Some((e, w)) = previous[side as usize] {
                f.elbow_jitter.add(f64::from(arm.elbow.distance(e)));
                f.wrist_jitter.add(f64::from(arm.wrist.distance(w)));
            }
            previous[side as usize] = Some((arm.elbow, arm.wrist));
            if let Some(t) = here.filter(|t| t.sequence.is_some()) {
                let truth_arm = &t.arms[side as usize];
                let d = |p: Vec3, q: [f64; 3]| p.as_dvec3().distance(DVec3::from_array(q));
                f.elbow_error.add(d(arm.elbow, truth_arm.elbow));
                f.wrist_error.add(d(arm.wrist, truth_arm.wrist));
            }
        }
    }
    f.camera_latency_estimate_s = people
        .wearer(set)
        .and_then(|id| people.tracker(id))
        .and_then(|tracker| tracker.kinect_latency_estimate_s());
    Ok(f)
}

/// One user's figures: the wearer of one IMU set, measured under each method.
#[derive(Debug, Clone, PartialEq)]
pub struct UserEvaluation {
    /// The IMU set they wear (0: the player).
    pub set: usize,
    /// That set's placements.
    pub placements: Vec<ImuPlacement>,
    /// Each method asked for, in order, with its figures or why it has none.
    pub methods: Vec<(FusionMethod, Result<SessionFigures, NotApplicable>)>,
}

/// Every user of a session measured under each method asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionEvaluation {
    /// One per IMU set of the header, set 0 first.
    pub users: Vec<UserEvaluation>,
    /// The router's changes, with when (s); the routing does not depend on the method.
    pub changes: Vec<(f64, PeopleChange)>,
    /// [`has_several_people`]: whether the figures depended on the router.
    pub several_people: bool,
}

/// [`measure`]s every user of `session` (the wearer of each IMU set) under each of `methods`.
pub fn evaluate(session: &Session, methods: &[FusionMethod]) -> SessionEvaluation {
    let users: Vec<UserEvaluation> = session
        .header
        .imu_sets()
        .into_iter()
        .enumerate()
        .map(|(set, placements)| UserEvaluation {
            set,
            placements,
            methods: methods
                .iter()
                .map(|&m| (m, measure(session, m, set)))
                .collect(),
        })
        .collect();
    // The routing does not depend on the method: the first applicable run's changes tell it.
    let changes = users
        .iter()
        .flat_map(|u| &u.methods)
        .find_map(|(_, f)| f.as_ref().ok())
        .map(|f| f.changes.clone())
        .unwrap_or_default();
    SessionEvaluation {
        users,
        changes,
        several_people: has_several_people(session),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulated::{seed_3, session};
    use limbfuse::LimbFuseConfig;
    use limbfuse_sim::scene::{PasserBy, Reidentification, SecondUser};
    use limbfuse_sim::simulate;

    #[test]
    fn measure_on_a_simulated_session_gives_the_simulators_own_errors() {
        // `eval session` on a recorded simulation prints `eval paper`'s errors: the same frames,
        // the same trackers, the same sums.
        let config = seed_3();
        let s = session(&config);
        let sim = simulate(&config);
        assert!(!has_several_people(&s));
        for method in [FusionMethod::KinectRaw, FusionMethod::Limbfuse] {
            let f = measure(&s, method, 0).unwrap();
            let paper = limbfuse_sim::eval::evaluate(&sim, method, &LimbFuseConfig::default())
                .total
                .unwrap();
            assert!(
                (f.elbow_error.mean() - paper.elbow.mean_m).abs() < 1e-9,
                "{method:?}: {} against {}",
                f.elbow_error.mean(),
                paper.elbow.mean_m
            );
            assert!((f.wrist_error.mean() - paper.wrist.mean_m).abs() < 1e-9);
            assert_eq!(f.elbow_error.count() as usize, paper.arm_frames);
            assert_eq!(f.arms, [true, true]);
            // Every frame after the calibration, both arms on each.
            assert!(
                f.frames > 3000 && f.upper_arm.count() == 2 * f.frames,
                "{}",
                f.frames
            );
            assert!(f.changes.iter().any(|(t, c)| *t == 0.0
                && *c
                    == PeopleChange::Bound {
                        set: 0,
                        body_id: 1,
                        from: None
                    }));
        }
        // The fused arm keeps its length far better than the raw camera's.
        let raw = measure(&s, FusionMethod::KinectRaw, 0).unwrap();
        let fused = measure(&s, FusionMethod::Limbfuse, 0).unwrap();
        assert!(fused.upper_arm.std() < raw.upper_arm.std() / 3.0);
        assert!(fused.forearm.std() < 0.01 && fused.elbow_jitter.mean() < raw.elbow_jitter.mean());
    }

    #[test]
    fn methods_without_their_imus_are_not_applicable() {
        let mut s = session(&seed_3());
        // The right arm's IMUs left out: IMU only is scored on the left arm alone.
        let right: Vec<u32> = s
            .header
            .devices
            .iter()
            .filter(|p| p.side == Side::Right)
            .map(|p| p.device_id)
            .collect();
        s.events
            .retain(|e| !matches!(e, SensorEvent::Imu(i) if right.contains(&i.device_id)));
        assert_eq!(arms_with_imu_samples(&s, &s.header.devices), [true, false]);
        let f = measure(&s, FusionMethod::ImuOnly, 0).unwrap();
        assert_eq!(f.arms, [true, false]);
        assert_eq!(f.upper_arm.count(), f.frames);
        // No IMU samples at all: only the camera's methods have figures.
        s.events.retain(|e| matches!(e, SensorEvent::Skeleton(_)));
        let all = evaluate(&s, &FusionMethod::ALL);
        for (method, figures) in &all.users[0].methods {
            match needs_imus(*method) {
                true => assert_eq!(figures.as_ref().err(), Some(&NotApplicable::NoImuSamples)),
                false => assert!(figures.is_ok(), "{method:?}"),
            }
        }
        assert_eq!(
            NotApplicable::NoImuSamples.to_string(),
            "needs IMU samples; the session has none"
        );
        // The routing is the same whichever method ran.
        assert!(
            all.changes
                .iter()
                .any(|(_, c)| matches!(c, PeopleChange::Appeared { body_id: 1 }))
        );
    }

    #[test]
    fn each_of_two_users_is_measured_on_their_own_and_a_passer_by_on_nobody() {
        let mut config = seed_3();
        config.scene.second_user = Some(SecondUser::default());
        let s = session(&config);
        assert!(has_several_people(&s) && several_bodies(&s));
        let two = evaluate(&s, &[FusionMethod::Limbfuse]);
        assert!(two.several_people);
        assert_eq!(two.users.len(), 2);
        assert_eq!(two.users[1].set, 1);
        let ids: Vec<u32> = two.users[1]
            .placements
            .iter()
            .map(|p| p.device_id)
            .collect();
        assert_eq!(ids, [4, 5, 6, 7]);
        let bound: Vec<(usize, u32)> = two
            .changes
            .iter()
            .filter_map(|(_, c)| match c {
                PeopleChange::Bound { set, body_id, .. } => Some((*set, *body_id)),
                _ => None,
            })
            .collect();
        assert_eq!(bound, [(0, 1), (1, 2)]);
        // User 0 is scored as if alone: the other user's frames are not theirs. (The session
        // runs as long as the second user's protocol, which is longer: user 0 has more frames,
        // holding the T-pose, but the same sequences.)
        let alone = measure(&session(&seed_3()), FusionMethod::Limbfuse, 0).unwrap();
        let user_0 = two.users[0].methods[0].1.as_ref().unwrap();
        assert!(user_0.frames >= alone.frames);
        assert_eq!(user_0.elbow_error.count(), alone.elbow_error.count());
        assert!((user_0.elbow_error.mean() / alone.elbow_error.mean() - 1.0).abs() < 0.1);
        let user_1 = two.users[1].methods[0].1.as_ref().unwrap();
        assert!(user_1.elbow_error.mean() > 0.005 && user_1.elbow_error.mean() < 0.06);

        let mut config = seed_3();
        config.scene.passer_by = Some(PasserBy {
            start_s: 40.0,
            ..PasserBy::default()
        });
        let passed = measure(&session(&config), FusionMethod::Limbfuse, 0).unwrap();
        assert_eq!(passed.frames, alone.frames);
        assert!((passed.elbow_error.mean() / alone.elbow_error.mean() - 1.0).abs() < 0.1);
    }

    #[test]
    fn a_reidentified_user_keeps_their_figures() {
        let mut config = seed_3();
        config.scene.reidentification = Some(Reidentification::at(40.0, 2));
        let s = session(&config);
        // One person and one set, but two ids: the router's choices matter.
        assert_eq!(s.header.imu_sets().len(), 1);
        assert!(several_bodies(&s) && has_several_people(&s));
        let f = measure(&s, FusionMethod::Limbfuse, 0).unwrap();
        let alone = measure(&session(&seed_3()), FusionMethod::Limbfuse, 0).unwrap();
        assert!((f.wrist_error.mean() / alone.wrist_error.mean() - 1.0).abs() < 0.1);
        let (t, _) = f
            .changes
            .iter()
            .find(|(_, c)| {
                *c == PeopleChange::Bound {
                    set: 0,
                    body_id: 2,
                    from: Some(1),
                }
            })
            .expect("the IMUs follow body 2");
        assert!((40.0..41.0).contains(t), "{t}");
    }
}
