//! Rehab exercises in an app: an exercise ([`ExerciseConfig`], usually from an
//! `assets/exercises/*.ron` file) counted on the first tracked body's fused pose every frame,
//! from the first time the arm is at rest (so the calibration T-pose is no repetition).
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
//!     .add_plugins(LimbFuseExercisePlugin::from_file("assets/exercises/shoulder_abduction.ron"))
//!     .add_systems(Update, cheer)
//!     .run();
//! ```

use std::path::PathBuf;

use bevy::prelude::*;
use limbfuse::Side;
use limbfuse::exercise::{ExerciseConfig, ExerciseState, Posture, Repetition, RepetitionCounter};

use crate::pose::{BodyPose, FusedLimbPoses};
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};
use crate::world_space::SensorPose;

/// Counts one exercise on the player's fused pose. Runs in the stages' schedule after
/// [`LimbFuseSystems::Publish`], so `Update` systems see this frame's count.
#[derive(Debug, Clone)]
pub struct LimbFuseExercisePlugin {
    exercise: Result<ExerciseConfig, String>,
}

impl LimbFuseExercisePlugin {
    /// The exercise given in code.
    pub fn new(exercise: ExerciseConfig) -> Self {
        LimbFuseExercisePlugin {
            exercise: exercise
                .validate()
                .map(|()| exercise)
                .map_err(|e| e.to_string()),
        }
    }

    /// The exercise in a RON file. A file that cannot be read or is malformed is logged (file,
    /// line and field) and kept in [`ExerciseProgress::error`]; nothing is counted.
    pub fn from_file(path: impl Into<PathBuf>) -> Self {
        LimbFuseExercisePlugin {
            exercise: limbfuse_io::exercise::load_exercise(path.into()).map_err(|e| e.to_string()),
        }
    }
}

/// Something that happened in the exercise this frame. Read with `MessageReader<ExerciseEvent>`.
#[derive(Message, Debug, Clone, PartialEq)]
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
#[derive(Resource, Debug, Clone)]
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
        let progress = match &self.exercise {
            Ok(exercise) => ExerciseProgress {
                counter: Some(RepetitionCounter::new(exercise.clone())),
                state: None,
                error: None,
            },
            Err(e) => {
                error!("limbfuse: no exercise: {e}");
                ExerciseProgress {
                    counter: None,
                    state: None,
                    error: Some(e.clone()),
                }
            }
        };
        let schedule = LimbFuseSchedule::of(app);
        app.insert_resource(progress)
            .add_message::<ExerciseEvent>()
            .add_systems(schedule, count.after(LimbFuseSystems::Publish));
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
