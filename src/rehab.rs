//! Rehab exercises in an app: an exercise ([`ExerciseConfig`], usually an
//! `assets/exercises/*.ron` file loaded through the asset server, and reloaded when it changes)
//! counted on the player's fused pose every frame, from the first time the arm is at rest (so
//! the calibration T-pose is no repetition).
//!
//! The logic is `limbfuse::exercise` (engine-agnostic, unit-tested); this module feeds it
//! [`FusedLimbPoses`] and publishes [`ExerciseProgress`] and [`ExerciseEvent`] messages. The
//! session report (a CSV of each repetition and a plot of the angle) is
//! [`ExerciseProgress::write_report`].
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//! use bevy_limbfuse::rehab::{ExerciseEvent, ExerciseProgress, LimbFuseExercisePlugin};
//!
//! fn cheer(mut events: MessageReader<ExerciseEvent>) {
//!     for event in events.read() {
//!         if let ExerciseEvent::Counted(rep) = event {
//!             info!("repetition {} at {:.0}°", rep.number, rep.peak_deg);
//!         }
//!     }
//! }
//!
//! App::new()
//!     .add_plugins((DefaultPlugins, LimbFusePlugins::default()))
//!     .add_plugins(LimbFuseExercisePlugin::from_asset("exercises/shoulder_abduction.ron"))
//!     .add_systems(Update, cheer)
//!     .run();
//! ```

use std::path::PathBuf;

use bevy::asset::io::Reader;
use bevy::asset::{AssetLoadFailedEvent, AssetLoader, LoadContext};
use bevy::prelude::*;
use limbfuse::Side;
use limbfuse::exercise::{ExerciseConfig, ExerciseState, Posture, Repetition, RepetitionCounter};
use limbfuse_io::exercise::parse_exercise;

use crate::pose::{BodyPose, FusedLimbPoses};
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};
use crate::world_space::SensorPose;

/// Counts one exercise on the player's fused pose. Runs in the stages' schedule after
/// [`LimbFuseSystems::Publish`], so `Update` systems see this frame's count.
#[derive(Debug, Clone)]
pub struct LimbFuseExercisePlugin {
    exercise: Result<ExerciseSource, String>,
}

#[derive(Debug, Clone)]
enum ExerciseSource {
    Given(ExerciseConfig),
    Asset(String),
}

impl LimbFuseExercisePlugin {
    /// The exercise given in code.
    pub fn new(exercise: ExerciseConfig) -> Self {
        LimbFuseExercisePlugin {
            exercise: exercise
                .validate()
                .map(|()| ExerciseSource::Given(exercise))
                .map_err(|e| e.to_string()),
        }
    }

    /// The exercise in a RON file of the asset folder (e.g. `"exercises/shoulder_flexion.ron"`),
    /// loaded through the asset server and reloaded when it changes if Bevy's `file_watcher`
    /// feature is on (a new exercise starts a new set). A file that fails to load is logged
    /// (file, line and field) and kept in [`ExerciseProgress::error`]; the last good exercise
    /// goes on being counted. Needs Bevy's `AssetPlugin` first.
    pub fn from_asset(path: impl Into<String>) -> Self {
        LimbFuseExercisePlugin {
            exercise: Ok(ExerciseSource::Asset(path.into())),
        }
    }

    /// The exercise in a RON file anywhere, read once at build (no asset server needed; see
    /// [`LimbFuseExercisePlugin::from_asset`] for hot reload). A file that cannot be read or is
    /// malformed is logged (file, line and field) and kept in [`ExerciseProgress::error`];
    /// nothing is counted.
    pub fn from_file(path: impl Into<PathBuf>) -> Self {
        LimbFuseExercisePlugin {
            exercise: limbfuse_io::exercise::load_exercise(path.into())
                .map(ExerciseSource::Given)
                .map_err(|e| e.to_string()),
        }
    }
}

/// Something that happened in the exercise this frame. Read with `MessageReader<ExerciseEvent>`.
#[derive(Reflect, Message, Debug, Clone, PartialEq)]
#[reflect(opaque)]
#[reflect(Debug, PartialEq)]
pub enum ExerciseEvent {
    /// A repetition counted (target reached and held, back to rest).
    Counted(Repetition),
    /// An attempt ended without holding the target.
    NotCounted(Repetition),
    /// The trunk began to lean beyond the allowed angle.
    CompensationStarted {
        /// The lean, degrees.
        trunk_lean_deg: f32,
    },
    /// The trunk is back within the allowed angle.
    CompensationEnded,
    /// The set's repetitions are all counted.
    SetComplete,
}

