//! The IMU-only back end (`imu_only`): the paper's IMU path alone, with no camera after
//! calibration.
//!
//! Each IMU's channel runs the paper's stages: the accelerometer corrected for temperature
//! (eq. 4), the gyroscope's bias removed at rest [§3], the orientation from Madgwick's filter
//! [§4.2]; calibration then aligns it to its segment, the one use this method makes of Kinect
//! (its depth through the inverted error model). The chain of segments hangs on the shoulder
//! where calibration found it, with the calibrated bone lengths. It shows what the IMUs know by
//! themselves: each segment's full rotation, roll about the bone included, which Kinect lacks; but
//! no position, so a trunk that moves is not followed, and a heading that no camera corrects: a
//! 6-axis IMU cannot observe rotation about gravity [§3], and nothing finds it again after a gap.

use glam::{Quat, Vec3};

use super::calibration::ArmCalibration;
use super::imu_channel::ImuChannel;
use super::{ArmPose, PoseSource};

/// The IMU-only back end's state of one calibrated arm: where its chain hangs and how long its
/// bones are, fixed at calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ImuChain {
    shoulder: Vec3,
    /// Upper arm, forearm and hand, m.
    lengths: [f32; 3],
}

impl ImuChain {
    /// The chain the calibration measured.
    pub fn from_calibration(cal: &ArmCalibration) -> ImuChain {
        ImuChain {
            shoulder: cal.shoulder,
            lengths: [cal.upper_arm_m, cal.forearm_m, cal.hand_m],
        }
    }

    /// The arm at `timestamp` from both segments' rotations (segment frame to camera space), or
    /// `None` unless both segments' IMUs give one: there is nothing else to go on.
    pub fn pose(
        &self,
        upper_arm: Option<Quat>,
        forearm: Option<Quat>,
        timestamp: f64,
    ) -> Option<ArmPose> {
        Some(ArmPose::chain(
            timestamp,
            self.shoulder,
            upper_arm?,
            forearm?,
            self.lengths,
            PoseSource::Imu,
        ))
    }
}

