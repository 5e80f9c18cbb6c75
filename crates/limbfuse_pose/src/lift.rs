//! From landmarks in a frame to a skeleton in camera space: metres, limbfuse's axes.
//!
//! A webcam sees the image plane well and depth badly. The landmark network's world landmarks
//! give the body's 3D shape in metres about the hips; the hips' place in camera space is the
//! translation that best projects that shape onto the frame landmarks through the camera's
//! intrinsics (a linear least-squares fit, weighted by visibility). Each joint is then put on the
//! ray through its frame landmark, at the depth the fitted shape gives it: the image plane stays
//! as the camera saw it, the depth is the model's. The body's size (and so its distance) comes
//! from the world landmarks, or, better, from the person's arm length measured once with a tape
//! ([`BodyScale`], [`Lifter::with_body_scale`]): the network guesses every body's size near an
//! average adult's, and a monocular camera has nothing else to tell a tall person far away from
//! a short one near.

use glam::{DMat3, DVec3, Vec2, Vec3};
use limbfuse::{Joint, JointId, SkeletonFrame, TrackingState};
use serde::{Deserialize, Serialize};

use crate::{LandmarkId, PoseLandmarks};

/// A pinhole camera: focal lengths and principal point, px, for frames of one size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Frame width and height, px.
    pub frame_size: [u32; 2],
    /// Focal lengths `[fx, fy]`, px.
    pub focal_px: [f32; 2],
    /// Principal point `[cx, cy]`, px.
    pub principal_px: [f32; 2],
}

impl CameraIntrinsics {
    /// A typical webcam's horizontal field of view, degrees (a Logitech C920's 70.4° at 16:9;
    /// laptop cameras are 60–80°).
    pub const TYPICAL_WEBCAM_HFOV_DEG: f32 = 70.0;

    /// A camera of horizontal field of view `hfov_deg`, square pixels, centred.
    ///
    /// ```
    /// use limbfuse_pose::lift::CameraIntrinsics;
    ///
    /// let camera = CameraIntrinsics::from_horizontal_fov(640, 480, 90.0);
    /// assert!((camera.focal_px[0] - 320.0).abs() < 1e-3);
    /// ```
    pub fn from_horizontal_fov(width: u32, height: u32, hfov_deg: f32) -> CameraIntrinsics {
        let focal = width as f32 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        CameraIntrinsics {
            frame_size: [width, height],
            focal_px: [focal, focal],
            principal_px: [width as f32 / 2.0, height as f32 / 2.0],
        }
    }

    /// A typical webcam ([`Self::TYPICAL_WEBCAM_HFOV_DEG`]) for frames of this size.
    pub fn typical_webcam(width: u32, height: u32) -> CameraIntrinsics {
        Self::from_horizontal_fov(width, height, Self::TYPICAL_WEBCAM_HFOV_DEG)
    }

    /// The same camera for frames of another size (a webcam that scales its output).
    pub fn scaled_to(&self, width: u32, height: u32) -> CameraIntrinsics {
        let sx = width as f32 / self.frame_size[0] as f32;
        let sy = height as f32 / self.frame_size[1] as f32;
        CameraIntrinsics {
            frame_size: [width, height],
            focal_px: [self.focal_px[0] * sx, self.focal_px[1] * sy],
            principal_px: [self.principal_px[0] * sx, self.principal_px[1] * sy],
        }
    }

    /// The camera-space point at `depth`, m, seen at `pixel`.
    pub fn unproject(&self, pixel: Vec2, depth: f32) -> Vec3 {
        let (a, b) = self.normalized(pixel);
        // Image right is the camera's −x (+x is to the sensor's left), image down its −y.
        Vec3::new(-a * depth, -b * depth, depth)
    }

    /// Where a camera-space point in front of the camera appears, px.
    pub fn project(&self, point: Vec3) -> Vec2 {
        Vec2::new(
            -point.x / point.z * self.focal_px[0] + self.principal_px[0],
            -point.y / point.z * self.focal_px[1] + self.principal_px[1],
        )
    }

