//! The whole pipeline frame to frame: MediaPipe's `PoseLandmarkCpu` (`pose_landmark_cpu.pbtxt`).
//!
//! The detector runs only when no person is tracked; otherwise the region comes from the previous
//! frame's alignment landmarks, so a tracked frame costs one landmark network run.

use std::path::Path;

use crate::detector::{DETECTOR_SIZE, PoseDetector};
use crate::landmark_network::{LANDMARK_SIZE, LandmarkNetwork, MIN_PRESENCE};
use crate::model::{DETECTOR_FILE, Network};
use crate::smoothing::LandmarkSmoothing;
use crate::{LandmarkModel, PoseError, PoseLandmarks, Region, RgbFrame};

/// How frames relate to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Consecutive frames of one video: track the person from frame to frame and smooth
    /// (MediaPipe's `static_image_mode=False`).
    #[default]
    Video,
    /// Unrelated still images: detect in each, no smoothing (`static_image_mode=True`).
    Image,
}

/// What happened to one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameOutcome {
    /// The person was tracked from the previous frame's region.
    Tracked,
    /// The detector found the person (first frame, or the person was lost).
    Detected,
    /// The detector found no one.
    NoPerson,
    /// The region held no person by the landmark network's own score (the person left, or is
    /// mostly out of the frame).
    Lost,
}

/// The pose of one frame, and how it was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedFrame {
    /// The landmarks, where a person was found.
    pub pose: Option<PoseLandmarks>,
    /// How.
    pub outcome: FrameOutcome,
}

/// BlazePose on a stream of frames.
///
/// ```no_run
/// use limbfuse_pose::{LandmarkModel, Mode, PoseTracker, RgbFrame};
///
/// let mut tracker = PoseTracker::load(&limbfuse_pose::default_model_dir(), LandmarkModel::Full, Mode::Video)?;
/// let frame = RgbFrame::open("frame.png")?;
/// if let Some(pose) = tracker.update(&frame, 0.0)?.pose {
///     println!("right wrist at {:?}", pose.image(limbfuse_pose::LandmarkId::RightWrist).position);
/// }
/// # Ok::<(), limbfuse_pose::PoseError>(())
/// ```
#[derive(Debug, Clone)]
pub struct PoseTracker {
    detector: PoseDetector,
    landmarks: LandmarkNetwork,
    mode: Mode,
    /// Where to look in the next frame, from this frame's landmarks.
    next_region: Option<Region>,
    smoothing: LandmarkSmoothing,
}

impl PoseTracker {
    /// Loads the detector and the landmark network `model` from `model_dir`.
    pub fn load(
        model_dir: &Path,
        model: LandmarkModel,
        mode: Mode,
    ) -> Result<PoseTracker, PoseError> {
        let detector = Network::load(
            &model_dir.join(DETECTOR_FILE),
            "pose_detection",
            [1, DETECTOR_SIZE, DETECTOR_SIZE, 3],
        )?;
        let landmarks = Network::load(
            &model_dir.join(model.file_name()),
            "pose_landmark",
            [1, LANDMARK_SIZE, LANDMARK_SIZE, 3],
        )?;
        Ok(PoseTracker::new(
            PoseDetector::new(detector),
            LandmarkNetwork::new(landmarks),
            mode,
        ))
    }

    /// A tracker from loaded networks.
    pub fn new(detector: PoseDetector, landmarks: LandmarkNetwork, mode: Mode) -> PoseTracker {
        PoseTracker {
            detector,
            landmarks,
            mode,
            next_region: None,
            smoothing: LandmarkSmoothing::default(),
        }
    }

    /// Forgets the tracked person: the next frame runs the detector.
    pub fn reset(&mut self) {
        self.next_region = None;
        self.smoothing.reset();
    }

    /// Whether the next frame will be tracked (no detector).
    pub fn is_tracking(&self) -> bool {
        self.next_region.is_some()
    }

    /// The pose in `frame`, taken at `timestamp`, s (increasing from frame to frame in
    /// [`Mode::Video`]).
    pub fn update(&mut self, frame: &RgbFrame, timestamp: f64) -> Result<TrackedFrame, PoseError> {
        let tracked = match self.mode {
            Mode::Video => self.next_region.take(),
            Mode::Image => None,
        };
        let (region, outcome) = match tracked {
            Some(region) => (region, FrameOutcome::Tracked),
            None => {
                self.smoothing.reset();
                match self.detector.detect(frame)? {
                    Some(detection) => (
                        detection.body_region().for_landmarks(),
                        FrameOutcome::Detected,
                    ),
                    None => return Ok(lost(FrameOutcome::NoPerson)),
                }
            }
        };
        let found = self.landmarks.run(frame, &region)?;
        if found.presence < MIN_PRESENCE {
            self.reset();
            return Ok(lost(FrameOutcome::Lost));
        }
        let mut image = found.image;
        let mut world = found.world;
        if self.mode == Mode::Video {
            let alignment =
                self.smoothing
                    .smooth(timestamp, found.alignment, &mut image, &mut world);
            let next = Region::from_alignment_points(alignment[0], alignment[1]).for_landmarks();
            self.next_region = next
                .overlaps_frame(frame.width(), frame.height())
                .then_some(next);
        }
        Ok(TrackedFrame {
            pose: Some(PoseLandmarks {
                timestamp,
                frame_size: [frame.width(), frame.height()],
                image,
                world,
                presence: found.presence,
            }),
            outcome,
        })
    }
}

fn lost(outcome: FrameOutcome) -> TrackedFrame {
    TrackedFrame {
        pose: None,
        outcome,
    }
}
