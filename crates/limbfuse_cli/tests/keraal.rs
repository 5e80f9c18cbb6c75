//! `limbfuse eval keraal` on a synthetic KERAAL pair whose answer is known: the Vicon file is the
//! Kinect skeleton moved by a rigid transform (and into millimetres), with each arm target turning
//! with its segment. Raw Kinect must then score zero direction error; noise added to the Kinect
//! joints must show, and a joint filter must reduce the frame-to-frame noise.

mod common;

use common::{limbfuse, ok, scratch};
use limbfuse::glam::{DQuat, DVec3};

/// Kinect v2 joint rows: 25 × (x y z qx qy qz qw). Arms swing; `noise` adds a deterministic
/// pseudo-random offset to every joint of every frame.
fn write_pair(name: &str, noise_m: f64) -> std::path::PathBuf {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let to_vicon = DQuat::from_rotation_z(0.7) * DQuat::from_rotation_x(-1.2);
    let offset = DVec3::new(1.5, -0.4, 0.9);
    let (mut kinect, mut vicon) = (String::new(), String::new());
    let mut seed = 12345u64;
    let mut random = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for i in 0..300 {
        let t = i as f64 / 30.0;
        let mut joints = [DVec3::ZERO; 25];
        joints[0] = DVec3::new(0.0, 0.0, 2.0); // spine base
        joints[1] = DVec3::new(0.0, 0.25, 2.0);
        joints[2] = DVec3::new(0.0, 0.5, 2.0);
        joints[3] = DVec3::new(0.0, 0.65, 2.0); // head
        joints[20] = DVec3::new(0.0, 0.45, 2.0); // spine shoulder
        // Upper arms and forearms turn with the time; each segment's rotation is also its target's.
        let mut segment_rotations = [DQuat::IDENTITY; 4]; // right fore, left fore, right upper, left upper
        for (side, sign) in [(0usize, 1.0f64), (1, -1.0)] {
            let shoulder = DVec3::new(-0.18 * sign, 0.45, 2.0);
            let upper = DQuat::from_rotation_z(sign * (0.3 + 1.2 * (0.8 * t).sin().abs()));
            let fore = upper * DQuat::from_rotation_x(0.2 + 0.9 * (1.1 * t).sin().abs());
            let elbow = shoulder + upper * DVec3::new(0.0, -0.3, 0.0);
            let wrist = elbow + fore * DVec3::new(0.0, -0.25, 0.0);
            let hand = wrist + fore * DVec3::new(0.0, -0.08, 0.0);
            // Kinect v2: left arm 4..7, right arm 8..11 ("sign" 1 = right).
            let base = if side == 0 { 8 } else { 4 };
            joints[base..base + 4].copy_from_slice(&[shoulder, elbow, wrist, hand]);
            segment_rotations[side] = fore;
            segment_rotations[2 + side] = upper;
        }
        for j in [12, 13, 14, 15, 16, 17, 18, 19, 21, 22, 23, 24] {
            joints[j] = joints[0] + DVec3::new(0.1, -0.5, 0.0);
        }
        let seen: Vec<DVec3> = joints
            .iter()
            .map(|p| *p + DVec3::new(random(), random(), random()) * noise_m)
            .collect();
        for p in &seen {
            kinect += &format!("{} {} {} 0 0 0 1 ", p.x, p.y, p.z);
        }
        kinect += "\n";
        // Vicon: targets 0-3 on the arm segments, 4 chest, 7/8 shoulders, 9/10 hands, 13 hip,
        // 14 head; the rest anywhere.
        let mut targets = vec![(joints[0], DQuat::IDENTITY); 17];
        for (k, rotation) in segment_rotations.iter().enumerate() {
            let at = match k {
                0 => joints[10],
                1 => joints[6],
                2 => joints[9],
                _ => joints[5],
            };
            targets[k] = (at, *rotation);
        }
        targets[4] = (joints[20], DQuat::IDENTITY);
        targets[7] = (joints[8], DQuat::IDENTITY);
        targets[8] = (joints[4], DQuat::IDENTITY);
        targets[9] = (joints[11], DQuat::IDENTITY);
        targets[10] = (joints[7], DQuat::IDENTITY);
        targets[13] = (joints[0], DQuat::IDENTITY);
        targets[14] = (joints[3], DQuat::IDENTITY);
        for (p, q) in targets {
            let p = (to_vicon * p + offset) * 1000.0;
            let q = to_vicon * q;
            vicon += &format!("{} {} {} {} {} {} {} ", p.x, p.y, p.z, q.x, q.y, q.z, q.w);
        }
        vicon += "\n";
    }
    std::fs::write(dir.join("G9-Kinect-TST-P1T1-Unknown-C-0.txt"), kinect).unwrap();
    std::fs::write(dir.join("G9-Vicon-TST-P1T1-Unknown-C-0.txt"), vicon).unwrap();
    dir
}

fn scores(dir: &std::path::Path) -> serde_json::Value {
    let out = ok(&limbfuse(&[
        "eval",
        "keraal",
        "--data",
        dir.to_str().unwrap(),
        "--json",
    ]));
    serde_json::from_str(&out).unwrap()
}

#[test]
fn an_exact_pair_scores_zero_error() {
    let v = scores(&write_pair("keraal-exact", 0.0));
    let exercise = &v["exercises"][0];
    assert_eq!(exercise["exercise"], "G9-TST-P1T1");
    assert!(
        exercise["fit_residual_m"].as_f64().unwrap() < 1e-5,
        "{exercise}"
    );
    let raw = v["mean"]["raw"]["error_mean_deg"].as_f64().unwrap();
    assert!(raw < 0.01, "raw error {raw}°");
}

#[test]
fn noise_shows_and_a_filter_reduces_it() {
    let v = scores(&write_pair("keraal-noisy", 0.02));
    let raw = &v["mean"]["raw"];
    assert!(raw["error_mean_deg"].as_f64().unwrap() > 1.0, "{raw}");
    let one_euro = v["mean"]["one_euro"]["noise_deg"].as_f64().unwrap();
    assert!(one_euro < 0.8 * raw["noise_deg"].as_f64().unwrap(), "{v}");
}

#[test]
fn a_folder_without_pairs_fails_naming_it() {
    let dir = scratch("keraal-empty");
    std::fs::create_dir_all(&dir).unwrap();
    let out = limbfuse(&["eval", "keraal", "--data", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("keraal-empty") && err.contains("no KERAAL pairs"),
        "{err}"
    );
}
