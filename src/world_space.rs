//! From Kinect camera space to the Bevy world, in one place.
//!
//! Camera space is the Kinect SDK's (see the `limbfuse` crate): metres, +z from the sensor toward
//! the user, +y up, +x to the sensor's left. In the Bevy world the sensor sits at
//! [`SensorPose::position`] looking along −z (turned by `yaw_deg` about +y), so the user stands in
//! front of it at negative z, facing +z, as an avatar facing the game's camera would.
//!
//! With [`SensorPose::mirror`] (the default) the pose is the user's mirror image, as users facing a
//! screen expect: raise your right hand and the avatar raises the hand on the same side of the
//! screen, which is its left. The pose's left arm is then the user's right arm, reflected.

use bevy::math::{Mat3, Quat, Vec3};
use bevy::prelude::{ReflectDefault, ReflectResource, Resource};
use bevy::reflect::Reflect;
use limbfuse::Side;

/// Where the depth sensor is in the world, and whether the pose is mirrored.
#[derive(Reflect, Resource, Debug, Clone, Copy, PartialEq)]
#[reflect(Resource, Debug, Default, PartialEq)]
pub struct SensorPose {
    /// The sensor's position in the world, metres (default: 1 m above the origin).
    pub position: Vec3,
    /// Rotation of the sensor about the world's +y, degrees (0: looking along −z).
    pub yaw_deg: f32,
    /// The sensor's elevation, degrees, positive looking up (Kinect's motorised tilt).
    pub tilt_deg: f32,
    /// Show the user's mirror image.
    pub mirror: bool,
}

impl Default for SensorPose {
    fn default() -> Self {
        SensorPose {
            position: Vec3::new(0.0, 1.0, 0.0),
            yaw_deg: 0.0,
            tilt_deg: 0.0,
            mirror: true,
        }
    }
}

impl SensorPose {
    /// Camera space to world, for directions.
    fn rotation(&self) -> Quat {
        // Half a turn about y takes camera (x, y, z) to world (−x, y, −z): the sensor looks along
        // world −z, and its left (camera +x) is world −x.
        Quat::from_rotation_y(self.yaw_deg.to_radians())
            * Quat::from_rotation_y(std::f32::consts::PI)
            * Quat::from_rotation_x(-self.tilt_deg.to_radians())
    }

    fn reflect(&self, v: Vec3) -> Vec3 {
        if self.mirror {
            Vec3::new(-v.x, v.y, v.z)
        } else {
            v
        }
    }

    /// A camera-space point in the world.
    ///
    /// ```
    /// use bevy::math::Vec3;
    /// use bevy_limbfuse::world_space::SensorPose;
    ///
    /// let sensor = SensorPose { mirror: false, ..SensorPose::default() };
    /// // 2 m in front of the sensor, at its height.
    /// assert!(sensor.point(Vec3::new(0.0, 0.0, 2.0)).distance(Vec3::new(0.0, 1.0, -2.0)) < 1e-6);
    /// ```
    pub fn point(&self, camera: Vec3) -> Vec3 {
        self.position + self.rotation() * self.reflect(camera)
    }

    /// A camera-space direction in the world.
    pub fn direction(&self, camera: Vec3) -> Vec3 {
        self.rotation() * self.reflect(camera)
    }

    /// A segment rotation (segment frame to camera space) as a segment rotation in the world:
    /// its x axis still runs along the bone and its y axis is still the segment's "up".
    pub fn segment_rotation(&self, camera: Quat) -> Quat {
        let x = self.direction(camera * Vec3::X);
        let y = self.direction(camera * Vec3::Y);
        Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y))).normalize()
    }

    /// Which of the pose's arms the user's arm `side` drives.
    pub fn arm_of(&self, side: Side) -> Side {
        match (self.mirror, side) {
            (false, s) => s,
            (true, Side::Left) => Side::Right,
            (true, Side::Right) => Side::Left,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_users_left_hand_is_on_the_worlds_left_seen_from_the_sensor() {
        // Camera +x is the sensor's left; looking along world −z from behind the sensor, the
        // sensor's left is world −x.
        let plain = SensorPose {
            mirror: false,
            ..SensorPose::default()
        };
        let p = plain.point(Vec3::new(0.5, 0.0, 2.0));
        assert!(p.distance(Vec3::new(-0.5, 1.0, -2.0)) < 1e-6, "{p}");
        let mirrored = SensorPose::default();
        assert!(
            mirrored
                .point(Vec3::new(0.5, 0.0, 2.0))
                .distance(Vec3::new(0.5, 1.0, -2.0))
                < 1e-6
        );
        assert_eq!(mirrored.arm_of(Side::Left), Side::Right);
        assert_eq!(plain.arm_of(Side::Left), Side::Left);
    }

    #[test]
    fn tilt_and_yaw_turn_the_view() {
        let up = SensorPose {
            tilt_deg: 30.0,
            mirror: false,
            ..SensorPose::default()
        };
        let p = up.point(Vec3::new(0.0, 0.0, 2.0));
        assert!(
            (p.y - (1.0 + 2.0 * 30f32.to_radians().sin())).abs() < 1e-5,
            "{p}"
        );
        let turned = SensorPose {
            yaw_deg: 90.0,
            mirror: false,
            ..SensorPose::default()
        };
        assert!(
            turned
                .point(Vec3::new(0.0, 0.0, 2.0))
                .distance(Vec3::new(-2.0, 1.0, 0.0))
                < 1e-5
        );
    }

    #[test]
    fn segment_rotations_stay_proper_under_the_mirror() {
        let sensor = SensorPose::default();
        let q = Quat::from_euler(bevy::math::EulerRot::XYZ, 0.3, 0.7, -0.2);
        let w = sensor.segment_rotation(q);
        assert!((w.length() - 1.0).abs() < 1e-5);
        assert!((w * Vec3::X).distance(sensor.direction(q * Vec3::X)) < 1e-5);
        assert!((w * Vec3::Y).distance(sensor.direction(q * Vec3::Y)) < 1e-5);
    }
}
