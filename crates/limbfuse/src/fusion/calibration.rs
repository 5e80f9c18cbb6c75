//! Calibration from the session's first T-pose, as a user would do it: stand still with both
//! arms out to the sides for a few seconds.
//!
//! From the Kinect frames of that window it takes each arm's bone lengths and shoulder position
//! (means), and each bone's direction (mean over the window). For each IMU it then solves the two
//! things a 6-axis IMU cannot know:
//!
//! - **heading**: the rotation about the vertical from the filter's arbitrary earth frame into
//!   camera space, chosen so that the sensor's x axis (strapped along the bone) points, seen from
//!   above, where Kinect sees the bone;
//! - **roll of the strap** about the bone: the segment frame is defined at calibration with x
//!   along the bone and y as close to up as the bone allows, and the sensor-to-segment rotation
//!   follows from the filter's orientation.
//!
//! Tilt comes from the IMU's own accelerometer, so Kinect's direction errors during calibration
//! only enter through the heading.

use glam::{Mat3, Quat, Vec3};

use crate::fusion::imu_channel::{ImuAlignment, earth_to_camera_tilt};
use crate::skeleton::{JointId, Side, SkeletonFrame};

/// Each arm's measurements from the T-pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCalibration {
    /// Mean shoulder position, camera space.
    pub shoulder: Vec3,
    /// Mean shoulder–elbow distance, m.
    pub upper_arm_m: f32,
    /// Mean elbow–wrist distance, m.
    pub forearm_m: f32,
    /// Mean wrist–hand distance, m.
    pub hand_m: f32,
    /// Mean upper-arm direction (unit), camera space.
    pub upper_arm_direction: Vec3,
    /// Mean forearm direction (unit), camera space.
    pub forearm_direction: Vec3,
}

/// Accumulates the T-pose frames.
#[derive(Debug, Clone, Default)]
pub struct TposeCalibration {
    sums: [ArmSums; 2],
}

#[derive(Debug, Clone, Copy, Default)]
struct ArmSums {
    frames: u32,
    shoulder: Vec3,
    upper_arm: f32,
    forearm: f32,
    hand: f32,
    upper_dir: Vec3,
    fore_dir: Vec3,
}

impl TposeCalibration {
    /// Adds a frame; arms whose shoulder, elbow, wrist or hand has no position are skipped.
    pub fn add(&mut self, frame: &SkeletonFrame) {
        for (i, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let joints = [
                frame.joint(JointId::shoulder(side)),
                frame.joint(JointId::elbow(side)),
                frame.joint(JointId::wrist(side)),
                frame.joint(JointId::hand(side)),
            ];
            if joints.iter().any(|j| !j.has_position()) {
                continue;
            }
            let [s, e, w, h] = joints.map(|j| j.position);
            let sums = &mut self.sums[i];
            sums.frames += 1;
            sums.shoulder += s;
            sums.upper_arm += s.distance(e);
            sums.forearm += e.distance(w);
            sums.hand += w.distance(h);
            sums.upper_dir += (e - s).normalize_or_zero();
            sums.fore_dir += (w - e).normalize_or_zero();
        }
    }

    /// Frames accepted for the arm `side`.
    pub fn frames(&self, side: Side) -> u32 {
        self.sums[side as usize].frames
    }

    /// The arm's calibration, once at least `min_frames` frames were accepted.
    pub fn arm(&self, side: Side, min_frames: u32) -> Option<ArmCalibration> {
        let s = &self.sums[side as usize];
        if s.frames < min_frames.max(1) {
            return None;
        }
        let n = s.frames as f32;
        Some(ArmCalibration {
            shoulder: s.shoulder / n,
            upper_arm_m: s.upper_arm / n,
            forearm_m: s.forearm / n,
            hand_m: s.hand / n,
            upper_arm_direction: s.upper_dir.try_normalize()?,
            forearm_direction: s.fore_dir.try_normalize()?,
        })
    }
}

