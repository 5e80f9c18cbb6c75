//! Discovery, trackers without a MAC address and sensor status per firmware, over real UDP
//! sockets on 127.0.0.1, against a test tracker that behaves as SlimeVR-Rust's firmware does
//! (`firmware/src/networking` and `networking/firmware_protocol` of the public SlimeVR-Rust
//! repository, read for this test; nothing copied):
//!
//! - it sends nothing until a packet from a server reaches it: it takes the sender of the first
//!   packet it can parse as the server, and answers a discovery packet (type 0) with its handshake
//!   and one sensor info;
//! - its handshake names the firmware `SlimeVR-Rust`, protocol build 10, and the MAC address
//!   `00:00:00:00:00:00`;
//! - it numbers a sensor's status Ok = 0, Offline = 1;
//! - its parser is strict: a packet with bytes past its payload (the server's 64-byte handshake
//!   reply, the 6-byte sensor-info acknowledgement) is dropped, as is a packet numbered below the
//!   last one taken;
//! - it answers a server heartbeat (type 1) with its own (type 0), and numbers every packet it
//!   sends, from 0 up.
//!
//! One difference, for the test: the firmware sends to port 6969 of the server's IP address,
//! whatever port the server sent from; this tracker sends to the port too, so that the server can
//! listen on a port the system chooses. Every discovery packet in these tests goes to the test
//! tracker's own loopback address; none to a broadcast address.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use limbfuse::glam::{EulerRot, Quat};
use limbfuse::{OrientationSample, Segment, SensorEvent, Side};
use limbfuse_io::session::{SessionHeader, SessionRecord, SessionWriter, read_session};
use limbfuse_io::slimevr::{
    FirmwareFamily, Handshake, MacAddress, SensorInfo, SensorStatus, SlimeVrConfig, SlimeVrServer,
    TrackerEvent, TrackerKey, TrackerPacket, TrackerPlacement, encode, is_discovery,
    is_handshake_reply, packet_type, server_heartbeat,
};
use limbfuse_io::source::{SampleSource, slimevr_trackers};

/// What the firmware takes from the server: the packets its protocol crate parses (`CbPacket`),
/// exactly, with nothing after their payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FromServer {
    Discovery,
    Heartbeat,
    Ping([u8; 4]),
    HandshakeResponse,
}

/// `CbPacket` of SlimeVR-Rust's protocol crate: type `u32`, number `u64`, payload, big-endian;
/// `None` for anything it cannot parse whole.
fn parse_from_server(datagram: &[u8]) -> Option<(u64, FromServer)> {
    let tag = u32::from_be_bytes(datagram.get(..4)?.try_into().ok()?);
    let seq = u64::from_be_bytes(datagram.get(4..12)?.try_into().ok()?);
    let payload = &datagram[12..];
    let packet = match (tag, payload.len()) {
        (0, 0) => FromServer::Discovery,
        (1, 0) => FromServer::Heartbeat,
        (10, 4) => FromServer::Ping(payload.try_into().ok()?),
        // "\x03Hey" read as the tag, " OVR =D " as the number, then one byte: the 13-byte reply
        // the crate expects, not the 64-byte one servers send.
        (55_076_217, 1) => FromServer::HandshakeResponse,
        _ => return None,
    };
    Some((seq, packet))
}

/// A tracker running SlimeVR-Rust's firmware, on a loopback socket (see the module docs).
struct RustTracker {
    socket: UdpSocket,
    server: Option<SocketAddr>,
    rx_seq: u64,
    tx_seq: u64,
    /// Discovery packets taken.
    discoveries: usize,
    /// Server packets it could not parse, dropped (the handshake reply, acknowledgements).
    dropped: usize,
}

impl RustTracker {
    fn new() -> RustTracker {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        RustTracker {
            socket,
            server: None,
            rx_seq: 0,
            tx_seq: 0,
            discoveries: 0,
            dropped: 0,
        }
    }

    fn address(&self) -> SocketAddr {
        self.socket.local_addr().unwrap()
    }

