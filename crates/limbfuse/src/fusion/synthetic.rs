//! A synthetic user for the back ends' tests: both arms' true segment rotations as a function of
//! time, and the skeleton frames and IMU samples they make, noise-free unless a test adds noise.
//!
//! The user stands 2 m from the camera, facing it. Each segment's rotation maps its frame (x along
//! the bone, y the T-pose's up) to camera space. Each IMU sits mid-segment with its x axis along
//! the bone, strapped rolled about it by a different angle per device; it reads the specific
//! force (gravity and the segment's acceleration) and the angular rate, both in its own frame.

use glam::{Mat3, Quat, Vec3};

use crate::STANDARD_GRAVITY;
use crate::event::{ImuPlacement, Segment, SensorEvent};
use crate::fusion::imu_channel::earth_to_camera_tilt;
use crate::imu::{ImuSample, OrientationSample};
use crate::skeleton::{Joint, JointId, Side, SkeletonFrame};

/// The true bone lengths, m.
pub const UPPER_ARM_M: f32 = 0.30;
pub const FOREARM_M: f32 = 0.25;
pub const HAND_M: f32 = 0.08;

/// Both segments of one arm, segment frame to camera space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTruth {
    pub upper_arm: Quat,
    pub forearm: Quat,
}

impl ArmTruth {
    /// The arm held out to the side, the T-pose.
    pub fn t_pose(side: Side) -> ArmTruth {
        let rotation = t_pose_segment(side);
        ArmTruth {
            upper_arm: rotation,
            forearm: rotation,
        }
    }

    /// Shoulder, elbow, wrist and hand of the arm `side`.
    pub fn joints(&self, side: Side) -> [Vec3; 4] {
        let shoulder = shoulder(side);
        let elbow = shoulder + self.upper_arm * Vec3::X * UPPER_ARM_M;
        let wrist = elbow + self.forearm * Vec3::X * FOREARM_M;
        [
            shoulder,
            elbow,
            wrist,
            wrist + self.forearm * Vec3::X * HAND_M,
        ]
    }

    /// Where the IMU on `segment` sits: mid-segment.
    fn sensor_position(&self, side: Side, segment: Segment) -> Vec3 {
        let [shoulder, elbow, ..] = self.joints(side);
        match segment {
            Segment::UpperArm => shoulder + self.upper_arm * Vec3::X * (0.5 * UPPER_ARM_M),
            Segment::Forearm => elbow + self.forearm * Vec3::X * (0.5 * FOREARM_M),
        }
    }

    fn segment(&self, segment: Segment) -> Quat {
        match segment {
            Segment::UpperArm => self.upper_arm,
            Segment::Forearm => self.forearm,
        }
    }
}

/// The shoulder of the arm `side`: facing the camera, the user's left is the camera's −x.
pub fn shoulder(side: Side) -> Vec3 {
    match side {
        Side::Left => Vec3::new(-0.19, 0.45, 2.0),
        Side::Right => Vec3::new(0.19, 0.45, 2.0),
    }
}

/// The T-pose segment frame: x outward, y up.
pub fn t_pose_segment(side: Side) -> Quat {
    let x = match side {
        Side::Left => Vec3::NEG_X,
        Side::Right => Vec3::X,
    };
    Quat::from_mat3(&Mat3::from_cols(x, Vec3::Y, x.cross(Vec3::Y)))
}

/// A T-pose segment turned down in the frontal plane (about the camera's z) by `deg` degrees:
/// 90° hangs it straight down.
pub fn lowered(side: Side, deg: f32) -> Quat {
    let sign = match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    };
    Quat::from_rotation_z(sign * deg.to_radians()) * t_pose_segment(side)
}

/// 0 before `start`, 1 after `end`, a smooth ramp between.
pub fn ramp(t: f64, start: f64, end: f64) -> f32 {
    let x = ((t - start) / (end - start)).clamp(0.0, 1.0);
    (x * x * (3.0 - 2.0 * x)) as f32
}