/// A channel back after a gap restarts its filter, and waits for Kinect to find its heading
/// again; with no camera to find it, this method goes on at once with the restarted filter's.
pub(super) fn go_on_after_gap(channel: &mut ImuChannel) {
    channel.resumed = false;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LimbFuseConfig;
    use crate::fusion::synthetic::{self, ArmTruth, Synthetic};
    use crate::fusion::{FusionMethod, LimbTracker};
    use crate::{ImuPlacement, SensorEvent, Side};

    #[test]
    fn the_chain_hangs_both_segments_on_the_calibrated_shoulder() {
        let cal = ArmCalibration {
            shoulder: Vec3::new(-0.2, 0.4, 2.1),
            upper_arm_m: 0.3,
            forearm_m: 0.25,
            hand_m: 0.08,
            upper_arm_direction: Vec3::NEG_X,
            forearm_direction: Vec3::NEG_X,
            outward: Vec3::NEG_X,
            still_until_s: 2.0,
        };
        let chain = ImuChain::from_calibration(&cal);
        // Upper arm straight forward (toward the camera), forearm straight up.
        let upper = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let fore = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let pose = chain.pose(Some(upper), Some(fore), 7.0).unwrap();
        assert_eq!(pose.timestamp, 7.0);
        assert_eq!(pose.shoulder, cal.shoulder);
        assert!(pose.elbow.distance(Vec3::new(-0.2, 0.4, 1.8)) < 1e-6);
        assert!(pose.wrist.distance(Vec3::new(-0.2, 0.65, 1.8)) < 1e-6);
        assert!(pose.hand.distance(Vec3::new(-0.2, 0.73, 1.8)) < 1e-6);
        assert_eq!((pose.upper_arm, pose.forearm), (upper, fore));
        assert_eq!(pose.source, PoseSource::Imu);
        // Nothing else to go on without either segment.
        assert_eq!(chain.pose(None, Some(fore), 7.0), None);
        assert_eq!(chain.pose(Some(upper), None, 7.0), None);
    }

    /// Calibrated in T-pose, the forearms lowered 90° from 3.5 s to 5 s and held; the camera
    /// goes on showing the T-pose.
    fn lowering_forearms(drop_sample: impl Fn(&crate::ImuSample) -> bool) -> Vec<SensorEvent> {
        let imus = Synthetic::new(|t| {
            let deg = 90.0 * synthetic::ramp(t, 3.5, 5.0);
            [Side::Left, Side::Right].map(|side| ArmTruth {
                forearm: synthetic::lowered(side, deg),
                ..ArmTruth::t_pose(side)
            })
        });
        let camera = Synthetic::new(synthetic::still);
        let mut events: Vec<SensorEvent> = imus
            .events(6.5)
            .into_iter()
            .filter(|e| matches!(e, SensorEvent::Imu(s) if !drop_sample(s)))
            .collect();
        events.extend(
            camera
                .events(6.5)
                .into_iter()
                .filter(|e| matches!(e, SensorEvent::Skeleton(_))),
        );
        synthetic::in_time_order(&mut events);
        events
    }

    fn tracker() -> LimbTracker {
        LimbTracker::new(
            FusionMethod::ImuOnly,
            &LimbFuseConfig::default(),
            &ImuPlacement::both_arms(),
        )
    }

    #[test]
    fn imu_only_follows_a_known_rotation_whatever_the_camera_shows() {
        let mut tracker = tracker();
        for event in lowering_forearms(|_| false) {
            if event.timestamp() < 1.0 {
                assert_eq!(tracker.arm(Side::Left), None, "nothing before calibration");
            }
            tracker.process(&event);
        }
        assert!(tracker.is_calibrated());
        for side in [Side::Left, Side::Right] {
            let pose = tracker.arm(side).unwrap();
            let truth = ArmTruth {
                forearm: synthetic::lowered(side, 90.0),
                ..ArmTruth::t_pose(side)
            };
            let [shoulder, elbow, wrist, _] = truth.joints(side);
            assert_eq!(pose.source, PoseSource::Imu);
            assert!(pose.timestamp > 6.49);
            // The shoulder where calibration found it (through the Kinect path's depth
            // correction), the bones as the IMUs turned them.
            let cal = tracker.arms[side as usize].calibration.unwrap();
            assert_eq!(pose.shoulder, cal.shoulder);
            assert!(cal.shoulder.distance(shoulder) < 0.02);
            let upper = pose.elbow - pose.shoulder;
            let fore = pose.wrist - pose.elbow;
            // Noise-free samples: Madgwick's filter follows them all but exactly.
            assert!(upper.distance(elbow - shoulder) < 1e-3, "{side:?} {upper}");
            assert!(fore.distance(wrist - elbow) < 1e-3, "{side:?} {fore}");
            assert!(synthetic::angle_deg(pose.forearm * Vec3::X, Vec3::NEG_Y) < 0.5);
            // The roll too: the forearm's y, up in T-pose, turned outward with it.
            let outward = truth.upper_arm * Vec3::X;
            assert!(synthetic::angle_deg(pose.forearm * Vec3::Y, outward) < 0.5);
        }
    }

    #[test]
    fn back_after_a_gap_it_goes_on_with_the_restarted_filter() {
        let mut tracker = tracker();
        // The left forearm's IMU (device 1) silent from 5.0 s to 6.2 s.
        let silent = |s: &crate::ImuSample| s.device_id == 1 && (5.0..6.2).contains(&s.timestamp);
        for event in lowering_forearms(silent) {
            tracker.process(&event);
            let t = event.timestamp();
            if (5.5..6.2).contains(&t) {
                // Held as it was when the IMU went quiet (it ages into `Predicted`).
                assert!(tracker.arm(Side::Left).unwrap().timestamp < 5.3, "{t}");
            }
        }
        let channel = &tracker.imus()[1];
        assert!(!channel.resumed, "no camera to wait for");
        assert!(tracker.arm(Side::Left).unwrap().timestamp > 6.49);
    }
}