/// The exercise's live state, for a HUD or a game.
#[derive(Reflect, Resource, Debug, Clone)]
#[reflect(opaque)]
#[reflect(Resource, Debug)]
pub struct ExerciseProgress {
    counter: Option<RepetitionCounter>,
    /// The latest state, once a body with the needed joints was seen.
    pub state: Option<ExerciseState>,
    /// Why no exercise is running (a bad file).
    pub error: Option<String>,
}

impl ExerciseProgress {
    /// The exercise being counted.
    pub fn exercise(&self) -> Option<&ExerciseConfig> {
        self.counter.as_ref().map(RepetitionCounter::config)
    }

    /// Every attempt so far.
    pub fn repetitions(&self) -> &[Repetition] {
        self.counter
            .as_ref()
            .map_or(&[], RepetitionCounter::repetitions)
    }

    /// The lowest and highest angle reached, degrees.
    pub fn range_of_motion_deg(&self) -> Option<(f32, f32)> {
        self.counter
            .as_ref()
            .and_then(RepetitionCounter::range_of_motion_deg)
    }

    /// Writes the session report: a CSV of each attempt and a plot (`.png` or `.svg`).
    ///
    /// # Errors
    ///
    /// No exercise is running, or a file cannot be written (named).
    pub fn write_report(
        &self,
        csv: impl AsRef<std::path::Path>,
        plot: impl AsRef<std::path::Path>,
    ) -> Result<(), String> {
        let counter = self.counter.as_ref().ok_or("no exercise is running")?;
        limbfuse_io::exercise::write_report(&counter.report(), csv, plot).map_err(|e| e.to_string())
    }
}

impl Plugin for LimbFuseExercisePlugin {
    fn build(&self, app: &mut App) {
        let mut progress = ExerciseProgress {
            counter: None,
            state: None,
            error: None,
        };
        match &self.exercise {
            Ok(ExerciseSource::Given(exercise)) => {
                progress.counter = Some(RepetitionCounter::new(exercise.clone()));
            }
            Ok(ExerciseSource::Asset(path)) => {
                if app.world().contains_resource::<AssetServer>() {
                    app.init_asset::<ExerciseAsset>()
                        .init_asset_loader::<ExerciseLoader>();
                    let handle = app.world().resource::<AssetServer>().load(path.clone());
                    app.insert_resource(ExerciseFile {
                        path: path.clone(),
                        handle,
                    })
                    .add_systems(First, follow_exercise_file);
                } else {
                    let e = format!(
                        "no AssetPlugin before LimbFuseExercisePlugin, so the exercise file {path:?} \
                         cannot load; add DefaultPlugins (or AssetPlugin) first, or use from_file"
                    );
                    error!("limbfuse: no exercise: {e}");
                    progress.error = Some(e);
                }
            }
            Err(e) => {
                error!("limbfuse: no exercise: {e}");
                progress.error = Some(e.clone());
            }
        }
        let schedule = LimbFuseSchedule::of(app);
        app.register_type::<ExerciseProgress>()
            .register_type::<ExerciseEvent>()
            .insert_resource(progress)
            .add_message::<ExerciseEvent>()
            .add_systems(schedule, count.after(LimbFuseSystems::Publish));
    }
}

/// An [`ExerciseConfig`] loaded from a RON file.
#[derive(Asset, TypePath, Debug, Clone, PartialEq)]
pub struct ExerciseAsset(pub ExerciseConfig);

/// Loads [`ExerciseAsset`]s from `.ron` files (chosen over other RON loaders by asset type).
#[derive(Default, TypePath)]
pub struct ExerciseLoader;

impl AssetLoader for ExerciseLoader {
    type Asset = ExerciseAsset;
    type Settings = ();
    type Error = crate::config_asset::ConfigLoadError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<Self::Asset, Self::Error> {
        let (origin, text) = crate::config_asset::read_text(reader, load_context).await?;
        parse_exercise(&text, &origin)
            .map(ExerciseAsset)
            .map_err(crate::config_asset::ConfigLoadError::Invalid)
    }

