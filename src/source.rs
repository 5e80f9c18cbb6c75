//! Where samples come from: anything that yields [`SensorEvent`]s in time order.
//!
//! The sources themselves need no engine and live in [`limbfuse_io::source`] (the `limbfuse`
//! command reads devices through the same ones); they are re-exported here under their old paths.
//! Three kinds ship with the plugin:
//!
//! - [`SimulatorSource`]: the built-in simulator (the default when no source is configured),
//!   releasing a seeded, deterministic session as the app's clock reaches each sample.
//! - [`ScriptedSource`]: given frames and samples, released the same way; for a user's own
//!   headless tests.
//! - [`ThreadSource`]: a device read on its own thread (reads block), its samples crossing into the
//!   ECS through a bounded channel, so a stalled frame never blocks the device and a flood never
//!   grows memory without bound: when the channel is full the newest sample is dropped and counted.
//!
//! Serial IMUs ([`serial_imu`]), UDP skeleton streams ([`udp_skeletons`]), SlimeVR trackers
//! ([`slimevr_trackers`]), a VMC sender's trackers and bones (`vmc_input`, feature `vmc`) and
//! recorded sessions ([`session_file`]) are built on these. The
//! [`Sources`] resource holds the app's sources, each under a stable [`SourceId`]: add and remove
//! them while the app runs.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//! use bevy_limbfuse::source::{ScriptedSource, Sources};
//!
//! let mut app = App::new();
//! app.add_plugins((MinimalPlugins, LimbFusePlugins::default().without_default_simulator()));
//! let script = app.world_mut().resource_mut::<Sources>().add(ScriptedSource::new("script", Vec::new()));
//! app.update(); // started and polled in this frame's `Ingest`
//! assert_eq!(app.world().resource::<TrackingStatus>().source(script).map(|s| s.events), Some(0));
//! app.world_mut().resource_mut::<Sources>().remove(script); // e.g. a device unplugged for good
//! app.update();
//! assert!(app.world().resource::<TrackingStatus>().sources.is_empty());
//! ```

use std::collections::{BTreeMap, BTreeSet};

use bevy::prelude::{Deref, DerefMut, Local, MessageWriter, Res, ResMut, Resource, error};
use limbfuse::people::ImuSet;
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::{SimConfig, SimSession, simulate};

/// A VMC sender's trackers and bones as an orientation source (feature `vmc`): see
/// [`limbfuse_io::source::vmc_input`] and [`limbfuse_io::vmc::input`].
#[cfg(feature = "vmc")]
pub use limbfuse_io::source::vmc_input;
pub use limbfuse_io::source::{
    SampleSender, SampleSource, ScriptedSource, SourceId, SourceSet, SourceState, SourceStatus,
    ThreadSource, serial_imu, session_file, slimevr_trackers, udp_skeletons,
};

/// A camera's frames through BlazePose as a skeleton source (feature `pose`): see
/// [`limbfuse_io::source::pose_frames`].
#[cfg(feature = "pose")]
pub use limbfuse_io::source::pose_frames;
/// What a camera source needs besides its frames (feature `pose`).
#[cfg(feature = "pose")]
pub use limbfuse_pose::stream::PoseSettings;

use crate::alert::TrackingAlert;

/// A folder of PNG or JPEG frames at `rate_hz`, in file-name order, as the camera (feature
/// `pose`): played like a webcam, in real time from when the source starts, each frame through
/// BlazePose on the source's own thread (a frame inference cannot reach in time is replaced by
/// the next, and counted). For anyone with a recording; a test that needs every frame used gives
/// [`pose_frames`] its own [`limbfuse_pose::stream::FrameSource`].
///
/// # Errors
///
/// The folder holds no image or cannot be read, or the models cannot be loaded; the error names
/// the folder or the model file.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy_limbfuse::prelude::*;
/// use bevy_limbfuse::source::{PoseSettings, Sources, frame_folder};
///
/// let mut app = App::new();
/// app.add_plugins((MinimalPlugins, LimbFusePlugins::default().without_default_simulator()));
/// let camera = frame_folder("recording/", 30.0, &PoseSettings::default())?;
/// app.world_mut().resource_mut::<Sources>().add(camera);
/// # Ok::<(), limbfuse_pose::stream::StreamError>(())
/// ```
#[cfg(feature = "pose")]
pub fn frame_folder(
    dir: impl AsRef<std::path::Path>,
    rate_hz: f64,
    settings: &PoseSettings,
) -> Result<ThreadSource, limbfuse_pose::stream::StreamError> {
    use limbfuse_pose::stream::{FrameFolder, StreamError};
    let folder = FrameFolder::open(dir, rate_hz)
        .map_err(StreamError::Source)?
        .paced();
    let stream = settings.stream().map_err(StreamError::Pipeline)?;
    Ok(pose_frames(Box::new(folder), stream))
}

