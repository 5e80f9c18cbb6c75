//! `--screenshot FILE --frames N`: render N frames once the scene is ready, save the window, exit.
//!
//! With software Vulkan the first frames can come back black while pipelines compile, so a black
//! capture is retried on the next frame rather than saved.

use std::path::PathBuf;
use std::time::Duration;

use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::avatar::{Avatar, AvatarRig};
use bevy_limbfuse::prelude::*;

use bevy_limbfuse::mannequin::Painted;

/// Captures attempted before giving up on a window that stays black.
const MAX_ATTEMPTS: u32 = 300;

/// Takes the screenshot; the app's clock advances 1/30 s a frame so the picture does not depend
/// on how fast the machine renders.
pub struct ScreenshotPlugin {
    /// Where to save it.
    pub path: PathBuf,
    /// Frames after the scene is ready.
    pub frames: u32,
}

#[derive(Resource)]
struct Plan {
    path: PathBuf,
    frames: u32,
    ready_frames: u32,
    in_flight: bool,
    attempts: u32,
    saved: bool,
}

impl Plugin for ScreenshotPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Plan {
            path: self.path.clone(),
            frames: self.frames,
            ready_frames: 0,
            in_flight: false,
            attempts: 0,
            saved: false,
        })
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / 30.0,
        )))
        .add_systems(Last, capture_when_ready);
    }
}

/// The scene is ready once a body is tracked and calibrated.
#[allow(clippy::type_complexity)]
fn capture_when_ready(
    mut commands: Commands,
    poses: Res<FusedLimbPoses>,
    unrigged: Query<(), (With<Avatar>, Without<AvatarRig>)>,
    unpainted: Query<(), (With<SkinnedMesh>, Without<Painted>)>,
    mut plan: ResMut<Plan>,
    mut exit: MessageWriter<AppExit>,
) {
    // The character's rig found and painted, the player calibrated.
    let character_ready = unrigged.is_empty() && unpainted.is_empty();
    if character_ready && poses.player().is_some_and(|b| b.calibrated) {
        plan.ready_frames = plan.ready_frames.saturating_add(1);
    }
    debug!(
        "screenshot: session {:.2} s, {} bodies, {} frames ready, {} captures",
        poses.session_time,
        poses.bodies.len(),
        plan.ready_frames,
        plan.attempts
    );
    if plan.saved || plan.in_flight || plan.ready_frames < plan.frames {
        return;
    }
    if plan.attempts >= MAX_ATTEMPTS {
        error!("the window stayed black for {MAX_ATTEMPTS} captures; no screenshot saved");
        exit.write(AppExit::error());
        return;
    }
    plan.in_flight = true;
    plan.attempts += 1;
    commands
        .spawn(Screenshot::primary_window())
        .observe(save_unless_black);
}

fn save_unless_black(
    captured: On<ScreenshotCaptured>,
    mut plan: ResMut<Plan>,
    mut exit: MessageWriter<AppExit>,
) {
    plan.in_flight = false;
    let image = match captured.image.clone().try_into_dynamic() {
        Ok(image) => image.to_rgb8(),
        Err(e) => {
            error!("screenshot: cannot read the captured image: {e}");
            exit.write(AppExit::error());
            return;
        }
    };
    let lit = image
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 16))
        .count();
    // Pipelines still compiling: try again next frame.
    if lit * 100 < image.pixels().len() {
        return;
    }
    match image.save(&plan.path) {
        Ok(()) => {
            plan.saved = true;
            info!(
                "screenshot saved to {} after {} capture(s)",
                plan.path.display(),
                plan.attempts
            );
            exit.write(AppExit::Success);
        }
        Err(e) => {
            error!("screenshot: cannot write {}: {e}", plan.path.display());
            exit.write(AppExit::error());
        }
    }
}
