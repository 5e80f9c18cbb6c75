//! People come and go, headless: a camera re-identifying the wearer, a second person walking
//! through the view, two players with an IMU set each. Bodies are entities; IMUs stay with their
//! wearer. The clock is stepped by hand, so nothing here depends on the machine's speed.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use limbfuse::glam::Vec3 as CameraVec3;
use limbfuse::{ImuPlacement, SensorEvent};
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

/// Every frame from `from_s` on relabelled as `body_id`, as a camera re-finding the person.
fn relabelled(events: Vec<SensorEvent>, from_s: f64, body_id: u32) -> Vec<SensorEvent> {
    events
        .into_iter()
        .map(|mut e| {
            if let SensorEvent::Skeleton(frame) = &mut e
                && frame.timestamp >= from_s
            {
                frame.body_id = body_id;
            }
            e
        })
        .collect()
}

/// Another person: `seed`'s session moved `dx` along the camera's x, as body `body_id`, with its
/// IMUs (if kept) renumbered from `first_device`, between `from_s` and `to_s`.
fn another_person(
    seed: u64,
    dx: f32,
    body_id: u32,
    imus_from: Option<u32>,
    (from_s, to_s): (f64, f64),
) -> Vec<SensorEvent> {
    let (events, _) = session(seed);
    events
        .into_iter()
        .filter(|e| (from_s..to_s).contains(&e.timestamp()))
        .filter_map(|mut e| {
            match &mut e {
                SensorEvent::Skeleton(frame) => {
                    frame.body_id = body_id;
                    for joint in frame.joints.iter_mut() {
                        joint.position += CameraVec3::new(dx, 0.0, 0.0);
                    }
                }
                SensorEvent::Imu(sample) => sample.device_id += imus_from?,
            }
            Some(e)
        })
        .collect()
}

fn merged(mut a: Vec<SensorEvent>, b: Vec<SensorEvent>) -> Vec<SensorEvent> {
    a.extend(b);
    a.sort_by(|x, y| x.timestamp().total_cmp(&y.timestamp()));
    a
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
    let (events, placements) = session(3);
    let source =
        ScriptedSource::new("sim", relabelled(events, 40.0, 2)).with_placements(placements);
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
    let (events, placements) = session(3);
    let plain = ScriptedSource::new("sim", events.clone()).with_placements(placements.clone());
    let relabelled =
        ScriptedSource::new("sim", relabelled(events, 40.0, 2)).with_placements(placements);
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
    let (events, placements) = session(3);
    let alone = ScriptedSource::new("sim", events.clone()).with_placements(placements.clone());
    let passer_by = another_person(7, 1.2, 9, None, (10.0, 20.0));
    let with = ScriptedSource::new("sim", merged(events, passer_by)).with_placements(placements);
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

#[test]
fn two_players_each_wear_their_own_imus() {
    let (events, placements) = session(3);
    let second: Vec<ImuPlacement> = placements
        .iter()
        .map(|p| ImuPlacement {
            device_id: p.device_id + 4,
            ..*p
        })
        .collect();
    let other = another_person(4, 0.8, 2, Some(4), (0.0, f64::INFINITY));
    let source = ScriptedSource::new("sim", merged(relabelled(events, 0.0, 1), other));
    let sets = vec![
        ImuSet::new(placements.clone()).worn_by(WearerRule::Leftmost),
        ImuSet::new(second).worn_by(WearerRule::Rightmost),
    ];
    let mut app = app(LimbFusePlugins::default()
        .with_source(source)
        .with_imu_sets(sets));
    run_until(&mut app, 20.0);

    let seen = app.world().resource::<Seen>();
    assert_eq!(seen.wearers.len(), 2);
    assert!(seen.wearers.contains(&(0, 1)) && seen.wearers.contains(&(1, 2)));
    assert!(seen.players.iter().all(|&p| p == 1));
    let poses = app.world().resource::<FusedLimbPoses>();
    assert_eq!(poses.bodies.len(), 2);
    for body in &poses.bodies {
        assert!(body.calibrated, "body {} calibrated", body.body_id);
        assert!(body.arm(LimbSide::Left).is_some() && body.arm(LimbSide::Right).is_some());
    }
    // Each wearer is tracked as if alone: player 1 as the one-player run of the same session.
    let (events, placements) = session(3);
    let mut alone = self::app(
        LimbFusePlugins::default()
            .with_source(ScriptedSource::new("sim", events).with_placements(placements)),
    );
    run_until(&mut alone, 20.0);
    for (p, q) in player_joints(&alone).iter().zip(player_joints(&app)) {
        assert!(p.distance(q) < 0.005, "{p} vs {q}");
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
