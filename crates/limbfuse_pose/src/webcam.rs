//! A real webcam as a [`FrameSource`], through the platform's own capture API (`nokhwa`: V4L2 on
//! Linux, Media Foundation on Windows, AVFoundation on macOS). Behind the `webcam` feature.
//!
//! The camera lives on a capture thread of its own, where it is opened, read and closed: the
//! backends' handles never change threads, and a backend that panics takes that thread down, not
//! the caller (the next frame reports the camera as disconnected).
//!
//! ```no_run
//! use std::time::Instant;
//!
//! use limbfuse_pose::stream::FrameSource;
//! use limbfuse_pose::webcam::{Webcam, WebcamConfig};
//!
//! let mut camera = Webcam::open(WebcamConfig::default())?;
//! println!("{}: {}", camera.device(), camera.format());
//! let epoch = Instant::now();
//! if let Some(frame) = camera.next_frame(epoch)? {
//!     println!("{}×{} at {:.3} s", frame.frame.width(), frame.frame.height(), frame.timestamp);
//! }
//! # Ok::<(), limbfuse_pose::stream::FrameError>(())
//! ```

use std::error::Error;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nokhwa::pixel_format::RgbFormat;
use nokhwa::utils::{
    ApiBackend, CameraFormat, CameraIndex, FrameFormat, RequestedFormat, RequestedFormatType,
    frame_formats,
};
use nokhwa::{Buffer, Camera, NokhwaError};

use crate::RgbFrame;
use crate::stream::{FrameError, FrameSource, TimedFrame};

type BoxError = Box<dyn Error + Send + Sync>;

/// Which camera to open and the picture to ask it for. The camera's own mode nearest to the
/// request is used: the nearest resolution, then the nearest frame rate at or above `fps`, then
/// the format cheapest to decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WebcamConfig {
    /// The camera, as the backend numbers them (on Linux, `N` of `/dev/videoN`).
    pub index: u32,
    /// The width wanted, px.
    pub width: u32,
    /// The height wanted, px.
    pub height: u32,
    /// The frame rate wanted, frames a second.
    pub fps: u32,
}

impl Default for WebcamConfig {
    /// The first camera, 640×480 at 30 fps: what nearly every webcam offers.
    fn default() -> WebcamConfig {
        WebcamConfig {
            index: 0,
            width: 640,
            height: 480,
            fps: 30,
        }
    }
}

/// A webcam delivering RGB frames, timed from the session epoch when they are captured.
///
/// A frame that cannot be decoded is [`FrameError::Corrupt`] (the camera goes on); a capture
/// error once the camera is open is [`FrameError::Disconnected`], after which
/// [`reconnect`](FrameSource::reconnect) opens the same index again.
#[derive(Debug)]
pub struct Webcam {
    config: WebcamConfig,
    device: String,
    worker: Option<Worker>,
    opened: Opened,
    /// Frames captured since [`Webcam::open`], corrupt ones included.
    frames: u64,
}

/// What the capture thread found when it opened the camera.
#[derive(Debug, Clone)]
struct Opened {
    format: CameraFormat,
    camera_name: String,
}

impl Webcam {
    /// Opens the camera and starts it streaming. A camera that is not there, cannot be opened
    /// or offers no usable format is a [`FrameError::Failed`] naming the backend and the device,
    /// e.g. `webcam 0 (V4L2, /dev/video0): no such device (no cameras found)`.
    pub fn open(config: WebcamConfig) -> Result<Webcam, FrameError> {
        let device = device_label(config.index);
        let (worker, opened) = Worker::start(config).map_err(|source| FrameError::Failed {
            source_name: device.clone(),
            source,
        })?;
        Ok(Webcam {
            config,
            device,
            worker: Some(worker),
            opened,
            frames: 0,
        })
    }

    /// What was asked for.
    pub fn config(&self) -> WebcamConfig {
        self.config
    }

    /// The device with its backend, e.g. `webcam 0 (V4L2, /dev/video0)`.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// The camera's own name, as the backend reports it (e.g. `"Integrated Camera"`).
    pub fn camera_name(&self) -> &str {
        &self.opened.camera_name
    }

