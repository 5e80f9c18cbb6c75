//! # limbfuse_sim
//!
//! Sensor data with a known truth, for tests, demos and the evaluation. One call,
//! [`simulate`], plays the paper's protocol (§4.3: four upper-limb moves from T-pose, five
//! repetitions each) on a simulated subject and returns what a Kinect v1 and four MPU-6050s would
//! have reported, in time order, beside the truth at every Kinect frame.
//!
//! - [`body`]: the subject, where it stands and how it is turned, and, if asked, how its trunk
//!   leans, twists and steps; joint positions and segment orientations at any instant.
//! - [`protocol`]: the four moves, their timing, minimum-jerk transitions.
//! - [`kinect`]: the Kinect v1 model (depth error of eq. 2, jitter, wander, occlusion, the far
//!   arm beyond 50° of facing, latency).
//! - [`imu`]: the MPU-6050 model (noise densities, bias drifting with temperature, eq. 4's gain,
//!   warm-up, misalignment, the specific force of the real motion).
//! - [`posed`]: noiseless camera frames of a user standing in a chosen pose (scripted demos).
//! - [`eval`]: the paper's evaluation of every fusion method on simulated sessions.
//!
//! Seeded and deterministic: the same [`SimConfig`] gives the same session, bit for bit.
//!
//! ```
//! use limbfuse_sim::{SimConfig, simulate};
//!
//! let session = simulate(&SimConfig::default());
//! assert_eq!(session.protocol.sequences.len(), 20);
//! assert!(session.events.len() > 40_000); // 4 IMUs at 100 Hz and Kinect at 30 Hz for 114 s
//! ```
#![warn(missing_docs)]

pub mod body;
pub mod eval;
pub mod imu;
pub mod kinect;
pub mod posed;
pub mod protocol;
pub mod rng;

use limbfuse::{ImuPlacement, SensorEvent};

use body::{ArmTruth, Facing, Subject, TrunkMotion, TrunkPath, moving_body_state};
use imu::{ImuModel, SimImu};
use kinect::{KinectCamera, KinectModel};
use protocol::{Protocol, ProtocolTiming};
use rng::SimRng;

/// Everything that defines a simulated session.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The seed of every random draw.
    pub seed: u64,
    /// The subject's body and placement.
    pub subject: Subject,
    /// The subject's rotation to the camera over time.
    pub facing: Facing,
    /// The protocol's timing.
    pub timing: ProtocolTiming,
    /// The camera.
    pub kinect: KinectModel,
    /// The IMUs (all share the model; each draws its own errors).
    pub imu: ImuModel,
    /// The IMUs worn: which device is on which segment (default the four of
    /// [`ImuPlacement::both_arms`]). Each device draws its errors from stream `1 + device_id`, so
    /// leaving one out does not change the others.
    pub placements: Vec<ImuPlacement>,
    /// How the trunk moves during the sequences (default `None`: it stands still, as in the
    /// paper; see [`body`]'s docs).
    pub trunk: Option<TrunkMotion>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 1,
            subject: Subject::default(),
            facing: Facing::default(),
            timing: ProtocolTiming::default(),
            kinect: KinectModel::default(),
            imu: ImuModel::default(),
            placements: ImuPlacement::both_arms(),
            trunk: None,
        }
    }
}

/// The truth at one Kinect frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthFrame {
    /// The frame's timestamp, s.
    pub timestamp: f64,
    /// The protocol sequence under way, if any.
    pub sequence: Option<usize>,
    /// The facing angle, degrees.
    pub facing_deg: f64,
    /// Left and right arm.
    pub arms: [ArmTruth; 2],
}

/// A simulated session: the sensor stream and the truth.
#[derive(Debug, Clone)]
pub struct SimSession {
    /// The protocol played.
    pub protocol: Protocol,
    /// Which IMU is on which segment.
    pub placements: Vec<ImuPlacement>,
    /// Every skeleton frame and IMU sample, in timestamp order.
    pub events: Vec<SensorEvent>,
    /// The truth at each skeleton frame's timestamp, in the same order as the frames.
    pub truth: Vec<TruthFrame>,
    /// The simulated devices, with their drawn errors.
    pub imus: Vec<SimImu>,
    /// The trunk's path, when the trunk moves.
    pub trunk: Option<TrunkPath>,
}

/// The seed's stream for the trunk's motion (the camera draws from 0, the IMUs from 1 + device
/// id).
pub const TRUNK_STREAM: u64 = 100;

