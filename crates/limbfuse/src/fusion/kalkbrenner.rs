//! The position-based back end: Kalkbrenner et al.'s fusion as the paper re-implemented it
//! [§4.3] (`kalkbrenner`), and the paper's own method built on it (`compensated`).
//!
//! Each of the elbow and the wrist has a Kalman filter on its position
//! ([`super::position_kalman`]). Between frames, the IMU chain predicts it: the joint moves as the
//! IMU-driven chain of calibrated bones moved since the last sample, and its variance grows. At
//! each frame Kinect's joint is the measurement; then both joints are put back on the calibrated
//! bone lengths, from Kinect's shoulder.
//!
//! The paper's method runs the same filter on better inputs, its corrections of both devices:
//! depth (eq. 3) and the joint filter [§4.1] on Kinect's side, temperature (eq. 4) on the IMUs'.
//! And it decreases "importance of Kinect measurements if user was considerably rotated to the
//! camera" [§4.3]: while the facing gate [§4.1] says the camera is unreliable, Kinect's weight is
//! lowered to [`super::FusionConfig::turned_away_weight`]. The paper reports 2.9 cm (elbow) and
//! 3.6 cm (wrist) for Kalkbrenner's method, 2.6 cm and 3.2 cm for its own (Table 1).
//!
//! An arm without IMUs on both segments has nothing to predict with: it follows the camera.

use glam::{Quat, Vec3};

use super::calibration::ArmCalibration;
use super::kinect_only::KinectArm;
use super::position_kalman::JointKalman;
use super::{ArmPose, FusionConfig, PoseSource};
use crate::skeleton::TrackingState;

/// The position back end's state of one calibrated arm with both IMUs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct KalkbrennerArm {
    elbow: JointKalman,
    wrist: JointKalman,
    /// The IMU chain's bone directions (upper arm, forearm) at the last prediction, and its time.
    last_directions: Option<(Vec3, Vec3, f64)>,
}

impl KalkbrennerArm {
    /// Both joints where Kinect saw them at calibration, as uncertain as a Kinect joint.
    pub fn new(k: &KinectArm, config: &FusionConfig) -> KalkbrennerArm {
        let variance = config.kinect_sigma_m.powi(2);
        KalkbrennerArm {
            elbow: JointKalman::new(k.elbow, variance),
            wrist: JointKalman::new(k.wrist, variance),
            last_directions: None,
        }
    }

    /// The prediction, at each IMU sample: each joint moves as the chain of calibrated bones
    /// turned by the segments' rotations `upper` and `fore` moved it since the last sample, and
    /// its variance grows by `q Δt`. Returns the pose, on `k`'s shoulder.
    pub fn predict(
        &mut self,
        cal: &ArmCalibration,
        k: &KinectArm,
        (upper, fore): (Quat, Quat),
        q: f32,
        timestamp: f64,
    ) -> ArmPose {
        let (u, f) = (upper * Vec3::X, fore * Vec3::X);
        if let Some((u0, f0, t0)) = self.last_directions {
            let dt = (timestamp - t0) as f32;
            let d_elbow = (u - u0) * cal.upper_arm_m;
            let d_wrist = d_elbow + (f - f0) * cal.forearm_m;
            self.elbow.predict(d_elbow, q, dt);
            self.wrist.predict(d_wrist, q, dt);
        }
        self.last_directions = Some((u, f, timestamp));
        self.pose(cal, k, (upper, fore), timestamp)
    }

    /// The correction, at each frame: Kinect's elbow and wrist (`k`) as measurements of variance
    /// `variance(state)` (none for a joint not tracked), then both joints back on the calibrated
    /// bone lengths from Kinect's shoulder. Returns the pose where the segments' rotations are
    /// known.
    pub fn correct(
        &mut self,
        cal: &ArmCalibration,
        k: &KinectArm,
        variance: impl Fn(TrackingState) -> Option<f32>,
        segments: Option<(Quat, Quat)>,
        timestamp: f64,
    ) -> Option<ArmPose> {
        if let Some(r) = variance(k.elbow_state) {
            self.elbow.update(k.elbow, r);
        }
        if let Some(r) = variance(k.wrist_state) {
            self.wrist.update(k.wrist, r);
        }
        // Bone lengths stay those of the calibration.
        let (e, w) = (&mut self.elbow, &mut self.wrist);
        e.position = k.shoulder + (e.position - k.shoulder).normalize_or_zero() * cal.upper_arm_m;
        w.position = e.position + (w.position - e.position).normalize_or_zero() * cal.forearm_m;
        segments.map(|segments| self.pose(cal, k, segments, timestamp))
    }

