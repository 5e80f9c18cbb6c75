//! The four stages as chained system sets, in a schedule the user chooses.

use bevy::app::{App, Plugin, PreUpdate};
use bevy::ecs::intern::Interned;
use bevy::ecs::resource::Resource;
use bevy::ecs::schedule::{IntoScheduleConfigs, ScheduleLabel, SystemSet};
use bevy::input::InputSystems;

/// The stages of limbfuse, chained in this order in the plugin's schedule.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimbFuseSystems {
    /// Every source is drained up to this frame's session time into the `SampleQueue`, in
    /// timestamp order.
    Ingest,
    /// Samples that are not finite or not in time order are dropped and counted. Your own sample
    /// corrections (axis remaps, a device to ignore) go here, on the `SampleQueue`.
    Correct,
    /// Each body's tracker takes the samples in timestamp order: the paper's corrections (depth,
    /// joint filter, facing gate, temperature, gyro bias, orientation filter) and the fusion, which
    /// feed each other sample by sample.
    Fuse,
    /// The fused pose, alerts and status are written for game code.
    Publish,
}

/// The schedule the [`LimbFuseSystems`] run in, for plugins that must run beside them (the
/// recorder, the exercise counter, the VMC sender run there, after
/// [`LimbFuseSystems::Publish`]): inserted by [`LimbFuseSchedulePlugin`].
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct LimbFuseSchedule(pub Interned<dyn ScheduleLabel>);

impl LimbFuseSchedule {
    /// The schedule of the app's limbfuse stages, or [`PreUpdate`] (the default), with a
    /// warning, where [`LimbFuseSchedulePlugin`] has not been added yet (a plugin that runs
    /// beside the stages belongs after `LimbFusePlugins`).
    pub fn of(app: &App) -> Interned<dyn ScheduleLabel> {
        match app.world().get_resource::<LimbFuseSchedule>() {
            Some(schedule) => schedule.0,
            None => {
                bevy::log::warn!(
                    "limbfuse: a plugin that runs after the stages was added before \
                     LimbFusePlugins; it runs in PreUpdate, which is right only if the stages do"
                );
                PreUpdate.intern()
            }
        }
    }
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
        app.insert_resource(LimbFuseSchedule(self.schedule));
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
