//! The RON config file through Bevy's real asset server and our loader.

use std::time::Duration;

use bevy::asset::AssetPlugin;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::prelude::*;

fn scratch_assets(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("limbfuse-assets-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn app(dir: &std::path::Path) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: dir.display().to_string(),
            ..default()
        },
    ))
    .add_plugins(LimbFusePlugins::default().with_config_file("limbfuse.ron"))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    app
}

/// Updates until `done`, with a generous wall-clock deadline: the asset server reads files on its
/// own threads, which a loaded machine may delay, but never the outcome.
fn update_until(app: &mut App, what: &str, done: impl Fn(&World) -> bool) {
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while std::time::Instant::now() < deadline {
        app.update();
        if done(app.world()) {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("timed out waiting for {what}");
}

#[test]
fn a_good_file_applies_and_a_bad_one_keeps_the_last_good_config() {
    let dir = scratch_assets("reload");
    std::fs::write(
        dir.join("limbfuse.ron"),
        "(\n  facing: (max_angle_deg: 45.0),\n)\n",
    )
    .unwrap();
    let mut app = app(&dir);
    update_until(&mut app, "the first config", |w| {
        w.resource::<TrackingStatus>().configs_applied == 1
    });
    assert_eq!(
        app.world()
            .resource::<LimbFuseActiveConfig>()
            .0
            .facing
            .max_angle_deg,
        45.0
    );

    // Tracking runs on the simulator meanwhile.
    update_until(&mut app, "a pose", |w| {
        !w.resource::<FusedLimbPoses>().bodies.is_empty()
    });

    std::fs::write(
        dir.join("limbfuse.ron"),
        "(\n  facing: (max_angle_deg: 40.0),\n  temperature: (beta: -0.5),\n)\n",
    )
    .unwrap();
    app.world().resource::<AssetServer>().reload("limbfuse.ron");
    update_until(&mut app, "the config error", |w| {
        w.resource::<TrackingStatus>().config_error.is_some()
    });
    let error = app
        .world()
        .resource::<TrackingStatus>()
        .config_error
        .clone()
        .unwrap();
    assert!(
        error.contains("limbfuse.ron:3"),
        "names the file and line: {error}"
    );
    assert!(
        error.contains("temperature.beta"),
        "names the field: {error}"
    );
    assert_eq!(
        app.world()
            .resource::<LimbFuseActiveConfig>()
            .0
            .facing
            .max_angle_deg,
        45.0,
        "the last good config stays"
    );

    // Tracking goes on.
    let before = app.world().resource::<FusedLimbPoses>().session_time;
    for _ in 0..10 {
        app.update();
    }
    assert!(app.world().resource::<FusedLimbPoses>().session_time > before);
    assert!(!app.world().resource::<FusedLimbPoses>().bodies.is_empty());

    // A fixed file applies again.
    std::fs::write(dir.join("limbfuse.ron"), "(facing: (max_angle_deg: 55.0))").unwrap();
    app.world().resource::<AssetServer>().reload("limbfuse.ron");
    update_until(&mut app, "the fixed config", |w| {
        w.resource::<TrackingStatus>().configs_applied == 2
    });
    assert_eq!(
        app.world()
            .resource::<LimbFuseActiveConfig>()
            .0
            .facing
            .max_angle_deg,
        55.0
    );
    assert!(
        app.world()
            .resource::<TrackingStatus>()
            .config_error
            .is_none()
    );
}

#[test]
fn the_shipped_config_loads_as_an_asset() {
    let dir = scratch_assets("shipped");
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/limbfuse.ron");
    std::fs::copy(shipped, dir.join("limbfuse.ron")).unwrap();
    let mut app = app(&dir);
    update_until(&mut app, "the shipped config", |w| {
        w.resource::<TrackingStatus>().configs_applied == 1
    });
    assert_eq!(
        app.world().resource::<LimbFuseActiveConfig>().0,
        LimbFuseConfig::default()
    );
}
