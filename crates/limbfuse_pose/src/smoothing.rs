//! Temporal smoothing of the landmarks: MediaPipe's `PoseLandmarkFiltering`
//! (`pose_landmark_filtering.pbtxt`).
//!
//! Each coordinate has a One Euro filter (Casiez et al. 2012) as MediaPipe writes it: the speed is
//! measured relative to the body's size on screen (so a near and a far person smooth alike), and
//! visibility is low-passed. The alignment landmarks that place the next frame's region are
//! smoothed harder still.

use glam::{Vec2, Vec3};

use crate::{ImageLandmark, LandmarkId, Region};

/// The filters' rate before two frames have given one, Hz.
const INITIAL_RATE_HZ: f64 = 30.0;

/// A first-order low-pass filter; its first value passes unchanged.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LowPass {
    last: Option<f64>,
}

impl LowPass {
    fn update(&mut self, value: f64, alpha: f64) -> f64 {
        let filtered = match self.last {
            Some(last) => alpha * value + (1.0 - alpha) * last,
            None => value,
        };
        self.last = Some(filtered);
        filtered
    }
}

/// One Euro filter settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroSettings {
    /// The cut-off at rest, Hz.
    pub min_cutoff: f64,
    /// How much the cut-off rises with speed.
    pub beta: f64,
    /// The cut-off of the speed estimate, Hz.
    pub derivative_cutoff: f64,
}

/// The body landmarks' filter in the frame (`min_cutoff 0.05, beta 80`).
pub const IMAGE_SMOOTHING: OneEuroSettings = OneEuroSettings {
    min_cutoff: 0.05,
    beta: 80.0,
    derivative_cutoff: 1.0,
};
/// The world landmarks' filter (`min_cutoff 0.1, beta 40`, no scaling by the body's size).
pub const WORLD_SMOOTHING: OneEuroSettings = OneEuroSettings {
    min_cutoff: 0.1,
    beta: 40.0,
    derivative_cutoff: 1.0,
};
/// The alignment landmarks' filter (`min_cutoff 0.01, beta 10`).
pub const ALIGNMENT_SMOOTHING: OneEuroSettings = OneEuroSettings {
    min_cutoff: 0.01,
    beta: 10.0,
    derivative_cutoff: 1.0,
};
/// Visibility's low-pass weight of a new value.
const VISIBILITY_ALPHA: f64 = 0.1;

/// MediaPipe's One Euro filter on one value (`mediapipe/util/filtering/one_euro_filter.cc`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct OneEuro {
    rate_hz: f64,
    last_time: Option<f64>,
    last_raw: Option<f64>,
    value: LowPass,
    speed: LowPass,
}

impl Default for OneEuro {
    fn default() -> OneEuro {
        OneEuro {
            rate_hz: INITIAL_RATE_HZ,
            last_time: None,
            last_raw: None,
            value: LowPass::default(),
            speed: LowPass::default(),
        }
    }
}

impl OneEuro {
    /// Filters `value` at `time`, s; `value_scale` turns its speed into body sizes a second.
    fn update(
        &mut self,
        settings: &OneEuroSettings,
        time: f64,
        value_scale: f64,
        value: f64,
    ) -> f64 {
        if let Some(last) = self.last_time {
            if time <= last {
                // A repeated or earlier frame: passed through, as MediaPipe does.
                return value;
            }
            self.rate_hz = 1.0 / (time - last);
        }
        self.last_time = Some(time);
        let speed = match self.last_raw {
            Some(last) => (value - last) * value_scale * self.rate_hz,
            None => 0.0,
        };
        self.last_raw = Some(value);
        let speed = self
            .speed
            .update(speed, self.alpha(settings.derivative_cutoff));
        let cutoff = settings.min_cutoff + settings.beta * speed.abs();
        self.value.update(value, self.alpha(cutoff))
    }

    fn alpha(&self, cutoff: f64) -> f64 {
        let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
        1.0 / (1.0 + tau * self.rate_hz)
    }
}

/// Filters for a set of points: three coordinates and a visibility each.
#[derive(Debug, Clone, PartialEq)]
struct PointFilters {
    settings: OneEuroSettings,
    coordinates: Vec<[OneEuro; 3]>,
    visibility: Vec<LowPass>,
}

