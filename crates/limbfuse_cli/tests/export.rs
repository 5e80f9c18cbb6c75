//! `limbfuse replay --export`: CSV read back against truth, BVH read back by a parser written
//! from the format's description.

mod common;

use common::{limbfuse, ok, scratch};
use std::path::PathBuf;

use limbfuse::glam::{DQuat, DVec3, EulerRot, Quat};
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

/// One joint of a BVH hierarchy as the file gives it.
struct BvhJoint {
    name: String,
    parent: Option<usize>,
    offset: [f64; 3],
    channels: usize,
    end_site: Option<[f64; 3]>,
}

struct Bvh {
    joints: Vec<BvhJoint>,
    frame_time: f64,
    frames: Vec<Vec<f64>>,
}

/// A BVH reader from the format's description: HIERARCHY of nested ROOT/JOINT blocks with OFFSET
/// and CHANNELS, End Site blocks, then MOTION with Frames, Frame Time and one line of values a
/// frame.
fn parse_bvh(text: &str) -> Bvh {
    let mut tokens = text.split_whitespace().peekable();
    let mut joints: Vec<BvhJoint> = Vec::new();
    let mut frames = Vec::new();
    let mut frame_time = 0.0;
    // The open blocks: a joint's index, or None for an End Site.
    let mut open: Vec<Option<usize>> = Vec::new();
    let mut pending: Option<Option<usize>> = None;
    while let Some(token) = tokens.next() {
        match token {
            "ROOT" | "JOINT" => {
                let parent = open.iter().rev().find_map(|b| *b);
                assert_eq!(token == "ROOT", parent.is_none(), "one root, at the top");
                joints.push(BvhJoint {
                    name: tokens.next().unwrap().to_string(),
                    parent,
                    offset: [0.0; 3],
                    channels: 0,
                    end_site: None,
                });
                pending = Some(Some(joints.len() - 1));
            }
            "End" => {
                assert_eq!(tokens.next(), Some("Site"));
                pending = Some(None);
            }
            "{" => open.push(pending.take().expect("a block opens after its name")),
            "}" => {
                open.pop().expect("balanced braces");
            }
            "OFFSET" => {
                let v: Vec<f64> = (0..3)
                    .map(|_| tokens.next().unwrap().parse().unwrap())
                    .collect();
                let v = [v[0], v[1], v[2]];
                match open.last().copied().flatten() {
                    Some(joint) => joints[joint].offset = v,
                    None => {
                        let owner = open.iter().rev().find_map(|b| *b).unwrap();
                        joints[owner].end_site = Some(v);
                    }
                }
            }
            "CHANNELS" => {
                let n: usize = tokens.next().unwrap().parse().unwrap();
                let names: Vec<&str> = (0..n).map(|_| tokens.next().unwrap()).collect();
                assert_eq!(&names[n - 3..], ["Zrotation", "Xrotation", "Yrotation"]);
                if n == 6 {
                    assert_eq!(&names[..3], ["Xposition", "Yposition", "Zposition"]);
                }
                let joint = open.last().copied().flatten().unwrap();
                joints[joint].channels = n;
            }
            "MOTION" => {
                assert!(open.is_empty(), "the hierarchy is closed");
                assert_eq!(tokens.next(), Some("Frames:"));
                let count: usize = tokens.next().unwrap().parse().unwrap();
                assert_eq!(
                    (tokens.next(), tokens.next()),
                    (Some("Frame"), Some("Time:"))
                );
                frame_time = tokens.next().unwrap().parse().unwrap();
                let width: usize = joints.iter().map(|j| j.channels).sum();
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

fn length(v: [f64; 3]) -> f64 {
    DVec3::from_array(v).length()
}

/// The median by nearest rank (of an even count, the upper of the middle two).
fn median(mut values: Vec<f32>) -> f64 {
    values.sort_by(f32::total_cmp);
    let rank = ((values.len() - 1) as f64 * 0.5).round() as usize;
    f64::from(values[rank])
}

/// Each joint's head (cm) and global rotation in one frame: forward kinematics over the file's
/// own hierarchy, as a reader does it.
fn forward_kinematics(bvh: &Bvh, values: &[f64]) -> (Vec<DVec3>, Vec<DQuat>) {
    let mut heads = vec![DVec3::ZERO; bvh.joints.len()];
    let mut turns = vec![DQuat::IDENTITY; bvh.joints.len()];
    let mut at = 0;
    for (i, joint) in bvh.joints.iter().enumerate() {
        let position = (joint.channels == 6).then(|| DVec3::new(values[0], values[1], values[2]));
        at += joint.channels - 3;
        let [z, x, y] = [values[at], values[at + 1], values[at + 2]].map(f64::to_radians);
        at += 3;
        let local = DQuat::from_euler(EulerRot::ZXY, z, x, y);
        match joint.parent {
            None => {
                heads[i] = position.unwrap() + DVec3::from_array(joint.offset);
                turns[i] = local;
            }
            Some(p) => {
                heads[i] = heads[p] + turns[p] * DVec3::from_array(joint.offset);
                turns[i] = turns[p] * local;
            }
        }
    }
    (heads, turns)
}

fn joint_index(bvh: &Bvh, name: &str) -> usize {
    bvh.joints
        .iter()
        .position(|j| j.name == name)
        .unwrap_or_else(|| panic!("no joint {name}"))
}

/// The lower foot's end height of one frame, m.
fn lower_foot(bvh: &Bvh, values: &[f64]) -> f64 {
    let (heads, turns) = forward_kinematics(bvh, values);
    ["LeftFoot", "RightFoot"]
        .map(|name| {
            let i = bvh.joints.iter().position(|j| j.name == name).unwrap();
            let end = DVec3::from_array(bvh.joints[i].end_site.unwrap());
            (heads[i] + turns[i] * end).y / 100.0
        })
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn bvh_reads_back_the_whole_body_standing_on_its_ground() {
    use limbfuse::whole_body::{Bone, WholeBody};

    let session_file = simulated_session("12");
    let bvh_file = scratch("sim.bvh");
    let out = ok(&limbfuse(&[
        "replay",
        session_file.to_str().unwrap(),
        "--export",
        bvh_file.to_str().unwrap(),
        "--rate",
        "30",
    ]));
    assert!(out.contains("floor from the feet"), "{out}");
    let bvh = parse_bvh(&std::fs::read_to_string(&bvh_file).unwrap());
    let names: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
    let bones: Vec<&str> = limbfuse_io::export::BVH_JOINTS
        .iter()
        .map(|b| b.name())
        .collect();
    assert_eq!(names, bones);
    assert_eq!(names.len(), 19);
    for required in [
        "Hips",
        "Spine",
        "Chest",
        "Neck",
        "Head",
        "LeftUpperArm",
        "RightLowerArm",
        "LeftHand",
        "RightUpperLeg",
        "LeftLowerLeg",
        "RightFoot",
    ] {
        assert!(names.contains(&required), "{required}");
    }
    assert_eq!(bvh.joints[0].channels, 6);
    assert_eq!(
        bvh.joints.iter().map(|j| j.channels).sum::<usize>(),
        6 + 18 * 3
    );
    assert!((bvh.frame_time - 1.0 / 30.0).abs() < 1e-9);
    let ends: Vec<&str> = bvh
        .joints
        .iter()
        .filter(|j| j.end_site.is_some())
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(
        ends,
        ["Head", "LeftHand", "RightHand", "LeftFoot", "RightFoot"]
    );
    let parent = |name: &str| {
        let j = bvh.joints.iter().find(|j| j.name == name).unwrap();
        j.parent.map(|p| bvh.joints[p].name.as_str())
    };
    assert_eq!(parent("LeftUpperLeg"), Some("Hips"));
    assert_eq!(parent("RightShoulder"), Some("Chest"));
    assert_eq!(parent("LeftFoot"), Some("LeftLowerLeg"));

    // The same fusion, run here, gives every row: the frames, the lengths and the rotations.
    let session = read_session(&session_file).unwrap();
    let mut tracker = limbfuse::fusion::LimbTracker::new(
        limbfuse::fusion::FusionMethod::Limbfuse,
        &session.header.config,
        &session.header.devices,
    );
    let first = session.events[0].timestamp();
    let mut bodies: Vec<WholeBody> = Vec::new();
    for event in &session.events {
        while first + bodies.len() as f64 / 30.0 < event.timestamp() {
            let arms = [limbfuse::Side::Left, limbfuse::Side::Right].map(|s| tracker.arm(s));
            if arms.iter().all(Option::is_none) {
                break;
            }
            let body = WholeBody::of_tracker(&tracker).or_else(|| bodies.last().copied());
            match body {
                Some(body) => bodies.push(body),
                None => break,
            }
        }
        tracker.process(event);
    }
    // Every frame on the feet's rest as the user stood at calibration, as the file is written.
    assert!(tracker.standing_feet().is_kept(limbfuse::Side::Left));
    for body in &mut bodies {
        *body = body.with_standing_feet(tracker.standing_feet());
    }
    assert_eq!(bvh.frames.len(), bodies.len());
    assert!(bodies.len() > 300, "{} frames", bodies.len());

    // Offsets: a chain's child sits the parent's median length along the T-pose direction, and
    // each leaf's End Site its own length.
    let index = |bone: Bone| {
        bvh.joints
            .iter()
            .position(|j| j.name == bone.name())
            .unwrap()
    };
    for bone in Bone::ALL {
        let lengths: Vec<f32> = bodies
            .iter()
            .filter(|b| b.seen(bone))
            .map(|b| b.length(bone))
            .collect();
        let median_cm = median(lengths) * 100.0;
        let children: Vec<Bone> = Bone::ALL
            .into_iter()
            .filter(|c| {
                c.parent() == Some(bone) && !matches!(c, Bone::LeftUpperLeg | Bone::RightUpperLeg)
            })
            .collect();
        let offsets: Vec<[f64; 3]> = match bvh.joints[index(bone)].end_site {
            Some(end) => vec![end],
            None => children
                .iter()
                .map(|&c| bvh.joints[index(c)].offset)
                .collect(),
        };
        for offset in offsets {
            assert!(
                (length(offset) - median_cm).abs() < 1e-3,
                "{bone:?}: offset {offset:?} against a median length of {median_cm} cm"
            );
            let direction = DVec3::from_array(offset) / length(offset);
            // A foot's rest slopes as the user stood.
            let expected = bodies[0].rest_direction(bone).as_dvec3();
            if matches!(bone, Bone::LeftFoot | Bone::RightFoot) {
                let slope = expected.y.asin().to_degrees();
                assert!((-45.0..-15.0).contains(&slope), "{bone:?}: {slope}°");
            }
            assert!(direction.distance(expected) < 1e-5, "{bone:?}: {direction}");
        }
    }
    // The hips' children, the legs, hang at the hip joints: below and to either side.
    let [left_hip, right_hip] =
        [Bone::LeftUpperLeg, Bone::RightUpperLeg].map(|b| bvh.joints[index(b)].offset);
    assert!(
        left_hip[0] > 5.0 && right_hip[0] < -5.0 && left_hip[1] < 0.0,
        "{left_hip:?} {right_hip:?}"
    );

    // Rotations: each joint's against its parent's; the hips' is the body's on a level floor
    // (half a turn about y from camera space, as a user faces the camera).
    let half_turn = Quat::from_rotation_y(std::f32::consts::PI);
    for (k, (values, body)) in bvh.frames.iter().zip(&bodies).enumerate() {
        for (j, bone) in Bone::ALL.into_iter().enumerate() {
            let expected = match bone.parent() {
                None => half_turn * body.from_t_pose(bone),
                Some(p) => body.from_t_pose(p).inverse() * body.from_t_pose(bone),
            };
            let at = 3 + 3 * j;
            let [z, x, y] =
                [values[at], values[at + 1], values[at + 2]].map(|d| (d as f32).to_radians());
            let read = Quat::from_euler(EulerRot::ZXY, z, x, y);
            let dot = f64::from(read.dot(expected).abs()).min(1.0);
            assert!(
                1.0 - dot < 1e-6,
                "frame {k}, {bone:?}: {read} against {expected}"
            );
        }
        // The root moves as the hips do, mirrored into the character's frame, from the origin.
        let moved = half_turn * (body.head(Bone::Hips) - bodies[0].head(Bone::Hips)) * 100.0;
        assert!(
            (values[0] - f64::from(moved.x)).abs() < 1e-2
                && (values[2] - f64::from(moved.z)).abs() < 1e-2,
            "frame {k}: root {:?} against {moved}",
            &values[..3]
        );
    }

    // The character stands on its ground: the lower foot within 5 cm of y = 0 at every frame.
    let worst = bvh
        .frames
        .iter()
        .map(|values| lower_foot(&bvh, values))
        .fold(
            0.0f64,
            |worst, h| if h.abs() > worst.abs() { h } else { worst },
        );
    assert!(
        worst.abs() < 0.05,
        "the lower foot is {worst} m from the ground"
    );
    let hips_height = bvh.frames[0][1] / 100.0;
    assert!((0.7..1.2).contains(&hips_height), "hips {hips_height} m up");
}

/// The trunk's mean direction (hips to neck) over the BVH's first `seconds`, in the file's world.
fn trunk_up(bvh: &Bvh, seconds: f64) -> DVec3 {
    let frames = (seconds / bvh.frame_time) as usize;
    let (hips, neck) = (joint_index(bvh, "Hips"), joint_index(bvh, "Neck"));
    bvh.frames
        .iter()
        .take(frames)
        .map(|values| {
            let (heads, _) = forward_kinematics(bvh, values);
            (heads[neck] - heads[hips]).normalize()
        })
        .sum::<DVec3>()
        .normalize()
}

/// `session` seen by a camera pitched `pitch_deg` down about its own x axis (its origin where it
/// was), written to `out`; with `floor`, the camera reports the floor `floor_below_m` under it.
fn tilted_session(
    session: &limbfuse_io::session::Session,
    pitch_deg: f32,
    floor_below_m: f32,
    floor: bool,
    out: &std::path::Path,
) {
    use limbfuse::glam::Vec3;
    use limbfuse::{FloorPlane, SensorEvent};
    use limbfuse_io::session::{SessionRecord, SessionWriter};
    // A point the level camera sees at p, the pitched camera sees at turn · p.
    let turn = Quat::from_rotation_x(pitch_deg.to_radians()).inverse();
    let mut header = session.header.clone();
    // The truth records stay behind: the level camera's.
    header.has_truth = false;
    if floor {
        header = header.with_floor_plane();
    }
    let mut writer = SessionWriter::create(out, &header).unwrap();
    if floor {
        let up = turn * Vec3::Y;
        writer
            .write(&SessionRecord::Floor(FloorPlane {
                timestamp: session.events[0].timestamp(),
                plane: [up.x, up.y, up.z, floor_below_m],
            }))
            .unwrap();
    }
    for event in &session.events {
        let mut event = event.clone();
        if let SensorEvent::Skeleton(frame) = &mut event {
            for joint in frame.joints.iter_mut() {
                joint.position = turn * joint.position;
            }
        }
        writer.write(&SessionRecord::from_event(&event)).unwrap();
    }
}

#[test]
fn a_tilted_camera_with_its_floor_plane_stands_the_bvh_on_level_ground() {
    use limbfuse::JointId;

    let level = scratch("tilt-level.session");
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seed",
        "5",
        "--seconds",
        "8",
        "--out",
        level.to_str().unwrap(),
    ]));
    let session = read_session(&level).unwrap();
    // The floor under the level camera: where the feet stand (their lowest tenth).
    let mut feet: Vec<f32> = session
        .events
        .iter()
        .filter_map(|e| match e {
            limbfuse::SensorEvent::Skeleton(f) => Some(
                f.joint(JointId::FootLeft)
                    .position
                    .y
                    .min(f.joint(JointId::FootRight).position.y),
            ),
            _ => None,
        })
        .collect();
    feet.sort_by(f32::total_cmp);
    let floor_below_m = -feet[feet.len() / 10];
    let (with_plane, without_plane) = (scratch("tilt-plane.session"), scratch("tilt-none.session"));
    tilted_session(&session, 10.0, floor_below_m, true, &with_plane);
    tilted_session(&session, 10.0, floor_below_m, false, &without_plane);
    assert!(
        std::fs::read_to_string(&with_plane)
            .unwrap()
            .lines()
            .nth(1)
            .is_some_and(|l| l.starts_with("Floor(")),
        "the floor is recorded"
    );

    let export = |session: &PathBuf, name: &str| {
        let bvh_file = scratch(name);
        let out = ok(&limbfuse(&[
            "replay",
            session.to_str().unwrap(),
            "--export",
            bvh_file.to_str().unwrap(),
            "--rate",
            "30",
        ]));
        (out, parse_bvh(&std::fs::read_to_string(&bvh_file).unwrap()))
    };
    let (_, level_bvh) = export(&level, "tilt-level.bvh");
    let (plane_out, plane_bvh) = export(&with_plane, "tilt-plane.bvh");
    let (none_out, none_bvh) = export(&without_plane, "tilt-none.bvh");
    assert!(
        plane_out.contains("floor from the camera's floor plane"),
        "{plane_out}"
    );
    assert!(none_out.contains("floor from the feet"), "{none_out}");
    // Standing in the calibration pose: the trunk as upright as the level camera shows it.
    let up = trunk_up(&level_bvh, 2.5);
    let off_level = |bvh: &Bvh| trunk_up(bvh, 2.5).angle_between(up).to_degrees();
    let (with, without) = (off_level(&plane_bvh), off_level(&none_bvh));
    eprintln!(
        "camera pitched 10°: the BVH's ground {with:.2}° from level with the floor plane, \
         {without:.2}° without"
    );
    assert!(with < 1.0, "{with}° from level with the floor plane");
    assert!(
        without > 8.0,
        "{without}° without: the feet alone cannot tell the tilt"
    );
    // And the character stands on that ground.
    let worst = plane_bvh
        .frames
        .iter()
        .map(|values| lower_foot(&plane_bvh, values).abs())
        .fold(0.0, f64::max);
    eprintln!("with the floor plane, the lower foot is at most {worst:.3} m from the ground");
    assert!(worst < 0.05, "the lower foot is {worst} m from the ground");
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
