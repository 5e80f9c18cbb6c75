//! A webcam as limbfuse's camera: MediaPipe's BlazePose GHUM 3D in pure Rust.
//!
//! An RGB frame and its timestamp in, BlazePose's 33 landmarks out (frame position, visibility,
//! presence, metres about the hips), through MediaPipe's whole pipeline, stage by stage as its
//! graphs define it (the copies in `assets/pose/graphs/`):
//!
//! 1. [`detector`]: a person detector on the letterboxed frame, run only when no one is
//!    tracked;
//! 2. [`region`]: the region the landmark network looks at, from the detection or from the
//!    previous frame's landmarks;
//! 3. [`landmark_network`]: the landmark network on that region, refined by its heatmaps and
//!    projected back into the frame;
//! 4. [`smoothing`]: One Euro filters frame to frame.
//!
//! [`PoseTracker`] runs them in order. The networks are ONNX files converted from Google's TFLite
//! models (Apache-2.0; `tools/pose-models` rebuilds them) and run by `tract`, one thread, nothing
//! fetched at run time.

#![warn(missing_docs)]

pub mod crop;
pub mod detector;
mod error;
mod frame;
mod landmark;
pub mod landmark_network;
pub mod lift;
pub mod model;
pub mod region;
pub mod smoothing;
pub mod stream;
mod tracker;
#[cfg(feature = "webcam")]
pub mod webcam;

pub use error::PoseError;
pub use frame::RgbFrame;
pub use landmark::{ImageLandmark, LandmarkId, PoseLandmarks};
pub use model::{LandmarkModel, default_model_dir};
pub use region::Region;
pub use tracker::{FrameOutcome, Mode, PoseTracker, TrackedFrame};
