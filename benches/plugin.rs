//! The plugin's cost per frame: one body, two IMUs at 1 kHz and Kinect at 30 Hz, 60 frames per
//! second; and two bodies (two players side by side), two IMUs each; and the avatar's systems
//! alone posing the shipped mannequin from that body. `cargo bench --bench plugin`.
//!
//! With the `pose` feature, the one-body scene again with a webcam attached: a 640 × 480 camera
//! at 30 fps whose frames go through BlazePose on the source's own thread (empty frames: the
//! detector runs on each, and the fused scene stays the same), to show the game's frame does
//! not wait on inference. `cargo bench --bench plugin --features pose -- plugin/frame/1body`.

#[path = "../tests/support/rigs.rs"]
mod rigs;

use std::time::{Duration, Instant};

use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::LimbFuseSchedule;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::avatar::{Avatar, AvatarRig, LimbFuseAvatarPlugin};
use bevy_limbfuse::prelude::*;
use criterion::{Criterion, criterion_group, criterion_main};
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::{SimConfig, simulate};

/// One person's left arm with two IMUs at 1 kHz, from `seed`'s session, moved `dx` along the
/// camera's x, as body `body_id`, its IMUs numbered from `first_device`.
fn one_arm_session(
    seed: u64,
    dx: f32,
    body_id: u32,
    first_device: u32,
) -> (Vec<SensorEvent>, Vec<ImuPlacement>) {
    let mut config = SimConfig {
        seed,
        ..SimConfig::default()
    };
    config.imu.rate_hz = 1000.0;
    let session = simulate(&config);
    // Two IMUs: the left upper arm and forearm.
    let placements: Vec<ImuPlacement> = session
        .placements
        .iter()
        .copied()
        .filter(|p| p.device_id < 2)
        .map(|p| ImuPlacement {
            device_id: p.device_id + first_device,
            ..p
        })
        .collect();
    let events = session
        .events
        .into_iter()
        .filter(|e| !matches!(e, SensorEvent::Imu(s) if s.device_id >= 2))
        .map(|mut e| {
            match &mut e {
                SensorEvent::Skeleton(frame) => {
                    frame.body_id = body_id;
                    for joint in frame.joints.iter_mut() {
                        joint.position.x += dx;
                    }
                }
                SensorEvent::Imu(sample) => sample.device_id += first_device,
                SensorEvent::Orientation(sample) => sample.device_id += first_device,
                SensorEvent::Floor(_) => {}
            }
            e
        })
        .collect();
    (events, placements)
}

/// The scene of `bodies` people (1 or 2), and their IMU sets.
fn scene(bodies: u32) -> (Vec<SensorEvent>, Vec<ImuSet>) {
    let mut events = Vec::new();
    let mut sets = Vec::new();
    for person in 0..bodies {
        let (e, placements) = one_arm_session(
            3 + u64::from(person),
            0.8 * person as f32,
            1 + person,
            4 * person,
        );
        events.extend(e);
        let rule = if person == 0 {
            WearerRule::Leftmost
        } else {
            WearerRule::Rightmost
        };
        sets.push(ImuSet::new(placements).worn_by(rule));
    }
    events.sort_by(|a, b| a.timestamp().total_cmp(&b.timestamp()));
    (events, sets)
}

/// A webcam delivering an empty 640 × 480 frame every 1/30 s, for as long as it runs.
#[cfg(feature = "pose")]
struct EmptyWebcam {
    next: Option<Instant>,
}

#[cfg(feature = "pose")]
impl limbfuse_pose::stream::FrameSource for EmptyWebcam {
    fn name(&self) -> String {
        "empty webcam".into()
    }

    fn is_live(&self) -> bool {
        true
    }

    fn next_frame(
        &mut self,
        epoch: Instant,
    ) -> Result<Option<limbfuse_pose::stream::TimedFrame>, limbfuse_pose::stream::FrameError> {
        let due = *self.next.get_or_insert_with(Instant::now);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        self.next = Some(due + Duration::from_secs_f64(1.0 / 30.0));
        let frame =
            limbfuse_pose::RgbFrame::new(640, 480, vec![0; 640 * 480 * 3]).map_err(|e| {
                limbfuse_pose::stream::FrameError::Corrupt {
                    frame: "empty".into(),
                    source: Box::new(e),
                }
            })?;
        Ok(Some(limbfuse_pose::stream::TimedFrame {
            frame,
            timestamp: epoch.elapsed().as_secs_f64(),
        }))
    }
}

