//! Fused poses out, for spreadsheets, Python and motion-capture tools: CSV and BVH.
//!
//! # CSV
//!
//! One row per time step: `t_s, body`, then for each arm (`left`, `right`) and joint (`shoulder`,
//! `elbow`, `wrist`, `hand`) the position `…_x_m, …_y_m, …_z_m` in metres, camera space (the
//! Kinect SDK's: +z from the sensor toward the user, +y up, +x to the sensor's left); then for
//! each arm and segment (`upper_arm`, `forearm`) its rotation as a unit quaternion
//! `…_qw, …_qx, …_qy, …_qz` (segment frame to camera space: x along the bone, y the segment's up in
//! T-pose); then for each joint a confidence (0–1) and a provenance (`kinect`, `imu`, `both`,
//! `predicted`: which sensors it rests on). An arm not yet seen leaves its fields empty.
//!
//! # BVH
//!
//! The whole body ([`WholeBody`]): `ROOT Hips` (six channels: position, then rotation), `Spine`,
//! `Chest`, `Neck`, `Head`, and for each side `…Shoulder`, `…UpperArm`, `…LowerArm`, `…Hand`,
//! `…UpperLeg`, `…LowerLeg`, `…Foot` (VRM's names, [`BVH_JOINTS`]), with an `End Site` past the
//! head, hands and feet. The rest pose is a T-pose; the offsets are the session's median bone
//! lengths along the T-pose directions, centimetres. Rotation channels are
//! `Zrotation Xrotation Yrotation`, each joint's rotation against its parent's (the torso, head
//! and legs the camera's, the arms fused).
//!
//! The world is the one character tools expect ([`Stage`]): Y up with the floor at y = 0, the
//! character facing +Z (its left +X) as the user faces the camera, and the horizontal origin
//! under the first frame's hips, so the character starts at the origin standing on its ground.
//! The floor is the camera's floor plane where the source reports one, otherwise a low percentile
//! of the lower foot's height over the session ([`GroundEstimate`]). Blender imports it with
//! `bpy.ops.import_anim.bvh(filepath=…, axis_forward="-Z", axis_up="Y")` (its defaults), the
//! character then standing on Blender's ground (z = 0), facing −Y.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use limbfuse::Side;
use limbfuse::fusion::ArmPose;
use limbfuse::glam::{EulerRot, Quat, Vec3};
use limbfuse::whole_body::{Bone, WholeBody};

use crate::character::{
    Ground, GroundEstimate, GroundSource, RecentValues, RestSkeleton, SkeletonEstimate, Stage,
    is_leaf, local_rotation,
};

/// A file that could not be written (the crate's [`FileError`](crate::FileError)).
pub type ExportError = crate::FileError;

/// One time step of one body.
#[derive(Debug, Clone, Copy)]
pub struct PoseRow<'a> {
    /// Session time, s.
    pub t: f64,
    /// The body.
    pub body: u32,
    /// Left and right arm, where seen.
    pub arms: [Option<&'a ArmPose>; 2],
    /// Whether the camera was reliable (the facing gate), for the confidences.
    pub kinect_reliable: bool,
}

const SIDES: [(Side, &str); 2] = [(Side::Left, "left"), (Side::Right, "right")];
const JOINTS: [&str; 4] = ["shoulder", "elbow", "wrist", "hand"];
const SEGMENTS: [&str; 2] = ["upper_arm", "forearm"];

/// The CSV header line (without line ending).
pub fn csv_header() -> String {
    let mut columns = vec!["t_s".to_string(), "body".to_string()];
    for (_, side) in SIDES {
        for joint in JOINTS {
            for axis in ["x", "y", "z"] {
                columns.push(format!("{side}_{joint}_{axis}_m"));
            }
        }
    }
    for (_, side) in SIDES {
        for segment in SEGMENTS {
            for c in ["qw", "qx", "qy", "qz"] {
                columns.push(format!("{side}_{segment}_{c}"));
            }
        }
    }
    for (_, side) in SIDES {
        for joint in JOINTS {
            columns.push(format!("{side}_{joint}_confidence"));
            columns.push(format!("{side}_{joint}_source"));
        }
    }
    columns.join(",")
}

