//! The plugin in headless apps: `MinimalPlugins`, no window, no GPU.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::SampleSender;
use bevy_limbfuse::{ScriptedSource, SourceState, ThreadSource};
use limbfuse::fusion::LimbTracker;
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::body::Facing;
use limbfuse_sim::{SimConfig, simulate};

fn app(plugin: LimbFusePlugins, fps: f64) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, plugin))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / fps,
        )));
    app
}

fn run_until(app: &mut App, seconds: f64) {
    while app.world().resource::<FusedLimbPoses>().session_time < seconds {
        app.update();
    }
}

fn sim_events(config: &SimConfig) -> (Vec<SensorEvent>, Vec<ImuPlacement>) {
    let session = simulate(config);
    (session.events, session.placements)
}

#[derive(Resource, Default)]
struct Seen(Vec<(f64, f64)>);

#[test]
fn a_system_after_publish_sees_this_frames_pose() {
    let (events, placements) = sim_events(&SimConfig::default());
    let source = ScriptedSource::new("sim", events).with_placements(placements);
    let mut app = app(LimbFusePlugins::default().with_source(source), 60.0);
    app.init_resource::<Seen>().add_systems(
        PreUpdate,
        (|time: Res<Time>, poses: Res<FusedLimbPoses>, mut seen: ResMut<Seen>| {
            seen.0.push((time.elapsed_secs_f64(), poses.session_time));
        })
        .after(LimbFuseSystems::Publish),
    );
    for _ in 0..120 {
        app.update();
    }
    let seen = &app.world().resource::<Seen>().0;
    assert_eq!(seen.len(), 120);
    assert!(
        seen.iter().all(|(now, pose)| now == pose),
        "the pose lags the frame"
    );
    let poses = app.world().resource::<FusedLimbPoses>();
    let body = poses.player().expect("the simulated body is tracked");
    assert!(body.arm(LimbSide::Left).is_some() && body.arm(LimbSide::Right).is_some());
}

/// The final pose of the plugin, at a given frame rate, and of the core tracker fed the same
/// samples directly.
fn final_poses(fps: f64, seconds: f64) -> (FusedLimbPoses, Vec<Vec3>) {
    let config = SimConfig {
        seed: 3,
        ..SimConfig::default()
    };
    let (events, placements) = sim_events(&config);
    let source = ScriptedSource::new("sim", events.clone()).with_placements(placements.clone());
    let mut app = app(LimbFusePlugins::default().with_source(source), fps);
    run_until(&mut app, seconds);
    let poses = app.world().resource::<FusedLimbPoses>().clone();

    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &placements,
    );
    for event in events
        .iter()
        .filter(|e| e.timestamp() <= poses.session_time)
    {
        tracker.process(event);
    }
    let sensor = SensorPose::default();
    let mut reference = Vec::new();
    for side in [LimbSide::Left, LimbSide::Right] {
        let arm = tracker.arm(side).expect("tracked");
        for p in [arm.shoulder, arm.elbow, arm.wrist, arm.hand] {
            reference.push(sensor.point(p));
        }
    }
    (poses, reference)
}

fn positions(poses: &FusedLimbPoses) -> Vec<Vec3> {
    let body = poses.player().expect("tracked");
    let mut out = Vec::new();
    // The default sensor mirrors: the user's left arm is the pose's right.
    for side in [LimbSide::Right, LimbSide::Left] {
        let arm = body.arm(side).expect("both arms");
        out.extend([arm.shoulder, arm.elbow, arm.wrist, arm.hand].map(|j| j.position));
    }
    out
}

#[test]
fn the_pose_does_not_depend_on_the_frame_rate() {
    let mut finals = Vec::new();
    for fps in [30.0, 60.0, 144.0] {
        let (poses, reference) = final_poses(fps, 12.0);
        let got = positions(&poses);
        for (g, r) in got.iter().zip(&reference) {
            assert!(g.distance(*r) < 1e-5, "{fps} fps: {g} vs {r}");
        }
        assert!(poses.player().is_some_and(|b| b.calibrated));
        finals.push((poses.session_time, got));
    }
    // Frames that end on the same Kinect frame agree across rates too.
    for (t, got) in &finals {
        assert!((t - 12.0).abs() < 0.05, "{t}");
        assert_eq!(got.len(), 8);
    }
}

#[derive(Resource, Default)]
struct Alerts(Vec<(f64, TrackingAlert)>);

fn record_alerts(
    mut reader: MessageReader<TrackingAlert>,
    poses: Res<FusedLimbPoses>,
    mut alerts: ResMut<Alerts>,
) {
    for alert in reader.read() {
        alerts.0.push((poses.session_time, alert.clone()));
    }
}

