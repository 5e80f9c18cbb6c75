//! The Kinect model's frame-to-frame direction noise against what KERAAL's real Kinect v2 shows.
//!
//! `limbfuse eval keraal --data ../shared/data/keraal` measures, on the raw Kinect joints, the
//! mean change between consecutive frames of (Kinect bone direction − Vicon bone direction): the
//! jitter with the motion taken out. Its figures (three exercises, both arms) are the constants
//! below; the model, facing the camera at 2 m, must sit within 30 % of them.
//! `cargo test -p limbfuse_sim --test kinect_noise -- --nocapture` prints the model's.

use limbfuse::glam::DVec3;
use limbfuse::{JointId, SensorEvent, Side};
use limbfuse_sim::{SimConfig, simulate};

/// KERAAL, raw Kinect v2, mean over both arms: upper arm and forearm, degrees per frame.
const KERAAL_NOISE_DEG: (f64, f64) = (3.5, 4.5);

fn model_noise_deg() -> (f64, f64) {
    let session = simulate(&SimConfig {
        seed: 3,
        ..SimConfig::default()
    });
    let frames = session.events.iter().filter_map(|e| match e {
        SensorEvent::Skeleton(f) => Some(f),
        _ => None,
    });
    let mut residuals: [Vec<DVec3>; 4] = Default::default();
    for (frame, truth) in frames.zip(&session.truth) {
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let p = |id: JointId| frame.joint(id).position.as_dvec3();
            let arm = &truth.arms[s];
            let segments = [
                (
                    p(JointId::elbow(side)) - p(JointId::shoulder(side)),
                    arm.elbow - arm.shoulder,
                ),
                (
                    p(JointId::wrist(side)) - p(JointId::elbow(side)),
                    arm.wrist - arm.elbow,
                ),
            ];
            for (k, (seen, true_bone)) in segments.into_iter().enumerate() {
                residuals[2 * k + s].push(seen.normalize() - true_bone.normalize());
            }
        }
    }
    let mean_step = |r: &Vec<DVec3>| {
        r.windows(2)
            .map(|w| (w[1] - w[0]).length().to_degrees())
            .sum::<f64>()
            / (r.len() - 1) as f64
    };
    let upper = (mean_step(&residuals[0]) + mean_step(&residuals[1])) / 2.0;
    let fore = (mean_step(&residuals[2]) + mean_step(&residuals[3])) / 2.0;
    (upper, fore)
}

#[test]
fn frame_to_frame_noise_is_keraals() {
    let (upper, fore) = model_noise_deg();
    println!(
        "model: upper arm {upper:.2}°/frame, forearm {fore:.2}°/frame; KERAAL {:.1} / {:.1}",
        KERAAL_NOISE_DEG.0, KERAAL_NOISE_DEG.1
    );
    for (model, real) in [(upper, KERAAL_NOISE_DEG.0), (fore, KERAAL_NOISE_DEG.1)] {
        assert!(
            (model / real - 1.0).abs() < 0.3,
            "model {model:.2} vs KERAAL {real}"
        );
    }
}
