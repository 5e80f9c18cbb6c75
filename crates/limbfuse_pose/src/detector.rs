//! The person detector: MediaPipe's `PoseDetectionCpu` (`pose_detection_cpu.pbtxt`).
//!
//! The frame is letterboxed into 224 × 224 in `[-1, 1]`; the network scores 2254 SSD anchors and
//! regresses a box and four keypoints for each; scores above 0.5 are merged by weighted
//! non-maximum suppression, and the best detection's first two keypoints (the hips and a point on
//! the circle around the body) place the landmark network's region.

use glam::Vec2;

use crate::crop::{Border, crop};
use crate::model::Network;
use crate::{PoseError, Region, RgbFrame};

/// The detector's input side, px.
pub const DETECTOR_SIZE: usize = 224;
/// Anchors the network scores (`num_boxes`).
pub const ANCHORS: usize = 2254;
/// Values per anchor: a box (centre, size) and four keypoints (`num_coords`).
const COORDS: usize = 12;
/// A detection's least score (`min_score_thresh`).
pub const MIN_SCORE: f32 = 0.5;
/// Boxes overlapping more than this are one person (`min_suppression_threshold`, IoU).
const SUPPRESSION_IOU: f32 = 0.3;

/// One person found in a frame, in frame pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The detector's confidence, `[0, 1]`.
    pub score: f32,
    /// The box's top left corner, px.
    pub min: Vec2,
    /// The box's bottom right corner, px.
    pub max: Vec2,
    /// The network's keypoints, px: the hips' centre, a point on the circle around the whole
    /// body, the shoulders' centre, a point on the circle around the upper body.
    pub keypoints: [Vec2; 4],
}

impl Detection {
    /// The region of the body circle (before the landmark network's enlargement).
    pub fn body_region(&self) -> Region {
        Region::from_alignment_points(self.keypoints[0], self.keypoints[1])
    }
}

/// The anchor centres, in `[0, 1]` of the tensor (`SsdAnchorsCalculator` with
/// `fixed_anchor_size`: every anchor is 1 × 1).
///
/// Five layers at strides 8, 16, 32, 32, 32; layers of one stride share a grid, two anchors a
/// layer per cell (the aspect ratio 1 and the interpolated scale).
pub fn anchors() -> Vec<Vec2> {
    const STRIDES: [usize; 5] = [8, 16, 32, 32, 32];
    let mut anchors = Vec::with_capacity(ANCHORS);
    let mut layer = 0;
    while layer < STRIDES.len() {
        let stride = STRIDES[layer];
        let same = STRIDES[layer..]
            .iter()
            .take_while(|&&s| s == stride)
            .count();
        let cells = DETECTOR_SIZE.div_ceil(stride);
        for y in 0..cells {
            for x in 0..cells {
                let center = Vec2::new(
                    (x as f32 + 0.5) / cells as f32,
                    (y as f32 + 0.5) / cells as f32,
                );
                anchors.extend(std::iter::repeat_n(center, 2 * same));
            }
        }
        layer += same;
    }
    anchors
}

/// The person detector, loaded.
#[derive(Debug, Clone)]
pub struct PoseDetector {
    network: Network,
    anchors: Vec<Vec2>,
}

impl PoseDetector {
    /// The detector from its loaded network (input `[1, 224, 224, 3]`).
    pub fn new(network: Network) -> PoseDetector {
        PoseDetector {
            network,
            anchors: anchors(),
        }
    }

    /// The most confident person in the frame, if any scores above [`MIN_SCORE`].
    pub fn detect(&self, frame: &RgbFrame) -> Result<Option<Detection>, PoseError> {
        let mut region = Region::whole_frame(frame.width(), frame.height());
        let padding = region.pad_to_aspect(DETECTOR_SIZE, DETECTOR_SIZE);
        let input = crop(
            frame,
            &region,
            DETECTOR_SIZE,
            DETECTOR_SIZE,
            (-1.0, 1.0),
            Border::Zero,
        );
        let outputs = self.network.run(input)?;
        let [boxes, scores] = outputs.slices([ANCHORS * COORDS, ANCHORS])?;
        let candidates = self.decode(boxes, scores);
        let Some(best) = weighted_best(candidates) else {
            return Ok(None);
        };
        Ok(Some(remove_letterbox(best, padding, frame)))
    }