    fn normalized(&self, pixel: Vec2) -> (f32, f32) {
        (
            (pixel.x - self.principal_px[0]) / self.focal_px[0],
            (pixel.y - self.principal_px[1]) / self.focal_px[1],
        )
    }
}

/// How uncertain a lifted joint is, m (one standard deviation): across the image and along the
/// camera's ray.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointUncertainty {
    /// Across the image plane, per axis.
    pub image_plane_m: f32,
    /// Along the ray from the camera.
    pub depth_m: f32,
}

/// A skeleton lifted from one frame's landmarks.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftedSkeleton {
    /// The skeleton in camera space; joints the network did not see are `NotTracked`.
    pub frame: SkeletonFrame,
    /// Each joint's uncertainty, in [`JointId`] order.
    pub uncertainty: [JointUncertainty; JointId::COUNT],
}

/// Landmark visibility at or above which a joint is `Tracked` (below it, in the frame, `Inferred`).
pub const TRACKED_VISIBILITY: f32 = 0.5;
/// Landmark presence below which a joint is `NotTracked`.
pub const MIN_PRESENCE: f32 = 0.5;

/// Lifts landmarks to camera space for one camera.
///
/// ```
/// use limbfuse_pose::lift::{CameraIntrinsics, Lifter};
///
/// let lifter = Lifter::new(CameraIntrinsics::typical_webcam(640, 480));
/// assert_eq!(lifter.body_scale(), 1.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lifter {
    camera: CameraIntrinsics,
    body_scale: f32,
    /// A landmark's error in the frame, px (one standard deviation).
    pub landmark_sd_px: f32,
    /// The world landmarks' error in depth relative to the hips, m.
    pub relative_depth_sd_m: f32,
    /// The fitted distance's error, as a fraction of the distance (the body's size is a guess).
    pub distance_sd_fraction: f32,
}

impl Lifter {
    /// A lifter for `camera`, taking the body's size from the world landmarks.
    pub fn new(camera: CameraIntrinsics) -> Lifter {
        Lifter {
            camera,
            body_scale: 1.0,
            landmark_sd_px: 4.0,
            relative_depth_sd_m: 0.08,
            distance_sd_fraction: 0.12,
        }
    }

    /// The same lifter with the world landmarks scaled by `scale` (a calibrated body's size over
    /// the network's guess of it; see [`Lifter::scale_from_arm_length`]).
    pub fn with_body_scale(self, scale: f32) -> Lifter {
        let body_scale = if scale.is_finite() && scale > 0.2 && scale < 5.0 {
            scale
        } else {
            1.0
        };
        Lifter { body_scale, ..self }
    }

    /// The scale factor on the world landmarks.
    pub fn body_scale(&self) -> f32 {
        self.body_scale
    }

    /// The camera.
    pub fn camera(&self) -> &CameraIntrinsics {
        &self.camera
    }

    /// The body scale that makes the landmarks' arms (shoulder to wrist, both sides averaged)
    /// as long as `arm_length_m`, the calibration's; `None` where no arm is visible.
    pub fn scale_from_arm_length(landmarks: &PoseLandmarks, arm_length_m: f32) -> Option<f32> {
        let arm = |s: LandmarkId, e: LandmarkId, w: LandmarkId| {
            let visible = [s, e, w]
                .iter()
                .all(|&id| landmarks.image(id).visibility >= TRACKED_VISIBILITY);
            visible.then(|| {
                landmarks.world(s).distance(landmarks.world(e))
                    + landmarks.world(e).distance(landmarks.world(w))
            })
        };
        let arms: Vec<f32> = [
            arm(
                LandmarkId::LeftShoulder,
                LandmarkId::LeftElbow,
                LandmarkId::LeftWrist,
            ),
            arm(
                LandmarkId::RightShoulder,
                LandmarkId::RightElbow,
                LandmarkId::RightWrist,
            ),
        ]
        .into_iter()
        .flatten()
        .collect();
        if arms.is_empty() {
            return None;
        }
        let measured = arms.iter().sum::<f32>() / arms.len() as f32;
        (measured > 0.05).then(|| arm_length_m / measured)
    }

