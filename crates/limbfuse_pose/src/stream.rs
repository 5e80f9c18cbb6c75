//! Frames in, skeletons out, off the caller's thread: a frame source, a one-frame mailbox and the
//! pose pipeline.
//!
//! A live camera delivers frames at its own pace whether or not inference keeps up. Its frames go
//! through a mailbox that holds one frame: a new frame replaces one still waiting (and is counted
//! as dropped), so inference always works on the newest frame and nothing queues up behind a slow
//! one. A recorded source ([`FrameFolder`]) waits instead, so every frame is used and a run is
//! the same however fast the machine is.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::lift::{BodyScale, LiftedSkeleton, Lifter};
use crate::{FrameOutcome, PoseError, PoseTracker, RgbFrame};

/// A frame and when it was taken, seconds from the session epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedFrame {
    /// The picture.
    pub frame: RgbFrame,
    /// When it was taken, s.
    pub timestamp: f64,
}

/// Why a frame source gave no frame.
#[derive(Debug)]
#[non_exhaustive]
pub enum FrameError {
    /// One frame could not be decoded (a corrupt file, a torn camera buffer): skipped, the
    /// source goes on.
    Corrupt {
        /// Which frame: a file, or the camera and frame number.
        frame: String,
        /// What the decoder said.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The device is gone (unplugged, taken by another program): the source tries to reopen it.
    Disconnected {
        /// The device, as its backend names it.
        device: String,
        /// What the backend said.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The source cannot go on (a folder that cannot be read).
    Failed {
        /// The source.
        source_name: String,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Corrupt { frame, source } => write!(f, "corrupt frame {frame}: {source}"),
            FrameError::Disconnected { device, source } => {
                write!(f, "camera {device} disconnected: {source}")
            }
            FrameError::Failed {
                source_name,
                source,
            } => write!(f, "{source_name}: {source}"),
        }
    }
}

impl std::error::Error for FrameError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FrameError::Corrupt { source, .. }
            | FrameError::Disconnected { source, .. }
            | FrameError::Failed { source, .. } => Some(source.as_ref()),
        }
    }
}

/// Where frames come from: a camera, a folder of images, a render.
pub trait FrameSource: Send + 'static {
    /// A short name for status and logs, e.g. `"webcam 0"` or `"frames recording/"`.
    fn name(&self) -> String;

    /// Whether frames come in real time (a camera: a frame inference has not reached is replaced
    /// by a newer one) or can wait for inference (a recording: every frame is used).
    fn is_live(&self) -> bool;

    /// The next frame, blocking until it is there; `Ok(None)` when the source has ended.
    /// `epoch` is the session's start, which live sources time their frames from.
    fn next_frame(&mut self, epoch: Instant) -> Result<Option<TimedFrame>, FrameError>;

    /// After [`FrameError::Disconnected`]: tries to open the device again (`Ok` once it is
    /// back). Sources without a device cannot reconnect.
    fn reconnect(&mut self) -> Result<(), FrameError> {
        Err(FrameError::Failed {
            source_name: self.name(),
            source: "cannot reconnect".into(),
        })
    }
}

/// A folder of PNG or JPEG images, in file-name order, as frames at a fixed rate: the first at
/// `start_s`, the next `1 / rate_hz` later.
///
/// ```no_run
/// use limbfuse_pose::stream::FrameFolder;
///
/// let folder = FrameFolder::open("recording/", 30.0)?;
/// println!("{} frames", folder.len());
/// # Ok::<(), limbfuse_pose::stream::FrameError>(())
/// ```
#[derive(Debug, Clone)]
pub struct FrameFolder {
    dir: PathBuf,
    files: Vec<PathBuf>,
    rate_hz: f64,
    start_s: f64,
    next: usize,
    /// Played in real time: the session time the first frame was shown at.
    paced: Option<Option<f64>>,
}

