//! Resets on demand, and a calibration kept across restarts in a file: the plugin side of
//! [`limbfuse::fusion::restart`].
//!
//! # Resets
//!
//! Write a [`TrackingReset`] message; in the next `LimbFuseSystems::Fuse` every IMU set's tracker
//! does it, before that frame's samples:
//!
//! - [`Reset::Full`]: everything is calibrated again from the next still pose (bone lengths,
//!   headings, mountings); the arms follow the camera until then.
//! - [`Reset::Yaw`]: each IMU's heading is fitted from the camera anew (after a sensor's filter
//!   drifted or was knocked); the mountings are kept.
//! - [`Reset::Mounting`]: each IMU's mounting is found anew from the next arm raise (after a strap
//!   slipped).
//!
//! Yaw and mounting resets need the limbfuse method and a calibrated arm; otherwise they do
//! nothing. A SlimeVR tracker's reset button does the same
//! ([`slimevr_trackers`](crate::source::slimevr_trackers)): the plugin writes the message for it,
//! with the source's id in [`TrackingReset::source`].
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//!
//! /// The game's menu (or keys: `keys.just_pressed(KeyCode::KeyY)` with Bevy's keyboard input).
//! #[derive(Resource, Default)]
//! struct Menu {
//!     yaw_reset_clicked: bool,
//! }
//!
//! fn reset_from_menu(mut menu: ResMut<Menu>, mut resets: MessageWriter<TrackingReset>) {
//!     if std::mem::take(&mut menu.yaw_reset_clicked) {
//!         resets.write(TrackingReset::yaw());
//!     }
//! }
//!
//! let mut app = App::new();
//! app.add_plugins((MinimalPlugins, LimbFusePlugins::default()))
//!     .init_resource::<Menu>()
//!     .add_systems(Update, reset_from_menu);
//! app.world_mut().resource_mut::<Menu>().yaw_reset_clicked = true;
//! app.update(); // written in `Update`, done in the next frame's `Fuse`
//! app.update();
//! ```
//!
//! # A saved calibration file
//!
//! With [`LimbFusePlugins::with_calibration_file`](crate::LimbFusePlugins::with_calibration_file)
//! (or a [`CalibrationFile`] resource inserted before the first frame), the plugin:
//!
//! - at its first frame, reads the file if it exists ([`limbfuse_io::calibration`], one saved
//!   calibration per IMU set) and restores each set from it, so the user need not hold the
//!   calibration pose; where the camera sees the arm still where it was saved, tracking carries
//!   on from the saved pose at once. A file that cannot be read or parsed, or a calibration that
//!   does not fit the IMU sets or the method, is a `warn!` naming the file and the problem and
//!   is in [`CalibrationFileStatus::error`]; tracking then calibrates from the pose as usual (and
//!   the file is replaced at the next save). A restart of tracking (a new config or IMU sets)
//!   restores the same way from what the file holds;
//! - writes the file whenever an arm's calibration or an IMU's mounting changed (a calibration
//!   pose, a reset, a mounting found), at most once every [`SAVE_INTERVAL_S`] of session time,
//!   and once more when the app exits ([`AppExit`]) with the pose of that moment. A file is
//!   written whole through a temporary file, so a crash mid-write keeps the previous one;
//! - publishes how each restored arm fared in [`BodyStatus::saved_calibration`](crate::BodyStatus::saved_calibration)
//!   (checking, kept, or rejected when the camera sees other bone lengths: someone else, or a
//!   moved camera), and the file's state in [`TrackingStatus::calibration_file`].
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//!
//! App::new()
//!     .add_plugins((
//!         DefaultPlugins,
//!         LimbFusePlugins::default().with_calibration_file("limbfuse-calibration.ron"),
//!     ))
//!     .add_systems(Update, show_saved_calibration)
//!     .run();
//!
//! fn show_saved_calibration(status: Res<TrackingStatus>) {
//!     for body in &status.bodies {
//!         if let [Some(left), Some(right)] = body.saved_calibration {
//!             info!("saved calibration: left {left:?}, right {right:?}");
//!         }
//!     }
//! }
//! ```

