//! A VMC sender driving the plugin over a real UDP socket on loopback (feature `vmc`): the
//! sender streams the left arm's bones (`/VMC/Ext/Bone/Pos` local rotations under a turned root and
//! hips, in Unity's frame), a scripted camera sees the body, the arm calibrates in a T-pose, and
//! once the camera loses sight of the arm the VMC forearm alone turns it down: the wrist follows.
//! Garbage on the port is counted in the source's status and changes nothing else.
#![cfg(feature = "vmc")]

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::SensorPose;
use bevy_limbfuse::io::vmc::{VmcConfig, VmcPlacement, to_unity};
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{ScriptedSource, vmc_input};
use limbfuse::glam::{Mat3, Quat, Vec3};
use limbfuse::whole_body::Bone;
use limbfuse::{Joint, JointId, Segment, SensorEvent, Side, SkeletonFrame, TrackingState};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

#[path = "support/orientation_source.rs"]
mod orientation_source;
use orientation_source::left_arm;

/// The camera sees the whole arm until then, s; the body stays in view.
const ARM_HIDDEN_AT: f64 = 3.6;
/// The sender turns the forearm down 60° from then, s, over 0.6 s.
const TURN_AT: f64 = 4.0;
/// The end of the run, s.
const END: f64 = 5.2;
const TURN_DEG: f32 = 60.0;

fn left_shoulder() -> Vec3 {
    Vec3::new(-0.19, 0.45, 2.0)
}

/// The left arm's T-pose segment frame in camera space: x outward along the bone, y up.
fn t_pose_segment() -> Quat {
    Quat::from_mat3(&Mat3::from_cols(Vec3::NEG_X, Vec3::Y, Vec3::NEG_Z))
}

/// How far the forearm is turned down at `t`, degrees.
fn forearm_down_deg(t: f64) -> f32 {
    let x = ((t - TURN_AT) / 0.6).clamp(0.0, 1.0) as f32;
    TURN_DEG * x * x * (3.0 - 2.0 * x)
}

/// The left forearm's segment frame at `t`: turned down in the frontal plane.
fn forearm(t: f64) -> Quat {
    Quat::from_rotation_z(forearm_down_deg(t).to_radians()) * t_pose_segment()
}

/// What the camera sees at `t`: both arms in T-pose (the left forearm as the tracker turns it),
/// the left elbow, wrist and hand out of sight from `ARM_HIDDEN_AT`.
fn frame(t: f64) -> SkeletonFrame {
    let mut frame = SkeletonFrame::empty(t, 1);
    let centre = Vec3::new(0.0, 0.45, 2.0);
    let shoulder = left_shoulder();
    let elbow = shoulder + Vec3::NEG_X * 0.30;
    let wrist = elbow + forearm(t) * Vec3::X * 0.25;
    let hand = wrist + forearm(t) * Vec3::X * 0.08;
    let right = |x: f32| Joint::tracked(Vec3::new(x, 0.45, 2.0));
    let hidden = t >= ARM_HIDDEN_AT;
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

/// The sender's world (Y up, its own heading) from camera space: a user facing the camera faces
/// the stage's +Z (half a turn about y), then the sender's heading, another 0.8 rad.
fn camera_to_sender() -> Quat {
    Quat::from_rotation_y(std::f32::consts::PI + 0.8)
}

/// The bone's world rotation on the sender's stage at `t` (T-pose = identity): its camera-space
/// segment frame turned onto the stage, less its T-pose frame.
fn world(bone: Bone, t: f64) -> Quat {
    let segment = match bone {
        Bone::LeftUpperArm => t_pose_segment(),
        _ => forearm(t),
    };
    (camera_to_sender() * segment * bone.t_pose_frame().inverse()).normalize()
}

fn bone_message(name: &str, local: Quat) -> OscPacket {
    let (p, q) = to_unity(Vec3::new(0.0, 0.1, 0.0), local);
    let mut args = vec![OscType::String(name.into())];
    args.extend(p.into_iter().chain(q).map(OscType::Float));
    OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Bone/Pos".into(),
        args,
    })
}

