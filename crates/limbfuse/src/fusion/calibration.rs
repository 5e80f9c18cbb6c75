//! Calibration from the first still pose, as a user would do it: stand still for a few seconds,
//! arms out to the sides (the T-pose, recommended) or anywhere else, hanging at the sides being the
//! common case. Each arm calibrates on its own, so an arm is tracked while the other is out of
//! view, and an arm that wears no IMU needs only the camera.
//!
//! An [`ArmCalibrator`] collects the arm's Kinect frames while the arm is still: its bone
//! directions within [`ArmCalibrator::MAX_SPREAD_DEG`] of the window's mean (a frame or three of a
//! Kinect glitch are skipped, not counted) and every IMU on the arm at rest. From
//! [`crate::fusion::FusionConfig::calibration_s`] seconds of such frames it takes the bone lengths,
//! the shoulder position and each bone's mean direction. For each IMU, [`align_imu`] then solves
//! the two things a 6-axis IMU cannot know:
//!
//! - **heading**: the rotation about the vertical from the filter's arbitrary earth frame into
//!   camera space, chosen so that the sensor's x axis (strapped along the bone) points, seen from
//!   above, where Kinect sees the bone. A bone near vertical (an arm hanging) shows no heading:
//!   the heading is then provisional, and the arm follows Kinect until the user lifts it, when
//!   the heading is taken from Kinect and the segment frame rebuilt;
//! - **roll of the strap** about the bone: the segment frame is defined at calibration with x
//!   along the bone and y the T-pose's up carried along with the arm (for a T-pose, as close to
//!   up as the bone allows; for an arm hanging, outward), and the sensor-to-segment rotation
//!   follows from the filter's orientation.
//!
//! Tilt comes from the IMU's own accelerometer, so Kinect's direction errors during calibration
//! only enter through the heading.

use glam::{Mat3, Quat, Vec3};

use crate::fusion::imu_channel::{ImuAlignment, earth_to_camera_tilt};
use crate::skeleton::{JointId, Side, SkeletonFrame};

/// Each arm's measurements from its still pose.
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
    /// The arm's outward direction (unit, horizontal, camera space): from the other shoulder
    /// through this one, where the T-pose's bones point.
    pub outward: Vec3,
    /// Time of the last still frame of the window, s: the IMUs are aligned with their
    /// orientation then.
    pub still_until_s: f64,
}

/// Why an arm's calibration has not finished yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum CalibrationWait {
    /// The camera does not see the arm (its shoulder, elbow, wrist or hand has no position).
    ArmNotSeen,
    /// The arm, or an IMU on it, is moving: calibration needs it still.
    NotStill,
    /// An IMU placed on the arm has sent no sample yet.
    ImuSilent {
        /// The IMU.
        device_id: u32,
    },
    /// Still, and collecting: a moment more.
    Collecting,
}

impl CalibrationWait {
    /// What the user is waited for, as a short phrase ("not still yet").
    pub fn describe(self) -> &'static str {
        match self {
            CalibrationWait::ArmNotSeen => "arm not seen",
            CalibrationWait::NotStill => "not still yet",
            CalibrationWait::ImuSilent { .. } => "IMU silent",
            CalibrationWait::Collecting => "hold still",
        }
    }
}

/// Collects one arm's still frames; see the module docs.
#[derive(Debug, Clone, Copy)]
pub struct ArmCalibrator {
    side: Side,
    window_start: Option<f64>,
    sums: ArmSums,
    outliers: u32,
    outliers_in_row: u32,
    wait: CalibrationWait,
}

#[derive(Debug, Clone, Copy, Default)]
struct ArmSums {
    frames: u32,
    shoulder: Vec3,
    upper_arm: f32,
    forearm: f32,
    hand: f32,
    hand_frames: u32,
    upper_dir: Vec3,
    fore_dir: Vec3,
    outward: Vec3,
    last_t: f64,
}

/// What a frame told an [`ArmCalibrator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationStep {
    /// Not yet, and why.
    Waiting(CalibrationWait),
    /// Done.
    Done(ArmCalibration),
}

impl ArmCalibrator {
    /// A frame whose bone directions are further than this from the window's mean, degrees, is
    /// not still.
    pub const MAX_SPREAD_DEG: f32 = 15.0;
    /// Frames the window needs at least.
    pub const MIN_FRAMES: u32 = 10;
    /// This many unsteady frames in a row (longer than a Kinect glitch) mean the arm moved.
    const OUTLIERS_IN_ROW: u32 = 4;
    /// A window interrupted after this fraction of its duration still calibrates.
    const NEARLY: f64 = 0.8;
    /// Wrist to Kinect's hand joint where the hand was never seen, m (an adult's).
    const DEFAULT_HAND_M: f32 = 0.08;

