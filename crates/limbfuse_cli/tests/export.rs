//! `limbfuse replay --export`: CSV read back against truth, BVH read back by a parser written
//! from the format's description.

mod common;

use common::{limbfuse, ok, scratch};
use std::path::PathBuf;

use limbfuse::glam::{DVec3, EulerRot, Quat};
use limbfuse_io::session::read_session;
use limbfuse_io::table::parse_columns;

fn simulated_session(seconds: &str) -> PathBuf {
    let file = scratch(&format!("sim-{seconds}.session"));
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seed",
        "4",
        "--seconds",
        seconds,
        "--out",
        file.to_str().unwrap(),
    ]));
    file
}

#[test]
fn csv_read_back_gives_the_errors_eval_session_reports() {
    let session_file = simulated_session("40");
    let csv = scratch("sim.csv");
    ok(&limbfuse(&[
        "replay",
        session_file.to_str().unwrap(),
        "--export",
        csv.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.contains("left_wrist_x_m")
            && header.contains("right_forearm_qw")
            && header.contains("left_hand_source")
    );

    let columns = [
        "t_s",
        "left_elbow_x_m",
        "left_elbow_y_m",
        "left_elbow_z_m",
        "left_wrist_x_m",
        "left_wrist_y_m",
        "left_wrist_z_m",
        "right_elbow_x_m",
        "right_elbow_y_m",
        "right_elbow_z_m",
        "right_wrist_x_m",
        "right_wrist_y_m",
        "right_wrist_z_m",
    ];
    let table = parse_columns(&text, "sim.csv", &columns).unwrap();
    let session = read_session(&session_file).unwrap();
    let skip = session.header.config.fusion.calibration_s + 0.5;
    let (mut elbow, mut wrist, mut n) = (0.0, 0.0, 0.0);
    for row in 0..table.rows() {
        let t = table.values[0][row];
        let Some(truth) = session.truth.iter().find(|tr| tr.timestamp == t) else {
            continue;
        };
        if t < skip || truth.sequence.is_none() {
            continue;
        }
        for side in 0..2 {
            let at = |c: usize| {
                DVec3::new(
                    table.values[c][row],
                    table.values[c + 1][row],
                    table.values[c + 2][row],
                )
            };
            elbow += at(1 + 6 * side).distance(DVec3::from_array(truth.arms[side].elbow));
            wrist += at(4 + 6 * side).distance(DVec3::from_array(truth.arms[side].wrist));
            n += 1.0;
        }
    }
    let report: serde_json::Value = serde_json::from_str(&ok(&limbfuse(&[
        "eval",
        "session",
        session_file.to_str().unwrap(),
        "--method",
        "limbfuse",
        "--json",
    ])))
    .unwrap();
    let method = &report["methods"][0];
    assert!((elbow / n - method["elbow_error_m"].as_f64().unwrap()).abs() < 1e-6);
    assert!((wrist / n - method["wrist_error_m"].as_f64().unwrap()).abs() < 1e-6);

    // At a fixed rate instead of every Kinect frame.
    let at_rate = scratch("rate.csv");
    ok(&limbfuse(&[
        "replay",
        session_file.to_str().unwrap(),
        "--export",
        at_rate.to_str().unwrap(),
        "--rate",
        "10",
    ]));
    let rows = std::fs::read_to_string(&at_rate).unwrap().lines().count() - 1;
    assert!(
        (395..=401).contains(&rows),
        "{rows} rows at 10 Hz over 40 s"
    );
}

struct Bvh {
    joints: Vec<(String, [f64; 3], usize)>,
    frame_time: f64,
    frames: Vec<Vec<f64>>,
}

/// A BVH reader from the format's description: HIERARCHY of ROOT/JOINT blocks with OFFSET and
/// CHANNELS, End Site blocks, then MOTION with Frames, Frame Time and one line of values a frame.
fn parse_bvh(text: &str) -> Bvh {
    let mut tokens = text.split_whitespace().peekable();
    let mut joints = Vec::new();
    let mut frames = Vec::new();
    let mut frame_time = 0.0;
    let mut end_site = false;
    while let Some(token) = tokens.next() {
        match token {
            "ROOT" | "JOINT" => joints.push((tokens.next().unwrap().to_string(), [0.0; 3], 0)),
            "End" => {
                assert_eq!(tokens.next(), Some("Site"));
                end_site = true;
            }
            "OFFSET" => {
                let v: Vec<f64> = (0..3)
                    .map(|_| tokens.next().unwrap().parse().unwrap())
                    .collect();
                if end_site {
                    end_site = false;
                } else {
                    joints.last_mut().unwrap().1 = [v[0], v[1], v[2]];
                }
            }
            "CHANNELS" => {
                let n: usize = tokens.next().unwrap().parse().unwrap();
                let names: Vec<&str> = (0..n).map(|_| tokens.next().unwrap()).collect();
                assert_eq!(&names[n - 3..], ["Zrotation", "Xrotation", "Yrotation"]);
                joints.last_mut().unwrap().2 = n;
            }
            "MOTION" => {
                assert_eq!(tokens.next(), Some("Frames:"));
                let count: usize = tokens.next().unwrap().parse().unwrap();
                assert_eq!(
                    (tokens.next(), tokens.next()),
                    (Some("Frame"), Some("Time:"))
                );
                frame_time = tokens.next().unwrap().parse().unwrap();
                let width: usize = joints.iter().map(|j| j.2).sum();
                for _ in 0..count {
                    frames.push(
                        (0..width)
                            .map(|_| tokens.next().unwrap().parse().unwrap())
                            .collect(),
                    );
                }
                assert!(tokens.next().is_none(), "nothing after the frames");
            }
            _ => {}
        }
    }
    Bvh {
        joints,
        frame_time,
        frames,
    }
}

#[test]
fn bvh_reads_back_the_same_rotations() {
    let session_file = simulated_session("12");
    let bvh_file = scratch("sim.bvh");
    ok(&limbfuse(&[
        "replay",
        session_file.to_str().unwrap(),
        "--export",
        bvh_file.to_str().unwrap(),
        "--rate",
        "30",
    ]));
    let bvh = parse_bvh(&std::fs::read_to_string(&bvh_file).unwrap());
    let names: Vec<&str> = bvh.joints.iter().map(|j| j.0.as_str()).collect();
    assert_eq!(names, limbfuse_io::export::BVH_JOINTS);
    assert!((bvh.frame_time - 1.0 / 30.0).abs() < 1e-9);
    // Rest offsets from the calibrated bone lengths, centimetres, left arm along +X.
    assert!(
        bvh.joints[2].1[0] > 25.0 && bvh.joints[2].1[0] < 35.0,
        "{:?}",
        bvh.joints[2]
    );
    assert!(bvh.joints[5].1[0] < -25.0);

    // The same fusion, run here, gives the rotations the file holds.
    let session = read_session(&session_file).unwrap();
    let mut tracker = limbfuse::fusion::LimbTracker::new(
        limbfuse::fusion::FusionMethod::Limbfuse,
        &session.header.config,
        &session.header.devices,
    );
    let first = session.events[0].timestamp();
    let mut frame = 0;
    for event in &session.events {
        while frame < bvh.frames.len() && first + frame as f64 / 30.0 < event.timestamp() {
            let (l, r) = (
                tracker.arm(limbfuse::Side::Left),
                tracker.arm(limbfuse::Side::Right),
            );
            if let (Some(l), Some(r)) = (l, r) {
                let (root, rotations) = limbfuse_io::export::bvh_local_rotations(&l, &r);
                let values = &bvh.frames[frame];
                assert!((values[0] - f64::from(root.x)).abs() < 1e-3);
                let mut at = 3;
                for expected in rotations {
                    let [z, x, y] = [values[at], values[at + 1], values[at + 2]]
                        .map(|d| (d as f32).to_radians());
                    let read = Quat::from_euler(EulerRot::ZXY, z, x, y);
                    let dot = f64::from(read.dot(expected).abs()).min(1.0);
                    assert!(
                        1.0 - dot < 1e-4,
                        "frame {frame} at {at}: {read} vs {expected}"
                    );
                    at += 3;
                }
                frame += 1;
            } else {
                break;
            }
        }
        tracker.process(event);
    }
    assert!(frame > 300, "{frame} frames compared");
}

#[test]
fn bad_export_paths_fail_clearly() {
    let session_file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
    );
    let out = limbfuse(&["replay", session_file, "--export", "/no/such/dir/out.csv"]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("/no/such/dir/out.csv")
    );
    let out = limbfuse(&["replay", session_file, "--export", "/tmp/out.xlsx"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains(".csv or .bvh"));
    let out = limbfuse(&[
        "replay",
        session_file,
        "--export",
        "/tmp/out.csv",
        "--rate",
        "0",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rate"));
}
