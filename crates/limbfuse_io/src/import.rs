//! Importers from public datasets into session files, so their recordings replay through fusion.
//!
//! | dataset | what | becomes |
//! | --- | --- | --- |
//! | UTD-MHAD (Chen, Jafari, Kehtarnavaz, ICIP 2015) | Kinect v1 skeleton (20 joints) + a wrist IMU (g, °/s, 50 Hz) | skeleton frames + IMU samples of device 3 (right forearm) |
//! | KERAAL (Nguyen et al.) | Kinect v2 (25 joints, ~30 Hz) + Vicon (17 targets, ~60 Hz) | v2 joints mapped onto v1's 20 + `Mocap` records |
//! | BROAD (Laidig et al., Data 2021) | one IMU (rad/s, m/s²) + optical reference orientation | IMU samples of device 0 + `Orientation` records |
//!
//! The formats are those of the project's `shared/data/README.md`; every error names the file
//! and line.

use std::path::Path;

use limbfuse::glam::Vec3;
use limbfuse::{
    ImuPlacement, ImuSample, Joint, JointId, LimbFuseConfig, STANDARD_GRAVITY, Segment, Side,
    SkeletonFrame, TrackingState,
};

use crate::session::{MocapRecord, OrientationRecord, SessionHeader, SessionRecord};
use crate::table::{TableError, parse_columns};

/// An imported recording: a header and its records in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The header to write.
    pub header: SessionHeader,
    /// The records, sorted by timestamp.
    pub records: Vec<SessionRecord>,
}

fn read(path: &Path) -> Result<String, TableError> {
    std::fs::read_to_string(path).map_err(|e| TableError {
        file: path.display().to_string(),
        line: None,
        column: None,
        message: format!("cannot read the file: {e}"),
    })
}

/// A joint from a dataset without tracking states: at the origin means not seen (Kinect's way).
fn dataset_joint(position: Vec3) -> Joint {
    Joint {
        position,
        state: if position == Vec3::ZERO {
            TrackingState::NotTracked
        } else {
            TrackingState::Tracked
        },
    }
}

fn sort(records: &mut [SessionRecord]) {
    let t = |r: &SessionRecord| match r {
        SessionRecord::Skeleton(f) => f.timestamp,
        SessionRecord::Imu(s) => s.timestamp,
        SessionRecord::Truth(t) => t.timestamp,
        SessionRecord::Mocap(m) => m.timestamp,
        SessionRecord::Orientation(o) => o.timestamp,
        SessionRecord::DeviceOrientation(o) => o.timestamp,
        SessionRecord::Floor(f) => f.timestamp,
    };
    records.sort_by(|a, b| t(a).total_cmp(&t(b)));
}

/// UTD-MHAD's joint order: head, shoulder centre, spine, hip centre, then as the SDK.
const UTD_JOINTS: [&str; 20] = [
    "head",
    "shoulder_center",
    "spine",
    "hip_center",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "left_hand",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "right_hand",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_foot",
];

fn utd_joint(name: &str) -> JointId {
    match name {
        "head" => JointId::Head,
        "shoulder_center" => JointId::ShoulderCenter,
        "spine" => JointId::Spine,
        "hip_center" => JointId::HipCenter,
        "left_shoulder" => JointId::ShoulderLeft,
        "left_elbow" => JointId::ElbowLeft,
        "left_wrist" => JointId::WristLeft,
        "left_hand" => JointId::HandLeft,
        "right_shoulder" => JointId::ShoulderRight,
        "right_elbow" => JointId::ElbowRight,
        "right_wrist" => JointId::WristRight,
        "right_hand" => JointId::HandRight,
        "left_hip" => JointId::HipLeft,
        "left_knee" => JointId::KneeLeft,
        "left_ankle" => JointId::AnkleLeft,
        "left_foot" => JointId::FootLeft,
        "right_hip" => JointId::HipRight,
        "right_knee" => JointId::KneeRight,
        "right_ankle" => JointId::AnkleRight,
        _ => JointId::FootRight,
    }
}