    /// Sends one packet, type and payload, numbered; nothing before a server is known.
    fn send(&mut self, tag: u32, payload: &[u8]) {
        let Some(server) = self.server else {
            return;
        };
        let mut datagram = tag.to_be_bytes().to_vec();
        datagram.extend_from_slice(&self.tx_seq.to_be_bytes());
        datagram.extend_from_slice(payload);
        self.tx_seq += 1;
        self.socket.send_to(&datagram, server).unwrap();
    }

    /// The firmware's handshake: board Custom (4), IMU unknown (0xFF, after three pad bytes),
    /// MCU ESP32 (2), three zero IMU-info words, build 10, the firmware text, a MAC of zeros.
    fn send_handshake(&mut self) {
        let mut payload = Vec::new();
        for word in [4u32, 0xFF, 2, 0, 0, 0, 10] {
            payload.extend_from_slice(&word.to_be_bytes());
        }
        payload.push(12);
        payload.extend_from_slice(b"SlimeVR-Rust");
        payload.extend_from_slice(&[0; 6]);
        self.send(packet_type::HANDSHAKE, &payload);
    }

    /// A sensor info: sensor id, status (Ok 0, Offline 1), IMU type.
    fn send_sensor_info(&mut self, sensor_id: u8, status: u8) {
        self.send(packet_type::SENSOR_INFO, &[sensor_id, status, 0xFF]);
    }

    /// A rotation of sensor 0: data type Normal (1), i j k w, calibration info 0.
    fn send_rotation(&mut self, q: Quat) {
        let mut payload = vec![0, 1];
        for v in q.to_array() {
            payload.extend_from_slice(&v.to_be_bytes());
        }
        payload.push(0);
        self.send(packet_type::ROTATION_DATA, &payload);
    }

    /// Takes one datagram, if one comes within `wait`, and does what the firmware does with it;
    /// returns what it was, if it parsed.
    fn step(&mut self, wait: Duration) -> Option<FromServer> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 1536];
        let (n, from) = loop {
            if let Ok(received) = self.socket.recv_from(&mut buf) {
                break received;
            }
            if Instant::now() >= deadline {
                return None;
            }
        };
        let Some((seq, packet)) = parse_from_server(&buf[..n]) else {
            self.dropped += 1;
            return None;
        };
        if seq < self.rx_seq {
            return None;
        }
        self.rx_seq = seq;
        // Whoever sent a packet it could parse is its server.
        self.server = Some(from);
        match packet {
            FromServer::Discovery => {
                self.discoveries += 1;
                self.send_handshake();
                self.send_sensor_info(0, 0);
            }
            FromServer::Heartbeat => self.send(packet_type::HEARTBEAT, &[]),
            FromServer::Ping(challenge) => self.send(packet_type::PING_PONG, &challenge),
            FromServer::HandshakeResponse => {}
        }
        Some(packet)
    }
}

fn rotation(i: usize) -> Quat {
    // Distinct, normalized, not round numbers: a comparison to 1e-6 means something.
    Quat::from_euler(
        EulerRot::XYZ,
        0.011 * i as f32,
        -0.017 * i as f32,
        0.6 - 0.009 * i as f32,
    )
}

/// The largest difference between two quaternions' components.
fn max_difference(a: Quat, b: Quat) -> f32 {
    (limbfuse::glam::Vec4::from(a) - limbfuse::glam::Vec4::from(b))
        .abs()
        .max_element()
}

/// How many rotations the tracker sends: as many as in the test that found the problem.
const READINGS: usize = 105;