    /// The mode the camera runs in: width and height, px, and frames a second.
    pub fn mode(&self) -> (u32, u32, u32) {
        let format = &self.opened.format;
        (format.width(), format.height(), format.frame_rate())
    }

    /// The mode in words, e.g. `640×480 YUYV at 30 fps`.
    pub fn format(&self) -> String {
        let format = &self.opened.format;
        format!(
            "{}×{} {} at {} fps",
            format.width(),
            format.height(),
            format.format(),
            format.frame_rate()
        )
    }

    fn disconnected(&self, source: BoxError) -> FrameError {
        FrameError::Disconnected {
            device: self.device.clone(),
            source,
        }
    }
}

impl FrameSource for Webcam {
    fn name(&self) -> String {
        format!("webcam {}", self.config.index)
    }

    fn is_live(&self) -> bool {
        true
    }

    fn next_frame(&mut self, epoch: Instant) -> Result<Option<TimedFrame>, FrameError> {
        let Some(worker) = &self.worker else {
            return Err(self.disconnected("the camera is closed; reconnect to reopen it".into()));
        };
        let reply = match worker.capture() {
            Ok(reply) => reply,
            Err(source) => return Err(self.disconnected(source)),
        };
        match reply {
            Capture::Frame { captured_at, frame } => {
                self.frames += 1;
                match frame {
                    Ok(frame) => Ok(Some(TimedFrame {
                        frame,
                        timestamp: captured_at.saturating_duration_since(epoch).as_secs_f64(),
                    })),
                    Err(source) => Err(FrameError::Corrupt {
                        frame: format!("{} frame {}", self.name(), self.frames),
                        source,
                    }),
                }
            }
            Capture::Lost(error) => Err(self.disconnected(Box::new(error))),
        }
    }

    fn reconnect(&mut self) -> Result<(), FrameError> {
        // Close the old handle first: the device is opened once at a time.
        drop(self.worker.take());
        let (worker, opened) =
            Worker::start(self.config).map_err(|source| self.disconnected(source))?;
        self.worker = Some(worker);
        self.opened = opened;
        Ok(())
    }
}

/// The device and its backend in words, as errors name it.
fn device_label(index: u32) -> String {
    match std::env::consts::OS {
        "linux" => format!("webcam {index} (V4L2, /dev/video{index})"),
        "windows" => format!("webcam {index} (Media Foundation)"),
        "macos" | "ios" => format!("webcam {index} (AVFoundation)"),
        other => format!("webcam {index} (no capture backend on {other})"),
    }
}

/// The cameras the platform's backend sees, one line each: `"0: Integrated Camera (Video4Linux
/// Device @ /dev/video0)"`. On Linux every `/dev/video*` node is listed, metadata nodes too.
pub fn list_cameras() -> Result<Vec<String>, FrameError> {
    let cameras = query_cameras().map_err(|source| FrameError::Failed {
        source_name: format!("webcams ({})", backend_name()),
        source,
    })?;
    Ok(cameras
        .into_iter()
        .map(|(index, name, description)| match index {
            Some(index) => format!("{index}: {name} ({description})"),
            None => format!("{name} ({description})"),
        })
        .collect())
}

fn backend_name() -> &'static str {
    match std::env::consts::OS {
        "linux" => "V4L2",
        "windows" => "Media Foundation",
        "macos" | "ios" => "AVFoundation",
        _ => "no capture backend",
    }
}

/// The backend's cameras as (index, name, description); panics in the backend become errors.
fn query_cameras() -> Result<Vec<(Option<u32>, String, String)>, BoxError> {
    let cameras = catch_unwind(|| nokhwa::query(ApiBackend::Auto))
        .map_err(|_| "the capture backend panicked while listing cameras")??;
    Ok(cameras
        .iter()
        .map(|info| {
            let index = match info.index() {
                CameraIndex::Index(index) => Some(*index),
                CameraIndex::String(_) => None,
            };
            (index, info.human_name(), info.description().to_string())
        })
        .collect())
}

