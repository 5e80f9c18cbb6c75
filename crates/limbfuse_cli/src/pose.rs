//! `limbfuse pose`: BlazePose's landmarks and the lifted skeleton of still images.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use limbfuse::{JointId, TrackingState};
use limbfuse_pose::lift::{CameraIntrinsics, Lifter};
use limbfuse_pose::{LandmarkId, LandmarkModel, Mode, PoseTracker, RgbFrame};
use serde::Serialize;

/// The landmark network to run, as the command line names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// MediaPipe's full model (complexity 1).
    Full,
    /// The lite model (complexity 0), faster.
    Lite,
}

impl From<ModelArg> for LandmarkModel {
    fn from(model: ModelArg) -> LandmarkModel {
        match model {
            ModelArg::Full => LandmarkModel::Full,
            ModelArg::Lite => LandmarkModel::Lite,
        }
    }
}

/// What `limbfuse pose` was asked.
pub struct PoseRequest<'a> {
    pub files: &'a [PathBuf],
    pub model: ModelArg,
    pub models_dir: Option<&'a Path>,
    pub hfov_deg: f32,
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    model: &'static str,
    images: Vec<ImageReport>,
}

#[derive(Serialize)]
struct ImageReport {
    file: String,
    width: u32,
    height: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    landmarks: Option<Vec<LandmarkReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    skeleton: Option<Vec<JointReport>>,
}

#[derive(Serialize)]
struct LandmarkReport {
    name: &'static str,
    x_px: f32,
    y_px: f32,
    visibility: f32,
    presence: f32,
    world_m: [f32; 3],
}

#[derive(Serialize)]
struct JointReport {
    joint: &'static str,
    state: &'static str,
    position_m: [f32; 3],
    image_plane_sd_m: f32,
    depth_sd_m: f32,
}

fn state_name(state: TrackingState) -> &'static str {
    match state {
        TrackingState::Tracked => "tracked",
        TrackingState::Inferred => "inferred",
        TrackingState::NotTracked => "not_tracked",
    }
}

/// Runs the pipeline on each image (image mode: the detector on each) and reports.
pub fn pose(request: PoseRequest<'_>) -> Result<String, String> {
    if !(request.hfov_deg > 10.0 && request.hfov_deg < 170.0) {
        return Err(format!(
            "--hfov must be between 10 and 170 degrees, got {}",
            request.hfov_deg
        ));
    }
    let models_dir = request
        .models_dir
        .map(Path::to_path_buf)
        .unwrap_or_else(limbfuse_pose::default_model_dir);
    let model = LandmarkModel::from(request.model);
    let mut tracker =
        PoseTracker::load(&models_dir, model, Mode::Image).map_err(|e| e.to_string())?;
    let mut images = Vec::new();
    for file in request.files {
        let frame = RgbFrame::open(file).map_err(|e| e.to_string())?;
        let found = tracker
            .update(&frame, 0.0)
            .map_err(|e| format!("{}: {e}", file.display()))?;
        let camera =
            CameraIntrinsics::from_horizontal_fov(frame.width(), frame.height(), request.hfov_deg);
        let lifted = found
            .pose
            .as_ref()
            .and_then(|pose| Lifter::new(camera).lift(pose, 0));
        images.push(ImageReport {
            file: file.display().to_string(),
            width: frame.width(),
            height: frame.height(),
            landmarks: found.pose.as_ref().map(|pose| {
                LandmarkId::ALL
                    .iter()
                    .map(|&id| {
                        let landmark = pose.image(id);
                        LandmarkReport {
                            name: id.name(),
                            x_px: landmark.position.x,
                            y_px: landmark.position.y,
                            visibility: landmark.visibility,
                            presence: landmark.presence,
                            world_m: pose.world(id).to_array(),
                        }
                    })
                    .collect()
            }),
            skeleton: lifted.map(|lifted| {
                JointId::ALL
                    .iter()
                    .map(|&id| {
                        let joint = lifted.frame.joint(id);
                        let uncertainty = lifted.uncertainty[id as usize];
                        JointReport {
                            joint: id.name(),
                            state: state_name(joint.state),
                            position_m: joint.position.to_array(),
                            image_plane_sd_m: uncertainty.image_plane_m,
                            depth_sd_m: uncertainty.depth_m,
                        }
                    })
                    .collect()
            }),
        });
    }
    let report = Report {
        model: model.name(),
        images,
    };
    if request.json {
        return serde_json::to_string_pretty(&report).map_err(|e| e.to_string());
    }
    Ok(text(&report))
}

fn text(report: &Report) -> String {
    let mut out = String::new();
    for image in &report.images {
        let _ = writeln!(
            out,
            "{} ({}×{}, model {})",
            image.file, image.width, image.height, report.model
        );
        let Some(landmarks) = &image.landmarks else {
            let _ = writeln!(out, "  no person found");
            continue;
        };
        let _ = writeln!(
            out,
            "  {:<18} {:>8} {:>8} {:>6}   {:>7} {:>7} {:>7}",
            "landmark", "x px", "y px", "vis", "x m", "y m", "z m"
        );
        for l in landmarks {
            let _ = writeln!(
                out,
                "  {:<18} {:>8.1} {:>8.1} {:>6.3}   {:>7.3} {:>7.3} {:>7.3}",
                l.name, l.x_px, l.y_px, l.visibility, l.world_m[0], l.world_m[1], l.world_m[2]
            );
        }
        if let Some(skeleton) = &image.skeleton {
            let _ = writeln!(
                out,
                "  camera space (m, +x the camera's left, +y up, +z away):"
            );
            for j in skeleton.iter().filter(|j| j.state != "not_tracked") {
                let _ = writeln!(
                    out,
                    "  {:<18} {:>7.3} {:>7.3} {:>7.3}  {:<8} ±{:.3} across, ±{:.2} deep",
                    j.joint,
                    j.position_m[0],
                    j.position_m[1],
                    j.position_m[2],
                    j.state,
                    j.image_plane_sd_m,
                    j.depth_sd_m
                );
            }
        }
    }
    out.trim_end().to_string()
}
