//! An optional recorder that writes the fused pose as CSV while the app runs: the format of
//! `limbfuse replay --export` (`limbfuse_io::export`), one row per frame that brought samples, for
//! rehab reports and research sessions.

use bevy::prelude::*;
use limbfuse::Side;
use limbfuse_io::export::{CsvExporter, PoseRow};

use crate::pose::FusedLimbPoses;
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};
use crate::status::TrackingStatus;
use crate::world_space::SensorPose;

/// Adds the CSV recorder. A file that cannot be created or written is logged and kept in
/// [`CsvRecorder::error`]; tracking goes on.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy_limbfuse::prelude::*;
/// use bevy_limbfuse::record::LimbFuseCsvRecorderPlugin;
///
/// App::new()
///     .add_plugins((DefaultPlugins, LimbFusePlugins::default()))
///     .add_plugins(LimbFuseCsvRecorderPlugin::new("session.csv"))
///     .run();
/// ```
#[derive(Debug, Clone)]
pub struct LimbFuseCsvRecorderPlugin {
    path: std::path::PathBuf,
}

impl LimbFuseCsvRecorderPlugin {
    /// Records to `path`.
    pub fn new(path: impl Into<std::path::PathBuf>) -> Self {
        LimbFuseCsvRecorderPlugin { path: path.into() }
    }
}

/// The recorder's file and state.
#[derive(Resource, Debug)]
pub struct CsvRecorder {
    exporter: Option<CsvExporter>,
    /// Why recording stopped or never started.
    pub error: Option<String>,
    /// The newest sample time written, per body (two bodies share timestamps).
    last_t: std::collections::BTreeMap<u32, f64>,
}

impl CsvRecorder {
    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.exporter.as_ref().map_or(0, CsvExporter::rows)
    }
}

impl Plugin for LimbFuseCsvRecorderPlugin {
    fn build(&self, app: &mut App) {
        let recorder = match CsvExporter::create(&self.path) {
            Ok(exporter) => CsvRecorder {
                exporter: Some(exporter),
                error: None,
                last_t: std::collections::BTreeMap::new(),
            },
            Err(e) => {
                error!("limbfuse: not recording: {e}");
                CsvRecorder {
                    exporter: None,
                    error: Some(e.to_string()),
                    last_t: std::collections::BTreeMap::new(),
                }
            }
        };
        // In the stages' own schedule, after they publish: this frame's pose whatever the
        // schedule is.
        let schedule = LimbFuseSchedule::of(app);
        app.insert_resource(recorder)
            .add_systems(schedule, write_rows.after(LimbFuseSystems::Publish));
        if !app.world().contains_resource::<TrackingStatus>() {
            warn!("limbfuse: add LimbFusePlugins before LimbFuseCsvRecorderPlugin");
        }
    }
}

/// Reads only what any plugin could: the published poses and the sensor's pose.
fn write_rows(
    poses: Option<Res<FusedLimbPoses>>,
    sensor: Option<Res<SensorPose>>,
    mut recorder: ResMut<CsvRecorder>,
) {
    let Some(poses) = poses else { return };
    let sensor = sensor.map(|s| *s).unwrap_or_default();
    let recorder = &mut *recorder;
    let Some(exporter) = recorder.exporter.as_mut() else {
        return;
    };
    recorder.last_t.retain(|id, _| poses.body(*id).is_some());
    for body in &poses.bodies {
        // The user's arms, in the camera's frame, as the method gave them.
        let arms =
            [Side::Left, Side::Right].map(|side| body.arm(sensor.arm_of(side)).map(|a| a.camera));
        let t = arms
            .iter()
            .flatten()
            .map(|a| a.timestamp)
            .fold(f64::NEG_INFINITY, f64::max);
        let last = recorder
            .last_t
            .entry(body.body_id)
            .or_insert(f64::NEG_INFINITY);
        if t <= *last || !t.is_finite() {
            continue;
        }
        *last = t;
        let row = PoseRow {
            t,
            body: body.body_id,
            arms: [arms[0].as_ref(), arms[1].as_ref()],
            kinect_reliable: body.kinect_reliable,
        };
        if let Err(e) = exporter.write(&row).and_then(|()| exporter.flush()) {
            error!("limbfuse: recording stopped: {e}");
            recorder.error = Some(e.to_string());
            recorder.exporter = None;
            return;
        }
    }
}