/// UTD-MHAD: a `*_skeleton.csv` and its `*_inertial.csv`.
///
/// The skeleton carries no tracking states (every joint is taken as `Tracked`) and no timestamps
/// of its own (`t_est_s` assumes it spans the IMU's interval). The IMU is worn on the right wrist:
/// device 3, the right forearm.
///
/// # Errors
///
/// A file that cannot be read, a missing column, or a value that is not a number: named by file,
/// line and column.
pub fn utd_mhad(skeleton: &Path, inertial: &Path) -> Result<Imported, TableError> {
    let mut names = vec!["t_est_s".to_string()];
    for joint in UTD_JOINTS {
        for axis in ["x", "y", "z"] {
            names.push(format!("{joint}_{axis}_m"));
        }
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let sk = parse_columns(&read(skeleton)?, &skeleton.display().to_string(), &refs)?;
    let imu_cols = [
        "t_s",
        "acc_x_g",
        "acc_y_g",
        "acc_z_g",
        "gyr_x_dps",
        "gyr_y_dps",
        "gyr_z_dps",
    ];
    let imu = parse_columns(&read(inertial)?, &inertial.display().to_string(), &imu_cols)?;

    let mut records = Vec::new();
    for row in 0..sk.rows() {
        let mut frame = SkeletonFrame::empty(sk.values[0][row], 1);
        for (k, joint) in UTD_JOINTS.iter().enumerate() {
            let p = Vec3::new(
                sk.values[1 + 3 * k][row] as f32,
                sk.values[2 + 3 * k][row] as f32,
                sk.values[3 + 3 * k][row] as f32,
            );
            *frame.joint_mut(utd_joint(joint)) = dataset_joint(p);
        }
        records.push(SessionRecord::Skeleton(frame));
    }
    let v = |c: usize, r: usize| imu.values[c][r] as f32;
    for row in 0..imu.rows() {
        records.push(SessionRecord::Imu(ImuSample {
            timestamp: imu.values[0][row],
            device_id: 3,
            accel: Vec3::new(v(1, row), v(2, row), v(3, row)) * STANDARD_GRAVITY,
            gyro: Vec3::new(v(4, row), v(5, row), v(6, row)) * 1f32.to_radians(),
            temperature_c: None,
        }));
    }
    sort(&mut records);
    let mut header = SessionHeader::new(
        format!("UTD-MHAD {}", skeleton.display()),
        vec![ImuPlacement {
            device_id: 3,
            side: Side::Right,
            segment: Segment::Forearm,
        }],
        LimbFuseConfig::default(),
    );
    header.notes =
        "UTD-MHAD: C. Chen, R. Jafari, N. Kehtarnavaz, ICIP 2015. Research use with citation; \
                    do not redistribute."
            .into();
    Ok(Imported { header, records })
}

/// KERAAL's Kinect v2 joints that become Kinect v1's, in v1 SDK order.
const KERAAL_TO_V1: [usize; 20] = [
    0,  // SpineBase -> HipCenter
    1,  // SpineMid -> Spine
    20, // SpineShoulder -> ShoulderCenter
    3,  // Head
    4, 5, 6, 7, // left shoulder, elbow, wrist, hand
    8, 9, 10, 11, // right
    12, 13, 14, 15, // left hip, knee, ankle, foot
    16, 17, 18, 19, // right
];

/// KERAAL's Vicon target names, in file order.
pub const KERAAL_VICON_TARGETS: [&str; 17] = [
    "right forearm",
    "left forearm",
    "right arm",
    "left arm",
    "chest",
    "right thigh",
    "left thigh",
    "right shoulder",
    "left shoulder",
    "right hand",
    "left hand",
    "right foot",
    "left foot",
    "hips",
    "head",
    "right tibia",
    "left tibia",
];

fn whitespace_rows(text: &str, origin: &str, width: usize) -> Result<Vec<Vec<f64>>, TableError> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let values: Result<Vec<f64>, TableError> = line
            .split_whitespace()
            .enumerate()
            .map(|(k, f)| {
                f.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| TableError {
                        file: origin.to_string(),
                        line: Some(i + 1),
                        column: Some(format!("value {}", k + 1)),
                        message: format!("`{f}` is not a number"),
                    })
            })
            .collect();
        let values = values?;
        if values.len() != width {
            return Err(TableError {
                file: origin.to_string(),
                line: Some(i + 1),
                column: None,
                message: format!("{} values, expected {width}", values.len()),
            });
        }
        rows.push(values);
    }
    Ok(rows)
}

