//! # bevy_limbfuse
//!
//! A Bevy plugin that tracks human limbs by fusing a Kinect-style skeleton camera with wearable
//! IMUs, after Glonek & Wojciechowski's correction method. The method itself lives in the
//! engine-agnostic [`limbfuse`] crate (re-exported here as [`core`]); this crate runs its stages as
//! ordered ECS system sets and publishes the result to game code.
//!
//! # System sets
//!
//! Every frame, in the schedule given to [`LimbFuseSchedulePlugin::new`] (default [`PreUpdate`],
//! after Bevy's input systems), these sets run in this order:
//!
//! | set | what runs there |
//! | --- | --- |
//! | [`LimbFuseSystems::Ingest`] | drain device, replay and simulator samples into the ECS |
//! | [`LimbFuseSystems::Correct`] | the paper's corrections: depth, joint filter, facing gate, temperature, gyro bias |
//! | [`LimbFuseSystems::Fuse`] | orientation filters and limb fusion |
//! | [`LimbFuseSystems::Publish`] | write the fused pose, alerts and status for game code |
//!
//! Game code in `Update` therefore reads the pose of this frame. Order your own systems against
//! the sets, e.g. `.after(LimbFuseSystems::Publish)`.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_limbfuse::{LimbFuseSchedulePlugin, LimbFuseSystems};
//!
//! fn my_correction() {}
//!
//! let mut app = App::new();
//! app.add_plugins((MinimalPlugins, LimbFuseSchedulePlugin::default()))
//!     .add_systems(PreUpdate, my_correction.in_set(LimbFuseSystems::Correct));
//! app.update();
//! ```
#![warn(missing_docs)]

use bevy::app::{App, Plugin, PreUpdate};
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::{IntoScheduleConfigs, ScheduleLabel, SystemSet};
use bevy::input::InputSystems;

pub use limbfuse as core;

/// The stages of limbfuse, chained in this order in the plugin's schedule.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimbFuseSystems {
    /// Samples from devices, recordings and the simulator enter the ECS.
    Ingest,
    /// Each device's imprecisions are corrected [§4.1, §4.2 of the paper].
    Correct,
    /// Orientation filters run and the two devices are fused [§4.3].
    Fuse,
    /// The fused pose, alerts and status are written for game code.
    Publish,
}

/// Configures the [`LimbFuseSystems`] sets, chained, in a schedule the user may choose.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_limbfuse::LimbFuseSchedulePlugin;
///
/// // Run tracking at a fixed rate instead of once per frame.
/// App::new().add_plugins((MinimalPlugins, LimbFuseSchedulePlugin::new(FixedPreUpdate)));
/// ```
#[derive(Debug, Clone)]
pub struct LimbFuseSchedulePlugin {
    schedule: Interned<dyn ScheduleLabel>,
}

impl LimbFuseSchedulePlugin {
    /// Runs the sets in `schedule`.
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        LimbFuseSchedulePlugin {
            schedule: schedule.intern(),
        }
    }

    /// The schedule the sets run in.
    pub fn schedule(&self) -> Interned<dyn ScheduleLabel> {
        self.schedule
    }
}

impl Default for LimbFuseSchedulePlugin {
    fn default() -> Self {
        LimbFuseSchedulePlugin::new(PreUpdate)
    }
}

impl Plugin for LimbFuseSchedulePlugin {
    fn build(&self, app: &mut App) {
        app.configure_sets(
            self.schedule,
            (
                LimbFuseSystems::Ingest,
                LimbFuseSystems::Correct,
                LimbFuseSystems::Fuse,
                LimbFuseSystems::Publish,
            )
                .chain()
                .after(InputSystems),
        );
    }
}
