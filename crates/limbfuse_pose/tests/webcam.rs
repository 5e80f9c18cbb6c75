//! The webcam source where there may be no camera: a missing device is a clear error naming it,
//! never a panic.

#![cfg(feature = "webcam")]

use limbfuse_pose::stream::{FrameError, FrameSource};
use limbfuse_pose::webcam::{Webcam, WebcamConfig, list_cameras};

fn open(index: u32) -> Result<Webcam, FrameError> {
    Webcam::open(WebcamConfig {
        index,
        ..WebcamConfig::default()
    })
}

#[test]
fn the_default_asks_for_the_first_camera_at_640_by_480_and_30_fps() {
    assert_eq!(
        WebcamConfig::default(),
        WebcamConfig {
            index: 0,
            width: 640,
            height: 480,
            fps: 30
        }
    );
}

#[test]
fn a_camera_that_is_not_there_is_an_error_naming_it() {
    let error = open(99).expect_err("no machine has a 100th camera");
    let text = error.to_string();
    println!("{text}");
    assert!(matches!(error, FrameError::Failed { .. }), "{error:?}");
    assert!(text.contains("webcam 99"), "{text}");
    if cfg!(target_os = "linux") {
        assert!(text.contains("V4L2, /dev/video99"), "{text}");
        assert!(text.contains("no such device"), "{text}");
    }
}

#[test]
fn the_first_camera_opens_or_says_why_not() {
    match open(0) {
        Ok(camera) => {
            println!(
                "{}: {} ({})",
                camera.device(),
                camera.format(),
                camera.camera_name()
            );
            assert!(camera.is_live());
            assert_eq!(camera.name(), "webcam 0");
        }
        Err(error) => {
            let text = error.to_string();
            println!("{text}");
            assert!(text.contains("webcam 0"), "{text}");
            if cfg!(target_os = "linux") {
                assert!(text.contains("/dev/video0"), "{text}");
                if !std::path::Path::new("/dev/video0").exists() {
                    assert!(text.contains("no such device"), "{text}");
                }
            }
        }
    }
}

#[test]
fn an_impossible_request_is_an_error_not_a_panic() {
    let error = Webcam::open(WebcamConfig {
        fps: 0,
        ..WebcamConfig::default()
    })
    .expect_err("zero frames a second");
    assert!(error.to_string().contains("webcam 0"), "{error}");
}

#[test]
fn listing_the_cameras_does_not_panic() {
    match list_cameras() {
        Ok(cameras) => println!("{} cameras: {cameras:?}", cameras.len()),
        Err(error) => println!("cannot list the cameras: {error}"),
    }
}