use std::path::{Path, PathBuf};

use bevy::app::AppExit;
use bevy::prelude::{Message, MessageReader, ReflectDefault, Res, ResMut, Resource, info, warn};
use bevy::reflect::Reflect;
use limbfuse::Side;
/// What a reset starts over, and what a saved calibration holds (the core's types).
pub use limbfuse::fusion::{Reset, RestoreError, SavedCalibration, SavedCalibrationCheck};
use limbfuse::people::People;
use limbfuse_io::source::SourceId;

use crate::source::Sources;
use crate::status::TrackingStatus;
use crate::tracking::Trackers;

/// A reset of every IMU set's tracking ([`Reset`]): write it with
/// `MessageWriter<TrackingReset>`; the next `LimbFuseSystems::Fuse` does it (see the
/// [module docs](self)). The plugin writes one itself for a device's reset button (a SlimeVR
/// tracker's), so a reader sees those too.
#[derive(Reflect, Message, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct TrackingReset {
    /// What to start over.
    pub reset: Reset,
    /// The source whose device asked for it (a SlimeVR tracker's button); `None` when the game
    /// did.
    pub source: Option<SourceId>,
}

impl TrackingReset {
    /// A reset the game asks for.
    pub fn new(reset: Reset) -> TrackingReset {
        TrackingReset {
            reset,
            source: None,
        }
    }

    /// [`Reset::Full`]: calibrate again from the next still pose.
    pub fn full() -> TrackingReset {
        TrackingReset::new(Reset::Full)
    }

    /// [`Reset::Yaw`]: fit each IMU's heading from the camera anew.
    pub fn yaw() -> TrackingReset {
        TrackingReset::new(Reset::Yaw)
    }

    /// [`Reset::Mounting`]: find each IMU's mounting anew from the next arm raise.
    pub fn mounting() -> TrackingReset {
        TrackingReset::new(Reset::Mounting)
    }
}

impl From<Reset> for TrackingReset {
    fn from(reset: Reset) -> TrackingReset {
        TrackingReset::new(reset)
    }
}

/// The least session time between two saves of the calibration file while the calibration
/// changes (the limbfuse method refines bone lengths and mountings as it goes), s.
pub const SAVE_INTERVAL_S: f64 = 5.0;
/// How often, s of session time, the calibration is compared with the file once a save is due:
/// each comparison builds every set's saved calibration, not worth doing at every frame.
const CHECK_INTERVAL_S: f64 = 0.5;
/// A bone length that changed by less than this is not a change worth a save, m: the limbfuse
/// method's refinement wanders by a few millimetres (seen on the simulator: within ±4 mm,
/// once 14 mm, over five-second spans).
const LENGTH_CHANGE_M: f32 = 0.01;
/// A mounting that turned by less than this is not a change worth a save, degrees (the
/// refinement wanders within about 2°, once 3°, over five-second spans).
const MOUNTING_CHANGE_DEG: f32 = 3.0;

/// The state of the calibration file, in [`TrackingStatus::calibration_file`].
#[derive(Reflect, Debug, Clone, Default, PartialEq)]
#[reflect(Debug, Default, PartialEq)]
pub struct CalibrationFileStatus {
    /// The file.
    pub path: String,
    /// The IMU sets restored from the file (each set's index), at the start or at tracking's
    /// last restart. Whether each arm's calibration was then kept is in
    /// [`BodyStatus::saved_calibration`](crate::BodyStatus::saved_calibration).
    pub restored_sets: Vec<usize>,
    /// Times the file was written since the start.
    pub saves: u32,
    /// The last problem with the file (unreadable, bad RON, a calibration that does not fit, a
    /// failed write), until the next successful restore or save.
    pub error: Option<String>,
}

