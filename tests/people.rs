//! People come and go, headless: a camera re-identifying the wearer, a second person walking
//! through the view, two players with an IMU set each. Bodies are entities; IMUs stay with their
//! wearer. The clock is stepped by hand, so nothing here depends on the machine's speed.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::scene::{PasserBy, Reidentification, Scene, SecondUser};
use limbfuse_sim::{SimConfig, simulate};

const FPS: f64 = 30.0;

fn app(plugin: LimbFusePlugins) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, plugin))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / FPS,
        )))
        .init_resource::<Seen>()
        .add_systems(Update, watch);
    app
}

fn run_until(app: &mut App, seconds: f64) {
    while app.world().resource::<FusedLimbPoses>().session_time < seconds {
        app.update();
    }
}

/// What game code saw, with the session time it saw it at.
#[derive(Resource, Default)]
struct Seen {
    appeared: Vec<(f64, u32, Entity)>,
    lost: Vec<(f64, u32, Entity)>,
    worn: Vec<(f64, usize, u32, Option<u32>)>,
    /// The body ids that carried `ImuWearer` at any frame.
    wearers: Vec<(usize, u32)>,
    /// The player's body id, frame by frame.
    players: Vec<u32>,
    /// The most bodies in view at once.
    most_bodies: usize,
}

fn watch(
    poses: Res<FusedLimbPoses>,
    mut appeared: MessageReader<BodyAppeared>,
    mut lost: MessageReader<BodyLost>,
    mut alerts: MessageReader<TrackingAlert>,
    bodies: Query<(&TrackedBody, &BodyPose, Option<&ImuWearer>)>,
    player: Option<Single<&TrackedBody, With<Player>>>,
    mut seen: ResMut<Seen>,
) {
    let t = poses.session_time;
    for m in appeared.read() {
        seen.appeared.push((t, m.body_id, m.entity));
    }
    for m in lost.read() {
        seen.lost.push((t, m.body_id, m.entity));
    }
    for alert in alerts.read() {
        if let TrackingAlert::ImusWorn { set, body_id, from } = alert {
            seen.worn.push((t, *set, *body_id, *from));
        }
    }
    for (body, pose, wearer) in &bodies {
        assert_eq!(body.body_id, pose.body_id);
        if let Some(w) = wearer
            && !seen.wearers.contains(&(w.set, body.body_id))
        {
            seen.wearers.push((w.set, body.body_id));
        }
    }
    seen.most_bodies = seen.most_bodies.max(bodies.iter().count());
    if let Some(player) = player {
        seen.players.push(player.body_id);
    }
}

fn session(seed: u64) -> (Vec<SensorEvent>, Vec<ImuPlacement>) {
    let session = simulate(&SimConfig {
        seed,
        ..SimConfig::default()
    });
    (session.events, session.placements)
}

/// The simulator playing seed 3 with `scene`.
fn simulator(scene: Scene) -> SimulatorSource {
    SimulatorSource::new(SimConfig {
        seed: 3,
        scene,
        ..SimConfig::default()
    })
}

/// The player's wrist positions at the end, for comparing runs.
fn player_joints(app: &App) -> Vec<Vec3> {
    let poses = app.world().resource::<FusedLimbPoses>();
    let body = poses.player().expect("a player");
    [LimbSide::Left, LimbSide::Right]
        .iter()
        .filter_map(|&s| body.arm(s))
        .flat_map(|a| [a.elbow.position, a.wrist.position])
        .collect()
}

#[test]
fn a_reidentified_wearer_is_a_new_entity_wearing_the_same_imus_and_calibration() {
    let source = simulator(Scene {
        reidentification: Some(Reidentification::at(40.0, 2)),
        ..Scene::default()
    });
    let mut app = app(LimbFusePlugins::default().with_source(source));
    run_until(&mut app, 39.0);
    let before: Vec<Entity> = app
        .world_mut()
        .query_filtered::<Entity, With<Player>>()
        .iter(app.world())
        .collect();
    assert_eq!(before.len(), 1);
    run_until(&mut app, 42.0);

    let seen = app.world().resource::<Seen>();
    let appeared2 = seen
        .appeared
        .iter()
        .find(|a| a.1 == 2)
        .expect("body 2 appeared");
    let lost1 = seen.lost.iter().find(|l| l.1 == 1).expect("body 1 lost");
    let worn2 = seen
        .worn
        .iter()
        .find(|w| w.2 == 2)
        .expect("the IMUs went to body 2");
    assert!(appeared2.0 >= 40.0 && appeared2.0 < 41.0, "{appeared2:?}");
    assert!(lost1.0 >= 40.0 && lost1.0 < 41.0, "{lost1:?}");
    assert!(
        worn2.0 < 41.0 && worn2.3 == Some(1) && worn2.1 == 0,
        "{worn2:?}"
    );
    assert_eq!(lost1.2, before[0], "the lost entity is the player's");
    assert_eq!(seen.wearers, vec![(0, 1), (0, 2)]);

    // One body in view, the player, wearing the IMUs, calibrated: the calibration came along.
    let world = app.world_mut();
    let bodies: Vec<(u32, bool, bool)> = world
        .query::<(&TrackedBody, &BodyPose, Has<Player>)>()
        .iter(world)
        .map(|(b, p, player)| (b.body_id, p.calibrated, player))
        .collect();
    assert_eq!(bodies, vec![(2, true, true)]);
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(status.bodies.len(), 1);
    assert_eq!(status.bodies[0].imu_set, Some(0));
}