    /// Boxes and keypoints in `[0, 1]` of the tensor for every anchor scoring above the least.
    fn decode(&self, boxes: &[f32], scores: &[f32]) -> Vec<Detection> {
        let size = DETECTOR_SIZE as f32;
        let mut detections = Vec::new();
        for (index, anchor) in self.anchors.iter().enumerate() {
            let score = sigmoid(scores[index].clamp(-100.0, 100.0));
            if score < MIN_SCORE {
                continue;
            }
            let raw = &boxes[index * COORDS..(index + 1) * COORDS];
            let center = Vec2::new(raw[0], raw[1]) / size + *anchor;
            let half = Vec2::new(raw[2], raw[3]) / size / 2.0;
            let keypoint = |k: usize| Vec2::new(raw[4 + 2 * k], raw[5 + 2 * k]) / size + *anchor;
            detections.push(Detection {
                score,
                min: center - half,
                max: center + half,
                keypoints: [keypoint(0), keypoint(1), keypoint(2), keypoint(3)],
            });
        }
        detections
    }
}

/// The logistic function.
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The first detection of MediaPipe's weighted non-maximum suppression: the score-weighted mean of
/// every box overlapping the best one by more than [`SUPPRESSION_IOU`], with the best one's score.
fn weighted_best(mut detections: Vec<Detection>) -> Option<Detection> {
    detections.sort_by(|a, b| b.score.total_cmp(&a.score));
    let best = *detections.first()?;
    let mut total = 0.0;
    let mut merged = Detection {
        score: best.score,
        min: Vec2::ZERO,
        max: Vec2::ZERO,
        keypoints: [Vec2::ZERO; 4],
    };
    for candidate in detections
        .iter()
        .filter(|d| intersection_over_union(d, &best) > SUPPRESSION_IOU)
    {
        total += candidate.score;
        merged.min += candidate.min * candidate.score;
        merged.max += candidate.max * candidate.score;
        for (sum, keypoint) in merged.keypoints.iter_mut().zip(candidate.keypoints) {
            *sum += keypoint * candidate.score;
        }
    }
    merged.min /= total;
    merged.max /= total;
    for keypoint in &mut merged.keypoints {
        *keypoint /= total;
    }
    Some(merged)
}

fn intersection_over_union(a: &Detection, b: &Detection) -> f32 {
    let overlap = (a.max.min(b.max) - a.min.max(b.min)).max(Vec2::ZERO);
    let intersection = overlap.x * overlap.y;
    let area = |d: &Detection| (d.max - d.min).x * (d.max - d.min).y;
    let union = area(a) + area(b) - intersection;
    if union > 0.0 {
        intersection / union
    } else {
        0.0
    }
}

/// From `[0, 1]` of the letterboxed tensor to frame pixels (`DetectionLetterboxRemovalCalculator`).
fn remove_letterbox(detection: Detection, padding: [f32; 4], frame: &RgbFrame) -> Detection {
    let offset = Vec2::new(padding[0], padding[1]);
    let scale = Vec2::new(1.0 - padding[0] - padding[2], 1.0 - padding[1] - padding[3]);
    let frame_size = Vec2::new(frame.width() as f32, frame.height() as f32);
    let to_frame = |p: Vec2| (p - offset) / scale * frame_size;
    Detection {
        score: detection.score,
        min: to_frame(detection.min),
        max: to_frame(detection.max),
        keypoints: detection.keypoints.map(to_frame),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_anchor_grid_has_mediapipes_count_and_order() {
        let anchors = anchors();
        assert_eq!(anchors.len(), ANCHORS);
        // Stride 8: 28 × 28 cells, two anchors each, row by row.
        assert_eq!(anchors[0], Vec2::splat(0.5 / 28.0));
        assert_eq!(anchors[1], anchors[0]);
        assert_eq!(anchors[2], Vec2::new(1.5 / 28.0, 0.5 / 28.0));
        // The three stride-32 layers share a 7 × 7 grid, six anchors a cell.
        assert_eq!(anchors[ANCHORS - 6], Vec2::splat(6.5 / 7.0));
        assert_eq!(anchors[ANCHORS - 7], Vec2::new(5.5 / 7.0, 6.5 / 7.0));
    }

    #[test]
    fn overlapping_boxes_merge_by_score() {
        let boxed = |score: f32, x: f32| Detection {
            score,
            min: Vec2::new(x, 0.0),
            max: Vec2::new(x + 1.0, 1.0),
            keypoints: [Vec2::new(x, 0.5); 4],
        };
        let merged = weighted_best(vec![boxed(0.6, 0.1), boxed(0.9, 0.0), boxed(0.8, 5.0)])
            .expect("a detection");
        assert_eq!(merged.score, 0.9);
        assert!((merged.min.x - 0.04).abs() < 1e-6, "{merged:?}");
        assert!(weighted_best(Vec::new()).is_none());
    }
}
