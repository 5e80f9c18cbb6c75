//! The limbfuse method finds Kinect's latency from the data: it is never told the simulator's.

use limbfuse::LimbFuseConfig;
use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse_sim::eval::{PaperConditions, TrunkCondition};
use limbfuse_sim::simulate;

fn estimate(latency_s: f64, seed: u64) -> Option<f64> {
    let conditions = PaperConditions {
        seed,
        kinect_latency_s: latency_s,
        trunk_motion: TrunkCondition::Standing,
        ..PaperConditions::default()
    };
    let session = simulate(&conditions.sim_config());
    // The configured latency stays at its default (60 ms): only the estimate can move.
    let config = LimbFuseConfig::default();
    let mut tracker = LimbTracker::new(FusionMethod::Limbfuse, &config, &session.placements);
    for event in &session.events {
        tracker.process(event);
    }
    tracker.kinect_latency_estimate_s()
}

#[test]
fn the_latency_is_estimated_within_a_frame_whatever_the_camera_has() {
    for latency_s in [0.03, 0.06, 0.12] {
        let Some(found) = estimate(latency_s, 5) else {
            panic!("no estimate after a whole protocol at {latency_s} s");
        };
        println!("camera latency {latency_s:.3} s: estimated {found:.3} s");
        assert!(
            (found - latency_s).abs() < 0.02,
            "camera {latency_s} s, estimated {found:.3} s"
        );
    }
}

#[test]
fn the_estimate_is_deterministic() {
    assert_eq!(estimate(0.09, 7), estimate(0.09, 7));
    assert_ne!(estimate(0.09, 7), estimate(0.09, 8));
}

#[test]
fn other_methods_do_not_estimate_it() {
    let session = simulate(&PaperConditions::default().sim_config());
    let mut tracker = LimbTracker::new(
        FusionMethod::Kalkbrenner,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    for event in &session.events {
        tracker.process(event);
    }
    assert_eq!(tracker.kinect_latency_estimate_s(), None);
}