/// The saved calibration file the plugin restores from and saves to (see the [module docs](self)).
/// Inserted by [`LimbFusePlugins::with_calibration_file`](crate::LimbFusePlugins::with_calibration_file);
/// insert it yourself before the first frame to the same effect.
#[derive(Resource, Debug)]
pub struct CalibrationFile {
    path: PathBuf,
    /// The file has been read (at the first frame).
    read: bool,
    /// What the file holds, per IMU set: as read, or as last written. `None`: no file yet (or
    /// one that could not be read).
    written: Option<Vec<SavedCalibration>>,
    /// Session time of the last save.
    saved_at: Option<f64>,
    /// Session time the calibration was last compared with the file.
    checked_at: Option<f64>,
    status: CalibrationFileStatus,
}

impl CalibrationFile {
    /// The file at `path` (a plain path on disk, not in the asset folder; written to).
    pub fn new(path: impl Into<PathBuf>) -> CalibrationFile {
        let path = path.into();
        CalibrationFile {
            status: CalibrationFileStatus {
                path: path.display().to_string(),
                ..CalibrationFileStatus::default()
            },
            path,
            read: false,
            written: None,
            saved_at: None,
            checked_at: None,
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its state, as [`TrackingStatus::calibration_file`] has it.
    pub fn status(&self) -> &CalibrationFileStatus {
        &self.status
    }

    /// What the file holds now, per IMU set (`None` before it is read, or with no file).
    pub fn saved(&self) -> Option<&[SavedCalibration]> {
        self.written.as_deref()
    }

    /// Reads the file once: a missing file is no error (nothing saved yet).
    fn read(&mut self) {
        if std::mem::replace(&mut self.read, true) {
            return;
        }
        match self.path.try_exists() {
            Ok(false) => {
                info!(
                    "limbfuse: no saved calibration at {} yet; calibrating from the pose",
                    self.path.display()
                );
                return;
            }
            Ok(true) => {}
            // Cannot tell: let the read say why.
            Err(_) => {}
        }
        match limbfuse_io::calibration::load_calibration(&self.path) {
            Ok(sets) => self.written = Some(sets),
            Err(err) => {
                warn!(
                    "limbfuse: saved calibration not used: {err}; calibrating from the pose \
                     (the file is replaced at the next save)"
                );
                self.status.error = Some(err.to_string());
            }
        }
    }

    /// Restores every IMU set from what the file holds into freshly built `people`.
    fn restore_into(&mut self, people: &mut People, at_start: bool) {
        self.status.restored_sets.clear();
        let Some(sets) = self.written.clone() else {
            return;
        };
        let mut problems = Vec::new();
        for (set, saved) in sets.iter().enumerate() {
            if saved.arms.is_empty() {
                continue;
            }
            match people.restore(set, saved) {
                Ok(()) => {
                    let arms: Vec<Side> = saved.arms.iter().map(|a| a.side).collect();
                    info!(
                        "limbfuse: IMU set {set} restored from {} (arms {arms:?})",
                        self.path.display()
                    );
                    self.status.restored_sets.push(set);
                }
                // After a switch of method while running: no surprise, no warning.
                Err(RestoreError::Method(method)) if !at_start => info!(
                    "limbfuse: saved calibration {} not restored under the {} method",
                    self.path.display(),
                    method.name()
                ),
                Err(err) => {
                    warn!(
                        "limbfuse: saved calibration {} not restored for IMU set {set}: {err}; \
                         it calibrates from the pose",
                        self.path.display()
                    );
                    problems.push(format!("{}: IMU set {set}: {err}", self.path.display()));
                }
            }
        }
        if !problems.is_empty() {
            self.status.error = Some(problems.join("; "));
        } else if !self.status.restored_sets.is_empty() {
            self.status.error = None;
        }
    }

    /// Writes `sets` now, at session time `now`.
    fn save(&mut self, sets: Vec<SavedCalibration>, now: f64) {
        self.saved_at = Some(now);
        match limbfuse_io::calibration::save_calibration(&self.path, &sets) {
            Ok(()) => {
                self.status.saves += 1;
                self.status.error = None;
                self.written = Some(sets);
            }
            Err(err) => {
                let message = format!("cannot save the calibration: {err}");
                // Once per distinct problem: it is retried every SAVE_INTERVAL_S.
                if self.status.error.as_ref() != Some(&message) {
                    warn!("limbfuse: {message}");
                }
                self.status.error = Some(message);
            }
        }
    }
}

/// What the file should hold now, per IMU set: each arm as its tracker would save it; an arm
/// the tracker has calibrated but cannot save this moment (an IMU fitting its heading or
/// finding its mounting after a reset), or one restored from the file that the camera has not
/// shown yet, keeps what the file has. An arm that is not calibrated (a full reset, a saved
/// calibration the camera rejected) is left out.
fn current_calibration(
    people: &People,
    written: Option<&[SavedCalibration]>,
) -> Vec<SavedCalibration> {
    (0..people.sets().count())
        .map(|set| {
            let Some(tracker) = people.set_tracker(set) else {
                return SavedCalibration::default();
            };
            let now = tracker.saved_calibration();
            let before = written.and_then(|w| w.get(set));
            let arms = [Side::Left, Side::Right]
                .into_iter()
                .filter_map(|side| {
                    if let Some(arm) = now.arms.iter().find(|a| a.side == side) {
                        return Some(arm.clone());
                    }
                    let keep = tracker.calibration_wait(side).is_none()
                        || tracker.saved_calibration_check(side)
                            == Some(SavedCalibrationCheck::Checking);
                    if !keep {
                        return None;
                    }
                    before?.arms.iter().find(|a| a.side == side).cloned()
                })
                .collect();
            // The feet as the tracker holds them: restored from the file (and kept) or measured;
            // none once a restored arm proved someone else's.
            SavedCalibration {
                arms,
                feet: now.feet,
            }
        })
        .collect()
}

/// Whether `now` differs from what the file holds by more than the method's refinements: an arm
/// or an IMU more or less, a bone length, a mounting. Where the arm was (shoulder, segment
/// orientations) is not compared: it changes at every movement.
fn calibration_changed(now: &[SavedCalibration], written: Option<&[SavedCalibration]>) -> bool {
    let Some(written) = written else {
        return now.iter().any(|set| !set.arms.is_empty());
    };
    if now.len() != written.len() {
        return true;
    }
    now.iter().zip(written).any(|(a, b)| {
        // A stance measured, or dropped: the rest of the stance only refines.
        a.feet.map(|f| f.is_some()) != b.feet.map(|f| f.is_some())
            || a.arms.len() != b.arms.len()
            || a.arms.iter().zip(&b.arms).any(|(a, b)| {
                let lengths = [
                    (a.upper_arm_m, b.upper_arm_m),
                    (a.forearm_m, b.forearm_m),
                    (a.hand_m, b.hand_m),
                ];
                a.side != b.side
                    || a.imus.len() != b.imus.len()
                    || lengths.iter().any(|(x, y)| (x - y).abs() > LENGTH_CHANGE_M)
                    || a.imus.iter().zip(&b.imus).any(|(x, y)| {
                        x.device_id != y.device_id
                            || x.segment != y.segment
                            || x.sensor_to_segment.angle_between(y.sensor_to_segment)
                                > MOUNTING_CHANGE_DEG.to_radians()
                    })
            })
    })
}

/// `Ingest`, after a restart of tracking: the file read (at the first frame) and each IMU set
/// restored from it into the freshly built trackers.
pub(crate) fn restore_saved_calibration(
    mut state: ResMut<Trackers>,
    file: Option<ResMut<CalibrationFile>>,
) {
    let Some(at_start) = state.take_restore_due() else {
        return;
    };
    let Some(mut file) = file else {
        return;
    };
    file.read();
    file.restore_into(state.people_mut(), at_start);
}

/// `Fuse`, before the samples: the resets asked for since the last frame, by the game or a
/// device.
pub(crate) fn apply_resets(
    mut resets: MessageReader<TrackingReset>,
    mut state: ResMut<Trackers>,
    sources: Res<Sources>,
) {
    for reset in resets.read() {
        let from = match reset.source {
            None => "the app".to_string(),
            Some(id) => sources
                .get(id)
                .map_or_else(|| format!("source {}", id.get()), |s| s.name().to_string()),
        };
        info!("limbfuse: {:?} reset, asked by {from}", reset.reset);
        state.reset(reset.reset);
    }
}

/// `Publish`: the calibration file written when the calibration changed (at most every
/// [`SAVE_INTERVAL_S`]), and its state into [`TrackingStatus::calibration_file`].
pub(crate) fn save_changed_calibration(
    state: Res<Trackers>,
    file: Option<ResMut<CalibrationFile>>,
    mut status: ResMut<TrackingStatus>,
) {
    let Some(mut file) = file else {
        status.calibration_file = None;
        return;
    };
    if file.read {
        let now = state.session_time();
        // A clock far back (tracking started afresh) counts as due.
        let since = |at: Option<f64>, interval| at.is_none_or(|t| now - t >= interval || now < t);
        let due = since(file.saved_at, SAVE_INTERVAL_S) && since(file.checked_at, CHECK_INTERVAL_S);
        if due {
            file.checked_at = Some(now);
            let current = current_calibration(state.people(), file.written.as_deref());
            if calibration_changed(&current, file.written.as_deref()) {
                file.save(current, now);
            }
        }
    }
    if status.calibration_file.as_ref() != Some(&file.status) {
        status.calibration_file = Some(file.status.clone());
    }
}

/// `Last`, when the app exits: the calibration written once more, with where the arms are now,
/// so that a restart where the user stands still carries on from this pose.
pub(crate) fn save_calibration_on_exit(
    mut exits: MessageReader<AppExit>,
    state: Res<Trackers>,
    file: Option<ResMut<CalibrationFile>>,
    mut status: ResMut<TrackingStatus>,
) {
    if exits.read().count() == 0 {
        return;
    }
    let Some(mut file) = file else {
        return;
    };
    if !file.read {
        return;
    }
    let current = current_calibration(state.people(), file.written.as_deref());
    let nothing_to_keep = file.written.is_none() && current.iter().all(|s| s.arms.is_empty());
    if !nothing_to_keep && file.written.as_deref() != Some(&current[..]) {
        file.save(current, state.session_time());
        info!(
            "limbfuse: calibration saved to {} at exit",
            file.path.display()
        );
        status.calibration_file = Some(file.status.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::Segment;
    use limbfuse::fusion::{SavedArm, SavedImu};
    use limbfuse::glam::{Quat, Vec3};

    fn arm(side: Side, upper_arm_m: f32, mounting: Quat) -> SavedArm {
        SavedArm {
            side,
            upper_arm_m,
            forearm_m: 0.25,
            hand_m: 0.08,
            shoulder: Some(Vec3::new(-0.19, 0.45, 2.0)),
            imus: vec![SavedImu {
                device_id: 0,
                segment: Segment::UpperArm,
                sensor_to_segment: mounting,
                segment_to_camera: Some(Quat::IDENTITY),
            }],
        }
    }

    #[test]
    fn only_a_calibration_that_changed_beyond_refinement_is_saved() {
        let one = |upper, mounting| {
            vec![SavedCalibration {
                arms: vec![arm(Side::Left, upper, mounting)],
                ..SavedCalibration::default()
            }]
        };
        let saved = one(0.30, Quat::IDENTITY);
        assert!(calibration_changed(&saved, None));
        assert!(!calibration_changed(&[SavedCalibration::default()], None));
        // Refinements and a moved arm: no save.
        let mut moved = one(0.305, Quat::from_rotation_x(2_f32.to_radians()));
        moved[0].arms[0].shoulder = Some(Vec3::ZERO);
        moved[0].arms[0].imus[0].segment_to_camera = Some(Quat::from_rotation_z(1.0));
        assert!(!calibration_changed(&moved, Some(&saved)));
        // A length, a mounting, an arm more or less: a save.
        assert!(calibration_changed(
            &one(0.32, Quat::IDENTITY),
            Some(&saved)
        ));
        assert!(calibration_changed(
            &one(0.30, Quat::from_rotation_y(5f32.to_radians())),
            Some(&saved)
        ));
        assert!(calibration_changed(
            &[SavedCalibration::default()],
            Some(&saved)
        ));
        // q and -q are the same mounting.
        assert!(!calibration_changed(
            &one(0.30, -Quat::IDENTITY),
            Some(&saved)
        ));
    }
}
