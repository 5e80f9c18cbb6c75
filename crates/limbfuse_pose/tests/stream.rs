//! Frame sources through the pipeline: a folder frame by frame, a live camera through the
//! one-frame mailbox, a camera that goes away and comes back.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use limbfuse::JointId;
use limbfuse_pose::lift::{CameraIntrinsics, Lifter};
use limbfuse_pose::stream::{
    FrameError, FrameFolder, FrameSource, NoPoseReason, PoseEvent, PoseStats, PoseStatsSnapshot,
    PoseStream, TimedFrame,
};
use limbfuse_pose::{LandmarkModel, Mode, PoseTracker, RgbFrame, default_model_dir};

fn stream(mode: Mode) -> PoseStream {
    PoseStream {
        tracker: PoseTracker::load(&default_model_dir(), LandmarkModel::Lite, mode)
            .expect("the models load"),
        lifter: Lifter::new(CameraIntrinsics::typical_webcam(1280, 720)),
        body_id: 3,
        mirrored: false,
        body_scale: None,
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "limbfuse-pose-stream-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir
}

fn screenshots() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/screenshots")
}

/// Every event of `source` played to its end through the lite model, and the counters.
fn play(source: Box<dyn FrameSource>) -> (Vec<PoseEvent>, PoseStatsSnapshot) {
    let stats = PoseStats::default();
    let mut events = Vec::new();
    stream(Mode::Video)
        .run(
            source,
            Instant::now(),
            &AtomicBool::new(false),
            &stats,
            |event| {
                events.push(event);
                true
            },
        )
        .expect("the source plays to its end");
    (events, stats.snapshot())
}

#[test]
fn a_folder_gives_every_frame_in_order_and_skips_a_corrupt_one() {
    let dir = scratch("folder");
    std::fs::copy(screenshots().join("balloons.png"), dir.join("000.png")).expect("copied");
    std::fs::write(dir.join("001.png"), b"not a png").expect("written");
    std::fs::copy(screenshots().join("balloons.png"), dir.join("002.PNG")).expect("copied");
    std::fs::write(dir.join("notes.txt"), b"ignored").expect("written");
    let folder = FrameFolder::open(&dir, 10.0).expect("a folder of frames");
    assert_eq!(folder.len(), 3);
    let (events, counts) = play(Box::new(folder));
    assert_eq!(events.len(), 3);
    let PoseEvent::Skeleton(first) = &events[0] else {
        panic!("a pose in the first frame: {:?}", events[0]);
    };
    assert_eq!(first.frame.timestamp, 0.0);
    assert_eq!(first.frame.body_id, 3);
    assert!(first.frame.joint(JointId::ShoulderLeft).has_position());
    assert!(matches!(
        events[1],
        PoseEvent::NoPose {
            reason: NoPoseReason::CorruptFrame,
            ..
        }
    ));
    let PoseEvent::Skeleton(third) = &events[2] else {
        panic!("tracking resumes after the corrupt frame: {:?}", events[2]);
    };
    assert!((third.frame.timestamp - 0.2).abs() < 1e-12);
    assert_eq!((counts.frames, counts.dropped, counts.posed), (3, 0, 2));
    assert_eq!(counts.no_pose, None);
}

#[test]
fn an_empty_or_missing_folder_is_refused_with_its_name() {
    let dir = scratch("empty");
    let error = FrameFolder::open(&dir, 30.0).expect_err("no images");
    assert!(
        error.to_string().contains(&dir.display().to_string()),
        "{error}"
    );
    let error = FrameFolder::open("/no/such/folder", 30.0).expect_err("no folder");
    assert!(error.to_string().contains("/no/such/folder"), "{error}");
    assert!(FrameFolder::open(screenshots(), 0.0).is_err());
}

/// A camera that delivers `frames` black frames as fast as it can, losing its device once after
/// `lost_after` frames.
struct FastCamera {
    frames: usize,
    sent: usize,
    lost_after: Option<usize>,
}

impl FrameSource for FastCamera {
    fn name(&self) -> String {
        "fast camera".into()
    }

    fn is_live(&self) -> bool {
        true
    }

    fn next_frame(&mut self, epoch: Instant) -> Result<Option<TimedFrame>, FrameError> {
        if self.lost_after == Some(self.sent) {
            self.lost_after = None;
            return Err(FrameError::Disconnected {
                device: "fast camera".into(),
                source: "unplugged".into(),
            });
        }
        if self.sent == self.frames {
            return Ok(None);
        }
        self.sent += 1;
        Ok(Some(TimedFrame {
            frame: RgbFrame::new(64, 48, vec![0; 64 * 48 * 3]).expect("a black frame"),
            timestamp: epoch.elapsed().as_secs_f64(),
        }))
    }

    fn reconnect(&mut self) -> Result<(), FrameError> {
        Ok(())
    }
}

#[test]
fn a_live_camera_faster_than_inference_replaces_waiting_frames() {
    let (events, counts) = play(Box::new(FastCamera {
        frames: 40,
        sent: 0,
        lost_after: None,
    }));
    // However the threads interleave: every frame was either inferred or replaced, and the last
    // one, which nothing replaced, was inferred.
    assert_eq!(counts.frames, 40);
    assert_eq!(events.len() as u64 + counts.dropped, 40);
    assert!(events.iter().all(|e| matches!(
        e,
        PoseEvent::NoPose {
            reason: NoPoseReason::NoPerson,
            ..
        }
    )));
    assert!(counts.mean_inference_ms > 0.0);
    assert_eq!(counts.no_pose, Some(NoPoseReason::NoPerson));
}

#[test]
fn a_camera_that_goes_away_is_reported_and_tracking_resumes() {
    let (events, _) = play(Box::new(FastCamera {
        frames: 3,
        sent: 0,
        lost_after: Some(1),
    }));
    let lost = events.iter().position(|e| {
        matches!(
            e,
            PoseEvent::NoPose {
                reason: NoPoseReason::CameraLost,
                ..
            }
        )
    });
    // A later frame never hides the loss, and frames follow it.
    let lost = lost.expect("the loss is reported");
    assert!(lost + 1 < events.len(), "{events:?}");
}
