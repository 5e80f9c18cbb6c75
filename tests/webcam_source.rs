//! A camera source through BlazePose (feature `pose`): its skeletons reach the fused pose, the
//! inference is counted in `TrackingStatus`, and frames with no one in them raise an alert that
//! clears by itself when a person is seen again.
//!
//! The test hands the source one frame at a time and waits for each to be inferred before it
//! moves on, stamping each with the session time it is sent at: the outcome does not depend on
//! how fast inference is.
#![cfg(feature = "pose")]

use std::path::Path;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::SourceState;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{PoseSettings, Sources, frame_folder, pose_frames};
use limbfuse_pose::stream::{FrameError, FrameSource, TimedFrame};
use limbfuse_pose::{LandmarkModel, RgbFrame};

/// Frames the test hands over one by one; ends when the test drops its sender.
struct HandedFrames(Mutex<Receiver<TimedFrame>>);

impl FrameSource for HandedFrames {
    fn name(&self) -> String {
        "handed frames".into()
    }

    fn is_live(&self) -> bool {
        false
    }

    fn next_frame(&mut self, _epoch: Instant) -> Result<Option<TimedFrame>, FrameError> {
        Ok(self.0.get_mut().ok().and_then(|r| r.recv().ok()))
    }
}

#[derive(Resource, Default)]
struct Alerts(Vec<TrackingAlert>);

fn keep_camera_alerts(mut alerts: MessageReader<TrackingAlert>, mut kept: ResMut<Alerts>) {
    kept.0.extend(
        alerts
            .read()
            .filter(|a| {
                matches!(
                    a,
                    TrackingAlert::CameraSeesNoPerson { .. }
                        | TrackingAlert::CameraSeesPerson { .. }
                )
            })
            .cloned(),
    );
}

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().without_default_simulator(),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )))
    .init_resource::<Alerts>()
    .add_systems(Update, keep_camera_alerts);
    app
}

fn settings() -> PoseSettings {
    PoseSettings {
        model: LandmarkModel::Lite,
        ..PoseSettings::default()
    }
}

/// Sends `frame` stamped a little ahead of the session clock, then updates with the clock held
/// until the source has inferred `count` frames in all, then a few 16-ms frames more.
fn hand_over(app: &mut App, frames: &Sender<TimedFrame>, frame: &RgbFrame, count: u64) {
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::ZERO));
    let now = app.world().resource::<FusedLimbPoses>().session_time;
    frames
        .send(TimedFrame {
            frame: frame.clone(),
            timestamp: now + 0.02,
        })
        .expect("the source is reading");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        app.update();
        let status = &app.world().resource::<TrackingStatus>().sources[0];
        if status.pose.as_ref().is_some_and(|p| p.inferred == count) {
            break;
        }
        assert!(Instant::now() < deadline, "{status:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    for _ in 0..3 {
        app.update();
    }
}

#[test]
fn skeletons_reach_the_fused_pose_and_an_empty_view_is_alerted_and_clears() {
    let person =
        RgbFrame::open(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/screenshots/balloons.png"))
            .expect("the screenshot");
    let nobody = RgbFrame::new(64, 48, vec![0; 64 * 48 * 3]).expect("a black frame");
    let (frames, handed) = channel();
    let mut app = app();
    let stream = settings().stream().expect("the models load");
    let camera = pose_frames(Box::new(HandedFrames(Mutex::new(handed))), stream);
    app.world_mut().resource_mut::<Sources>().add(camera);

    hand_over(&mut app, &frames, &person, 1);
    assert_eq!(app.world().resource::<FusedLimbPoses>().bodies.len(), 1);
    hand_over(&mut app, &frames, &nobody, 2);
    hand_over(&mut app, &frames, &person, 3);
    assert_eq!(app.world().resource::<FusedLimbPoses>().bodies.len(), 1);

    let status = &app.world().resource::<TrackingStatus>().sources[0];
    let pose = status.pose.as_ref().expect("pose inference is reported");
    assert_eq!((pose.frames, pose.dropped_frames, pose.posed), (3, 0, 2));
    assert_eq!(status.events, 2);
    assert!(pose.mean_inference_us > 0);
    let alerts = &app.world().resource::<Alerts>().0;
    assert!(
        matches!(
            alerts.as_slice(),
            [
                TrackingAlert::CameraSeesNoPerson { reason, .. },
                TrackingAlert::CameraSeesPerson { .. }
            // Tracked until then: the person is taken to have left the view.
            ] if reason == "the person left the view or is mostly out of the frame"
        ),
        "{alerts:?}"
    );
    drop(frames);
    let deadline = Instant::now() + Duration::from_secs(60);
    while app.world().resource::<TrackingStatus>().sources[0].state != SourceState::Ended {
        app.update();
        assert!(Instant::now() < deadline);
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_folder_without_images_is_refused_with_its_name() {
    let dir = std::env::temp_dir().join(format!("limbfuse-plugin-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    let error = frame_folder(&dir, 30.0, &settings()).expect_err("no frames");
    assert!(
        error.to_string().contains(&dir.display().to_string()),
        "{error}"
    );
    let models = PoseSettings {
        model_dir: "/no/models/here".into(),
        ..settings()
    };
    let shots = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/screenshots");
    let error = frame_folder(&shots, 30.0, &models).expect_err("no models");
    assert!(error.to_string().contains("/no/models/here"), "{error}");
}
