//! The evaluation instrument: deterministic, and each method does what it should.

use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::{LimbFuseConfig, SensorEvent};
use limbfuse_sim::body::Facing;
use limbfuse_sim::eval::{MethodResult, PaperConditions, run_paper, run_sweep};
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
            r.elbow.mean_m < raw.elbow.mean_m,
            "{method:?} elbow {r:?} vs {raw:?}"
        );
        assert!(
            r.wrist.mean_m < raw.wrist.mean_m,
            "{method:?} wrist {r:?} vs {raw:?}"
        );
    }
    let paper = get(&results, FusionMethod::Compensated);
    let baseline = get(&results, FusionMethod::Kalkbrenner);
    assert!(
        paper.elbow.mean_m < baseline.elbow.mean_m && paper.wrist.mean_m < baseline.wrist.mean_m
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
    assert!(baseline.elbow.mean_m < raw.elbow.mean_m && baseline.wrist.mean_m < raw.wrist.mean_m);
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
            ours.elbow.mean_m < 0.7 * theirs.elbow.mean_m,
            "{ours:?} vs {theirs:?}"
        );
        assert!(
            ours.wrist.mean_m < 0.7 * theirs.wrist.mean_m,
            "{ours:?} vs {theirs:?}"
        );
    }
    // Every score is a finite, plausible distance.
    for r in &results {
        for e in [r.elbow, r.wrist] {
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
        paper.wrist.mean_m < baseline.wrist.mean_m,
        "{paper:?} vs {baseline:?}"
    );
    conditions.facing_deg = 0.0;
    let facing = run_paper(&conditions, &LimbFuseConfig::default());
    assert!(
        get(&facing, FusionMethod::Limbfuse).wrist.mean_m
            < get(&results, FusionMethod::Limbfuse).wrist.mean_m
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
