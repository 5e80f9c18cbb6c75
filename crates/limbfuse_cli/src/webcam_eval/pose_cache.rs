//! What BlazePose found in each rendered picture, kept on disk so that a second run with the same
//! seed and settings skips the renderer and the network (minutes) and goes straight to lifting,
//! fusing and scoring (a second).
//!
//! The key is the file's name: the seed, the seconds, the distance, the trunk's motion, the field
//! of view, the landmark model and [`FORMAT`]. It does not cover the renderer, the mannequin or
//! the pose pipeline's code: after changing any of them, empty the folder.

use std::path::{Path, PathBuf};

use limbfuse::glam::{Vec2, Vec3};
use limbfuse_pose::{ImageLandmark, LandmarkId, PoseLandmarks};
use serde::{Deserialize, Serialize};

use super::WebcamEvalOptions;
use super::studio::ArmJoints;

/// Bumped whenever what is kept changes meaning.
const FORMAT: u32 = 1;

/// One picture: where the mannequin's joints were, what BlazePose found, how long it took.
#[derive(Debug, Clone, PartialEq)]
pub struct PosedPicture {
    /// Each arm's joints in the picture, camera space, left then right.
    pub joints: [ArmJoints; 2],
    /// The landmarks, where a person was found.
    pub pose: Option<PoseLandmarks>,
    /// The pose tracker's time on this picture, s (as measured when it was posed).
    pub inference_s: f64,
}

/// The cache file for `options`, in `dir`.
pub fn path(dir: &Path, options: &WebcamEvalOptions) -> PathBuf {
    let seconds = options
        .seconds
        .map_or_else(|| "all".to_owned(), |s| format!("{s}"));
    dir.join(format!(
        "poses_v{FORMAT}_seed{}_{seconds}s_{}m_{}_hfov{}_{}.json",
        options.seed,
        options.distance_m,
        if options.trunk_motion {
            "trunk"
        } else {
            "still"
        },
        options.hfov_deg,
        options.model.name(),
    ))
}

/// The cache file for the session `stem` (its file name without extension) under `options`, in
/// `dir`.
pub fn session_path(dir: &Path, stem: &str, options: &WebcamEvalOptions) -> PathBuf {
    dir.join(format!(
        "poses_v{FORMAT}_{stem}_hinged_hfov{}_{}.json",
        options.hfov_deg,
        options.model.name(),
    ))
}

/// The pictures kept at `path`, or `None` where there is no such file. A file that cannot be
/// read or parsed is an error naming it.
fn read(path: &Path) -> Result<Option<Vec<PosedPicture>>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("--pose-cache: cannot read {}: {e}", path.display())),
    };
    let kept: Vec<KeptPicture> = serde_json::from_str(&text)
        .map_err(|e| format!("--pose-cache: {} is not a pose cache: {e}", path.display()))?;
    kept.into_iter()
        .map(KeptPicture::into_picture)
        .collect::<Option<Vec<_>>>()
        .map(Some)
        .ok_or_else(|| {
            format!(
                "--pose-cache: {} has a pose without 33 landmarks",
                path.display()
            )
        })
}

/// The pictures kept at `path` where there are some, else `pose`'s, then kept there; with no
/// `path` (no `--pose-cache`), `pose`'s. The folder is made where it is missing.
pub fn kept_or_posed(
    path: Option<PathBuf>,
    pose: impl FnOnce() -> Result<Vec<PosedPicture>, String>,
) -> Result<Vec<PosedPicture>, String> {
    let Some(path) = path else {
        return pose();
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--pose-cache: cannot create {}: {e}", dir.display()))?;
    }
    if let Some(kept) = read(&path)? {
        return Ok(kept);
    }
    let posed = pose()?;
    write(&path, &posed)?;
    Ok(posed)
}

/// Keeps `pictures` at `path`.
fn write(path: &Path, pictures: &[PosedPicture]) -> Result<(), String> {
    let kept: Vec<KeptPicture> = pictures.iter().map(KeptPicture::from_picture).collect();
    let text = serde_json::to_string(&kept).map_err(|e| format!("--pose-cache: {e}"))?;
    std::fs::write(path, text)
        .map_err(|e| format!("--pose-cache: cannot write {}: {e}", path.display()))
}

#[derive(Serialize, Deserialize)]
struct KeptPicture {
    /// Per arm: shoulder, elbow, wrist.
    joints: [[[f32; 3]; 3]; 2],
    pose: Option<KeptPose>,
    inference_s: f64,
}

#[derive(Serialize, Deserialize)]
struct KeptPose {
    timestamp: f64,
    frame_size: [u32; 2],
    /// Per landmark: x, y (px), depth, visibility, presence.
    image: Vec<[f32; 5]>,
    world: Vec<[f32; 3]>,
    presence: f32,
}

impl KeptPicture {
    fn from_picture(picture: &PosedPicture) -> KeptPicture {
        let arm = |j: &ArmJoints| {
            [
                j.shoulder.to_array(),
                j.elbow.to_array(),
                j.wrist.to_array(),
            ]
        };
        KeptPicture {
            joints: [arm(&picture.joints[0]), arm(&picture.joints[1])],
            pose: picture.pose.as_ref().map(|p| KeptPose {
                timestamp: p.timestamp,
                frame_size: p.frame_size,
                image: p
                    .image
                    .iter()
                    .map(|l| {
                        [
                            l.position.x,
                            l.position.y,
                            l.depth,
                            l.visibility,
                            l.presence,
                        ]
                    })
                    .collect(),
                world: p.world.iter().map(|w| w.to_array()).collect(),
                presence: p.presence,
            }),
            inference_s: picture.inference_s,
        }
    }

    fn into_picture(self) -> Option<PosedPicture> {
        let arm = |j: [[f32; 3]; 3]| ArmJoints {
            shoulder: Vec3::from_array(j[0]),
            elbow: Vec3::from_array(j[1]),
            wrist: Vec3::from_array(j[2]),
        };
        let pose = match self.pose {
            None => None,
            Some(p) => {
                let image: [ImageLandmark; LandmarkId::COUNT] = p
                    .image
                    .iter()
                    .map(|l| ImageLandmark {
                        position: Vec2::new(l[0], l[1]),
                        depth: l[2],
                        visibility: l[3],
                        presence: l[4],
                    })
                    .collect::<Vec<_>>()
                    .try_into()
                    .ok()?;
                let world: [Vec3; LandmarkId::COUNT] = p
                    .world
                    .iter()
                    .map(|w| Vec3::from_array(*w))
                    .collect::<Vec<_>>()
                    .try_into()
                    .ok()?;
                Some(PoseLandmarks {
                    timestamp: p.timestamp,
                    frame_size: p.frame_size,
                    image,
                    world,
                    presence: p.presence,
                })
            }
        };
        Some(PosedPicture {
            joints: [arm(self.joints[0]), arm(self.joints[1])],
            pose,
            inference_s: self.inference_s,
        })
    }
}