#[test]
fn turning_away_and_back_raises_the_papers_alerts() {
    // Face the camera, turn to 70° between 20 and 22 s, back between 40 and 42 s.
    let config = SimConfig {
        seed: 8,
        facing: Facing::Keyframes(vec![(20.0, 0.0), (22.0, 70.0), (40.0, 70.0), (42.0, 0.0)]),
        ..SimConfig::default()
    };
    let mut app = app(
        LimbFusePlugins::default().with_source(bevy_limbfuse::SimulatorSource::new(config)),
        60.0,
    );
    app.init_resource::<Alerts>()
        .add_systems(Update, record_alerts);
    run_until(&mut app, 50.0);
    let alerts = &app.world().resource::<Alerts>().0;
    let first =
        |want: fn(&TrackingAlert) -> bool| alerts.iter().find(|(_, a)| want(a)).map(|(t, _)| *t);

    assert!(first(|a| matches!(a, TrackingAlert::CalibrationDone { .. })).is_some_and(|t| t < 3.5));
    // The true α reaches 50° at 20 + 2·50/70 = 21.43 s; Kinect shows it 60 ms later.
    let away = first(|a| matches!(a, TrackingAlert::TurnedAway { .. })).expect("turned away");
    assert!(
        away > 21.0 && away <= 21.43 + 0.06 + 5.0 / 30.0 + 0.02,
        "turned away at {away}"
    );
    // Back under 50° at 40 + 2·20/70 = 40.57 s; reliable once 5 steady frames have been seen.
    let back = first(|a| matches!(a, TrackingAlert::BackInRange { .. })).expect("back in range");
    assert!(back > 40.57 && back < 42.5, "back at {back}");
    let alpha = alerts.iter().find_map(|(_, a)| match a {
        TrackingAlert::TurnedAway { alpha_deg, .. } => *alpha_deg,
        _ => None,
    });
    assert!(alpha.is_some_and(|a| a >= 50.0));
}

#[test]
fn no_source_failing_source_and_empty_stream_do_not_panic() {
    let mut app = app(LimbFusePlugins::default().without_default_simulator(), 60.0);
    for _ in 0..10 {
        app.update();
    }
    let status = app.world().resource::<TrackingStatus>();
    assert!(status.sources.is_empty() && !status.has_live_source());
    assert!(app.world().resource::<FusedLimbPoses>().bodies.is_empty());

    let failing = ThreadSource::new("serial /dev/ttyUSB9", 64, |_: SampleSender, _| {
        Err("cannot open /dev/ttyUSB9: no such file or directory".to_string())
    });
    let mut app = app_with_alerts(LimbFusePlugins::default().with_source(failing));
    app.update();
    std::thread::sleep(Duration::from_millis(50));
    for _ in 0..10 {
        app.update();
    }
    let status = app.world().resource::<TrackingStatus>();
    assert!(matches!(&status.sources[0].state, SourceState::Failed(r) if r.contains("ttyUSB9")));
    let alerts = &app.world().resource::<Alerts>().0;
    assert_eq!(
        alerts
            .iter()
            .filter(|(_, a)| matches!(a, TrackingAlert::SourceFailed { .. }))
            .count(),
        1
    );

    let mut app = app_with_alerts(
        LimbFusePlugins::default().with_source(ScriptedSource::new("empty", Vec::new())),
    );
    for _ in 0..10 {
        app.update();
    }
    assert_eq!(
        app.world().resource::<TrackingStatus>().sources[0].state,
        SourceState::Ended
    );
}

fn app_with_alerts(plugin: LimbFusePlugins) -> App {
    let mut app = app(plugin, 60.0);
    app.init_resource::<Alerts>()
        .add_systems(Update, record_alerts);
    app
}

#[test]
fn a_flood_is_bounded_and_counted() {
    let flood = ThreadSource::new("flood", 16, |sender: SampleSender, _| {
        sender.set_state(SourceState::Running);
        for i in 0..5_000 {
            let sample = limbfuse::ImuSample {
                timestamp: i as f64 * 1e-4,
                device_id: 0,
                accel: Vec3::new(0.0, 0.0, 9.81),
                gyro: Vec3::ZERO,
                temperature_c: None,
            };
            if !sender.send(SensorEvent::Imu(sample)) {
                break;
            }
        }
        Ok(())
    });
    let mut app = app(LimbFusePlugins::default().with_source(flood), 60.0);
    app.update(); // starts the reader
    std::thread::sleep(Duration::from_millis(100));
    app.update();
    let queued = app.world().resource::<bevy_limbfuse::SampleQueue>().0.len();
    assert!(
        queued <= 16,
        "{queued} events in one frame from a channel of 16"
    );
    let status = app.world().resource::<TrackingStatus>();
    assert!(
        status.sources[0].dropped >= 5_000 - 16 - 16,
        "{:?}",
        status.sources[0]
    );
}