impl PointFilters {
    fn new(settings: OneEuroSettings, count: usize) -> PointFilters {
        PointFilters {
            settings,
            coordinates: vec![[OneEuro::default(); 3]; count],
            visibility: vec![LowPass::default(); count],
        }
    }

    fn point(&mut self, index: usize, time: f64, value_scale: f64, point: Vec3) -> Vec3 {
        let filters = &mut self.coordinates[index];
        let settings = self.settings;
        let mut out = [0.0; 3];
        for (axis, filter) in filters.iter_mut().enumerate() {
            out[axis] = filter.update(&settings, time, value_scale, point[axis] as f64) as f32;
        }
        Vec3::from_array(out)
    }

    fn visibility(&mut self, index: usize, visibility: f32) -> f32 {
        self.visibility[index].update(visibility as f64, VISIBILITY_ALPHA) as f32
    }
}

/// The smoothing of one tracked person, reset whenever the person is lost.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkSmoothing {
    image: PointFilters,
    world: PointFilters,
    alignment: PointFilters,
}

impl Default for LandmarkSmoothing {
    fn default() -> LandmarkSmoothing {
        LandmarkSmoothing {
            image: PointFilters::new(IMAGE_SMOOTHING, LandmarkId::COUNT),
            world: PointFilters::new(WORLD_SMOOTHING, LandmarkId::COUNT),
            alignment: PointFilters::new(ALIGNMENT_SMOOTHING, 2),
        }
    }
}

impl LandmarkSmoothing {
    /// Forgets the person: the next frame passes unsmoothed.
    pub fn reset(&mut self) {
        *self = LandmarkSmoothing::default();
    }

    /// Smooths the body landmarks (frame and world) of the frame at `time`, s, in place, and
    /// returns its smoothed alignment landmarks: the next frame's region. `alignment` are this
    /// frame's raw alignment landmarks: the body's size on screen scales the speed.
    pub fn smooth(
        &mut self,
        time: f64,
        alignment: [Vec2; 2],
        image: &mut [ImageLandmark; LandmarkId::COUNT],
        world: &mut [Vec3; LandmarkId::COUNT],
    ) -> [Vec2; 2] {
        let scale = 1.0 / body_size(alignment).max(1e-3) as f64;
        for (index, landmark) in image.iter_mut().enumerate() {
            let point = landmark.position.extend(landmark.depth);
            let smoothed = self.image.point(index, time, scale, point);
            landmark.position = smoothed.truncate();
            landmark.depth = smoothed.z;
            landmark.visibility = self.image.visibility(index, landmark.visibility);
        }
        for (index, point) in world.iter_mut().enumerate() {
            *point = self.world.point(index, time, 1.0, *point);
        }
        let mut smoothed = alignment;
        for (index, point) in smoothed.iter_mut().enumerate() {
            *point = self
                .alignment
                .point(index, time, scale, point.extend(0.0))
                .truncate();
        }
        smoothed
    }
}

/// The body's size on screen, px: the mean side of the body circle's region (MediaPipe's
/// `GetObjectScale` of the region from the alignment landmarks).
fn body_size(alignment: [Vec2; 2]) -> f32 {
    let region = Region::from_alignment_points(alignment[0], alignment[1]);
    (region.size.x + region.size.y) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_value_stays_and_a_jump_is_followed_partly() {
        let mut filter = OneEuro::default();
        assert_eq!(filter.update(&IMAGE_SMOOTHING, 0.0, 0.01, 5.0), 5.0);
        let still = filter.update(&IMAGE_SMOOTHING, 1.0 / 30.0, 0.01, 5.0);
        assert!((still - 5.0).abs() < 1e-12, "{still}");
        let jumped = filter.update(&IMAGE_SMOOTHING, 2.0 / 30.0, 0.01, 6.0);
        assert!(jumped > 5.0 && jumped < 6.0, "{jumped}");
    }

    #[test]
    fn a_repeated_timestamp_passes_the_value() {
        let mut filter = OneEuro::default();
        filter.update(&IMAGE_SMOOTHING, 1.0, 0.01, 5.0);
        assert_eq!(filter.update(&IMAGE_SMOOTHING, 1.0, 0.01, 9.0), 9.0);
    }
}