#[test]
fn a_tracker_that_waits_for_discovery_and_has_no_mac_connects_and_every_reading_is_recorded() {
    let mut tracker = RustTracker::new();
    let tracker_address = tracker.address();
    // By its IP address (any port), since it has no MAC address; discovery to it alone.
    let config = SlimeVrConfig::new(
        "127.0.0.1:0",
        vec![TrackerPlacement {
            device_id: Some(3),
            ..TrackerPlacement::by_address(
                "127.0.0.1".parse().unwrap(),
                0,
                Side::Left,
                Segment::Forearm,
            )
        }],
    )
    .with_discovery(Some(tracker_address));
    let mut source = slimevr_trackers(config.clone()).unwrap();
    let started = Instant::now();
    source.start(started);

    // The tracker, on a thread of its own as on its chip: silent until discovered, then its
    // rotations, then answering heartbeats until the test is done.
    let stop = Arc::new(AtomicBool::new(false));
    let stop_seen = stop.clone();
    let tracker_thread = std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(30);
        while tracker.discoveries == 0 {
            assert!(Instant::now() < deadline, "no discovery packet came");
            tracker.step(Duration::from_millis(50));
        }
        let discovered = started.elapsed();
        for i in 0..READINGS {
            tracker.send_rotation(rotation(i));
        }
        while !stop_seen.load(Ordering::Relaxed) {
            tracker.step(Duration::from_millis(20));
        }
        (discovered, tracker.discoveries, tracker.dropped)
    });

    let deadline = started + Duration::from_secs(30);
    let mut samples: Vec<OrientationSample> = Vec::new();
    let mut first_sample = None;
    let mut out = Vec::new();
    while samples.len() < READINGS {
        assert!(
            Instant::now() < deadline,
            "{} of {READINGS} readings came through",
            samples.len()
        );
        out.clear();
        source.poll(f64::INFINITY, &mut out);
        for event in out.drain(..) {
            if let SensorEvent::Orientation(s) = event {
                first_sample.get_or_insert_with(|| started.elapsed());
                samples.push(s);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    stop.store(true, Ordering::Relaxed);
    let (discovered, discoveries, dropped) = tracker_thread.join().unwrap();
    let connected = first_sample.unwrap();
    println!(
        "SlimeVR-Rust-style tracker: discovery packet {:.1} ms after the source started, first \
         reading out of the source {:.1} ms after (the issue's target: connected within 3 s); \
         {discoveries} discovery packet(s) taken, {dropped} server packet(s) its parser dropped",
        discovered.as_secs_f64() * 1e3,
        connected.as_secs_f64() * 1e3,
    );
    // Nothing but the readings: no unmapped sensor, nothing rejected.
    assert_eq!(source.malformed(), 0);
    assert_eq!(source.dropped(), 0);
    assert!(samples.iter().all(|s| s.device_id == 3));
    // Discovery stopped once the tracker was active (it answered every heartbeat since).
    assert_eq!(discoveries, 1);

    // Written to a session file (as a recording of orientation devices is) and read back: every
    // reading.
    let path = std::env::temp_dir().join(format!(
        "limbfuse-slimevr-discovery-{}.session",
        std::process::id()
    ));
    let header = SessionHeader::new(
        "slimevr-rust test tracker",
        config.placements(),
        limbfuse::LimbFuseConfig::default(),
    )
    .with_orientation_devices(vec![3]);
    let mut writer = SessionWriter::create(&path, &header).unwrap();
    for s in &samples {
        writer.write(&SessionRecord::DeviceOrientation(*s)).unwrap();
    }
    drop(writer);
    let recorded: Vec<Quat> = read_session(&path)
        .unwrap()
        .events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Orientation(s) if s.device_id == 3 => Some(s.orientation),
            _ => None,
        })
        .collect();
    let _ = std::fs::remove_file(&path);
    let worst = recorded
        .iter()
        .enumerate()
        .map(|(i, q)| max_difference(*q, rotation(i)))
        .fold(0.0f32, f32::max);
    println!(
        "SlimeVR tracker without a MAC address, mapped by IP: {} of {READINGS} readings recorded, \
         worst difference from those sent {worst:e}",
        recorded.len()
    );
    assert_eq!(recorded.len(), READINGS);
    assert!(worst < 1e-6, "{worst}");
}

/// Polls the server at `now` until no datagram is waiting, collecting its events.
fn poll_until_quiet(
    server: &mut SlimeVrServer,
    now: Instant,
    epoch: Instant,
    events: &mut Vec<TrackerEvent>,
) {
    while server.poll_at(now, epoch, events) {}
}

/// Everything waiting on `socket`, within `wait` of the last: what the server sent there.
fn drain(socket: &UdpSocket, wait: Duration) -> Vec<Vec<u8>> {
    socket.set_read_timeout(Some(wait)).unwrap();
    let mut buf = [0u8; 1536];
    let mut got = Vec::new();
    while let Ok(n) = socket.recv(&mut buf) {
        got.push(buf[..n].to_vec());
    }
    got
}