/// Which webcam, at what size and rate (feature `webcam`).
#[cfg(feature = "webcam")]
pub use limbfuse_pose::webcam::WebcamConfig;

/// A webcam as the camera (feature `webcam`): its frames through BlazePose on the source's own
/// thread, the newest frame always (one inference has not reached is replaced and counted in
/// [`limbfuse_io::source::PoseSourceStatus::dropped_frames`]), so the game's frame never waits on
/// inference. A camera unplugged mid-session shows as [`SourceState`]`::Reconnecting` and is
/// reopened when it is back.
///
/// # Errors
///
/// No such camera (the error names the backend and the device, e.g. `webcam 0 (V4L2,
/// /dev/video0): no such device`), or the models cannot be loaded.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy_limbfuse::prelude::*;
/// use bevy_limbfuse::source::{PoseSettings, Sources, WebcamConfig, webcam};
///
/// let mut app = App::new();
/// app.add_plugins((MinimalPlugins, LimbFusePlugins::default().without_default_simulator()));
/// let settings = PoseSettings { mirrored: false, ..PoseSettings::default() };
/// match webcam(WebcamConfig::default(), &settings) {
///     Ok(camera) => {
///         app.world_mut().resource_mut::<Sources>().add(camera);
///     }
///     Err(error) => eprintln!("no webcam: {error}"),
/// }
/// ```
#[cfg(feature = "webcam")]
pub fn webcam(
    config: WebcamConfig,
    settings: &PoseSettings,
) -> Result<ThreadSource, limbfuse_pose::stream::StreamError> {
    use limbfuse_pose::stream::StreamError;
    let camera = limbfuse_pose::webcam::Webcam::open(config).map_err(StreamError::Source)?;
    let stream = settings.stream().map_err(StreamError::Pipeline)?;
    Ok(pose_frames(Box::new(camera), stream))
}
use crate::status::TrackingStatus;

/// The sources the plugin drains every frame, each under a stable [`SourceId`].
///
/// Add and remove sources at any time (through [`SourceSet`]'s methods): one added is started in
/// the next `Ingest` on the app's clock, one removed is dropped (a [`ThreadSource`]'s reader
/// stops) and leaves [`TrackingStatus::sources`] in the next `Publish`; the others go on
/// untouched, counters and all.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_limbfuse::source::{SimulatorSource, Sources};
///
/// // A system that swaps whatever runs for a fresh simulator.
/// fn restart_simulator(mut sources: ResMut<Sources>) {
///     sources.clear();
///     sources.add(SimulatorSource::seeded(1).looping());
/// }
/// # let _ = restart_simulator;
/// ```
#[derive(Resource, Default, Debug, Deref, DerefMut)]
pub struct Sources(pub SourceSet);

/// `Publish`: every source's state and counters into [`TrackingStatus::sources`], one
/// [`TrackingAlert::SourceFailed`] per source that failed, and a camera source's
/// [`TrackingAlert::CameraSeesNoPerson`] / [`TrackingAlert::CameraSeesPerson`] as its frames stop
/// and start giving a pose.
pub(crate) fn publish_source_status(
    sources: Res<Sources>,
    mut status: ResMut<TrackingStatus>,
    mut alerts: MessageWriter<TrackingAlert>,
    mut reported: Local<BTreeSet<SourceId>>,
    mut no_pose: Local<BTreeMap<SourceId, Option<String>>>,
) {
    status.sources = sources.status();
    // Ids are never reused, so forgetting removed ones only keeps the set small.
    reported.retain(|id| sources.get(*id).is_some());
    no_pose.retain(|id, _| sources.get(*id).is_some());
    for source in &status.sources {
        let Some(pose) = &source.pose else { continue };
        // Before the first frame there is nothing to say either way.
        if pose.frames == 0 {
            continue;
        }
        let before = no_pose.entry(source.id).or_default();
        if *before == pose.no_pose {
            continue;
        }
        let before = std::mem::replace(before, pose.no_pose.clone());
        match (before, &pose.no_pose) {
            (_, Some(reason)) => {
                alerts.write(TrackingAlert::CameraSeesNoPerson {
                    id: source.id,
                    source: source.name.clone(),
                    reason: reason.clone(),
                });
            }
            (Some(_), None) => {
                alerts.write(TrackingAlert::CameraSeesPerson {
                    id: source.id,
                    source: source.name.clone(),
                });
            }
            _ => {}
        }
    }
    for source in &status.sources {
        if let SourceState::Failed(reason) = &source.state
            && reported.insert(source.id)
        {
            error!("limbfuse: source {} failed: {reason}", source.name);
            alerts.write(TrackingAlert::SourceFailed {
                id: source.id,
                source: source.name.clone(),
                reason: reason.clone(),
            });
        }
    }
}