/// KERAAL: a Kinect file, and optionally its Vicon file (both span the same movement; neither has
/// timestamps). Kinect frames are placed at 30 Hz; Vicon frames spread over the same interval.
///
/// # Errors
///
/// A file that cannot be read, a row with the wrong number of values, or a value that is not a
/// number: named by file and line.
pub fn keraal(kinect: &Path, vicon: Option<&Path>) -> Result<Imported, TableError> {
    let rows = whitespace_rows(&read(kinect)?, &kinect.display().to_string(), 25 * 7)?;
    let duration = rows.len() as f64 / 30.0;
    let mut records = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let mut frame = SkeletonFrame::empty(i as f64 / 30.0, 1);
        for (v1, &v2) in KERAAL_TO_V1.iter().enumerate() {
            let p = Vec3::new(
                row[7 * v2] as f32,
                row[7 * v2 + 1] as f32,
                row[7 * v2 + 2] as f32,
            );
            frame.joints[v1] = dataset_joint(p);
        }
        records.push(SessionRecord::Skeleton(frame));
    }
    if let Some(vicon) = vicon {
        let rows = whitespace_rows(&read(vicon)?, &vicon.display().to_string(), 17 * 7)?;
        let n = rows.len().max(1) as f64;
        for (i, row) in rows.iter().enumerate() {
            let targets = (0..17)
                .map(|k| {
                    let r = &row[7 * k..7 * k + 7];
                    // Vicon positions are in millimetres; quaternions x, y, z, w.
                    (
                        [
                            (r[0] / 1000.0) as f32,
                            (r[1] / 1000.0) as f32,
                            (r[2] / 1000.0) as f32,
                        ],
                        [r[6] as f32, r[3] as f32, r[4] as f32, r[5] as f32],
                    )
                })
                .collect();
            records.push(SessionRecord::Mocap(MocapRecord {
                timestamp: i as f64 * duration / n,
                targets,
            }));
        }
    }
    sort(&mut records);
    let mut header = SessionHeader::new(
        format!("KERAAL {}", kinect.display()),
        Vec::new(),
        LimbFuseConfig::default(),
    );
    header.notes = format!(
        "KERAAL (Nguyen et al.), BSD-2-Clause. Kinect v2 mapped onto Kinect v1's joints \
         (SpineBase->HipCenter, SpineMid->Spine, SpineShoulder->ShoulderCenter). Mocap targets: {}.",
        KERAAL_VICON_TARGETS.join(", ")
    );
    Ok(Imported { header, records })
}

