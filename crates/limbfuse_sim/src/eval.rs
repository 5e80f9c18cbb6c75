//! The paper's evaluation [§4.3, Table 1] on simulated sessions.
//!
//! Each method tracks the same session; at every Kinect frame inside one of the 20 sequences the
//! error is the Euclidean distance from the estimated to the true elbow and wrist (both arms).
//! The **mean** is over all those frames of all 20 sequences; the **standard deviation** is that
//! of the 20 per-sequence means (sample standard deviation), as Table 1 reports it.

use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::{LimbFuseConfig, SensorEvent, Side};

use crate::SimSession;

/// Mean and standard deviation of one joint's error, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointError {
    /// Mean over all scored frames.
    pub mean_m: f64,
    /// Standard deviation of the per-sequence means.
    pub std_m: f64,
}

/// One method's result on one session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodResult {
    /// The method.
    pub method: FusionMethod,
    /// Elbow error.
    pub elbow: JointError,
    /// Wrist error.
    pub wrist: JointError,
    /// Frames scored (per arm).
    pub frames: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    elbow: f64,
    wrist: f64,
    count: usize,
}

/// Runs `method` over `session` and scores it.
pub fn evaluate(
    session: &SimSession,
    method: FusionMethod,
    config: &LimbFuseConfig,
) -> MethodResult {
    let mut tracker = LimbTracker::new(method, config, &session.placements);
    let mut per_sequence = vec![Sums::default(); session.protocol.sequences.len()];
    let mut frame = 0;
    for event in &session.events {
        tracker.process(event);
        if !matches!(event, SensorEvent::Skeleton(_)) {
            continue;
        }
        let truth = &session.truth[frame];
        frame += 1;
        let Some(sequence) = truth.sequence else {
            continue;
        };
        for side in [Side::Left, Side::Right] {
            let Some(pose) = tracker.arm(side) else {
                continue;
            };
            let arm = &truth.arms[side as usize];
            let sums = &mut per_sequence[sequence];
            sums.elbow += pose.elbow.as_dvec3().distance(arm.elbow);
            sums.wrist += pose.wrist.as_dvec3().distance(arm.wrist);
            sums.count += 1;
        }
    }
    let total: Sums = per_sequence.iter().fold(Sums::default(), |a, s| Sums {
        elbow: a.elbow + s.elbow,
        wrist: a.wrist + s.wrist,
        count: a.count + s.count,
    });
    let stats = |pick: fn(&Sums) -> f64| {
        let means: Vec<f64> = per_sequence
            .iter()
            .filter(|s| s.count > 0)
            .map(|s| pick(s) / s.count as f64)
            .collect();
        let n = means.len() as f64;
        let centre = means.iter().sum::<f64>() / n.max(1.0);
        let var = means.iter().map(|m| (m - centre).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        JointError {
            mean_m: pick(&total) / (total.count.max(1)) as f64,
            std_m: var.sqrt(),
        }
    };
    MethodResult {
        method,
        elbow: stats(|s| s.elbow),
        wrist: stats(|s| s.wrist),
        frames: total.count / 2,
    }
}

/// Every method on one session.
pub fn evaluate_all(session: &SimSession, config: &LimbFuseConfig) -> Vec<MethodResult> {
    FusionMethod::ALL
        .iter()
        .map(|&m| evaluate(session, m, config))
        .collect()
}

/// The conditions of one run of the paper's protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperConditions {
    /// Seed of the simulated session.
    pub seed: u64,
    /// Distance from the camera to the subject, m.
    pub distance_m: f64,
    /// The subject's rotation to the camera during the 20 sequences, degrees. The subject
    /// calibrates facing the camera, as a user is told to, and turns to this angle in the half
    /// second before the first sequence.
    pub facing_deg: f64,
    /// The IMUs' sample rate, Hz.
    pub imu_rate_hz: f64,
}

impl Default for PaperConditions {
    fn default() -> Self {
        PaperConditions {
            seed: 1,
            distance_m: 2.0,
            facing_deg: 0.0,
            imu_rate_hz: 100.0,
        }
    }
}

impl PaperConditions {
    /// The simulator configuration for these conditions (every other parameter at its default).
    pub fn sim_config(&self) -> crate::SimConfig {
        let mut config = crate::SimConfig {
            seed: self.seed,
            ..crate::SimConfig::default()
        };
        let first = config.timing.calibration_hold_s;
        config.facing = if self.facing_deg == 0.0 {
            crate::body::Facing::Constant(0.0)
        } else {
            crate::body::Facing::Keyframes(vec![(first - 0.5, 0.0), (first, self.facing_deg)])
        };
        config.subject.distance_m = self.distance_m;
        config.imu.rate_hz = self.imu_rate_hz;
        config
    }
}

/// Simulates the protocol under `conditions` and scores every method on it.
pub fn run_paper(conditions: &PaperConditions, config: &LimbFuseConfig) -> Vec<MethodResult> {
    let session = crate::simulate(&conditions.sim_config());
    evaluate_all(&session, config)
}

/// One point of a sweep: its conditions and every method's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// The conditions.
    pub conditions: PaperConditions,
    /// Every method's result, in [`FusionMethod::ALL`] order.
    pub results: Vec<MethodResult>,
}

/// Runs the protocol at every combination of `distances_m` and `facings_deg`, on as many threads
/// as the machine has (the results do not depend on how many).
pub fn run_sweep(
    base: &PaperConditions,
    distances_m: &[f64],
    facings_deg: &[f64],
    config: &LimbFuseConfig,
) -> Vec<SweepPoint> {
    let grid: Vec<PaperConditions> = distances_m
        .iter()
        .flat_map(|&d| {
            facings_deg.iter().map(move |&f| PaperConditions {
                distance_m: d,
                facing_deg: f,
                ..*base
            })
        })
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(grid.len().max(1));
    let mut points: Vec<Option<SweepPoint>> = vec![None; grid.len()];
    std::thread::scope(|scope| {
        for (worker, chunk) in points
            .chunks_mut(grid.len().div_ceil(threads).max(1))
            .enumerate()
        {
            let grid = &grid;
            scope.spawn(move || {
                let start = worker * grid.len().div_ceil(threads).max(1);
                for (offset, slot) in chunk.iter_mut().enumerate() {
                    let conditions = grid[start + offset];
                    *slot = Some(SweepPoint {
                        conditions,
                        results: run_paper(&conditions, config),
                    });
                }
            });
        }
    });
    points.into_iter().flatten().collect()
}
