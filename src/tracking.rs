//! The systems of the four stages, and the resources they share.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::sync::Mutex;

use bevy::prelude::*;
use limbfuse::fusion::{ArmPose, CalibrationWait, LimbTracker, Reset, STALE_S};
use limbfuse::input::InputGuard;
use limbfuse::people::{ImuSet, People, PeopleChange};
use limbfuse::whole_body::WholeBody;
use limbfuse::{
    ImuPlacement, ImuSample, JointId, LimbFuseConfig, OrientationSample, SensorEvent, Side,
    SkeletonFrame, TrackingState,
};

use crate::alert::TrackingAlert;
use crate::bodies::{BodyAppeared, BodyLost, ImuWearer, Player, TrackedBody};
use crate::pose::{BodyPose, FusedLimbPoses, JointPose, LegPose, LimbPose, Provenance};
use crate::restart::{
    CalibrationFile, TrackingReset, apply_resets, restore_saved_calibration,
    save_calibration_on_exit, save_changed_calibration,
};
use crate::schedule::LimbFuseSystems;
/// The sources the plugin drains (now in [`crate::source`], here for the old path).
pub use crate::source::Sources;
use crate::source::{SampleSource, SimulatorSource, publish_source_status};
use crate::status::{BodyStatus, TrackingStatus};
use crate::world_space::SensorPose;

/// The config every tracker runs with. Change it (in code, or through the config file) and
/// tracking restarts with it, including the T-pose calibration (with a saved calibration file,
/// each IMU set is restored from it instead: [`crate::restart`]).
#[derive(Reflect, Resource, Debug, Clone, Default, PartialEq)]
// The config tree is the core crate's, serialisable through serde: opaque to reflection.
#[reflect(opaque)]
#[reflect(Resource, Debug, Default, PartialEq)]
pub struct LimbFuseActiveConfig(pub LimbFuseConfig);

/// The IMU sets, each with the segments its IMUs sit on and who wears it. Defaults to one set
/// of what the first source declares, or the four-IMU layout ([`ImuPlacement::both_arms`]),
/// worn by [`WearerRule::Auto`](limbfuse::people::WearerRule::Auto). Change it and tracking
/// restarts with it (restored from a saved calibration file where one is configured).
#[derive(Reflect, Resource, Debug, Clone, PartialEq)]
#[reflect(Resource, Debug, PartialEq)]
pub struct ImuSets(pub Vec<ImuSet>);

/// This frame's events, in timestamp order: filled in `Ingest`, cleaned in `Correct`, consumed in
/// `Fuse`. A system of yours in `Correct` may edit them (remap axes, drop a device).
#[derive(Reflect, Resource, Debug, Default, Clone)]
// Sensor events are the core crate's: opaque to reflection.
#[reflect(opaque)]
#[reflect(Resource, Debug, Default)]
pub struct SampleQueue(pub Vec<SensorEvent>);

/// How long without a sample before an alert says a device is lost, s.
const KINECT_LOST_S: f64 = 0.5;
const IMU_LOST_S: f64 = 0.25;
/// The most IMU device ids whose rates and losses are followed.
const MAX_DEVICES: usize = 64;
/// How long a calibration wait must last before it is alerted, s.
const CALIBRATION_WAIT_ALERT_S: f64 = 0.5;

/// What the alerts remember of one body.
#[derive(Debug, Default)]
struct BodyAlerts {
    turned_away: bool,
    calibrated: bool,
    /// The calibration wait last alerted, per arm.
    waits: [Option<CalibrationWait>; 2],
    /// The calibration wait seen now, per arm, and since when (session time, s).
    wait_seen: [(Option<CalibrationWait>, f64); 2],
    /// Whether an IMU of the arm was finding its mounting at the last frame, per arm.
    finding_mounting: [bool; 2],
}