    /// A calibrator for the arm `side`.
    pub fn new(side: Side) -> ArmCalibrator {
        ArmCalibrator {
            side,
            window_start: None,
            sums: ArmSums::default(),
            outliers: 0,
            outliers_in_row: 0,
            wait: CalibrationWait::ArmNotSeen,
        }
    }

    /// Why it is still waiting, as of the last frame.
    pub fn wait(&self) -> CalibrationWait {
        self.wait
    }

    fn restart(&mut self, at: Option<f64>, wait: CalibrationWait) -> CalibrationStep {
        self.window_start = at;
        self.sums = ArmSums::default();
        self.outliers = 0;
        self.outliers_in_row = 0;
        self.wait = wait;
        CalibrationStep::Waiting(wait)
    }

    /// Takes a frame. `imus_moving_at` is the latest time any IMU on the arm moved (`Err` with the
    /// device of one that has sent nothing; `Ok(None)` for an arm without IMUs); `duration_s` how
    /// long the arm must be still.
    pub fn update(
        &mut self,
        frame: &SkeletonFrame,
        imus_moving_at: Result<Option<f64>, u32>,
        duration_s: f64,
    ) -> CalibrationStep {
        let side = self.side;
        let joints = [
            frame.joint(JointId::shoulder(side)),
            frame.joint(JointId::elbow(side)),
            frame.joint(JointId::wrist(side)),
        ];
        if joints.iter().any(|j| !j.has_position()) {
            return self.restart(None, CalibrationWait::ArmNotSeen);
        }
        // The hand is the least reliable joint: a frame without it still counts.
        let hand = frame.joint(JointId::hand(side));
        let hand = hand.has_position().then_some(hand.position);
        let moving_at = match imus_moving_at {
            Ok(at) => at,
            Err(device_id) => return self.restart(None, CalibrationWait::ImuSilent { device_id }),
        };
        let t = frame.timestamp;
        let [s, e, w] = joints.map(|j| j.position);
        let (Some(upper), Some(fore)) = ((e - s).try_normalize(), (w - e).try_normalize()) else {
            return self.restart(None, CalibrationWait::NotStill);
        };
        let start = *self.window_start.get_or_insert(t);
        if moving_at.is_some_and(|m| m >= start) {
            return self.moved(t, duration_s);
        }
        if self.sums.frames > 0 {
            // Kinect's direction noise grows with distance.
            let spread = Self::MAX_SPREAD_DEG * (s.z / 2.0).max(1.0);
            let max_cos = spread.to_radians().cos();
            let steady = |sum: Vec3, dir: Vec3| sum.normalize_or_zero().dot(dir) >= max_cos;
            if !(steady(self.sums.upper_dir, upper) && steady(self.sums.fore_dir, fore)) {
                self.outliers += 1;
                self.outliers_in_row += 1;
                // An IMU tells motion far better than Kinect: with one on the arm, an unsteady
                // frame is Kinect's noise, skipped, unless Kinect disagrees with most of the window.
                let moved = if moving_at.is_some() {
                    self.outliers > self.sums.frames
                } else {
                    self.outliers_in_row >= Self::OUTLIERS_IN_ROW
                        || self.outliers > 3 + self.sums.frames / 5
                };
                if moved {
                    return self.moved(t, duration_s);
                }
                self.wait = CalibrationWait::Collecting;
                return CalibrationStep::Waiting(self.wait);
            }
        }
        self.outliers_in_row = 0;
        let sums = &mut self.sums;
        sums.frames += 1;
        sums.shoulder += s;
        sums.upper_arm += s.distance(e);
        sums.forearm += e.distance(w);
        if let Some(h) = hand {
            sums.hand += w.distance(h);
            sums.hand_frames += 1;
        }
        sums.upper_dir += upper;
        sums.fore_dir += fore;
        sums.outward += outward_direction(frame, side);
        sums.last_t = t;
        if t - start < duration_s || sums.frames < Self::MIN_FRAMES {
            self.wait = CalibrationWait::Collecting;
            return CalibrationStep::Waiting(self.wait);
        }
        self.finish()
    }