#[test]
fn the_wearer_is_tracked_through_the_relabelling_as_without_it() {
    let plain = simulator(Scene::default());
    let relabelled = simulator(Scene {
        reidentification: Some(Reidentification::at(40.0, 2)),
        ..Scene::default()
    });
    let mut a = app(LimbFusePlugins::default().with_source(plain));
    let mut b = app(LimbFusePlugins::default().with_source(relabelled));
    run_until(&mut a, 50.0);
    run_until(&mut b, 50.0);
    // The same tracker took the same samples, body id aside, but for the few frames of the new
    // id before it was taken for the wearer (`REIDENTIFIED_AFTER_S`): within a millimetre.
    for (p, q) in player_joints(&a).iter().zip(player_joints(&b)) {
        assert!(p.distance(q) < 1e-3, "{p} vs {q}");
    }
    assert_eq!(player_joints(&b).len(), 4);
}

#[test]
fn a_second_person_walking_through_never_takes_the_imus() {
    let alone = simulator(Scene::default());
    let with = simulator(Scene {
        passer_by: Some(PasserBy {
            start_s: 10.0,
            duration_s: 10.0,
            body_id: 9,
            ..PasserBy::default()
        }),
        ..Scene::default()
    });
    let mut a = app(LimbFusePlugins::default().with_source(alone));
    let mut b = app(LimbFusePlugins::default().with_source(with));
    run_until(&mut a, 25.0);
    run_until(&mut b, 25.0);

    let seen = b.world().resource::<Seen>();
    assert_eq!(seen.most_bodies, 2, "the passer-by was a body of its own");
    assert!(
        seen.appeared
            .iter()
            .any(|a| a.1 == 9 && (10.0..10.2).contains(&a.0))
    );
    assert!(
        seen.lost
            .iter()
            .any(|l| l.1 == 9 && (20.0..21.0).contains(&l.0))
    );
    assert_eq!(seen.wearers, vec![(0, 1)], "only the wearer wore the IMUs");
    assert!(seen.players.iter().all(|&p| p == 1));
    for (p, q) in player_joints(&a).iter().zip(player_joints(&b)) {
        assert!(p.distance(q) < 1e-6, "{p} vs {q}");
    }
}

/// Two users side by side, the simulator declaring their IMU sets, or the app naming who wears
/// which; each is tracked as if alone.
fn two_players(sets: Option<Vec<ImuSet>>) -> App {
    let source = simulator(Scene {
        second_user: Some(SecondUser::default()),
        ..Scene::default()
    });
    let mut plugin = LimbFusePlugins::default().with_source(source);
    if let Some(sets) = sets {
        plugin = plugin.with_imu_sets(sets);
    }
    let mut app = app(plugin);
    run_until(&mut app, 20.0);
    app
}

