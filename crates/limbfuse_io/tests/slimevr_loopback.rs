//! The SlimeVR server over a real UDP socket on 127.0.0.1, against a test tracker written from the
//! protocol's description (docs/slimevr.md): handshake, sensor info, two sensors' rotations, a
//! heartbeat, and a flood of garbage that is counted and changes nothing else.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use limbfuse::glam::{Quat, Vec3};
use limbfuse_io::slimevr::{
    Handshake, MacAddress, RotationKind, SensorInfo, SensorStatus, SlimeVrServer, TrackerEvent,
    TrackerKey, TrackerPacket, TrackerReading, UserAction, encode, is_handshake_reply, packet_type,
};

const MAC: MacAddress = MacAddress([0x24, 0x0a, 0xc4, 0x11, 0x22, 0x33]);

/// A tracker as the firmware behaves: numbered packets, counting up from its handshake.
struct TestTracker {
    socket: UdpSocket,
    server: SocketAddr,
    number: u64,
}

impl TestTracker {
    fn send(&mut self, packet: &TrackerPacket) {
        self.number += 1;
        self.socket
            .send_to(&encode(self.number, packet), self.server)
            .unwrap();
    }

    /// The next datagram from the server within `wait`, if any.
    fn receive(&self, wait: Duration) -> Option<Vec<u8>> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 1500];
        while Instant::now() < deadline {
            if let Ok((n, _)) = self.socket.recv_from(&mut buf) {
                return Some(buf[..n].to_vec());
            }
        }
        None
    }

    /// Waits up to `wait` for a datagram `wanted` accepts, skipping others (heartbeats).
    fn receive_where(&self, wait: Duration, wanted: impl Fn(&[u8]) -> bool) -> Option<Vec<u8>> {
        let deadline = Instant::now() + wait;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.receive(left) {
                Some(d) if wanted(&d) => return Some(d),
                Some(_) => {}
                None => return None,
            }
        }
        None
    }
}

