//! The Madgwick filter against the Python `ahrs` package's output on a real recording.
//!
//! Started from the reference's first orientation, our f32 filter stays within 0.005° of the
//! reference at every one of the 13,500 samples (measured: 0.00015°; the project's target is
//! 0.1°, and 0.05° for an f32 port). `cargo test -p limbfuse --test madgwick_reference --
//! --nocapture` prints the largest difference.

use limbfuse::glam::{DQuat, Quat, Vec3};
use limbfuse::madgwick::{Madgwick, MadgwickConfig};

struct Row {
    t: f64,
    gyro: Vec3,
    accel: Vec3,
    reference: Quat,
}

/// The angle between two orientations in degrees, computed in f64 with `atan2` so that
/// differences of a few thousandths of a degree are resolved (an f32 `acos` cannot).
fn angle_deg(a: Quat, b: Quat) -> f64 {
    let a = DQuat::from_xyzw(a.x.into(), a.y.into(), a.z.into(), a.w.into()).normalize();
    let b = DQuat::from_xyzw(b.x.into(), b.y.into(), b.z.into(), b.w.into()).normalize();
    let e = a.inverse() * b;
    2.0 * e.xyz().length().atan2(e.w.abs()).to_degrees()
}

fn rows() -> Vec<Row> {
    let text = include_str!("data/reference_filters.csv");
    text.lines()
        .skip(1)
        .map(|line| {
            let v: Vec<f64> = line
                .split(',')
                .map(|s| s.parse().expect("number"))
                .collect();
            assert_eq!(v.len(), 15, "line {line}");
            Row {
                t: v[0],
                gyro: Vec3::new(v[1] as f32, v[2] as f32, v[3] as f32),
                accel: Vec3::new(v[4] as f32, v[5] as f32, v[6] as f32),
                reference: Quat::from_xyzw(v[12] as f32, v[13] as f32, v[14] as f32, v[11] as f32)
                    .normalize(),
            }
        })
        .collect()
}

#[test]
fn matches_python_ahrs_madgwick_at_every_sample() {
    let rows = rows();
    assert_eq!(rows.len(), 13_500);
    let mut filter = Madgwick::with_orientation(MadgwickConfig { gain: 0.033 }, rows[0].reference);
    let mut worst = (0.0f64, 0usize);
    for i in 1..rows.len() {
        let dt = (rows[i].t - rows[i - 1].t) as f32;
        let q = filter.update(rows[i].gyro, rows[i].accel, dt);
        let err = angle_deg(q, rows[i].reference);
        if err > worst.0 {
            worst = (err, i);
        }
    }
    println!("largest difference: {:.5}° at sample {}", worst.0, worst.1);
    assert!(
        worst.0 < 0.005,
        "largest difference {:.4}° at sample {}",
        worst.0,
        worst.1
    );
}

#[test]
fn a_wrong_gain_is_caught_by_the_reference() {
    // The comparison must be able to fail: a 10 % gain error is visible.
    let rows = rows();
    let mut filter = Madgwick::with_orientation(MadgwickConfig { gain: 0.0363 }, rows[0].reference);
    let mut worst = 0.0f64;
    for i in 1..rows.len() {
        let dt = (rows[i].t - rows[i - 1].t) as f32;
        let q = filter.update(rows[i].gyro, rows[i].accel, dt);
        worst = worst.max(angle_deg(q, rows[i].reference));
    }
    assert!(worst > 0.1, "{worst}");
}