/// The people in view, each IMU set's tracker, and the bookkeeping behind alerts and rates.
///
/// Read-only for game code, for what [`FusedLimbPoses`] and [`TrackingStatus`] do not publish
/// (an IMU channel's state, say): `Res<Trackers>` and [`Trackers::people`].
#[derive(Resource, Debug)]
pub struct Trackers {
    guard: InputGuard,
    /// Every body in view, and who wears which IMU set.
    people: People,
    /// Which arms of which body took a sample this frame.
    fresh: HashMap<u32, [bool; 2]>,
    alerts: BTreeMap<u32, BodyAlerts>,
    last_kinect: Option<f64>,
    kinect_lost: bool,
    imu_last: BTreeMap<u32, f64>,
    imu_lost: BTreeMap<u32, bool>,
    kinect_times: VecDeque<f64>,
    imu_times: BTreeMap<u32, VecDeque<f64>>,
    session_time: f64,
    /// The config and IMU sets `people` was built with.
    built: (LimbFuseConfig, Vec<ImuSet>),
    /// `people` was rebuilt this frame: every body entity goes.
    restarted: bool,
    /// `people` was just built and not restored from a saved calibration yet: `Some(true)` at
    /// the start, `Some(false)` after a restart.
    restore_due: Option<bool>,
}

impl Trackers {
    fn new(config: &LimbFuseConfig, sets: &[ImuSet]) -> Trackers {
        Trackers {
            guard: InputGuard::default(),
            people: People::new(config.fusion.method, config, sets.to_vec()),
            fresh: HashMap::new(),
            alerts: BTreeMap::new(),
            last_kinect: None,
            kinect_lost: false,
            imu_last: BTreeMap::new(),
            imu_lost: BTreeMap::new(),
            kinect_times: VecDeque::new(),
            imu_times: BTreeMap::new(),
            session_time: 0.0,
            built: (config.clone(), sets.to_vec()),
            restarted: false,
            restore_due: Some(true),
        }
    }

    /// Every body in view and every IMU set's tracker, as of this frame's `Fuse`.
    pub fn people(&self) -> &People {
        &self.people
    }

    /// This frame's session time, s (see [`FusedLimbPoses::session_time`]).
    pub fn session_time(&self) -> f64 {
        self.session_time
    }

    pub(crate) fn people_mut(&mut self) -> &mut People {
        &mut self.people
    }

    /// Whether `people` waits to be restored from a saved calibration (`Some(true)`: at the
    /// start); cleared.
    pub(crate) fn take_restore_due(&mut self) -> Option<bool> {
        self.restore_due.take()
    }

    /// Every IMU set's tracker does `reset`; after a full one, each body's calibration is
    /// alerted again when it is done.
    pub(crate) fn reset(&mut self, reset: Reset) {
        self.people.reset(reset);
        if reset == Reset::Full {
            for body in self.alerts.values_mut() {
                body.calibrated = false;
                body.waits = [None; 2];
            }
        }
    }
}

/// Adds the tracking resources and systems; part of [`crate::LimbFusePlugins`].
pub struct LimbFuseTrackingPlugin {
    /// The config to start with.
    pub config: LimbFuseConfig,
    /// Where the sensor is in the world.
    pub sensor: SensorPose,
    /// Use the built-in simulator when no source is configured.
    pub simulator_by_default: bool,
    /// Sources to add at build.
    pub sources: Mutex<Vec<Box<dyn SampleSource>>>,
    /// The IMU sets and their wearers; `None`: what the first source declares that knows
    /// ([`SampleSource::imu_sets`]), else one set of [`ImuPlacement::both_arms`] worn by
    /// [`WearerRule::Auto`](limbfuse::people::WearerRule).
    pub imu_sets: Option<Vec<ImuSet>>,
    /// The schedule the stages run in.
    pub schedule: bevy::ecs::intern::Interned<dyn bevy::ecs::schedule::ScheduleLabel>,
    /// The saved calibration file to restore from at start and save to while running
    /// ([`crate::restart`]); `None`: none, each run calibrates from the pose.
    pub calibration_file: Option<std::path::PathBuf>,
}

