//! An RGB frame: what a webcam, an image file or a render gives the pose source.

use std::path::Path;

use crate::PoseError;

/// An 8-bit RGB image, rows top to bottom, three bytes a pixel, no padding.
///
/// ```
/// use limbfuse_pose::RgbFrame;
///
/// let frame = RgbFrame::new(2, 1, vec![255, 0, 0, 0, 0, 255]).expect("6 bytes for 2×1");
/// assert_eq!(frame.pixel(1, 0), [0, 0, 255]);
/// assert!(RgbFrame::new(2, 2, vec![0; 6]).is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbFrame {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl RgbFrame {
    /// A frame from its pixels; refuses a buffer that is not `width × height × 3` bytes.
    pub fn new(width: u32, height: u32, rgb: Vec<u8>) -> Result<RgbFrame, PoseError> {
        if rgb.len() != width as usize * height as usize * 3 {
            return Err(PoseError::FrameSize {
                width,
                height,
                bytes: rgb.len(),
            });
        }
        Ok(RgbFrame { width, height, rgb })
    }

    /// Reads a PNG or JPEG file (any colour type; alpha is dropped).
    pub fn open(path: impl AsRef<Path>) -> Result<RgbFrame, PoseError> {
        let path = path.as_ref();
        let image = image::open(path).map_err(|source| PoseError::Image {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(RgbFrame::from(image.into_rgb8()))
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixels, RGB, row-major.
    pub fn as_bytes(&self) -> &[u8] {
        &self.rgb
    }

    /// The pixel at column `x`, row `y` (panics outside the frame, like slice indexing).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let at = (y as usize * self.width as usize + x as usize) * 3;
        [self.rgb[at], self.rgb[at + 1], self.rgb[at + 2]]
    }

    /// The frame flipped left to right: what a mirrored webcam preview shows.
    pub fn mirrored(&self) -> RgbFrame {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut rgb = Vec::with_capacity(self.rgb.len());
        for row in self.rgb.chunks_exact(w * 3).take(h) {
            for pixel in row.chunks_exact(3).rev() {
                rgb.extend_from_slice(pixel);
            }
        }
        RgbFrame {
            width: self.width,
            height: self.height,
            rgb,
        }
    }
}

impl From<image::RgbImage> for RgbFrame {
    fn from(image: image::RgbImage) -> RgbFrame {
        RgbFrame {
            width: image.width(),
            height: image.height(),
            rgb: image.into_raw(),
        }
    }
}
