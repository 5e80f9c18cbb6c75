//! A SlimeVR tracker driving the plugin over a real UDP socket on loopback: an emulated tracker
//! (the protocol as `docs/slimevr.md` describes it) with two sensors on the left arm streams the
//! arm's orientations, a scripted camera sees the body, the arm calibrates in a T-pose, and once
//! the camera loses sight of the arm the tracker alone turns the forearm down: the wrist follows.
//! A flood of garbage on the tracker port is counted in the source's status and changes nothing
//! else. The tracker's reset buttons (user actions) reset tracking as the game's
//! `TrackingReset` does.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::io::slimevr::{
    EmulatedTracker, Handshake, MacAddress, RotationKind, SlimeVrConfig, TrackerPacket,
    TrackerPlacement, UserAction,
};
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::restart::Reset;
use bevy_limbfuse::source::{ScriptedSource, slimevr_trackers};
use bevy_limbfuse::{SensorPose, Trackers};
use limbfuse::glam::{Mat3, Quat, Vec3};
use limbfuse::{Joint, JointId, Segment, SensorEvent, Side, SkeletonFrame, TrackingState};

#[path = "support/orientation_source.rs"]
mod orientation_source;
use orientation_source::left_arm;

const MAC: MacAddress = MacAddress([0x24, 0x0a, 0xc4, 0x11, 0x22, 0x33]);
/// The camera sees the whole arm until then, s; the body stays in view.
const ARM_HIDDEN_AT: f64 = 3.6;
/// The tracker turns the forearm down 60° from then, s, over 0.6 s.
const TURN_AT: f64 = 4.0;
/// The end of the run, s.
const END: f64 = 5.2;
const TURN_DEG: f32 = 60.0;

/// What the camera and the tracker play: when the camera loses the arm, when the forearm turns.
#[derive(Debug, Clone, Copy)]
struct Script {
    arm_hidden_at: f64,
    turn_at: f64,
}

/// The forearm turned down out of the camera's sight.
const TURN: Script = Script {
    arm_hidden_at: ARM_HIDDEN_AT,
    turn_at: TURN_AT,
};
/// A T-pose held in full view.
const STILL: Script = Script {
    arm_hidden_at: f64::INFINITY,
    turn_at: f64::INFINITY,
};

fn left_shoulder() -> Vec3 {
    Vec3::new(-0.19, 0.45, 2.0)
}

/// The left arm's T-pose segment frame in camera space: x outward along the bone, y up.
fn t_pose_segment() -> Quat {
    Quat::from_mat3(&Mat3::from_cols(Vec3::NEG_X, Vec3::Y, Vec3::NEG_Z))
}

/// How far the forearm is turned down at `t`, degrees.
fn forearm_down_deg(t: f64, script: Script) -> f32 {
    let x = ((t - script.turn_at) / 0.6).clamp(0.0, 1.0) as f32;
    TURN_DEG * x * x * (3.0 - 2.0 * x)
}

/// The left forearm's segment frame at `t`: turned down in the frontal plane.
fn forearm(t: f64, script: Script) -> Quat {
    Quat::from_rotation_z(forearm_down_deg(t, script).to_radians()) * t_pose_segment()
}