impl Plugin for LimbFuseTrackingPlugin {
    fn build(&self, app: &mut App) {
        let mut added: Vec<Box<dyn SampleSource>> = self
            .sources
            .lock()
            .map(|mut s| std::mem::take(&mut *s))
            .unwrap_or_default();
        if added.is_empty()
            && self.simulator_by_default
            && !app.world().contains_resource::<Sources>()
        {
            added.push(Box::new(SimulatorSource::seeded(1).looping()));
        }
        let sets = self
            .imu_sets
            .clone()
            .or_else(|| added.iter().find_map(|s| s.imu_sets()))
            .unwrap_or_else(|| vec![ImuSet::new(ImuPlacement::both_arms())]);
        app.init_resource::<Sources>();
        let mut sources = app.world_mut().resource_mut::<Sources>();
        for source in added {
            sources.add_boxed(source);
        }
        let trackers = Trackers::new(&self.config, &sets);
        warn_duplicate_devices(&trackers.people);
        if let Some(path) = &self.calibration_file {
            app.insert_resource(CalibrationFile::new(path.clone()));
        }
        app.insert_resource(trackers)
            .insert_resource(LimbFuseActiveConfig(self.config.clone()))
            .insert_resource(self.sensor)
            .insert_resource(ImuSets(sets))
            .init_resource::<SampleQueue>()
            .init_resource::<FusedLimbPoses>()
            .init_resource::<TrackingStatus>()
            .init_resource::<BodyEntities>()
            .add_message::<TrackingAlert>()
            .add_message::<BodyAppeared>()
            .add_message::<BodyLost>()
            .add_message::<TrackingReset>()
            // Inspectors and Bevy's remote protocol see every public resource, component and
            // message (`Sources` holds trait objects: not reflectable).
            .register_type::<FusedLimbPoses>()
            .register_type::<BodyPose>()
            .register_type::<SensorPose>()
            .register_type::<TrackingStatus>()
            .register_type::<TrackingAlert>()
            .register_type::<LimbFuseActiveConfig>()
            .register_type::<ImuSets>()
            .register_type::<SampleQueue>()
            .register_type::<TrackedBody>()
            .register_type::<Player>()
            .register_type::<ImuWearer>()
            .register_type::<BodyAppeared>()
            .register_type::<BodyLost>()
            .register_type::<TrackingReset>()
            .add_systems(
                self.schedule,
                (
                    (restart_on_config_change, restore_saved_calibration, ingest)
                        .chain()
                        .in_set(LimbFuseSystems::Ingest),
                    guard_samples.in_set(LimbFuseSystems::Correct),
                    (apply_resets, fuse).chain().in_set(LimbFuseSystems::Fuse),
                    (
                        spawn_and_despawn_bodies,
                        mark_wearers,
                        write_poses,
                        (
                            alert_facing_and_calibration,
                            alert_devices_lost,
                            (write_status, save_changed_calibration).chain(),
                            publish_source_status,
                        ),
                    )
                        .chain()
                        .in_set(LimbFuseSystems::Publish),
                ),
            )
            // After everything the frame did, in the main schedule whatever the stages' one:
            // an exit written anywhere this frame is seen.
            .add_systems(Last, save_calibration_on_exit);
    }
}

/// The entity of each body id in view.
#[derive(Resource, Debug, Default)]
pub(crate) struct BodyEntities(HashMap<u32, Entity>);

fn restart_on_config_change(
    config: Res<LimbFuseActiveConfig>,
    sets: Res<ImuSets>,
    mut state: ResMut<Trackers>,
) {
    // Compared with what tracking runs with, not only "changed": a config or sets given before
    // the first frame (after the plugin was built) count too.
    let differs = state.built.0 != config.0 || state.built.1 != sets.0;
    if (config.is_changed() || sets.is_changed()) && differs {
        let floor = state.people.floor();
        state.people = People::new(config.0.fusion.method, &config.0, sets.0.clone());
        // The camera has not moved: its floor (sent only when it moves) carries over.
        if let Some(floor) = floor {
            state.people.on_floor(&floor);
        }
        warn_duplicate_devices(&state.people);
        state.built = (config.0.clone(), sets.0.clone());
        state.alerts.clear();
        // Every body is re-found under the new config: their entities go, and come back.
        state.restarted = true;
        state.restore_due = Some(false);
    }
}

fn warn_duplicate_devices(people: &People) {
    if !people.duplicate_devices().is_empty() {
        warn!(
            "limbfuse: IMU devices {:?} are in more than one IMU set; each belongs to the first",
            people.duplicate_devices()
        );
    }
}

