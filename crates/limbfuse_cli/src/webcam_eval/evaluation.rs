//! The evaluation itself: simulate, render, pose, fuse, score.

use std::time::Instant;

use limbfuse::fusion::FusionMethod;
use limbfuse::fusion::shoulder_placement::CameraDepth;
use limbfuse::{LimbFuseConfig, SensorEvent, Side, SkeletonFrame};
use limbfuse_pose::lift::{BodyScale, CameraIntrinsics, Lifter};
use limbfuse_pose::{Mode, PoseLandmarks, PoseTracker};
use limbfuse_sim::body::{BodyState, Subject, moving_body_state};
use limbfuse_sim::eval::{
    MethodResult, PaperConditions, TrunkCondition, evaluate, left_right_swaps,
};
use limbfuse_sim::{SimSession, simulate};
use serde_json::json;

use super::WebcamEvalOptions;
use super::pose_cache::{self, PosedPicture};
use super::studio::{ArmJoints, Picture, Proportions, Shot, Studio};

/// The pictures' size, px.
pub(super) const WIDTH: u32 = 640;
pub(super) const HEIGHT: u32 = 480;
/// The camera's height above the floor, m (the plugin's default sensor height).
pub(super) const CAMERA_HEIGHT_M: f32 = 1.0;
/// The camera's latency, frames.
pub(super) const LATENCY_FRAMES: usize = 2;

/// The lifter of the webcam's pictures: the camera's intrinsics, and the body's scale from the
/// mannequin's arm length unless `--no-arm-length`.
pub(super) struct WebcamLifter {
    lifter: Lifter,
    scale: Option<BodyScale>,
}

impl WebcamLifter {
    pub(super) fn new(options: &WebcamEvalOptions, arm_length_m: f32) -> WebcamLifter {
        WebcamLifter {
            lifter: Lifter::new(CameraIntrinsics::from_horizontal_fov(
                WIDTH,
                HEIGHT,
                options.hfov_deg,
            )),
            scale: options.arm_length.then(|| BodyScale::new(arm_length_m)),
        }
    }

    /// The skeleton lifted from `pose`, stamped `timestamp` and `body_id`; `None` with no pose or
    /// no fit.
    pub(super) fn lift(
        &mut self,
        pose: Option<&PoseLandmarks>,
        timestamp: f64,
        body_id: u32,
    ) -> Option<SkeletonFrame> {
        let pose = pose?;
        let lifter = match self.scale.as_mut().and_then(|s| s.update(pose)) {
            Some(k) => self.lifter.with_body_scale(k),
            None => self.lifter,
        };
        lifter.lift(pose, body_id).map(|l| SkeletonFrame {
            timestamp,
            body_id,
            ..l.frame
        })
    }
}

/// The simulator's subject made the mannequin: its arms' lengths and its shoulders' height.
pub(super) fn as_mannequin(subject: &mut Subject, proportions: &Proportions) {
    subject.shoulder_width_m = f64::from(proportions.shoulder_width_m);
    subject.upper_arm_m = f64::from(proportions.upper_arm_m);
    subject.forearm_m = f64::from(proportions.forearm_m);
    subject.shoulder_height_m = f64::from(proportions.shoulder_height_m - CAMERA_HEIGHT_M);
}

/// `config` made a webcam's, as the repository's `assets/limbfuse_webcam.ron`: the paper's
/// depth curve is Kinect v1's bias, not a webcam's, and a webcam only guesses depth.
pub(super) fn for_a_webcam(config: &mut LimbFuseConfig) {
    config.depth.enabled = false;
    config.fusion.camera_depth = CameraDepth::Guessed;
}

/// One method's row.
struct Row {
    name: &'static str,
    result: MethodResult,
    swaps: usize,
}

/// The webcam's session: every skeleton frame of `session` replaced by the one lifted from its
/// picture (an empty frame where none was found), the truth by the mannequin's joints.
fn seen_by_webcam(
    session: &SimSession,
    frames: Vec<SkeletonFrame>,
    truth: &[[ArmJoints; 2]],
) -> SimSession {
    let mut webcam = session.clone();
    let mut frames = frames.into_iter();
    for event in &mut webcam.events {
        if let SensorEvent::Skeleton(frame) = event
            && let Some(lifted) = frames.next()
        {
            **frame = lifted;
        }
    }
    for (frame, joints) in webcam.truth.iter_mut().zip(truth) {
        for (arm, seen) in frame.arms.iter_mut().zip(joints) {
            arm.shoulder = seen.shoulder.as_dvec3();
            arm.elbow = seen.elbow.as_dvec3();
            arm.wrist = seen.wrist.as_dvec3();
        }
    }
    webcam
}

/// `session` up to `seconds`: its events and truth frames after it dropped.
fn truncated(mut session: SimSession, seconds: f64) -> SimSession {
    session.events.retain(|e| e.timestamp() <= seconds);
    session.truth.retain(|t| t.timestamp <= seconds);
    session.duration_s = session.duration_s.min(seconds);
    session
}

