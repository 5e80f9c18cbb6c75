//! The evaluation instrument: deterministic, and each method does what it should.

use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::{LimbFuseConfig, SensorEvent};
use limbfuse_sim::body::Facing;
use limbfuse_sim::eval::{
    ArmResult, ArmsWithImus, MethodResult, PaperConditions, TrunkCondition, evaluate, run_paper,
    run_sweep,
};
use limbfuse_sim::protocol::CalibrationPose;
use limbfuse_sim::{SimConfig, simulate};

fn get(results: &[MethodResult], method: FusionMethod) -> MethodResult {
    *results
        .iter()
        .find(|r| r.method == method)
        .expect("every method is scored")
}

#[test]
fn the_same_seed_gives_the_same_table() {
    let conditions = PaperConditions {
        seed: 21,
        ..PaperConditions::default()
    };
    let config = LimbFuseConfig::default();
    let a = run_paper(&conditions, &config);
    let b = run_paper(&conditions, &config);
    assert_eq!(a, b);
    let c = run_paper(
        &PaperConditions {
            seed: 22,
            ..conditions
        },
        &config,
    );
    assert_ne!(a, c);
}

#[test]
fn sweep_results_do_not_depend_on_threads() {
    let base = PaperConditions {
        seed: 4,
        ..PaperConditions::default()
    };
    let config = LimbFuseConfig::default();
    let sweep = run_sweep(&base, &[1.5, 2.5], &[0.0], &config);
    assert_eq!(sweep.len(), 2);
    let alone = run_paper(
        &PaperConditions {
            distance_m: 2.5,
            ..base
        },
        &config,
    );
    assert_eq!(sweep[1].results, alone);
    assert_eq!(sweep[1].conditions.distance_m, 2.5);
}

#[test]
fn each_method_improves_on_raw_kinect_where_it_should() {
    // At 2.5 m the paper's depth model is off by 5 cm, so the depth correction has work to do.
    let results = run_paper(
        &PaperConditions {
            seed: 31,
            distance_m: 2.5,
            ..PaperConditions::default()
        },
        &LimbFuseConfig::default(),
    );
    let raw = get(&results, FusionMethod::KinectRaw);
    for method in [
        FusionMethod::KinectCorrected,
        FusionMethod::Compensated,
        FusionMethod::Limbfuse,
    ] {
        let r = get(&results, method);
        assert!(
            r.total.unwrap().elbow.mean_m < raw.total.unwrap().elbow.mean_m,
            "{method:?} elbow {r:?} vs {raw:?}"
        );
        assert!(
            r.total.unwrap().wrist.mean_m < raw.total.unwrap().wrist.mean_m,
            "{method:?} wrist {r:?} vs {raw:?}"
        );
    }
    let paper = get(&results, FusionMethod::Compensated);
    let baseline = get(&results, FusionMethod::Kalkbrenner);
    assert!(
        paper.total.unwrap().elbow.mean_m < baseline.total.unwrap().elbow.mean_m
            && paper.total.unwrap().wrist.mean_m < baseline.total.unwrap().wrist.mean_m
    );

    // Kalkbrenner corrects no depth, so it improves on raw Kinect only where the depth error is
    // small (2 m), by smoothing with the IMUs.
    let near = run_paper(
        &PaperConditions {
            seed: 31,
            ..PaperConditions::default()
        },
        &LimbFuseConfig::default(),
    );
    let (raw, baseline) = (
        get(&near, FusionMethod::KinectRaw),
        get(&near, FusionMethod::Kalkbrenner),
    );
    assert!(
        baseline.total.unwrap().elbow.mean_m < raw.total.unwrap().elbow.mean_m
            && baseline.total.unwrap().wrist.mean_m < raw.total.unwrap().wrist.mean_m
    );
}

#[test]
fn limbfuse_beats_the_papers_methods_by_a_wide_margin() {
    let results = run_paper(
        &PaperConditions {
            seed: 41,
            ..PaperConditions::default()
        },
        &LimbFuseConfig::default(),
    );
    let ours = get(&results, FusionMethod::Limbfuse);
    for method in [FusionMethod::Kalkbrenner, FusionMethod::Compensated] {
        let theirs = get(&results, method);
        assert!(
            ours.total.unwrap().elbow.mean_m < 0.7 * theirs.total.unwrap().elbow.mean_m,
            "{ours:?} vs {theirs:?}"
        );
        assert!(
            ours.total.unwrap().wrist.mean_m < 0.7 * theirs.total.unwrap().wrist.mean_m,
            "{ours:?} vs {theirs:?}"
        );
    }
    // Every score is a finite, plausible distance.
    for r in &results {
        let t = r.total.expect("every method has data with four IMUs");
        for e in [t.elbow, t.wrist] {
            assert!(
                e.mean_m.is_finite() && e.mean_m > 0.001 && e.mean_m < 0.5,
                "{r:?}"
            );
            assert!(e.std_m.is_finite() && e.std_m >= 0.0);
        }
        assert!(r.frames > 3000, "{r:?}");
    }
}