impl FrameFolder {
    /// The images in `dir` (`.png`, `.jpg`, `.jpeg`, any case) at `rate_hz` frames a second.
    pub fn open(dir: impl AsRef<Path>, rate_hz: f64) -> Result<FrameFolder, FrameError> {
        let dir = dir.as_ref().to_path_buf();
        let failed = |source: Box<dyn std::error::Error + Send + Sync>| FrameError::Failed {
            source_name: format!("frames {}", dir.display()),
            source,
        };
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(failed(
                format!("the frame rate must be positive, got {rate_hz}").into(),
            ));
        }
        let entries = std::fs::read_dir(&dir).map_err(|e| failed(e.into()))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|path| {
                path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
                })
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(failed("no .png, .jpg or .jpeg files in it".into()));
        }
        Ok(FrameFolder {
            dir,
            files,
            rate_hz,
            start_s: 0.0,
            next: 0,
            paced: None,
        })
    }

    /// The same frames played like a camera: in real time from when the source starts, each
    /// timed by the session clock, and (like a camera's) replaced by the next where inference
    /// cannot keep up. For an app that shows a recording as it would a webcam.
    pub fn paced(self) -> FrameFolder {
        FrameFolder {
            paced: Some(None),
            ..self
        }
    }

    /// The same frames, the first at `start_s`.
    pub fn starting_at(self, start_s: f64) -> FrameFolder {
        FrameFolder { start_s, ..self }
    }

    /// How many frames the folder holds.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether the folder holds no frame (never, once opened).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for FrameFolder {
    fn name(&self) -> String {
        format!("frames {}", self.dir.display())
    }

    fn is_live(&self) -> bool {
        self.paced.is_some()
    }

    fn next_frame(&mut self, epoch: Instant) -> Result<Option<TimedFrame>, FrameError> {
        let Some(path) = self.files.get(self.next) else {
            return Ok(None);
        };
        let offset = self.next as f64 / self.rate_hz;
        let timestamp = match &mut self.paced {
            None => self.start_s + offset,
            Some(first) => {
                let due = *first.get_or_insert_with(|| epoch.elapsed().as_secs_f64()) + offset;
                let wait = due - epoch.elapsed().as_secs_f64();
                if wait > 0.0 {
                    std::thread::sleep(Duration::from_secs_f64(wait));
                }
                due
            }
        };
        self.next += 1;
        match RgbFrame::open(path) {
            Ok(frame) => Ok(Some(TimedFrame { frame, timestamp })),
            Err(error) => Err(FrameError::Corrupt {
                frame: path.display().to_string(),
                source: Box::new(error),
            }),
        }
    }
}

/// What became of one frame.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseEvent {
    /// A person, lifted to camera space.
    Skeleton(Box<LiftedSkeleton>),
    /// No pose in this frame, and why.
    NoPose {
        /// When the frame was taken, s.
        timestamp: f64,
        /// Why.
        reason: NoPoseReason,
    },
}

/// Why a frame gave no pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NoPoseReason {
    /// The detector found no one in view.
    NoPerson,
    /// The tracked person left the region (walked out, mostly out of the frame).
    PersonLost,
    /// The pose could not be placed in camera space (no landmark visible enough).
    NotLiftable,
    /// The frame could not be decoded.
    CorruptFrame,
    /// The camera is gone; the source is trying to reopen it.
    CameraLost,
}

impl NoPoseReason {
    const ALL: [NoPoseReason; 5] = [
        NoPoseReason::NoPerson,
        NoPoseReason::PersonLost,
        NoPoseReason::NotLiftable,
        NoPoseReason::CorruptFrame,
        NoPoseReason::CameraLost,
    ];

    /// A sentence for alerts and logs.
    pub fn describe(self) -> &'static str {
        match self {
            NoPoseReason::NoPerson => "no person in view",
            NoPoseReason::PersonLost => "the person left the view or is mostly out of the frame",
            NoPoseReason::NotLiftable => "too little of the person is visible to place them",
            NoPoseReason::CorruptFrame => "a frame could not be decoded",
            NoPoseReason::CameraLost => "the camera is gone; reopening it",
        }
    }
}

