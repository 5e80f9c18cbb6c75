//! The skeleton receiver over a real UDP socket on 127.0.0.1, malformed datagrams included.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use limbfuse::glam::Vec3;
use limbfuse::{FloorPlane, Joint, JointId, SensorEvent, SkeletonFrame};
use limbfuse_io::udp::{UdpCounters, UdpSkeletonReceiver, encode_skeleton};

/// A receiver on a free loopback port, running on its own thread, handing its events to `rx`.
struct Receiving {
    address: std::net::SocketAddr,
    counters: Arc<UdpCounters>,
    stop: Arc<AtomicBool>,
    rx: mpsc::Receiver<SensorEvent>,
    thread: std::thread::JoinHandle<()>,
}

fn receiving() -> Receiving {
    let receiver = UdpSkeletonReceiver::bind("127.0.0.1:0").unwrap();
    let address = receiver.local_addr().unwrap();
    let counters = Arc::new(UdpCounters::default());
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let thread = {
        let (counters, stop) = (counters.clone(), stop.clone());
        std::thread::spawn(move || {
            receiver.run(Instant::now(), &counters, &stop, |e| tx.send(e).is_ok())
        })
    };
    Receiving {
        address,
        counters,
        stop,
        rx,
        thread,
    }
}

#[test]
fn frames_arrive_and_garbage_is_counted_not_fatal() {
    let Receiving {
        address,
        counters,
        stop,
        rx,
        thread,
    } = receiving();

    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut frame = SkeletonFrame::empty(100.0, 4);
    *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(-0.7, 0.45, 2.0));
    let mut sent = Vec::new();
    let start = Instant::now();
    for i in 0..20 {
        // Paced as a camera would send them, against the start rather than by relative sleeps
        // (which add up on a loaded machine), and stamped with the instant actually sent, as a
        // camera stamps its frames: the spacing checked below is then the sender's whatever the
        // scheduler did to the pacing.
        let due = start + Duration::from_secs_f64(i as f64 / 30.0);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        frame.timestamp = 100.0 + start.elapsed().as_secs_f64();
        sent.push(frame.timestamp);
        sender
            .send_to(&encode_skeleton(&frame, None), address)
            .unwrap();
        if i == 5 {
            sender.send_to(b"hello", address).unwrap();
            sender.send_to(&vec![0u8; 2000], address).unwrap();
            let mut wrong = encode_skeleton(&frame, None);
            wrong[4] = 2;
            sender.send_to(&wrong, address).unwrap();
        }
    }
    // Received as they come (the counter is bumped just before a frame is handed on, so it is
    // no sign that the frame is in the channel yet), with a deadline generous for a loaded machine.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut frames: Vec<SkeletonFrame> = Vec::new();
    while frames.len() < 20 {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left).expect("frames did not arrive") {
            SensorEvent::Skeleton(f) => frames.push(*f),
            other => panic!("only frames: {other:?}"),
        }
    }
    stop.store(true, Ordering::Relaxed);
    thread.join().unwrap();

    // The bad datagrams were sent before the 7th frame and a socket delivers in order.
    assert_eq!(counters.malformed.load(Ordering::Relaxed), 2);
    assert_eq!(counters.oversized.load(Ordering::Relaxed), 1);
    assert!(rx.try_iter().next().is_none(), "20 frames, no more");
    assert!(frames.windows(2).all(|w| w[1].timestamp > w[0].timestamp));
    // Mapped to session time, spaced as the sender spaced them.
    assert!(frames[0].timestamp < 30.0);
    for (got, at) in frames.iter().zip(&sent) {
        let spacing = (got.timestamp - frames[0].timestamp) - (at - sent[0]);
        assert!(spacing.abs() < 1e-6, "{spacing}");
    }
    assert_eq!(
        frames[3].joint(JointId::WristLeft).position,
        Vec3::new(-0.7, 0.45, 2.0)
    );
}

