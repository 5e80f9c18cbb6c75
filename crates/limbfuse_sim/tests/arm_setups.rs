//! Any arm configuration: each arm calibrates on its own, an arm without IMUs follows the camera,
//! and calibration says what it waits for.

use limbfuse::fusion::{CalibrationWait, FusionMethod, LimbTracker, PoseSource};
use limbfuse::{ImuPlacement, JointId, LimbFuseConfig, SensorEvent, Side, TrackingState};
use limbfuse_sim::eval::{ArmsWithImus, PaperConditions, run_paper};
use limbfuse_sim::{SimConfig, simulate};

/// The defect this guards against: under `kalkbrenner` and `compensated` an arm without IMUs
/// stayed frozen at its calibration pose (11.4/22.7 cm elbow/wrist on the protocol).
#[test]
fn an_arm_without_imus_follows_the_camera_under_every_method_that_uses_it() {
    let conditions = PaperConditions {
        seed: 3,
        imus: ArmsWithImus::Left,
        ..PaperConditions::default()
    };
    let results = run_paper(&conditions, &LimbFuseConfig::default());
    let right = |method| {
        results
            .iter()
            .find(|r| r.method == method)
            .and_then(|r| r.arm(Side::Right))
    };
    let Some(camera) = right(FusionMethod::KinectCorrected) else {
        panic!("kinect_corrected scored the right arm");
    };
    for method in [
        FusionMethod::Kalkbrenner,
        FusionMethod::Compensated,
        FusionMethod::Limbfuse,
    ] {
        let Some(arm) = right(method) else {
            panic!("{} gave no pose for the right arm", method.name());
        };
        for (joint, got, reference) in [
            ("elbow", arm.elbow.mean_m, camera.elbow.mean_m),
            ("wrist", arm.wrist.mean_m, camera.wrist.mean_m),
        ] {
            assert!(
                got < 1.02 * reference,
                "{} right {joint}: {got:.4} m against kinect_corrected's {reference:.4} m",
                method.name()
            );
        }
    }
    assert!(
        right(FusionMethod::ImuOnly).is_none(),
        "imu_only has nothing to track an arm without IMUs with"
    );
}

fn hide_right_arm_until(events: &mut [SensorEvent], until_s: f64) {
    for event in events.iter_mut() {
        if let SensorEvent::Skeleton(frame) = event
            && frame.timestamp < until_s
        {
            for joint in [JointId::ElbowRight, JointId::WristRight, JointId::HandRight] {
                frame.joint_mut(joint).state = TrackingState::NotTracked;
            }
        }
    }
}

/// The defect this guards against: no arm calibrated unless the camera saw both, and nothing
/// said why the tracker was waiting.
#[test]
fn one_arm_calibrates_while_the_other_is_out_of_view_and_the_wait_is_said() {
    let mut session = simulate(&SimConfig::default());
    hide_right_arm_until(&mut session.events, 20.0);
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &ImuPlacement::both_arms(),
    );
    let mut left_fused_at = None;
    for event in &session.events {
        tracker.process(event);
        let t = event.timestamp();
        if t > 5.0 && t < 20.0 {
            assert_eq!(
                tracker.calibration_wait(Side::Right),
                Some(CalibrationWait::ArmNotSeen),
                "at {t:.2} s"
            );
            assert!(
                tracker.is_calibrated(),
                "the left arm's calibration is enough"
            );
            assert_eq!(tracker.calibration_wait(Side::Left), None, "at {t:.2} s");
            if left_fused_at.is_none()
                && tracker
                    .arm(Side::Left)
                    .is_some_and(|a| a.source == PoseSource::Fused)
            {
                left_fused_at = Some(t);
            }
        }
        if t > 20.5 {
            // Seen now, but the protocol moves: the arm waits to be still.
            assert_ne!(
                tracker.calibration_wait(Side::Right),
                Some(CalibrationWait::ArmNotSeen)
            );
            break;
        }
    }
    assert!(
        left_fused_at.is_some(),
        "the left arm was fused from its IMUs"
    );
    assert_eq!(tracker.calibration_wait(Side::Left), None);
}

#[test]
fn a_user_moving_from_the_start_is_told_to_hold_still() {
    // The session joined in the middle of the first move.
    let session = simulate(&SimConfig::default());
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &ImuPlacement::both_arms(),
    );
    let mut not_still_frames = 0;
    for event in session.events.iter().filter(|e| e.timestamp() > 4.2) {
        tracker.process(event);
        let t = event.timestamp();
        if matches!(event, SensorEvent::Skeleton(_)) && t < 5.4 {
            // Past the first samples (which cannot tell rest), the arm is seen moving.
            if t > 4.6 && tracker.calibration_wait(Side::Left) == Some(CalibrationWait::NotStill) {
                not_still_frames += 1;
            }
            assert!(!tracker.is_calibrated(), "no calibration on a moving arm");
        }
    }
    // 0.8 s of frames at 30 Hz, all of them in motion.
    assert!(not_still_frames >= 20, "{not_still_frames}");
}

/// A user who turns away just before the calibration window is full still calibrates from what
/// was still: with `--facing 60` the subject turns 0.5 s before the first sequence, 2.5 s into a
/// window that needs 2.5 s (and the IMUs' first samples come a frame late).
#[test]
fn a_window_cut_short_at_its_very_end_still_calibrates() {
    let conditions = PaperConditions {
        facing_deg: 60.0,
        ..PaperConditions::default()
    };
    let session = simulate(&conditions.sim_config());
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    for event in session.events.iter().filter(|e| e.timestamp() < 3.5) {
        tracker.process(event);
    }
    for side in [Side::Left, Side::Right] {
        assert_eq!(tracker.calibration_wait(side), None, "{side:?}");
    }
}