/// Simulates the paper's protocol.
pub fn simulate(config: &SimConfig) -> SimSession {
    let protocol = Protocol::paper(config.timing);
    let subject = &config.subject;
    let lengths = (subject.upper_arm_m, subject.forearm_m);
    let trunk = config.trunk.as_ref().map(|motion| {
        TrunkPath::new(
            motion,
            subject,
            protocol.timing.first_sequence_s(),
            protocol.duration_s,
            SimRng::stream(config.seed, TRUNK_STREAM),
        )
    });
    let state = |t: f64| moving_body_state(subject, &protocol, &config.facing, trunk.as_ref(), t);

    let mut events = Vec::new();
    let mut truth = Vec::new();
    let mut camera = KinectCamera::new(config.kinect.clone(), SimRng::stream(config.seed, 0));
    let frames = (protocol.duration_s * config.kinect.rate_hz).floor() as usize;
    for k in 0..frames {
        let t = k as f64 / config.kinect.rate_hz;
        let seen = state(t - config.kinect.latency_s);
        events.push(SensorEvent::Skeleton(Box::new(camera.frame(t, &seen))));
        let now = state(t);
        truth.push(TruthFrame {
            timestamp: t,
            sequence: protocol.sequence_at(t),
            facing_deg: now.facing_deg,
            arms: now.arms,
        });
    }

    let placements = config.placements.clone();
    let mut imus: Vec<SimImu> = placements
        .iter()
        .map(|p| {
            let stream = SimRng::stream(config.seed, 1 + u64::from(p.device_id));
            SimImu::new(&config.imu, *p, stream)
        })
        .collect();
    let h = 0.002;
    for imu in imus.iter_mut() {
        let count = ((protocol.duration_s - imu.phase_s) * config.imu.rate_hz).floor() as usize;
        for i in 0..count {
            let t = imu.phase_s + i as f64 / config.imu.rate_hz;
            let bodies = [state(t - h), state(t), state(t + h)];
            let sample = imu.sample(
                &config.imu,
                t,
                h,
                [&bodies[0], &bodies[1], &bodies[2]],
                lengths,
            );
            events.push(SensorEvent::Imu(sample));
        }
    }
    // Stable: a skeleton frame and an IMU sample at the same instant keep that order.
    events.sort_by(|a, b| a.timestamp().total_cmp(&b.timestamp()));

    SimSession {
        protocol,
        placements,
        events,
        truth,
        imus,
        trunk,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_session_bit_for_bit() {
        let a = simulate(&SimConfig::default());
        let b = simulate(&SimConfig::default());
        assert_eq!(a.events, b.events);
        let c = simulate(&SimConfig {
            seed: 2,
            ..SimConfig::default()
        });
        assert_ne!(a.events, c.events);
    }

    #[test]
    fn trunk_motion_keeps_the_calibration_and_moves_what_every_sensor_sees_after_it() {
        let still = simulate(&SimConfig::default());
        let config = SimConfig {
            trunk: Some(TrunkMotion::default()),
            ..SimConfig::default()
        };
        let moving = simulate(&config);
        assert_eq!(moving.events.len(), still.events.len());
        let start = moving.protocol.timing.first_sequence_s();
        let split = |s: &SimSession| s.events.partition_point(|e| e.timestamp() < start - 0.1);
        assert_eq!(split(&moving), split(&still));
        let n = split(&still);
        assert_eq!(moving.events[..n], still.events[..n]);
        // After it, the camera and every IMU see something else.
        for device in 0..4 {
            let differs = moving.events[n..]
                .iter()
                .zip(&still.events[n..])
                .any(|(a, b)| {
                    matches!((a, b), (SensorEvent::Imu(x), SensorEvent::Imu(y))
                    if x.device_id == device && y.device_id == device && x.gyro != y.gyro)
                });
            assert!(differs, "IMU {device} feels the trunk");
        }
        assert_eq!(simulate(&config).events, moving.events);
        let other = simulate(&SimConfig {
            seed: 2,
            ..config.clone()
        });
        assert_ne!(other.trunk, moving.trunk);
    }

    #[test]
    fn the_imus_worn_are_the_ones_simulated_with_their_own_noise() {
        let both = simulate(&SimConfig::default());
        let right: Vec<ImuPlacement> = ImuPlacement::both_arms()
            .into_iter()
            .filter(|p| p.side == limbfuse::Side::Right)
            .collect();
        let only = simulate(&SimConfig {
            placements: right.clone(),
            ..SimConfig::default()
        });
        assert_eq!(only.placements, right);
        let imu = |s: &SimSession, id: u32| -> Vec<SensorEvent> {
            s.events
                .iter()
                .filter(|e| matches!(e, SensorEvent::Imu(i) if i.device_id == id))
                .cloned()
                .collect()
        };
        assert!(imu(&only, 0).is_empty() && imu(&only, 1).is_empty());
        // Devices 2 and 3 keep their ids and their noise.
        assert_eq!(imu(&only, 2), imu(&both, 2));
        assert_eq!(imu(&only, 3), imu(&both, 3));
    }

    #[test]
    fn events_are_in_time_order_and_rates_are_right() {
        let s = simulate(&SimConfig::default());
        assert!(
            s.events
                .windows(2)
                .all(|w| w[0].timestamp() <= w[1].timestamp())
        );
        let frames = s
            .events
            .iter()
            .filter(|e| matches!(e, SensorEvent::Skeleton(_)))
            .count();
        assert_eq!(frames, 114 * 30);
        assert_eq!(s.truth.len(), frames);
        let imu0 = s
            .events
            .iter()
            .filter(|e| matches!(e, SensorEvent::Imu(i) if i.device_id == 0))
            .count();
        assert!((11_399..=11_400).contains(&imu0), "{imu0}");
    }
}
