//! Our VQF port against the reference implementation's 6D output on its own test recording.
//!
//! Both start at the identity and run online from the first sample with default parameters;
//! `cargo test -p limbfuse --test vqf_reference -- --nocapture` prints the largest difference
//! in orientation (and in inclination, which is what BROAD scores).

use limbfuse::glam::{DQuat, Quat, Vec3};
use limbfuse::vqf::{Vqf, VqfConfig};

struct Row {
    gyro: Vec3,
    accel: Vec3,
    reference: Quat,
}

fn rows() -> Vec<Row> {
    include_str!("data/reference_filters.csv")
        .lines()
        .skip(1)
        .map(|line| {
            let v: Vec<f64> = line
                .split(',')
                .map(|s| s.parse().expect("number"))
                .collect();
            assert_eq!(v.len(), 15, "line {line}");
            Row {
                gyro: Vec3::new(v[1] as f32, v[2] as f32, v[3] as f32),
                accel: Vec3::new(v[4] as f32, v[5] as f32, v[6] as f32),
                reference: Quat::from_xyzw(v[8] as f32, v[9] as f32, v[10] as f32, v[7] as f32),
            }
        })
        .collect()
}

fn to_f64(q: Quat) -> DQuat {
    DQuat::from_xyzw(q.x.into(), q.y.into(), q.z.into(), q.w.into()).normalize()
}

/// Angle between two orientations, degrees, in f64 with `atan2`.
fn angle_deg(a: Quat, b: Quat) -> f64 {
    let e = to_f64(a).inverse() * to_f64(b);
    2.0 * e.xyz().length().atan2(e.w.abs()).to_degrees()
}

/// BROAD's inclination error: the angle between the two "up" directions in the sensor frame.
fn inclination_deg(a: Quat, b: Quat) -> f64 {
    let e = to_f64(a) * to_f64(b).inverse();
    2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos().to_degrees()
}

/// Largest differences over the samples from `from` on: orientation, inclination, and where.
fn run_from(config: VqfConfig, from: usize) -> (f64, f64, usize) {
    let rows = rows();
    assert_eq!(rows.len(), 13_500);
    let mut filter = Vqf::new(config);
    let (mut worst, mut worst_inclination, mut at) = (0.0f64, 0.0f64, 0);
    for (i, row) in rows.iter().enumerate() {
        let q = filter.update(row.gyro, row.accel, 1.0 / 285.714);
        if i < from {
            continue;
        }
        let err = angle_deg(q, row.reference);
        if err > worst {
            (worst, at) = (err, i);
        }
        worst_inclination = worst_inclination.max(inclination_deg(q, row.reference));
    }
    (worst, worst_inclination, at)
}

/// The reference's parameters: ours, with the accelerometer step on every sample.
fn reference_config() -> VqfConfig {
    VqfConfig {
        max_correction_rate_hz: f32::MAX,
        ..VqfConfig::default()
    }
}

fn run(config: VqfConfig) -> (f64, f64, usize) {
    run_from(config, 0)
}

#[test]
fn matches_the_reference_vqf_at_every_sample() {
    let (worst, inclination, at) = run(reference_config());
    println!(
        "largest difference from VQF 2.1.2 (6D): {worst:.5}° at sample {at}; inclination {inclination:.5}°"
    );
    assert!(
        worst < 0.01,
        "largest difference {worst:.4}° at sample {at}"
    );
}

#[test]
fn a_changed_parameter_is_caught_by_the_reference() {
    // The comparison must be able to fail: each change below exceeds the tolerance above.
    for config in [
        VqfConfig {
            motion_bias_estimation: false,
            ..reference_config()
        },
        VqfConfig {
            tau_acc_s: 3.3,
            ..reference_config()
        },
    ] {
        let (worst, _, _) = run(config);
        assert!(worst > 0.01, "{config:?}: {worst}");
    }
}

#[test]
fn the_default_averaged_correction_stays_close_to_the_reference() {
    // Our default runs the accelerometer step at ≤ 50 Hz on averaged samples (every sixth
    // sample here): once the 3-s warm-up is over (both then follow the running mean of the
    // accelerometer sample by sample), the inclination barely moves.
    let (worst, inclination, at) = run_from(VqfConfig::default(), 3 * 286);
    println!(
        "default config: largest difference {worst:.4}° at sample {at}; inclination {inclination:.4}°"
    );
    assert!(inclination < 0.05, "inclination {inclination:.4}°");
}