/// `Ingest`: drain every source up to this frame's session time, in timestamp order.
///
/// One session clock: the app's real time since startup, the clock device threads stamp their
/// samples on. Bevy's virtual clock clamps a long frame to a quarter of a second, and a stall
/// would leave it behind the devices for good (late "lost" alerts, wrong staleness), so the
/// session time is the schedule's clock plus how far the virtual clock has fallen behind the
/// real one: the real time in `PreUpdate` or `Update`, and, in a fixed-step schedule, each step's
/// own time (on the real clock), so the steps of a frame take its samples in turn.
fn ingest(
    time: Res<Time>,
    real: Res<Time<Real>>,
    virtual_time: Res<Time<Virtual>>,
    mut sources: ResMut<Sources>,
    mut queue: ResMut<SampleQueue>,
    mut state: ResMut<Trackers>,
    mut resets: MessageWriter<TrackingReset>,
) {
    let behind = real.elapsed_secs_f64() - virtual_time.elapsed_secs_f64();
    let until = time.elapsed_secs_f64() + behind.max(0.0);
    // Sources added since the last frame start now, on the app's clock; the set knows which by
    // id, so removing one never leaves another unstarted.
    sources.start(real.startup());
    state.session_time = until;
    queue.0.clear();
    // Sorted by timestamp, stably: each source's own order is kept among equal timestamps.
    sources.poll(until, &mut queue.0);
    // A device's reset button (a SlimeVR tracker's): done in `Fuse` as the game's would be.
    for (source, reset) in sources.take_resets() {
        resets.write(TrackingReset {
            reset,
            source: Some(source),
        });
    }
}

/// `Correct`: drop non-finite and out-of-order samples, counted by reason.
fn guard_samples(mut queue: ResMut<SampleQueue>, mut state: ResMut<Trackers>) {
    let guard = &mut state.guard;
    queue.0.retain_mut(|event| match event {
        SensorEvent::Imu(sample) => match guard.check_imu(*sample) {
            Ok(clean) => {
                *sample = clean;
                true
            }
            Err(_) => false,
        },
        SensorEvent::Orientation(sample) => match guard.check_orientation(*sample) {
            Ok(clean) => {
                *sample = clean;
                true
            }
            Err(_) => false,
        },
        SensorEvent::Skeleton(frame) => match guard.check_skeleton((**frame).clone()) {
            Ok(clean) => {
                **frame = clean;
                true
            }
            Err(_) => false,
        },
        // A plane of zeros or NaNs is no floor: People keeps the last one found.
        SensorEvent::Floor(floor) => floor.is_found(),
    });
}

/// `Fuse`: the people in view take this frame's events in timestamp order.
fn fuse(
    queue: Res<SampleQueue>,
    mut state: ResMut<Trackers>,
    mut alerts: MessageWriter<TrackingAlert>,
) {
    let state = &mut *state;
    state.fresh.clear();
    for event in &queue.0 {
        state.people.process(event);
        match event {
            SensorEvent::Skeleton(frame) => {
                state.last_kinect = Some(frame.timestamp);
                state.kinect_times.push_back(frame.timestamp);
                state.fresh.insert(frame.body_id, [true; 2]);
            }
            SensorEvent::Imu(ImuSample {
                device_id,
                timestamp,
                ..
            })
            | SensorEvent::Orientation(OrientationSample {
                device_id,
                timestamp,
                ..
            }) => {
                let (device_id, timestamp) = (*device_id, *timestamp);
                // Rates and "lost" alerts for at most MAX_DEVICES ids: a stream inventing ids
                // cannot grow these.
                if state.imu_last.len() < MAX_DEVICES || state.imu_last.contains_key(&device_id) {
                    state.imu_last.insert(device_id, timestamp);
                    state
                        .imu_times
                        .entry(device_id)
                        .or_default()
                        .push_back(timestamp);
                }
                if let Some((set, placement)) = state.people.placement_of(device_id)
                    && let Some(body_id) = state.people.wearer(set)
                {
                    state.fresh.entry(body_id).or_default()[placement.side as usize] = true;
                }
            }
            SensorEvent::Floor(_) => {}
        }
    }
    // Bodies the camera stopped reporting are lost on the session clock, events or not.
    state.people.advance_to(state.session_time);
    for change in state.people.take_changes() {
        match change {
            PeopleChange::Bound { set, body_id, from } => {
                alerts.write(TrackingAlert::ImusWorn { set, body_id, from });
            }
            // The same person under a new id: what the alerts know of them (calibrated, turned
            // away, what calibration waited for) carries over, so nothing is alerted twice.
            PeopleChange::Reidentified { from, to } => {
                if let Some(known) = state.alerts.remove(&from) {
                    state.alerts.insert(to, known);
                }
            }
            PeopleChange::Appeared { .. } | PeopleChange::Lost { .. } => {}
        }
    }
}

