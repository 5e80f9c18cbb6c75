//! # limbfuse_io
//!
//! Sources and sinks for [limbfuse]: everything that touches a file, a port or a socket,
//! so the core crate never does.
//!
//! - [`character`]: the whole body as a character tool wants it: the floor at height 0, a rest
//!   skeleton, each bone's rotation against its parent (what BVH and VMC share).
//! - [`config`]: read a [`limbfuse::LimbFuseConfig`] from RON, with errors that name the file, line
//!   and field.
//! - [`export`]: fused poses as CSV, and the whole body as BVH.
//! - [`import`]: UTD-MHAD, KERAAL and BROAD recordings as session files.
//! - [`plot`]: line charts as SVG or PNG, with no system library.
//! - [`serial`]: serial IMUs: line dialects, device clocks, a reader that survives unplugging.
//! - [`session`]: session files, recorded line by line and read back exactly.
//! - [`slimevr`]: SlimeVR Wi-Fi trackers: the tracker protocol's codec and a UDP server that
//!   answers their handshakes and reads their rotations (not yet a source).
//! - [`source`]: serial IMUs, UDP skeleton streams and session files as sample sources with
//!   stable ids, drained together in time order, with their drops and malformed input counted;
//!   the Bevy plugin and `limbfuse record` both read devices through them.
//! - [`udp`]: Kinect skeletons over UDP from a bridge: the datagram, a receiver.
//! - `vmc` (feature `vmc`): the whole body as VMC bundles (OSC over UDP), one encoder for the Bevy
//!   plugin's sender and `limbfuse replay --vmc`; and `vmc::input`, a VMC sender's trackers and
//!   bones as orientation samples (the source `source::vmc_input`).
//! - [`table`]: read named numeric columns from a CSV file (calibration sweeps, recordings), with
//!   errors that name the file, line and column.
//!
//! Serial IMUs, the UDP skeleton stream, session recording and replay, and the dataset importers
//! join this crate as they are built (see the project's issues).
#![warn(missing_docs)]

pub mod calibration;
pub mod character;
pub mod config;
pub mod exercise;
pub mod export;
pub mod import;
pub mod plot;
pub mod serial;
pub mod session;
pub mod slimevr;
pub mod source;
pub mod table;
pub mod udp;
#[cfg(feature = "vmc")]
pub mod vmc;

/// A file that could not be written: which, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    /// The file.
    pub file: String,
    /// What went wrong.
    pub message: String,
}

impl FileError {
    /// The error for `file`.
    pub fn new(file: impl AsRef<std::path::Path>, message: impl Into<String>) -> FileError {
        FileError {
            file: file.as_ref().display().to_string(),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for FileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file, self.message)
    }
}

impl std::error::Error for FileError {}
