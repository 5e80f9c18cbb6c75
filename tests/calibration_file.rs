//! A saved calibration file across two runs of the plugin (`LimbFusePlugins::with_calibration_file`):
//! the first run calibrates from the simulated user's T-pose and saves, the second restores and
//! carries on where the user stands still; a file that is malformed, or of someone else, is
//! reported and the pose calibrates as usual.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bevy::app::AppExit;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::io::calibration::{load_calibration, save_calibration};
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::restart::SavedCalibrationCheck;
use bevy_limbfuse::{ScriptedSource, Trackers};
use limbfuse::fusion::{ArmPose, PoseSource};
use limbfuse::{SensorEvent, Side};
use limbfuse_sim::protocol::ProtocolTiming;
use limbfuse_sim::{SimConfig, SimSession, simulate};

/// A session whose sequences start with four seconds of T-pose (as the core's restart tests).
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

/// A fresh file path for one test (the file itself not there).
fn temp_file(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limbfuse-plugin-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("calibration.ron")
}

/// The plugin on `events` (placements of `session`), unmirrored, with the calibration file, at
/// 60 frames per second.
fn app(session: &SimSession, events: Vec<SensorEvent>, file: &Path) -> App {
    let source = ScriptedSource::new("sim", events).with_placements(session.placements.clone());
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            .with_source(source)
            .with_sensor(SensorPose {
                mirror: false,
                ..SensorPose::default()
            })
            .with_calibration_file(file),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    app
}

fn session_time(app: &App) -> f64 {
    app.world().resource::<FusedLimbPoses>().session_time
}

fn run_until(app: &mut App, seconds: f64) {
    while session_time(app) < seconds {
        app.update();
    }
}

fn status(app: &App) -> &TrackingStatus {
    app.world().resource::<TrackingStatus>()
}

/// The player's arm as the method gave it (camera space, the user's side).
fn arm(app: &App, side: Side) -> Option<ArmPose> {
    let poses = app.world().resource::<FusedLimbPoses>();
    poses.player()?.arm(side).map(|a| a.camera)
}

/// Whether the arm's pose is fused with both its IMUs in use (aligned, not finding a mounting,
/// not resuming).
fn fused(app: &App, side: Side) -> bool {
    let tracker = app.world().resource::<Trackers>().people().set_tracker(0);
    let imus_in_use = tracker.is_some_and(|t| {
        t.imus()
            .iter()
            .filter(|c| c.placement.side == side)
            .all(|c| c.alignment.is_some() && !c.finding_mounting() && !c.resumed)
    });
    imus_in_use && arm(app, side).is_some_and(|a| a.source == PoseSource::Fused)
}

/// Events after `t`, moved to start at 0: the second run's session continues the first's.
fn after(session: &SimSession, t: f64) -> Vec<SensorEvent> {
    session
        .events
        .iter()
        .filter(|e| e.timestamp() > t)
        .cloned()
        .map(|mut e| {
            *e.timestamp_mut() -= t;
            e
        })
        .collect()
}

/// The first run: from the start until `until`, then the app exits (the file saved once more);
/// returns the session time of the exit frame and each arm's last pose.
fn first_run(session: &SimSession, file: &Path, until: f64) -> (f64, [ArmPose; 2]) {
    let mut app = app(session, session.events.clone(), file);
    run_until(&mut app, until);
    let saves = status(&app).calibration_file.as_ref().unwrap().saves;
    assert!(saves >= 1, "saved once calibrated");
    assert!(file.exists());
    app.world_mut().write_message(AppExit::Success);
    app.update();
    let file_status = status(&app).calibration_file.clone().unwrap();
    assert_eq!(
        file_status.saves,
        saves + 1,
        "saved at exit: {file_status:?}"
    );
    assert_eq!(file_status.error, None);
    let last = [Side::Left, Side::Right].map(|side| arm(&app, side).expect("tracked"));
    (session_time(&app), last)
}

