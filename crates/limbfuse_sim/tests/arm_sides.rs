//! A camera that swaps the user's left and right for a while (as a webcam's pose network does
//! when it takes the front for the back) is put right by the IMUs on both arms: the swaps are
//! counted and the fused arms stay where they were.

use limbfuse::arm_sides::{ArmSides, swap_sides};
use limbfuse::fusion::FusionMethod;
use limbfuse::{LimbFuseConfig, SensorEvent};
use limbfuse_sim::eval::{PaperConditions, evaluate, left_right_swaps, router};
use limbfuse_sim::{SimSession, simulate};

/// The session with the camera's sides swapped during `[from, to)` s.
fn swapped_between(session: &SimSession, from: f64, to: f64) -> SimSession {
    let mut swapped = session.clone();
    for event in &mut swapped.events {
        if let SensorEvent::Skeleton(frame) = event
            && (from..to).contains(&frame.timestamp)
        {
            swap_sides(frame);
        }
    }
    swapped
}

#[test]
fn swaps_after_calibration_are_put_right_and_counted() {
    let config = LimbFuseConfig::default();
    let session = simulate(&PaperConditions::default().sim_config());
    // Two spells of swapped frames during the sequences, long after calibration.
    let swapped = swapped_between(&swapped_between(&session, 20.0, 24.0), 40.0, 41.0);
    for method in [FusionMethod::Limbfuse, FusionMethod::Kalkbrenner] {
        let mut people = router(&swapped, method, &config);
        for event in &swapped.events {
            people.process(event);
        }
        let tracker = people
            .wearer(0)
            .and_then(|id| people.tracker(id))
            .expect("the wearer is tracked");
        assert_eq!(tracker.camera_side_swaps(), 2, "{method:?}");
        let clean = evaluate(&session, method, &config).total.expect("figures");
        let put_right = evaluate(&swapped, method, &config).total.expect("figures");
        // Only the frames before each swap (and its end) is recognised cost anything.
        println!(
            "{method:?}: wrist {:.4} m clean, {:.4} m with the swaps",
            clean.wrist.mean_m, put_right.wrist.mean_m
        );
        assert!(
            put_right.wrist.mean_m < clean.wrist.mean_m * 1.35,
            "{method:?}"
        );
    }
}

#[test]
fn a_session_the_camera_never_swaps_counts_none() {
    let config = LimbFuseConfig::default();
    let session = simulate(&PaperConditions::default().sim_config());
    let mut people = router(&session, FusionMethod::Limbfuse, &config);
    for event in &session.events {
        people.process(event);
    }
    let tracker = people
        .wearer(0)
        .and_then(|id| people.tracker(id))
        .expect("tracked");
    assert_eq!(tracker.camera_side_swaps(), 0);
}

#[test]
fn the_evaluation_counts_the_frames_a_method_had_the_arms_swapped() {
    let config = LimbFuseConfig::default();
    let session = simulate(&PaperConditions::default().sim_config());
    let swapped = swapped_between(&session, 20.0, 24.0);
    // Four seconds of swapped frames at 30 Hz, all inside the sequences (about 120 frames). The
    // swapped frames show the user's shoulders from behind while they face the camera: even the
    // camera alone is put right by them, after the few frames it takes to switch (and one as the
    // camera comes right again). The fused arms, which hold those frames back, none or nearly.
    let raw = left_right_swaps(&swapped, FusionMethod::KinectRaw, &config);
    assert!(
        (1..=ArmSides::FRAMES_TO_SWITCH as usize + 2).contains(&raw),
        "{raw}"
    );
    let fused = left_right_swaps(&swapped, FusionMethod::Limbfuse, &config);
    assert!(fused <= 3, "{fused}");
    for method in [FusionMethod::KinectRaw, FusionMethod::Limbfuse] {
        assert_eq!(left_right_swaps(&session, method, &config), 0, "{method:?}");
    }
}
