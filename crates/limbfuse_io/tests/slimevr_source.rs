//! The SlimeVR source over a real UDP socket on 127.0.0.1, against an emulated tracker: the
//! handshake is answered, two mapped sensors' rotations come out as orientation samples on their
//! device ids (exactly the quaternions sent, the frame conversion being the identity for a tracker
//! strapped x along the bone), an unmapped sensor and a flood of garbage are counted as malformed
//! and change nothing else, and a session recorded from the source replays the same orientations.

use std::time::{Duration, Instant};

use limbfuse::glam::{EulerRot, Quat, Vec3};
use limbfuse::{OrientationSample, Segment, SensorEvent, Side};
use limbfuse_io::session::{SessionHeader, SessionRecord, SessionWriter, read_session};
use limbfuse_io::slimevr::{
    EmulatedTracker, Handshake, MacAddress, RotationKind, SlimeVrConfig, TrackerPacket,
    TrackerPlacement,
};
use limbfuse_io::source::{SampleSource, SourceState, slimevr_trackers};

const MAC: MacAddress = MacAddress([0x24, 0x0a, 0xc4, 0x11, 0x22, 0x33]);

fn placement(sensor: u8, segment: Segment, device_id: u32) -> TrackerPlacement {
    TrackerPlacement {
        device_id: Some(device_id),
        ..TrackerPlacement::by_mac(MAC, sensor, Side::Left, segment)
    }
}

fn rotation(i: usize, sensor: u8) -> Quat {
    // Distinct, normalized, not round numbers: a comparison to 1e-6 means something.
    Quat::from_euler(
        EulerRot::XYZ,
        0.01 * i as f32 + 0.3 * f32::from(sensor),
        -0.02 * i as f32,
        0.7 - 0.013 * i as f32,
    )
}

fn rotation_packet(i: usize, sensor: u8) -> TrackerPacket {
    TrackerPacket::Rotation {
        sensor_id: sensor,
        kind: RotationKind::Normal,
        rotation: rotation(i, sensor),
        accuracy: 0,
    }
}

/// Polls until `n` orientation samples have come (or fails after a deadline generous for a loaded
/// machine: the source's thread may be held back, but what it gets must come out).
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

/// Deterministic garbage (xorshift), so a failure replays.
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

