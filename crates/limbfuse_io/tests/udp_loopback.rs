//! The skeleton receiver over a real UDP socket on 127.0.0.1, malformed datagrams included.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use limbfuse::glam::Vec3;
use limbfuse::{Joint, JointId, SensorEvent, SkeletonFrame};
use limbfuse_io::udp::{UdpCounters, UdpSkeletonReceiver, encode_skeleton};

#[test]
fn frames_arrive_and_garbage_is_counted_not_fatal() {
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

    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut frame = SkeletonFrame::empty(100.0, 4);
    *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(-0.7, 0.45, 2.0));
    for i in 0..20 {
        frame.timestamp = 100.0 + i as f64 / 30.0;
        sender
            .send_to(&encode_skeleton(&frame, None), address)
            .unwrap();
        // Paced as a camera would send them.
        std::thread::sleep(Duration::from_millis(33));
        if i == 5 {
            sender.send_to(b"hello", address).unwrap();
            sender.send_to(&vec![0u8; 2000], address).unwrap();
            let mut wrong = encode_skeleton(&frame, None);
            wrong[4] = 2;
            sender.send_to(&wrong, address).unwrap();
        }
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    while counters.frames.load(Ordering::Relaxed) < 20 {
        assert!(Instant::now() < deadline, "frames did not arrive");
        std::thread::sleep(Duration::from_millis(5));
    }
    stop.store(true, Ordering::Relaxed);
    thread.join().unwrap();

    assert_eq!(counters.malformed.load(Ordering::Relaxed), 2);
    assert_eq!(counters.oversized.load(Ordering::Relaxed), 1);
    let frames: Vec<SkeletonFrame> = rx
        .try_iter()
        .map(|e| match e {
            SensorEvent::Skeleton(f) => *f,
            SensorEvent::Imu(_) => panic!("only frames"),
        })
        .collect();
    assert_eq!(frames.len(), 20);
    assert!(frames.windows(2).all(|w| w[1].timestamp > w[0].timestamp));
    // Mapped to session time, spaced as the sender spaced them.
    assert!(frames[0].timestamp < 5.0);
    assert!(((frames[19].timestamp - frames[0].timestamp) - 19.0 / 30.0).abs() < 0.02);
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