/// One CSV row (without line ending). Numbers in their shortest exact form.
pub fn csv_row(row: &PoseRow) -> String {
    let mut out = format!("{},{}", row.t, row.body);
    for (side, _) in SIDES {
        let arm = row.arms[side as usize];
        for joint in 0..4 {
            match arm {
                Some(a) => {
                    let p = [a.shoulder, a.elbow, a.wrist, a.hand][joint];
                    let _ = write!(out, ",{},{},{}", p.x, p.y, p.z);
                }
                None => out += ",,,",
            }
        }
    }
    for (side, _) in SIDES {
        let arm = row.arms[side as usize];
        for segment in 0..2 {
            match arm {
                Some(a) => {
                    let q = [a.upper_arm, a.forearm][segment];
                    let _ = write!(out, ",{},{},{},{}", q.w, q.x, q.y, q.z);
                }
                None => out += ",,,,",
            }
        }
    }
    for (side, _) in SIDES {
        let arm = row.arms[side as usize];
        for _ in JOINTS {
            match arm {
                Some(a) => {
                    let (provenance, confidence) = a.provenance(row.kinect_reliable, row.t);
                    let _ = write!(out, ",{confidence},{}", provenance.name());
                }
                None => out += ",,",
            }
        }
    }
    out
}

/// Writes CSV rows to a file as they come.
#[derive(Debug)]
pub struct CsvExporter {
    out: BufWriter<File>,
    path: String,
    rows: u64,
}

impl CsvExporter {
    /// Creates `path` and writes the header.
    ///
    /// # Errors
    ///
    /// The file cannot be created or written; the message names it.
    pub fn create(path: impl AsRef<Path>) -> Result<CsvExporter, ExportError> {
        let name = path.as_ref().display().to_string();
        let file = File::create(path.as_ref()).map_err(|e| ExportError {
            file: name.clone(),
            message: format!("cannot create the file: {e}"),
        })?;
        let mut exporter = CsvExporter {
            out: BufWriter::new(file),
            path: name,
            rows: 0,
        };
        exporter.line(&csv_header())?;
        Ok(exporter)
    }

    fn line(&mut self, text: &str) -> Result<(), ExportError> {
        writeln!(self.out, "{text}").map_err(|e| ExportError {
            file: self.path.clone(),
            message: format!("cannot write: {e}"),
        })
    }

    /// Appends one row.
    ///
    /// # Errors
    ///
    /// The file cannot be written.
    pub fn write(&mut self, row: &PoseRow) -> Result<(), ExportError> {
        self.line(&csv_row(row))?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes to the file.
    ///
    /// # Errors
    ///
    /// The file cannot be written.
    pub fn flush(&mut self) -> Result<(), ExportError> {
        self.out.flush().map_err(|e| ExportError {
            file: self.path.clone(),
            message: format!("cannot write: {e}"),
        })
    }
}

/// The BVH's joints, in the order the hierarchy lists them and their channels appear in a frame:
/// every [`Bone`], parents first, depth first (the order of [`Bone::ALL`]).
pub const BVH_JOINTS: [Bone; Bone::COUNT] = Bone::ALL;

/// The channels of the root (`Hips`): its position on the stage, cm, then its rotation.
pub const BVH_ROOT_CHANNELS: &str = "Xposition Yposition Zposition Zrotation Xrotation Yrotation";

/// The channels of every other joint.
pub const BVH_JOINT_CHANNELS: &str = "Zrotation Xrotation Yrotation";

/// A quaternion as BVH's `Zrotation Xrotation Yrotation`, degrees (the rotation is
/// `Rz · Rx · Ry`).
pub fn zxy_degrees(q: Quat) -> [f32; 3] {
    let (z, x, y) = q.to_euler(EulerRot::ZXY);
    [z.to_degrees(), x.to_degrees(), y.to_degrees()]
}

/// One BVH frame's values for `body`: the hips' position on `stage` in centimetres, then every
/// joint's local rotation ([`local_rotation`]) as [`zxy_degrees`], in [`BVH_JOINTS`] order.
pub fn bvh_frame(stage: &Stage, body: &WholeBody) -> Vec<f32> {
    let root = stage.point(body.head(Bone::Hips)) * 100.0;
    let mut values = Vec::with_capacity(3 + 3 * Bone::COUNT);
    values.extend(root.to_array());
    for bone in BVH_JOINTS {
        values.extend(zxy_degrees(local_rotation(stage, body, bone)));
    }
    values
}

/// The `HIERARCHY` section for `skeleton`: offsets in centimetres, the rest pose a T-pose.
pub fn bvh_hierarchy(skeleton: &RestSkeleton) -> String {
    fn joint(text: &mut String, skeleton: &RestSkeleton, bone: Bone, depth: usize) {
        let pad = "  ".repeat(depth);
        let cm = |v: Vec3| v * 100.0;
        let offset = cm(skeleton.offset(bone));
        let (keyword, channels) = match bone.parent() {
            None => ("ROOT", format!("6 {BVH_ROOT_CHANNELS}")),
            Some(_) => ("JOINT", format!("3 {BVH_JOINT_CHANNELS}")),
        };
        let _ = write!(
            text,
            "{pad}{keyword} {}\n{pad}{{\n{pad}  OFFSET {} {} {}\n{pad}  CHANNELS {channels}\n",
            bone.name(),
            offset.x,
            offset.y,
            offset.z
        );
        if is_leaf(bone) {
            let end = cm(skeleton.end(bone));
            let _ = write!(
                text,
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {} {} {}\n{pad}  }}\n",
                end.x, end.y, end.z
            );
        }
        for child in Bone::ALL.into_iter().filter(|c| c.parent() == Some(bone)) {
            joint(text, skeleton, child, depth + 1);
        }
        let _ = writeln!(text, "{pad}}}");
    }
    let mut text = String::from("HIERARCHY\n");
    joint(&mut text, skeleton, Bone::Hips, 0);
    text
}