/// Aligns one IMU to its segment: see the module docs.
///
/// `bone` is the bone's direction in camera space (from Kinect) and `sensor_to_earth` the
/// orientation filter's estimate at the same moment. Returns `None` when the bone or the sensor's
/// x axis is too close to vertical for a heading (not a T-pose).
pub fn align_imu(bone: Vec3, sensor_to_earth: Quat) -> Option<ImuAlignment> {
    let axis_tilted = earth_to_camera_tilt() * sensor_to_earth * Vec3::X;
    let from = Vec3::new(axis_tilted.x, 0.0, axis_tilted.z);
    let to = Vec3::new(bone.x, 0.0, bone.z);
    if from.length() < 0.5 || to.length() < 0.5 {
        return None;
    }
    let heading_rad = signed_yaw(from, to);
    let earth_to_camera = Quat::from_rotation_y(heading_rad) * earth_to_camera_tilt();
    let sensor_to_camera = earth_to_camera * sensor_to_earth;

    // Segment frame at calibration: x along the sensor's x axis (strapped along the bone), y as
    // close to camera up as that allows.
    let x = (sensor_to_camera * Vec3::X).normalize();
    let y = (Vec3::Y - x * x.dot(Vec3::Y)).try_normalize()?;
    let z = x.cross(y);
    let segment_to_camera = Quat::from_mat3(&Mat3::from_cols(x, y, z));
    Some(ImuAlignment::new(
        heading_rad,
        (segment_to_camera.inverse() * sensor_to_camera).normalize(),
    ))
}

/// The rotation about +y, radians, that turns the horizontal vector `from` onto `to`.
pub(crate) fn signed_yaw(from: Vec3, to: Vec3) -> f32 {
    // Rotation about +y maps x toward −z: angle = atan2(from × to · y, from · to).
    let cross = from.z * to.x - from.x * to.z;
    let dot = from.x * to.x + from.z * to.z;
    cross.atan2(dot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn signed_yaw_matches_rotation_about_y() {
        for deg in [-170.0f32, -45.0, 0.0, 30.0, 90.0, 179.0] {
            let from = Vec3::new(0.3, 0.0, -0.8).normalize();
            let to = Quat::from_rotation_y(deg.to_radians()) * from;
            assert!(
                (signed_yaw(from, to).to_degrees() - deg).abs() < 1e-3,
                "{deg}"
            );
        }
    }

    #[test]
    fn alignment_recovers_heading_and_strap_roll() {
        // A sensor whose x axis lies along a left arm in T-pose (camera −x), strapped rolled 90°,
        // seen by a filter whose earth frame is turned 40° from camera space.
        let segment = Quat::IDENTITY; // segment x = camera +x here; use bone = +x
        let strap = Quat::from_rotation_x(1.0);
        let true_heading = 40f32.to_radians();
        let earth_to_camera = Quat::from_rotation_y(true_heading) * earth_to_camera_tilt();
        let sensor_to_camera = segment * strap;
        let sensor_to_earth = earth_to_camera.inverse() * sensor_to_camera;
        let a = align_imu(Vec3::X, sensor_to_earth).unwrap();
        assert!((a.heading_rad() - true_heading).abs() < 1e-4);
        // Later, the arm rotates 90° down about the camera's z: the segment follows.
        let moved = Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2);
        let later = earth_to_camera.inverse() * moved * sensor_to_camera;
        let bone = a.segment_orientation(later) * Vec3::X;
        assert!(bone.distance(-Vec3::Y) < 1e-4, "{bone}");
    }

    #[test]
    fn t_pose_frames_give_lengths_and_directions() {
        let mut cal = TposeCalibration::default();
        let mut frame = SkeletonFrame::empty(0.0, 1);
        *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(-0.19, 0.45, 2.0));
        *frame.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(-0.49, 0.45, 2.0));
        *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(-0.74, 0.45, 2.0));
        *frame.joint_mut(JointId::HandLeft) = Joint::tracked(Vec3::new(-0.82, 0.45, 2.0));
        cal.add(&frame);
        cal.add(&frame);
        let arm = cal.arm(Side::Left, 2).unwrap();
        assert!((arm.upper_arm_m - 0.30).abs() < 1e-5 && (arm.forearm_m - 0.25).abs() < 1e-5);
        assert!(arm.forearm_direction.distance(-Vec3::X) < 1e-6);
        assert!(cal.arm(Side::Right, 1).is_none(), "no right arm seen");
    }
}
