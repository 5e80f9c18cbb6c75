//! The region of interest: a rotated rectangle in the image that the landmark network looks at.
//!
//! MediaPipe's `NormalizedRect`, built as its `AlignmentPointsRectsCalculator` and
//! `RectTransformationCalculator` build it (`pose_detection_to_roi.pbtxt`,
//! `pose_landmarks_to_roi.pbtxt`): centred on the hips, as large as twice the distance from the
//! hips to the point the network puts on the circle around the whole body, turned so that the
//! body stands upright in it, then made square and 25 % larger.

use glam::Vec2;

/// A rotated rectangle in pixels (`x` right, `y` down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// The centre, px.
    pub center: Vec2,
    /// Width and height before rotation, px.
    pub size: Vec2,
    /// Rotation, radians, clockwise on screen (`y` down), in `[-π, π)`.
    pub rotation: f32,
}

/// How much larger than the body circle the landmark network's region is
/// (`RectTransformationCalculator`'s `scale_x`, `scale_y`).
pub const REGION_SCALE: f32 = 1.25;

impl Region {
    /// The whole frame, unrotated.
    pub fn whole_frame(width: u32, height: u32) -> Region {
        let size = Vec2::new(width as f32, height as f32);
        Region {
            center: size * 0.5,
            size,
            rotation: 0.0,
        }
    }

    /// The body circle from two alignment points: `center` (the hips) and `scale` (a point on the
    /// circle around the body, straight above the hips when the body is upright). Square, as wide
    /// as the circle, turned so that `center → scale` points up.
    pub fn from_alignment_points(center: Vec2, scale: Vec2) -> Region {
        let size = 2.0 * center.distance(scale);
        let target = std::f32::consts::FRAC_PI_2;
        let rotation = target - (-(scale.y - center.y)).atan2(scale.x - center.x);
        Region {
            center,
            size: Vec2::splat(size),
            rotation: normalize_radians(rotation),
        }
    }

    /// The landmark network's region around a body circle: square on its longer side, then
    /// [`REGION_SCALE`] times larger.
    pub fn for_landmarks(self) -> Region {
        let long = self.size.x.max(self.size.y);
        Region {
            size: Vec2::splat(long * REGION_SCALE),
            ..self
        }
    }

    /// Grows the shorter side so that the region has the aspect ratio of a `width × height`
    /// tensor, and returns the letterbox padding `[left, top, right, bottom]` as fractions of the
    /// tensor (MediaPipe's `PadRoi`, `keep_aspect_ratio: true`).
    pub fn pad_to_aspect(&mut self, width: usize, height: usize) -> [f32; 4] {
        let tensor_aspect = height as f32 / width as f32;
        let aspect = self.size.y / self.size.x;
        if tensor_aspect > aspect {
            let vertical = (1.0 - aspect / tensor_aspect) / 2.0;
            self.size.y = self.size.x * tensor_aspect;
            [0.0, vertical, 0.0, vertical]
        } else {
            let horizontal = (1.0 - tensor_aspect / aspect) / 2.0;
            self.size.x = self.size.y / tensor_aspect;
            [horizontal, 0.0, horizontal, 0.0]
        }
    }

    /// The image point at `(u, v)` of the region, each in `[0, 1]` across it (`(0, 0)` its top
    /// left corner before rotation).
    pub fn point(&self, u: f32, v: f32) -> Vec2 {
        let offset = Vec2::new((u - 0.5) * self.size.x, (v - 0.5) * self.size.y);
        self.center + Vec2::from_angle(self.rotation).rotate(offset)
    }

    /// Whether any part of the region lies in a `width × height` frame.
    pub fn overlaps_frame(&self, width: u32, height: u32) -> bool {
        let corners =
            [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)].map(|(u, v)| self.point(u, v));
        let min = corners.iter().fold(Vec2::INFINITY, |a, &b| a.min(b));
        let max = corners.iter().fold(Vec2::NEG_INFINITY, |a, &b| a.max(b));
        min.x < width as f32 && min.y < height as f32 && max.x > 0.0 && max.y > 0.0
    }
}

/// An angle in `[-π, π)`.
pub fn normalize_radians(angle: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    angle - TAU * ((angle + PI) / TAU).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_upright_body_gives_an_unrotated_region() {
        let region =
            Region::from_alignment_points(Vec2::new(100.0, 200.0), Vec2::new(100.0, 150.0));
        assert!(region.rotation.abs() < 1e-6);
        assert_eq!(region.size, Vec2::splat(100.0));
        let landmarks = region.for_landmarks();
        assert_eq!(landmarks.size, Vec2::splat(125.0));
        // The top left corner is up and to the left of the hips.
        assert!(
            landmarks
                .point(0.0, 0.0)
                .abs_diff_eq(Vec2::new(37.5, 137.5), 1e-4)
        );
    }

    #[test]
    fn a_body_lying_to_the_right_turns_the_region_a_quarter() {
        // The scale point to the right of the hips: the body's up is the image's +x.
        let region = Region::from_alignment_points(Vec2::ZERO, Vec2::new(10.0, 0.0));
        assert!((region.rotation - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        // The region's top (v = 0) is then towards +x.
        assert!(
            region
                .point(0.5, 0.0)
                .abs_diff_eq(Vec2::new(10.0, 0.0), 1e-4)
        );
    }

    #[test]
    fn a_wide_frame_is_padded_top_and_bottom() {
        let mut region = Region::whole_frame(1280, 800);
        let padding = region.pad_to_aspect(224, 224);
        assert_eq!(region.size, Vec2::splat(1280.0));
        assert!((padding[1] - 0.1875).abs() < 1e-6 && padding[0] == 0.0);
    }

    #[test]
    fn angles_wrap_into_half_open_range() {
        use std::f32::consts::PI;
        assert!((normalize_radians(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-5);
        assert!((normalize_radians(-PI) + PI).abs() < 1e-6);
    }
}
