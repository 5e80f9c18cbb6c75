//! Orientation filters and the whole pipeline, ours beside the peers in the same run.
//! `cargo bench --bench orientation`. Ids, stable so results compare over time:
//!
//! - `orientation/madgwick/limbfuse` and `orientation/madgwick/ahrs`: one IMU update, f32, gain
//!   0.033, over the VQF test recording (13,500 samples at 285.7 Hz), per sample;
//! - `orientation/vqf/limbfuse`, `orientation/vqf/limbfuse_every_sample` and
//!   `orientation/vqf/vqf-rs`: our VQF port (f32, filter states in f64) with its defaults (the
//!   accelerometer step at ≤ 50 Hz on averaged samples), the same with the step every sample as
//!   the reference runs it, and the `vqf-rs` crate (f64, defaults), on the same samples;
//! - `pipeline/paper_protocol`: the `limbfuse` method over one simulated protocol (114 s, four
//!   IMUs at 100 Hz, Kinect at 30 Hz);
//! - `pipeline/one_body_2imu_1khz_10s`: the `limbfuse` method, calibrated, over 10 s of one arm's
//!   two IMUs at 1 kHz and Kinect at 30 Hz (µs per iteration / 10 = µs of CPU per second).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use limbfuse::glam::Vec3;
use limbfuse::madgwick::{Madgwick, MadgwickConfig};
use limbfuse::vqf::{Vqf, VqfConfig};

fn samples() -> Vec<(Vec3, Vec3)> {
    include_str!("../crates/limbfuse/tests/data/reference_filters.csv")
        .lines()
        .skip(1)
        .filter_map(|line| {
            let v: Vec<f32> = line.split(',').filter_map(|s| s.parse().ok()).collect();
            (v.len() == 15).then(|| (Vec3::new(v[1], v[2], v[3]), Vec3::new(v[4], v[5], v[6])))
        })
        .collect()
}

fn orientation(c: &mut Criterion) {
    let samples = samples();
    let dt = 1.0 / 285.714;
    let mut group = c.benchmark_group("orientation");
    group.throughput(Throughput::Elements(samples.len() as u64));
    group.bench_function("madgwick/limbfuse", |b| {
        b.iter(|| {
            let mut filter = Madgwick::new(MadgwickConfig { gain: 0.033 });
            for (gyro, accel) in &samples {
                filter.update(*gyro, *accel, dt);
            }
            filter.orientation()
        })
    });
    group.bench_function("madgwick/ahrs", |b| {
        use ahrs::Ahrs;
        let vectors: Vec<(nalgebra::Vector3<f32>, nalgebra::Vector3<f32>)> = samples
            .iter()
            .map(|(g, a)| {
                (
                    nalgebra::Vector3::new(g.x, g.y, g.z),
                    nalgebra::Vector3::new(a.x, a.y, a.z),
                )
            })
            .collect();
        b.iter(|| {
            let mut filter = ahrs::Madgwick::new(dt, 0.033f32);
            for (gyro, accel) in &vectors {
                let _ = filter.update_imu(gyro, accel);
            }
            filter.quat
        })
    });
    group.bench_function("vqf/limbfuse", |b| {
        b.iter(|| {
            let mut filter = Vqf::new(VqfConfig::default());
            for (gyro, accel) in &samples {
                filter.update(*gyro, *accel, dt);
            }
            filter.orientation()
        })
    });
    group.bench_function("vqf/limbfuse_every_sample", |b| {
        let config = VqfConfig {
            max_correction_rate_hz: f32::MAX,
            ..VqfConfig::default()
        };
        b.iter(|| {
            let mut filter = Vqf::new(config);
            for (gyro, accel) in &samples {
                filter.update(*gyro, *accel, dt);
            }
            filter.orientation()
        })
    });
    group.bench_function("vqf/vqf-rs", |b| {
        let f64s: Vec<([f64; 3], [f64; 3])> = samples
            .iter()
            .map(|(g, a)| (g.as_dvec3().to_array(), a.as_dvec3().to_array()))
            .collect();
        b.iter(|| {
            let mut filter = vqf_rs::VQF::new(f64::from(dt), None, None, None);
            for (gyro, accel) in &f64s {
                filter.update(*gyro, *accel, None);
            }
            filter.quat_6d().0
        })
    });
    group.finish();
}

fn pipeline(c: &mut Criterion) {
    let session = limbfuse_sim::simulate(&limbfuse_sim::SimConfig::default());
    let config = limbfuse::LimbFuseConfig::default();
    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    group.bench_function("paper_protocol", |b| {
        b.iter(|| {
            let mut tracker = limbfuse::fusion::LimbTracker::new(
                limbfuse::fusion::FusionMethod::Limbfuse,
                &config,
                &session.placements,
            );
            for event in &session.events {
                tracker.process(event);
            }
            tracker.arm(limbfuse::Side::Left).map(|a| a.wrist)
        })
    });
    // The plugin issue's load: one body, two IMUs (the left arm's) at 1 kHz, Kinect at 30 Hz. One
    // iteration is 10 s of tracking after calibration, so µs per iteration / 10 = µs of CPU per
    // second of tracking.
    let mut fast = limbfuse_sim::SimConfig::default();
    fast.imu.rate_hz = 1000.0;
    let fast = limbfuse_sim::simulate(&fast);
    let placements: Vec<_> = fast
        .placements
        .iter()
        .filter(|p| p.device_id < 2)
        .copied()
        .collect();
    let events: Vec<_> = fast
        .events
        .iter()
        .filter(|e| !matches!(e, limbfuse::SensorEvent::Imu(s) if s.device_id >= 2))
        .cloned()
        .collect();
    let (warm_up, measured): (Vec<_>, Vec<_>) = events
        .into_iter()
        .filter(|e| e.timestamp() < 30.0)
        .partition(|e| e.timestamp() < 20.0);
    let mut calibrated = limbfuse::fusion::LimbTracker::new(
        limbfuse::fusion::FusionMethod::Limbfuse,
        &config,
        &placements,
    );
    for event in &warm_up {
        calibrated.process(event);
    }
    assert!(calibrated.is_calibrated());
    group.bench_function("one_body_2imu_1khz_10s", |b| {
        b.iter_batched(
            || calibrated.clone(),
            |mut tracker| {
                for event in &measured {
                    tracker.process(event);
                }
                tracker.arm(limbfuse::Side::Left).map(|a| a.wrist)
            },
            criterion::BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, orientation, pipeline);
criterion_main!(benches);
