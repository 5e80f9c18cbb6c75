//! The plugin's cost per frame: one body, two IMUs at 1 kHz and Kinect at 30 Hz, 60 frames per
//! second. `cargo bench --bench plugin`.

use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use criterion::{Criterion, criterion_group, criterion_main};
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::{SimConfig, simulate};

fn one_arm_session() -> (Vec<SensorEvent>, Vec<ImuPlacement>) {
    let mut config = SimConfig::default();
    config.imu.rate_hz = 1000.0;
    let session = simulate(&config);
    // Two IMUs: the left upper arm and forearm.
    let placements: Vec<ImuPlacement> = session
        .placements
        .iter()
        .copied()
        .filter(|p| p.device_id < 2)
        .collect();
    let events = session
        .events
        .into_iter()
        .filter(|e| !matches!(e, SensorEvent::Imu(s) if s.device_id >= 2))
        .collect();
    (events, placements)
}

fn app(events: &[SensorEvent], placements: &[ImuPlacement]) -> App {
    let source = ScriptedSource::new("bench", events.to_vec()).with_placements(placements.to_vec());
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(source),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    // Past the calibration, so every frame fuses.
    while app.world().resource::<FusedLimbPoses>().session_time < 4.0 {
        app.update();
    }
    app
}

fn plugin_frame(c: &mut Criterion) {
    let (events, placements) = one_arm_session();
    let end = events.last().map_or(0.0, |e| e.timestamp()) - 1.0;
    c.bench_function("plugin/frame/1body_2imu_1khz_kinect_30hz_60fps", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut app = app(&events, &placements);
            for _ in 0..iters {
                if app.world().resource::<FusedLimbPoses>().session_time > end {
                    app = app_restart(&events, &placements);
                }
                let start = Instant::now();
                app.update();
                total += start.elapsed();
            }
            total
        });
    });
}

fn app_restart(events: &[SensorEvent], placements: &[ImuPlacement]) -> App {
    app(events, placements)
}

criterion_group!(benches, plugin_frame);
criterion_main!(benches);
