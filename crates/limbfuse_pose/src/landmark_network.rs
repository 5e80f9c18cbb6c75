//! The landmark network on a region: MediaPipe's `PoseLandmarkByRoiCpu`
//! (`pose_landmark_by_roi_cpu.pbtxt`, `tensors_to_pose_landmarks_and_segmentation.pbtxt`,
//! `pose_landmarks_and_segmentation_inverse_projection.pbtxt`).
//!
//! The region is cut to 256 × 256 in `[0, 1]`; the network gives 39 landmarks (33 of the body,
//! then two that align the next frame's region, then four unused), a presence score, a heatmap
//! per landmark that refines each position, and world landmarks in metres. Positions go back
//! through the region into the frame.

use glam::{Vec2, Vec3};

use crate::crop::{Border, crop};
use crate::detector::sigmoid;
use crate::model::Network;
use crate::{ImageLandmark, LandmarkId, PoseError, Region, RgbFrame};

/// The landmark network's input side, px.
pub const LANDMARK_SIZE: usize = 256;
/// Landmarks the network gives (33 body, 2 alignment, 4 unused).
const ALL_LANDMARKS: usize = 39;
/// The heatmaps' side.
const HEATMAP_SIZE: usize = 64;
/// The window a heatmap refines a landmark over (`kernel_size`).
const HEATMAP_KERNEL: usize = 7;
/// A heatmap refines its landmark only where its peak is at least this confident.
const HEATMAP_MIN_CONFIDENCE: f32 = 0.5;
/// A region whose presence score is below this holds no person (`ThresholdingCalculator`).
pub const MIN_PRESENCE: f32 = 0.5;

/// What the landmark network found in one region, in frame pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionLandmarks {
    /// How sure the network is that a person fills the region, `[0, 1]`.
    pub presence: f32,
    /// The 33 body landmarks.
    pub image: [ImageLandmark; LandmarkId::COUNT],
    /// The two alignment landmarks (the hips' centre, a point on the body circle), px.
    pub alignment: [Vec2; 2],
    /// The 33 body landmarks in metres about the hips, turned upright with the frame.
    pub world: [Vec3; LandmarkId::COUNT],
}

/// The landmark network, loaded.
#[derive(Debug, Clone)]
pub struct LandmarkNetwork {
    network: Network,
}

impl LandmarkNetwork {
    /// The landmark network from its loaded network (input `[1, 256, 256, 3]`).
    pub fn new(network: Network) -> LandmarkNetwork {
        LandmarkNetwork { network }
    }

    /// Runs the network on `region` of the frame (a landmark region: see
    /// [`Region::for_landmarks`]).
    pub fn run(&self, frame: &RgbFrame, region: &Region) -> Result<RegionLandmarks, PoseError> {
        let mut region = *region;
        let padding = region.pad_to_aspect(LANDMARK_SIZE, LANDMARK_SIZE);
        let input = crop(
            frame,
            &region,
            LANDMARK_SIZE,
            LANDMARK_SIZE,
            (0.0, 1.0),
            Border::Replicate,
        );
        let outputs = self.network.run(input)?;
        let [landmarks, flag, _segmentation, heatmaps, world] = outputs.slices([
            ALL_LANDMARKS * 5,
            1,
            LANDMARK_SIZE * LANDMARK_SIZE,
            HEATMAP_SIZE * HEATMAP_SIZE * ALL_LANDMARKS,
            ALL_LANDMARKS * 3,
        ])?;
        Ok(decode(
            landmarks, flag[0], heatmaps, world, &region, padding,
        ))
    }
}

