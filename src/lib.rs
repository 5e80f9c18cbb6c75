//! # bevy_limbfuse
//!
//! A Bevy plugin that tracks human limbs by fusing a Kinect-style skeleton camera with wearable
//! IMUs, after Glonek & Wojciechowski's correction method and beyond it. The method lives in the
//! engine-agnostic [`limbfuse`] crate (re-exported as [`core`]); this crate drains the sources,
//! runs the method as ordered ECS stages and publishes one resource game code reads.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//!
//! fn main() {
//!     App::new()
//!         // With no source configured, the built-in simulator plays a moving user.
//!         .add_plugins((DefaultPlugins, LimbFusePlugins::default()))
//!         .add_systems(Update, follow_hand)
//!         .run();
//! }
//!
//! // The player: the body wearing the IMUs (or, without IMUs, the nearest one).
//! fn follow_hand(player: Single<&BodyPose, With<Player>>) {
//!     if let Some(arm) = player.arm(LimbSide::Right) {
//!         info!("right hand at {}", arm.hand.position);
//!     }
//! }
//! ```
//!
//! # System sets
//!
//! Every frame, in the schedule the plugin was given (default [`PreUpdate`], after Bevy's input
//! systems), in this order:
//!
//! | set | what runs there |
//! | --- | --- |
//! | [`LimbFuseSystems::Ingest`] | every source drained up to this frame's session time, in timestamp order |
//! | [`LimbFuseSystems::Correct`] | non-finite and out-of-order samples dropped and counted; your sample corrections |
//! | [`LimbFuseSystems::Fuse`] | [`TrackingReset`]s done, then each body's tracker: the paper's corrections and the fusion, sample by sample |
//! | [`LimbFuseSystems::Publish`] | body entities spawned and despawned, each body's [`BodyPose`], [`FusedLimbPoses`], [`TrackingAlert`]s, [`TrackingStatus`] written |
//!
//! Game code in `Update` therefore reads this frame's pose. Samples are processed in timestamp
//! order whatever the frame rate, so 30 and 144 frames per second give the same pose for the same
//! samples.
//!
//! # Bodies, resources and messages
//!
//! - Each person in view is an entity ([`bodies`]): [`TrackedBody`] with its [`BodyPose`],
//!   spawned with a [`BodyAppeared`] message and despawned with a [`BodyLost`]; the wearer of
//!   an IMU set has [`ImuWearer`], the player [`Player`]. IMUs are bound to their wearer, not to
//!   a body id: a camera re-identification moves them, with their calibration, to the new id
//!   (see [`limbfuse::people`]). Two players: two [`ImuSets`].
//! - [`FusedLimbPoses`]: every body's pose in one resource, per body, per arm, shoulder/elbow/wrist/hand in world space with a
//!   confidence and a provenance each, segment rotations with the IMU's roll, the sample time;
//!   per leg, hip/knee/ankle/foot from the camera alone.
//! - [`TrackingStatus`]: per source its id, state and counters (events, drops, malformed input
//!   such as garbage serial lines), sample rates, rejected samples by reason, the last config
//!   error.
//! - [`TrackingAlert`] messages: turned away / back in range (the paper's §4.1 alert), Kinect or an
//!   IMU lost and back, calibration done, a source failed.
//! - [`TrackingReset`] messages, written by the game (or for a SlimeVR tracker's reset button):
//!   a full, yaw or mounting reset, done in the next `Fuse` ([`restart`]). A saved calibration
//!   file ([`LimbFusePlugins::with_calibration_file`]) spares the user the calibration pose at
//!   the next start.
//! - [`LimbFuseActiveConfig`]: the method's parameters (settable in code, or from a RON file with hot
//!   reload, [`LimbFuseConfigAssetPlugin`]); [`SensorPose`]: the camera's place in the world and the
//!   mirror option.
//!
//! # The parts
//!
//! [`LimbFusePlugins`] is a plugin group (as avian's is): [`LimbFuseSchedulePlugin`] (the sets),
//! [`LimbFuseTrackingPlugin`] (sources, trackers, publication) and [`LimbFuseConfigAssetPlugin`]
//! (the RON config file). Optional parts: [`record::LimbFuseCsvRecorderPlugin`] writes the pose as
//! CSV while the app runs; `vmc::LimbFuseVmcPlugin` (feature `vmc`) sends it to VMC receivers;
//! [`avatar::LimbFuseAvatarPlugin`] drives a skinned glTF humanoid from a body's pose.
//! Disable or replace any with
//! `LimbFusePlugins::default().build().disable::<…>()`.
//!
//! # Using it
//!
//! The user stands facing the camera in a T-pose (arms straight out) for the first 3 seconds: the
//! method calibrates bone lengths and each IMU's alignment from it. Each IMU is strapped with its
//! x axis along the bone, pointing away from the body.
#![warn(missing_docs)]

pub mod alert;
pub mod avatar;
pub mod bodies;
pub mod config_asset;
#[cfg(feature = "render")]
pub mod mannequin;
pub mod pose;
pub mod record;
pub mod rehab;
pub mod restart;
pub mod schedule;
pub mod source;
pub mod status;
pub mod tracking;
#[cfg(feature = "vmc")]
pub mod vmc;
pub mod world_space;

use std::path::PathBuf;
use std::sync::Mutex;

use bevy::app::{PluginGroup, PluginGroupBuilder, PreUpdate};
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use limbfuse::LimbFuseConfig;
use limbfuse::people::ImuSet;

pub use limbfuse as core;
/// Devices, session files and config files (`limbfuse_io`), for configuring sources.
pub use limbfuse_io as io;

