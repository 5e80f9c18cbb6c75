//! A saved calibration on disk ([`limbfuse::fusion::SavedCalibration`], one per IMU set), as
//! RON, so that a restart needs no calibration pose.
//!
//! ```ron
//! (
//!     version: 1,
//!     sets: [
//!         (arms: [
//!             (side: Left, upper_arm_m: 0.30, forearm_m: 0.25, hand_m: 0.08,
//!              shoulder: Some((-0.19, 0.45, 2.0)),
//!              imus: [(device_id: 0, segment: UpperArm, sensor_to_segment: (0.0, 0.0, 0.0, 1.0),
//!                      segment_to_camera: None)]),
//!         ],
//!         // Optional: each foot as the user stood (camera space), left then right.
//!         feet: (Some((toes: (0.0, -0.53, -0.848), ankle: (0.1, -0.85, 2.1))), None)),
//!     ],
//! )
//! ```
//!
//! A file is written whole to a temporary file beside it and renamed over the old one, so a
//! crash mid-write leaves the previous calibration readable. A file that does not parse, or
//! holds a length or mounting that cannot be, is an error naming the file, the line and the
//! field ([`ConfigFileError`]); the caller keeps running on what it had.

use std::path::Path;

use limbfuse::fusion::SavedCalibration;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigFileError, error_at_nth, parse_validated, read_text};

/// The file's format version.
pub const CALIBRATION_FILE_VERSION: u32 = 1;

/// What a calibration file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    version: u32,
    /// One per IMU set, in the sets' order.
    sets: Vec<SavedCalibration>,
}

/// The first thing in `file` that cannot be: its field's dotted path, which occurrence of that
/// key it is, and why.
fn problem(file: &CalibrationFile) -> Option<(&'static str, usize, &'static str)> {
    if file.version != CALIBRATION_FILE_VERSION {
        return Some(("version", 0, "must be 1 (a file from a newer limbfuse?)"));
    }
    let (mut arm_n, mut imu_n) = (0, 0);
    for arm in file.sets.iter().flat_map(|set| &set.arms) {
        for (field, m) in [
            ("sets.arms.upper_arm_m", arm.upper_arm_m),
            ("sets.arms.forearm_m", arm.forearm_m),
            ("sets.arms.hand_m", arm.hand_m),
        ] {
            if !(m > 0.0 && m < 2.0) {
                return Some((
                    field,
                    arm_n,
                    "must be a length in metres, above 0 and below 2",
                ));
            }
        }
        for imu in &arm.imus {
            let q = imu.sensor_to_segment;
            if !(q.is_finite() && (q.length() - 1.0).abs() < 1e-3) {
                return Some((
                    "sets.arms.imus.sensor_to_segment",
                    imu_n,
                    "must be a unit quaternion (x, y, z, w)",
                ));
            }
            imu_n += 1;
        }
        arm_n += 1;
    }
    let stances = file.sets.iter().flat_map(|set| set.feet.iter().flatten());
    for (n, stance) in stances.enumerate() {
        if !stance.is_valid() {
            return Some((
                "sets.feet.toes",
                n,
                "must be a finite ankle and a unit direction to the toes",
            ));
        }
    }
    None
}

/// Parses a calibration file's text; `origin` names it in errors.
///
/// # Errors
///
/// A [`ConfigFileError`] for RON that does not parse, an unknown field, a wrong type, a version
/// other than [`CALIBRATION_FILE_VERSION`], or a length or mounting that cannot be.
pub fn parse_calibration(
    text: &str,
    origin: &str,
) -> Result<Vec<SavedCalibration>, ConfigFileError> {
    let file: CalibrationFile = parse_validated(text, origin, |_| Ok(()))?;
    match problem(&file) {
        None => Ok(file.sets),
        Some((field, n, reason)) => Err(error_at_nth(
            text,
            origin,
            field,
            n,
            field,
            reason.to_string(),
        )),
    }
}

/// Reads the calibration file at `path`: one saved calibration per IMU set.
///
/// # Errors
///
/// A [`ConfigFileError`] naming the file when it cannot be read, or as [`parse_calibration`].
pub fn load_calibration(path: impl AsRef<Path>) -> Result<Vec<SavedCalibration>, ConfigFileError> {
    let path = path.as_ref();
    parse_calibration(&read_text(path)?, &path.display().to_string())
}