/// The built-in simulator: the paper's protocol played by a simulated subject with a Kinect v1
/// and four MPU-6050s (see `limbfuse_sim`), released as the app's clock advances.
///
/// When `looping`, a new session (the next seed) follows the last one, shifted in time, so the
/// simulated user keeps moving.
#[derive(Debug)]
pub struct SimulatorSource {
    config: SimConfig,
    looping: bool,
    script: ScriptedSource,
    session: SimSession,
    offset_s: f64,
}

impl SimulatorSource {
    /// A simulator playing `config`'s session once.
    pub fn new(config: SimConfig) -> SimulatorSource {
        let session = simulate(&config);
        SimulatorSource {
            script: shifted_script(&session, 0.0),
            session,
            config,
            looping: false,
            offset_s: 0.0,
        }
    }

    /// A simulator with this seed and every other parameter at its default.
    pub fn seeded(seed: u64) -> SimulatorSource {
        SimulatorSource::new(SimConfig {
            seed,
            ..SimConfig::default()
        })
    }

    /// Plays session after session, for as long as the app runs.
    pub fn looping(mut self) -> SimulatorSource {
        self.looping = true;
        self
    }

    /// Starts the session at session time `offset_s` instead of 0: a simulator added to a
    /// running app (after a method switch, say) then begins with its T-pose now.
    ///
    /// ```
    /// use bevy_limbfuse::{SampleSource, SimulatorSource};
    ///
    /// let mut simulator = SimulatorSource::seeded(1).starting_at(60.0);
    /// let mut events = Vec::new();
    /// simulator.poll(59.9, &mut events);
    /// assert!(events.is_empty());
    /// simulator.poll(60.1, &mut events);
    /// assert!(!events.is_empty() && events.iter().all(|e| e.timestamp() >= 60.0));
    /// ```
    pub fn starting_at(mut self, offset_s: f64) -> SimulatorSource {
        self.offset_s = offset_s;
        self.script = shifted_script(&self.session, offset_s);
        self
    }

    /// The session being played (its truth is what tests and examples measure against); its
    /// timestamps start at [`SimulatorSource::offset_s`].
    pub fn session(&self) -> &SimSession {
        &self.session
    }

    /// When the session being played started, session seconds.
    pub fn offset_s(&self) -> f64 {
        self.offset_s
    }
}

impl SampleSource for SimulatorSource {
    fn name(&self) -> &str {
        "simulator"
    }

    fn poll(&mut self, until: f64, out: &mut Vec<SensorEvent>) {
        self.script.poll(until, out);
        while self.looping && self.script.state() == SourceState::Ended {
            // The whole session: with a second user it outlasts the first user's protocol.
            self.offset_s += self.session.duration_s;
            self.config.seed = self.config.seed.wrapping_add(1);
            self.session = simulate(&self.config);
            self.script = shifted_script(&self.session, self.offset_s);
            self.script.poll(until, out);
        }
    }

    fn state(&self) -> SourceState {
        self.script.state()
    }

    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        Some(self.session.placements.clone())
    }

    fn imu_sets(&self) -> Option<Vec<ImuSet>> {
        Some(
            self.session
                .imu_sets
                .iter()
                .map(|set| ImuSet::new(set.clone()))
                .collect(),
        )
    }
}

/// The session's events moved `offset_s` later.
fn shifted_script(session: &SimSession, offset_s: f64) -> ScriptedSource {
    let shifted = session.events.iter().cloned().map(|mut e| {
        *e.timestamp_mut() += offset_s;
        e
    });
    ScriptedSource::new("simulator", shifted.collect())
}
