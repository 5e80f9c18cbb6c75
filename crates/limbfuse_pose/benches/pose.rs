//! The pose pipeline's cost per 640 × 480 frame, one thread (tract runs single-threaded):
//! the tracking path (a frame whose region comes from the previous frame: no detector) with the
//! full and the lite landmark network, and the detector's pass on a frame where nobody is tracked.
//!
//! `cargo bench -p limbfuse_pose` (pin it to one core with `taskset -c 1` for the figures the
//! README quotes).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use limbfuse_pose::detector::PoseDetector;
use limbfuse_pose::model::{DETECTOR_FILE, Network};
use limbfuse_pose::{LandmarkModel, Mode, PoseTracker, RgbFrame, default_model_dir};

/// The README's balloons screenshot at 640 × 360, letterboxed into 640 × 480.
fn frame() -> RgbFrame {
    let shot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/screenshots/balloons.png");
    let image = image::open(shot).expect("the screenshot").into_rgb8();
    let small = image::imageops::resize(&image, 640, 360, image::imageops::FilterType::Triangle);
    let mut canvas = image::RgbImage::new(640, 480);
    image::imageops::overlay(&mut canvas, &small, 0, 60);
    RgbFrame::from(canvas)
}

fn tracking(c: &mut Criterion) {
    let frame = frame();
    for model in [LandmarkModel::Full, LandmarkModel::Lite] {
        let mut tracker =
            PoseTracker::load(&default_model_dir(), model, Mode::Video).expect("the models load");
        let mut t = 0.0;
        tracker.update(&frame, t).expect("the first frame runs");
        assert!(tracker.is_tracking(), "the person is tracked");
        c.bench_function(&format!("pose/track_{}_640x480", model.name()), |b| {
            b.iter(|| {
                t += 1.0 / 30.0;
                black_box(tracker.update(black_box(&frame), t).expect("runs"))
            })
        });
    }
    let detector = PoseDetector::new(
        Network::load(
            &default_model_dir().join(DETECTOR_FILE),
            "pose_detection",
            [1, 224, 224, 3],
        )
        .expect("the detector loads"),
    );
    c.bench_function("pose/detect_640x480", |b| {
        b.iter(|| black_box(detector.detect(black_box(&frame)).expect("runs")))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = tracking
}
criterion_main!(benches);
