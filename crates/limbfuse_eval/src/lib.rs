//! # limbfuse_eval
//!
//! The measurements behind `limbfuse eval` and `limbfuse exercise`, as a library, so a notebook,
//! a user's own tool or a test can call them without the command line (which only parses flags
//! and formats what these return):
//!
//! - [`session`]: consistency and accuracy figures of one fusion method over a session file
//!   (bone-length spread, jitter, error against truth where the file has it), each user routed
//!   through [`limbfuse::people::People`] as an app would route them.
//! - [`exercise`]: a rehab exercise counted over a session, on the player (the wearer of IMU
//!   set 0) only.
//! - [`keraal`]: Kinect v2 arm-segment directions against Vicon on KERAAL recordings, raw and
//!   after each joint filter.
//! - [`broad`]: orientation filters on BROAD recordings, scored with BROAD's inclination error.
//! - [`paper`]: the paper's published Table 1, and how a simulated run compares with it.
//! - [`fit`]: the rigid fit (Horn's quaternion form of Kabsch) and the eigen-solver under it.
//! - [`stats`]: running mean and standard deviation, mean and RMS, relative change.
//!
//! ```
//! use limbfuse_eval::stats::RunningStats;
//!
//! let mut s = RunningStats::default();
//! for v in [1.0, 2.0, 3.0, 4.0] {
//!     s.add(v);
//! }
//! assert_eq!(s.mean(), 2.5);
//! assert!((s.std() - 1.2909944).abs() < 1e-6); // the sample standard deviation
//! ```
#![warn(missing_docs)]

pub mod broad;
pub mod exercise;
pub mod fit;
pub mod keraal;
pub mod paper;
pub mod session;
pub mod stats;

use std::fmt;
use std::path::PathBuf;

use limbfuse_io::table::TableError;

/// Why a dataset evaluation could not run. Each names the file or folder it is about.
#[derive(Debug)]
#[non_exhaustive]
pub enum EvalError {
    /// A folder could not be listed.
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A recording could not be imported.
    Import(TableError),
    /// A folder holds no KERAAL pair (`…-Kinect-….txt` with its `…-Vicon-….txt`).
    NoKeraalPairs {
        /// The folder.
        dir: PathBuf,
    },
    /// A KERAAL Vicon file has no row with all 17 targets.
    NoViconRows {
        /// The Vicon file.
        vicon: PathBuf,
    },
    /// A KERAAL pair overlaps on fewer than 10 Kinect frames.
    TooLittleOverlap {
        /// The Kinect file.
        kinect: PathBuf,
        /// The Vicon file.
        vicon: PathBuf,
    },
    /// A folder holds no BROAD trial CSV file.
    NoBroadTrials {
        /// The folder.
        dir: PathBuf,
    },
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // The command line prints these as they are: their wording is part of its output.
        match self {
            EvalError::Folder { path, source } => {
                write!(f, "{}: cannot read the folder: {source}", path.display())
            }
            EvalError::Import(e) => write!(f, "{e}"),
            EvalError::NoKeraalPairs { dir } => write!(
                f,
                "{}: no KERAAL pairs (`…-Kinect-….txt` with its `…-Vicon-….txt`) in the folder",
                dir.display()
            ),
            EvalError::NoViconRows { vicon } => write!(f, "{}: no Vicon rows", vicon.display()),
            EvalError::TooLittleOverlap { kinect, vicon } => write!(
                f,
                "{} and {}: fewer than 10 frames overlap",
                kinect.display(),
                vicon.display()
            ),
            EvalError::NoBroadTrials { dir } => write!(
                f,
                "{}: no BROAD trial CSV files (t_s,gyr_x_rad_s,…) in the folder",
                dir.display()
            ),
        }
    }
}

impl std::error::Error for EvalError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EvalError::Folder { source, .. } => Some(source),
            EvalError::Import(e) => Some(e),
            _ => None,
        }
    }
}

impl From<TableError> for EvalError {
    fn from(e: TableError) -> EvalError {
        EvalError::Import(e)
    }
}

/// Simulated sessions as `limbfuse record --simulate` writes them, for the tests.
#[cfg(test)]
pub(crate) mod simulated {
    use limbfuse::LimbFuseConfig;
    use limbfuse_io::session::{ArmTruth, Session, SessionHeader, TruthRecord};
    use limbfuse_sim::{SimConfig, simulate};

    /// The session the simulator plays under `config`, with its truth, as read back from the
    /// file `record --simulate` writes.
    pub fn session(config: &SimConfig) -> Session {
        let sim = simulate(config);
        let mut header = SessionHeader::new(
            "simulator",
            sim.placements.clone(),
            LimbFuseConfig::default(),
        )
        .with_people(
            sim.people.len() as u32,
            sim.imu_sets.iter().skip(1).cloned().collect(),
        );
        header.has_truth = true;
        let arm = |a: &limbfuse_sim::body::ArmTruth| ArmTruth {
            shoulder: a.shoulder.to_array(),
            elbow: a.elbow.to_array(),
            wrist: a.wrist.to_array(),
            hand: a.hand.to_array(),
        };
        let truth = sim
            .truth
            .iter()
            .map(|t| TruthRecord {
                timestamp: t.timestamp,
                sequence: t.sequence.map(|s| s as u32),
                arms: [arm(&t.arms[0]), arm(&t.arms[1])],
                person: t.person as u32,
                body_id: t.body_id,
            })
            .collect();
        Session {
            header,
            events: sim.events,
            truth,
            mocap: Vec::new(),
            orientations: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Seed 3 alone, as the command-line tests record it.
    pub fn seed_3() -> SimConfig {
        SimConfig {
            seed: 3,
            ..SimConfig::default()
        }
    }
}