/// The capture thread and the way to it. Dropping it closes the camera and waits for the thread.
#[derive(Debug)]
struct Worker {
    requests: Option<mpsc::Sender<()>>,
    replies: mpsc::Receiver<Capture>,
    thread: Option<JoinHandle<()>>,
}

/// One capture: a frame (decoded, or why not) and when it came, or why none came.
enum Capture {
    Frame {
        captured_at: Instant,
        frame: Result<RgbFrame, BoxError>,
    },
    Lost(NokhwaError),
}

impl Worker {
    /// Starts the capture thread and waits for it to open the camera.
    fn start(config: WebcamConfig) -> Result<(Worker, Opened), BoxError> {
        if config.width == 0 || config.height == 0 || config.fps == 0 {
            return Err(format!(
                "the width, height and frame rate must be positive, got {}×{} at {} fps",
                config.width, config.height, config.fps
            )
            .into());
        }
        let (request_tx, request_rx) = mpsc::channel::<()>();
        let (reply_tx, reply_rx) = mpsc::channel::<Capture>();
        let (opened_tx, opened_rx) = mpsc::channel::<Result<Opened, String>>();
        let thread = std::thread::Builder::new()
            .name(format!("limbfuse webcam {}", config.index))
            .spawn(move || {
                let mut camera = match open_camera(config) {
                    Ok((camera, opened)) => {
                        if opened_tx.send(Ok(opened)).is_err() {
                            return;
                        }
                        camera
                    }
                    Err(why) => {
                        let _ = opened_tx.send(Err(why));
                        return;
                    }
                };
                while request_rx.recv().is_ok() {
                    if reply_tx.send(capture(&mut camera)).is_err() {
                        break;
                    }
                }
                close(camera);
            })
            .map_err(|e| format!("cannot start the capture thread: {e}"))?;
        let worker = Worker {
            requests: Some(request_tx),
            replies: reply_rx,
            thread: Some(thread),
        };
        // On failure the worker's drop waits for the thread, which has ended.
        match opened_rx.recv() {
            Ok(Ok(opened)) => Ok((worker, opened)),
            Ok(Err(why)) => Err(why.into()),
            Err(_) => Err("the capture backend panicked while opening the camera".into()),
        }
    }

