//! `eval webcam --session FILE`: a recorded session's motion seen by the rendered webcam, fused
//! with the session's own IMUs.
//!
//! The session (a DIODEM recording, say: real IMUs, an optical truth) gives the arms' truth at
//! each camera frame; the mannequin is posed with it (each segment along its bone, the body
//! carried with the right shoulder) on the frame grid, rendered, and posed by BlazePose; each of
//! the session's skeleton frames is replaced by the lifted picture of the body two frames before
//! (the webcam's latency), and its truth by the mannequin's joints at the frame. The session's
//! IMU samples stay as they were recorded. `limbfuse_kinect` is the session as recorded (its
//! camera), scored against its own truth.

use std::path::Path;

use limbfuse::fusion::FusionMethod;
use limbfuse::glam::{DQuat, DVec3};
use limbfuse::{JointId, SensorEvent, Side, SkeletonFrame};
use limbfuse_eval::session::{SessionFigures, measure};
use limbfuse_io::session::{Session, TruthRecord, read_session};
use limbfuse_sim::body::{ArmTruth, BodyState, Subject, body_state};
use limbfuse_sim::eval::PaperConditions;
use serde_json::json;

use super::WebcamEvalOptions;
use super::evaluation::{
    CAMERA_HEIGHT_M, HEIGHT, LATENCY_FRAMES, WIDTH, WebcamLifter, as_mannequin, for_a_webcam,
    pose_pictures,
};
use super::pose_cache;
use super::studio::{Shot, Studio};

/// The frame grid of the sessions this takes, Hz.
const RATE_HZ: f64 = 30.0;

