//! Device sources in a headless app: a real UDP socket on loopback, a real session file.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::SourceState;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{session_file, udp_skeletons};

#[test]
fn a_udp_skeleton_stream_drives_the_pose() {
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
    let start = Instant::now();
    for event in session.events.iter().take(30) {
        if let limbfuse::SensorEvent::Skeleton(frame) = event {
            sender
                .send_to(
                    &bevy_limbfuse::io::udp::encode_skeleton(frame, None),
                    &address,
                )
                .unwrap();
            sender.send_to(b"not a skeleton", &address).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            app.update();
        }
    }
    while start.elapsed() < Duration::from_millis(900) {
        app.update();
        std::thread::sleep(Duration::from_millis(10));
    }
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(status.sources[0].state, SourceState::Running);
    assert_eq!(
        status.sources[0].events, 30,
        "malformed datagrams are dropped"
    );
    let poses = app.world().resource::<FusedLimbPoses>();
    let body = poses.player().expect("the stream's body");
    assert!(body.arm(LimbSide::Left).is_some() && body.leg(LimbSide::Right).is_some());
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
