//! Resets and a saved calibration across a restart ([`limbfuse::fusion::restart`]), on
//! simulated sessions.

use limbfuse::fusion::{
    ArmPose, FusionMethod, LimbTracker, PoseSource, Reset, RestoreError, SavedCalibration,
    SavedCalibrationCheck,
};
use limbfuse::mounting::Mounting;
use limbfuse::{LimbFuseConfig, Segment, SensorEvent, Side};
use limbfuse_sim::protocol::{Move, ProtocolTiming};
use limbfuse_sim::{SimConfig, SimSession, simulate};

fn session(seed: u64) -> SimSession {
    simulate(&SimConfig {
        seed,
        ..SimConfig::default()
    })
}

fn tracker(session: &SimSession, config: &LimbFuseConfig) -> LimbTracker {
    LimbTracker::new(FusionMethod::Limbfuse, config, &session.placements)
}

/// Feeds `tracker` the events in `[from, to)`.
fn run(tracker: &mut LimbTracker, session: &SimSession, from: f64, to: f64) {
    for event in &session.events {
        let t = event.timestamp();
        if t >= from && t < to {
            tracker.process(event);
        }
    }
}

fn distance_cm(a: &ArmPose, b: &ArmPose) -> (f32, f32) {
    (
        a.elbow.distance(b.elbow) * 100.0,
        a.wrist.distance(b.wrist) * 100.0,
    )
}

/// Whether both of the arm's IMUs are aligned and in use again.
fn imus_in_use(tracker: &LimbTracker, side: Side) -> bool {
    tracker
        .imus()
        .iter()
        .filter(|c| c.placement.side == side)
        .all(|c| c.alignment.is_some() && !c.finding_mounting() && !c.resumed)
}

/// An arm's first fused pose after a restart: how long after it, and how far its elbow and
/// wrist were from the pose compared with, cm.
type FirstFused = (f64, (f32, f32));

/// A session whose sequences start with four seconds of T-pose.
fn long_holds(seed: u64) -> SimSession {
    simulate(&SimConfig {
        seed,
        timing: ProtocolTiming {
            tpose_hold_s: 4.0,
            ..ProtocolTiming::default()
        },
        ..SimConfig::default()
    })
}

/// Restores what `before` saved at `saved_at` into a fresh tracker at `restart_at`; returns,
/// per arm, when (after the restart) its first fused pose with both IMUs in use came and its
/// elbow and wrist distances from `reference`'s pose then (`None`: from the last pose before the
/// restart), and how many Kinect-only poses came before.
fn restart(
    session: &SimSession,
    saved_at: f64,
    restart_at: f64,
    reference: Option<&mut LimbTracker>,
) -> ([FirstFused; 2], usize) {
    let config = LimbFuseConfig::default();
    let mut before = tracker(session, &config);
    run(&mut before, session, 0.0, saved_at);
    let saved = before.saved_calibration();
    assert_eq!(saved.arms.len(), 2);
    assert!(saved.arms.iter().all(|a| a.imus.len() == 2));
    run(&mut before, session, saved_at, restart_at);
    let last = [Side::Left, Side::Right].map(|side| before.arm(side).expect("tracked"));
    let mut reference = reference;
    if let Some(r) = reference.as_deref_mut() {
        run(r, session, 0.0, restart_at);
    }

    let mut after = tracker(session, &config);
    after.restore(&saved).expect("it fits the tracker");
    let mut first_fused: [Option<FirstFused>; 2] = [None, None];
    let mut kinect_only = 0;
    for event in &session.events {
        let t = event.timestamp();
        if t < restart_at {
            continue;
        }
        after.process(event);
        if let Some(r) = reference.as_deref_mut() {
            r.process(event);
        }
        if !matches!(event, SensorEvent::Skeleton(_)) {
            continue;
        }
        for side in [Side::Left, Side::Right] {
            let slot = &mut first_fused[side as usize];
            if slot.is_some() {
                continue;
            }
            let then = match reference.as_deref() {
                Some(r) => r.arm(side).expect("tracked"),
                None => last[side as usize],
            };
            match after.arm(side) {
                Some(a) if a.source == PoseSource::Fused && imus_in_use(&after, side) => {
                    *slot = Some((t - restart_at, distance_cm(&a, &then)));
                }
                Some(_) => kinect_only += 1,
                None => {}
            }
        }
        if first_fused.iter().all(Option::is_some) {
            break;
        }
    }
    run(&mut after, session, after_s(&first_fused), restart_at + 8.0);
    assert_eq!(
        after.saved_calibration_check(Side::Left),
        Some(SavedCalibrationCheck::Kept)
    );
    (
        first_fused.map(|f| f.expect("fused again after the restart")),
        kinect_only,
    )
}

fn after_s(first: &[Option<FirstFused>; 2]) -> f64 {
    first.iter().flatten().map(|f| f.0).fold(0.0, f64::max)
}