/// `Publish`: an entity for each body in view, spawned and despawned with a message each.
fn spawn_and_despawn_bodies(
    mut commands: Commands,
    mut state: ResMut<Trackers>,
    mut entities: ResMut<BodyEntities>,
    alive: Query<(), With<TrackedBody>>,
    mut appeared: MessageWriter<BodyAppeared>,
    mut lost: MessageWriter<BodyLost>,
) {
    let restarted = std::mem::take(&mut state.restarted);
    let in_view: HashSet<u32> = state.people.bodies().map(|(id, _)| id).collect();
    let mut gone: Vec<(u32, Entity)> = entities
        .0
        .iter()
        .filter(|(id, _)| restarted || !in_view.contains(id))
        .map(|(&id, &e)| (id, e))
        .collect();
    gone.sort_unstable_by_key(|&(id, _)| id);
    for (body_id, entity) in gone {
        entities.0.remove(&body_id);
        commands.entity(entity).try_despawn();
        lost.write(BodyLost { entity, body_id });
    }
    // An entity the app despawned itself: the body is still in view, so it gets a new one.
    entities.0.retain(|_, &mut e| alive.contains(e));
    for (body_id, _) in state.people.bodies() {
        if entities.0.contains_key(&body_id) {
            continue;
        }
        let entity = commands
            .spawn((
                Name::new(format!("limbfuse body {body_id}")),
                TrackedBody { body_id },
                BodyPose::new(body_id),
            ))
            .id();
        entities.0.insert(body_id, entity);
        appeared.write(BodyAppeared { entity, body_id });
    }
}

/// `Publish`: the [`Player`] marker and each wearer's [`ImuWearer`], where they are now.
fn mark_wearers(
    mut commands: Commands,
    state: Res<Trackers>,
    entities: Res<BodyEntities>,
    players: Query<(Entity, &TrackedBody), With<Player>>,
    wearers: Query<(Entity, &TrackedBody, &ImuWearer)>,
) {
    let player = state.people.player();
    for (entity, body) in &players {
        if Some(body.body_id) != player {
            commands.entity(entity).try_remove::<Player>();
        }
    }
    if let Some(entity) = player.and_then(|id| entities.0.get(&id))
        && !players.iter().any(|(_, b)| Some(b.body_id) == player)
    {
        commands.entity(*entity).try_insert(Player);
    }
    for (entity, body, wearer) in &wearers {
        if state.people.set_worn_by(body.body_id) != Some(wearer.set) {
            commands.entity(entity).try_remove::<ImuWearer>();
        }
    }
    for set in 0..state.people.sets().count() {
        let Some(body_id) = state.people.wearer(set) else {
            continue;
        };
        if let Some(&entity) = entities.0.get(&body_id)
            && !wearers
                .iter()
                .any(|(_, b, w)| b.body_id == body_id && w.set == set)
        {
            commands.entity(entity).try_insert(ImuWearer { set });
        }
    }
}

/// `Publish`: each body's pose in world space, on its entity and in [`FusedLimbPoses`].
fn write_poses(
    state: Res<Trackers>,
    sensor: Res<SensorPose>,
    mut bodies: Query<(&TrackedBody, &mut BodyPose)>,
    mut poses: ResMut<FusedLimbPoses>,
) {
    let now = state.session_time;
    let mut all = Vec::with_capacity(state.people.bodies().count());
    for (body_id, tracker) in state.people.bodies() {
        let fresh = state.fresh.get(&body_id).copied().unwrap_or_default();
        all.push(body_pose(body_id, tracker, &sensor, now, fresh));
    }
    for (body, mut pose) in &mut bodies {
        if let Some(new) = all.iter().find(|p| p.body_id == body.body_id) {
            pose.set_if_neq(new.clone());
        }
    }
    *poses = FusedLimbPoses {
        bodies: all,
        player: state.people.player(),
        session_time: now,
        floor: state.people.floor(),
    };
}