#[test]
fn a_restart_with_the_saved_calibration_carries_on_within_a_centimetre() {
    for seed in [6, 7] {
        let session = long_holds(seed);
        // The user stands in T-pose while the app saves, exits, restarts and restores.
        let restart_at = session.protocol.sequences[10].start_s + 0.05;
        let file = temp_file(&format!("restart-{seed}"));
        let (exit_at, last) = first_run(&session, &file, restart_at);
        let saved = load_calibration(&file).expect("the saved file reads back");
        assert_eq!(saved.len(), 1, "one IMU set");
        assert_eq!(saved[0].arms.len(), 2);

        let mut app = app(&session, after(&session, exit_at), &file);
        let mut first: [Option<(f64, f32, f32)>; 2] = [None, None];
        let mut camera_only = 0;
        while first.iter().any(Option::is_none) {
            app.update();
            let t = session_time(&app);
            assert!(t < 3.0, "not fused again after the restart: {first:?}");
            for side in [Side::Left, Side::Right] {
                let slot = &mut first[side as usize];
                if slot.is_some() {
                    continue;
                }
                if fused(&app, side) {
                    let now = arm(&app, side).unwrap();
                    let then = last[side as usize];
                    *slot = Some((
                        t,
                        now.elbow.distance(then.elbow) * 100.0,
                        now.wrist.distance(then.wrist) * 100.0,
                    ));
                } else if arm(&app, side).is_some() {
                    camera_only += 1;
                }
            }
        }
        assert_eq!(
            status(&app)
                .calibration_file
                .as_ref()
                .unwrap()
                .restored_sets,
            [0]
        );
        for (side, (after_s, elbow, wrist)) in [Side::Left, Side::Right]
            .into_iter()
            .zip(first.map(Option::unwrap))
        {
            println!(
                "plugin, seed {seed}, {side:?} arm: first fused pose {after_s:.3} s after the \
                 restart, elbow {elbow:.2} cm and wrist {wrist:.2} cm from the last pose before it"
            );
            assert!(after_s < 0.1, "{after_s} s");
            assert!(elbow < 1.0 && wrist < 1.0, "{elbow} cm, {wrist} cm");
        }
        assert_eq!(camera_only, 0, "carried on at once");
        // The camera's bone lengths agree with the saved ones: kept, and in the status.
        run_until(&mut app, 2.0);
        let body = status(&app).bodies.first().cloned().expect("a body");
        assert_eq!(
            body.saved_calibration,
            [Some(SavedCalibrationCheck::Kept); 2],
            "{body:?}"
        );
        let _ = std::fs::remove_dir_all(file.parent().unwrap());
    }
}

#[test]
fn a_saved_calibration_of_someone_else_is_rejected_in_the_status() {
    let session = long_holds(6);
    let restart_at = session.protocol.sequences[10].start_s + 0.05;
    let file = temp_file("someone-else");
    let (exit_at, _) = first_run(&session, &file, restart_at);
    // A child's arms.
    let mut saved = load_calibration(&file).unwrap();
    for arm in &mut saved[0].arms {
        arm.upper_arm_m *= 0.7;
    }
    save_calibration(&file, &saved).unwrap();

    let mut app = app(&session, after(&session, exit_at), &file);
    run_until(&mut app, 2.0);
    let body = status(&app).bodies.first().cloned().expect("a body");
    println!(
        "plugin: a child's saved calibration: {:?}",
        body.saved_calibration
    );
    for check in body.saved_calibration {
        assert!(
            matches!(check, Some(SavedCalibrationCheck::Rejected { .. })),
            "{body:?}"
        );
    }
    // The rest of the session's T-pose hold then calibrates the arms anew, and the file follows.
    let hold_end = session.protocol.sequences[10].start_s + 4.0 - exit_at;
    while !app
        .world()
        .resource::<FusedLimbPoses>()
        .player()
        .unwrap()
        .calibrated
    {
        assert!(
            session_time(&app) < hold_end,
            "not calibrated in the T-pose hold"
        );
        app.update();
    }
    println!(
        "plugin: calibrated from the pose {:.2} s after the restart",
        session_time(&app)
    );
    // Saved at most every five seconds: the rejection (arms dropped) was saved a second in.
    let calibrated_at = session_time(&app);
    run_until(&mut app, calibrated_at + 5.1);
    let now = load_calibration(&file).unwrap();
    for (new, old) in now[0].arms.iter().zip(&saved[0].arms) {
        assert!(
            (new.upper_arm_m - old.upper_arm_m / 0.7).abs() < 0.03,
            "the user's own upper arm saved: {} m (the child's {} m)",
            new.upper_arm_m,
            old.upper_arm_m
        );
    }
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
}

#[test]
fn a_malformed_calibration_file_is_reported_and_the_pose_calibrates() {
    let session = simulate(&SimConfig {
        seed: 6,
        ..SimConfig::default()
    });
    let file = temp_file("malformed");
    std::fs::write(&file, "(version: 1, sets: [(arms: [(side: Middle)])])").unwrap();
    let mut app = app(&session, session.events.clone(), &file);
    app.update();
    let reported = status(&app)
        .calibration_file
        .clone()
        .expect("a file status");
    println!("plugin: a malformed calibration file: {:?}", reported.error);
    let error = reported.error.expect("the problem reported");
    assert!(
        error.contains(&file.display().to_string()),
        "names the file: {error}"
    );
    assert!(error.contains(":1:"), "and the line: {error}");
    assert!(reported.restored_sets.is_empty());

    // Tracking calibrates from the pose as if there were no file, and replaces it.
    run_until(&mut app, 6.0);
    let poses = app.world().resource::<FusedLimbPoses>();
    assert!(poses.player().is_some_and(|b| b.calibrated));
    let body = status(&app).bodies.first().cloned().unwrap();
    assert_eq!(body.saved_calibration, [None, None]);
    let reported = status(&app).calibration_file.clone().unwrap();
    assert_eq!(reported.error, None, "{reported:?}");
    assert!(reported.saves >= 1);
    assert_eq!(load_calibration(&file).unwrap()[0].arms.len(), 2);

    // The game's full reset: calibrated again from the next still pose; the file follows.
    app.world_mut().write_message(TrackingReset::full());
    app.update();
    let trackers = app.world().resource::<Trackers>();
    assert!(!trackers.people().set_tracker(0).unwrap().is_calibrated());
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
}