    fn extensions(&self) -> &[&str] {
        &["ron"]
    }
}

/// The exercise file the plugin follows, and its handle.
#[derive(Resource, Debug, Clone)]
pub struct ExerciseFile {
    /// Path in the asset folder.
    pub path: String,
    /// The loaded asset.
    pub handle: Handle<ExerciseAsset>,
}

/// Starts counting a newly loaded exercise; reports one that failed, keeping the last good one.
fn follow_exercise_file(
    file: Res<ExerciseFile>,
    assets: Res<Assets<ExerciseAsset>>,
    mut events: MessageReader<AssetEvent<ExerciseAsset>>,
    mut failures: MessageReader<AssetLoadFailedEvent<ExerciseAsset>>,
    mut progress: ResMut<ExerciseProgress>,
) {
    for failure in failures.read() {
        if failure.id == file.handle.id() {
            let message = failure.error.to_string();
            error!("limbfuse: exercise not applied, keeping the previous one: {message}");
            progress.error = Some(message);
        }
    }
    for event in events.read() {
        let loaded = matches!(event, AssetEvent::Added { id } | AssetEvent::Modified { id } if *id == file.handle.id());
        if let Some(asset) = assets.get(&file.handle).filter(|_| loaded) {
            if progress.exercise() != Some(&asset.0) {
                progress.counter = Some(RepetitionCounter::new(asset.0.clone()));
                progress.state = None;
                info!("limbfuse: exercise {} from {}", asset.0.name, file.path);
            }
            progress.error = None;
        }
    }
}

/// The joints an exercise reads, from a fused body (world space: the angles do not depend on the
/// frame, and the trunk lean is from world up, which the sensor pose makes true vertical). The
/// posture's sides are the user's: with a mirrored pose, the user's right arm is the pose's left.
pub fn posture(body: &BodyPose, sensor: &SensorPose) -> Option<Posture> {
    let (left, right) = (
        body.arm(sensor.arm_of(Side::Left))?,
        body.arm(sensor.arm_of(Side::Right))?,
    );
    let hips = (body.leg(Side::Left)?.hip.position + body.leg(Side::Right)?.hip.position) / 2.0;
    let arm = |a: &crate::pose::LimbPose| [a.shoulder.position, a.elbow.position, a.wrist.position];
    Some(Posture {
        shoulder_centre: (left.shoulder.position + right.shoulder.position) / 2.0,
        hip_centre: hips,
        left: arm(left),
        right: arm(right),
    })
}

fn count(
    poses: Option<Res<FusedLimbPoses>>,
    sensor: Option<Res<SensorPose>>,
    mut progress: ResMut<ExerciseProgress>,
    mut events: MessageWriter<ExerciseEvent>,
) {
    let Some(poses) = poses else { return };
    let Some(body) = poses.player() else { return };
    let sensor = sensor.map(|s| *s).unwrap_or_default();
    let Some(posture) = posture(body, &sensor) else {
        return;
    };
    let ExerciseProgress { counter, state, .. } = &mut *progress;
    let Some(counter) = counter.as_mut() else {
        return;
    };
    let was_complete = counter.is_complete();
    let was_compensating = state.is_some_and(|s| s.compensating);
    let t = [Side::Left, Side::Right]
        .iter()
        .filter_map(|side| body.arm(*side).map(|a| a.sample_time))
        .fold(f64::NEG_INFINITY, f64::max);
    let now = counter.update(t, &posture);
    match now.finished {
        Some(rep) if rep.counted => {
            events.write(ExerciseEvent::Counted(rep));
        }
        Some(rep) => {
            events.write(ExerciseEvent::NotCounted(rep));
        }
        None => {}
    }
    if now.compensating && !was_compensating {
        events.write(ExerciseEvent::CompensationStarted {
            trunk_lean_deg: now.trunk_lean_deg,
        });
    } else if was_compensating && !now.compensating {
        events.write(ExerciseEvent::CompensationEnded);
    }
    if counter.is_complete() && !was_complete {
        events.write(ExerciseEvent::SetComplete);
    }
    *state = Some(now);
}