/// A session's whole body as BVH, and what it was built on.
#[derive(Debug, Clone)]
pub struct FullBodyBvh {
    /// The file's text.
    pub text: String,
    /// Frames in it.
    pub frames: usize,
    /// The rest skeleton (the session's median bone lengths).
    pub skeleton: RestSkeleton,
    /// The stage the motion is on (the floor at y = 0, the first frame's hips over the origin).
    pub stage: Stage,
    /// Where the floor came from.
    pub ground_source: GroundSource,
}

/// A full-body BVH of `bodies` (one a frame, `frame_time_s` apart; `None` when there are none).
///
/// The skeleton's offsets are the session's median bone lengths along the T-pose directions; the
/// floor is `floor` (the camera's floor plane) where given, otherwise the feet's
/// ([`GroundEstimate`]), and the horizontal origin is under the first frame's hips, so the
/// character starts at the origin standing on its ground.
pub fn full_body_bvh(
    bodies: &[WholeBody],
    frame_time_s: f64,
    floor: Option<Ground>,
) -> Option<FullBodyBvh> {
    let first = bodies.first()?;
    let mut lengths = SkeletonEstimate::whole_session();
    let mut feet = GroundEstimate::whole_session();
    // Should the camera never have seen a foot, the bones' typical lengths still put the feet
    // somewhere: the floor is then under those.
    let mut any_feet = RecentValues::all();
    for body in bodies {
        lengths.add(body);
        feet.add(body);
        any_feet.push(
            body.tail(Bone::LeftFoot)
                .y
                .min(body.tail(Bone::RightFoot).y),
        );
    }
    let (ground, ground_source) = match floor {
        Some(plane) => (plane, GroundSource::FloorPlane),
        None => (
            feet.ground()
                .or_else(|| {
                    any_feet
                        .quantile(GroundEstimate::QUANTILE)
                        .map(Ground::level)
                })
                .unwrap_or(Ground::level(first.tail(Bone::LeftFoot).y)),
            GroundSource::Feet,
        ),
    };
    let stage = Stage::new(ground, first.head(Bone::Hips));
    let skeleton = lengths.skeleton();
    let mut text = bvh_hierarchy(&skeleton);
    let _ = write!(
        text,
        "MOTION\nFrames: {}\nFrame Time: {frame_time_s}\n",
        bodies.len()
    );
    for body in bodies {
        let line: Vec<String> = bvh_frame(&stage, body)
            .iter()
            .map(|v| v.to_string())
            .collect();
        text += &line.join(" ");
        text.push('\n');
    }
    Some(FullBodyBvh {
        text,
        frames: bodies.len(),
        skeleton,
        stage,
        ground_source,
    })
}

