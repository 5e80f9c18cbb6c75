//! Sources added and removed while the app runs: each keeps its id, the others go on being
//! started and polled, and `TrackingStatus` follows.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{SampleSender, ScriptedSource, SourceId, Sources, ThreadSource};
use bevy_limbfuse::{SourceState, SourceStatus};
use limbfuse::{ImuSample, SensorEvent};

/// A device that sends `count` samples, then waits until its source is dropped and says so.
fn device(name: &str, count: usize, stopped: Arc<AtomicBool>) -> ThreadSource {
    ThreadSource::new(name, 64, move |sender: SampleSender, _| {
        sender.set_state(SourceState::Running);
        for i in 0..count {
            sender.send(SensorEvent::Imu(ImuSample {
                timestamp: i as f64 * 0.01,
                // No placement names it: counted as unknown, never fused.
                device_id: 100,
                accel: Vec3::new(0.0, 0.0, 9.81),
                gyro: Vec3::ZERO,
                temperature_c: None,
            }));
        }
        while !sender.is_stopped() {
            std::thread::sleep(Duration::from_millis(1));
        }
        stopped.store(true, Ordering::Relaxed);
        Ok(())
    })
}

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().without_default_simulator(),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
        16,
    )));
    app.init_resource::<Failures>()
        .add_systems(Update, count_failures);
    app
}

#[derive(Resource, Default)]
struct Failures(Vec<(SourceId, String)>);

fn count_failures(mut alerts: MessageReader<TrackingAlert>, mut failures: ResMut<Failures>) {
    for alert in alerts.read() {
        if let TrackingAlert::SourceFailed { id, source, .. } = alert {
            failures.0.push((*id, source.clone()));
        }
    }
}

/// Updates until `done` holds for the status; the device threads run on their own, so wait for
/// what they do rather than for a guessed time.
fn update_until(app: &mut App, what: &str, done: impl Fn(&[SourceStatus]) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        app.update();
        if done(&app.world().resource::<TrackingStatus>().sources) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}: {:?}",
            app.world().resource::<TrackingStatus>().sources
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn events(status: &[SourceStatus], id: SourceId) -> Option<u64> {
    status.iter().find(|s| s.id == id).map(|s| s.events)
}

#[test]
fn removing_a_source_leaves_the_others_started_and_polled() {
    let mut app = app();
    let stopped = [(); 3].map(|_| Arc::new(AtomicBool::new(false)));
    let (a, b) = {
        let mut sources = app.world_mut().resource_mut::<Sources>();
        (
            sources.add(device("a", 3, stopped[0].clone())),
            sources.add(device("b", 5, stopped[1].clone())),
        )
    };
    update_until(&mut app, "a and b to deliver", |s| {
        events(s, a) == Some(3) && events(s, b) == Some(5)
    });

    // `a` unplugged for good, `c` plugged in: with sources tracked by their index, `c` took `a`'s
    // place, was never started and showed `a`'s counters.
    let c = {
        let mut sources = app.world_mut().resource_mut::<Sources>();
        assert!(sources.remove(a).is_some());
        sources.add(device("c", 7, stopped[2].clone()))
    };
    assert!(c != a && c != b);
    update_until(&mut app, "c to start and deliver", |s| {
        events(s, c) == Some(7)
    });
    let status = app.world().resource::<TrackingStatus>();
    let names: Vec<(SourceId, &str, u64)> = status
        .sources
        .iter()
        .map(|s| (s.id, s.name.as_str(), s.events))
        .collect();
    assert_eq!(names, [(b, "b", 5), (c, "c", 7)]);
    assert!(status.source(a).is_none());
    assert_eq!(
        status.source(b).map(|s| &s.state),
        Some(&SourceState::Running)
    );

    // The removed source's reader was told to stop, and stopped; the others were not.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !stopped[0].load(Ordering::Relaxed) {
        assert!(Instant::now() < deadline, "a's reader did not stop");
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(!stopped[1].load(Ordering::Relaxed) && !stopped[2].load(Ordering::Relaxed));

    // Removing every source empties the status; one added after that is started like any other.
    app.world_mut().resource_mut::<Sources>().clear();
    app.update();
    assert!(app.world().resource::<TrackingStatus>().sources.is_empty());
    let d = app
        .world_mut()
        .resource_mut::<Sources>()
        .add(ScriptedSource::new("d", Vec::new()));
    app.update();
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(
        status.source(d).map(|s| &s.state),
        Some(&SourceState::Ended)
    );
    assert_eq!(status.sources.len(), 1);
}

#[test]
fn a_source_that_fails_at_run_time_is_alerted_once_and_can_be_removed() {
    let mut app = app();
    let stopped = Arc::new(AtomicBool::new(false));
    let good = app
        .world_mut()
        .resource_mut::<Sources>()
        .add(device("good", 2, stopped.clone()));
    app.update();
    let bad = app
        .world_mut()
        .resource_mut::<Sources>()
        .add(ThreadSource::new(
            "serial /dev/ttyGONE",
            16,
            |_: SampleSender, _| Err("cannot open /dev/ttyGONE: no such file".to_string()),
        ));
    update_until(&mut app, "the failure", |s| {
        s.iter()
            .any(|s| s.id == bad && matches!(s.state, SourceState::Failed(_)))
    });
    for _ in 0..10 {
        app.update();
    }
    assert_eq!(
        app.world().resource::<Failures>().0,
        [(bad, "serial /dev/ttyGONE".to_string())],
        "one alert, however many frames it stays failed"
    );
    app.world_mut().resource_mut::<Sources>().remove(bad);
    update_until(&mut app, "the good source alone", |s| {
        s.len() == 1 && events(s, good) == Some(2)
    });
    assert_eq!(app.world().resource::<Failures>().0.len(), 1);
}