/// Counters of a pose stream, shared with whoever reports them.
#[derive(Debug, Default)]
pub struct PoseStats {
    frames: AtomicU64,
    dropped: AtomicU64,
    inferred: AtomicU64,
    posed: AtomicU64,
    inference_us_total: AtomicU64,
    inference_us_last: AtomicU64,
    /// 0 before the first frame, 1 for a pose, 2 + the [`NoPoseReason`]'s index.
    last_outcome: AtomicU8,
}

/// A reading of [`PoseStats`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseStatsSnapshot {
    /// Frames the source delivered.
    pub frames: u64,
    /// Frames replaced in the mailbox by a newer one before inference reached them.
    pub dropped: u64,
    /// Frames (and missing frames) through the pipeline so far.
    pub inferred: u64,
    /// Frames that gave a pose.
    pub posed: u64,
    /// The mean time one frame took through the pipeline, ms.
    pub mean_inference_ms: f32,
    /// The last frame's time through the pipeline, ms.
    pub last_inference_ms: f32,
    /// Why the last frame gave no pose; `None` when it gave one (or before the first frame).
    pub no_pose: Option<NoPoseReason>,
}

impl PoseStats {
    /// The counters now.
    pub fn snapshot(&self) -> PoseStatsSnapshot {
        let frames = self.frames.load(Ordering::Relaxed);
        let dropped = self.dropped.load(Ordering::Relaxed);
        let inferred = self.inferred.load(Ordering::Relaxed);
        PoseStatsSnapshot {
            frames,
            dropped,
            inferred,
            posed: self.posed.load(Ordering::Relaxed),
            mean_inference_ms: self.inference_us_total.load(Ordering::Relaxed) as f32
                / inferred.max(1) as f32
                / 1000.0,
            last_inference_ms: self.inference_us_last.load(Ordering::Relaxed) as f32 / 1000.0,
            no_pose: NoPoseReason::ALL
                .get((self.last_outcome.load(Ordering::Relaxed) as usize).wrapping_sub(2))
                .copied(),
        }
    }

    fn record(&self, event: &PoseEvent) {
        let code = match event {
            PoseEvent::Skeleton(_) => 1,
            PoseEvent::NoPose { reason, .. } => 2 + *reason as u8,
        };
        self.last_outcome.store(code, Ordering::Relaxed);
        self.inferred.fetch_add(1, Ordering::Relaxed);
    }
}

/// The one-frame mailbox between capture and inference: the newest frame, and the newest reason
/// a frame went missing (which a later frame never hides).
#[derive(Debug, Default)]
struct Mailbox {
    slot: Mutex<Slot>,
    changed: Condvar,
}

#[derive(Debug, Default)]
struct Slot {
    frame: Option<TimedFrame>,
    missing: Option<(f64, NoPoseReason)>,
    closed: bool,
}

/// What capture hands inference: a frame, or the reason and time of a frame that is missing.
#[derive(Debug)]
enum Delivery {
    Frame(TimedFrame),
    Missing {
        timestamp: f64,
        reason: NoPoseReason,
    },
}

impl Mailbox {
    /// Puts a delivery in; a frame replaces a frame still waiting. Returns whether one was
    /// replaced.
    fn replace(&self, item: Delivery) -> bool {
        let Ok(mut slot) = self.slot.lock() else {
            return false;
        };
        let replaced = match item {
            Delivery::Frame(frame) => slot.frame.replace(frame).is_some(),
            Delivery::Missing { timestamp, reason } => {
                slot.missing = Some((timestamp, reason));
                false
            }
        };
        self.changed.notify_all();
        replaced
    }