    /// The skeleton of one frame's landmarks, for the body `body_id`; `None` where the fit fails
    /// (no visible landmark, or the body would stand behind the camera).
    pub fn lift(&self, landmarks: &PoseLandmarks, body_id: u32) -> Option<LiftedSkeleton> {
        let camera = self
            .camera
            .scaled_to(landmarks.frame_size[0], landmarks.frame_size[1]);
        // The world landmarks in camera axes (the network's x is image right, y image down).
        let shape: [Vec3; LandmarkId::COUNT] = landmarks
            .world
            .map(|p| Vec3::new(-p.x, -p.y, p.z) * self.body_scale);
        let hips = fit_translation(&camera, landmarks, &shape)?;
        if !(hips.z > 0.3 && hips.z < 20.0) {
            return None;
        }
        let point = |id: LandmarkId| -> (Vec3, f32, f32) {
            let landmark = landmarks.image(id);
            let depth = (hips + shape[id as usize]).z.max(0.1);
            (
                camera.unproject(landmark.position, depth),
                landmark.visibility,
                landmark.presence,
            )
        };
        // A joint between two others: their midpoint, as visible as the less visible.
        let between = |a: (Vec3, f32, f32), b: (Vec3, f32, f32)| {
            ((a.0 + b.0) / 2.0, a.1.min(b.1), a.2.min(b.2))
        };
        let mean = |a: LandmarkId, b: LandmarkId| between(point(a), point(b));
        use LandmarkId as L;
        let hip_center = mean(L::LeftHip, L::RightHip);
        let shoulder_center = mean(L::LeftShoulder, L::RightShoulder);
        let spine = between(hip_center, shoulder_center);
        let joints: [(Vec3, f32, f32); JointId::COUNT] = [
            hip_center,
            spine,
            shoulder_center,
            mean(L::LeftEar, L::RightEar),
            point(L::LeftShoulder),
            point(L::LeftElbow),
            point(L::LeftWrist),
            mean(L::LeftIndex, L::LeftPinky),
            point(L::RightShoulder),
            point(L::RightElbow),
            point(L::RightWrist),
            mean(L::RightIndex, L::RightPinky),
            point(L::LeftHip),
            point(L::LeftKnee),
            point(L::LeftAnkle),
            point(L::LeftFootIndex),
            point(L::RightHip),
            point(L::RightKnee),
            point(L::RightAnkle),
            point(L::RightFootIndex),
        ];
        let mut frame = SkeletonFrame::empty(landmarks.timestamp, body_id);
        let mut uncertainty = [JointUncertainty::default(); JointId::COUNT];
        for (index, &(position, visibility, presence)) in joints.iter().enumerate() {
            let state = if !position.is_finite() || presence < MIN_PRESENCE {
                TrackingState::NotTracked
            } else if visibility >= TRACKED_VISIBILITY {
                TrackingState::Tracked
            } else {
                TrackingState::Inferred
            };
            if state == TrackingState::NotTracked {
                continue;
            }
            frame.joints[index] = Joint { position, state };
            let depth = position.z;
            uncertainty[index] = JointUncertainty {
                image_plane_m: self.landmark_sd_px * depth / camera.focal_px[0],
                depth_m: (self.relative_depth_sd_m.powi(2)
                    + (self.distance_sd_fraction * depth).powi(2))
                .sqrt(),
            };
        }
        Some(LiftedSkeleton { frame, uncertainty })
    }
}