/// BROAD: one trial's CSV. IMU samples become device 0; the optical reference orientation (rows
/// where it is not NaN) becomes `Orientation` records, `scored` on the `movement` rows.
///
/// # Errors
///
/// A file that cannot be read, a missing column, or a value that is not a number.
pub fn broad(path: &Path) -> Result<Imported, TableError> {
    let text = read(path)?;
    let origin = path.display().to_string();
    // parse_columns rejects NaN, which BROAD uses for "no reference": read the reference by hand.
    let cols = [
        "t_s",
        "gyr_x_rad_s",
        "gyr_y_rad_s",
        "gyr_z_rad_s",
        "acc_x_m_s2",
        "acc_y_m_s2",
        "acc_z_m_s2",
        "movement",
    ];
    let numbers = parse_columns(&strip_reference(&text), &origin, &cols)?;
    let reference = reference_columns(&text, &origin)?;
    let mut records = Vec::with_capacity(numbers.rows() * 2);
    let v = |c: usize, r: usize| numbers.values[c][r] as f32;
    for (row, reference) in reference.iter().enumerate().take(numbers.rows()) {
        let t = numbers.values[0][row];
        records.push(SessionRecord::Imu(ImuSample {
            timestamp: t,
            device_id: 0,
            accel: Vec3::new(v(4, row), v(5, row), v(6, row)),
            gyro: Vec3::new(v(1, row), v(2, row), v(3, row)),
            temperature_c: None,
        }));
        if let Some(q) = *reference {
            records.push(SessionRecord::Orientation(OrientationRecord {
                timestamp: t,
                device_id: 0,
                orientation: q,
                scored: numbers.values[7][row] == 1.0,
            }));
        }
    }
    let mut header = SessionHeader::new(
        format!("BROAD {}", path.display()),
        Vec::new(),
        LimbFuseConfig::default(),
    );
    header.notes =
        "BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, Data 2021, 6(7):72; CC BY 4.0. \
                    Orientation records: optical reference, sensor to ENU."
            .into();
    Ok(Imported { header, records })
}

/// The text with the reference quaternion columns removed (they may hold NaN).
fn strip_reference(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut drop: Vec<usize> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        if i == 0 {
            drop = fields
                .iter()
                .enumerate()
                .filter(|(_, f)| f.trim().starts_with("ref_q"))
                .map(|(k, _)| k)
                .collect();
        }
        let kept: Vec<&str> = fields
            .iter()
            .enumerate()
            .filter(|(k, _)| !drop.contains(k))
            .map(|(_, f)| *f)
            .collect();
        out += &kept.join(",");
        out.push('\n');
    }
    out
}