/// What the camera sees at `t`: both arms in T-pose (the left forearm as the tracker turns it),
/// the left elbow, wrist and hand out of sight from `script.arm_hidden_at`.
fn frame(t: f64, script: Script) -> SkeletonFrame {
    let mut frame = SkeletonFrame::empty(t, 1);
    let centre = Vec3::new(0.0, 0.45, 2.0);
    let shoulder = left_shoulder();
    let elbow = shoulder + Vec3::NEG_X * 0.30;
    let wrist = elbow + forearm(t, script) * Vec3::X * 0.25;
    let hand = wrist + forearm(t, script) * Vec3::X * 0.08;
    let right = |x: f32| Joint::tracked(Vec3::new(x, 0.45, 2.0));
    let hidden = t >= script.arm_hidden_at;
    let arm_joint = |p: Vec3| {
        let mut joint = Joint::tracked(p);
        if hidden {
            joint.state = TrackingState::NotTracked;
        }
        joint
    };
    *frame.joint_mut(JointId::ShoulderCenter) = Joint::tracked(centre);
    *frame.joint_mut(JointId::Head) = Joint::tracked(centre + Vec3::Y * 0.2);
    *frame.joint_mut(JointId::Spine) = Joint::tracked(centre - Vec3::Y * 0.3);
    *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(shoulder);
    *frame.joint_mut(JointId::ElbowLeft) = arm_joint(elbow);
    *frame.joint_mut(JointId::WristLeft) = arm_joint(wrist);
    *frame.joint_mut(JointId::HandLeft) = arm_joint(hand);
    *frame.joint_mut(JointId::ShoulderRight) = right(0.19);
    *frame.joint_mut(JointId::ElbowRight) = right(0.49);
    *frame.joint_mut(JointId::WristRight) = right(0.74);
    *frame.joint_mut(JointId::HandRight) = right(0.82);
    frame
}

/// What the tracker's sensor on `segment` sends at `t`: its orientation in a z-up world of the
/// tracker's own heading, strapped x along the bone and rolled about it.
fn sensor_rotation(segment: Segment, t: f64, script: Script) -> Quat {
    let (segment_frame, roll) = match segment {
        Segment::UpperArm => (t_pose_segment(), 0.4),
        Segment::Forearm => (forearm(t, script), 1.3),
    };
    let camera_to_tracker_world =
        Quat::from_rotation_z(-0.8) * Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
    (camera_to_tracker_world * segment_frame * Quat::from_rotation_x(roll)).normalize()
}

/// The tracker: shakes hands, then streams both sensors at 100 Hz on the app's clock until `stop`,
/// pressing its button for each action that comes through `buttons`.
fn stream(
    server: SocketAddr,
    startup: Instant,
    stop: Arc<AtomicBool>,
    script: Script,
    buttons: Receiver<UserAction>,
) -> Duration {
    let mut tracker = EmulatedTracker::new(server).unwrap();
    let handshake = Handshake {
        board: 4,
        imu: 10,
        mcu: 2,
        protocol_version: 19,
        firmware: "0.5.3".into(),
        mac: Some(MAC),
    };
    let delay = tracker
        .shake_hands(&handshake, Duration::from_secs(1), Duration::from_secs(30))
        .unwrap();
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let t = startup.elapsed().as_secs_f64();
        for (sensor_id, segment) in [(0, Segment::UpperArm), (1, Segment::Forearm)] {
            tracker
                .send(&TrackerPacket::Rotation {
                    sensor_id,
                    kind: RotationKind::Normal,
                    rotation: sensor_rotation(segment, t, script),
                    accuracy: 0,
                })
                .unwrap();
        }
        for action in buttons.try_iter() {
            tracker.send(&TrackerPacket::UserAction { action }).unwrap();
        }
        next += Duration::from_millis(10);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    delay
}

/// Deterministic garbage (xorshift).
fn garbage(state: &mut u64, len: usize) -> Vec<u8> {
    (0..len)
        .map(|_| {
            *state ^= *state << 13;
            *state ^= *state >> 7;
            *state ^= *state << 17;
            (*state >> 24) as u8
        })
        .collect()
}

/// The left arm's two trackers: one tracker, its main sensor on the upper arm, its extension on
/// the forearm.
fn trackers() -> SlimeVrConfig {
    SlimeVrConfig::new(
        "127.0.0.1:0",
        [(0, Segment::UpperArm), (1, Segment::Forearm)]
            .into_iter()
            .map(|(sensor, segment)| TrackerPlacement {
                device_id: Some(u32::from(sensor)),
                ..TrackerPlacement::by_mac(MAC, sensor, Side::Left, segment)
            })
            .collect(),
    )
    // The emulated tracker shakes hands by itself: no discovery.
    .with_discovery(None)
}

