//! The converted networks reproduce Google's own runtime (`tflite-runtime` 2.14 on the upstream
//! TFLite files) on the reference inputs in `tests/data/reference/`, to 1e-4 of each output's
//! largest value (the pose-present flag is a probability, near 0 on a random input: to 1e-4 of its
//! range, 1).

use std::path::{Path, PathBuf};

use limbfuse_pose::model::{DETECTOR_FILE, Network};
use limbfuse_pose::{LandmarkModel, default_model_dir};

fn reference(name: &str) -> Vec<f32> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reference")
        .join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// The largest difference over the largest reference value, or over 1 for a probability.
fn relative_error(got: &[f32], want: &[f32], probability: bool) -> f32 {
    assert_eq!(got.len(), want.len());
    let largest = want.iter().fold(0.0_f32, |m, v| m.max(v.abs()));
    let scale = if probability { 1.0 } else { largest };
    let worst = got
        .iter()
        .zip(want)
        .fold(0.0_f32, |m, (a, b)| m.max((a - b).abs()));
    worst / scale
}

fn check(file: &str, stem: &str, size: usize, outputs: &[(usize, &str)]) {
    let path: PathBuf = default_model_dir().join(file);
    let network = Network::load(&path, "parity", [1, size, size, 3]).expect("the model loads");
    let got = network
        .run(reference(&format!("{stem}.in.bin")))
        .expect("the model runs");
    for &(index, output) in outputs {
        let want = reference(&format!("{stem}.ref_{output}.bin"));
        let error = relative_error(
            got.get(index).expect("the output"),
            &want,
            output == "Identity_1" && size == 256,
        );
        println!("{stem} {output}: relative error {error:.2e}");
        assert!(error <= 1e-4, "{stem} {output}: {error:e}");
    }
}

#[test]
fn the_detector_matches_tflite() {
    check(
        DETECTOR_FILE,
        "pose_detection",
        224,
        &[(0, "Identity"), (1, "Identity_1")],
    );
}

#[test]
fn the_full_landmark_network_matches_tflite() {
    check(
        LandmarkModel::Full.file_name(),
        "pose_landmark_full",
        256,
        &[(0, "Identity"), (1, "Identity_1"), (4, "Identity_4")],
    );
}

#[test]
fn the_lite_landmark_network_matches_tflite() {
    check(
        LandmarkModel::Lite.file_name(),
        "pose_landmark_lite",
        256,
        &[(0, "Identity"), (1, "Identity_1"), (4, "Identity_4")],
    );
}