#[test]
fn a_tracker_streams_orientations_that_record_and_replay_exactly() {
    // The tracker shakes hands by itself, as the C++ firmware does: no discovery.
    let config = SlimeVrConfig::new(
        "127.0.0.1:0",
        vec![
            placement(0, Segment::UpperArm, 4),
            placement(1, Segment::Forearm, 5),
        ],
    )
    .with_discovery(None);
    let mut source = slimevr_trackers(config.clone()).unwrap();
    let server: std::net::SocketAddr = source
        .name()
        .strip_prefix("slimevr ")
        .and_then(|a| a.parse().ok())
        .expect("the name carries the bound address");
    assert_eq!(source.placements(), Some(config.placements()));
    source.start(Instant::now());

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
    // Printed, not asserted: a loaded machine can hold the source's thread back.
    println!(
        "SlimeVR source: handshake answered in {:.3} ms (the issue asks under 100 ms)",
        delay.as_secs_f64() * 1e3
    );
    assert_eq!(source.state(), SourceState::Running);

    // Sensor 0 sends an acceleration before each rotation; sensor 1 none; sensor 2 is not mapped.
    let accel = |i: usize| Vec3::new(0.1 * i as f32, -0.25, 0.5);
    for i in 0..20 {
        tracker
            .send(&TrackerPacket::Acceleration {
                sensor_id: 0,
                accel: accel(i),
            })
            .unwrap();
        tracker.send(&rotation_packet(i, 0)).unwrap();
        tracker.send(&rotation_packet(i, 1)).unwrap();
        tracker.send(&rotation_packet(i, 2)).unwrap();
    }
    let mut samples = Vec::new();
    assert_eq!(take_samples(&mut source, &mut samples, 40), 0);

    // A flood of garbage from a stranger and from the tracker's own socket.
    let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for i in 0..200 {
        let datagram = garbage(&mut state, 1 + i % 64);
        stranger.send_to(&datagram, server).unwrap();
    }
    tracker.send_raw(b"not a packet").unwrap();
    // Afterwards the tracker streams on, and its samples still come through.
    for i in 20..25 {
        tracker.send(&rotation_packet(i, 0)).unwrap();
    }
    assert_eq!(take_samples(&mut source, &mut samples, 45), 0);
    let mut out = Vec::new();
    source.poll(f64::INFINITY, &mut out);
    assert!(out.is_empty(), "nothing more: {out:?}");

    // Every sample on its sensor's device id, the quaternion sent, the acceleration with it.
    let of = |id: u32| samples.iter().filter(move |s| s.device_id == id);
    assert_eq!((of(4).count(), of(5).count()), (25, 20));
    for (i, s) in of(4).enumerate() {
        let sent = rotation(i, 0);
        assert!(
            max_difference(s.orientation, sent) < 1e-6,
            "sample {i}: {} against {sent}",
            s.orientation
        );
        assert_eq!(s.acceleration, (i < 20).then(|| accel(i)), "sample {i}");
        assert_eq!(s.rotation_rate, None);
    }
    for (i, s) in of(5).enumerate() {
        assert!(max_difference(s.orientation, rotation(i, 1)) < 1e-6);
        assert_eq!(s.acceleration, None);
    }
    assert!(
        samples
            .windows(2)
            .filter(|w| w[0].device_id == w[1].device_id)
            .all(|w| w[0].timestamp < w[1].timestamp)
    );
    // Counted: 20 readings of the unmapped sensor, and every garbage datagram (each is either no
    // packet, or a packet from an address that never shook hands), the tracker's own too.
    let deadline = Instant::now() + Duration::from_secs(30);
    while source.malformed() < 20 + 201 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(source.malformed(), 20 + 201);
    assert_eq!(source.dropped(), 0);

    // Recorded as `limbfuse record --slimevr` does, and read back.
    let path =
        std::env::temp_dir().join(format!("limbfuse-slimevr-{}.session", std::process::id()));
    let header = SessionHeader::new(
        "slimevr test tracker",
        config.placements(),
        limbfuse::LimbFuseConfig::default(),
    )
    .with_orientation_devices(vec![4, 5]);
    let mut writer = SessionWriter::create(&path, &header).unwrap();
    for s in &samples {
        writer.write(&SessionRecord::DeviceOrientation(*s)).unwrap();
    }
    let session = read_session(&path).unwrap();
    assert_eq!(session.header.version, 3);
    let replayed: Vec<OrientationSample> = session
        .events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Orientation(s) => Some(*s),
            _ => None,
        })
        .collect();
    assert_eq!(replayed, samples, "bit for bit");
    // Against what the tracker sent, sensor by sensor in order.
    let mut sent_index = [0usize; 2];
    let worst = replayed
        .iter()
        .map(|s| {
            let sensor = usize::from(s.device_id == 5);
            let sent = rotation(sent_index[sensor], sensor as u8);
            sent_index[sensor] += 1;
            max_difference(s.orientation, sent)
        })
        .fold(0.0f32, f32::max);
    println!(
        "SlimeVR session: {} orientations replayed, worst difference from what the tracker sent {worst:e}",
        replayed.len()
    );
    assert!(worst < 1e-6);
    let _ = std::fs::remove_file(&path);
}

/// The largest difference between two quaternions' components.
fn max_difference(a: Quat, b: Quat) -> f32 {
    (limbfuse::glam::Vec4::from(a) - limbfuse::glam::Vec4::from(b))
        .abs()
        .max_element()
}
