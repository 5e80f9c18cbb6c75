//! A device clock that jumps (an Arduino reset restarts `micros()`; a host suspend moves it on),
//! through the real clock mapping (`DeviceClock`) into the `limbfuse` method. The jump must not
//! cost samples or accuracy: the mapping re-anchors the device on the host's clock.
//! `cargo test --test clock_jump -- --nocapture` prints the rows of docs/faults.md.

use bevy_limbfuse::io::serial::DeviceClock;
use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::{LimbFuseConfig, SensorEvent, Side};
use limbfuse_sim::{SimConfig, simulate};

const START: f64 = 40.0;

/// Wrist error (left arm) before and after the jump, and the IMU samples the tracker rejected.
fn run(jump_s: f64) -> (f64, f64, u64) {
    let session = simulate(&SimConfig {
        seed: 61,
        ..SimConfig::default()
    });
    let mut clocks: Vec<DeviceClock> = (0..4).map(|_| DeviceClock::default()).collect();
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    let mut truth = session.truth.iter();
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for event in &session.events {
        let event = match event {
            SensorEvent::Imu(sample) => {
                // The device's clock: true time, shifted by `jump_s` from START on for device 1;
                // the host sees each sample 2 ms after it was taken.
                let mut sample = *sample;
                let device = if sample.device_id == 1 && sample.timestamp >= START {
                    sample.timestamp + jump_s
                } else {
                    sample.timestamp
                };
                let host = sample.timestamp + 0.002;
                sample.timestamp =
                    clocks[sample.device_id as usize].session_time(Some(device), host);
                SensorEvent::Imu(sample)
            }
            other => other.clone(),
        };
        tracker.process(&event);
        let SensorEvent::Skeleton(frame) = &event else {
            continue;
        };
        let Some(t) = truth.next() else { continue };
        let Some(arm) = tracker.arm(Side::Left) else {
            continue;
        };
        assert!(arm.wrist.is_finite());
        let err = arm.wrist.as_dvec3().distance(t.arms[0].wrist);
        if (START - 15.0..START).contains(&frame.timestamp) {
            before.push(err);
        } else if (START..START + 15.0).contains(&frame.timestamp) {
            after.push(err);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    (
        mean(&before),
        mean(&after),
        tracker.rejections().timestamp_not_increasing,
    )
}

#[test]
fn a_device_clock_jumping_back_or_forward_costs_nothing() {
    for (name, jump) in [
        (
            "left forearm IMU clock jumps back 30 s (device reset)",
            -30.0,
        ),
        ("left forearm IMU clock jumps forward 30 s", 30.0),
    ] {
        let (before, after, rejected) = run(jump);
        println!(
            "| {name} | re-anchored on the host clock; samples keep flowing | {:.1} cm | {:.1} cm | 0 s |  ({rejected} samples rejected)",
            before * 100.0,
            after * 100.0
        );
        assert!(rejected <= 1, "{rejected} samples lost to the jump");
        assert!(after < 1.3 * before + 0.002, "{after} against {before}");
    }
}