#[test]
fn a_restart_where_the_user_stands_still_carries_on_within_a_centimetre() {
    for seed in [6, 7] {
        // The user stands in T-pose while the app saves, restarts and restores.
        let session = long_holds(seed);
        let restart_at = session.protocol.sequences[10].start_s + 0.05;
        let (first, kinect_only) = restart(&session, restart_at, restart_at, None);
        assert_eq!(kinect_only, 0, "carried on at once");
        for (side, (after_s, (elbow, wrist))) in [Side::Left, Side::Right].into_iter().zip(first) {
            println!(
                "seed {seed}, {side:?} arm: first fused pose {after_s:.3} s after the restart, elbow {elbow:.2} cm and wrist {wrist:.2} cm from the last pose before it"
            );
            assert!(after_s < 0.1, "{after_s} s");
            assert!(elbow < 1.0 && wrist < 1.0, "{elbow} cm, {wrist} cm");
        }
    }
}

#[test]
fn a_restart_after_the_user_moved_fits_the_headings_from_the_camera() {
    for seed in [6, 7] {
        // Saved with the arms pointing at the camera (the first sequence's final pose),
        // restarted in T-pose: the arm is not where it was saved.
        let session = long_holds(seed);
        let first = session.protocol.sequences[0];
        let timing = session.protocol.timing;
        let saved_at = first.start_s + timing.tpose_hold_s + timing.transition_s + 0.7;
        let restart_at = session.protocol.sequences[10].start_s + 0.05;
        let mut reference = tracker(&session, &LimbFuseConfig::default());
        let (first, kinect_only) = restart(&session, saved_at, restart_at, Some(&mut reference));
        assert!(kinect_only > 0, "Kinect's while the headings are fitted");
        for (side, (after_s, (elbow, wrist))) in [Side::Left, Side::Right].into_iter().zip(first) {
            println!(
                "seed {seed}, {side:?} arm: first fused pose {after_s:.2} s after the restart, elbow {elbow:.2} cm and wrist {wrist:.2} cm from the tracker that ran on"
            );
            assert!(after_s < 3.0, "{after_s} s");
            assert!(elbow < 3.0 && wrist < 3.0, "{elbow} cm, {wrist} cm");
        }
    }
}

#[test]
fn a_saved_calibration_of_someone_else_is_dropped_and_the_arm_calibrates_anew() {
    let session = session(6);
    let config = LimbFuseConfig::default();
    let mut before = tracker(&session, &config);
    run(&mut before, &session, 0.0, 10.0);
    let mut saved = before.saved_calibration();
    // A child's arms.
    for arm in &mut saved.arms {
        arm.upper_arm_m *= 0.7;
    }
    let mut after = tracker(&session, &config);
    after.restore(&saved).expect("restorable");
    run(&mut after, &session, 0.0, 2.0);
    let Some(SavedCalibrationCheck::Rejected {
        segment,
        saved_m,
        seen_m,
    }) = after.saved_calibration_check(Side::Left)
    else {
        panic!("{:?}", after.saved_calibration_check(Side::Left));
    };
    println!("rejected: upper arm saved {saved_m:.3} m, seen {seen_m:.3} m");
    assert_eq!(segment, Segment::UpperArm);
    // Someone else's stance too: measured again at the next still pose.
    assert!(!after.standing_feet().is_kept(Side::Left));
    assert!(after.calibration_wait(Side::Left).is_some());
    // The session's own calibration hold then calibrates it.
    run(&mut after, &session, 2.0, 6.0);
    assert_eq!(after.calibration_wait(Side::Left), None);
}

#[test]
fn a_saved_calibration_that_does_not_fit_the_placements_is_refused_whole() {
    let session = session(6);
    let config = LimbFuseConfig::default();
    let mut before = tracker(&session, &config);
    run(&mut before, &session, 0.0, 10.0);
    let saved = before.saved_calibration();

    let mut wrong_device = saved.clone();
    wrong_device.arms[0].imus[0].device_id = 99;
    let mut after = tracker(&session, &config);
    assert!(matches!(
        after.restore(&wrong_device),
        Err(RestoreError::UnknownImu(imu)) if imu.device_id == 99
    ));
    let mut missing = saved.clone();
    missing.arms[0].imus.pop();
    assert!(matches!(
        after.restore(&missing),
        Err(RestoreError::MissingImu { .. })
    ));
    let mut bad = saved.clone();
    bad.arms[1].forearm_m = f32::NAN;
    assert!(matches!(
        after.restore(&bad),
        Err(RestoreError::BadLength { .. })
    ));
    let mut bad_foot = saved.clone();
    if let Some(stance) = bad_foot.feet[1].as_mut() {
        stance.ankle.x = f32::INFINITY;
    }
    assert!(matches!(
        after.restore(&bad_foot),
        Err(RestoreError::BadStance { side: Side::Right })
    ));
    let mut kalkbrenner = LimbTracker::new(FusionMethod::Kalkbrenner, &config, &session.placements);
    assert!(matches!(
        kalkbrenner.restore(&saved),
        Err(RestoreError::Method(FusionMethod::Kalkbrenner))
    ));
    // Refused whole: nothing was restored.
    assert_eq!(after.saved_calibration_check(Side::Left), None);
    assert_eq!(after.saved_calibration(), SavedCalibration::default());
}