#[test]
fn the_gate_turns_kinect_down_when_the_user_turns_past_50_degrees() {
    // Calibrate facing the camera, then turn to 70° between 40 s and 45 s.
    let config = SimConfig {
        seed: 51,
        facing: Facing::Keyframes(vec![(40.0, 0.0), (45.0, 70.0)]),
        ..SimConfig::default()
    };
    let session = simulate(&config);
    let mut tracker = LimbTracker::new(
        FusionMethod::Compensated,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    let (mut before, mut before_ok, mut after, mut after_ok) = (0, 0, 0, 0);
    for event in &session.events {
        tracker.process(event);
        if let SensorEvent::Skeleton(frame) = event {
            let reliable = tracker.facing().is_reliable();
            if (5.0..40.0).contains(&frame.timestamp) {
                before += 1;
                before_ok += usize::from(reliable);
            } else if frame.timestamp > 46.0 {
                after += 1;
                after_ok += usize::from(reliable);
                assert!(
                    tracker.facing().turned_away
                        || tracker.facing().unsteady
                        || tracker.facing().shoulders_not_tracked
                );
            }
        }
    }
    assert!(
        before_ok as f64 > 0.95 * before as f64,
        "{before_ok}/{before}"
    );
    assert!(
        (after_ok as f64) < 0.02 * after as f64,
        "{after_ok}/{after}"
    );

    // And the lowered weight pays: turned away, the paper's method beats its baseline.
    let mut conditions = PaperConditions {
        seed: 52,
        facing_deg: 60.0,
        ..PaperConditions::default()
    };
    let results = run_paper(&conditions, &LimbFuseConfig::default());
    let (paper, baseline) = (
        get(&results, FusionMethod::Compensated),
        get(&results, FusionMethod::Kalkbrenner),
    );
    assert!(
        paper.total.unwrap().wrist.mean_m < baseline.total.unwrap().wrist.mean_m,
        "{paper:?} vs {baseline:?}"
    );
    conditions.facing_deg = 0.0;
    let facing = run_paper(&conditions, &LimbFuseConfig::default());
    assert!(
        get(&facing, FusionMethod::Limbfuse)
            .total
            .unwrap()
            .wrist
            .mean_m
            < get(&results, FusionMethod::Limbfuse)
                .total
                .unwrap()
                .wrist
                .mean_m
    );
}

#[test]
fn an_arm_without_imus_is_tracked_by_kinect_and_the_other_is_fused() {
    // IMUs on the left arm only (devices 0 and 1): calibration must not wait for the right arm.
    let session = simulate(&SimConfig {
        seed: 5,
        ..SimConfig::default()
    });
    let placements: Vec<_> = session
        .placements
        .iter()
        .filter(|p| p.side == limbfuse::Side::Left)
        .copied()
        .collect();
    assert_eq!(placements.len(), 2);
    for method in [FusionMethod::Limbfuse, FusionMethod::Compensated] {
        let mut tracker = LimbTracker::new(method, &LimbFuseConfig::default(), &placements);
        for event in session.events.iter().filter(|e| e.timestamp() < 20.0) {
            if !matches!(event, SensorEvent::Imu(s) if s.device_id >= 2) {
                tracker.process(event);
            }
        }
        assert!(tracker.is_calibrated(), "{method:?}");
        let left = tracker.arm(limbfuse::Side::Left).expect("left arm");
        let right = tracker.arm(limbfuse::Side::Right).expect("right arm");
        assert!(left.wrist.is_finite() && right.wrist.is_finite());
        if method == FusionMethod::Limbfuse {
            assert_eq!(left.source, limbfuse::fusion::PoseSource::Fused);
            assert_eq!(right.source, limbfuse::fusion::PoseSource::Kinect);
        }
    }
}

#[test]
fn the_default_conditions_are_the_default_session() {
    assert_eq!(
        PaperConditions::default().sim_config(),
        SimConfig::default(),
        "new conditions must not change the paper's session"
    );
}

#[test]
fn conditions_reach_the_simulator() {
    let ids = |imus: ArmsWithImus| -> Vec<u32> {
        PaperConditions {
            imus,
            ..PaperConditions::default()
        }
        .sim_config()
        .placements
        .iter()
        .map(|p| p.device_id)
        .collect()
    };
    assert_eq!(ids(ArmsWithImus::Both), [0, 1, 2, 3]);
    assert_eq!(ids(ArmsWithImus::Left), [0, 1]);
    assert_eq!(ids(ArmsWithImus::Right), [2, 3]);
    assert!(ids(ArmsWithImus::None).is_empty());

    let config = PaperConditions {
        kinect_latency_s: 0.12,
        trunk_motion: TrunkCondition::Seated,
        calibration_pose: CalibrationPose::Down,
        facing_deg: 30.0,
        ..PaperConditions::default()
    }
    .sim_config();
    assert_eq!(config.kinect.latency_s, 0.12);
    assert!(config.trunk.is_some_and(|t| t.seated));
    assert_eq!(config.timing.calibration_pose, CalibrationPose::Down);
    // The turn still comes in the half second before the first sequence, after the rise.
    assert_eq!(
        config.facing,
        Facing::Keyframes(vec![(4.0, 0.0), (4.5, 30.0)])
    );
}

#[test]
fn per_arm_figures_add_up_to_the_totals() {
    for imus in [ArmsWithImus::Both, ArmsWithImus::Left] {
        let results = run_paper(
            &PaperConditions {
                seed: 9,
                imus,
                ..PaperConditions::default()
            },
            &LimbFuseConfig::default(),
        );
        for r in &results {
            let (Some(total), Some(left), Some(right)) = (r.total, r.arms[0], r.arms[1]) else {
                // Only a method that has nothing for an arm may leave it out.
                assert!(r.method == FusionMethod::ImuOnly, "{r:?}");
                continue;
            };
            assert_eq!(total.arm_frames, left.arm_frames + right.arm_frames);
            for pick in [
                |a: &ArmResult| a.elbow.mean_m,
                |a: &ArmResult| a.wrist.mean_m,
            ] {
                let weighted = (pick(&left) * left.arm_frames as f64
                    + pick(&right) * right.arm_frames as f64)
                    / total.arm_frames as f64;
                assert!((pick(&total) - weighted).abs() < 1e-12, "{r:?}");
            }
            // The arms differ (different noise), so they are not one figure copied twice.
            assert_ne!(left.elbow, right.elbow);
            assert!(r.frames >= left.arm_frames.max(right.arm_frames));
        }
    }
}

#[test]
fn a_method_with_no_pose_on_any_frame_is_not_applicable() {
    // Without skeleton frames no method has anything to score.
    let mut session = simulate(&SimConfig::default());
    session
        .events
        .retain(|e| !matches!(e, SensorEvent::Skeleton(_)));
    for method in FusionMethod::ALL {
        let r = evaluate(&session, method, &LimbFuseConfig::default());
        assert!(!r.is_applicable(), "{r:?}");
        assert_eq!(r.arms, [None, None]);
        assert_eq!(r.frames, 0);
    }
    // And with them, every method is.
    let full = simulate(&SimConfig::default());
    let r = evaluate(&full, FusionMethod::KinectRaw, &LimbFuseConfig::default());
    assert!(r.is_applicable() && r.arm(limbfuse::Side::Left).is_some());
}

#[test]
fn trunk_motion_runs_are_deterministic_and_differ_from_the_still_ones() {
    let config = LimbFuseConfig::default();
    let moving = PaperConditions {
        seed: 12,
        trunk_motion: TrunkCondition::Standing,
        ..PaperConditions::default()
    };
    let a = run_paper(&moving, &config);
    assert_eq!(a, run_paper(&moving, &config));
    let still = run_paper(
        &PaperConditions {
            trunk_motion: TrunkCondition::Off,
            ..moving
        },
        &config,
    );
    assert_ne!(a, still);
    // Kinect sees the moving trunk like any other pose: its raw error stays of the same order.
    let raw = |r: &[MethodResult]| get(r, FusionMethod::KinectRaw).total.unwrap().wrist.mean_m;
    assert!(
        raw(&a) < 3.0 * raw(&still),
        "{} vs {}",
        raw(&a),
        raw(&still)
    );
}