/// A number in [−1, 1) fixed by `seed` (SplitMix64).
fn uniform(seed: u64) -> f32 {
    let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    ((z >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Each device's strap roll about the bone, rad: calibration must find it.
fn strap_roll(device_id: u32) -> f32 {
    0.4 + 0.9 * device_id as f32
}

/// A user moving as `motion` says, seen by a camera `kinect_latency_s` late.
pub struct Synthetic<M> {
    pub motion: M,
    pub kinect_latency_s: f64,
    /// The user's rotation away from the camera (about the vertical through the shoulder
    /// centre), degrees: the angle α of the paper's eq. 1. It turns the frames only: an IMU's
    /// readings do not change when the whole body turns about the vertical.
    pub facing_deg: f32,
    /// Standard deviation of each arm joint's position in a frame, m, per axis (uniform noise,
    /// the same for a given frame and joint on every run).
    pub kinect_noise_m: f32,
    pub kinect_hz: f64,
    pub imu_hz: f64,
    pub placements: Vec<ImuPlacement>,
}

impl<M: Fn(f64) -> [ArmTruth; 2]> Synthetic<M> {
    /// Both arms wearing two IMUs each, Kinect v1's 60 ms latency, 30 Hz frames, 100 Hz samples.
    pub fn new(motion: M) -> Synthetic<M> {
        Synthetic {
            motion,
            kinect_latency_s: 0.06,
            facing_deg: 0.0,
            kinect_noise_m: 0.0,
            kinect_hz: 30.0,
            imu_hz: 100.0,
            placements: ImuPlacement::both_arms(),
        }
    }

    /// The frame the camera stamps `t`: the body as it was a latency before, every joint tracked.
    pub fn frame(&self, t: f64) -> SkeletonFrame {
        let arms = (self.motion)(t - self.kinect_latency_s);
        let centre = (shoulder(Side::Left) + shoulder(Side::Right)) * 0.5;
        let turn = Quat::from_rotation_y(self.facing_deg.to_radians());
        let seen = |p: Vec3| centre + turn * (p - centre);
        let mut frame = SkeletonFrame::empty(t, 1);
        for side in [Side::Left, Side::Right] {
            let joints = arms[side as usize].joints(side);
            let ids = [
                JointId::shoulder(side),
                JointId::elbow(side),
                JointId::wrist(side),
                JointId::hand(side),
            ];
            for (id, p) in ids.into_iter().zip(joints) {
                let noise = Vec3::from_array(std::array::from_fn(|axis| {
                    let seed = (t * 1e4).round() as u64 * 64 + id as u64 * 3 + axis as u64;
                    uniform(seed) * 3f32.sqrt() * self.kinect_noise_m
                }));
                *frame.joint_mut(id) = Joint::tracked(seen(p) + noise);
            }
        }
        *frame.joint_mut(JointId::ShoulderCenter) = Joint::tracked(centre);
        *frame.joint_mut(JointId::Head) = Joint::tracked(centre + Vec3::Y * 0.2);
        *frame.joint_mut(JointId::Spine) = Joint::tracked(centre - Vec3::Y * 0.3);
        frame
    }

    /// The sample of the IMU `placement` at `t`, its gyroscope the rate over the `dt` before.
    pub fn sample(&self, placement: ImuPlacement, t: f64, dt: f64) -> ImuSample {
        let (side, segment) = (placement.side, placement.segment);
        let strap = Quat::from_rotation_x(strap_roll(placement.device_id));
        let sensor_at = |t: f64| (self.motion)(t)[side as usize].segment(segment) * strap;
        let position_at = |t: f64| (self.motion)(t)[side as usize].sensor_position(side, segment);
        let sensor_to_camera = sensor_at(t);
        // Body rate: the turn from the previous sample to this one, in the sensor's frame.
        let (axis, angle) = (sensor_at(t - dt).inverse() * sensor_to_camera).to_axis_angle();
        // The short way round (a quaternion and its negative are one rotation).
        let angle = if angle > std::f32::consts::PI {
            angle - std::f32::consts::TAU
        } else {
            angle
        };
        let h = 1e-3;
        let acceleration =
            (position_at(t + h) - position_at(t) * 2.0 + position_at(t - h)) / (h * h) as f32;
        let specific_force = acceleration + Vec3::Y * STANDARD_GRAVITY;
        ImuSample {
            timestamp: t,
            device_id: placement.device_id,
            accel: sensor_to_camera.inverse() * specific_force,
            gyro: axis * (angle / dt as f32),
            temperature_c: None,
        }
    }

    /// What a device that fuses its own orientation would send for `placement` at `t`: the true
    /// sensor orientation in a z-up earth frame whose heading is the device's own (turned
    /// `device_heading_rad` from the camera's), and the linear acceleration in the sensor frame.
    pub fn orientation(
        &self,
        placement: ImuPlacement,
        t: f64,
        device_heading_rad: f32,
    ) -> OrientationSample {
        let raw = self.sample(placement, t, 1.0 / self.imu_hz);
        let (side, segment) = (placement.side, placement.segment);
        let strap = Quat::from_rotation_x(strap_roll(placement.device_id));
        let sensor_to_camera = (self.motion)(t)[side as usize].segment(segment) * strap;
        let sensor_to_earth = Quat::from_rotation_z(device_heading_rad)
            * earth_to_camera_tilt().inverse()
            * sensor_to_camera;
        let gravity_in_sensor = sensor_to_camera.inverse() * Vec3::Y * STANDARD_GRAVITY;
        OrientationSample {
            timestamp: t,
            device_id: placement.device_id,
            orientation: sensor_to_earth.normalize(),
            acceleration: Some(raw.accel - gravity_in_sensor),
            rotation_rate: None,
        }
    }

    /// Every frame and sample from 0 to `duration_s`, in time order (samples first at a tie).
    pub fn events(&self, duration_s: f64) -> Vec<SensorEvent> {
        let mut events = Vec::new();
        let dt = 1.0 / self.imu_hz;
        for k in 0..=(duration_s * self.imu_hz) as u32 {
            let t = f64::from(k) * dt;
            for placement in &self.placements {
                events.push(SensorEvent::Imu(self.sample(*placement, t, dt)));
            }
        }
        for k in 0..=(duration_s * self.kinect_hz) as u32 {
            let t = f64::from(k) / self.kinect_hz;
            events.push(SensorEvent::Skeleton(Box::new(self.frame(t))));
        }
        in_time_order(&mut events);
        events
    }
}

/// Sorts a stream by time, samples before frames at a tie (the sort is stable).
pub fn in_time_order(events: &mut [SensorEvent]) {
    events.sort_by(|a, b| {
        let rank = |e: &SensorEvent| matches!(e, SensorEvent::Skeleton(_));
        a.timestamp()
            .total_cmp(&b.timestamp())
            .then(rank(a).cmp(&rank(b)))
    });
}

/// Both arms in T-pose throughout.
pub fn still(_t: f64) -> [ArmTruth; 2] {
    [ArmTruth::t_pose(Side::Left), ArmTruth::t_pose(Side::Right)]
}

/// The angle between two directions, degrees.
pub fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    a.angle_between(b).to_degrees()
}