/// What a server datagram is, by name.
fn kind(datagram: &[u8]) -> &'static str {
    if is_discovery(datagram) {
        "discovery"
    } else if datagram == server_heartbeat().as_slice() {
        "heartbeat"
    } else if is_handshake_reply(datagram) {
        "handshake reply"
    } else {
        "other"
    }
}

#[test]
fn discovery_goes_out_every_2_s_while_no_tracker_is_active_on_the_servers_clock() {
    let mut tracker = RustTracker::new();
    let mut server = SlimeVrServer::bind("127.0.0.1:0")
        .unwrap()
        .with_discovery(Some(tracker.address()))
        .unwrap();
    let counters = server.counters();
    let t0 = Instant::now();
    let at = |ms: u64| t0 + Duration::from_millis(ms);
    let mut events = Vec::new();

    // At its first poll, not 2 s later.
    poll_until_quiet(&mut server, at(0), t0, &mut events);
    assert_eq!(counters.discoveries.load(Ordering::Relaxed), 1);
    assert_eq!(
        tracker.step(Duration::from_secs(30)),
        Some(FromServer::Discovery)
    );
    // The handshake and the sensor info, taken at the server's next poll.
    let shaken_ms = 10;
    poll_until_quiet(&mut server, at(shaken_ms), t0, &mut events);
    let key = TrackerKey::Address(tracker.address());
    let [
        TrackerEvent::Connected {
            tracker: connected,
            handshake,
            ..
        },
        TrackerEvent::Sensor { info, .. },
    ] = events.as_slice()
    else {
        panic!("a handshake and a sensor info: {events:?}")
    };
    println!(
        "SlimeVR-Rust-style tracker, stepped clock: discovery at the server's first poll (0 ms), \
         handshake taken at its next ({shaken_ms} ms); the issue's target: connected within 3 s"
    );
    assert_eq!(*connected, key);
    assert_eq!(
        (
            handshake.mac,
            handshake.firmware.as_str(),
            handshake.protocol_version
        ),
        (None, "SlimeVR-Rust", 10)
    );
    assert_eq!(handshake.family(), FirmwareFamily::Rust);
    // Its Ok is 0.
    assert_eq!(
        *info,
        SensorInfo {
            sensor_id: 0,
            status: SensorStatus::Ok,
            imu: Some(0xFF)
        }
    );
    // Its parser drops the 64-byte reply and the acknowledgement; nothing else came.
    assert_eq!(tracker.step(Duration::from_secs(30)), None);
    assert_eq!(tracker.step(Duration::from_secs(30)), None);
    assert_eq!(tracker.dropped, 2);
    // The crate's Offline (1), for an extension sensor (the firmware sends sensor 0 only).
    tracker.send_sensor_info(1, 1);
    for i in 0..5 {
        tracker.send_rotation(rotation(i));
    }
    events.clear();
    poll_until_quiet(&mut server, at(20), t0, &mut events);
    assert!(matches!(
        events[0],
        TrackerEvent::Sensor {
            info: SensorInfo {
                sensor_id: 1,
                status: SensorStatus::Offline,
                ..
            },
            ..
        }
    ));
    let readings: Vec<_> = events[1..]
        .iter()
        .map(|e| match e {
            TrackerEvent::Reading(r) => (r.tracker, r.timestamp, r.rotation.unwrap()),
            other => panic!("a reading: {other:?}"),
        })
        .collect();
    assert_eq!(readings.len(), 5);
    for (i, (tracker_key, timestamp, q)) in readings.into_iter().enumerate() {
        assert_eq!((tracker_key, timestamp), (key, 0.020), "reading {i}");
        assert!(max_difference(q, rotation(i)) < 1e-6);
    }
    let sensors = &server.trackers()[0].sensors;
    assert_eq!(
        (sensors[&0].status, sensors[&1].status),
        (SensorStatus::Ok, SensorStatus::Offline)
    );
    assert_eq!(tracker.step(Duration::from_millis(50)), None);

    // Active (heard from 2.48 s before): no discovery, though 2 s have passed; a heartbeat.
    poll_until_quiet(&mut server, at(2500), t0, &mut events);
    // Then the tracker is switched off. Still active at 2.99 s after its last packet…
    poll_until_quiet(&mut server, at(3010), t0, &mut events);
    // …not at 3.01 s: discovery again, then every 2 s, heartbeats every 500 ms or more.
    poll_until_quiet(&mut server, at(3030), t0, &mut events);
    poll_until_quiet(&mut server, at(4000), t0, &mut events);
    poll_until_quiet(&mut server, at(5030), t0, &mut events);
    let sent: Vec<&str> = drain(&tracker.socket, Duration::from_millis(100))
        .iter()
        .map(|d| kind(d))
        .collect();
    assert_eq!(
        sent,
        [
            "heartbeat",
            "heartbeat",
            "discovery",
            "heartbeat",
            "heartbeat",
            "discovery"
        ]
    );
    assert_eq!(counters.discoveries.load(Ordering::Relaxed), 3);
    assert_eq!(counters.rejected(), 0);
    assert_eq!(counters.echoes.load(Ordering::Relaxed), 0);

    // Switched on again: restarted, it numbers from 0 and, having heard a heartbeat, streams
    // without a handshake; the server takes 0 as the count starting over.
    tracker.tx_seq = 0;
    tracker.rx_seq = 0;
    tracker.server = None;
    poll_until_quiet(&mut server, at(5600), t0, &mut events);
    assert_eq!(
        tracker.step(Duration::from_secs(30)),
        Some(FromServer::Heartbeat)
    );
    tracker.send_rotation(rotation(7));
    events.clear();
    poll_until_quiet(&mut server, at(5610), t0, &mut events);
    assert!(
        matches!(events.as_slice(), [TrackerEvent::Reading(r)] if r.rotation == Some(rotation(7))),
        "{events:?}"
    );
    assert_eq!(counters.rejected(), 0);
}