    /// The arm moved at `t`. A window that was still for nearly the whole duration is good
    /// enough (a user who held still 2.4 s of 2.5 need not start over); otherwise start again.
    fn moved(&mut self, t: f64, duration_s: f64) -> CalibrationStep {
        let still_s = self
            .window_start
            .map_or(0.0, |start| self.sums.last_t - start);
        if self.sums.frames >= Self::MIN_FRAMES && still_s >= Self::NEARLY * duration_s {
            return self.finish();
        }
        self.restart(Some(t), CalibrationWait::NotStill)
    }

    /// The calibration from the window's frames.
    fn finish(&mut self) -> CalibrationStep {
        let side = self.side;
        let sums = &self.sums;
        let n = sums.frames as f32;
        let (Some(upper_arm_direction), Some(forearm_direction)) = (
            sums.upper_dir.try_normalize(),
            sums.fore_dir.try_normalize(),
        ) else {
            return self.restart(None, CalibrationWait::NotStill);
        };
        CalibrationStep::Done(ArmCalibration {
            shoulder: sums.shoulder / n,
            upper_arm_m: sums.upper_arm / n,
            forearm_m: sums.forearm / n,
            hand_m: if sums.hand_frames > 0 {
                sums.hand / sums.hand_frames as f32
            } else {
                Self::DEFAULT_HAND_M
            },
            upper_arm_direction,
            forearm_direction,
            outward: horizontal(sums.outward).unwrap_or_else(|| outward_facing_the_camera(side)),
            still_until_s: sums.last_t,
        })
    }
}

fn horizontal(v: Vec3) -> Option<Vec3> {
    Vec3::new(v.x, 0.0, v.z).try_normalize()
}

/// The arm's outward direction in a frame: from the other shoulder (or the shoulder centre)
/// through this shoulder, horizontal; facing the camera, the user's left is the camera's −x.
pub(crate) fn outward_direction(frame: &SkeletonFrame, side: Side) -> Vec3 {
    let this = frame.joint(JointId::shoulder(side));
    let other = frame.joint(JointId::shoulder(side.other()));
    let centre = frame.joint(JointId::ShoulderCenter);
    let from = if other.has_position() {
        Some(other.position)
    } else if centre.has_position() {
        Some(centre.position)
    } else {
        None
    };
    from.and_then(|from| horizontal(this.position - from))
        .unwrap_or_else(|| outward_facing_the_camera(side))
}

/// The arm's outward direction of a user facing the camera: the user's left is the camera's −x.
fn outward_facing_the_camera(side: Side) -> Vec3 {
    match side {
        Side::Left => Vec3::NEG_X,
        Side::Right => Vec3::X,
    }
}

/// An IMU's alignment to its segment: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// The alignment.
    pub alignment: ImuAlignment,
    /// Whether its heading is known; `false` when the bone was too close to vertical, and the
    /// heading is provisional.
    pub heading_known: bool,
}

/// Aligns one IMU to its segment: see the module docs.
///
/// `bone` is the bone's direction in camera space (from Kinect), `outward` the arm's outward
/// direction (horizontal; [`ArmCalibration::outward`]) and `sensor_to_earth` the orientation
/// filter's estimate at the same moment.
pub fn align_imu(bone: Vec3, outward: Vec3, sensor_to_earth: Quat) -> Alignment {
    let axis_tilted = earth_to_camera_tilt() * sensor_to_earth * Vec3::X;
    let from = Vec3::new(axis_tilted.x, 0.0, axis_tilted.z);
    let to = Vec3::new(bone.x, 0.0, bone.z);
    let heading_known = from.length() >= 0.5 && to.length() >= 0.5;
    // Near vertical the heading is a guess (kept if the projections say anything at all).
    let heading_rad = if from.length() > 0.1 && to.length() > 0.1 {
        signed_yaw(from, to)
    } else {
        0.0
    };
    Alignment {
        alignment: align_with_heading(heading_rad, outward, sensor_to_earth),
        heading_known,
    }
}

/// The alignment for a known heading (radians about camera +y) of a sensor strapped with its x
/// axis along the bone; see [`align_imu`].
pub(crate) fn align_with_heading(
    heading_rad: f32,
    outward: Vec3,
    sensor_to_earth: Quat,
) -> ImuAlignment {
    align_with_axis(heading_rad, Vec3::X, outward, sensor_to_earth)
}

