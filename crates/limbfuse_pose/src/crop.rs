//! Cutting a region out of a frame into a network's input tensor.
//!
//! As MediaPipe's CPU `ImageToTensorCalculator` does it: the region's corners map to the tensor's
//! corners, each tensor pixel samples the frame bilinearly at 1/32 px (OpenCV's `warpPerspective`
//! with `INTER_LINEAR`), the sample is rounded to 8 bits, then scaled into the network's range.

use crate::{Region, RgbFrame};

/// What a sample outside the frame reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    /// Black (the detector's letterbox).
    Zero,
    /// The nearest edge pixel (the landmark network's crop).
    Replicate,
}

/// A `width × height` NHWC tensor of the frame inside `region`, values mapped from `[0, 255]` to
/// `[min, max]`.
pub fn crop(
    frame: &RgbFrame,
    region: &Region,
    width: usize,
    height: usize,
    range: (f32, f32),
    border: Border,
) -> Vec<f32> {
    const SUBPIXELS: f32 = 32.0;
    let scale = (range.1 - range.0) / 255.0;
    let (frame_w, frame_h) = (frame.width() as i64, frame.height() as i64);
    let pixels = frame.as_bytes();
    let read = |x: i64, y: i64| -> [f32; 3] {
        let (x, y) = match border {
            Border::Zero if x < 0 || y < 0 || x >= frame_w || y >= frame_h => return [0.0; 3],
            Border::Zero => (x, y),
            Border::Replicate => (x.clamp(0, frame_w - 1), y.clamp(0, frame_h - 1)),
        };
        let at = ((y * frame_w + x) * 3) as usize;
        [
            pixels[at] as f32,
            pixels[at + 1] as f32,
            pixels[at + 2] as f32,
        ]
    };
    // The frame point of tensor pixel (i, j) is origin + i·step_x + j·step_y.
    let origin = region.point(0.0, 0.0);
    let step_x = (region.point(1.0, 0.0) - origin) / width as f32;
    let step_y = (region.point(0.0, 1.0) - origin) / height as f32;
    let mut tensor = Vec::with_capacity(width * height * 3);
    for j in 0..height {
        for i in 0..width {
            let at = origin + step_x * i as f32 + step_y * j as f32;
            let (qx, qy) = (
                (at.x * SUBPIXELS).round() as i64,
                (at.y * SUBPIXELS).round() as i64,
            );
            let (x0, y0) = (qx.div_euclid(32), qy.div_euclid(32));
            let (fx, fy) = (
                qx.rem_euclid(32) as f32 / SUBPIXELS,
                qy.rem_euclid(32) as f32 / SUBPIXELS,
            );
            let (p00, p10, p01, p11) = (
                read(x0, y0),
                read(x0 + 1, y0),
                read(x0, y0 + 1),
                read(x0 + 1, y0 + 1),
            );
            for c in 0..3 {
                let top = p00[c] + (p10[c] - p00[c]) * fx;
                let bottom = p01[c] + (p11[c] - p01[c]) * fx;
                let value = (top + (bottom - top) * fy).round().clamp(0.0, 255.0);
                tensor.push(value * scale + range.0);
            }
        }
    }
    tensor
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_whole_frame_at_its_own_size_is_the_frame() {
        let rgb: Vec<u8> = (0..4 * 3 * 3).map(|v| v as u8 * 7).collect();
        let frame = RgbFrame::new(4, 3, rgb.clone()).expect("a 4×3 frame");
        let tensor = crop(
            &frame,
            &Region::whole_frame(4, 3),
            4,
            3,
            (0.0, 255.0),
            Border::Zero,
        );
        let expected: Vec<f32> = rgb.iter().map(|&v| v as f32).collect();
        assert_eq!(tensor, expected);
    }

    #[test]
    fn outside_the_frame_reads_black_or_the_edge() {
        let frame = RgbFrame::new(1, 1, vec![200, 100, 50]).expect("one pixel");
        let mut region = Region::whole_frame(1, 1);
        region.center.x += 5.0;
        let black = crop(&frame, &region, 1, 1, (-1.0, 1.0), Border::Zero);
        assert_eq!(black, vec![-1.0; 3]);
        let edge = crop(&frame, &region, 1, 1, (0.0, 255.0), Border::Replicate);
        assert_eq!(edge, vec![200.0, 100.0, 50.0]);
    }
}
