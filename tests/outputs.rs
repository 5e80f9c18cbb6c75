//! The optional outputs: the CSV recorder, and VMC over a real UDP socket (feature `vmc`).

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::record::{CsvRecorder, LimbFuseCsvRecorderPlugin};

fn sim_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(SimulatorSource::seeded(5)),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    app
}

#[test]
fn the_recorder_writes_the_export_format_while_the_app_runs() {
    let path = std::env::temp_dir().join(format!("limbfuse-recorder-{}.csv", std::process::id()));
    let mut app = sim_app();
    app.add_plugins(LimbFuseCsvRecorderPlugin::new(&path));
    for _ in 0..300 {
        app.update();
    }
    let rows = app.world().resource::<CsvRecorder>().rows();
    // Before calibration the arms move with Kinect frames (30 Hz), after it with every IMU sample.
    assert!(rows > 150, "{rows}");
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        bevy_limbfuse::io::export::csv_header()
    );
    assert_eq!(text.lines().count() as u64, rows + 1);
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]));

    let mut app = sim_app();
    app.add_plugins(LimbFuseCsvRecorderPlugin::new("/no/such/dir/session.csv"));
    app.update();
    let recorder = app.world().resource::<CsvRecorder>();
    assert!(
        recorder
            .error
            .as_deref()
            .is_some_and(|e| e.contains("/no/such/dir/session.csv"))
    );
}

#[test]
fn the_recorder_and_the_exercise_counter_follow_the_stages_schedule() {
    use bevy_limbfuse::rehab::{ExerciseProgress, LimbFuseExercisePlugin};
    use limbfuse::exercise::ExerciseConfig;

    let path = std::env::temp_dir().join(format!("limbfuse-schedule-{}.csv", std::process::id()));
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            .in_schedule(PostUpdate)
            .with_source(SimulatorSource::seeded(5)),
        LimbFuseCsvRecorderPlugin::new(&path),
        LimbFuseExercisePlugin::new(ExerciseConfig::default()),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    for frame in 0..240 {
        app.update();
        // Every frame, what the recorder wrote last is this frame's pose, not the last one's.
        let poses = app.world().resource::<FusedLimbPoses>();
        let Some(body) = poses.player() else { continue };
        let newest = [LimbSide::Left, LimbSide::Right]
            .iter()
            .filter_map(|&s| body.arm(s).map(|a| a.sample_time))
            .fold(f64::NEG_INFINITY, f64::max);
        let text = std::fs::read_to_string(&path).unwrap();
        let last: f64 = text
            .lines()
            .last()
            .and_then(|l| l.split(',').next())
            .and_then(|t| t.parse().ok())
            .unwrap_or(f64::NAN);
        assert_eq!(last, newest, "frame {frame}");
    }
    // The counter saw this frame's body too: it has a state once a body is in view.
    assert!(app.world().resource::<ExerciseProgress>().state.is_some());
}

#[cfg(feature = "vmc")]
#[test]
fn vmc_bundles_arrive_on_a_real_socket() {
    use bevy_limbfuse::vmc::{LimbFuseVmcPlugin, VmcSender};
    use rosc::{OscPacket, OscType};
    let receiver = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut app = sim_app();
    app.add_plugins(LimbFuseVmcPlugin {
        target: receiver.local_addr().unwrap(),
        rate_hz: 30.0,
    });
    for _ in 0..120 {
        app.update();
    }
    assert!(app.world().resource::<VmcSender>().sent > 30);
    let mut buffer = [0u8; 4096];
    let (n, _) = receiver.recv_from(&mut buffer).unwrap();
    let (_, packet) = rosc::decoder::decode_udp(&buffer[..n]).unwrap();
    let OscPacket::Bundle(bundle) = packet else {
        panic!("a bundle")
    };
    let messages: Vec<_> = bundle
        .content
        .iter()
        .map(|p| match p {
            OscPacket::Message(m) => m.clone(),
            OscPacket::Bundle(_) => panic!("flat bundle"),
        })
        .collect();
    assert_eq!(messages[0].addr, "/VMC/Ext/Root/Pos");
    let bones: Vec<String> = messages
        .iter()
        .filter(|m| m.addr == "/VMC/Ext/Bone/Pos")
        .map(|m| match &m.args[0] {
            OscType::String(s) => s.clone(),
            other => panic!("{other:?}"),
        })
        .collect();
    // Every humanoid bone, parents first: the camera's torso, head and legs, the fused arms.
    let expected: Vec<&str> = limbfuse::whole_body::Bone::ALL
        .iter()
        .map(|b| b.name())
        .collect();
    assert_eq!(bones, expected);
    for name in [
        "Hips",
        "Chest",
        "Head",
        "LeftUpperArm",
        "RightHand",
        "LeftFoot",
    ] {
        assert!(bones.iter().any(|b| b == name), "{name}");
    }
    for m in messages.iter().filter(|m| m.addr == "/VMC/Ext/Bone/Pos") {
        assert_eq!(m.args.len(), 8);
        let q: Vec<f32> = m.args[4..8]
            .iter()
            .map(|a| match a {
                OscType::Float(f) => *f,
                _ => f32::NAN,
            })
            .collect();
        let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "{q:?}");
    }
    // The hips stand above the floor the simulated user's feet are on.
    let hips = messages
        .iter()
        .find(|m| m.args[0] == OscType::String("Hips".into()))
        .unwrap();
    let OscType::Float(height) = hips.args[2] else {
        panic!("{hips:?}")
    };
    assert!((0.6..1.3).contains(&height), "hips {height} m up");
    assert_eq!(messages.last().unwrap().addr, "/VMC/Ext/OK");
}