#[test]
fn bad_addresses_are_named() {
    assert!(
        UdpSkeletonReceiver::bind("localhost:port")
            .unwrap_err()
            .contains("localhost:port")
    );
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let address = taken.local_addr().unwrap().to_string();
    assert!(
        UdpSkeletonReceiver::bind(&address)
            .unwrap_err()
            .contains(&address)
    );
}

#[test]
fn the_udp_source_counts_bad_datagrams_as_malformed() {
    use limbfuse_io::source::{SampleSource, SourceState, udp_skeletons};
    let mut source = udp_skeletons("127.0.0.1:0").unwrap();
    let address = source
        .name()
        .trim_start_matches("udp ")
        .parse::<std::net::SocketAddr>()
        .unwrap();
    source.start(Instant::now());
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    sender.send_to(b"hello", address).unwrap();
    sender.send_to(&[0u8; 2000], address).unwrap();
    sender
        .send_to(
            &encode_skeleton(&SkeletonFrame::empty(1.0, 1), None),
            address,
        )
        .unwrap();
    sender.send_to(b"bye", address).unwrap();
    // The last datagram is malformed: once three are counted, every datagram has been read.
    let deadline = Instant::now() + Duration::from_secs(30);
    while source.malformed() < 3 {
        assert!(Instant::now() < deadline, "{}", source.malformed());
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut events = Vec::new();
    source.poll(f64::INFINITY, &mut events);
    assert_eq!(
        (events.len(), source.malformed(), source.dropped()),
        (1, 3, 0)
    );
    assert_eq!(source.state(), SourceState::Running);
}

#[test]
fn the_floor_comes_before_its_frame_and_again_only_when_it_moves() {
    let Receiving {
        address,
        stop,
        rx,
        thread,
        ..
    } = receiving();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    // A sensor 1.1 m up, pitched 10° up (the floor's up leans away from it); then moved: its
    // floor found 2 cm lower. A frame without a plane between them, and the same plane with
    // Kinect's jitter, change nothing (all within a second: no repeat is due).
    let pitch = 10f32.to_radians();
    let plane = [0.0, pitch.cos(), pitch.sin(), 1.1];
    let jittered = [0.0, pitch.cos(), pitch.sin() + 1e-4, 1.1005];
    let moved = [0.0, pitch.cos(), pitch.sin(), 1.12];
    let floors = [
        Some(plane),
        None,
        Some(jittered),
        Some(plane),
        Some(moved),
        Some(moved),
        Some(moved),
    ];
    let start = Instant::now();
    for (i, floor) in floors.iter().enumerate() {
        // The last more than a second after the floor last came (stamped as sent, as a camera
        // stamps its frames): it comes again, for a consumer that starts late.
        if i == floors.len() - 1 {
            std::thread::sleep(Duration::from_millis(1100));
        }
        let frame = SkeletonFrame::empty(start.elapsed().as_secs_f64(), 1);
        sender
            .send_to(&encode_skeleton(&frame, *floor), address)
            .unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut events = Vec::new();
    while events
        .iter()
        .filter(|e| matches!(e, SensorEvent::Skeleton(_)))
        .count()
        < floors.len()
    {
        let left = deadline.saturating_duration_since(Instant::now());
        events.push(rx.recv_timeout(left).expect("frames did not arrive"));
    }
    stop.store(true, Ordering::Relaxed);
    thread.join().unwrap();
    let kinds: Vec<&str> = events
        .iter()
        .map(|e| match e {
            SensorEvent::Floor(_) => "floor",
            SensorEvent::Skeleton(_) => "frame",
            _ => "other",
        })
        .collect();
    assert_eq!(
        kinds,
        [
            "floor", "frame", "frame", "frame", "frame", "floor", "frame", "frame", "floor",
            "frame"
        ]
    );
    let planes: Vec<[f32; 4]> = events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Floor(FloorPlane { plane, .. }) => Some(*plane),
            _ => None,
        })
        .collect();
    assert_eq!(planes, [plane, moved, moved]);
    // Each on its frame's session time.
    assert_eq!(events[0].timestamp(), events[1].timestamp());
    assert_eq!(events[5].timestamp(), events[6].timestamp());
}
