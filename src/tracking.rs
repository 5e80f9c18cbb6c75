//! The systems of the four stages, and the resources they share.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Mutex;

use bevy::prelude::*;
use limbfuse::fusion::{ArmPose, CalibrationWait, FusionMethod, LimbTracker, STALE_S};
use limbfuse::input::InputGuard;
use limbfuse::{
    ImuPlacement, JointId, LimbFuseConfig, SensorEvent, Side, SkeletonFrame, TrackingState,
};

use crate::alert::TrackingAlert;
use crate::pose::{BodyPose, FusedLimbPoses, JointPose, LegPose, LimbPose, Provenance};
use crate::schedule::LimbFuseSystems;
/// The sources the plugin drains (now in [`crate::source`], here for the old path).
pub use crate::source::Sources;
use crate::source::{SampleSource, SimulatorSource, publish_source_status};
use crate::status::{BodyStatus, TrackingStatus};
use crate::world_space::SensorPose;

/// The config every tracker runs with. Change it (in code, or through the config file) and
/// tracking restarts with it, including the T-pose calibration.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct ActiveConfig(pub LimbFuseConfig);

/// Which IMU sits on which segment. Defaults to the four-IMU layout
/// ([`ImuPlacement::both_arms`]) or what the first source declares.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct ImuPlacements(pub Vec<ImuPlacement>);

/// This frame's events, in timestamp order: filled in `Ingest`, cleaned in `Correct`, consumed in
/// `Fuse`. A system of yours in `Correct` may edit them (remap axes, drop a device).
#[derive(Resource, Debug, Default, Clone)]
pub struct SampleQueue(pub Vec<SensorEvent>);

/// How long without a sample before an alert says a device is lost, s.
const KINECT_LOST_S: f64 = 0.5;
const IMU_LOST_S: f64 = 0.25;
/// How long a calibration wait must last before it is alerted, s.
const CALIBRATION_WAIT_ALERT_S: f64 = 0.5;

#[derive(Debug)]
struct BodyTracker {
    tracker: LimbTracker,
    turned_away: bool,
    calibrated: bool,
    /// The calibration wait last alerted, per arm.
    waits: [Option<CalibrationWait>; 2],
    /// The calibration wait seen now, per arm, and since when (session time, s).
    wait_seen: [(Option<CalibrationWait>, f64); 2],
    fresh: [bool; 2],
}

/// The trackers and the bookkeeping behind alerts and rates.
#[derive(Resource, Debug, Default)]
pub(crate) struct Trackers {
    guard: InputGuard,
    /// The body the IMUs belong to (the first one seen), and any others, tracked by Kinect alone.
    bodies: BTreeMap<u32, BodyTracker>,
    primary: Option<u32>,
    last_kinect: Option<f64>,
    kinect_lost: bool,
    imu_last: BTreeMap<u32, f64>,
    imu_lost: BTreeMap<u32, bool>,
    kinect_times: VecDeque<f64>,
    imu_times: BTreeMap<u32, VecDeque<f64>>,
    session_time: f64,
}

/// Adds the tracking resources and systems; part of [`crate::LimbFusePlugin`].
pub struct LimbFuseTrackingPlugin {
    /// The config to start with.
    pub config: LimbFuseConfig,
    /// Where the sensor is in the world.
    pub sensor: SensorPose,
    /// Use the built-in simulator when no source is configured.
    pub simulator_by_default: bool,
    /// Sources to add at build.
    pub sources: Mutex<Vec<Box<dyn SampleSource>>>,
    /// The schedule the stages run in.
    pub schedule: bevy::ecs::intern::Interned<dyn bevy::ecs::schedule::ScheduleLabel>,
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
        let placements = added
            .iter()
            .find_map(|s| s.placements())
            .unwrap_or_else(ImuPlacement::both_arms);
        app.init_resource::<Sources>();
        let mut sources = app.world_mut().resource_mut::<Sources>();
        for source in added {
            sources.add_boxed(source);
        }
        app.insert_resource(ActiveConfig(self.config.clone()))
            .insert_resource(self.sensor)
            .insert_resource(ImuPlacements(placements))
            .init_resource::<SampleQueue>()
            .init_resource::<FusedLimbPoses>()
            .init_resource::<TrackingStatus>()
            .init_resource::<Trackers>()
            .add_message::<TrackingAlert>()
            .add_systems(
                self.schedule,
                (
                    (restart_on_config_change, ingest)
                        .chain()
                        .in_set(LimbFuseSystems::Ingest),
                    guard_samples.in_set(LimbFuseSystems::Correct),
                    fuse.in_set(LimbFuseSystems::Fuse),
                    (publish, publish_source_status)
                        .chain()
                        .in_set(LimbFuseSystems::Publish),
                ),
            );
    }
}

impl Trackers {
    /// Every body's tracker, by body id.
    pub(crate) fn bodies(&self) -> impl Iterator<Item = (u32, &LimbTracker)> {
        self.bodies.iter().map(|(&id, b)| (id, &b.tracker))
    }
}

fn restart_on_config_change(config: Res<ActiveConfig>, mut state: ResMut<Trackers>) {
    if config.is_changed() && !config.is_added() {
        state.bodies.clear();
        state.primary = None;
    }
}