    fn pose(
        &self,
        cal: &ArmCalibration,
        k: &KinectArm,
        (upper, fore): (Quat, Quat),
        timestamp: f64,
    ) -> ArmPose {
        ArmPose {
            timestamp,
            shoulder: k.shoulder,
            elbow: self.elbow.position,
            wrist: self.wrist.position,
            hand: self.wrist.position + fore * Vec3::X * cal.hand_m,
            upper_arm: upper,
            forearm: fore,
            source: PoseSource::Fused,
        }
    }
}

/// The variance of a Kinect joint as a measurement, m²: `σ² / w`, where the weight `w` is
/// [`FusionConfig::inferred_weight`] for an inferred joint and, while the user is `turned_away`
/// (the paper's method only), lowered by [`FusionConfig::turned_away_weight`]. `None` for a joint
/// not tracked: it says nothing.
pub(super) fn measurement_variance(
    config: &FusionConfig,
    state: TrackingState,
    turned_away: bool,
) -> Option<f32> {
    let sigma2 = config.kinect_sigma_m.powi(2);
    let weight = if turned_away {
        config.turned_away_weight
    } else {
        1.0
    };
    match state {
        TrackingState::Tracked => Some(sigma2 / weight),
        TrackingState::Inferred => Some(sigma2 / (weight * config.inferred_weight)),
        TrackingState::NotTracked => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LimbFuseConfig;
    use crate::fusion::synthetic::{self, ArmTruth, Synthetic};
    use crate::fusion::{ArmBackEnd, FusionMethod, LimbTracker};
    use crate::skeleton::{Joint, JointId, Side, SkeletonFrame};
    use crate::{ImuPlacement, SensorEvent};

    fn t_pose_arm() -> (KinectArm, ArmCalibration) {
        let mut frame = SkeletonFrame::empty(0.0, 1);
        let [s, e, w, h] = ArmTruth::t_pose(Side::Left).joints(Side::Left);
        for (id, p) in [
            (JointId::ShoulderLeft, s),
            (JointId::ElbowLeft, e),
            (JointId::WristLeft, w),
            (JointId::HandLeft, h),
        ] {
            *frame.joint_mut(id) = Joint::tracked(p);
        }
        let k = KinectArm::from_frame(&frame, Side::Left).unwrap();
        let cal = ArmCalibration {
            shoulder: s,
            upper_arm_m: synthetic::UPPER_ARM_M,
            forearm_m: synthetic::FOREARM_M,
            hand_m: synthetic::HAND_M,
            upper_arm_direction: Vec3::NEG_X,
            forearm_direction: Vec3::NEG_X,
            outward: Vec3::NEG_X,
            still_until_s: 0.0,
        };
        (k, cal)
    }

    #[test]
    fn the_prediction_moves_the_joints_as_the_imu_chain_moves() {
        let (k, cal) = t_pose_arm();
        let config = FusionConfig::default();
        let mut arm = KalkbrennerArm::new(&k, &config);
        assert_eq!(arm.elbow.variance, 0.02f32.powi(2));
        let t_pose = synthetic::t_pose_segment(Side::Left);
        let first = arm.predict(&cal, &k, (t_pose, t_pose), 0.01, 1.0);
        assert_eq!(
            (first.elbow, first.wrist),
            (k.elbow, k.wrist),
            "nothing moved yet"
        );
        // The forearm turns straight down in 0.1 s: the wrist follows the chain, the elbow stays.
        let down = synthetic::lowered(Side::Left, 90.0);
        let pose = arm.predict(&cal, &k, (t_pose, down), 0.01, 1.1);
        assert_eq!(pose.elbow, k.elbow);
        let wrist = k.elbow + Vec3::NEG_Y * synthetic::FOREARM_M;
        assert!(pose.wrist.distance(wrist) < 1e-6, "{}", pose.wrist);
        assert!(pose.hand.distance(wrist + Vec3::NEG_Y * synthetic::HAND_M) < 1e-6);
        assert!((arm.wrist.variance - (0.0004 + 0.01 * 0.1)).abs() < 1e-7);
        assert_eq!(pose.shoulder, k.shoulder);
        assert_eq!((pose.upper_arm, pose.forearm), (t_pose, down));
        assert_eq!((pose.timestamp, pose.source), (1.1, PoseSource::Fused));
    }

    #[test]
    fn the_correction_weighs_kinect_by_the_variances_and_keeps_the_bone_lengths() {
        let (k, cal) = t_pose_arm();
        let config = FusionConfig::default();
        let mut arm = KalkbrennerArm::new(&k, &config);
        // The filter has the elbow 10 cm high, as uncertain as Kinect's elbow: the gain is ½.
        arm.elbow.position += Vec3::Y * 0.1;
        let sigma2 = arm.elbow.variance;
        let pose = arm.correct(&cal, &k, |_| Some(sigma2), None, 2.0);
        assert_eq!(pose, None, "no pose without the segments' rotations");
        let halfway = k.elbow + Vec3::Y * 0.05;
        let elbow = k.shoulder + (halfway - k.shoulder).normalize() * cal.upper_arm_m;
        assert!(arm.elbow.position.distance(elbow) < 1e-6);
        assert!((arm.elbow.variance - sigma2 / 2.0).abs() < 1e-9);
        // The wrist, moved with the elbow's projection, sits a forearm from it.
        let forearm = arm.wrist.position.distance(arm.elbow.position);
        assert!((forearm - cal.forearm_m).abs() < 1e-6);
        // A joint not tracked is no measurement: only the lengths are enforced.
        let before = arm;
        let t_pose = synthetic::t_pose_segment(Side::Left);
        let pose = arm.correct(&cal, &k, |_| None, Some((t_pose, t_pose)), 2.1);
        assert_eq!(arm.elbow.variance, before.elbow.variance);
        assert!(arm.elbow.position.distance(before.elbow.position) < 1e-6);
        assert_eq!(pose.unwrap().elbow, arm.elbow.position);
    }

    #[test]
    fn kinect_weighs_less_when_inferred_and_when_turned_away() {
        let config = FusionConfig::default();
        let sigma2 = config.kinect_sigma_m.powi(2);
        let r = |state, turned| measurement_variance(&config, state, turned);
        assert_eq!(r(TrackingState::Tracked, false), Some(sigma2));
        assert_eq!(r(TrackingState::Inferred, false), Some(sigma2 / 0.25));
        assert_eq!(r(TrackingState::Tracked, true), Some(sigma2 / 0.01));
        assert_eq!(
            r(TrackingState::Inferred, true),
            Some(sigma2 / (0.01 * 0.25))
        );
        assert_eq!(r(TrackingState::NotTracked, false), None);
    }

    /// A still T-pose, the user turned `facing_deg` from the camera. After calibration the
    /// left elbow's filter is knocked 10 cm up; returns its distance at each frame since from
    /// the elbow the method's Kinect path shows.
    fn recovery(method: FusionMethod, facing_deg: f32) -> Vec<f32> {
        let mut session = Synthetic::new(synthetic::still);
        session.facing_deg = facing_deg;
        let config = LimbFuseConfig::default();
        let mut tracker = LimbTracker::new(method, &config, &ImuPlacement::both_arms());
        let mut errors = Vec::new();
        for event in session.events(5.0) {
            tracker.process(&event);
            let SensorEvent::Skeleton(frame) = event else {
                continue;
            };
            let seen = tracker.arms[0].kinect.unwrap().elbow;
            let ArmBackEnd::Kalkbrenner(Some(arm)) = &mut tracker.arms[0].back_end else {
                continue;
            };
            if frame.timestamp >= 3.0 {
                if errors.is_empty() {
                    arm.elbow.position += Vec3::Y * 0.1;
                }
                errors.push(arm.elbow.position.distance(seen));
            }
        }
        errors
    }

    #[test]
    fn an_arm_without_imus_follows_the_camera_corrected() {
        // The left arm wears both IMUs, the right none; the user stands 3.5 m away, where eq. 3
        // moves depth by 8 cm.
        let away = Vec3::new(0.0, 0.0, 1.5);
        let mut events = Synthetic::new(synthetic::still).events(4.0);
        for event in events.iter_mut() {
            if let SensorEvent::Skeleton(frame) = event {
                frame.joints.iter_mut().for_each(|j| j.position += away)
            }
        }
        events.retain(|e| !matches!(e, SensorEvent::Imu(s) if s.device_id >= 2));
        let placements = &ImuPlacement::both_arms()[..2];
        for method in [FusionMethod::Kalkbrenner, FusionMethod::Compensated] {
            let mut tracker = LimbTracker::new(method, &LimbFuseConfig::default(), placements);
            events.iter().for_each(|e| tracker.process(e));
            let right = tracker.arm(Side::Right).unwrap();
            assert_eq!(right.source, PoseSource::Kinect);
            let raw = synthetic::shoulder(Side::Right).z + away.z;
            let corrected = crate::depth::DepthCorrection::default().corrected_depth(raw.into());
            assert!(
                (right.shoulder.z - corrected as f32).abs() < 1e-4,
                "{}",
                right.shoulder.z
            );
            assert_eq!(tracker.arm(Side::Left).unwrap().source, PoseSource::Fused);
        }
        // Kalkbrenner's own Kinect path stays raw: only the bare arm is corrected.
        let mut tracker = LimbTracker::new(
            FusionMethod::Kalkbrenner,
            &LimbFuseConfig::default(),
            placements,
        );
        events.iter().for_each(|e| tracker.process(e));
        let frame = tracker.corrected_frame().unwrap();
        assert_eq!(frame.joint(JointId::ShoulderRight).position.z, 3.5);
    }

    #[test]
    fn the_position_filter_converges_to_a_still_arm() {
        let errors = recovery(FusionMethod::Kalkbrenner, 0.0);
        assert!((errors[0] - 0.1).abs() < 0.01, "{}", errors[0]);
        // Kinect's elbow pulls it back a third of the way or more each frame.
        for pair in errors[1..10].windows(2) {
            assert!(pair[1] < 0.75 * pair[0], "{errors:?}");
        }
        assert!(errors[30] < 1e-4, "{}", errors[30]);
    }

    #[test]
    fn on_a_still_arm_the_filter_smooths_kinects_noise() {
        // Kinect's joints jitter by 1.5 cm per axis; the IMUs say the arm is still.
        let mut session = Synthetic::new(synthetic::still);
        session.kinect_noise_m = 0.015;
        let truth = ArmTruth::t_pose(Side::Left).joints(Side::Left);
        let mut tracker = LimbTracker::new(
            FusionMethod::Kalkbrenner,
            &LimbFuseConfig::default(),
            &ImuPlacement::both_arms(),
        );
        let (mut fused, mut seen, mut frames) = (0.0, 0.0, 0);
        for event in session.events(10.0) {
            tracker.process(&event);
            let SensorEvent::Skeleton(frame) = event else {
                continue;
            };
            if frame.timestamp > 4.0 {
                let pose = tracker.arm(Side::Left).unwrap();
                assert_eq!(pose.source, PoseSource::Fused);
                fused += pose.wrist.distance_squared(truth[2]);
                seen += frame
                    .joint(JointId::WristLeft)
                    .position
                    .distance_squared(truth[2]);
                frames += 1;
            }
        }
        let rms = |sum: f32| (sum / frames as f32).sqrt();
        let (fused, seen) = (rms(fused), rms(seen));
        // Not by the filter's full gain: the bones hang on Kinect's shoulder, as noisy.
        assert!(fused < 0.8 * seen, "fused {fused} m, Kinect {seen} m");
    }

    #[test]
    fn turned_away_the_papers_method_barely_listens_to_kinect() {
        // Turned 70°, past the paper's 50°: the facing gate says the camera is unreliable.
        let kalkbrenner = recovery(FusionMethod::Kalkbrenner, 70.0);
        let compensated = recovery(FusionMethod::Compensated, 70.0);
        assert!(kalkbrenner[10] < 0.01, "{}", kalkbrenner[10]);
        assert!(compensated[10] > 0.5 * compensated[0], "{compensated:?}");
        // Facing the camera, both listen alike.
        let facing = recovery(FusionMethod::Compensated, 0.0);
        assert!(facing[10] < 0.01, "{}", facing[10]);
    }
}