fn rotation(i: usize, sensor: u8) -> Quat {
    // Distinct, normalized, not round numbers: an exact comparison means something.
    Quat::from_euler(
        limbfuse::glam::EulerRot::XYZ,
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

/// Collects events until `done` holds of them, or fails after `wait`.
fn collect_until(
    rx: &mpsc::Receiver<TrackerEvent>,
    events: &mut Vec<TrackerEvent>,
    wait: Duration,
    done: impl Fn(&[TrackerEvent]) -> bool,
) {
    let deadline = Instant::now() + wait;
    while !done(events) {
        let left = deadline
            .checked_duration_since(Instant::now())
            .unwrap_or_else(|| panic!("timed out; events so far: {events:#?}"));
        if let Ok(e) = rx.recv_timeout(left) {
            events.push(e);
        }
    }
}

fn readings(events: &[TrackerEvent]) -> Vec<TrackerReading> {
    events
        .iter()
        .filter_map(|e| match e {
            TrackerEvent::Reading(r) => Some(*r),
            _ => None,
        })
        .collect()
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
fn a_tracker_shakes_hands_streams_two_sensors_and_garbage_changes_nothing() {
    let mut server = SlimeVrServer::bind("127.0.0.1:0").unwrap();
    let address = server.local_addr().unwrap();
    let counters = server.counters();
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let epoch = Instant::now();
    let thread = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            server.run(epoch, &stop, |e| tx.send(e).is_ok());
            server
        })
    };

    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(5)))
        .unwrap();
    let tracker_address = socket.local_addr().unwrap();
    let mut tracker = TestTracker {
        socket,
        server: address,
        number: 0,
    };

    // The handshake, as the firmware sends it (packet number 0), repeated as the firmware repeats
    // it until a reply comes: the retries are only for sending; each reply is timed against the
    // send it answers.
    let handshake = Handshake {
        board: 4,
        imu: 10,
        mcu: 2,
        protocol_version: 19,
        firmware: "0.5.3".into(),
        mac: Some(MAC),
    };
    let hello = encode(0, &TrackerPacket::Handshake(handshake.clone()));
    let mut latency = None;
    let mut attempts = 0;
    // The reply's delay is measured and printed (60–250 µs on a quiet machine; the issue's
    // figure is 100 ms), not asserted: a loaded machine may hold the server's thread back, which
    // says nothing about the server. What must hold is that an answer comes.
    while latency.is_none() && attempts < 5 {
        attempts += 1;
        let sent = Instant::now();
        tracker.socket.send_to(&hello, address).unwrap();
        if tracker
            .receive_where(Duration::from_secs(2), is_handshake_reply)
            .is_some()
        {
            latency = Some(sent.elapsed());
        }
    }
    let latency = latency.expect("no handshake reply within 2 s of any of 5 sends");
    println!("handshake reply after {latency:?} (attempt {attempts})");

    let mut events = Vec::new();
    collect_until(&rx, &mut events, Duration::from_secs(5), |e| {
        e.iter()
            .any(|e| matches!(e, TrackerEvent::Connected { .. }))
    });
    let TrackerEvent::Connected {
        tracker: key,
        address: from,
        handshake: said,
    } = events
        .iter()
        .find(|e| matches!(e, TrackerEvent::Connected { .. }))
        .unwrap()
        .clone()
    else {
        unreachable!()
    };
    assert_eq!(key, TrackerKey::Mac(MAC));
    assert_eq!(from, tracker_address);
    assert_eq!(said, handshake);

    // Two sensors introduce themselves; the server acknowledges each.
    for sensor in [0u8, 1] {
        tracker.send(&TrackerPacket::SensorInfo(SensorInfo {
            sensor_id: sensor,
            status: SensorStatus::Ok,
            imu: Some(10),
        }));
        let ack = tracker
            .receive_where(Duration::from_secs(2), |d| {
                d.len() == 6 && d[..4] == packet_type::SENSOR_INFO.to_be_bytes()
            })
            .expect("no sensor info acknowledgement");
        assert_eq!(ack[4..], [sensor, 1]);
    }

    // Rotations of both sensors, interleaved, an acceleration, the battery and a button press.
    const N: usize = 20;
    for i in 0..N {
        tracker.send(&rotation_packet(i, 0));
        tracker.send(&rotation_packet(i, 1));
    }
    tracker.send(&TrackerPacket::Acceleration {
        sensor_id: 1,
        accel: Vec3::new(0.25, -0.5, 9.75),
    });
    tracker.send(&TrackerPacket::Battery {
        level: 0.8,
        voltage: Some(3.95),
    });
    tracker.send(&TrackerPacket::UserAction {
        action: UserAction::ResetYaw,
    });
    collect_until(&rx, &mut events, Duration::from_secs(5), |e| {
        e.iter()
            .any(|e| matches!(e, TrackerEvent::UserAction { .. }))
    });
    let got = readings(&events);
    for sensor in [0u8, 1] {
        let rotations: Vec<Quat> = got
            .iter()
            .filter(|r| r.sensor_id == sensor)
            .filter_map(|r| r.rotation)
            .collect();
        assert_eq!(rotations.len(), N, "sensor {sensor}");
        for (i, q) in rotations.iter().enumerate() {
            let want = rotation(i, sensor);
            assert!(
                (q.to_array().iter().zip(want.to_array())).all(|(a, b)| (a - b).abs() <= 1e-6),
                "sensor {sensor} rotation {i}: {q:?} != {want:?}"
            );
        }
    }
    assert!(got.iter().all(|r| r.tracker == TrackerKey::Mac(MAC)));
    assert!(
        got.windows(2)
            .all(|w| w[0].timestamp <= w[1].timestamp && w[0].timestamp >= 0.0)
    );
    assert_eq!(
        got.iter()
            .filter_map(|r| r.accel.map(|a| (r.sensor_id, a)))
            .collect::<Vec<_>>(),
        [(1, Vec3::new(0.25, -0.5, 9.75))]
    );
    assert!(events.contains(&TrackerEvent::Battery {
        tracker: key,
        level: 0.8,
        voltage: Some(3.95)
    }));
    assert!(events.contains(&TrackerEvent::UserAction {
        tracker: key,
        action: UserAction::ResetYaw
    }));

    // The server keeps the tracker alive: a heartbeat within two intervals, answered.
    let beat = tracker
        .receive_where(Duration::from_secs(2), |d| {
            d.len() >= 12 && d[..4] == packet_type::SERVER_HEARTBEAT.to_be_bytes()
        })
        .expect("no heartbeat from the server");
    assert_eq!(beat.len(), 12);
    tracker.send(&TrackerPacket::Heartbeat);

    // Settle, then snapshot what the server knows and has counted.
    std::thread::sleep(Duration::from_millis(100));
    let before = snapshot(&counters);

    // The flood: from a stranger's socket, datagrams that are too short, truncated rotations,
    // random bytes that are no known packet type, and an oversized one; from the tracker's own
    // socket, a truncated rotation and a packet type nobody knows, numbered far ahead (it must
    // not make the server drop the tracker's next real packets as out of order).
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut seed = 0x5EED_u64;
    let (mut malformed, mut strangers) = (0u64, 0u64);
    for i in 0..200 {
        let datagram = match i % 3 {
            0 => garbage(&mut seed, 1 + i % 11),
            1 => {
                let full = encode(i as u64, &rotation_packet(0, 0));
                full[..12 + i % 18].to_vec()
            }
            _ => {
                let mut d = garbage(&mut seed, 12 + i % 40);
                d[0] = d[0].max(1); // a type over 2^24: not one of the protocol's
                d
            }
        };
        if i % 3 == 2 {
            strangers += 1;
        } else {
            malformed += 1;
        }
        stranger.send_to(&datagram, address).unwrap();
        if i % 20 == 19 {
            // Paced, so a slow receiving thread does not overflow the socket's buffer and make
            // the counts below depend on the kernel.
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    stranger.send_to(&vec![0u8; 2000], address).unwrap();
    malformed += 1;
    let truncated = encode(tracker.number + 1, &rotation_packet(0, 0));
    tracker.socket.send_to(&truncated[..20], address).unwrap();
    malformed += 1;
    tracker
        .socket
        .send_to(
            &encode(
                u64::MAX / 2,
                &TrackerPacket::Other {
                    packet_type: 0x7777,
                },
            ),
            address,
        )
        .unwrap();

    // After the flood the tracker goes on, and is heard.
    tracker.send(&rotation_packet(N, 0));
    tracker.send(&rotation_packet(N, 1));
    collect_until(&rx, &mut events, Duration::from_secs(5), |e| {
        readings(e).iter().filter(|r| r.rotation.is_some()).count() == 2 * N + 2
    });
    let deadline = Instant::now() + Duration::from_secs(5);
    let expected_datagrams = before.datagrams + 200 + 1 + 2 + 2;
    while counters.datagrams.load(Ordering::Relaxed) < expected_datagrams {
        assert!(Instant::now() < deadline, "datagrams were lost on loopback");
        std::thread::sleep(Duration::from_millis(5));
    }
    let after = snapshot(&counters);
    assert_eq!(after.malformed - before.malformed, malformed);
    assert_eq!(after.strangers - before.strangers, strangers);
    assert_eq!(after.unknown - before.unknown, 1);
    assert_eq!(after.out_of_order, before.out_of_order);
    assert_eq!(after.readings - before.readings, 2);
    let last: Vec<Quat> = readings(&events)
        .iter()
        .rev()
        .take(2)
        .filter_map(|r| r.rotation)
        .collect();
    assert!(last.contains(&rotation(N, 0)) && last.contains(&rotation(N, 1)));

    stop.store(true, Ordering::Relaxed);
    let server = thread.join().unwrap();
    // One tracker, as it was: its address, handshake, both sensors, its battery.
    let [state] = server.trackers() else {
        panic!("{:#?}", server.trackers())
    };
    assert_eq!(state.key, TrackerKey::Mac(MAC));
    assert_eq!(state.address, tracker_address);
    assert_eq!(state.handshake, handshake);
    assert_eq!(state.sensors.keys().copied().collect::<Vec<_>>(), [0, 1]);
    assert_eq!(state.battery, Some((0.8, Some(3.95))));
    assert_eq!(state.packets, tracker.number);
    // The flood produced no handshake: one per handshake the tracker sent, no more.
    let connected = events
        .iter()
        .filter(|e| matches!(e, TrackerEvent::Connected { .. }))
        .count();
    assert_eq!(connected, attempts);
}

#[test]
fn a_tracker_back_from_a_new_address_is_the_same_tracker() {
    let mut server = SlimeVrServer::bind("127.0.0.1:0").unwrap();
    let address = server.local_addr().unwrap();
    let epoch = Instant::now();
    let mut events = Vec::new();
    let hello = encode(
        0,
        &TrackerPacket::Handshake(Handshake {
            board: 1,
            imu: 2,
            mcu: 3,
            protocol_version: 19,
            firmware: "x".into(),
            mac: Some(MAC),
        }),
    );
    let first = UdpSocket::bind("127.0.0.1:0").unwrap();
    let second = UdpSocket::bind("127.0.0.1:0").unwrap();
    // Driven from this thread: send, then poll until the server has handled it.
    let mut deliver = |server: &mut SlimeVrServer, from: &UdpSocket, datagram: &[u8]| {
        from.send_to(datagram, address).unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        while !server.poll_once(epoch, &mut events) {
            assert!(Instant::now() < deadline, "nothing arrived");
        }
    };
    deliver(&mut server, &first, &hello);
    deliver(&mut server, &first, &encode(5, &rotation_packet(0, 0)));
    // The tracker reboots onto a new address: it shakes hands again, numbers from the start.
    deliver(&mut server, &second, &hello);
    deliver(&mut server, &second, &encode(1, &rotation_packet(1, 0)));
    // Its old address is a stranger now.
    deliver(&mut server, &first, &encode(6, &rotation_packet(2, 0)));

    assert_eq!(server.trackers().len(), 1);
    assert_eq!(server.trackers()[0].address, second.local_addr().unwrap());
    let rotations: Vec<Quat> = readings(&events)
        .iter()
        .filter_map(|r| r.rotation)
        .collect();
    assert_eq!(rotations, [rotation(0, 0), rotation(1, 0)]);
    assert_eq!(server.counters().strangers.load(Ordering::Relaxed), 1);
}

#[derive(Debug, Clone, Copy)]
struct Snapshot {
    datagrams: u64,
    readings: u64,
    malformed: u64,
    unknown: u64,
    strangers: u64,
    out_of_order: u64,
}

fn snapshot(c: &limbfuse_io::slimevr::SlimeVrCounters) -> Snapshot {
    let l = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    Snapshot {
        datagrams: l(&c.datagrams),
        readings: l(&c.readings),
        malformed: l(&c.malformed),
        unknown: l(&c.unknown),
        strangers: l(&c.strangers),
        out_of_order: l(&c.out_of_order),
    }
}
