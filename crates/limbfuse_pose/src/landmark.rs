//! BlazePose's 33 landmarks and what the landmark network says of each.

use glam::{Vec2, Vec3};

/// BlazePose's 33 body landmarks, in MediaPipe's `PoseLandmark` order.
///
/// "Left" and "right" are the person's own, as MediaPipe names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)] // the names are MediaPipe's
pub enum LandmarkId {
    Nose,
    LeftEyeInner,
    LeftEye,
    LeftEyeOuter,
    RightEyeInner,
    RightEye,
    RightEyeOuter,
    LeftEar,
    RightEar,
    MouthLeft,
    MouthRight,
    LeftShoulder,
    RightShoulder,
    LeftElbow,
    RightElbow,
    LeftWrist,
    RightWrist,
    LeftPinky,
    RightPinky,
    LeftIndex,
    RightIndex,
    LeftThumb,
    RightThumb,
    LeftHip,
    RightHip,
    LeftKnee,
    RightKnee,
    LeftAnkle,
    RightAnkle,
    LeftHeel,
    RightHeel,
    LeftFootIndex,
    RightFootIndex,
}

impl LandmarkId {
    /// Number of body landmarks.
    pub const COUNT: usize = 33;

    /// Every landmark, in MediaPipe's order.
    pub const ALL: [LandmarkId; Self::COUNT] = [
        LandmarkId::Nose,
        LandmarkId::LeftEyeInner,
        LandmarkId::LeftEye,
        LandmarkId::LeftEyeOuter,
        LandmarkId::RightEyeInner,
        LandmarkId::RightEye,
        LandmarkId::RightEyeOuter,
        LandmarkId::LeftEar,
        LandmarkId::RightEar,
        LandmarkId::MouthLeft,
        LandmarkId::MouthRight,
        LandmarkId::LeftShoulder,
        LandmarkId::RightShoulder,
        LandmarkId::LeftElbow,
        LandmarkId::RightElbow,
        LandmarkId::LeftWrist,
        LandmarkId::RightWrist,
        LandmarkId::LeftPinky,
        LandmarkId::RightPinky,
        LandmarkId::LeftIndex,
        LandmarkId::RightIndex,
        LandmarkId::LeftThumb,
        LandmarkId::RightThumb,
        LandmarkId::LeftHip,
        LandmarkId::RightHip,
        LandmarkId::LeftKnee,
        LandmarkId::RightKnee,
        LandmarkId::LeftAnkle,
        LandmarkId::RightAnkle,
        LandmarkId::LeftHeel,
        LandmarkId::RightHeel,
        LandmarkId::LeftFootIndex,
        LandmarkId::RightFootIndex,
    ];

    /// MediaPipe's name in snake case, e.g. `"left_shoulder"`.
    ///
    /// ```
    /// use limbfuse_pose::LandmarkId;
    ///
    /// assert_eq!(LandmarkId::RightWrist.name(), "right_wrist");
    /// assert_eq!(LandmarkId::ALL[16], LandmarkId::RightWrist);
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            LandmarkId::Nose => "nose",
            LandmarkId::LeftEyeInner => "left_eye_inner",
            LandmarkId::LeftEye => "left_eye",
            LandmarkId::LeftEyeOuter => "left_eye_outer",
            LandmarkId::RightEyeInner => "right_eye_inner",
            LandmarkId::RightEye => "right_eye",
            LandmarkId::RightEyeOuter => "right_eye_outer",
            LandmarkId::LeftEar => "left_ear",
            LandmarkId::RightEar => "right_ear",
            LandmarkId::MouthLeft => "mouth_left",
            LandmarkId::MouthRight => "mouth_right",
            LandmarkId::LeftShoulder => "left_shoulder",
            LandmarkId::RightShoulder => "right_shoulder",
            LandmarkId::LeftElbow => "left_elbow",
            LandmarkId::RightElbow => "right_elbow",
            LandmarkId::LeftWrist => "left_wrist",
            LandmarkId::RightWrist => "right_wrist",
            LandmarkId::LeftPinky => "left_pinky",
            LandmarkId::RightPinky => "right_pinky",
            LandmarkId::LeftIndex => "left_index",
            LandmarkId::RightIndex => "right_index",
            LandmarkId::LeftThumb => "left_thumb",
            LandmarkId::RightThumb => "right_thumb",
            LandmarkId::LeftHip => "left_hip",
            LandmarkId::RightHip => "right_hip",
            LandmarkId::LeftKnee => "left_knee",
            LandmarkId::RightKnee => "right_knee",
            LandmarkId::LeftAnkle => "left_ankle",
            LandmarkId::RightAnkle => "right_ankle",
            LandmarkId::LeftHeel => "left_heel",
            LandmarkId::RightHeel => "right_heel",
            LandmarkId::LeftFootIndex => "left_foot_index",
            LandmarkId::RightFootIndex => "right_foot_index",
        }
    }

    /// The same landmark on the other side of the body (the nose is its own).
    pub fn mirrored(self) -> LandmarkId {
        let index = self as usize;
        match index {
            0 => self,
            // Eyes: inner, eye, outer left (1–3) against right (4–6).
            1..=3 => Self::ALL[index + 3],
            4..=6 => Self::ALL[index - 3],
            // From the ears on, left and right alternate.
            _ if index % 2 == 1 => Self::ALL[index + 1],
            _ => Self::ALL[index - 1],
        }
    }
}

/// One landmark in the frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImageLandmark {
    /// Position in the frame, px (`x` right, `y` down).
    pub position: Vec2,
    /// Depth relative to the hips, in the same pixel scale as `x` (smaller is nearer the camera).
    pub depth: f32,
    /// How likely the landmark is visible (in the frame and not occluded), `[0, 1]`.
    pub visibility: f32,
    /// How likely the landmark is in the frame at all, `[0, 1]`.
    pub presence: f32,
}

/// One person's pose in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseLandmarks {
    /// Seconds, as the frame was given.
    pub timestamp: f64,
    /// The frame's width and height, px.
    pub frame_size: [u32; 2],
    /// The 33 landmarks in the frame, in [`LandmarkId`] order.
    pub image: [ImageLandmark; LandmarkId::COUNT],
    /// The 33 landmarks in metres about the centre of the hips, in the network's frame (`x` to
    /// the image's right, `y` down, `z` away from the camera), in [`LandmarkId`] order.
    pub world: [Vec3; LandmarkId::COUNT],
    /// How sure the network is that a person fills the region, `[0, 1]`.
    pub presence: f32,
}

impl PoseLandmarks {
    /// The landmark `id` in the frame.
    pub fn image(&self, id: LandmarkId) -> &ImageLandmark {
        &self.image[id as usize]
    }

    /// The landmark `id` in metres about the hips.
    pub fn world(&self, id: LandmarkId) -> Vec3 {
        self.world[id as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirroring_swaps_sides_and_keeps_the_part() {
        for id in LandmarkId::ALL {
            let other = id.mirrored();
            assert_eq!(other.mirrored(), id);
            if id != LandmarkId::Nose {
                let (a, b) = (id.name(), other.name());
                assert_ne!(a, b);
                assert_eq!(
                    a.replace("left", "right"),
                    b.replace("left", "right"),
                    "{a} {b}"
                );
            }
        }
    }
}