    /// Takes what is waiting (a missing frame's reason first), waiting up to `timeout`; `None` on
    /// time-out or once closed and empty.
    fn take(&self, timeout: Duration) -> Option<Delivery> {
        let slot = self.slot.lock().ok()?;
        let (mut slot, _) = self
            .changed
            .wait_timeout_while(slot, timeout, |s| {
                s.frame.is_none() && s.missing.is_none() && !s.closed
            })
            .ok()?;
        if let Some((timestamp, reason)) = slot.missing.take() {
            return Some(Delivery::Missing { timestamp, reason });
        }
        slot.frame.take().map(Delivery::Frame)
    }

    fn close(&self) {
        if let Ok(mut slot) = self.slot.lock() {
            slot.closed = true;
            self.changed.notify_all();
        }
    }

    fn is_closed(&self) -> bool {
        self.slot.lock().map_or(true, |s| s.closed)
    }
}

/// How a stream runs.
#[derive(Debug, Clone)]
pub struct PoseStream {
    /// The pipeline.
    pub tracker: PoseTracker,
    /// Landmarks to camera space.
    pub lifter: Lifter,
    /// The body id the skeletons carry.
    pub body_id: u32,
    /// Whether the source's frames are mirrored (a selfie view): flipped back before inference,
    /// so the person's left is their left.
    pub mirrored: bool,
    /// The body's size from the person's arm length ([`PoseSettings::arm_length_m`]); `None`:
    /// the network's guess of it.
    pub body_scale: Option<BodyScale>,
}

/// What a camera source needs besides its frames: which model, where the models are, the camera's
/// field of view, whether its frames are mirrored, and the body id to report.
///
/// Fuse a webcam's skeletons with the Kinect depth correction off and the camera's depth
/// `Guessed` (the repository's `assets/limbfuse_webcam.ron`): the paper's curve models Kinect
/// v1's depth bias, and with the depth only guessed the limbfuse method measures each shoulder's
/// distance again from the arm's IMUs.
///
/// ```no_run
/// use limbfuse_pose::stream::PoseSettings;
///
/// let stream = PoseSettings { mirrored: true, ..PoseSettings::default() }.stream()?;
/// # Ok::<(), limbfuse_pose::PoseError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSettings {
    /// The landmark network.
    pub model: crate::LandmarkModel,
    /// The folder holding the ONNX models ([`crate::default_model_dir`] by default).
    pub model_dir: PathBuf,
    /// The camera's horizontal field of view, degrees.
    pub hfov_deg: f32,
    /// Whether the frames are mirrored (a selfie view).
    pub mirrored: bool,
    /// The body id the skeletons carry.
    pub body_id: u32,
    /// The person's arm, shoulder joint to wrist, m, measured once (a tape from the bony tip of
    /// the shoulder to the wrist crease is close enough): it sets the body's size and so its
    /// distance from the camera ([`BodyScale`]). `None`: the network's guess, an average
    /// adult's, which puts a tall person too near and a short one too far.
    pub arm_length_m: Option<f32>,
}

impl Default for PoseSettings {
    fn default() -> PoseSettings {
        PoseSettings {
            model: crate::LandmarkModel::Full,
            model_dir: crate::default_model_dir(),
            hfov_deg: crate::lift::CameraIntrinsics::TYPICAL_WEBCAM_HFOV_DEG,
            mirrored: false,
            body_id: 1,
            arm_length_m: None,
        }
    }
}

impl PoseSettings {
    /// Loads the models and builds the stream (video mode: tracked frame to frame).
    pub fn stream(&self) -> Result<PoseStream, PoseError> {
        let tracker = PoseTracker::load(&self.model_dir, self.model, crate::Mode::Video)?;
        // Any frame size: the lifter scales the camera to each frame's.
        let camera = crate::lift::CameraIntrinsics::from_horizontal_fov(640, 480, self.hfov_deg);
        Ok(PoseStream {
            tracker,
            lifter: Lifter::new(camera),
            body_id: self.body_id,
            mirrored: self.mirrored,
            body_scale: self.arm_length_m.map(BodyScale::new),
        })
    }
}

