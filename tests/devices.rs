//! Device sources in a headless app: a real UDP socket on loopback, a real pseudo-terminal, a real
//! session file.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{session_file, udp_skeletons};
use bevy_limbfuse::{SourceState, SourceStatus};

/// Updates until `done` holds for the first source's status. The device threads run on their
/// own: wait for what they do, with a deadline generous enough for a loaded machine.
fn update_until(app: &mut App, what: &str, done: impl Fn(&SourceStatus) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        app.update();
        if let Some(source) = app.world().resource::<TrackingStatus>().sources.first()
            && done(source)
        {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}: {:?}",
            app.world().resource::<TrackingStatus>().sources
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_udp_skeleton_stream_drives_the_pose_and_bad_datagrams_are_counted() {
    let source = udp_skeletons("127.0.0.1:0").unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(source),
    ));
    app.update();
    let name = app.world().resource::<TrackingStatus>().sources[0]
        .name
        .clone();
    let address = name.trim_start_matches("udp ").to_string();

    let session = bevy_limbfuse::io::session::read_session(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/sessions/keraal_ctk_g3_p1t1.session"
    ))
    .unwrap();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    // The bridge's floor plane comes with the first frame only: the camera's floor from then on.
    let plane = [0.0, 0.984_807_7, 0.173_648_18, 1.1];
    let mut floor = Some(plane);
    for event in session.events.iter().take(30) {
        if let limbfuse::SensorEvent::Skeleton(frame) = event {
            sender
                .send_to(
                    &bevy_limbfuse::io::udp::encode_skeleton(frame, floor.take()),
                    &address,
                )
                .unwrap();
            sender.send_to(b"not a skeleton", &address).unwrap();
            // Paced as a camera would send them, so the frames' own clock is followed.
            std::thread::sleep(Duration::from_millis(20));
            app.update();
        }
    }
    sender.send_to(&[0u8; 2000], &address).unwrap();
    // The datagrams arrive in the order sent: the oversized one last.
    update_until(&mut app, "every datagram", |s| s.malformed == 31);
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(status.sources[0].state, SourceState::Running);
    assert_eq!(
        status.sources[0].events, 31,
        "30 frames and the floor: malformed datagrams are dropped"
    );
    assert_eq!(status.sources[0].dropped, 0);
    let poses = app.world().resource::<FusedLimbPoses>();
    let body = poses.player().expect("the stream's body");
    assert!(body.arm(LimbSide::Left).is_some() && body.leg(LimbSide::Right).is_some());
    assert_eq!(poses.floor.map(|f| f.plane), Some(plane));
}

#[cfg(unix)]
#[test]
fn a_serial_imu_on_a_pty_reports_its_garbage_and_its_loss() {
    use bevy_limbfuse::io::serial::SerialImuConfig;
    use bevy_limbfuse::source::{Sources, serial_imu};
    use serialport::{SerialPort, TTYPort};
    use std::io::Write;

    let (mut device, slave) = TTYPort::pair().expect("a pseudo-terminal");
    let port = slave.name().expect("the slave has a path");
    drop(slave); // the reader opens it by path, as it would a real port
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(serial_imu(SerialImuConfig::new(port.clone()))),
    ));
    update_until(&mut app, "the port to open", |s| {
        s.state == SourceState::Running
    });

    device
        .write_all(b"# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200\n")
        .unwrap();
    for i in 0..20u64 {
        writeln!(device, "{},0,0,0,16384,0,0,0,0", 1000 + i * 5000).unwrap();
    }
    device
        .write_all(b"hello\n1,2,3\n\xff\xfe\n# a comment is no garbage\n")
        .unwrap();
    for i in 20..25u64 {
        writeln!(device, "{},0,0,0,16384,0,0,0,0", 1000 + i * 5000).unwrap();
    }
    device.flush().unwrap();
    // The last samples were written after the garbage: once they are in, so is its count.
    update_until(&mut app, "the samples", |s| s.events == 25);
    let source = app.world().resource::<TrackingStatus>().sources[0].clone();
    assert_eq!(source.name, format!("serial {port}"));
    assert_eq!((source.malformed, source.dropped), (3, 0), "{source:?}");
    assert_eq!(
        app.world().resource::<TrackingStatus>().imu_rates_hz.len(),
        1
    );

    // Unplugged: the status says it is reopening; removed for good: it leaves the status.
    drop(device);
    update_until(
        &mut app,
        "the loss",
        |s| matches!(&s.state, SourceState::Reconnecting(why) if why.contains(&port)),
    );
    let id = app.world().resource::<TrackingStatus>().sources[0].id;
    app.world_mut().resource_mut::<Sources>().remove(id);
    app.update();
    assert!(app.world().resource::<TrackingStatus>().sources.is_empty());
}

#[test]
fn a_session_file_plays_as_a_source() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/sessions/keraal_ctk_g3_p1t1.session"
    );
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(session_file(path).unwrap()),
    ))
    .insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(
        Duration::from_millis(20),
    ));
    for _ in 0..400 {
        app.update();
    }
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(status.sources[0].state, SourceState::Ended);
    assert_eq!(status.sources[0].events, 197);
    let err = session_file("/no/such.session").unwrap_err();
    assert!(err.to_string().contains("/no/such.session"));
}
