//! `limbfuse eval webcam`: the paper's protocol seen by a webcam, with known truth.
//!
//! The simulator plays the protocol (optionally with trunk motion); the shipped mannequin, given
//! the simulator's body at every camera frame through the plugin's avatar, is rendered headless at
//! 640×480 and 30 fps through a camera of known field of view ([`studio`]); every picture goes
//! through the pose source (BlazePose, lifted to camera space) in place of the simulated Kinect's
//! skeleton, and is fused with the simulator's IMUs. The truth a webcam method is scored against
//! is the mannequin's own joints in the picture (its arms are the simulator's, measured on the
//! rig); `limbfuse_kinect` is the same motion through the simulated Kinect, scored against the
//! simulator's truth, for reference.
//!
//! With `--session FILE` a recorded session takes the simulator's place ([`recorded`]): its
//! arms' truth poses the mannequin, and its own IMU samples are fused.
//!
//! The camera's latency is two frames (66.7 ms) for the webcam and the simulated Kinect alike, so
//! that the picture of each skeleton frame is one the studio rendered anyway.

#[cfg(feature = "render")]
mod evaluation;
#[cfg(feature = "render")]
mod pose_cache;
#[cfg(feature = "render")]
mod recorded;
#[cfg(feature = "render")]
mod studio;

use std::path::{Path, PathBuf};

use limbfuse_pose::LandmarkModel;

/// What `eval webcam` was asked for.
// Without the renderer the options are parsed and checked, and the command says how to build it.
#[cfg_attr(not(feature = "render"), allow(dead_code))]
#[derive(Debug, Clone)]
pub struct WebcamEvalOptions {
    /// Seed of the simulated session.
    pub seed: u64,
    /// Only the protocol's first seconds (all of it by default).
    pub seconds: Option<f64>,
    /// Move the trunk (standing: lean, twist, sway, step).
    pub trunk_motion: bool,
    /// Distance from the camera, m.
    pub distance_m: f64,
    /// The camera's horizontal field of view, degrees.
    pub hfov_deg: f32,
    /// Lift with the mannequin's arm length, as a user would give theirs ([`BodyScale`]); without
    /// it the body's size is the network's guess.
    ///
    /// [`BodyScale`]: limbfuse_pose::lift::BodyScale
    pub arm_length: bool,
    /// The landmark network.
    pub model: LandmarkModel,
    /// The folder of the ONNX models.
    pub model_dir: PathBuf,
    /// The folder holding `models/human-male.glb`.
    pub assets: PathBuf,
    /// Also write every rendered picture there (`frame_00000.png`, …; picture `i` shows the body
    /// at `(i − 2) / 30` s, the camera two frames late), for `limbfuse pose`, `record --frames`
    /// or MediaPipe's own Python.
    pub save_frames: Option<PathBuf>,
    /// Keep what BlazePose found in each picture there, keyed by seed and settings
    /// ([`pose_cache`]), and read it back instead of rendering and posing again.
    pub pose_cache: Option<PathBuf>,
    /// A recorded session with truth (its IMUs, its arms' motion) in place of the simulator.
    pub session: Option<PathBuf>,
    /// Print one JSON object.
    pub json: bool,
}

/// `limbfuse eval webcam`: the table, or one JSON object.
pub fn eval_webcam(options: &WebcamEvalOptions) -> Result<String, String> {
    check(options)?;
    #[cfg(feature = "render")]
    return match &options.session {
        Some(path) => recorded::eval_webcam_session(options, path),
        None => evaluation::eval_webcam(options),
    };
    #[cfg(not(feature = "render"))]
    {
        let _ = options;
        Err(
            "eval webcam renders the mannequin, and this limbfuse was built without the \
             renderer: build it with `cargo build --release -p limbfuse_cli --features render`"
                .into(),
        )
    }
}

/// The first option out of its range, as the error to print.
fn check(options: &WebcamEvalOptions) -> Result<(), String> {
    if !(1.0..=4.0).contains(&options.distance_m) {
        return Err(format!(
            "--distance must be between 1 and 4 m (the mannequin must fit the picture), got {}",
            options.distance_m
        ));
    }
    if options.seconds.is_some_and(|s| s.is_nan() || s <= 0.0) {
        return Err(format!(
            "--seconds must be positive, got {}",
            options.seconds.unwrap_or_default()
        ));
    }
    if let Some(path) = options.session.as_ref().filter(|p| !p.is_file()) {
        return Err(format!("--session: {} is not a file", path.display()));
    }
    if !(30.0..=120.0).contains(&options.hfov_deg) {
        return Err(format!(
            "--hfov must be between 30 and 120 degrees, got {}",
            options.hfov_deg
        ));
    }
    Ok(())
}

/// The repository's asset folder, where the mannequin is.
pub fn default_assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}