/// The plugin with the SlimeVR source and a camera playing `script` until `end`, s; the
/// tracker's address.
fn app_with_tracker(script: Script, end: f64) -> (App, SocketAddr) {
    let frames = (0..=(end * 30.0) as u32)
        .map(|k| SensorEvent::Skeleton(Box::new(frame(f64::from(k) / 30.0, script))))
        .collect();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            // The user's own left arm, not its mirror image.
            .with_sensor(SensorPose {
                mirror: false,
                ..SensorPose::default()
            })
            .with_source(slimevr_trackers(trackers()).unwrap())
            .with_source(ScriptedSource::new("camera", frames)),
    ));
    app.update();
    let name = app.world().resource::<TrackingStatus>().sources[0]
        .name
        .clone();
    (app, name.trim_start_matches("slimevr ").parse().unwrap())
}

#[test]
fn a_slimevr_tracker_calibrates_and_turns_the_forearm() {
    let (mut app, server) = app_with_tracker(TURN, END);
    let startup = app.world().resource::<Time<Real>>().startup();
    let stop = Arc::new(AtomicBool::new(false));
    let (_buttons, pressed) = channel();
    let tracker = {
        let stop = stop.clone();
        std::thread::spawn(move || stream(server, startup, stop, TURN, pressed))
    };

    let session_time = |app: &App| app.world().resource::<FusedLimbPoses>().session_time;
    let mut flooded = false;
    let mut before_turn = None;
    let deadline = Instant::now() + Duration::from_secs(60);
    while session_time(&app) < END {
        assert!(Instant::now() < deadline, "the app's clock stalled");
        app.update();
        let t = session_time(&app);
        if !flooded && t > 1.0 {
            // Garbage from a stranger on the tracker port, while the arm calibrates.
            let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            for i in 0..200 {
                stranger
                    .send_to(&garbage(&mut state, 1 + i % 64), server)
                    .unwrap();
            }
            flooded = true;
        }
        if t > ARM_HIDDEN_AT && t < TURN_AT && before_turn.is_none() {
            before_turn = left_arm(&app);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    stop.store(true, Ordering::Relaxed);
    let delay = tracker.join().unwrap();
    println!(
        "plugin: SlimeVR handshake answered in {:.3} ms (the issue asks under 100 ms)",
        delay.as_secs_f64() * 1e3
    );

    orientation_source::assert_garbage_counted_and_nothing_else(&app, "slimevr ");

    // The camera no longer sees the forearm, only the body: the wrist rests on the tracker.
    let before = before_turn.expect("the arm was tracked before the turn");
    let (turned, wrist_moved, elbow_moved) = orientation_source::forearm_turn(&app, &before);
    println!(
        "plugin: the tracker turned the forearm {TURN_DEG}°; the fused forearm turned {turned:.2}°, \
         the wrist moved {:.1} cm, the elbow {:.1} cm",
        wrist_moved * 100.0,
        elbow_moved * 100.0
    );
    // Not pulled back toward the last bone the camera saw (it was, by 4.3° in 0.6 s, before the
    // heading correction took only bones the frame shows).
    assert!((turned - TURN_DEG).abs() < 1.0, "{turned}");
    // A 25 cm forearm turned 60° moves the wrist 25 cm.
    assert!((wrist_moved - 0.25).abs() < 0.01, "{wrist_moved}");
    assert!(elbow_moved < 0.02, "{elbow_moved}");
}

/// The resets the plugin did and the alerts it sent, as the game's systems read them.
#[derive(Resource, Default)]
struct ResetsSeen(Vec<TrackingReset>, Vec<TrackingAlert>);

/// Updates `app` until `done` holds for the IMU set's tracker, with a deadline on the wall clock.
fn update_until(app: &mut App, what: &str, done: impl Fn(&limbfuse::fusion::LimbTracker) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        app.update();
        let trackers = app.world().resource::<Trackers>();
        if done(trackers.people().set_tracker(0).expect("one IMU set")) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "{what}: not by {:.2} s",
            trackers.session_time()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_slimevr_trackers_reset_buttons_reset_tracking() {
    let (mut app, server) = app_with_tracker(STILL, 30.0);
    app.init_resource::<ResetsSeen>().add_systems(
        Update,
        |mut resets: MessageReader<TrackingReset>,
         mut alerts: MessageReader<TrackingAlert>,
         mut seen: ResMut<ResetsSeen>| {
            seen.0.extend(resets.read().copied());
            seen.1.extend(alerts.read().cloned());
        },
    );
    let mounting_alerts = |app: &App| {
        app.world()
            .resource::<ResetsSeen>()
            .1
            .iter()
            .filter(|a| matches!(a, TrackingAlert::MountingWaiting { .. }))
            .count()
    };
    let startup = app.world().resource::<Time<Real>>().startup();
    let stop = Arc::new(AtomicBool::new(false));
    let (buttons, pressed) = channel();
    let tracker = {
        let stop = stop.clone();
        std::thread::spawn(move || stream(server, startup, stop, STILL, pressed))
    };
    let slimevr = app.world().resource::<TrackingStatus>().sources[0].id;
    let finding = |t: &limbfuse::fusion::LimbTracker| t.imus().iter().all(|c| c.finding_mounting());
    let aligned = |t: &limbfuse::fusion::LimbTracker| {
        t.imus()
            .iter()
            .all(|c| c.alignment.is_some() && !c.finding_mounting())
    };

    update_until(&mut app, "calibrated from the T-pose", |t| {
        t.is_calibrated() && aligned(t)
    });
    let calibrated_at = app.world().resource::<Trackers>().session_time();

    // Yaw: each IMU's heading fitted from the camera anew, its mounting kept; in full view of a
    // T-pose that takes a moment, then the IMUs are in use again.
    buttons.send(UserAction::ResetYaw).unwrap();
    update_until(&mut app, "a yaw reset fits the headings", finding);
    let yaw_at = app.world().resource::<Trackers>().session_time();
    update_until(&mut app, "the headings fitted", aligned);
    let fitted_at = app.world().resource::<Trackers>().session_time();
    assert_eq!(
        mounting_alerts(&app),
        0,
        "a heading fit asks nothing of the user"
    );

    // Mounting: found anew from the next movement; the user stands still, so it is still being
    // found at the end.
    buttons.send(UserAction::ResetMounting).unwrap();
    update_until(&mut app, "a mounting reset finds the mountings", finding);
    app.update();
    assert!(
        app.world()
            .resource::<ResetsSeen>()
            .1
            .iter()
            .any(|a| matches!(
                a,
                TrackingAlert::MountingWaiting {
                    side: Side::Left,
                    ..
                }
            )),
        "the user is asked to move the arm"
    );
    assert_eq!(mounting_alerts(&app), 1, "once");

    // A pause, or a button nobody knows, resets nothing (sent before the full reset, on the same
    // socket, so the server has taken them when the full reset arrives).
    buttons.send(UserAction::PauseTracking).unwrap();
    buttons.send(UserAction::Other(77)).unwrap();
    // Full: calibrated again from the next still pose.
    buttons.send(UserAction::ResetFull).unwrap();
    update_until(&mut app, "a full reset un-calibrates", |t| {
        !t.is_calibrated()
    });
    let tracker_now = app.world().resource::<Trackers>();
    let set = tracker_now.people().set_tracker(0).unwrap();
    assert!(set.calibration_wait(Side::Left).is_some());
    assert!(set.imus().iter().all(|c| c.alignment.is_none()));
    println!(
        "plugin: calibrated at {calibrated_at:.2} s; yaw reset from the tracker's button at \
         {yaw_at:.2} s, headings fitted again at {fitted_at:.2} s; mounting and full resets done"
    );
    stop.store(true, Ordering::Relaxed);
    tracker.join().unwrap();

    let seen = &app.world().resource::<ResetsSeen>().0;
    assert_eq!(mounting_alerts(&app), 1);
    let expected: Vec<TrackingReset> = [Reset::Yaw, Reset::Mounting, Reset::Full]
        .map(|reset| TrackingReset {
            reset,
            source: Some(slimevr),
        })
        .into();
    assert_eq!(seen, &expected);
}