/// `limbfuse eval webcam --session FILE`.
pub fn eval_webcam_session(options: &WebcamEvalOptions, path: &Path) -> Result<String, String> {
    if let Some(dir) = &options.save_frames {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--save-frames: cannot create {}: {e}", dir.display()))?;
    }
    let session = read_session(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if !session.header.has_truth || session.truth.is_empty() {
        return Err(format!(
            "{}: the session has no truth records to pose the mannequin with and score against",
            path.display()
        ));
    }
    let frames: Vec<&SkeletonFrame> = session
        .events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Skeleton(frame) => Some(&**frame),
            _ => None,
        })
        .collect();
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        return Err(format!(
            "{}: the session has no skeleton frames",
            path.display()
        ));
    };
    let (t0, grid) = (
        first.timestamp,
        grid_index(first.timestamp, last.timestamp) + 1,
    );

    let mut studio = Studio::open(
        &options.assets,
        Shot {
            width: WIDTH,
            height: HEIGHT,
            hfov_deg: options.hfov_deg,
            camera_height_m: CAMERA_HEIGHT_M,
        },
    )
    .map_err(|e| e.to_string())?;
    let proportions = studio
        .proportions()
        .ok_or("the mannequin's rig has no arms to measure")?;
    // The mannequin's body in its T-pose where the session's right shoulder starts.
    let start = &session.truth[0].arms[Side::Right as usize];
    let mut sim = PaperConditions {
        distance_m: start.shoulder[2],
        ..PaperConditions::default()
    }
    .sim_config();
    as_mannequin(&mut sim.subject, &proportions);
    let protocol = limbfuse_sim::protocol::Protocol::paper(sim.timing);
    let rest = body_state(&sim.subject, &protocol, &sim.facing, 0.0);
    let state = |t: f64| posed_like(&rest, truth_at(&session.truth, t0 + t), &sim.subject);

    let stem = path
        .file_stem()
        .map_or_else(|| "session".into(), |s| s.to_string_lossy());
    let cache = options
        .pose_cache
        .as_ref()
        .map(|dir| pose_cache::session_path(dir, &stem, options));
    let pictures = pose_cache::kept_or_posed(cache, || {
        pose_pictures(options, &mut studio, &state, grid, RATE_HZ)
    })?;

    let mut lifter = WebcamLifter::new(options, proportions.upper_arm_m + proportions.forearm_m);
    let mut webcam = session.clone();
    let mut with_pose = 0usize;
    for event in &mut webcam.events {
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        // Picture j shows the body at grid frame j − latency: frame j's picture.
        let j = grid_index(t0, frame.timestamp);
        let lifted = lifter.lift(
            pictures.get(j).and_then(|p| p.pose.as_ref()),
            frame.timestamp,
            frame.body_id,
        );
        with_pose += usize::from(lifted.is_some());
        **frame = lifted.unwrap_or_else(|| SkeletonFrame::empty(frame.timestamp, frame.body_id));
    }
    // The truth of frame j is what picture j + latency shows: the mannequin at frame j.
    for record in &mut webcam.truth {
        let Some(shown) = pictures.get(grid_index(t0, record.timestamp) + LATENCY_FRAMES) else {
            continue;
        };
        for (arm, joints) in record.arms.iter_mut().zip(&shown.joints) {
            arm.shoulder = joints.shoulder.as_dvec3().to_array();
            arm.elbow = joints.elbow.as_dvec3().to_array();
            arm.wrist = joints.wrist.as_dvec3().to_array();
        }
    }
    for_a_webcam(&mut webcam.header.config);

    let row =
        |name: &'static str, session: &Session, method| (name, measure(session, method, 0).ok());
    let rows = [
        row("webcam", &webcam, FusionMethod::KinectRaw),
        row("webcam_filtered", &webcam, FusionMethod::KinectCorrected),
        row("kalkbrenner", &webcam, FusionMethod::Kalkbrenner),
        row("limbfuse", &webcam, FusionMethod::Limbfuse),
        row("limbfuse_kinect", &session, FusionMethod::Limbfuse),
    ];
    let pose_ms = 1000.0 * pictures.iter().map(|p| p.inference_s).sum::<f64>() / grid.max(1) as f64;
    let mean = |f: &Option<SessionFigures>, wrist: bool| {
        f.as_ref().and_then(|f| {
            let stats = if wrist {
                &f.wrist_error
            } else {
                &f.elbow_error
            };
            (stats.count() > 0).then(|| stats.mean())
        })
    };
    if options.json {
        let methods: Vec<_> = rows
            .iter()
            .map(|(name, f)| {
                json!({
                    "name": name,
                    "elbow_error_m": mean(f, false),
                    "wrist_error_m": mean(f, true),
                    "frames": f.as_ref().map(|f| f.frames),
                    "camera_latency_estimate_s": f.as_ref().and_then(|f| f.camera_latency_estimate_s),
                })
            })
            .collect();
        return Ok(json!({
            "session": path.display().to_string(),
            "camera": "webcam (rendered mannequin, BlazePose)",
            "width": WIDTH,
            "height": HEIGHT,
            "hfov_deg": options.hfov_deg,
            "fps": RATE_HZ,
            "latency_s": LATENCY_FRAMES as f64 / RATE_HZ,
            "model": options.model.name(),
            "frames": frames.len(),
            "frames_with_pose": with_pose,
            "pose_ms_per_frame": pose_ms,
            "methods": methods,
        })
        .to_string());
    }
    let mut out = format!(
        "limbfuse eval webcam: {} seen by the rendered webcam, its own IMUs\n\
         rendered mannequin at {WIDTH}x{HEIGHT}, {RATE_HZ} fps, hfov {}°, latency {:.1} ms; BlazePose {}\n\
         frames {}, with a pose {with_pose}, pose {pose_ms:.1} ms a picture\n\n",
        path.display(),
        options.hfov_deg,
        1000.0 * LATENCY_FRAMES as f64 / RATE_HZ,
        options.model.name(),
        frames.len(),
    );
    out += &format!(
        "{:<18} {:>10} {:>10} {:>12}\n",
        "method", "elbow", "wrist", "latency est"
    );
    let cell =
        |v: Option<f64>| v.map_or_else(|| format!("{:>10}", "n/a"), |v| format!("{v:>10.4}"));
    for (name, f) in &rows {
        let latency = f
            .as_ref()
            .and_then(|f| f.camera_latency_estimate_s)
            .map_or_else(String::new, |s| format!("{:.1} ms", 1000.0 * s));
        out += &format!(
            "{name:<18} {} {} {latency:>12}\n",
            cell(mean(f, false)),
            cell(mean(f, true))
        );
    }
    out += "\nErrors in metres, mean over the session's scored frames, both arms. webcam: the \
            lifted pose alone; webcam_filtered: with the joint filters; kalkbrenner and limbfuse: \
            the webcam fused with the session's IMUs, scored against the mannequin's joints; \
            limbfuse_kinect: the session as recorded, against its own truth.\n";
    Ok(out)
}

