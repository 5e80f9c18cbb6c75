//! A folder of frames through BlazePose as a skeleton source, drained like any other source.
#![cfg(feature = "pose")]

use std::path::Path;
use std::time::{Duration, Instant};

use limbfuse::{JointId, SensorEvent};
use limbfuse_io::source::{SourceSet, SourceState, pose_frames};
use limbfuse_pose::lift::{CameraIntrinsics, Lifter};
use limbfuse_pose::stream::{FrameFolder, PoseStream};
use limbfuse_pose::{LandmarkModel, Mode, PoseTracker, default_model_dir};

#[test]
fn frames_become_camera_space_skeletons_with_their_inference_counted() {
    let dir = std::env::temp_dir().join(format!("limbfuse-io-pose-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    let shot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/screenshots/balloons.png");
    for i in 0..2 {
        std::fs::copy(&shot, dir.join(format!("{i:03}.png"))).expect("copied");
    }
    std::fs::write(dir.join("002.png"), [0_u8; 16]).expect("a corrupt frame");
    let stream = PoseStream {
        tracker: PoseTracker::load(&default_model_dir(), LandmarkModel::Lite, Mode::Video)
            .expect("the models load"),
        lifter: Lifter::new(CameraIntrinsics::typical_webcam(1280, 720)),
        body_id: 1,
        mirrored: false,
        body_scale: None,
    };
    let folder = FrameFolder::open(&dir, 30.0).expect("frames");
    let mut sources = SourceSet::new();
    let id = sources.add(pose_frames(Box::new(folder), stream));
    sources.start(Instant::now());
    let mut events = Vec::new();
    // The reader is a thread: wait for it to finish rather than guess how long it takes.
    let deadline = Instant::now() + Duration::from_secs(120);
    while sources.status()[0].state != SourceState::Ended && Instant::now() < deadline {
        sources.poll(f64::MAX, &mut events);
        std::thread::sleep(Duration::from_millis(5));
    }
    sources.poll(f64::MAX, &mut events);
    let status = &sources.status()[0];
    assert_eq!(status.id, id);
    assert_eq!(status.state, SourceState::Ended);
    assert_eq!(events.len(), 2);
    let SensorEvent::Skeleton(frame) = &events[1] else {
        panic!("a skeleton: {:?}", events[1]);
    };
    assert!((frame.timestamp - 1.0 / 30.0).abs() < 1e-9);
    assert!(frame.joint(JointId::WristRight).has_position());
    let pose = status.pose.as_ref().expect("pose inference is reported");
    assert_eq!((pose.frames, pose.dropped_frames, pose.posed), (3, 0, 2));
    assert_eq!(
        pose.no_pose.as_deref(),
        Some("a frame could not be decoded")
    );
    assert!(pose.mean_inference_us > 0);
}
