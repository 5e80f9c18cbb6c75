//! What can go wrong between a model file or an image and a pose.

use std::error::Error;
use std::fmt;
use std::path::PathBuf;

/// An error of the pose source: a model that cannot be loaded or run, or an image that cannot be
/// read. Each names the file it is about.
#[derive(Debug)]
#[non_exhaustive]
pub enum PoseError {
    /// A model file could not be read or is not a model this crate can run.
    Model {
        /// The model file.
        path: PathBuf,
        /// What the inference runtime said.
        source: Box<dyn Error + Send + Sync>,
    },
    /// A model ran but failed, or gave outputs of the wrong shape.
    Inference {
        /// Which model: `"pose_detection"` or `"pose_landmark"`.
        model: &'static str,
        /// What the inference runtime said.
        source: Box<dyn Error + Send + Sync>,
    },
    /// An image file could not be read or decoded.
    Image {
        /// The image file.
        path: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
    /// A frame whose pixel buffer does not match its size.
    FrameSize {
        /// The frame's width, px.
        width: u32,
        /// The frame's height, px.
        height: u32,
        /// The buffer's length, bytes (`width × height × 3` expected).
        bytes: usize,
    },
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoseError::Model { path, source } => {
                write!(f, "cannot load the pose model {}: {source}", path.display())
            }
            PoseError::Inference { model, source } => {
                write!(f, "the {model} model failed: {source}")
            }
            PoseError::Image { path, source } => {
                write!(f, "cannot read the image {}: {source}", path.display())
            }
            PoseError::FrameSize {
                width,
                height,
                bytes,
            } => write!(
                f,
                "a {width}×{height} RGB frame needs {} bytes, this one has {bytes}",
                *width as usize * *height as usize * 3
            ),
        }
    }
}

impl Error for PoseError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            PoseError::Model { source, .. } | PoseError::Inference { source, .. } => {
                Some(source.as_ref())
            }
            PoseError::Image { source, .. } => Some(source),
            PoseError::FrameSize { .. } => None,
        }
    }
}
