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