    /// Asks the capture thread for the next frame and waits for it.
    fn capture(&self) -> Result<Capture, BoxError> {
        let stopped = || -> BoxError { "the capture thread stopped (the backend panicked)".into() };
        let requests = self.requests.as_ref().ok_or_else(stopped)?;
        requests.send(()).map_err(|_| stopped())?;
        self.replies.recv().map_err(|_| stopped())
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // The thread waits for requests between frames: without a sender it closes the camera
        // and ends.
        drop(self.requests.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Opens the camera in the mode nearest `config` and starts it streaming (on the capture thread).
fn open_camera(config: WebcamConfig) -> Result<(Camera, Opened), String> {
    let index = config.index;
    request_permission()?;
    if std::env::consts::OS == "linux" {
        if !std::path::Path::new(&format!("/dev/video{index}")).exists() {
            return Err(format!("no such device ({})", cameras_here()));
        }
    } else if let Ok(cameras) = query_cameras()
        && !cameras.iter().any(|(i, _, _)| *i == Some(index))
    {
        return Err(format!("no such device ({})", cameras_here()));
    }
    let any_format = RequestedFormat::with_formats(RequestedFormatType::None, frame_formats());
    let opened = catch_unwind(|| Camera::new(CameraIndex::Index(index), any_format))
        .map_err(|_| "the capture backend panicked while opening the camera".to_string())?;
    let mut camera = opened.map_err(|error| match &error {
        NokhwaError::GetPropertyError { property, .. } if property == "CameraFormat" => {
            format!("it offers no video format to capture (not a camera?): {error}")
        }
        _ if error.to_string().contains("Permission denied") => {
            format!("cannot open it: {error} (is this user in the `video` group?)")
        }
        _ => format!("cannot open it: {error}"),
    })?;
    // Pick the mode here rather than through nokhwa's `Closest`, which needs the exact resolution.
    if let Ok(formats) = camera.compatible_camera_formats()
        && let Some(best) = choose_format(&formats, &config)
        && best != camera.camera_format()
    {
        camera
            .set_camera_requset(RequestedFormat::with_formats(
                RequestedFormatType::Exact(best),
                frame_formats(),
            ))
            .map_err(|error| {
                format!(
                    "cannot set {}×{} {} at {} fps: {error}",
                    best.width(),
                    best.height(),
                    best.format(),
                    best.frame_rate()
                )
            })?;
    }
    camera
        .open_stream()
        .map_err(|error| format!("cannot start the stream: {error}"))?;
    let opened = Opened {
        format: camera.camera_format(),
        camera_name: camera.info().human_name(),
    };
    Ok((camera, opened))
}

/// On macOS, asks for camera access (the system's dialog) and waits for the answer; elsewhere
/// access is the device file's permissions.
fn request_permission() -> Result<(), String> {
    if !matches!(std::env::consts::OS, "macos" | "ios") || nokhwa::nokhwa_check() {
        return Ok(());
    }
    let (tx, rx) = mpsc::channel();
    nokhwa::nokhwa_initialize(move |granted| {
        let _ = tx.send(granted);
    });
    match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(true) => Ok(()),
        Ok(false) => {
            Err("camera access denied (System Settings → Privacy & Security → Camera)".to_string())
        }
        Err(_) => Err("no answer to the camera access request".to_string()),
    }
}

/// The cameras there are, for an error about one that is not.
fn cameras_here() -> String {
    match query_cameras() {
        Ok(cameras) if cameras.is_empty() => "no cameras found".to_string(),
        Ok(cameras) => {
            let names: Vec<String> = cameras
                .iter()
                .map(|(index, name, _)| match index {
                    Some(index) => format!("{index} “{name}”"),
                    None => format!("“{name}”"),
                })
                .collect();
            format!("cameras: {}", names.join(", "))
        }
        Err(error) => format!("cannot list the cameras: {error}"),
    }
}

/// The camera's mode nearest `config`: the nearest resolution, then the nearest frame rate at or
/// above the one asked for (a slower one only when none is as fast), then the format cheapest to
/// decode (a grey camera last).
fn choose_format(formats: &[CameraFormat], config: &WebcamConfig) -> Option<CameraFormat> {
    let rank = |format: FrameFormat| match format {
        FrameFormat::RAWRGB => 0,
        FrameFormat::RAWBGR => 1,
        FrameFormat::YUYV => 2,
        FrameFormat::NV12 => 3,
        FrameFormat::MJPEG => 4,
        FrameFormat::GRAY => 5,
    };
    formats.iter().copied().min_by_key(|format| {
        let size = format.width().abs_diff(config.width) + format.height().abs_diff(config.height);
        let fps = format.frame_rate();
        let rate = if fps >= config.fps {
            (0, fps - config.fps)
        } else {
            (1, config.fps - fps)
        };
        (
            format.format() == FrameFormat::GRAY,
            size,
            rate,
            rank(format.format()),
        )
    })
}

/// Reads one frame and decodes it (on the capture thread).
fn capture(camera: &mut Camera) -> Capture {
    match camera.frame() {
        Ok(buffer) => {
            let captured_at = Instant::now();
            let frame = catch_unwind(AssertUnwindSafe(|| decode(&buffer)))
                .unwrap_or_else(|_| Err("the decoder panicked".into()));
            Capture::Frame { captured_at, frame }
        }
        Err(error) => Capture::Lost(error),
    }
}

/// A captured buffer as RGB: MJPEG through `image`'s JPEG decoder (which also reads the frames
/// that leave out their Huffman tables), everything else through nokhwa's [`RgbFormat`].
fn decode(buffer: &Buffer) -> Result<RgbFrame, BoxError> {
    if buffer.source_frame_format() == FrameFormat::MJPEG {
        let image = image::load_from_memory_with_format(buffer.buffer(), image::ImageFormat::Jpeg)?;
        return Ok(RgbFrame::from(image.into_rgb8()));
    }
    let image = buffer.decode_image::<RgbFormat>()?;
    let (width, height) = image.dimensions();
    let mut rgb = image.into_raw();
    // A buffer longer than its frame (driver padding at the end) decodes to extra bytes.
    rgb.truncate(width as usize * height as usize * 3);
    Ok(RgbFrame::new(width, height, rgb)?)
}

/// Closes the camera; a backend that fails to stop its stream (nokhwa unwraps that in `Drop`)
/// ends only this thread's work.
fn close(camera: Camera) {
    let _ = catch_unwind(AssertUnwindSafe(move || drop(camera)));
}

#[cfg(test)]
mod tests {
    use nokhwa::utils::Resolution;

    use super::*;

    fn mode(width: u32, height: u32, format: FrameFormat, fps: u32) -> CameraFormat {
        CameraFormat::new(Resolution::new(width, height), format, fps)
    }

    #[test]
    fn the_nearest_mode_is_chosen() {
        let modes = [
            mode(1920, 1080, FrameFormat::MJPEG, 30),
            mode(640, 480, FrameFormat::MJPEG, 30),
            mode(640, 480, FrameFormat::YUYV, 30),
            mode(640, 480, FrameFormat::YUYV, 15),
            mode(640, 480, FrameFormat::GRAY, 60),
            mode(1280, 720, FrameFormat::YUYV, 10),
        ];
        let want = WebcamConfig::default();
        assert_eq!(
            choose_format(&modes, &want),
            Some(mode(640, 480, FrameFormat::YUYV, 30))
        );
        // A faster mode over a slower one; a slower one only when nothing is as fast.
        let want_60 = WebcamConfig { fps: 60, ..want };
        assert_eq!(
            choose_format(&modes, &want_60),
            Some(mode(640, 480, FrameFormat::YUYV, 30))
        );
        let want_720 = WebcamConfig {
            width: 1280,
            height: 720,
            ..want
        };
        assert_eq!(
            choose_format(&modes, &want_720),
            Some(mode(1280, 720, FrameFormat::YUYV, 10))
        );
        // A resolution the camera lacks: the nearest it has.
        let want_800 = WebcamConfig {
            width: 800,
            height: 600,
            ..want
        };
        assert_eq!(
            choose_format(&modes, &want_800),
            Some(mode(640, 480, FrameFormat::YUYV, 30))
        );
        assert_eq!(choose_format(&[], &want), None);
    }

    #[test]
    fn yuyv_and_mjpeg_frames_decode_to_rgb() {
        // Two pixels of YUYV: mid-grey.
        let yuyv = Buffer::new(
            Resolution::new(2, 1),
            &[128, 128, 128, 128],
            FrameFormat::YUYV,
        );
        let frame = decode(&yuyv).expect("a whole YUYV frame");
        assert_eq!((frame.width(), frame.height()), (2, 1));
        for x in 0..2 {
            assert!(frame.pixel(x, 0).iter().all(|c| c.abs_diff(128) <= 2));
        }
        let torn = Buffer::new(Resolution::new(4, 4), &[128; 10], FrameFormat::YUYV);
        assert!(decode(&torn).is_err());

        let mut jpeg = Vec::new();
        image::RgbImage::from_pixel(8, 8, image::Rgb([200, 30, 30]))
            .write_to(
                &mut std::io::Cursor::new(&mut jpeg),
                image::ImageFormat::Jpeg,
            )
            .expect("encode");
        let mjpeg = Buffer::new(Resolution::new(8, 8), &jpeg, FrameFormat::MJPEG);
        let frame = decode(&mjpeg).expect("a JPEG frame");
        assert_eq!((frame.width(), frame.height()), (8, 8));
        let [r, g, b] = frame.pixel(4, 4);
        assert!(r > 150 && g < 80 && b < 80, "{r} {g} {b}");
        let cut = Buffer::new(
            Resolution::new(8, 8),
            &jpeg[..jpeg.len() / 3],
            FrameFormat::MJPEG,
        );
        // A cut JPEG either fails or decodes to a frame of the right size, never panics.
        if let Ok(frame) = decode(&cut) {
            assert_eq!(frame.as_bytes().len(), 8 * 8 * 3);
        }
    }
}