/// The hips' camera-space position `t` minimising the visibility-weighted reprojection error of
/// `t + shape` against the frame landmarks, linearised: for each landmark at normalized image
/// coordinates `(a, b)`, `a (t_z + s_z) = −(t_x + s_x)` and `b (t_z + s_z) = −(t_y + s_y)`.
fn fit_translation(
    camera: &CameraIntrinsics,
    landmarks: &PoseLandmarks,
    shape: &[Vec3; LandmarkId::COUNT],
) -> Option<Vec3> {
    let mut normal = DMat3::ZERO;
    let mut rhs = DVec3::ZERO;
    let mut total = 0.0;
    for (landmark, s) in landmarks.image.iter().zip(shape) {
        let weight = landmark.visibility as f64;
        if weight < 0.2 || !landmark.position.is_finite() || !s.is_finite() {
            continue;
        }
        let (a, b) = camera.normalized(landmark.position);
        let (a, b) = (a as f64, b as f64);
        let s = s.as_dvec3();
        for (row, value) in [
            (DVec3::new(1.0, 0.0, a), -a * s.z - s.x),
            (DVec3::new(0.0, 1.0, b), -b * s.z - s.y),
        ] {
            normal += weight * outer(row, row);
            rhs += weight * value * row;
        }
        total += weight;
    }
    if total < 1.0 || normal.determinant().abs() < 1e-9 {
        return None;
    }
    let t = normal.inverse() * rhs;
    t.is_finite().then(|| t.as_vec3())
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// The body's scale over frames from the person's arm length (shoulder to wrist, measured once):
/// the median of the last frames' [`Lifter::scale_from_arm_length`], so that one frame's
/// misjudged arm moves the depth of none.
///
/// ```
/// use limbfuse_pose::lift::BodyScale;
///
/// let scale = BodyScale::new(0.6);
/// assert_eq!(scale.current(), None); // no frame seen yet: the network's own size
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BodyScale {
    arm_length_m: f32,
    recent: std::collections::VecDeque<f32>,
    /// The median of `recent`, kept as frames come (read every frame, changed only by a new one).
    median: Option<f32>,
}

impl BodyScale {
    /// Frames the median covers (a second at 30 fps).
    pub const WINDOW: usize = 31;

    /// A scale for a person whose arm, shoulder to wrist, is `arm_length_m` long.
    pub fn new(arm_length_m: f32) -> BodyScale {
        BodyScale {
            arm_length_m,
            recent: std::collections::VecDeque::with_capacity(Self::WINDOW),
            median: None,
        }
    }

    /// Takes one frame's landmarks; returns the scale to lift them with, `None` until a frame
    /// showed an arm.
    pub fn update(&mut self, landmarks: &PoseLandmarks) -> Option<f32> {
        if let Some(scale) = Lifter::scale_from_arm_length(landmarks, self.arm_length_m)
            .filter(|s| s.is_finite() && *s > 0.2 && *s < 5.0)
        {
            if self.recent.len() == Self::WINDOW {
                self.recent.pop_front();
            }
            self.recent.push_back(scale);
            let mut sorted = [0.0; Self::WINDOW];
            let sorted = &mut sorted[..self.recent.len()];
            for (slot, &s) in sorted.iter_mut().zip(&self.recent) {
                *slot = s;
            }
            sorted.sort_by(f32::total_cmp);
            self.median = sorted.get(sorted.len() / 2).copied();
        }
        self.current()
    }

    /// The median of the recent frames' scales.
    pub fn current(&self) -> Option<f32> {
        self.median
    }

    /// Forgets the frames seen (another person, or a gap in the video).
    pub fn reset(&mut self) {
        self.recent.clear();
        self.median = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ImageLandmark;

    /// Landmarks of a body whose shape is `shape` (camera axes, about the hips) with its hips at
    /// `hips`, seen by `camera`.
    fn seen(
        camera: &CameraIntrinsics,
        hips: Vec3,
        shape: &[Vec3; LandmarkId::COUNT],
    ) -> PoseLandmarks {
        PoseLandmarks {
            timestamp: 1.5,
            frame_size: camera.frame_size,
            image: std::array::from_fn(|i| ImageLandmark {
                position: camera.project(hips + shape[i]),
                depth: 0.0,
                visibility: 0.9,
                presence: 0.99,
            }),
            world: shape.map(|p| Vec3::new(-p.x, -p.y, p.z)),
            presence: 0.99,
        }
    }

    fn body() -> [Vec3; LandmarkId::COUNT] {
        // A body 1.7 m tall, spread out so the fit has leverage: landmark i at a height and a side.
        std::array::from_fn(|i| {
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            Vec3::new(side * 0.2, 0.9 - 0.05 * i as f32, 0.02 * (i % 5) as f32)
        })
    }

    #[test]
    fn a_body_the_camera_saw_is_lifted_where_it_stood() {
        let camera = CameraIntrinsics::typical_webcam(640, 480);
        let hips = Vec3::new(0.3, -0.2, 2.5);
        let lifted = Lifter::new(camera)
            .lift(&seen(&camera, hips, &body()), 7)
            .expect("a skeleton");
        assert_eq!(lifted.frame.body_id, 7);
        assert_eq!(lifted.frame.timestamp, 1.5);
        let shoulder = lifted.frame.joint(JointId::ShoulderLeft);
        assert_eq!(shoulder.state, TrackingState::Tracked);
        let truth = hips + body()[LandmarkId::LeftShoulder as usize];
        assert!(
            shoulder.position.distance(truth) < 1e-3,
            "{:?} vs {truth:?}",
            shoulder.position
        );
        // Depth is far less certain than the image plane.
        let u = lifted.uncertainty[JointId::ShoulderLeft as usize];
        assert!(u.depth_m > 10.0 * u.image_plane_m, "{u:?}");
    }

    #[test]
    fn a_larger_calibrated_body_stands_farther_away() {
        let camera = CameraIntrinsics::typical_webcam(640, 480);
        let landmarks = seen(&camera, Vec3::new(0.0, 0.0, 2.0), &body());
        let lifter = Lifter::new(camera);
        let plain = lifter.lift(&landmarks, 0).expect("lifted");
        let scaled = lifter
            .with_body_scale(1.5)
            .lift(&landmarks, 0)
            .expect("lifted");
        // The same picture of a body 1.5 times larger: 1.5 times farther, on the same rays.
        let (near, far) = (
            plain.frame.joint(JointId::HipCenter).position,
            scaled.frame.joint(JointId::HipCenter).position,
        );
        assert!(far.distance(near * 1.5) < 1e-3, "{near:?} {far:?}");
    }

    #[test]
    fn an_unseen_landmark_is_not_tracked_and_nothing_is_nan() {
        let camera = CameraIntrinsics::typical_webcam(640, 480);
        let mut landmarks = seen(&camera, Vec3::new(0.0, 0.0, 2.0), &body());
        landmarks.image[LandmarkId::LeftWrist as usize].presence = 0.1;
        landmarks.image[LandmarkId::LeftElbow as usize].visibility = 0.3;
        let lifted = Lifter::new(camera).lift(&landmarks, 0).expect("lifted");
        assert_eq!(
            lifted.frame.joint(JointId::WristLeft).state,
            TrackingState::NotTracked
        );
        assert_eq!(
            lifted.frame.joint(JointId::ElbowLeft).state,
            TrackingState::Inferred
        );
        assert!(lifted.frame.joints.iter().all(|j| j.position.is_finite()));
        // No landmark visible: no fit.
        for landmark in &mut landmarks.image {
            landmark.visibility = 0.0;
        }
        assert!(Lifter::new(camera).lift(&landmarks, 0).is_none());
    }

    #[test]
    fn the_body_scale_is_the_median_of_the_frames_arms() {
        let camera = CameraIntrinsics::typical_webcam(640, 480);
        let landmarks = seen(&camera, Vec3::new(0.0, 0.0, 2.0), &body());
        let network_arm = Lifter::scale_from_arm_length(&landmarks, 1.0).map(|s| 1.0 / s);
        let network_arm = network_arm.expect("the arms are visible");
        let mut scale = BodyScale::new(1.2 * network_arm);
        for _ in 0..5 {
            scale.update(&landmarks);
        }
        // One frame whose arms the network misjudged moves nothing.
        let mut misjudged = landmarks.clone();
        misjudged.world = misjudged.world.map(|p| p * 3.0);
        let k = scale.update(&misjudged).expect("a scale");
        assert!((k - 1.2).abs() < 1e-4, "{k}");
        // Frames without an arm in view keep the scale as it was.
        let mut hidden = landmarks.clone();
        for landmark in &mut hidden.image {
            landmark.visibility = 0.1;
        }
        assert_eq!(scale.update(&hidden), Some(k));
        scale.reset();
        assert_eq!(scale.current(), None);
    }
}