/// How long a camera that is gone waits between attempts to reopen it.
pub const RECONNECT_INTERVAL: Duration = Duration::from_millis(500);

impl PoseStream {
    /// Runs `source` through the pipeline until it ends, `stop` is set, or `emit` returns
    /// `false`; each frame's outcome goes to `emit` in frame order. A live source is read on a
    /// thread of its own through the one-frame mailbox; a recorded one in this thread, frame by
    /// frame. Returns an error only where the source failed for good or the pipeline itself
    /// failed (a model that cannot run).
    pub fn run(
        mut self,
        mut source: Box<dyn FrameSource>,
        epoch: Instant,
        stop: &AtomicBool,
        stats: &PoseStats,
        mut emit: impl FnMut(PoseEvent) -> bool,
    ) -> Result<(), StreamError> {
        if !source.is_live() {
            let mut last_timestamp = 0.0;
            while !stop.load(Ordering::Relaxed) {
                let item = match source.next_frame(epoch) {
                    Ok(Some(frame)) => {
                        last_timestamp = frame.timestamp;
                        Delivery::Frame(frame)
                    }
                    Ok(None) => return Ok(()),
                    Err(FrameError::Corrupt { .. }) => Delivery::Missing {
                        timestamp: last_timestamp,
                        reason: NoPoseReason::CorruptFrame,
                    },
                    Err(error) => return Err(StreamError::Source(error)),
                };
                stats.frames.fetch_add(1, Ordering::Relaxed);
                if !emit(self.process(item, stats)?) {
                    return Ok(());
                }
            }
            return Ok(());
        }
        let mailbox = Arc::new(Mailbox::default());
        let failure: Arc<Mutex<Option<FrameError>>> = Arc::default();
        let capture = {
            let (mailbox, failure) = (mailbox.clone(), failure.clone());
            let stats_dropped = Arc::new(AtomicU64::new(0));
            let dropped = stats_dropped.clone();
            let handle = std::thread::Builder::new()
                .name(format!("limbfuse capture {}", source.name()))
                .spawn(move || {
                    capture_loop(source.as_mut(), epoch, &mailbox, &dropped, &failure);
                    mailbox.close();
                })
                .map_err(|e| StreamError::Thread(e.to_string()))?;
            (handle, stats_dropped)
        };
        let mut result = Ok(());
        let mut delivered = 0;
        while !stop.load(Ordering::Relaxed) {
            let Some(item) = mailbox.take(Duration::from_millis(100)) else {
                if mailbox.is_closed() {
                    break;
                }
                continue;
            };
            let dropped = capture.1.load(Ordering::Relaxed);
            stats.dropped.store(dropped, Ordering::Relaxed);
            delivered += 1;
            stats.frames.store(delivered + dropped, Ordering::Relaxed);
            match self.process(item, stats) {
                Ok(event) => {
                    if !emit(event) {
                        break;
                    }
                }
                Err(error) => {
                    result = Err(error);
                    break;
                }
            }
        }
        mailbox.close();
        // The capture thread sees the closed mailbox after its current read and returns.
        drop(capture.0);
        if let Ok(mut failure) = failure.lock()
            && let Some(error) = failure.take()
            && result.is_ok()
        {
            result = Err(StreamError::Source(error));
        }
        result
    }

    /// One frame (or the reason there is none) through the pipeline, counted.
    fn process(&mut self, item: Delivery, stats: &PoseStats) -> Result<PoseEvent, StreamError> {
        let event = self.infer(item, stats)?;
        stats.record(&event);
        Ok(event)
    }

    /// The lifter for one frame: scaled by the body's size where the arm length is known.
    fn lifter_for(&mut self, pose: &crate::PoseLandmarks) -> Lifter {
        match self
            .body_scale
            .as_mut()
            .and_then(|scale| scale.update(pose))
        {
            Some(scale) => self.lifter.with_body_scale(scale),
            None => self.lifter,
        }
    }