/// The alignment for a known heading and the bone's axis in the sensor frame (`axis`, unit; from
/// a mounting calibration, [`crate::mounting`]), the segment frame defined at `sensor_to_earth` as
/// at calibration; see [`align_imu`].
pub(crate) fn align_with_axis(
    heading_rad: f32,
    axis: Vec3,
    outward: Vec3,
    sensor_to_earth: Quat,
) -> ImuAlignment {
    let earth_to_camera = Quat::from_rotation_y(heading_rad) * earth_to_camera_tilt();
    let sensor_to_camera = earth_to_camera * sensor_to_earth;
    // Segment frame at calibration: x along the bone's axis, y the T-pose's up carried with the
    // arm.
    let x = (sensor_to_camera * axis).normalize();
    let y = if x.dot(Vec3::Y).abs() < 0.7 {
        // Far from vertical: as close to camera up as x allows (the T-pose's rule).
        (Vec3::Y - x * x.dot(Vec3::Y)).normalize_or(Vec3::Z)
    } else {
        // Near vertical: the T-pose's up turned the shortest way from outward onto the bone.
        let turned = Quat::from_rotation_arc(outward, x) * Vec3::Y;
        (turned - x * x.dot(turned)).normalize_or(Vec3::Z)
    };
    let z = x.cross(y);
    let segment_to_camera = Quat::from_mat3(&Mat3::from_cols(x, y, z));
    ImuAlignment::new(
        heading_rad,
        (segment_to_camera.inverse() * sensor_to_camera).normalize(),
    )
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
        let aligned = align_imu(Vec3::X, Vec3::X, sensor_to_earth);
        assert!(aligned.heading_known);
        let a = aligned.alignment;
        assert!((a.heading_rad() - true_heading).abs() < 1e-4);
        // Later, the arm rotates 90° down about the camera's z: the segment follows.
        let moved = Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2);
        let later = earth_to_camera.inverse() * moved * sensor_to_camera;
        let bone = a.segment_orientation(later) * Vec3::X;
        assert!(bone.distance(-Vec3::Y) < 1e-4, "{bone}");
    }

    fn t_pose(t: f64) -> SkeletonFrame {
        let mut frame = SkeletonFrame::empty(t, 1);
        *frame.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(-0.19, 0.45, 2.0));
        *frame.joint_mut(JointId::ShoulderRight) = Joint::tracked(Vec3::new(0.19, 0.45, 2.0));
        *frame.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(-0.49, 0.45, 2.0));
        *frame.joint_mut(JointId::WristLeft) = Joint::tracked(Vec3::new(-0.74, 0.45, 2.0));
        *frame.joint_mut(JointId::HandLeft) = Joint::tracked(Vec3::new(-0.82, 0.45, 2.0));
        frame
    }

    #[test]
    fn still_frames_give_lengths_and_directions() {
        let mut cal = ArmCalibrator::new(Side::Left);
        let mut right = ArmCalibrator::new(Side::Right);
        let mut done = None;
        for k in 0..40 {
            let frame = t_pose(f64::from(k) / 30.0);
            if let CalibrationStep::Done(arm) = cal.update(&frame, Ok(None), 1.0) {
                done.get_or_insert((k, arm));
            }
            assert_eq!(
                right.update(&frame, Ok(None), 1.0),
                CalibrationStep::Waiting(CalibrationWait::ArmNotSeen)
            );
        }
        let (k, arm) = done.unwrap();
        assert_eq!(k, 30, "after one second of frames");
        assert!((arm.upper_arm_m - 0.30).abs() < 1e-5 && (arm.forearm_m - 0.25).abs() < 1e-5);
        assert!(arm.forearm_direction.distance(-Vec3::X) < 1e-6);
        assert!(arm.outward.distance(-Vec3::X) < 1e-6);
    }

    #[test]
    fn a_moving_arm_restarts_the_window_and_a_glitch_does_not() {
        // A camera-only arm: Kinect alone tells motion.
        let mut cal = ArmCalibrator::new(Side::Left);
        let mut steps = Vec::new();
        for k in 0..130 {
            let mut frame = t_pose(f64::from(k) / 30.0);
            if k == 10 || k == 11 {
                // A two-frame glitch: skipped.
                frame.joint_mut(JointId::WristLeft).position.y += 0.3;
            }
            if (40..50).contains(&k) {
                // The arm drops for a third of a second: the window starts again.
                frame.joint_mut(JointId::WristLeft).position.y -= 0.3;
            }
            steps.push(cal.update(&frame, Ok(None), 2.0));
        }
        assert_eq!(
            steps[11],
            CalibrationStep::Waiting(CalibrationWait::Collecting)
        );
        // The fourth unsteady frame in a row is motion; the window then restarts on the new
        // pose, and again when the arm comes back at frame 50 (four frames to tell).
        assert_eq!(
            steps[43],
            CalibrationStep::Waiting(CalibrationWait::NotStill)
        );
        assert_eq!(
            steps[53],
            CalibrationStep::Waiting(CalibrationWait::NotStill)
        );
        let first_done = steps
            .iter()
            .position(|s| matches!(s, CalibrationStep::Done(_)));
        assert!(
            first_done.is_some_and(|k| (112..=114).contains(&k)),
            "two seconds after the window restarted: {first_done:?}"
        );
        let Some(CalibrationStep::Done(arm)) = first_done.map(|k| steps[k]) else {
            panic!("calibrated");
        };
        assert!(
            arm.forearm_direction.distance(-Vec3::X) < 1e-5,
            "the T-pose, not the drop"
        );
    }

    #[test]
    fn an_arm_with_imus_is_still_when_its_imus_are() {
        let mut cal = ArmCalibrator::new(Side::Left);
        let mut steps = Vec::new();
        for k in 0..60 {
            let mut frame = t_pose(f64::from(k) / 30.0);
            if (20..26).contains(&k) {
                // Kinect unsteady for 0.2 s while the IMUs say still: Kinect's noise, skipped.
                frame.joint_mut(JointId::WristLeft).position.y -= 0.3;
            }
            // The IMUs moved last at 0.2 s.
            steps.push(cal.update(&frame, Ok(Some(0.2)), 1.0));
        }
        assert_eq!(
            steps[6],
            CalibrationStep::Waiting(CalibrationWait::NotStill)
        );
        assert_eq!(
            steps[24],
            CalibrationStep::Waiting(CalibrationWait::Collecting)
        );
        let first_done = steps
            .iter()
            .position(|s| matches!(s, CalibrationStep::Done(_)));
        assert!(
            first_done.is_some_and(|k| (37..=39).contains(&k)),
            "one second after the IMUs settled: {first_done:?}"
        );
        let mut silent = ArmCalibrator::new(Side::Left);
        assert_eq!(
            silent.update(&t_pose(0.0), Err(7), 1.0),
            CalibrationStep::Waiting(CalibrationWait::ImuSilent { device_id: 7 })
        );
    }

    #[test]
    fn a_window_still_for_nearly_its_duration_calibrates_when_the_arm_moves() {
        let mut cal = ArmCalibrator::new(Side::Left);
        let mut done = None;
        for k in 0..40 {
            let t = f64::from(k) / 30.0;
            // Still until 0.9 s, then the IMUs move.
            let moving = if t > 0.9 { Some(t) } else { None };
            if let CalibrationStep::Done(arm) =
                cal.update(&t_pose(t), Ok(moving.or(Some(-1.0))), 1.0)
            {
                done.get_or_insert((k, arm));
            }
        }
        let (k, arm) = done.expect("0.9 s of 1.0 is enough");
        assert_eq!(k, 28, "the first moving frame");
        assert!(
            (arm.still_until_s - 0.9).abs() < 1e-9,
            "{}",
            arm.still_until_s
        );
        // Half the duration is not.
        let mut short = ArmCalibrator::new(Side::Left);
        for k in 0..40 {
            let t = f64::from(k) / 30.0;
            let moving = if t > 0.5 { Some(t) } else { Some(-1.0) };
            assert!(!matches!(
                short.update(&t_pose(t), Ok(moving), 1.0),
                CalibrationStep::Done(_)
            ));
        }
    }

    #[test]
    fn a_hanging_arm_gives_a_provisional_heading_and_an_outward_segment_y() {
        // Sensor x straight down (the filter's earth z is up): no heading from the bone.
        let sensor_to_earth = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let aligned = align_imu(Vec3::NEG_Y, Vec3::NEG_X, sensor_to_earth);
        assert!(!aligned.heading_known);
        let segment = aligned.alignment.segment_orientation(sensor_to_earth);
        assert!((segment * Vec3::X).distance(Vec3::NEG_Y) < 1e-4);
        assert!(
            (segment * Vec3::Y).distance(Vec3::NEG_X) < 1e-4,
            "y outward"
        );
    }
}
