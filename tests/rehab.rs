//! An exercise counted on the fused pose in a headless app: a scripted skeleton stream raises the
//! right arm to the side three times (one held too briefly, one with the trunk leaning), and the
//! plugin counts, flags and reports it.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::rehab::{ExerciseEvent, ExerciseProgress, LimbFuseExercisePlugin};
use limbfuse::exercise::ExerciseConfig;
use limbfuse::glam::Vec3;
use limbfuse::{JointId, SensorEvent, SkeletonFrame, TrackingState};

/// A user 2 m from the camera; the right arm at `abduction_deg` to the side, the trunk leaning
/// `lean_deg` to the user's left.
fn frame(t: f64, abduction_deg: f32, lean_deg: f32) -> SkeletonFrame {
    let mut f = SkeletonFrame::empty(t, 1);
    let hip = Vec3::new(0.0, 0.9, 2.0);
    let up = Vec3::new(
        -lean_deg.to_radians().sin(),
        lean_deg.to_radians().cos(),
        0.0,
    );
    let lateral = Vec3::new(up.y, -up.x, 0.0); // toward the right shoulder (+x when upright)
    let neck = hip + up * 0.5;
    let mut set = |id, p| {
        *f.joint_mut(id) = limbfuse::Joint {
            position: p,
            state: TrackingState::Tracked,
        }
    };
    set(JointId::HipCenter, hip);
    set(JointId::Spine, hip + up * 0.25);
    set(JointId::ShoulderCenter, neck);
    set(JointId::Head, neck + up * 0.2);
    let a = abduction_deg.to_radians();
    for (side, sign, arm_dir) in [
        (limbfuse::Side::Left, -1.0f32, -up),
        (limbfuse::Side::Right, 1.0, lateral * a.sin() - up * a.cos()),
    ] {
        let shoulder = neck + lateral * 0.18 * sign;
        set(JointId::shoulder(side), shoulder);
        set(JointId::elbow(side), shoulder + arm_dir * 0.3);
        set(JointId::wrist(side), shoulder + arm_dir * 0.55);
        set(JointId::hand(side), shoulder + arm_dir * 0.63);
        let hip_joint = hip + lateral * 0.1 * sign;
        let [h, k, a, f] = match side {
            limbfuse::Side::Left => [
                JointId::HipLeft,
                JointId::KneeLeft,
                JointId::AnkleLeft,
                JointId::FootLeft,
            ],
            limbfuse::Side::Right => [
                JointId::HipRight,
                JointId::KneeRight,
                JointId::AnkleRight,
                JointId::FootRight,
            ],
        };
        set(h, hip_joint);
        set(k, hip_joint - Vec3::Y * 0.45);
        set(a, hip_joint - Vec3::Y * 0.85);
        set(f, hip_joint - Vec3::Y * 0.9 - Vec3::Z * 0.1);
    }
    f
}

fn script() -> Vec<SensorEvent> {
    (0..(30 * 16))
        .map(|i| {
            let t = f64::from(i) / 30.0;
            // Raised 2 s, 0.5 s, and 2 s with a 15° lean.
            let (angle, lean) = if (2.0..4.0).contains(&t) || (6.0..6.5).contains(&t) {
                (100.0, 0.0)
            } else if (9.0..11.0).contains(&t) {
                (100.0, 15.0)
            } else {
                (5.0, 0.0)
            };
            SensorEvent::Skeleton(Box::new(frame(t, angle, lean)))
        })
        .collect()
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
        LimbFusePlugin::default().with_source(ScriptedSource::new("rehab script", script())),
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
    for _ in 0..(60 * 17) {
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
        app.world().resource::<FusedLimbPoses>().first().is_some(),
        "tracking goes on"
    );
}