#[test]
fn the_c_plus_plus_firmwares_sensor_status_is_read_its_way_and_its_handshake_needs_no_discovery() {
    let mut server = SlimeVrServer::bind("127.0.0.1:0").unwrap();
    let address = server.local_addr().unwrap();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let handshake = Handshake {
        board: 4,
        imu: 10,
        mcu: 2,
        protocol_version: 19,
        firmware: "0.5.3".into(),
        mac: Some(MacAddress([0x24, 0x0a, 0xc4, 0x11, 0x22, 0x33])),
    };
    let t0 = Instant::now();
    let mut events = Vec::new();
    for (number, packet) in [
        TrackerPacket::Handshake(handshake.clone()),
        TrackerPacket::SensorInfo(SensorInfo {
            sensor_id: 0,
            status: SensorStatus::Ok,
            imu: Some(10),
        }),
        TrackerPacket::SensorInfo(SensorInfo {
            sensor_id: 1,
            status: SensorStatus::Offline,
            imu: Some(0),
        }),
        TrackerPacket::SensorInfo(SensorInfo {
            sensor_id: 2,
            status: SensorStatus::Error,
            imu: Some(10),
        }),
    ]
    .iter()
    .enumerate()
    {
        socket
            .send_to(&encode(number as u64, packet), address)
            .unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    while events.len() < 4 {
        assert!(Instant::now() < deadline, "{events:?}");
        server.poll_at(t0, t0, &mut events);
    }
    assert_eq!(server.trackers()[0].family(), FirmwareFamily::Cpp);
    // 1 is ok, 0 offline, 2 error, on the wire as the C++ firmware numbers them.
    let statuses: Vec<(u8, SensorStatus)> = server.trackers()[0]
        .sensors
        .values()
        .map(|s| (s.sensor_id, s.status))
        .collect();
    assert_eq!(
        statuses,
        [
            (0, SensorStatus::Ok),
            (1, SensorStatus::Offline),
            (2, SensorStatus::Error)
        ]
    );
    // Each acknowledged with the number it sent; no discovery sent (none set).
    let acks: Vec<Vec<u8>> = drain(&socket, Duration::from_millis(100))
        .into_iter()
        .filter(|d| d.len() == 6)
        .collect();
    assert_eq!(
        acks,
        [
            [0, 0, 0, 15, 0, 1],
            [0, 0, 0, 15, 1, 0],
            [0, 0, 0, 15, 2, 2]
        ]
    );
    assert_eq!(server.counters().discoveries.load(Ordering::Relaxed), 0);
}