    fn infer(&mut self, item: Delivery, stats: &PoseStats) -> Result<PoseEvent, StreamError> {
        let frame = match item {
            Delivery::Frame(frame) => frame,
            Delivery::Missing { timestamp, reason } => {
                // A gap in the video: the next frame is no continuation of the last.
                self.tracker.reset();
                return Ok(no_pose(timestamp, reason));
            }
        };
        let started = Instant::now();
        let picture = if self.mirrored {
            frame.frame.mirrored()
        } else {
            frame.frame
        };
        let tracked = self
            .tracker
            .update(&picture, frame.timestamp)
            .map_err(StreamError::Pipeline)?;
        let event = match (tracked.pose, tracked.outcome) {
            (Some(pose), _) => match self.lifter_for(&pose).lift(&pose, self.body_id) {
                Some(lifted) => {
                    stats.posed.fetch_add(1, Ordering::Relaxed);
                    PoseEvent::Skeleton(Box::new(lifted))
                }
                None => no_pose(frame.timestamp, NoPoseReason::NotLiftable),
            },
            (None, FrameOutcome::Lost) => no_pose(frame.timestamp, NoPoseReason::PersonLost),
            (None, _) => no_pose(frame.timestamp, NoPoseReason::NoPerson),
        };
        let micros = started.elapsed().as_micros() as u64;
        stats.inference_us_last.store(micros, Ordering::Relaxed);
        stats
            .inference_us_total
            .fetch_add(micros, Ordering::Relaxed);
        Ok(event)
    }
}

fn no_pose(timestamp: f64, reason: NoPoseReason) -> PoseEvent {
    PoseEvent::NoPose { timestamp, reason }
}

/// Reads a live source into the mailbox until it ends, fails for good, or the mailbox closes.
fn capture_loop(
    source: &mut dyn FrameSource,
    epoch: Instant,
    mailbox: &Mailbox,
    dropped: &AtomicU64,
    failure: &Mutex<Option<FrameError>>,
) {
    while !mailbox.is_closed() {
        match source.next_frame(epoch) {
            Ok(Some(frame)) => {
                if mailbox.replace(Delivery::Frame(frame)) {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(None) => return,
            Err(FrameError::Corrupt { .. }) => {
                mailbox.replace(Delivery::Missing {
                    timestamp: epoch.elapsed().as_secs_f64(),
                    reason: NoPoseReason::CorruptFrame,
                });
            }
            Err(FrameError::Disconnected { .. }) => {
                mailbox.replace(Delivery::Missing {
                    timestamp: epoch.elapsed().as_secs_f64(),
                    reason: NoPoseReason::CameraLost,
                });
                while !mailbox.is_closed() {
                    std::thread::sleep(RECONNECT_INTERVAL);
                    if source.reconnect().is_ok() {
                        break;
                    }
                }
            }
            Err(error) => {
                if let Ok(mut failure) = failure.lock() {
                    *failure = Some(error);
                }
                return;
            }
        }
    }
}

/// Why a pose stream stopped early.
#[derive(Debug)]
#[non_exhaustive]
pub enum StreamError {
    /// The frame source failed for good.
    Source(FrameError),
    /// The pipeline failed (a model that cannot run).
    Pipeline(PoseError),
    /// The capture thread could not start.
    Thread(String),
}

impl std::fmt::Display for StreamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StreamError::Source(error) => write!(f, "{error}"),
            StreamError::Pipeline(error) => write!(f, "{error}"),
            StreamError::Thread(why) => write!(f, "cannot start the capture thread: {why}"),
        }
    }
}

impl std::error::Error for StreamError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            StreamError::Source(error) => Some(error),
            StreamError::Pipeline(error) => Some(error),
            StreamError::Thread(_) => None,
        }
    }
}