/// `Ingest`: drain every source up to this frame's session time, in timestamp order.
fn ingest(
    time: Res<Time>,
    real: Res<Time<Real>>,
    mut sources: ResMut<Sources>,
    mut queue: ResMut<SampleQueue>,
    mut state: ResMut<Trackers>,
) {
    let until = time.elapsed_secs_f64();
    // Sources added since the last frame start now, on the app's clock; the set knows which by
    // id, so removing one never leaves another unstarted.
    sources.start(real.startup());
    state.session_time = until;
    queue.0.clear();
    // Sorted by timestamp, stably: each source's own order is kept among equal timestamps.
    sources.poll(until, &mut queue.0);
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
        SensorEvent::Skeleton(frame) => match guard.check_skeleton((**frame).clone()) {
            Ok(clean) => {
                **frame = clean;
                true
            }
            Err(_) => false,
        },
    });
}

/// `Fuse`: every body's tracker takes this frame's events in timestamp order.
fn fuse(
    queue: Res<SampleQueue>,
    config: Res<ActiveConfig>,
    placements: Res<ImuPlacements>,
    mut state: ResMut<Trackers>,
) {
    let state = &mut *state;
    for body in state.bodies.values_mut() {
        body.fresh = [false; 2];
    }
    for event in &queue.0 {
        match event {
            SensorEvent::Skeleton(frame) => {
                state.last_kinect = Some(frame.timestamp);
                state.kinect_times.push_back(frame.timestamp);
                let primary = *state.primary.get_or_insert(frame.body_id);
                let body = state.bodies.entry(frame.body_id).or_insert_with(|| {
                    // Only the first body wears the IMUs; others are tracked by Kinect alone.
                    let method = if frame.body_id == primary {
                        config.0.fusion.method
                    } else {
                        FusionMethod::KinectCorrected
                    };
                    BodyTracker {
                        tracker: LimbTracker::new(method, &config.0, &placements.0),
                        turned_away: false,
                        calibrated: false,
                        waits: [None; 2],
                        wait_seen: [(None, 0.0); 2],
                        fresh: [false; 2],
                    }
                });
                body.tracker.on_skeleton(frame);
                body.fresh = [true; 2];
            }
            SensorEvent::Imu(sample) => {
                state.imu_last.insert(sample.device_id, sample.timestamp);
                state
                    .imu_times
                    .entry(sample.device_id)
                    .or_default()
                    .push_back(sample.timestamp);
                let Some(primary) = state.primary else {
                    continue;
                };
                if let Some(body) = state.bodies.get_mut(&primary) {
                    body.tracker.on_imu(sample);
                    if let Some(p) = placements
                        .0
                        .iter()
                        .find(|p| p.device_id == sample.device_id)
                    {
                        body.fresh[p.side as usize] = true;
                    }
                }
            }
        }
    }
}

/// `Publish`: the poses in world space, the alerts, the status.
#[allow(clippy::too_many_arguments)]
fn publish(
    mut state: ResMut<Trackers>,
    sensor: Res<SensorPose>,
    placements: Res<ImuPlacements>,
    mut poses: ResMut<FusedLimbPoses>,
    mut status: ResMut<TrackingStatus>,
    mut alerts: MessageWriter<TrackingAlert>,
) {
    let state = &mut *state;
    let now = state.session_time;

    let primary = state.primary;
    let mut bodies = Vec::with_capacity(state.bodies.len());
    for (&body_id, body) in state.bodies.iter_mut() {
        let decision = body.tracker.facing();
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
        if !body.calibrated && body.tracker.is_calibrated() {
            body.calibrated = true;
            alerts.write(TrackingAlert::CalibrationDone { body_id });
        }
        // What an arm's calibration waits for, alerted for the body that wears the IMUs once it
        // has lasted half a second (a flickering joint would otherwise alert every frame).
        // "Collecting" needs nothing from the user: it is in the status, not alerted.
        for side in [Side::Left, Side::Right]
            .into_iter()
            .filter(|_| primary == Some(body_id))
        {
            let wait = body
                .tracker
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
        let mut pose = BodyPose::new(body_id);
        pose.calibrated = body.tracker.is_calibrated();
        pose.facing_deg = decision.alpha_deg;
        pose.kinect_reliable = decision.is_reliable();
        for side in [Side::Left, Side::Right] {
            let limb = body.tracker.arm(side).map(|arm| {
                limb_pose(
                    &arm,
                    &sensor,
                    pose.kinect_reliable,
                    now,
                    body.fresh[side as usize],
                )
            });
            pose.set_arm(sensor.arm_of(side), limb);
            let leg = body
                .tracker
                .corrected_frame()
                .and_then(|frame| leg_pose(frame, side, &sensor, pose.kinect_reliable, now));
            pose.set_leg(sensor.arm_of(side), leg);
        }
        bodies.push(pose);
    }
    *poses = FusedLimbPoses {
        bodies,
        session_time: now,
    };

    // Devices lost and back.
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
    for p in &placements.0 {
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

    // Rates over the last second of session time.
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
    status.unknown_devices = state
        .bodies
        .values()
        .map(|b| b.tracker.unknown_device_samples())
        .sum();
    status.bodies = state
        .bodies
        .iter()
        .map(|(&body_id, body)| BodyStatus {
            body_id,
            calibration_wait: [Side::Left, Side::Right].map(|s| body.tracker.calibration_wait(s)),
            kinect_latency_s: body.tracker.kinect_latency_estimate_s(),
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