/// The frame grid's index of `t`, counted from `t0`.
fn grid_index(t0: f64, t: f64) -> usize {
    ((t - t0) * RATE_HZ).round().max(0.0) as usize
}

/// The last truth record at or before `t` (the first before any).
fn truth_at(truth: &[TruthRecord], t: f64) -> &TruthRecord {
    let after = truth.partition_point(|r| r.timestamp <= t + 1e-6);
    &truth[after.saturating_sub(1)]
}

/// The mannequin's `rest` body with its arms posed as `record`'s: each segment along its bone,
/// rolled as an elbow hinge rolls it ([`hinged`]; the session has no segment orientations), the
/// whole body carried with the record's right shoulder from where it was at rest.
fn posed_like(rest: &BodyState, record: &TruthRecord, subject: &Subject) -> BodyState {
    let right = &record.arms[Side::Right as usize];
    let moved = DVec3::from_array(right.shoulder) - rest.arms[Side::Right as usize].shoulder;
    let mut state = rest.clone();
    state.t = record.timestamp;
    for joint in &mut state.joints {
        *joint += moved;
    }
    for side in [Side::Left, Side::Right] {
        let truth = &record.arms[side as usize];
        let at = |p: [f64; 3]| DVec3::from_array(p);
        let (upper_arm, forearm) = hinged(
            at(truth.elbow) - at(truth.shoulder),
            at(truth.wrist) - at(truth.elbow),
        );
        let shoulder = state.joints[JointId::shoulder(side) as usize];
        let elbow = shoulder + upper_arm * DVec3::X * subject.upper_arm_m;
        let wrist = elbow + forearm * DVec3::X * subject.forearm_m;
        let arm = ArmTruth {
            shoulder,
            elbow,
            wrist,
            hand: wrist + forearm * DVec3::X * subject.hand_m,
            upper_arm,
            forearm,
        };
        state.joints[JointId::elbow(side) as usize] = arm.elbow;
        state.joints[JointId::wrist(side) as usize] = arm.wrist;
        state.joints[JointId::hand(side) as usize] = arm.hand;
        state.arms[side as usize] = arm;
    }
    state
}

/// Both segments' rotations from their bones, rolled as an elbow hinge rolls them: each
/// segment's y axis along the hinge (the upper arm and forearm's common normal, the way a
/// T-pose's palms-down elbow bends: y up), on the side of up; with the elbow nearly straight, y
/// as near up as it goes.
fn hinged(upper: DVec3, fore: DVec3) -> (DQuat, DQuat) {
    let (Some(u), Some(f)) = (upper.try_normalize(), fore.try_normalize()) else {
        return (bone_rotation(upper), bone_rotation(fore));
    };
    let normal = u.cross(f);
    // Below 25° of flexion the hinge is left to y-up.
    if normal.length() < 0.42 {
        return (bone_rotation(upper), bone_rotation(fore));
    }
    let mut y = normal.normalize();
    if y.y < 0.0 {
        y = -y;
    }
    let frame = |x: DVec3| DQuat::from_mat3(&limbfuse::glam::DMat3::from_cols(x, y, x.cross(y)));
    (frame(u), frame(f))
}

/// A segment rotation from its bone: x along it, y as near up as it goes.
fn bone_rotation(bone: DVec3) -> DQuat {
    let rotation = limbfuse::fusion::bone_rotation(bone.as_vec3());
    rotation.as_dquat()
}