/// The network's outputs to frame landmarks.
fn decode(
    raw: &[f32],
    presence: f32,
    heatmaps: &[f32],
    raw_world: &[f32],
    region: &Region,
    padding: [f32; 4],
) -> RegionLandmarks {
    let size = LANDMARK_SIZE as f32;
    // In [0, 1] of the crop (`TensorsToLandmarksCalculator`), refined by the heatmaps.
    let mut crop_points = [Vec3::ZERO; ALL_LANDMARKS];
    for (index, point) in crop_points.iter_mut().enumerate() {
        let values = &raw[index * 5..index * 5 + 3];
        *point = Vec3::new(values[0], values[1], values[2]) / size;
        if let Some(refined) = refine_from_heatmap(heatmaps, index, point.truncate()) {
            point.x = refined.x;
            point.y = refined.y;
        }
    }
    // Out of the letterbox, then through the region (`LandmarkLetterboxRemovalCalculator`,
    // `LandmarkProjectionCalculator`); depth scales as x.
    let kept = Vec2::new(1.0 - padding[0] - padding[2], 1.0 - padding[1] - padding[3]);
    let to_frame = |p: Vec3| -> (Vec2, f32) {
        let unboxed = (p.truncate() - Vec2::new(padding[0], padding[1])) / kept;
        (
            region.point(unboxed.x, unboxed.y),
            p.z / kept.x * region.size.x,
        )
    };
    let image = std::array::from_fn(|index| {
        let (position, depth) = to_frame(crop_points[index]);
        ImageLandmark {
            position,
            depth,
            visibility: sigmoid(raw[index * 5 + 3]),
            presence: sigmoid(raw[index * 5 + 4]),
        }
    });
    let alignment = [to_frame(crop_points[33]).0, to_frame(crop_points[34]).0];
    // World landmarks turn with the region (`WorldLandmarkProjectionCalculator`).
    let turn = Vec2::from_angle(region.rotation);
    let world = std::array::from_fn(|index| {
        let p = Vec3::from_slice(&raw_world[index * 3..index * 3 + 3]);
        turn.rotate(p.truncate()).extend(p.z)
    });
    RegionLandmarks {
        presence,
        image,
        alignment,
        world,
    }
}

/// The heatmap's confidence-weighted centre around a landmark, in `[0, 1]` of the crop
/// (`RefineLandmarksFromHeatmapCalculator`, sigmoid confidences, a 7 × 7 window cut at the
/// heatmap's edges); `None` outside the heatmap or where its peak is below
/// [`HEATMAP_MIN_CONFIDENCE`].
fn refine_from_heatmap(heatmaps: &[f32], landmark: usize, at: Vec2) -> Option<Vec2> {
    let side = HEATMAP_SIZE as i64;
    let (col, row) = ((at.x * side as f32) as i64, (at.y * side as f32) as i64);
    if !(0..side).contains(&col) || !(0..side).contains(&row) {
        return None;
    }
    let reach = (HEATMAP_KERNEL as i64 - 1) / 2;
    let (mut sum, mut peak, mut weighted) = (0.0_f32, 0.0_f32, Vec2::ZERO);
    for r in (row - reach).max(0)..(row + reach + 1).min(side) {
        for c in (col - reach).max(0)..(col + reach + 1).min(side) {
            let at = ((r * side + c) as usize) * ALL_LANDMARKS + landmark;
            let confidence = sigmoid(heatmaps[at]);
            sum += confidence;
            peak = peak.max(confidence);
            weighted += Vec2::new(c as f32, r as f32) * confidence;
        }
    }
    (peak >= HEATMAP_MIN_CONFIDENCE && sum > 0.0).then(|| weighted / side as f32 / sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heatmap_peak_pulls_the_landmark_to_it() {
        let mut heatmaps = vec![-10.0; HEATMAP_SIZE * HEATMAP_SIZE * ALL_LANDMARKS];
        let (landmark, row, col) = (5, 20, 30);
        heatmaps[(row * HEATMAP_SIZE + col) * ALL_LANDMARKS + landmark] = 10.0;
        let near = Vec2::new(32.0 / 64.0, 21.0 / 64.0);
        let refined = refine_from_heatmap(&heatmaps, landmark, near).expect("refined");
        assert!(refined.abs_diff_eq(Vec2::new(30.0 / 64.0, 20.0 / 64.0), 1e-3));
        // Another landmark's channel is cold: left as it was.
        assert!(refine_from_heatmap(&heatmaps, landmark + 1, near).is_none());
        assert!(refine_from_heatmap(&heatmaps, landmark, Vec2::new(1.2, 0.5)).is_none());
    }
}