fn app(events: &[SensorEvent], sets: &[ImuSet]) -> App {
    let source = ScriptedSource::new("bench", events.to_vec());
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            .with_source(source)
            .with_imu_sets(sets.to_vec()),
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
    for (bodies, name) in [
        (1, "plugin/frame/1body_2imu_1khz_kinect_30hz_60fps"),
        (2, "plugin/frame/2bodies_2imu_each_1khz_kinect_30hz_60fps"),
    ] {
        bench_scene(c, bodies, name, false);
    }
    #[cfg(feature = "pose")]
    bench_scene(
        c,
        1,
        "plugin/frame/1body_2imu_1khz_kinect_30hz_60fps_with_webcam",
        true,
    );
    bench_avatar(c);
}

/// The avatar's systems, in a schedule of their own so that they are timed alone.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
struct AvatarOnly;

/// The one-body scene with the mannequin following the player: each iteration tracks a frame
/// (not timed), then runs the avatar's systems (timed).
fn bench_avatar(c: &mut Criterion) {
    let (events, sets) = scene(1);
    let end = events.last().map_or(0.0, |e| e.timestamp()) - 1.0;
    let with_mannequin = || {
        let mut app = app(&events, &sets);
        let stages = app.world().resource::<LimbFuseSchedule>().0;
        app.insert_resource(LimbFuseSchedule(AvatarOnly.intern()))
            .init_schedule(AvatarOnly)
            .add_plugins(LimbFuseAvatarPlugin)
            .insert_resource(LimbFuseSchedule(stages));
        let root = app
            .world_mut()
            .spawn((Avatar::default(), Transform::default()))
            .id();
        rigs::spawn(app.world_mut(), root, &rigs::mannequin());
        app.world_mut().run_schedule(AvatarOnly);
        assert!(
            app.world().get::<AvatarRig>(root).is_some(),
            "the rig was found"
        );
        app
    };
    c.bench_function("avatar/drive/mannequin_1body", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut app = with_mannequin();
            for _ in 0..iters {
                if app.world().resource::<FusedLimbPoses>().session_time > end {
                    app = with_mannequin();
                }
                app.update();
                let start = Instant::now();
                app.world_mut().run_schedule(AvatarOnly);
                total += start.elapsed();
            }
            total
        });
    });
}

fn bench_scene(c: &mut Criterion, bodies: u32, name: &str, webcam: bool) {
    let (events, sets) = scene(bodies);
    let end = events.last().map_or(0.0, |e| e.timestamp()) - 1.0;
    // One app for the whole benchmark, made anew only when its session ends: a game has one
    // camera thread, not one per sample (old apps' inference threads would still be finishing
    // a frame on the same cores).
    let mut app = app_with(&events, &sets, webcam);
    // Both wearers tracked, or the figure would not be of two bodies.
    assert_eq!(
        app.world().resource::<FusedLimbPoses>().bodies.len(),
        bodies as usize
    );
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if app.world().resource::<FusedLimbPoses>().session_time > end {
                    app = app_with(&events, &sets, webcam);
                }
                let start = Instant::now();
                app.update();
                total += start.elapsed();
            }
            total
        });
    });
}

/// The scene's app, with the empty webcam attached when `webcam`.
fn app_with(events: &[SensorEvent], sets: &[ImuSet], webcam: bool) -> App {
    let mut app = app(events, sets);
    if webcam {
        attach_webcam(&mut app);
    }
    app
}

/// Adds the empty webcam through the pose pipeline: nobody in view, so the detector runs on
/// every frame it reaches.
#[cfg(feature = "pose")]
fn attach_webcam(app: &mut App) {
    let stream = bevy_limbfuse::source::PoseSettings::default()
        .stream()
        .expect("the pose models load");
    let camera = bevy_limbfuse::source::pose_frames(Box::new(EmptyWebcam { next: None }), stream);
    app.world_mut()
        .resource_mut::<bevy_limbfuse::source::Sources>()
        .add(camera.with_placements(Vec::new()));
}

#[cfg(not(feature = "pose"))]
fn attach_webcam(_app: &mut App) {}

criterion_group!(benches, plugin_frame);
criterion_main!(benches);