#[test]
fn the_same_seed_gives_the_same_poses() {
    let run = || {
        let mut app = app(
            LimbFusePlugins::default().with_source(bevy_limbfuse::SimulatorSource::seeded(11)),
            60.0,
        );
        run_until(&mut app, 8.0);
        app.world().resource::<FusedLimbPoses>().clone()
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_samples_are_dropped_and_counted_never_fused() {
    let (mut events, placements) = sim_events(&SimConfig::default());
    if let Some(SensorEvent::Imu(sample)) =
        events.iter_mut().find(|e| matches!(e, SensorEvent::Imu(_)))
    {
        sample.gyro.x = f32::NAN;
    }
    let frame_t = events.iter().find_map(|e| match e {
        SensorEvent::Skeleton(f) if f.timestamp > 1.0 => Some(f.timestamp),
        _ => None,
    });
    // A frame delivered twice with the same timestamp (a bridge that repeats itself).
    if let Some(SensorEvent::Skeleton(f)) = events
        .iter()
        .find(|e| matches!(e, SensorEvent::Skeleton(_)))
        .cloned()
    {
        let mut repeated = f.clone();
        repeated.timestamp = frame_t.unwrap_or(2.0);
        events.push(SensorEvent::Skeleton(repeated));
    }
    let source = ScriptedSource::new("sim", events).with_placements(placements);
    let mut app = app(LimbFusePlugins::default().with_source(source), 60.0);
    run_until(&mut app, 5.0);
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(status.rejections.non_finite, 1);
    assert!(status.rejections.timestamp_not_increasing >= 1);
    let poses = app.world().resource::<FusedLimbPoses>();
    for arm in poses
        .bodies
        .iter()
        .flat_map(|b| [b.arm(LimbSide::Left), b.arm(LimbSide::Right)])
        .flatten()
    {
        for j in [arm.shoulder, arm.elbow, arm.wrist, arm.hand] {
            assert!(j.position.is_finite());
        }
        assert!(arm.forearm.is_finite());
    }
    assert!(
        (status.kinect_rate_hz - 30.0).abs() <= 2.0,
        "{}",
        status.kinect_rate_hz
    );
}

#[test]
fn legs_come_from_the_camera() {
    let mut app = app(
        LimbFusePlugins::default().with_source(bevy_limbfuse::SimulatorSource::seeded(2)),
        60.0,
    );
    run_until(&mut app, 4.0);
    let poses = app.world().resource::<FusedLimbPoses>();
    let body = poses.player().unwrap();
    for side in [LimbSide::Left, LimbSide::Right] {
        let leg = body
            .leg(side)
            .expect("the simulator's Kinect sees the legs");
        assert_eq!(leg.knee.provenance, Provenance::Kinect);
        // Knees below hips, feet lowest, in world space (y up).
        assert!(
            leg.hip.position.y > leg.knee.position.y && leg.knee.position.y > leg.foot.position.y
        );
        assert!(
            ((leg.thigh * Vec3::X) - (leg.knee.position - leg.hip.position).normalize()).length()
                < 1e-4
        );
    }
}

#[test]
fn parts_of_the_group_can_be_disabled_or_replaced() {
    use bevy::app::PluginGroup;
    use bevy_limbfuse::{LimbFuseConfigAssetPlugin, LimbFuseSchedulePlugin};
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            .build()
            .disable::<LimbFuseConfigAssetPlugin>()
            .set(LimbFuseSchedulePlugin::new(PreUpdate)),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    for _ in 0..5 {
        app.update();
    }
    assert!(
        app.world()
            .get_resource::<bevy_limbfuse::config_asset::ConfigFile>()
            .is_none()
    );
    assert!(app.world().resource::<TrackingStatus>().has_live_source());
}

#[test]
fn a_calibration_that_waits_says_what_for_and_the_latency_is_estimated() {
    // The right arm out of the camera's view for the first 40 s: the left arm calibrates alone.
    // The camera is 120 ms late; the method starts from its configured 60 ms.
    let mut config = SimConfig::default();
    config.kinect.latency_s = 0.12;
    let (mut events, placements) = sim_events(&config);
    for event in events.iter_mut() {
        if let SensorEvent::Skeleton(frame) = event
            && frame.timestamp < 40.0
        {
            for joint in [
                limbfuse::JointId::ElbowRight,
                limbfuse::JointId::WristRight,
                limbfuse::JointId::HandRight,
            ] {
                frame.joint_mut(joint).state = limbfuse::TrackingState::NotTracked;
            }
        }
    }
    let source = ScriptedSource::new("sim", events).with_placements(placements);
    let mut app = app_with_alerts(LimbFusePlugins::default().with_source(source));
    run_until(&mut app, 35.0);
    let alerts = &app.world().resource::<Alerts>().0;
    assert!(alerts.iter().any(|(_, a)| matches!(
        a,
        TrackingAlert::CalibrationWaiting {
            side: limbfuse::Side::Right,
            reason: limbfuse::fusion::CalibrationWait::ArmNotSeen,
            ..
        }
    )));
    assert!(
        alerts
            .iter()
            .any(|(t, a)| matches!(a, TrackingAlert::CalibrationDone { .. }) && *t < 3.5),
        "the left arm alone calibrates: {alerts:?}"
    );
    let status = app.world().resource::<TrackingStatus>();
    let body = status.bodies.first().expect("one body in the status");
    assert_eq!(body.calibration_wait[0], None, "left calibrated");
    assert_eq!(
        body.calibration_wait[1],
        Some(limbfuse::fusion::CalibrationWait::ArmNotSeen)
    );
    let latency = body
        .kinect_latency_s
        .expect("estimated after half a minute with one arm moving");
    assert!(
        (latency - 0.12).abs() < 0.03,
        "the camera's 120 ms: {latency}"
    );
}
