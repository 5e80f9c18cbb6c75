//! An exercise counted on the fused pose in a headless app: after the calibration T-pose, a
//! scripted skeleton stream raises the right arm to the side three times (one held too briefly,
//! one with the trunk leaning), and the plugin counts, flags and reports it.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::rehab::{ExerciseEvent, ExerciseProgress, LimbFuseExercisePlugin};
use limbfuse::SensorEvent;
use limbfuse::exercise::ExerciseConfig;
use limbfuse_sim::posed::{self, StandingPose};

fn script() -> Vec<SensorEvent> {
    // The calibration T-pose (not a repetition), then raised 2 s, 0.5 s, and 2 s with a 15° lean
    // toward the user's left.
    posed::script(19.0 - 1.0 / 30.0, 30.0, |t| {
        if t < 3.0 {
            return StandingPose::t_pose();
        }
        let (right_abduction_deg, lean_deg) = if (5.0..7.0).contains(&t) || (9.0..9.5).contains(&t)
        {
            (100.0, 0.0)
        } else if (12.0..14.0).contains(&t) {
            (100.0, 15.0)
        } else {
            (5.0, 0.0)
        };
        StandingPose {
            right_abduction_deg,
            left_abduction_deg: 0.0,
            lean_deg,
            ..StandingPose::default()
        }
    })
}

#[derive(Resource, Default)]
struct Seen(Vec<ExerciseEvent>);

fn collect(mut events: MessageReader<ExerciseEvent>, mut seen: ResMut<Seen>) {
    seen.0.extend(events.read().cloned());
}

fn app(exercise: LimbFuseExercisePlugin) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(ScriptedSource::new("rehab script", script())),
        exercise,
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )))
    .init_resource::<Seen>()
    .add_systems(Update, collect);
    app
}

#[test]
fn repetitions_are_counted_flagged_and_reported() {
    let mut app = app(LimbFuseExercisePlugin::new(ExerciseConfig {
        hold_s: 1.0,
        repetitions: 2,
        ..ExerciseConfig::default()
    }));
    for _ in 0..(60 * 20) {
        app.update();
    }
    let progress = app.world().resource::<ExerciseProgress>();
    assert!(progress.error.is_none());
    let reps = progress.repetitions();
    assert_eq!(
        reps.iter()
            .map(|r| (r.counted, r.compensated))
            .collect::<Vec<_>>(),
        vec![(true, false), (false, false), (true, true)],
        "{reps:?}"
    );
    // The scripted arm jumps in one frame; the default (Holt) joint filter overshoots such a step.
    assert!(
        (reps[0].peak_deg - 100.0).abs() < 8.0,
        "{}",
        reps[0].peak_deg
    );
    let (_, highest) = progress.range_of_motion_deg().unwrap();
    assert!(highest > 98.0);

    let seen = &app.world().resource::<Seen>().0;
    let kinds: Vec<&str> = seen
        .iter()
        .map(|e| match e {
            ExerciseEvent::Counted(_) => "counted",
            ExerciseEvent::NotCounted(_) => "not counted",
            ExerciseEvent::CompensationStarted { .. } => "leaning",
            ExerciseEvent::CompensationEnded => "upright",
            ExerciseEvent::SetComplete => "complete",
        })
        .collect();
    // The lean and the raise end together: in that frame the count comes first, then the
    // trunk is upright again, then the set is complete.
    assert_eq!(
        kinds,
        [
            "counted",
            "not counted",
            "leaning",
            "counted",
            "upright",
            "complete"
        ]
    );

    let dir = std::env::temp_dir().join(format!("limbfuse-rehab-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    progress
        .write_report(dir.join("report.csv"), dir.join("report.png"))
        .unwrap();
    let csv = std::fs::read_to_string(dir.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(
        std::fs::read(dir.join("report.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
}

#[test]
fn a_malformed_exercise_file_is_named_and_nothing_breaks() {
    let dir = std::env::temp_dir().join(format!("limbfuse-rehab-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.ron");
    std::fs::write(&path, "(\n  name: \"Reach\",\n  target_deg: \"high\",\n)").unwrap();
    let mut app = app(LimbFuseExercisePlugin::from_file(&path));
    for _ in 0..120 {
        app.update();
    }
    let progress = app.world().resource::<ExerciseProgress>();
    let error = progress.error.as_deref().unwrap();
    assert!(
        error.contains("bad.ron:3") && error.contains("target_deg"),
        "{error}"
    );
    assert!(progress.state.is_none() && progress.write_report("a.csv", "a.png").is_err());
    assert!(
        app.world().resource::<FusedLimbPoses>().player().is_some(),
        "tracking goes on"
    );
}

/// Updates until `done`, with a generous wall-clock deadline: the asset server reads files on its
/// own threads, which a loaded machine may delay, but never the outcome.
fn update_until(app: &mut App, what: &str, done: impl Fn(&World) -> bool) {
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while std::time::Instant::now() < deadline {
        app.update();
        if done(app.world()) {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("timed out waiting for {what}");
}

#[test]
fn an_exercise_asset_loads_reloads_and_a_bad_edit_keeps_the_last_good_one() {
    let dir = std::env::temp_dir().join(format!("limbfuse-rehab-asset-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("exercises")).unwrap();
    let file = dir.join("exercises/reach.ron");
    std::fs::write(&file, "(name: \"Reach\", target_deg: 90.0)").unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        bevy::asset::AssetPlugin {
            file_path: dir.display().to_string(),
            ..default()
        },
        LimbFusePlugins::default().with_source(ScriptedSource::new("rehab script", script())),
        LimbFuseExercisePlugin::from_asset("exercises/reach.ron"),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    let name = |w: &World| {
        w.resource::<ExerciseProgress>()
            .exercise()
            .map(|e| e.name.clone())
    };
    update_until(&mut app, "the exercise", |w| name(w).is_some());
    assert_eq!(name(app.world()).as_deref(), Some("Reach"));

    std::fs::write(&file, "(\n  name: \"Reach\",\n  target_deg: \"high\",\n)").unwrap();
    app.world()
        .resource::<AssetServer>()
        .reload("exercises/reach.ron");
    update_until(&mut app, "the bad edit reported", |w| {
        w.resource::<ExerciseProgress>().error.is_some()
    });
    let progress = app.world().resource::<ExerciseProgress>();
    let error = progress.error.as_deref().unwrap_or_default();
    assert!(
        error.contains("reach.ron:3") && error.contains("target_deg"),
        "{error}"
    );
    assert_eq!(
        name(app.world()).as_deref(),
        Some("Reach"),
        "the last good one goes on"
    );

    std::fs::write(&file, "(name: \"Reach higher\", target_deg: 120.0)").unwrap();
    app.world()
        .resource::<AssetServer>()
        .reload("exercises/reach.ron");
    update_until(&mut app, "the good edit", |w| {
        name(w).as_deref() == Some("Reach higher")
    });
    let progress = app.world().resource::<ExerciseProgress>();
    assert!(progress.error.is_none());
    assert_eq!(progress.exercise().map(|e| e.target_deg), Some(120.0));
    let _ = std::fs::remove_dir_all(&dir);
}