/// The text of a calibration file holding `sets`.
pub fn calibration_to_ron(sets: &[SavedCalibration]) -> String {
    let file = CalibrationFile {
        version: CALIBRATION_FILE_VERSION,
        sets: sets.to_vec(),
    };
    let pretty = ron::ser::PrettyConfig::new().struct_names(false);
    // Numbers, enums and lists only: serialising into a String cannot fail.
    ron::ser::to_string_pretty(&file, pretty).unwrap_or_default()
}

/// Writes `sets` to `path`, whole: to a temporary file beside it, then renamed over it.
///
/// # Errors
///
/// The I/O error, with the path, when the file cannot be written.
pub fn save_calibration(path: impl AsRef<Path>, sets: &[SavedCalibration]) -> std::io::Result<()> {
    let path = path.as_ref();
    let mut temporary = path.as_os_str().to_owned();
    temporary.push(".tmp");
    let temporary = std::path::PathBuf::from(temporary);
    let with_path =
        |err: std::io::Error| std::io::Error::new(err.kind(), format!("{}: {err}", path.display()));
    std::fs::write(&temporary, calibration_to_ron(sets)).map_err(with_path)?;
    std::fs::rename(&temporary, path).map_err(with_path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::feet::SavedStance;
    use limbfuse::fusion::{SavedArm, SavedImu};
    use limbfuse::glam::{Quat, Vec3};
    use limbfuse::{Segment, Side};

    fn example() -> SavedCalibration {
        SavedCalibration {
            arms: vec![SavedArm {
                side: Side::Left,
                upper_arm_m: 0.3,
                forearm_m: 0.25,
                hand_m: 0.08,
                shoulder: Some(Vec3::new(-0.19, 0.45, 2.0)),
                imus: vec![SavedImu {
                    device_id: 0,
                    segment: Segment::UpperArm,
                    sensor_to_segment: Quat::from_rotation_x(1.0),
                    segment_to_camera: Some(Quat::from_rotation_z(0.5)),
                }],
            }],
            feet: [
                Some(SavedStance {
                    toes: Vec3::new(0.0, -0.53, -0.848),
                    ankle: Vec3::new(0.1, -0.85, 2.1),
                }),
                None,
            ],
        }
    }

    #[test]
    fn a_saved_calibration_round_trips_through_a_file() {
        let dir = std::env::temp_dir().join(format!("limbfuse-cal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("calibration.ron");
        save_calibration(&path, &[example(), SavedCalibration::default()]).unwrap();
        assert_eq!(
            load_calibration(&path).unwrap(),
            vec![example(), SavedCalibration::default()]
        );
        assert!(!dir.join("calibration.ron.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_module_docs_example_reads() {
        let text = "(\n    version: 1,\n    sets: [\n        (arms: [\n            (side: Left, upper_arm_m: 0.30, forearm_m: 0.25, hand_m: 0.08,\n             shoulder: Some((-0.19, 0.45, 2.0)),\n             imus: [(device_id: 0, segment: UpperArm, sensor_to_segment: (0.0, 0.0, 0.0, 1.0),\n                     segment_to_camera: None)]),\n        ],\n        feet: (Some((toes: (0.0, -0.53, -0.848), ankle: (0.1, -0.85, 2.1))), None)),\n    ],\n)";
        let sets = parse_calibration(text, "doc").unwrap();
        assert_eq!(sets[0].arms[0].imus[0].sensor_to_segment, Quat::IDENTITY);
        assert!(sets[0].feet[0].is_some() && sets[0].feet[1].is_none());
    }

    #[test]
    fn a_bad_file_is_named_with_its_line_and_field() {
        let mut text = calibration_to_ron(&[example()]);
        text = text.replace("forearm_m: 0.25", "forearm_m: -0.25");
        let err = parse_calibration(&text, "cal.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sets.arms.forearm_m"));
        let line = text
            .lines()
            .position(|l| l.contains("forearm_m"))
            .map(|i| i + 1);
        assert_eq!(err.line, line, "{err}");

        // A stance no camera measured, at its line.
        let text = calibration_to_ron(&[example()]).replace("-0.53", "-5.3");
        let err = parse_calibration(&text, "cal.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sets.feet.toes"), "{err}");
        assert!(err.line.is_some(), "{err}");

        let err = parse_calibration("(version: 2, sets: [])", "cal.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("version"));
        let err = parse_calibration("(version: 1, sets: [(arms: [(side: Middle)])])", "cal.ron")
            .unwrap_err();
        assert!(err.to_string().starts_with("cal.ron:1:"), "{err}");
        let err = load_calibration("/nonexistent/calibration.ron").unwrap_err();
        assert!(err.to_string().contains("cannot read"), "{err}");
    }
}