fn reference_columns(text: &str, origin: &str) -> Result<Vec<Option<[f64; 4]>>, TableError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Ok(Vec::new());
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let index = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| TableError {
                file: origin.to_string(),
                line: Some(1),
                column: Some(name.to_string()),
                message: "missing from the header".into(),
            })
    };
    let idx = [
        index("ref_qw")?,
        index("ref_qx")?,
        index("ref_qy")?,
        index("ref_qz")?,
    ];
    let mut out = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut q = [0.0; 4];
        let mut valid = true;
        for (k, &j) in idx.iter().enumerate() {
            let value = fields
                .get(j)
                .and_then(|f| f.parse::<f64>().ok())
                .ok_or_else(|| TableError {
                    file: origin.to_string(),
                    line: Some(i + 1),
                    column: Some(names[j].to_string()),
                    message: "not a number".into(),
                })?;
            valid &= value.is_finite();
            q[k] = value;
        }
        out.push(valid.then_some(q));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str, text: &str) -> std::path::PathBuf {
        let path =
            std::env::temp_dir().join(format!("limbfuse-import-{}-{name}", std::process::id()));
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn utd_mhad_reorders_joints_and_converts_units() {
        let mut header = String::from("frame,t_est_s");
        let mut row = String::from("0,0.5");
        for (k, joint) in UTD_JOINTS.iter().enumerate() {
            for axis in ["x", "y", "z"] {
                header += &format!(",{joint}_{axis}_m");
                row += &format!(",{}", k as f64 + if axis == "z" { 2.0 } else { 0.0 });
            }
        }
        let skeleton = scratch("sk.csv", &format!("{header}\n{row}\n"));
        let inertial = scratch(
            "in.csv",
            "t_s,acc_x_g,acc_y_g,acc_z_g,gyr_x_dps,gyr_y_dps,gyr_z_dps\n0,0,0,1,90,0,0\n0.02,0,0,1,0,0,0\n",
        );
        let imported = utd_mhad(&skeleton, &inertial).unwrap();
        assert_eq!(imported.records.len(), 3);
        let SessionRecord::Imu(s) = &imported.records[0] else {
            panic!("IMU first, at t = 0")
        };
        assert!(
            (s.accel.z - STANDARD_GRAVITY).abs() < 1e-6
                && (s.gyro.x - std::f32::consts::FRAC_PI_2).abs() < 1e-6
        );
        let frame = imported.records.iter().find_map(|r| match r {
            SessionRecord::Skeleton(f) => Some(f),
            _ => None,
        });
        let frame = frame.unwrap();
        // UTD's first joint is the head, the SDK's the hip centre.
        assert_eq!(frame.joint(JointId::Head).position.x, 0.0);
        assert_eq!(frame.joint(JointId::HipCenter).position.x, 3.0);
        assert_eq!(frame.joint(JointId::ElbowRight).position.x, 9.0);
        let err = utd_mhad(&inertial, &inertial).unwrap_err();
        assert!(err.to_string().contains("t_est_s"), "{err}");
    }

    #[test]
    fn keraal_maps_v2_onto_v1_and_reads_vicon_in_metres() {
        let kinect_row: Vec<String> = (0..175).map(|i| format!("{}", i as f64 / 100.0)).collect();
        let kinect = scratch(
            "k.txt",
            &format!("{}\n{}\n", kinect_row.join(" "), kinect_row.join(" ")),
        );
        let vicon_row: Vec<String> = (0..119).map(|i| format!("{}", i as f64)).collect();
        let vicon = scratch("v.txt", &format!("{}\n", vicon_row.join(" ")));
        let imported = keraal(&kinect, Some(&vicon)).unwrap();
        let frames: Vec<&SkeletonFrame> = imported
            .records
            .iter()
            .filter_map(|r| match r {
                SessionRecord::Skeleton(f) => Some(f),
                _ => None,
            })
            .collect();
        assert_eq!(frames.len(), 2);
        assert!((frames[1].timestamp - 1.0 / 30.0).abs() < 1e-12);
        // v1 ShoulderCenter comes from v2 SpineShoulder (joint 20, values 140..).
        assert!((frames[0].joint(JointId::ShoulderCenter).position.x - 1.40).abs() < 1e-6);
        let mocap = imported.records.iter().find_map(|r| match r {
            SessionRecord::Mocap(m) => Some(m),
            _ => None,
        });
        let mocap = mocap.unwrap();
        assert_eq!(mocap.targets.len(), 17);
        assert_eq!(mocap.targets[1].0, [0.007, 0.008, 0.009]);
        assert_eq!(mocap.targets[0].1, [6.0, 3.0, 4.0, 5.0], "w first");
        let short = scratch("short.txt", "1 2 3\n");
        let err = keraal(&short, None).unwrap_err();
        assert_eq!(err.line, Some(1));
    }

    #[test]
    fn broad_keeps_nan_references_out() {
        let text = "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2,mag_x_uT,mag_y_uT,mag_z_uT,ref_qw,ref_qx,ref_qy,ref_qz,movement\n\
                    0,0.1,0,0,0,0,9.8,1,2,3,nan,nan,nan,nan,0\n\
                    0.0035,0.1,0,0,0,0,9.8,1,2,3,1,0,0,0,1\n";
        let imported = broad(&scratch("b.csv", text)).unwrap();
        let orientations: Vec<&OrientationRecord> = imported
            .records
            .iter()
            .filter_map(|r| match r {
                SessionRecord::Orientation(o) => Some(o),
                _ => None,
            })
            .collect();
        assert_eq!(orientations.len(), 1);
        assert!(orientations[0].scored);
        assert_eq!(imported.records.len(), 3);
    }
}