fn body_pose(
    body_id: u32,
    tracker: &LimbTracker,
    sensor: &SensorPose,
    now: f64,
    fresh: [bool; 2],
) -> BodyPose {
    let decision = tracker.facing();
    let mut pose = BodyPose::new(body_id);
    pose.calibrated = tracker.is_calibrated();
    pose.facing_deg = decision.alpha_deg;
    pose.kinect_reliable = decision.is_reliable();
    let arms = [Side::Left, Side::Right].map(|side| tracker.arm(side));
    pose.set_camera_body(WholeBody::of_tracker(tracker));
    for side in [Side::Left, Side::Right] {
        let limb = arms[side as usize].map(|arm| {
            limb_pose(
                &arm,
                sensor,
                pose.kinect_reliable,
                now,
                fresh[side as usize],
            )
        });
        pose.set_arm(sensor.arm_of(side), limb);
        let leg = tracker
            .corrected_frame()
            .and_then(|frame| leg_pose(frame, side, sensor, pose.kinect_reliable, now));
        pose.set_leg(sensor.arm_of(side), leg);
    }
    pose
}

/// `Publish`: turned away and back (the paper's §4.1 alert), calibration done, and what an arm's
/// calibration waits for.
fn alert_facing_and_calibration(
    mut state: ResMut<Trackers>,
    mut alerts: MessageWriter<TrackingAlert>,
) {
    let state = &mut *state;
    let now = state.session_time;
    let in_view: HashSet<u32> = state.people.bodies().map(|(id, _)| id).collect();
    state.alerts.retain(|id, _| in_view.contains(id));
    for (body_id, tracker) in state.people.bodies() {
        let body = state.alerts.entry(body_id).or_default();
        let decision = tracker.facing();
        if !body.turned_away && decision.turned_away && decision.alpha_deg.is_some() {
            body.turned_away = true;
            alerts.write(TrackingAlert::TurnedAway {
                body_id,
                alpha_deg: decision.alpha_deg,
            });
        } else if body.turned_away && decision.is_reliable() {
            body.turned_away = false;
            alerts.write(TrackingAlert::BackInRange {
                body_id,
                alpha_deg: decision.alpha_deg,
            });
        }
        if !body.calibrated && tracker.is_calibrated() {
            body.calibrated = true;
            alerts.write(TrackingAlert::CalibrationDone { body_id });
        }
        // What an arm's calibration waits for, alerted for the bodies that wear IMUs once it has
        // lasted half a second (a flickering joint would otherwise alert every frame).
        // "Collecting" needs nothing from the user: it is in the status, not alerted.
        if state.people.set_worn_by(body_id).is_none() {
            continue;
        }
        for side in [Side::Left, Side::Right] {
            let finding = tracker.calibration_wait(side).is_none()
                && tracker.imus().iter().any(|c| {
                    c.placement.side == side && c.finding_mounting() && !c.fitting_heading()
                });
            let was = std::mem::replace(&mut body.finding_mounting[side as usize], finding);
            if finding && !was {
                alerts.write(TrackingAlert::MountingWaiting { body_id, side });
            }
            let wait = tracker
                .calibration_wait(side)
                .filter(|w| *w != CalibrationWait::Collecting);
            let seen = &mut body.wait_seen[side as usize];
            if wait != seen.0 {
                *seen = (wait, now);
            }
            let last = &mut body.waits[side as usize];
            if let Some(reason) = wait
                && wait != *last
                && now - seen.1 >= CALIBRATION_WAIT_ALERT_S
            {
                *last = wait;
                alerts.write(TrackingAlert::CalibrationWaiting {
                    body_id,
                    side,
                    reason,
                });
            }
        }
    }
}