#[test]
fn two_players_each_wear_their_own_imus() {
    let (_, placements) = session(3);
    let second = SecondUser::default().placements;
    for sets in [
        None,
        Some(vec![
            ImuSet::new(placements.clone()).worn_by(WearerRule::Leftmost),
            ImuSet::new(second.clone()).worn_by(WearerRule::Rightmost),
        ]),
        // Named the other way round: the sets follow the rules, not their order.
        Some(vec![
            ImuSet::new(second).worn_by(WearerRule::Rightmost),
            ImuSet::new(placements.clone()).worn_by(WearerRule::Leftmost),
        ]),
    ] {
        let reversed = sets
            .as_ref()
            .is_some_and(|s| s[0].wearer == WearerRule::Rightmost);
        let app = two_players(sets);
        let seen = app.world().resource::<Seen>();
        let expected = if reversed {
            [(0, 2), (1, 1)]
        } else {
            [(0, 1), (1, 2)]
        };
        assert_eq!(seen.wearers.len(), 2, "{:?}", seen.wearers);
        assert!(
            expected.iter().all(|w| seen.wearers.contains(w)),
            "{:?}",
            seen.wearers
        );
        // The player wears set 0 (from the second camera frame on, once a rule that compares
        // people has seen both).
        let player = if reversed { 2 } else { 1 };
        assert!(
            seen.players.iter().skip(2).all(|&p| p == player),
            "{:?}",
            &seen.players[..4]
        );
        let poses = app.world().resource::<FusedLimbPoses>();
        assert_eq!(poses.bodies.len(), 2);
        for body in &poses.bodies {
            assert!(body.calibrated, "body {} calibrated", body.body_id);
            assert!(body.arm(LimbSide::Left).is_some() && body.arm(LimbSide::Right).is_some());
        }
    }
    // The first user is tracked as in the one-user run of the same seed.
    let app = two_players(None);
    let mut alone = self::app(LimbFusePlugins::default().with_source(simulator(Scene::default())));
    run_until(&mut alone, 20.0);
    for (p, q) in player_joints(&alone).iter().zip(player_joints(&app)) {
        assert!(p.distance(q) < 1e-6, "{p} vs {q}");
    }
}

#[test]
fn session_time_follows_the_real_clock_through_a_stall() {
    let (events, placements) = session(3);
    let source = ScriptedSource::new("sim", events).with_placements(placements);
    let mut app = app(LimbFusePlugins::default().with_source(source));
    run_until(&mut app, 5.0);
    // One frame takes 3 s (a stall: a debugger, a suspended laptop, a long asset load).
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs(3)));
    app.update();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / FPS,
    )));
    app.update();
    let real = app.world().resource::<Time<Real>>().elapsed_secs_f64();
    let virtual_time = app.world().resource::<Time<Virtual>>().elapsed_secs_f64();
    let poses = app.world().resource::<FusedLimbPoses>();
    // Bevy's virtual clock clamps the stall to a quarter second; the session does not.
    assert!(real - virtual_time > 2.0, "{real} vs {virtual_time}");
    assert_eq!(poses.session_time, real);
    assert!(poses.player().is_some_and(|b| b.calibrated));
    // Everything up to the real time was taken: the pose is of a sample at most a frame old.
    let arm = poses
        .player()
        .and_then(|b| b.arm(LimbSide::Left))
        .expect("tracked");
    assert!(
        real - arm.sample_time < 0.04,
        "{} vs {real}",
        arm.sample_time
    );
}

#[test]
fn bodies_and_published_resources_are_reflected() {
    use bevy::ecs::reflect::{AppTypeRegistry, ReflectComponent, ReflectResource};
    use bevy::reflect::GetPath;

    let (events, placements) = session(3);
    let source = ScriptedSource::new("sim", events).with_placements(placements);
    let mut app = app(LimbFusePlugins::default().with_source(source));
    run_until(&mut app, 4.0);
    let registry = app.world().resource::<AppTypeRegistry>().clone();
    let registry = registry.read();

    // A body's pose, through its entity, as an inspector would read it.
    let world = app.world_mut();
    let entity = world
        .query_filtered::<Entity, With<Player>>()
        .single(world)
        .expect("one player");
    let pose = registry
        .get(std::any::TypeId::of::<BodyPose>())
        .and_then(|r| r.data::<ReflectComponent>())
        .expect("BodyPose is a reflected component");
    let reflected = pose
        .reflect(world.entity(entity))
        .expect("the player has a pose");
    let calibrated = reflected
        .reflect_path("calibrated")
        .ok()
        .and_then(|v| v.try_downcast_ref::<bool>().copied());
    assert_eq!(calibrated, Some(true));
    for type_id in [
        std::any::TypeId::of::<FusedLimbPoses>(),
        std::any::TypeId::of::<TrackingStatus>(),
        std::any::TypeId::of::<SensorPose>(),
        std::any::TypeId::of::<LimbFuseActiveConfig>(),
        std::any::TypeId::of::<ImuSets>(),
    ] {
        let registration = registry.get(type_id).expect("registered");
        assert!(registration.data::<ReflectResource>().is_some());
        assert!(registration.data::<ReflectComponent>().is_some());
    }
    let player_id = world
        .resource::<FusedLimbPoses>()
        .reflect_path("player")
        .ok()
        .and_then(|v| v.try_downcast_ref::<Option<u32>>().copied());
    assert_eq!(player_id, Some(Some(1)));
    assert!(
        registry
            .get(std::any::TypeId::of::<TrackingAlert>())
            .is_some()
    );
    assert!(registry.get(std::any::TypeId::of::<BodyLost>()).is_some());
}