/// Writes [`full_body_bvh`] of `bodies` to `path`.
///
/// # Errors
///
/// There is no body to write, or the file cannot be written; the message names the file.
pub fn write_bvh(
    path: impl AsRef<Path>,
    bodies: &[WholeBody],
    frame_time_s: f64,
    floor: Option<Ground>,
) -> Result<FullBodyBvh, ExportError> {
    let bvh = full_body_bvh(bodies, frame_time_s, floor).ok_or_else(|| {
        ExportError::new(
            path.as_ref(),
            "no frame with the body in view (the camera never saw the torso)",
        )
    })?;
    std::fs::write(path.as_ref(), &bvh.text)
        .map_err(|e| ExportError::new(path.as_ref(), format!("cannot write the file: {e}")))?;
    Ok(bvh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::fusion::PoseSource;
    use limbfuse::{Joint, JointId, SkeletonFrame};

    fn arm(side: f32, upper: Quat, fore: Quat) -> ArmPose {
        let shoulder = Vec3::new(-0.19 * side, 0.45, 2.0);
        let elbow = shoulder + upper * Vec3::X * 0.3;
        let wrist = elbow + fore * Vec3::X * 0.25;
        ArmPose {
            timestamp: 1.0,
            shoulder,
            elbow,
            wrist,
            hand: wrist + fore * Vec3::X * 0.08,
            upper_arm: upper,
            forearm: fore,
            source: PoseSource::Fused,
        }
    }

    #[test]
    fn the_header_names_every_column_and_rows_match_it() {
        let header = csv_header();
        let n = header.split(',').count();
        assert_eq!(n, 2 + 2 * 4 * 3 + 2 * 2 * 4 + 2 * 4 * 2);
        let left = arm(
            1.0,
            Quat::from_rotation_y(std::f32::consts::PI),
            Quat::IDENTITY,
        );
        let row = csv_row(&PoseRow {
            t: 1.0,
            body: 1,
            arms: [Some(&left), None],
            kinect_reliable: true,
        });
        assert_eq!(row.split(',').count(), n);
        assert!(row.contains(",both"));
        assert!(header.starts_with("t_s,body,left_shoulder_x_m"));
    }

    /// Forward kinematics of a BVH frame over the file's own offsets, as a reader does it: the
    /// lower foot's end height, m.
    fn lower_foot_of_frame(skeleton: &RestSkeleton, values: &[f32]) -> f32 {
        let mut heads = [Vec3::ZERO; Bone::COUNT];
        let mut global = [Quat::IDENTITY; Bone::COUNT];
        for (k, bone) in BVH_JOINTS.into_iter().enumerate() {
            let [z, x, y] = [0, 1, 2].map(|a| values[3 + 3 * k + a].to_radians());
            let local = Quat::from_euler(EulerRot::ZXY, z, x, y);
            let i = bone as usize;
            match bone.parent() {
                None => {
                    heads[i] = Vec3::new(values[0], values[1], values[2]) / 100.0;
                    global[i] = local;
                }
                Some(p) => {
                    heads[i] = heads[p as usize] + global[p as usize] * skeleton.offset(bone);
                    global[i] = global[p as usize] * local;
                }
            }
        }
        [Bone::LeftFoot, Bone::RightFoot]
            .map(|f| (heads[f as usize] + global[f as usize] * skeleton.end(f)).y)
            .into_iter()
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn the_joints_are_listed_depth_first() {
        // The frame's channels follow the hierarchy's order; BVH_JOINTS must be that order.
        let text = bvh_hierarchy(&RestSkeleton::typical());
        let listed: Vec<&str> = text
            .lines()
            .filter_map(|l| {
                let l = l.trim();
                l.strip_prefix("ROOT ").or_else(|| l.strip_prefix("JOINT "))
            })
            .collect();
        let expected: Vec<&str> = BVH_JOINTS.iter().map(|b| b.name()).collect();
        assert_eq!(listed, expected);
        assert_eq!(text.matches("End Site").count(), 5);
    }

    #[test]
    fn the_feet_stand_on_the_ground_in_a_t_pose_and_turned() {
        let hips = Vec3::new(0.3, -0.4, 2.4);
        let t_pose = WholeBody::t_pose(hips);
        let bvh = full_body_bvh(&[t_pose], 1.0 / 30.0, None).expect("a body");
        assert_eq!(bvh.ground_source, GroundSource::Feet);
        let values = bvh_frame(&bvh.stage, &t_pose);
        // At rest: the hips over the origin at hip height, every joint unturned.
        assert!(
            values[0].abs() < 1e-3 && values[2].abs() < 1e-3,
            "{values:?}"
        );
        assert!(values[1] > 80.0, "{values:?}");
        assert!(values[3..].iter().all(|v| v.abs() < 0.05), "{values:?}");
        assert!(lower_foot_of_frame(&bvh.skeleton, &values).abs() < 1e-4);

        // The same body turned 0.7 rad about the vertical, seen by a sensor pitched down 15°
        // that reports its floor plane: still on the floor, and the hips' rotation is the turn.
        let pitch = Quat::from_rotation_x(15f32.to_radians());
        let yaw = Quat::from_rotation_y(0.7);
        let foot_y = t_pose.tail(Bone::LeftFoot).y;
        let mut frame = SkeletonFrame::empty(0.0, 1);
        let mut put = |id: JointId, p: Vec3| {
            *frame.joint_mut(id) = Joint::tracked(pitch * (hips + yaw * (p - hips)));
        };
        put(JointId::HipCenter, t_pose.head(Bone::Hips));
        put(JointId::Spine, t_pose.head(Bone::Spine));
        put(JointId::ShoulderCenter, t_pose.head(Bone::Neck));
        put(JointId::Head, t_pose.tail(Bone::Head));
        for side in [Side::Left, Side::Right] {
            let (shoulder, upper, lower, hand, upper_leg, lower_leg, foot) = match side {
                Side::Left => (
                    Bone::LeftShoulder,
                    Bone::LeftUpperArm,
                    Bone::LeftLowerArm,
                    Bone::LeftHand,
                    Bone::LeftUpperLeg,
                    Bone::LeftLowerLeg,
                    Bone::LeftFoot,
                ),
                Side::Right => (
                    Bone::RightShoulder,
                    Bone::RightUpperArm,
                    Bone::RightLowerArm,
                    Bone::RightHand,
                    Bone::RightUpperLeg,
                    Bone::RightLowerLeg,
                    Bone::RightFoot,
                ),
            };
            put(JointId::shoulder(side), t_pose.tail(shoulder));
            put(JointId::elbow(side), t_pose.tail(upper));
            put(JointId::wrist(side), t_pose.tail(lower));
            put(JointId::hand(side), t_pose.tail(hand));
            let [hip, knee, ankle, toe] = JointId::leg(side);
            put(hip, t_pose.head(upper_leg));
            put(knee, t_pose.tail(upper_leg));
            put(ankle, t_pose.tail(lower_leg));
            put(toe, t_pose.tail(foot));
        }
        let turned = WholeBody::from_parts(&frame, [None, None]).expect("torso in view");
        // The floor: `y = foot_y` before the sensor's pitch, so `(pitch · Y) · p = foot_y` after.
        let up = pitch * Vec3::Y;
        let plane = [up.x, up.y, up.z, -foot_y];
        let floor = Ground::from_floor_plane(plane).expect("a floor");
        let bvh = full_body_bvh(&[turned], 1.0 / 30.0, Some(floor)).expect("a body");
        assert_eq!(bvh.ground_source, GroundSource::FloorPlane);
        let values = bvh_frame(&bvh.stage, &turned);
        let foot = lower_foot_of_frame(&bvh.skeleton, &values);
        assert!(foot.abs() < 1e-3, "lower foot {foot} m from the floor");
        let [z, x, y] = [values[3], values[4], values[5]].map(f32::to_radians);
        let hips_turn = Quat::from_euler(EulerRot::ZXY, z, x, y);
        assert!(
            hips_turn.angle_between(yaw) < 1e-3,
            "{hips_turn} against {yaw}"
        );
    }

    #[test]
    fn no_body_is_an_error_naming_the_file() {
        let path = std::env::temp_dir().join(format!("limbfuse-empty-{}.bvh", std::process::id()));
        let error = write_bvh(&path, &[], 1.0 / 30.0, None).expect_err("nothing to write");
        assert!(error.to_string().contains("limbfuse-empty-"), "{error}");
    }
}
