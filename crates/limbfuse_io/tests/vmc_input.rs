//! The VMC input over a real UDP socket on 127.0.0.1, fed by `rosc`'s encoder: trackers and bones
//! come out as orientation samples on their device ids (a tracker's quaternion exactly the one
//! sent, converted; a bone's its chain's local rotations composed), garbage and unreadable
//! messages are counted as malformed and change nothing else, unmapped trackers are skipped and
//! counted apart; and limbfuse's own VMC output, sent to the input, gives back the arms' world
//! orientations of the body it encoded: the conversion is consistent both ways.
#![cfg(feature = "vmc")]

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use limbfuse::fusion::{ArmPose, PoseSource};
use limbfuse::glam::{EulerRot, Quat, Vec3, Vec4};
use limbfuse::whole_body::{Bone, WholeBody};
use limbfuse::{Joint, JointId, OrientationSample, Segment, SensorEvent, Side, SkeletonFrame};
use limbfuse_io::source::{SampleSource, SourceState, vmc_input};
use limbfuse_io::vmc::input::{VmcReceiver, stage_to_earth};
use limbfuse_io::vmc::{VmcConfig, VmcPlacement, VmcStream, from_unity, to_unity};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// The largest difference between two rotations' components (either sign of the second).
fn difference(a: Quat, b: Quat) -> f32 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    (Vec4::from(a) - Vec4::from(b)).abs().max_element()
}

/// A rotation in Unity's `[x, y, z, w]`, distinct for each `i` and `k`, not round numbers.
fn unity_rotation(i: usize, k: usize) -> [f32; 4] {
    Quat::from_euler(
        EulerRot::YXZ,
        0.3 + 0.07 * i as f32 - 0.2 * k as f32,
        -0.4 + 0.011 * i as f32 + 0.13 * k as f32,
        0.2 - 0.05 * i as f32 + 0.3 * k as f32,
    )
    .to_array()
}

fn message(addr: &str, name: &str, position: [f32; 3], rotation: [f32; 4]) -> OscPacket {
    let mut args = vec![OscType::String(name.into())];
    args.extend(position.into_iter().chain(rotation).map(OscType::Float));
    OscPacket::Message(OscMessage {
        addr: addr.into(),
        args,
    })
}

fn bundle(content: Vec<OscPacket>) -> OscPacket {
    OscPacket::Bundle(OscBundle {
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    })
}

fn encode(packet: &OscPacket) -> Vec<u8> {
    rosc::encoder::encode(packet).unwrap()
}

/// The address a source's name carries ("vmc 127.0.0.1:PORT").
fn bound(source: &impl SampleSource) -> SocketAddr {
    source
        .name()
        .strip_prefix("vmc ")
        .and_then(|a| a.parse().ok())
        .expect("the name carries the bound address")
}

