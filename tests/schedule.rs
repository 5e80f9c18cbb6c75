//! The limbfuse system sets run in order, in the schedule the user chose, every frame.

use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy_limbfuse::{LimbFuseSchedulePlugin, LimbFuseSystems};

#[derive(Resource, Default)]
struct Trace(Vec<&'static str>);

fn record(name: &'static str) -> impl FnMut(ResMut<Trace>) {
    move |mut trace: ResMut<Trace>| trace.0.push(name)
}

fn app_with(plugin: LimbFuseSchedulePlugin, schedule: impl ScheduleLabel + Clone) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, plugin))
        .init_resource::<Trace>();
    // Added in reverse order: only the set chain can put them right.
    app.add_systems(
        schedule.clone(),
        record("publish").in_set(LimbFuseSystems::Publish),
    );
    app.add_systems(
        schedule.clone(),
        record("fuse").in_set(LimbFuseSystems::Fuse),
    );
    app.add_systems(
        schedule.clone(),
        record("correct").in_set(LimbFuseSystems::Correct),
    );
    app.add_systems(schedule, record("ingest").in_set(LimbFuseSystems::Ingest));
    app.add_systems(Update, record("game"));
    app
}

#[test]
fn sets_run_in_order_before_update() {
    let mut app = app_with(LimbFuseSchedulePlugin::default(), PreUpdate);
    app.update();
    app.update();
    let trace = &app.world().resource::<Trace>().0;
    assert_eq!(
        trace,
        &[
            "ingest", "correct", "fuse", "publish", "game", "ingest", "correct", "fuse", "publish",
            "game"
        ]
    );
}

#[test]
fn the_schedule_is_the_users_choice() {
    let plugin = LimbFuseSchedulePlugin::new(PostUpdate);
    assert_eq!(plugin.schedule(), PostUpdate.intern());
    let mut app = app_with(plugin, PostUpdate);
    app.update();
    let trace = &app.world().resource::<Trace>().0;
    assert_eq!(trace, &["game", "ingest", "correct", "fuse", "publish"]);
}
