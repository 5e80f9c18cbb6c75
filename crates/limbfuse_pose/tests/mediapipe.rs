//! The pipeline against MediaPipe 0.10.14's own Python on the same images
//! (`tests/data/mediapipe/`, made by `tools/pose-models/mediapipe_landmarks.py`): the README's
//! screenshots, in image mode.

use std::path::{Path, PathBuf};

use limbfuse_pose::detector::PoseDetector;
use limbfuse_pose::model::{DETECTOR_FILE, Network};
use limbfuse_pose::{LandmarkId, LandmarkModel, Mode, PoseTracker, RgbFrame, default_model_dir};
use serde_json::Value;

const ARMS: [LandmarkId; 6] = [
    LandmarkId::LeftShoulder,
    LandmarkId::RightShoulder,
    LandmarkId::LeftElbow,
    LandmarkId::RightElbow,
    LandmarkId::LeftWrist,
    LandmarkId::RightWrist,
];

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn json(name: &str) -> Value {
    let path = manifest().join("tests/data/mediapipe").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

fn screenshot(file: &str) -> RgbFrame {
    let path: PathBuf = manifest().join("../../docs/screenshots").join(file);
    RgbFrame::open(&path).expect("the screenshot reads")
}

fn point(value: &Value) -> [f32; 2] {
    [
        value[0].as_f64().expect("x") as f32,
        value[1].as_f64().expect("y") as f32,
    ]
}

#[test]
fn the_detector_finds_mediapipes_keypoints() {
    let network = Network::load(
        &default_model_dir().join(DETECTOR_FILE),
        "pose_detection",
        [1, 224, 224, 3],
    )
    .expect("the detector loads");
    let detector = PoseDetector::new(network);
    for image in json("screenshots.stages.json")["images"]
        .as_array()
        .expect("images")
    {
        let file = image["file"].as_str().expect("file");
        let detection = detector
            .detect(&screenshot(file))
            .expect("the detector runs")
            .expect("a person");
        let want = &image["detection"];
        let score_error = (detection.score - want["score"].as_f64().expect("score") as f32).abs();
        println!(
            "{file}: score {:.4} ({score_error:.1e} off)",
            detection.score
        );
        for (got, want) in detection
            .keypoints
            .iter()
            .zip(want["keypoints_px"].as_array().expect("keypoints"))
        {
            let want = point(want);
            let error = ((got.x - want[0]).powi(2) + (got.y - want[1]).powi(2)).sqrt();
            println!("  keypoint {got:?} vs {want:?}: {error:.2} px");
            assert!(error < 1.0, "{file}: keypoint {error} px from MediaPipe's");
        }
        assert!(score_error < 1e-3, "{file}: score {score_error} off");
    }
}

#[test]
fn the_arms_land_where_mediapipe_puts_them() {
    let mut tracker = PoseTracker::load(&default_model_dir(), LandmarkModel::Full, Mode::Image)
        .expect("the models load");
    let mut errors = Vec::new();
    for image in json("screenshots.json")["images"]
        .as_array()
        .expect("images")
    {
        let file = image["file"].as_str().expect("file");
        let pose = tracker
            .update(&screenshot(file), 0.0)
            .expect("the pipeline runs")
            .pose
            .expect("a person");
        let want = image["landmarks"].as_array().expect("landmarks");
        for id in ARMS {
            let want = want
                .iter()
                .find(|l| l["name"] == id.name())
                .expect("the landmark");
            let (x, y) = (
                want["x_px"].as_f64().expect("x") as f32,
                want["y_px"].as_f64().expect("y") as f32,
            );
            let got = pose.image(id);
            let error = ((got.position.x - x).powi(2) + (got.position.y - y).powi(2)).sqrt();
            println!(
                "{file} {:>14}: ({:7.1}, {:7.1}) vs ({x:7.1}, {y:7.1}) {error:6.2} px, visibility {:.3} vs {:.3}",
                id.name(),
                got.position.x,
                got.position.y,
                got.visibility,
                want["visibility"].as_f64().expect("visibility")
            );
            errors.push(error);
        }
    }
    errors.sort_by(f32::total_cmp);
    let median = errors[errors.len() / 2];
    println!(
        "arm landmarks: median {median:.2} px, worst {:.2} px",
        errors[errors.len() - 1]
    );
    assert!(median <= 6.0, "median {median} px");
}