#[test]
fn a_body_entity_the_app_despawns_comes_back_and_nothing_panics() {
    let mut app = app(LimbFusePlugins::default().with_source(simulator(Scene::default())));
    run_until(&mut app, 4.0);
    let world = app.world_mut();
    let player = world
        .query_filtered::<Entity, With<Player>>()
        .single(world)
        .expect("a player");
    world.despawn(player);
    for _ in 0..10 {
        app.update();
    }
    let world = app.world_mut();
    let bodies: Vec<(Entity, u32, bool)> = world
        .query::<(Entity, &TrackedBody, Has<Player>)>()
        .iter(world)
        .map(|(e, b, p)| (e, b.body_id, p))
        .collect();
    assert_eq!(bodies.len(), 1);
    assert!(bodies[0].0 != player && bodies[0].1 == 1 && bodies[0].2);
    let seen = app.world().resource::<Seen>();
    assert!(seen.appeared.iter().any(|a| a.1 == 1 && a.2 == bodies[0].0));
}

#[test]
fn imu_sets_given_after_the_plugin_and_before_the_first_frame_are_used() {
    let source = simulator(Scene {
        second_user: Some(SecondUser::default()),
        ..Scene::default()
    });
    let (_, placements) = session(3);
    let mut app = app(LimbFusePlugins::default().with_source(source));
    // Only the first user's set, worn by body 2 by name: the app decides after building.
    app.insert_resource(ImuSets(vec![
        ImuSet::new(placements).worn_by(WearerRule::Body(2)),
    ]));
    run_until(&mut app, 2.0);
    let seen = app.world().resource::<Seen>();
    assert_eq!(seen.wearers, vec![(0, 2)]);
    let status = app.world().resource::<TrackingStatus>();
    assert_eq!(
        status
            .bodies
            .iter()
            .map(|b| (b.body_id, b.imu_set))
            .collect::<Vec<_>>(),
        vec![(1, None), (2, Some(0))]
    );
}

#[test]
fn the_re_identified_wearer_is_not_announced_calibrated_twice() {
    #[derive(Resource, Default)]
    struct Done(Vec<u32>);
    let source = simulator(Scene {
        reidentification: Some(Reidentification::at(40.0, 2)),
        ..Scene::default()
    });
    let mut app = app(LimbFusePlugins::default().with_source(source));
    app.init_resource::<Done>().add_systems(
        Update,
        |mut alerts: MessageReader<TrackingAlert>, mut done: ResMut<Done>| {
            for alert in alerts.read() {
                if let TrackingAlert::CalibrationDone { body_id } = alert {
                    done.0.push(*body_id);
                }
            }
        },
    );
    run_until(&mut app, 42.0);
    assert_eq!(app.world().resource::<Done>().0, vec![1]);
}

#[test]
fn the_recorder_writes_every_body() {
    use bevy_limbfuse::record::LimbFuseCsvRecorderPlugin;
    let path = std::env::temp_dir().join(format!("limbfuse-two-bodies-{}.csv", std::process::id()));
    let source = simulator(Scene {
        second_user: Some(SecondUser::default()),
        ..Scene::default()
    });
    let mut app = app(LimbFusePlugins::default().with_source(source));
    app.add_plugins(LimbFuseCsvRecorderPlugin::new(&path));
    run_until(&mut app, 5.0);
    let text = std::fs::read_to_string(&path).unwrap();
    let rows = |body: &str| {
        text.lines()
            .skip(1)
            .filter(|l| l.split(',').nth(1) == Some(body))
            .count()
    };
    // Both wearers' arms move with every IMU sample; each body gets its rows.
    assert!(
        rows("1") > 100 && rows("2") > 100,
        "{} {}",
        rows("1"),
        rows("2")
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn in_a_fixed_schedule_each_step_takes_its_own_samples() {
    #[derive(Resource, Default)]
    struct Steps(Vec<f64>);
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default()
            .in_schedule(FixedPreUpdate)
            .with_source(simulator(Scene::default())),
    ))
    .insert_resource(Time::<Fixed>::from_hz(60.0))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 30.0,
    )))
    .init_resource::<Steps>()
    .add_systems(
        FixedPostUpdate,
        |poses: Res<FusedLimbPoses>, mut steps: ResMut<Steps>| steps.0.push(poses.session_time),
    );
    for _ in 0..60 {
        app.update();
    }
    let steps = &app.world().resource::<Steps>().0;
    assert!(steps.len() >= 110, "{} steps", steps.len());
    // Two steps a frame, 1/60 s apart: not both at the frame's time.
    assert!(
        steps
            .windows(2)
            .skip(4)
            .all(|w| (w[1] - w[0] - 1.0 / 60.0).abs() < 1e-6),
        "{:?}",
        &steps[..8]
    );
}