/// Polls until `n` orientation samples have come (or fails after a deadline generous for a loaded
/// machine); returns how many other events came.
fn take_samples(
    source: &mut impl SampleSource,
    samples: &mut Vec<OrientationSample>,
    n: usize,
) -> usize {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut others = 0;
    let mut out = Vec::new();
    while samples.len() < n {
        assert!(
            Instant::now() < deadline,
            "{} of {n} samples",
            samples.len()
        );
        out.clear();
        source.poll(f64::INFINITY, &mut out);
        for event in out.drain(..) {
            match event {
                SensorEvent::Orientation(sample) => samples.push(sample),
                _ => others += 1,
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    others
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

const CHAIN: [&str; 6] = [
    "Hips",
    "Spine",
    "Chest",
    "LeftShoulder",
    "LeftUpperArm",
    "LeftLowerArm",
];

#[test]
fn trackers_and_bones_arrive_converted_and_garbage_is_counted() {
    let config = VmcConfig::new(
        "127.0.0.1:0",
        vec![
            VmcPlacement::tracker("LHR-AAAA0001", Side::Right, Segment::Forearm).with_device_id(4),
            VmcPlacement::bone(Bone::LeftUpperArm, Side::Left, Segment::UpperArm).with_device_id(5),
            VmcPlacement::bone(Bone::LeftLowerArm, Side::Left, Segment::Forearm).with_device_id(6),
        ],
    );
    let mut source = vmc_input(config.clone()).unwrap();
    assert_eq!(source.placements(), Some(config.placements()));
    let receiver = bound(&source);
    source.start(Instant::now());
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();

    // Frames of a sender: a tracker, an unmapped tracker, an HMD and the root, and the left arm's
    // chain in a nested bundle with the time and the "OK" VMC sends.
    let frames = 20;
    let frame = |i: usize| {
        let chain = CHAIN
            .iter()
            .enumerate()
            .map(|(k, name)| {
                message(
                    "/VMC/Ext/Bone/Pos",
                    name,
                    [0.0, 0.1, 0.0],
                    unity_rotation(i, k),
                )
            })
            .collect();
        bundle(vec![
            message(
                "/VMC/Ext/Root/Pos",
                "root",
                [0.5, 0.0, -0.2],
                unity_rotation(i, 9),
            ),
            message(
                "/VMC/Ext/Tra/Pos",
                "LHR-AAAA0001",
                [0.3, 1.2, 0.4],
                unity_rotation(i, 7),
            ),
            message(
                "/VMC/Ext/Tra/Pos",
                "LHR-UNMAPPED",
                [0.0; 3],
                unity_rotation(i, 8),
            ),
            message(
                "/VMC/Ext/Hmd/Pos",
                "HMD-1",
                [0.0, 1.6, 0.0],
                unity_rotation(i, 6),
            ),
            bundle(chain),
            OscPacket::Message(OscMessage {
                addr: "/VMC/Ext/T".into(),
                args: vec![OscType::Float(i as f32 / 30.0)],
            }),
        ])
    };
    for i in 0..frames {
        sender.send_to(&encode(&frame(i)), receiver).unwrap();
    }
    let mut samples = Vec::new();
    assert_eq!(take_samples(&mut source, &mut samples, 3 * frames), 0);
    assert_eq!(source.state(), SourceState::Running);

    // Garbage, and messages to read addresses that cannot be read: each one malformed.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut bad = 0;
    for i in 0..100 {
        sender
            .send_to(&garbage(&mut state, 1 + i % 64), receiver)
            .unwrap();
        bad += 1;
    }
    let mut cut = encode(&frame(0));
    cut.truncate(cut.len() / 2);
    let unreadable = [
        cut,
        // A tracker's rotation with a NaN, a bone with a string for a number, a root with too few.
        encode(&message(
            "/VMC/Ext/Tra/Pos",
            "LHR-AAAA0001",
            [0.0; 3],
            [0.0, f32::NAN, 0.0, 1.0],
        )),
        encode(&OscPacket::Message(OscMessage {
            addr: "/VMC/Ext/Bone/Pos".into(),
            args: vec![
                OscType::String("LeftLowerArm".into()),
                OscType::String("0".into()),
            ],
        })),
        encode(&OscPacket::Message(OscMessage {
            addr: "/VMC/Ext/Root/Pos".into(),
            args: vec![OscType::String("root".into()), OscType::Float(0.0)],
        })),
    ];
    for datagram in &unreadable {
        sender.send_to(datagram, receiver).unwrap();
        bad += 1;
    }
    // Then the sender goes on, and its samples still come through.
    for i in frames..frames + 5 {
        sender.send_to(&encode(&frame(i)), receiver).unwrap();
    }
    assert_eq!(take_samples(&mut source, &mut samples, 3 * (frames + 5)), 0);
    let deadline = Instant::now() + Duration::from_secs(30);
    while source.malformed() < bad && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut out = Vec::new();
    source.poll(f64::INFINITY, &mut out);
    assert!(out.is_empty(), "nothing more: {out:?}");
    assert_eq!(source.malformed(), bad);
    assert_eq!(source.dropped(), 0);

    // Against what was sent, frame by frame, converted here from the sent numbers.
    let of = |id: u32| samples.iter().filter(move |s| s.device_id == id);
    assert_eq!((of(4).count(), of(5).count(), of(6).count()), (25, 25, 25));
    let convert = |rotation: [f32; 4]| from_unity([0.0; 3], rotation).1;
    let mut worst_tracker = 0.0f32;
    for (i, s) in of(4).enumerate() {
        let expected = stage_to_earth() * convert(unity_rotation(i, 7));
        worst_tracker = worst_tracker.max(difference(s.orientation, expected));
    }
    let mut worst_bone = 0.0f32;
    for (id, bone, links) in [(5, Bone::LeftUpperArm, 5), (6, Bone::LeftLowerArm, 6)] {
        for (i, s) in of(id).enumerate() {
            let world = CHAIN[..links]
                .iter()
                .enumerate()
                .fold(convert(unity_rotation(i, 9)), |world, (k, _)| {
                    world * convert(unity_rotation(i, k))
                });
            let expected = stage_to_earth() * world * bone.t_pose_frame();
            worst_bone = worst_bone.max(difference(s.orientation, expected));
        }
    }
    assert!(
        samples
            .windows(2)
            .filter(|w| w[0].device_id == w[1].device_id)
            .all(|w| w[0].timestamp <= w[1].timestamp)
    );
    println!(
        "VMC input: {} samples; worst difference from the sent rotations converted: tracker \
         {worst_tracker:e}, composed bones {worst_bone:e}; {bad} malformed datagrams counted",
        samples.len()
    );
    assert!(worst_tracker < 1e-6, "{worst_tracker}");
    assert!(worst_bone < 1e-6, "{worst_bone}");
}

#[test]
fn unmapped_trackers_and_bones_are_counted_apart_from_malformed_input() {
    let config = VmcConfig::new(
        "127.0.0.1:0",
        vec![VmcPlacement::tracker("T1", Side::Left, Segment::Forearm)],
    );
    let mut receiver = VmcReceiver::bind(config).unwrap();
    let address = receiver.local_addr().unwrap();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let epoch = Instant::now();
    let mut out = Vec::new();
    let mut deliver = |datagram: &[u8], receiver: &mut VmcReceiver| {
        sender.send_to(datagram, address).unwrap();
        // Each datagram is handled before the next is sent: counts are exact.
        let deadline = Instant::now() + Duration::from_secs(30);
        while !receiver.poll_once(epoch, &mut out) {
            assert!(Instant::now() < deadline, "the datagram did not arrive");
        }
    };
    let identity = to_unity(Vec3::ZERO, Quat::IDENTITY).1;
    deliver(
        &encode(&bundle(vec![
            message("/VMC/Ext/Tra/Pos", "T1", [0.0; 3], identity),
            message("/VMC/Ext/Tra/Pos", "T2", [0.0; 3], identity),
            message("/VMC/Ext/Con/Pos", "C1", [0.0; 3], identity),
            message("/VMC/Ext/Bone/Pos", "LeftHand", [0.0; 3], identity),
            message("/VMC/Ext/Blend/Val", "Joy", [0.0; 3], identity),
        ])),
        &mut receiver,
    );
    deliver(b"not osc", &mut receiver);
    let counters = receiver.counters();
    assert_eq!(out.len(), 1);
    assert_eq!(counters.unmapped(), 3);
    assert_eq!(counters.ignored(), 1);
    assert_eq!(counters.malformed(), 1);
}

fn t_pose_arm_frame(side: Side) -> Quat {
    // Camera space, a user facing the camera: the left arm points camera −x, up is y.
    let outward = match side {
        Side::Left => Vec3::NEG_X,
        Side::Right => Vec3::X,
    };
    let forward = Vec3::NEG_Z;
    let z = match side {
        Side::Left => forward,
        Side::Right => -forward,
    };
    Quat::from_mat3(&limbfuse::glam::Mat3::from_cols(outward, Vec3::Y, z))
}

/// A body at frame `i`: leaning and turned a little, both arms moving (with roll about the bones),
/// as the fused arms give them.
fn body(i: usize) -> WholeBody {
    let t = i as f32 * 0.1;
    let mut frame = SkeletonFrame::empty(f64::from(i as u32) / 30.0, 1);
    let lean = Quat::from_rotation_y(0.2 * t.sin()) * Quat::from_rotation_x(0.1 + 0.05 * t);
    let hips = Vec3::new(0.1, -0.2, 2.4);
    let at = |offset: Vec3| Joint::tracked(hips + lean * offset);
    let shoulder = |side: Side| match side {
        Side::Left => hips + lean * Vec3::new(-0.19, 0.5, 0.0),
        Side::Right => hips + lean * Vec3::new(0.19, 0.5, 0.0),
    };
    *frame.joint_mut(JointId::HipCenter) = Joint::tracked(hips);
    *frame.joint_mut(JointId::Spine) = at(Vec3::new(0.0, 0.15, 0.0));
    *frame.joint_mut(JointId::ShoulderCenter) = at(Vec3::new(0.0, 0.45, 0.0));
    *frame.joint_mut(JointId::Head) = at(Vec3::new(0.0, 0.65, 0.0));
    *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(shoulder(Side::Left));
    *frame.joint_mut(JointId::ShoulderRight) = Joint::tracked(shoulder(Side::Right));
    for (side, x) in [(Side::Left, -0.09), (Side::Right, 0.09)] {
        let [hip, knee, ankle, foot] = JointId::leg(side);
        *frame.joint_mut(hip) = at(Vec3::new(x, -0.05, 0.0));
        *frame.joint_mut(knee) = at(Vec3::new(x, -0.47, 0.02));
        *frame.joint_mut(ankle) = at(Vec3::new(x, -0.87, 0.0));
        *frame.joint_mut(foot) = at(Vec3::new(x, -0.9, -0.1));
    }
    let arm = |side: Side, phase: f32| {
        let upper_arm = Quat::from_rotation_z(0.6 * (t + phase).sin())
            * Quat::from_rotation_y(0.3 * (t + phase).cos())
            * t_pose_arm_frame(side)
            * Quat::from_rotation_x(0.4 + t);
        let forearm = upper_arm * Quat::from_rotation_z(0.8 + 0.3 * t) * Quat::from_rotation_x(0.5);
        let shoulder = shoulder(side);
        let elbow = shoulder + upper_arm * Vec3::X * 0.29;
        let wrist = elbow + forearm * Vec3::X * 0.25;
        ArmPose {
            timestamp: frame.timestamp,
            shoulder,
            elbow,
            wrist,
            hand: wrist + forearm * Vec3::X * 0.08,
            upper_arm,
            forearm,
            source: PoseSource::Fused,
        }
    };
    let (left, right) = (arm(Side::Left, 0.0), arm(Side::Right, 1.0));
    WholeBody::from_parts(&frame, [Some(&left), Some(&right)]).expect("the torso is in view")
}

#[test]
fn limbfuses_own_vmc_output_gives_back_the_arms_of_the_body_it_encoded() {
    let arms = [
        (Bone::LeftUpperArm, Side::Left, Segment::UpperArm),
        (Bone::LeftLowerArm, Side::Left, Segment::Forearm),
        (Bone::RightUpperArm, Side::Right, Segment::UpperArm),
        (Bone::RightLowerArm, Side::Right, Segment::Forearm),
    ];
    let config = VmcConfig::new(
        "127.0.0.1:0",
        arms.iter()
            .map(|&(bone, side, segment)| VmcPlacement::bone(bone, side, segment))
            .collect(),
    );
    let mut source = vmc_input(config).unwrap();
    let receiver = bound(&source);
    source.start(Instant::now());
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let frames = 30;
    let bodies: Vec<WholeBody> = (0..frames).map(body).collect();
    let mut stream = VmcStream::new();
    for (i, body) in bodies.iter().enumerate() {
        let datagram = stream.datagram(body, i as f64 / 30.0).unwrap();
        sender.send_to(&datagram, receiver).unwrap();
    }
    let mut samples = Vec::new();
    assert_eq!(take_samples(&mut source, &mut samples, 4 * frames), 0);
    assert_eq!(source.malformed(), 0);

    // From the body itself, camera space: its segment frame (x along the bone), turned onto the
    // stage (a level floor: half a turn about y, a user facing the camera faces the stage's +Z),
    // then into limbfuse's z-up earth frame.
    let onto_stage = Quat::from_rotation_y(std::f32::consts::PI);
    let mut worst = 0.0f32;
    let mut worst_axis = 0.0f32;
    for (i, body) in bodies.iter().enumerate() {
        for (device_id, &(bone, ..)) in arms.iter().enumerate() {
            let s = samples
                .iter()
                .filter(|s| s.device_id == device_id as u32)
                .nth(i)
                .expect("a sample per frame");
            let expected = stage_to_earth() * onto_stage * body.segment(bone);
            worst = worst.max(difference(s.orientation, expected));
            // And the sensor's x is the bone, head to tail.
            let along = (body.tail(bone) - body.head(bone)).normalize();
            let axis = stage_to_earth() * onto_stage * along;
            worst_axis = worst_axis.max((s.orientation * Vec3::X).distance(axis));
        }
    }
    println!(
        "VMC round trip: {} arm orientations from limbfuse's own VMC output; worst difference \
         from the body's {worst:e} (quaternion components), {worst_axis:e} (bone direction)",
        samples.len()
    );
    assert!(worst < 1e-5, "{worst}");
    assert!(worst_axis < 1e-5, "{worst_axis}");
}
