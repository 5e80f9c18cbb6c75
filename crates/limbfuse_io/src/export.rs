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
//! A small humanoid (`Chest` with both arms: `…UpperArm`, `…ForeArm`, `…Hand`), rest pose T-pose,
//! offsets from the calibrated bone lengths, centimetres, Y up, the character facing +Z; rotation
//! channels `Zrotation Xrotation Yrotation`. The chest carries the shoulders' midpoint and no
//! rotation (the method does not track the torso's).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use limbfuse::Side;
use limbfuse::fusion::ArmPose;
use limbfuse::glam::{EulerRot, Quat, Vec3};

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

/// Camera space to the BVH frame (Y up, the character facing +Z, its left +X).
fn to_bvh(v: Vec3) -> Vec3 {
    Vec3::new(-v.x, v.y, -v.z)
}

fn rotation_to_bvh(q: Quat) -> Quat {
    Quat::from_rotation_y(std::f32::consts::PI) * q
}

/// Rest-pose lengths of the BVH skeleton, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhBody {
    /// Shoulder to shoulder.
    pub shoulder_width_m: f32,
    /// Shoulder to elbow.
    pub upper_arm_m: f32,
    /// Elbow to wrist.
    pub forearm_m: f32,
    /// Wrist to hand.
    pub hand_m: f32,
}

impl BvhBody {
    /// The lengths of an arm pose (as the tracker calibrated them), both sides averaged.
    pub fn from_poses(left: &ArmPose, right: &ArmPose) -> BvhBody {
        let mean = |f: fn(&ArmPose) -> f32| (f(left) + f(right)) / 2.0;
        BvhBody {
            shoulder_width_m: left.shoulder.distance(right.shoulder),
            upper_arm_m: mean(|a| a.shoulder.distance(a.elbow)),
            forearm_m: mean(|a| a.elbow.distance(a.wrist)),
            hand_m: mean(|a| a.wrist.distance(a.hand)),
        }
    }
}

/// The BVH joints, in the order their channels appear in a frame.
pub const BVH_JOINTS: [&str; 7] = [
    "Chest",
    "LeftUpperArm",
    "LeftForeArm",
    "LeftHand",
    "RightUpperArm",
    "RightForeArm",
    "RightHand",
];

/// Each joint's local rotation (relative to its parent, rest T-pose = identity) and the root's
/// position in centimetres, for one frame: what a BVH frame encodes.
pub fn bvh_local_rotations(left: &ArmPose, right: &ArmPose) -> (Vec3, [Quat; 7]) {
    let root = to_bvh((left.shoulder + right.shoulder) * 0.5) * 100.0;
    // A segment's global rotation in the BVH frame, relative to its T-pose orientation there:
    // the left arm's segment frame is the BVH frame in T-pose; the right arm's is turned half a
    // turn about Y (its bone along −X).
    let global = |q: Quat, side: Side| {
        let rest = match side {
            Side::Left => Quat::IDENTITY,
            Side::Right => Quat::from_rotation_y(std::f32::consts::PI),
        };
        (rotation_to_bvh(q) * rest.inverse()).normalize()
    };
    let (lu, lf) = (
        global(left.upper_arm, Side::Left),
        global(left.forearm, Side::Left),
    );
    let (ru, rf) = (
        global(right.upper_arm, Side::Right),
        global(right.forearm, Side::Right),
    );
    let local = |parent: Quat, child: Quat| (parent.inverse() * child).normalize();
    (
        root,
        [
            Quat::IDENTITY,
            lu,
            local(lu, lf),
            Quat::IDENTITY,
            ru,
            local(ru, rf),
            Quat::IDENTITY,
        ],
    )
}

/// A quaternion as BVH's `Zrotation Xrotation Yrotation`, degrees.
pub fn zxy_degrees(q: Quat) -> [f32; 3] {
    let (z, x, y) = q.to_euler(EulerRot::ZXY);
    [z.to_degrees(), x.to_degrees(), y.to_degrees()]
}

/// Writes a BVH file: the hierarchy for `body`, then one frame per `(left, right)` pose pair.
///
/// # Errors
///
/// The file cannot be written; the message names it.
pub fn write_bvh(
    path: impl AsRef<Path>,
    body: &BvhBody,
    frame_time_s: f64,
    frames: &[(ArmPose, ArmPose)],
) -> Result<(), ExportError> {
    let cm = |m: f32| m * 100.0;
    let mut text = String::from(
        "HIERARCHY\nROOT Chest\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n",
    );
    for (name, sign) in [("Left", 1.0f32), ("Right", -1.0)] {
        let _ = write!(
            text,
            "  JOINT {name}UpperArm\n  {{\n    OFFSET {} 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT {name}ForeArm\n    {{\n      OFFSET {} 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n      JOINT {name}Hand\n      {{\n        OFFSET {} 0 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n        End Site\n        {{\n          OFFSET {} 0 0\n        }}\n      }}\n    }}\n  }}\n",
            sign * cm(body.shoulder_width_m / 2.0),
            sign * cm(body.upper_arm_m),
            sign * cm(body.forearm_m),
            sign * cm(body.hand_m),
        );
    }
    let _ = write!(
        text,
        "}}\nMOTION\nFrames: {}\nFrame Time: {frame_time_s}\n",
        frames.len()
    );
    for (left, right) in frames {
        let (root, rotations) = bvh_local_rotations(left, right);
        let mut values = vec![root.x, root.y, root.z];
        for q in rotations {
            values.extend(zxy_degrees(q));
        }
        let line: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        text += &line.join(" ");
        text.push('\n');
    }
    std::fs::write(path.as_ref(), text).map_err(|e| ExportError {
        file: path.as_ref().display().to_string(),
        message: format!("cannot write the file: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::fusion::PoseSource;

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

    #[test]
    fn t_pose_is_the_bvh_rest_pose() {
        // T-pose in camera space: the left arm's bone along camera −x (user's left), y up.
        let left_t = Quat::from_rotation_y(std::f32::consts::PI);
        let right_t = Quat::IDENTITY;
        let (l, r) = (arm(1.0, left_t, left_t), arm(-1.0, right_t, right_t));
        let (_, rotations) = bvh_local_rotations(&l, &r);
        for q in rotations {
            assert!(q.angle_between(Quat::IDENTITY) < 1e-4, "{q}");
        }
    }
}