#[test]
fn a_mounting_reset_finds_the_mountings_again_from_the_next_arm_drop() {
    let session = session(8);
    let mut config = LimbFuseConfig::default();
    config.fusion.mounting = Mounting::AlongBone;
    let mut tracker = tracker(&session, &config);
    // Reset before the first arms-down sequence, the first move about a horizontal axis.
    let drop = session
        .protocol
        .sequences
        .iter()
        .find(|s| s.movement == Move::ArmsDown)
        .expect("the protocol has one");
    run(&mut tracker, &session, 0.0, drop.start_s);
    tracker.reset(Reset::Mounting);
    assert!(tracker.imus().iter().all(|c| c.finding_mounting()));
    run(&mut tracker, &session, drop.start_s, drop.start_s + 0.5);
    assert_eq!(
        tracker.arm(Side::Left).map(|a| a.source),
        Some(PoseSource::Kinect),
        "the arm follows Kinect"
    );
    run(&mut tracker, &session, drop.start_s + 0.5, drop.end_s);
    assert!(tracker.imus().iter().all(|c| !c.finding_mounting()));
    assert_eq!(
        tracker.arm(Side::Left).map(|a| a.source),
        Some(PoseSource::Fused)
    );
}

#[test]
fn a_yaw_reset_fits_the_headings_from_kinect_anew() {
    let session = session(8);
    let config = LimbFuseConfig::default();
    let mut tracker = tracker(&session, &config);
    let mut untouched = tracker.clone();
    let hold = session.protocol.sequences[3].start_s;
    run(&mut tracker, &session, 0.0, hold);
    run(&mut untouched, &session, 0.0, hold);
    tracker.reset(Reset::Yaw);
    assert!(tracker.imus().iter().all(|c| c.finding_mounting()));
    run(&mut tracker, &session, hold, hold + 0.5);
    assert_eq!(
        tracker.arm(Side::Right).map(|a| a.source),
        Some(PoseSource::Kinect),
        "Kinect's while the headings are fitted"
    );
    // Fitted, then corrected from Kinect as always: the arms where a tracker without the reset
    // has them.
    run(&mut tracker, &session, hold + 0.5, hold + 8.0);
    run(&mut untouched, &session, hold, hold + 8.0);
    assert!(tracker.imus().iter().all(|c| !c.finding_mounting()));
    for side in [Side::Left, Side::Right] {
        let (a, b) = (
            tracker.arm(side).expect("tracked"),
            untouched.arm(side).expect("tracked"),
        );
        assert_eq!(a.source, PoseSource::Fused);
        let (elbow, wrist) = distance_cm(&a, &b);
        println!(
            "{side:?} arm 8 s after a yaw reset: elbow {elbow:.2} cm, wrist {wrist:.2} cm from the tracker without it"
        );
        assert!(elbow < 2.0 && wrist < 2.0, "{elbow} cm, {wrist} cm");
    }
}

#[test]
fn a_full_reset_calibrates_again_at_the_next_still_pose() {
    let session = simulate(&SimConfig {
        seed: 9,
        timing: ProtocolTiming {
            tpose_hold_s: 3.0,
            ..ProtocolTiming::default()
        },
        ..SimConfig::default()
    });
    let config = LimbFuseConfig::default();
    let mut tracker = tracker(&session, &config);
    let second = &session.protocol.sequences[1];
    run(&mut tracker, &session, 0.0, second.start_s - 1.0);
    assert!(tracker.is_calibrated());
    tracker.reset(Reset::Full);
    assert!(!tracker.is_calibrated());
    assert!(tracker.calibration_wait(Side::Left).is_some());
    assert!(tracker.imus().iter().all(|c| c.alignment.is_none()));
    // The next sequence starts with three seconds of T-pose.
    run(
        &mut tracker,
        &session,
        second.start_s - 1.0,
        second.start_s + 3.0,
    );
    assert!(tracker.is_calibrated());
    assert_eq!(tracker.calibration_wait(Side::Right), None);
}

#[test]
fn the_feet_as_the_user_stood_are_saved_and_restored_kept() {
    let session = session(7);
    let config = LimbFuseConfig::default();
    let mut before = tracker(&session, &config);
    run(&mut before, &session, 0.0, 10.0);
    let saved = before.saved_calibration();
    assert!(saved.feet.iter().all(Option::is_some), "{:?}", saved.feet);
    let mut after = tracker(&session, &config);
    after.restore(&saved).expect("restorable");
    for side in [Side::Left, Side::Right] {
        assert!(after.standing_feet().is_kept(side));
        let (was, is) = (
            before.standing_feet().slope_rad(side).expect("measured"),
            after.standing_feet().slope_rad(side).expect("restored"),
        );
        println!(
            "{side:?} foot: {:.2}° saved, {:.2}° restored",
            was.to_degrees(),
            is.to_degrees()
        );
        assert!((was - is).abs() < 0.5f32.to_radians());
    }
}