/// The sender: the left arm's chain as local rotations, one bundle at 100 Hz on the app's clock
/// until `stop`. The root carries part of the heading, the hips the rest; the spine, chest and
/// shoulder are at rest.
fn stream(receiver: SocketAddr, startup: Instant, stop: Arc<AtomicBool>) -> usize {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let root = Quat::from_rotation_y(0.3);
    let hips =
        root.inverse() * camera_to_sender() * Quat::from_rotation_y(std::f32::consts::PI).inverse();
    let mut next = Instant::now();
    let mut sent = 0;
    while !stop.load(Ordering::Relaxed) {
        let t = startup.elapsed().as_secs_f64();
        // Hips and root compose to the sender's heading; the upper arm's local is then its world
        // against that heading, the forearm's against the upper arm.
        let heading = root * hips;
        let upper = world(Bone::LeftUpperArm, t);
        let lower = world(Bone::LeftLowerArm, t);
        let (p, q) = to_unity(Vec3::ZERO, root);
        let mut root_args = vec![OscType::String("root".into())];
        root_args.extend(p.into_iter().chain(q).map(OscType::Float));
        let bundle = OscPacket::Bundle(OscBundle {
            timetag: OscTime {
                seconds: 0,
                fractional: 1,
            },
            content: vec![
                OscPacket::Message(OscMessage {
                    addr: "/VMC/Ext/Root/Pos".into(),
                    args: root_args,
                }),
                bone_message("Hips", hips),
                bone_message("Spine", Quat::IDENTITY),
                bone_message("Chest", Quat::IDENTITY),
                bone_message("LeftShoulder", Quat::IDENTITY),
                bone_message("LeftUpperArm", heading.inverse() * upper),
                bone_message("LeftLowerArm", upper.inverse() * lower),
            ],
        });
        socket
            .send_to(&rosc::encoder::encode(&bundle).unwrap(), receiver)
            .unwrap();
        sent += 1;
        next += Duration::from_millis(10);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    sent
}

/// Deterministic garbage (xorshift), never starting like an OSC message or bundle.
fn garbage(state: &mut u64, len: usize) -> Vec<u8> {
    let mut bytes: Vec<u8> = (0..len)
        .map(|_| {
            *state ^= *state << 13;
            *state ^= *state >> 7;
            *state ^= *state << 17;
            (*state >> 24) as u8
        })
        .collect();
    bytes[0] = b'x';
    bytes
}

#[test]
fn a_vmc_sender_calibrates_and_turns_the_forearm() {
    let config = VmcConfig::new(
        "127.0.0.1:0",
        vec![
            VmcPlacement::bone(Bone::LeftUpperArm, Side::Left, Segment::UpperArm).with_device_id(0),
            VmcPlacement::bone(Bone::LeftLowerArm, Side::Left, Segment::Forearm).with_device_id(1),
        ],
    );
    let frames = (0..=(END * 30.0) as u32)
        .map(|k| SensorEvent::Skeleton(Box::new(frame(f64::from(k) / 30.0))))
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
            .with_source(vmc_input(config).unwrap())
            .with_source(ScriptedSource::new("camera", frames)),
    ));
    app.update();
    let name = app.world().resource::<TrackingStatus>().sources[0]
        .name
        .clone();
    let receiver: SocketAddr = name.trim_start_matches("vmc ").parse().unwrap();
    let startup = app.world().resource::<Time<Real>>().startup();
    let stop = Arc::new(AtomicBool::new(false));
    let sender = {
        let stop = stop.clone();
        std::thread::spawn(move || stream(receiver, startup, stop))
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
            // Garbage from a stranger on the VMC port, while the arm calibrates.
            let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            for i in 0..200 {
                stranger
                    .send_to(&garbage(&mut state, 1 + i % 64), receiver)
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
    let bundles = sender.join().unwrap();

    // Counted once the receiver has read them all: wait on the count, not a clock.
    let deadline = Instant::now() + Duration::from_secs(30);
    while app.world().resource::<TrackingStatus>().sources[0].malformed < 200 {
        assert!(Instant::now() < deadline, "garbage not counted");
        app.update();
    }
    orientation_source::assert_garbage_counted_and_nothing_else(&app, "vmc ");

    // The camera no longer sees the forearm, only the body: the wrist rests on the VMC bone.
    let before = before_turn.expect("the arm was tracked before the turn");
    let (turned, wrist_moved, elbow_moved) = orientation_source::forearm_turn(&app, &before);
    println!(
        "plugin: the VMC sender turned the forearm {TURN_DEG}°; the fused forearm turned \
         {turned:.2}°, the wrist moved {:.1} cm, the elbow {:.1} cm ({bundles} bundles sent)",
        wrist_moved * 100.0,
        elbow_moved * 100.0
    );
    assert!((turned - TURN_DEG).abs() < 1.0, "{turned}");
    assert!((wrist_moved - 0.25).abs() < 0.01, "{wrist_moved}");
    assert!(elbow_moved < 0.02, "{elbow_moved}");
}
