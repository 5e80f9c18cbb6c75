//! `limbfuse pose` as a user runs it, on the README's screenshots and on images with no one.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn limbfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args(args)
        .output()
        .expect("the command runs")
}

fn screenshot(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/screenshots")
        .join(name)
        .display()
        .to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limbfuse-pose-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir.join(name)
}

#[test]
fn pose_json_names_every_landmark_in_pixels_and_metres() {
    let black = scratch("black.png");
    image_black(&black);
    let out = limbfuse(&[
        "pose",
        &screenshot("balloons.png"),
        black.to_str().expect("utf-8 path"),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let images = report["images"].as_array().expect("images");
    assert_eq!(images.len(), 2);
    let balloons = &images[0];
    assert_eq!(
        (balloons["width"].as_u64(), balloons["height"].as_u64()),
        (Some(1280), Some(720))
    );
    let landmarks = balloons["landmarks"]
        .as_array()
        .expect("a person in balloons.png");
    assert_eq!(landmarks.len(), 33);
    assert_eq!(landmarks[0]["name"], "nose");
    let wrist = landmarks
        .iter()
        .find(|l| l["name"] == "right_wrist")
        .expect("right_wrist");
    // MediaPipe 0.10.14 puts it at (764.8, 225.4).
    let (x, y) = (
        wrist["x_px"].as_f64().expect("x"),
        wrist["y_px"].as_f64().expect("y"),
    );
    assert!((x - 764.8).hypot(y - 225.4) < 6.0, "({x}, {y})");
    assert_eq!(wrist["world_m"].as_array().map(Vec::len), Some(3));
    let skeleton = balloons["skeleton"].as_array().expect("a lifted skeleton");
    assert_eq!(skeleton.len(), 20);
    // A black frame has no one in it: no landmarks, never a guess.
    assert!(images[1].get("landmarks").is_none(), "{}", images[1]);
}

#[test]
fn pose_names_the_file_it_cannot_read() {
    let corrupt = scratch("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nnot really").expect("written");
    let out = limbfuse(&["pose", corrupt.to_str().expect("utf-8 path")]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("corrupt.png"), "{stderr}");
    let out = limbfuse(&["pose", "no/such/image.jpg"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/image.jpg"));
}

#[test]
fn pose_refuses_a_models_folder_without_models_and_says_where_it_looked() {
    let out = limbfuse(&[
        "pose",
        &screenshot("rehab.png"),
        "--models",
        "/nonexistent-models",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/nonexistent-models/pose_detection.f16.onnx"),
        "{stderr}"
    );
}

/// A 64 × 48 black PNG, written with the `png` encoder the workspace already has.
fn image_black(path: &Path) {
    let file = std::fs::File::create(path).expect("created");
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), 64, 48);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("header");
    writer.write_image_data(&[0; 64 * 48 * 3]).expect("pixels");
}

#[test]
fn record_frames_keeps_the_skeletons_the_pose_pipeline_made() {
    let dir = scratch("frames");
    std::fs::create_dir_all(&dir).expect("a frames folder");
    for i in 0..2 {
        std::fs::copy(screenshot("balloons.png"), dir.join(format!("{i:03}.png"))).expect("copied");
    }
    let out = scratch("frames.session");
    let run = limbfuse(&[
        "record",
        "--frames",
        dir.to_str().expect("utf-8 path"),
        "--fps",
        "15",
        "--pose-model",
        "lite",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("2 frames (2 with a pose"), "{stdout}");
    let session = limbfuse_io::session::read_session(&out).expect("the session reads");
    let frames: Vec<f64> = session
        .events
        .iter()
        .filter_map(|e| match e {
            limbfuse::SensorEvent::Skeleton(frame) => Some(frame.timestamp),
            _ => None,
        })
        .collect();
    assert_eq!(frames, vec![0.0, 1.0 / 15.0]);
    // A folder with nothing to read is refused, naming it.
    let empty = scratch("empty-frames");
    std::fs::create_dir_all(&empty).expect("a folder");
    let run = limbfuse(&[
        "record",
        "--frames",
        empty.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("empty-frames"));
}

#[cfg(not(feature = "webcam"))]
#[test]
fn record_webcam_without_the_feature_says_how_to_get_it() {
    let out = scratch("webcam.session");
    let run = limbfuse(&["record", "--webcam", "--out", out.to_str().expect("utf-8")]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--features webcam"));
}

#[cfg(feature = "webcam")]
#[test]
fn record_webcam_without_a_camera_names_the_device() {
    let out = scratch("webcam.session");
    let run = limbfuse(&[
        "record",
        "--webcam",
        "7",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(!run.status.success());
    assert!(
        String::from_utf8_lossy(&run.stderr).contains("webcam 7"),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn the_shipped_webcam_config_checks_turns_the_kinect_depth_correction_off_and_guesses_depth() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/limbfuse_webcam.ron");
    let config = limbfuse_io::config::load_config(&path).expect("the webcam config loads");
    assert!(!config.depth.enabled);
    assert_eq!(
        config.fusion.camera_depth,
        limbfuse::fusion::shoulder_placement::CameraDepth::Guessed
    );
}

#[test]
fn record_refuses_an_arm_no_one_has_and_says_what_an_arm_measures() {
    let out = scratch("arm.session");
    let run = limbfuse(&[
        "record",
        "--frames",
        "frames-that-are-never-read",
        "--arm-length",
        "5",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("--arm-length"), "{stderr}");
    assert!(stderr.contains("0.3 to 1.2 m"), "{stderr}");
    assert!(!out.exists());
}