/// `Publish`: the camera or an IMU lost, and back.
fn alert_devices_lost(
    mut state: ResMut<Trackers>,
    sets: Res<ImuSets>,
    mut alerts: MessageWriter<TrackingAlert>,
) {
    let state = &mut *state;
    let now = state.session_time;
    if let Some(last) = state.last_kinect {
        let lost = now - last > KINECT_LOST_S;
        if lost != state.kinect_lost {
            state.kinect_lost = lost;
            alerts.write(if lost {
                TrackingAlert::KinectLost
            } else {
                TrackingAlert::KinectBack
            });
        }
    }
    for p in sets.0.iter().flat_map(|s| &s.placements) {
        let Some(&last) = state.imu_last.get(&p.device_id) else {
            continue;
        };
        let lost = now - last > IMU_LOST_S;
        let was = state.imu_lost.insert(p.device_id, lost).unwrap_or(false);
        if lost != was {
            alerts.write(if lost {
                TrackingAlert::ImuLost {
                    device_id: p.device_id,
                }
            } else {
                TrackingAlert::ImuBack {
                    device_id: p.device_id,
                }
            });
        }
    }
}

/// `Publish`: [`TrackingStatus`]: rates over the last second of session time, rejections, each
/// body's calibration and latency (each source's state: `publish_source_status`).
fn write_status(mut state: ResMut<Trackers>, mut status: ResMut<TrackingStatus>) {
    let state = &mut *state;
    let now = state.session_time;
    let window = |times: &mut VecDeque<f64>| {
        while times.front().is_some_and(|&t| now - t > 1.0) {
            times.pop_front();
        }
        times.len() as f32
    };
    status.kinect_rate_hz = window(&mut state.kinect_times);
    status.imu_rates_hz = state
        .imu_times
        .iter_mut()
        .map(|(&id, times)| (id, window(times)))
        .collect();
    status.rejections = state.guard.counts();
    status.unknown_devices = state.people.unknown_device_samples();
    status.bodies = state
        .people
        .bodies()
        .map(|(body_id, tracker)| BodyStatus {
            body_id,
            imu_set: state.people.set_worn_by(body_id),
            calibration_wait: [Side::Left, Side::Right].map(|s| tracker.calibration_wait(s)),
            saved_calibration: [Side::Left, Side::Right]
                .map(|s| tracker.saved_calibration_check(s)),
            kinect_latency_s: tracker.kinect_latency_estimate_s(),
            camera_side_swaps: tracker.camera_side_swaps(),
        })
        .collect();
}

fn limb_pose(
    arm: &ArmPose,
    sensor: &SensorPose,
    kinect_reliable: bool,
    now: f64,
    fresh: bool,
) -> LimbPose {
    let (provenance, confidence) = arm.provenance(kinect_reliable, now);
    let joint = |p| JointPose {
        position: sensor.point(p),
        confidence,
        provenance,
    };
    let forearm = sensor.segment_rotation(arm.forearm);
    LimbPose {
        shoulder: joint(arm.shoulder),
        elbow: joint(arm.elbow),
        wrist: joint(arm.wrist),
        hand: joint(arm.hand),
        upper_arm: sensor.segment_rotation(arm.upper_arm),
        forearm,
        hand_rotation: forearm,
        sample_time: arm.timestamp,
        fresh,
        camera: *arm,
    }
}

fn leg_pose(
    frame: &SkeletonFrame,
    side: Side,
    sensor: &SensorPose,
    reliable: bool,
    now: f64,
) -> Option<LegPose> {
    let joints = JointId::leg(side).map(|id| *frame.joint(id));
    if joints.iter().any(|j| !j.has_position()) {
        return None;
    }
    let stale = now - frame.timestamp > STALE_S;
    let joint = |j: limbfuse::Joint| JointPose {
        position: sensor.point(j.position),
        confidence: match (stale, j.state, reliable) {
            (true, ..) => 0.3,
            (false, TrackingState::Tracked, true) => 0.8,
            _ => 0.4,
        },
        provenance: if stale {
            Provenance::Predicted
        } else {
            Provenance::Kinect
        },
    };
    let bone = |a: usize, b: usize| {
        let d = sensor.direction(joints[b].position - joints[a].position);
        d.try_normalize()
            .map_or(Quat::IDENTITY, |d| Quat::from_rotation_arc(Vec3::X, d))
    };
    Some(LegPose {
        hip: joint(joints[0]),
        knee: joint(joints[1]),
        ankle: joint(joints[2]),
        foot: joint(joints[3]),
        thigh: bone(0, 1),
        shin: bone(1, 2),
    })
}