pub use alert::TrackingAlert;
pub use bodies::{BodyAppeared, BodyLost, ImuWearer, Player, TrackedBody};
pub use config_asset::{LimbFuseConfigAsset, LimbFuseConfigAssetPlugin};
pub use pose::{BodyPose, FusedLimbPoses, JointPose, LegPose, LimbPose, Provenance};
pub use restart::{CalibrationFile, CalibrationFileStatus, TrackingReset};
pub use schedule::{LimbFuseSchedule, LimbFuseSchedulePlugin, LimbFuseSystems};
pub use source::{
    SampleSource, ScriptedSource, SimulatorSource, SourceId, SourceState, ThreadSource,
};
pub use status::{BodyStatus, SourceStatus, TrackingStatus};
pub use tracking::{
    ImuSets, LimbFuseActiveConfig, LimbFuseTrackingPlugin, SampleQueue, Sources, Trackers,
};
pub use world_space::SensorPose;

/// The usual imports. Names that could clash with a game's own carry the crate's name
/// ([`LimbSide`](prelude::LimbSide) is [`limbfuse::Side`]).
pub mod prelude {
    pub use crate::{
        BodyAppeared, BodyLost, BodyPose, FusedLimbPoses, ImuSets, ImuWearer, JointPose,
        LimbFuseActiveConfig, LimbFusePlugins, LimbFuseSystems, LimbPose, Player, Provenance,
        SensorPose, SimulatorSource, TrackedBody, TrackingAlert, TrackingReset, TrackingStatus,
    };
    pub use limbfuse::LimbFuseConfig;
    pub use limbfuse::Side as LimbSide;
    pub use limbfuse::fusion::FusionMethod;
    pub use limbfuse::people::{ImuSet, WearerRule};
}

/// limbfuse in one line: the stages, the tracking, the config file.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_limbfuse::prelude::*;
/// use bevy_limbfuse::ScriptedSource;
///
/// let plugin = LimbFusePlugins::default()
///     .with_source(ScriptedSource::new("my test", Vec::new()))
///     .with_sensor(SensorPose { mirror: false, ..SensorPose::default() });
/// let mut app = App::new();
/// app.add_plugins((MinimalPlugins, plugin));
/// app.update();
/// ```
pub struct LimbFusePlugins {
    schedule: Interned<dyn ScheduleLabel>,
    config: LimbFuseConfig,
    sensor: SensorPose,
    config_file: Option<String>,
    simulator_by_default: bool,
    sources: Vec<Box<dyn SampleSource>>,
    imu_sets: Option<Vec<ImuSet>>,
    calibration_file: Option<PathBuf>,
}

impl Default for LimbFusePlugins {
    fn default() -> Self {
        LimbFusePlugins {
            schedule: PreUpdate.intern(),
            config: LimbFuseConfig::default(),
            sensor: SensorPose::default(),
            config_file: None,
            simulator_by_default: true,
            sources: Vec::new(),
            imu_sets: None,
            calibration_file: None,
        }
    }
}

impl LimbFusePlugins {
    /// Runs the stages in `schedule` instead of [`PreUpdate`].
    pub fn in_schedule(mut self, schedule: impl ScheduleLabel) -> Self {
        self.schedule = schedule.intern();
        self
    }

    /// Starts with this config.
    pub fn with_config(mut self, config: LimbFuseConfig) -> Self {
        self.config = config;
        self
    }

    /// Follows this RON config file in the asset folder (e.g. `"limbfuse.ron"`), reloading it when
    /// it changes if Bevy's `file_watcher` feature is on.
    pub fn with_config_file(mut self, path: impl Into<String>) -> Self {
        self.config_file = Some(path.into());
        self
    }

    /// Places the sensor in the world.
    pub fn with_sensor(mut self, sensor: SensorPose) -> Self {
        self.sensor = sensor;
        self
    }

    /// Adds a source (the built-in simulator then no longer starts by itself).
    pub fn with_source(mut self, source: impl SampleSource) -> Self {
        self.sources.push(Box::new(source));
        self
    }

    /// The IMU sets and who wears each (two players: two sets, e.g. one
    /// [`WearerRule::Leftmost`](limbfuse::people::WearerRule::Leftmost) and one
    /// [`WearerRule::Rightmost`](limbfuse::people::WearerRule::Rightmost)). Without it: one set,
    /// of what the first source declares or [`ImuPlacement::both_arms`](limbfuse::ImuPlacement::both_arms),
    /// worn by the nearest body until the motion says otherwise.
    pub fn with_imu_sets(mut self, sets: Vec<ImuSet>) -> Self {
        self.imu_sets = Some(sets);
        self
    }

    /// Keeps the calibration in this file across runs ([`restart`]): restored at start, so the
    /// user need not hold the calibration pose again, and saved when it changes and at exit. A
    /// plain path on disk (not in the asset folder), e.g. `"limbfuse-calibration.ron"`; a file
    /// that is missing, unreadable or does not fit means calibrating from the pose as usual.
    pub fn with_calibration_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.calibration_file = Some(path.into());
        self
    }

    /// Starts no simulator when no source is given: the poses stay empty and the status says so.
    pub fn without_default_simulator(mut self) -> Self {
        self.simulator_by_default = false;
        self
    }
}

impl PluginGroup for LimbFusePlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(LimbFuseSchedulePlugin::new(self.schedule))
            .add(LimbFuseTrackingPlugin {
                config: self.config,
                sensor: self.sensor,
                simulator_by_default: self.simulator_by_default,
                sources: Mutex::new(self.sources),
                imu_sets: self.imu_sets,
                schedule: self.schedule,
                calibration_file: self.calibration_file,
            })
            .add(LimbFuseConfigAssetPlugin {
                path: self.config_file,
            })
    }
}