/// Mean distance from the simulator's elbows and wrists to the mannequin's, m.
fn mannequin_offset(session: &SimSession, truth: &[[ArmJoints; 2]]) -> (f64, f64) {
    let (mut elbow, mut wrist, mut n) = (0.0, 0.0, 0usize);
    for (frame, joints) in session.truth.iter().zip(truth) {
        for (arm, seen) in frame.arms.iter().zip(joints) {
            elbow += arm.elbow.distance(seen.elbow.as_dvec3());
            wrist += arm.wrist.distance(seen.wrist.as_dvec3());
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    (elbow / n, wrist / n)
}

/// `limbfuse eval webcam`.
pub fn eval_webcam(options: &WebcamEvalOptions) -> Result<String, String> {
    if let Some(dir) = &options.save_frames {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--save-frames: cannot create {}: {e}", dir.display()))?;
    }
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

    let conditions = PaperConditions {
        seed: options.seed,
        distance_m: options.distance_m,
        trunk_motion: if options.trunk_motion {
            TrunkCondition::Standing
        } else {
            TrunkCondition::Off
        },
        kinect_latency_s: LATENCY_FRAMES as f64 / 30.0,
        ..PaperConditions::default()
    };
    let mut sim = conditions.sim_config();
    as_mannequin(&mut sim.subject, &proportions);
    let mut session = simulate(&sim);
    if let Some(seconds) = options.seconds {
        session = truncated(session, seconds);
    }
    let state = |t: f64| {
        moving_body_state(
            &sim.subject,
            &session.protocol,
            &sim.facing,
            session.trunk.as_ref(),
            t,
        )
    };

    let rate = sim.kinect.rate_hz;
    let skeletons = session.truth.len();
    let cache = options
        .pose_cache
        .as_ref()
        .map(|dir| pose_cache::path(dir, options));
    let pictures = pose_cache::kept_or_posed(cache, || {
        pose_pictures(options, &mut studio, &state, skeletons, rate)
    })?;

    // The person's arm as a user would measure it with a tape, shoulder joint to wrist joint.
    let arm_length_m = proportions.upper_arm_m + proportions.forearm_m;
    let mut lifter = WebcamLifter::new(options, arm_length_m);
    let mut lifted = Vec::with_capacity(skeletons);
    let mut with_pose = 0usize;
    for (picture, truth) in pictures.iter().zip(&session.truth) {
        let frame = lifter.lift(picture.pose.as_ref(), truth.timestamp, truth.body_id);
        with_pose += usize::from(frame.is_some());
        lifted.push(frame.unwrap_or_else(|| SkeletonFrame::empty(truth.timestamp, truth.body_id)));
    }
    let pose_s: f64 = pictures.iter().map(|p| p.inference_s).sum();
    let shown: Vec<[ArmJoints; 2]> = pictures.iter().map(|p| p.joints).collect();
    let truth = &shown[LATENCY_FRAMES.min(shown.len())..];
    let webcam = seen_by_webcam(&session, lifted, truth);
    let (offset_elbow, offset_wrist) = mannequin_offset(&session, truth);

    let mut webcam_config = LimbFuseConfig::default();
    for_a_webcam(&mut webcam_config);
    let kinect_config = LimbFuseConfig::default();
    let row = |name, session: &SimSession, method, config: &LimbFuseConfig| Row {
        name,
        result: evaluate(session, method, config),
        swaps: left_right_swaps(session, method, config),
    };
    let rows = [
        row("webcam", &webcam, FusionMethod::KinectRaw, &webcam_config),
        row(
            "webcam_filtered",
            &webcam,
            FusionMethod::KinectCorrected,
            &webcam_config,
        ),
        row(
            "kalkbrenner",
            &webcam,
            FusionMethod::Kalkbrenner,
            &webcam_config,
        ),
        row("limbfuse", &webcam, FusionMethod::Limbfuse, &webcam_config),
        row(
            "limbfuse_kinect",
            &session,
            FusionMethod::Limbfuse,
            &kinect_config,
        ),
    ];
    let pose_ms = 1000.0 * pose_s / skeletons.max(1) as f64;
    if options.json {
        let methods: Vec<_> = rows
            .iter()
            .map(|r| {
                json!({
                    "name": r.name,
                    "elbow_error_m": r.result.total.map(|a| a.elbow.mean_m),
                    "wrist_error_m": r.result.total.map(|a| a.wrist.mean_m),
                    "elbow_std_m": r.result.total.map(|a| a.elbow.std_m),
                    "wrist_std_m": r.result.total.map(|a| a.wrist.std_m),
                    "frames": r.result.frames,
                    "left_right_swaps": r.swaps,
                    "arms": {
                        "left": arm_errors(&r.result, Side::Left),
                        "right": arm_errors(&r.result, Side::Right),
                    },
                })
            })
            .collect();
        return Ok(json!({
            "protocol": "paper",
            "camera": "webcam (rendered mannequin, BlazePose)",
            "seed": options.seed,
            "seconds": session.duration_s,
            "distance_m": options.distance_m,
            "trunk_motion": conditions.trunk_motion.name(),
            "width": WIDTH,
            "height": HEIGHT,
            "hfov_deg": options.hfov_deg,
            "fps": rate,
            "latency_s": conditions.kinect_latency_s,
            "model": options.model.name(),
            "arm_length_m": options.arm_length.then_some(arm_length_m),
            "frames": skeletons,
            "frames_with_pose": with_pose,
            "pose_ms_per_frame": pose_ms,
            "mannequin_vs_sim_m": {"elbow": offset_elbow, "wrist": offset_wrist},
            "methods": methods,
        })
        .to_string());
    }
    let mut out = format!(
        "limbfuse eval webcam: simulated protocol, seed {}, {:.1} s, distance {:.2} m, {}\n\
         rendered mannequin at {WIDTH}x{HEIGHT}, {rate} fps, hfov {}°, latency {:.1} ms; BlazePose {}\n\
         frames {skeletons}, with a pose {with_pose} ({:.1}%), pose {pose_ms:.1} ms a frame\n\
         mannequin's joints from the simulator's: elbow {offset_elbow:.4} m, wrist {offset_wrist:.4} m\n\n",
        options.seed,
        session.duration_s,
        options.distance_m,
        if options.trunk_motion {
            "trunk moving (standing)"
        } else {
            "trunk still"
        },
        options.hfov_deg,
        conditions.kinect_latency_s * 1000.0,
        options.model.name(),
        100.0 * with_pose as f64 / skeletons.max(1) as f64,
    );
    out += &format!(
        "{:<18} {:>10} {:>10} {:>8} {:>7}\n",
        "method", "elbow", "wrist", "frames", "swaps"
    );
    let cell =
        |v: Option<f64>| v.map_or_else(|| format!("{:>10}", "n/a"), |v| format!("{v:>10.4}"));
    for r in &rows {
        out += &format!(
            "{:<18} {} {} {:>8} {:>7}\n",
            r.name,
            cell(r.result.total.map(|a| a.elbow.mean_m)),
            cell(r.result.total.map(|a| a.wrist.mean_m)),
            r.result.frames,
            r.swaps
        );
    }
    out += "\nErrors in metres, mean over the frames of the 20 sequences, both arms. webcam: the \
            lifted pose alone; webcam_filtered: with the joint filters; kalkbrenner and limbfuse: \
            the webcam fused with four IMUs; limbfuse_kinect: the same motion through the \
            simulated Kinect. swaps: frames with the arms the wrong way round.\n";
    Ok(out)
}

/// Every picture of the session rendered and posed: picture `i` shows the body at
/// `(i − latency) / rate`, and is skeleton frame `i`'s picture; the `skeletons` pictures that
/// have a skeleton frame are posed, in order, and the last `LATENCY_FRAMES` only rendered.
pub(super) fn pose_pictures(
    options: &WebcamEvalOptions,
    studio: &mut Studio,
    state: &dyn Fn(f64) -> BodyState,
    skeletons: usize,
    rate: f64,
) -> Result<Vec<PosedPicture>, String> {
    let mut tracker = PoseTracker::load(&options.model_dir, options.model, Mode::Video)
        .map_err(|e| e.to_string())?;
    let count = skeletons + LATENCY_FRAMES;
    let shown_at = |i: usize| (i as f64 - LATENCY_FRAMES as f64) / rate;
    let mut posed = Vec::with_capacity(count);
    let started = Instant::now();
    let mut see = |picture: Picture| -> Result<(), String> {
        let (pose, inference_s) = if picture.index < skeletons {
            let inference = Instant::now();
            let pose = tracker
                .update(&picture.frame, shown_at(picture.index))
                .map_err(|e| e.to_string())?
                .pose;
            (pose, inference.elapsed().as_secs_f64())
        } else {
            (None, 0.0)
        };
        posed.push(PosedPicture {
            joints: picture.joints,
            pose,
            inference_s,
        });
        Ok(())
    };
    for i in 0..count {
        let save = options
            .save_frames
            .as_ref()
            .map(|dir| dir.join(format!("frame_{i:05}.png")));
        for picture in studio
            .shoot(&state(shown_at(i)), save)
            .map_err(|e| e.to_string())?
        {
            see(picture)?;
        }
        if !options.json && i > 0 && i % 300 == 0 {
            eprintln!(
                "eval webcam: {i} of {count} pictures ({:.0} s)",
                started.elapsed().as_secs_f64()
            );
        }
    }
    for picture in studio.develop().map_err(|e| e.to_string())? {
        see(picture)?;
    }
    Ok(posed)
}

fn arm_errors(result: &MethodResult, side: Side) -> serde_json::Value {
    result.arm(side).map_or(
        serde_json::Value::Null,
        |a| json!({"elbow_error_m": a.elbow.mean_m, "wrist_error_m": a.wrist.mean_m}),
    )
}
