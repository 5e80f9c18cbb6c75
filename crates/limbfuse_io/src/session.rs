//! Session files: everything needed to re-run fusion exactly, recorded as it happens.
//!
//! Line 1 is a RON header ([`SessionHeader`]: format name and version, devices, the config in
//! force). Every following line is one RON [`SessionRecord`]: a skeleton frame, an IMU sample, and
//! for simulated sessions the truth. Numbers are written in their shortest exact form, so a replay
//! feeds fusion the very same bits.
//!
//! ```text
//! (format:"limbfuse-session",version:1,created_by:"limbfuse 0.1.0",source:"simulator seed 1",devices:[…],config:(…),has_truth:true)
//! Imu((timestamp:0.0021,device_id:0,accel:(0.01,9.81,0.2),gyro:(0.0,0.001,0.0),temperature_c:Some(20.0)))
//! Skeleton((timestamp:0.0333,body_id:1,joints:[…]))
//! ```
//!
//! The writer appends and flushes line by line, so a crash leaves every complete line readable;
//! the reader reports a cut-off last line and skips it. A file from a newer format version is a
//! clear error rather than a guess.
//!
//! # Several people
//!
//! A camera may see several bodies (skeleton frames with different `body_id`s, two at the same
//! instant), and several people may wear IMUs. The header's `devices` are IMU set 0, the
//! player's, and `extra_imu_sets` the others' (set 1, 2, …). A simulated session's truth records
//! say whose they are ([`TruthRecord::person`]: person `i` wears IMU set `i` where there is one;
//! people without IMUs come after those with) and which body id the frame carries. Version 2 of
//! the format is version 1 with these: a file with more than one person or IMU set is written as
//! version 2 (so a limbfuse that reads only version 1 refuses it rather than scoring one person
//! against another's truth), a file with one of each as version 1, byte for byte what it was
//! before version 2 existed.
//!
//! # Devices that fuse their own orientation
//!
//! A SlimeVR tracker sends an orientation, not raw readings: its samples are
//! [`SessionRecord::DeviceOrientation`] lines ([`OrientationSample`]s, in limbfuse's frame, as
//! fusion took them), and the header names those devices in
//! [`SessionHeader::orientation_devices`]. Version 3 of the format is version 2 with these; a file
//! with no such device is written as before (version 1 or 2), and a file with one as version 3,
//! which an older limbfuse refuses rather than skipping every sample of the device.
//!
//! ```text
//! (format:"limbfuse-session",version:3,…,devices:[(device_id:0,side:Left,segment:Forearm)],orientation_devices:[0],…)
//! DeviceOrientation((timestamp:0.51,device_id:0,orientation:(0.0,0.0,0.38268343,0.9238795),acceleration:Some((0.0,0.1,0.0))))
//! ```
//!
//! # The floor the camera sees
//!
//! A camera that reports its floor plane (a Kinect bridge over [UDP](crate::udp)) has it recorded
//! as [`SessionRecord::Floor`] lines, the first one and then each time it moves, so a replay's
//! BVH, VMC and avatar stand on the camera's floor rather than on one guessed from the feet. The
//! header says they may come ([`SessionHeader::floor_plane`]); version 4 of the format is version
//! 3 with these. A recording whose camera may send a floor (a UDP skeleton stream) is written as
//! version 4 whether or not one comes; any other file as before.
//!
//! ```text
//! (format:"limbfuse-session",version:4,…,floor_plane:true,…)
//! Floor((timestamp:0.0333,plane:(0.0,0.9848,0.1736,1.2)))
//! ```

use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use limbfuse::{
    FloorPlane, ImuPlacement, ImuSample, LimbFuseConfig, OrientationSample, SensorEvent,
    SkeletonFrame,
};
use serde::{Deserialize, Serialize};

/// The format's name, in every header.
pub const FORMAT: &str = "limbfuse-session";
/// The newest format version this crate reads, and the one it writes for a session with the
/// camera's floor plane (see the module docs).
pub const VERSION: u32 = FLOOR_VERSION;
/// The version that added the camera's floor plane ([`SessionHeader::floor_plane`],
/// [`SessionRecord::Floor`]).
pub const FLOOR_VERSION: u32 = 4;
/// The version that added devices fusing their own orientation
/// ([`SessionHeader::orientation_devices`], [`SessionRecord::DeviceOrientation`]).
pub const ORIENTATION_VERSION: u32 = 3;
/// The version it writes for a session with several people or IMU sets and no device fusing its
/// own orientation.
pub const SEVERAL_PEOPLE_VERSION: u32 = 2;
/// The version it writes for a session with one person and at most one IMU set.
pub const SINGLE_PERSON_VERSION: u32 = 1;

/// The first line of a session file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionHeader {
    /// Always [`FORMAT`].
    pub format: String,
    /// The format version, [`VERSION`] for files written by this crate.
    pub version: u32,
    /// The program that wrote it, e.g. `"limbfuse 0.1.0"`.
    pub created_by: String,
    /// Where the samples came from, e.g. `"simulator seed 1"` or `"serial /dev/ttyUSB0"`.
    pub source: String,
    /// Which IMU is on which segment: IMU set 0, the one the player (the first user) wears.
    pub devices: Vec<ImuPlacement>,
    /// Further IMU sets, each worn by another person (set 1 first); device ids differ across
    /// sets. Version 2.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra_imu_sets: Vec<Vec<ImuPlacement>>,
    /// How many people the truth records follow (simulated sessions; 1 when absent). Version 2
    /// when more than 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub people: u32,
    /// The devices (of any IMU set) that send their own fused orientation rather than raw
    /// samples: their samples are [`SessionRecord::DeviceOrientation`] lines. Version 3 when not
    /// empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub orientation_devices: Vec<u32>,
    /// Whether the camera may report its floor plane: [`SessionRecord::Floor`] lines may follow.
    /// Version 4 when true.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub floor_plane: bool,
    /// The config in force while recording.
    pub config: LimbFuseConfig,
    /// Whether `Truth` records follow (simulated sessions).
    #[serde(default)]
    pub has_truth: bool,
    /// Free text: dataset citation, subject, notes.
    #[serde(default)]
    pub notes: String,
}

impl SessionHeader {
    /// A header for a new recording of one person (version [`SINGLE_PERSON_VERSION`]; see
    /// [`SessionHeader::with_people`] for more).
    pub fn new(
        source: impl Into<String>,
        devices: Vec<ImuPlacement>,
        config: LimbFuseConfig,
    ) -> SessionHeader {
        SessionHeader {
            format: FORMAT.to_string(),
            version: SINGLE_PERSON_VERSION,
            created_by: format!("limbfuse {}", env!("CARGO_PKG_VERSION")),
            source: source.into(),
            devices,
            extra_imu_sets: Vec::new(),
            people: 1,
            orientation_devices: Vec::new(),
            floor_plane: false,
            config,
            has_truth: false,
            notes: String::new(),
        }
    }

    /// Declares `people` people and, beside [`SessionHeader::devices`], the IMU sets they wear
    /// (set 1 first), and sets the version these need.
    pub fn with_people(
        mut self,
        people: u32,
        extra_imu_sets: Vec<Vec<ImuPlacement>>,
    ) -> SessionHeader {
        self.people = people.max(1);
        self.extra_imu_sets = extra_imu_sets;
        self.version = self.version.max(self.version_needed());
        self
    }

    /// Declares the devices that send their own fused orientation, and sets the version these
    /// need (3 when there is one).
    pub fn with_orientation_devices(mut self, devices: Vec<u32>) -> SessionHeader {
        self.orientation_devices = devices;
        self.version = self.version.max(self.version_needed());
        self
    }

    /// Declares that the camera may report its floor plane (a UDP skeleton stream can carry one),
    /// and sets the version this needs (4).
    pub fn with_floor_plane(mut self) -> SessionHeader {
        self.floor_plane = true;
        self.version = self.version.max(self.version_needed());
        self
    }

    /// The oldest format version that can carry what this header declares.
    pub fn version_needed(&self) -> u32 {
        if self.floor_plane {
            FLOOR_VERSION
        } else if !self.orientation_devices.is_empty() {
            ORIENTATION_VERSION
        } else if self.people > 1 || !self.extra_imu_sets.is_empty() {
            SEVERAL_PEOPLE_VERSION
        } else {
            SINGLE_PERSON_VERSION
        }
    }

    /// Every IMU set, set 0 (`devices`) first.
    pub fn imu_sets(&self) -> Vec<Vec<ImuPlacement>> {
        std::iter::once(self.devices.clone())
            .chain(self.extra_imu_sets.iter().cloned())
            .collect()
    }
}

fn one() -> u32 {
    1
}

fn is_one(n: &u32) -> bool {
    *n == 1
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// The body id of the truth records written before they named one: the simulator's only body.
fn first_body() -> u32 {
    1
}

fn is_first_body(id: &u32) -> bool {
    *id == first_body()
}

/// The true joints of one arm at one instant, camera space, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmTruth {
    /// Shoulder.
    pub shoulder: [f64; 3],
    /// Elbow.
    pub elbow: [f64; 3],
    /// Wrist.
    pub wrist: [f64; 3],
    /// Hand.
    pub hand: [f64; 3],
}

/// The truth at one skeleton frame of a simulated session.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthRecord {
    /// The frame's timestamp, s.
    pub timestamp: f64,
    /// The protocol sequence under way, if any (in this person's protocol).
    pub sequence: Option<u32>,
    /// Left and right arm.
    pub arms: [ArmTruth; 2],
    /// Whose frame it is: person 0 is the player, the wearer of IMU set 0 (0 when absent, as in
    /// every file from before there could be more than one; written only when not 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub person: u32,
    /// The body id of the frame it belongs to (1 when absent, the only body the simulator had
    /// before; written only when not 1).
    #[serde(default = "first_body", skip_serializing_if = "is_first_body")]
    pub body_id: u32,
}

/// A reference system's frame (an optical motion-capture recording beside the sensors): each
/// target's position (metres) and orientation (`w, x, y, z`), in the reference's own frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MocapRecord {
    /// Seconds, on the session's clock.
    pub timestamp: f64,
    /// One per target, in the order the header's notes name them.
    pub targets: Vec<([f32; 3], [f32; 4])>,
}

/// A reference orientation of one IMU (an optical reference), `w, x, y, z`, sensor to reference
/// frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientationRecord {
    /// Seconds.
    pub timestamp: f64,
    /// The IMU.
    pub device_id: u32,
    /// The orientation.
    pub orientation: [f64; 4],
    /// Whether the sample is scored (BROAD's `movement` rows).
    pub scored: bool,
}

/// One line after the header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SessionRecord {
    /// A skeleton frame.
    Skeleton(SkeletonFrame),
    /// An IMU sample.
    Imu(ImuSample),
    /// The truth at a skeleton frame (simulated sessions).
    Truth(TruthRecord),
    /// A motion-capture reference frame (imported datasets).
    Mocap(MocapRecord),
    /// A reference orientation of an IMU (imported datasets).
    Orientation(OrientationRecord),
    /// An orientation a device fused itself (a SlimeVR tracker), as fusion took it. Version 3.
    DeviceOrientation(OrientationSample),
    /// The floor as the camera saw it, from then on. Version 4.
    Floor(FloorPlane),
}

impl SessionRecord {
    /// The record as a sensor event, for everything but truth.
    pub fn into_event(self) -> Option<SensorEvent> {
        match self {
            SessionRecord::Skeleton(frame) => Some(SensorEvent::Skeleton(Box::new(frame))),
            SessionRecord::Imu(sample) => Some(SensorEvent::Imu(sample)),
            SessionRecord::DeviceOrientation(sample) => Some(SensorEvent::Orientation(sample)),
            SessionRecord::Floor(floor) => Some(SensorEvent::Floor(floor)),
            SessionRecord::Truth(_) | SessionRecord::Mocap(_) | SessionRecord::Orientation(_) => {
                None
            }
        }
    }

    /// The record for a sensor event.
    pub fn from_event(event: &SensorEvent) -> SessionRecord {
        match event {
            SensorEvent::Skeleton(frame) => SessionRecord::Skeleton((**frame).clone()),
            SensorEvent::Imu(sample) => SessionRecord::Imu(*sample),
            SensorEvent::Orientation(sample) => SessionRecord::DeviceOrientation(*sample),
            SensorEvent::Floor(floor) => SessionRecord::Floor(*floor),
        }
    }
}

/// A session read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// The header.
    pub header: SessionHeader,
    /// Every skeleton frame and IMU sample, in file order.
    pub events: Vec<SensorEvent>,
    /// The truth records, in file order.
    pub truth: Vec<TruthRecord>,
    /// Motion-capture reference frames, in file order.
    pub mocap: Vec<MocapRecord>,
    /// Reference orientations, in file order.
    pub orientations: Vec<OrientationRecord>,
    /// What was skipped, e.g. a cut-off last line.
    pub warnings: Vec<String>,
}

/// A session file that could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionError {
    /// The file.
    pub file: String,
    /// 1-based line, where there is one.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SessionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: {}", self.file, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SessionError {}

#[derive(Deserialize)]
struct FormatProbe {
    format: String,
    version: u32,
}

/// Reads the session file at `path`.
///
/// # Errors
///
/// As [`parse_session`], or when the file cannot be read.
pub fn read_session(path: impl AsRef<Path>) -> Result<Session, SessionError> {
    let path = path.as_ref();
    let origin = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| SessionError {
        file: origin.clone(),
        line: None,
        message: format!("cannot read the file: {e}"),
    })?;
    // A crash can cut a multi-byte character; keep what is valid.
    let text = String::from_utf8_lossy(&bytes);
    parse_session(&text, &origin)
}

/// Parses session text; `origin` names it in errors.
///
/// # Errors
///
/// A [`SessionError`] with the line for a missing or malformed header, another format, a newer
/// version, or a malformed record before the last line. A malformed *last* line without its
/// newline is a recording cut off mid-line: it is skipped and reported in [`Session::warnings`].
///
/// ```
/// use limbfuse_io::session::parse_session;
///
/// let err = parse_session("(format: \"limbfuse-session\", version: 9)\n", "new.session").unwrap_err();
/// assert!(err.to_string().contains("version 9"));
/// ```
pub fn parse_session(text: &str, origin: &str) -> Result<Session, SessionError> {
    let error = |line: usize, message: String| SessionError {
        file: origin.to_string(),
        line: Some(line),
        message,
    };
    let mut lines = text.split('\n').enumerate().peekable();
    let header_line = lines
        .next()
        .map(|(_, l)| l.trim_end_matches('\r'))
        .filter(|l| !l.trim().is_empty())
        .ok_or_else(|| error(1, "the file is empty: expected a session header".into()))?;
    let probe: FormatProbe = ron::from_str(header_line)
        .map_err(|e| error(1, format!("not a session header: {}", e.code)))?;
    if probe.format != FORMAT {
        return Err(error(
            1,
            format!("format {:?} is not {FORMAT:?}", probe.format),
        ));
    }
    if probe.version > VERSION {
        return Err(error(
            1,
            format!(
                "format version {} is newer than this limbfuse reads ({VERSION}); update limbfuse",
                probe.version
            ),
        ));
    }
    let header: SessionHeader =
        ron::from_str(header_line).map_err(|e| error(1, format!("bad session header: {e}")))?;

    let mut session = Session {
        header,
        events: Vec::new(),
        truth: Vec::new(),
        mocap: Vec::new(),
        orientations: Vec::new(),
        warnings: Vec::new(),
    };
    while let Some((index, raw)) = lines.next() {
        let number = index + 1;
        let line = raw.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        match ron::from_str::<SessionRecord>(line) {
            Ok(SessionRecord::Truth(truth)) => session.truth.push(truth),
            Ok(SessionRecord::Mocap(frame)) => session.mocap.push(frame),
            Ok(SessionRecord::Orientation(o)) => session.orientations.push(o),
            Ok(record) => session.events.extend(record.into_event()),
            Err(e) => {
                // The last line has no newline after it when a recording was cut off.
                let is_last = lines.peek().is_none();
                if is_last {
                    session.warnings.push(format!(
                        "{origin}:{number}: the last line is cut off (the recording ended mid-line); skipped"
                    ));
                } else {
                    return Err(error(number, format!("bad record: {}", e.code)));
                }
            }
        }
    }
    Ok(session)
}

/// Writes a session file as it is recorded, one flushed line per record.
#[derive(Debug)]
pub struct SessionWriter {
    out: BufWriter<File>,
    path: String,
    records: u64,
    /// The header's version: what the file may carry.
    version: u32,
}

impl SessionWriter {
    /// Creates `path` (replacing it) and writes the header.
    ///
    /// # Errors
    ///
    /// A message naming the file when it cannot be created or written.
    pub fn create(
        path: impl AsRef<Path>,
        header: &SessionHeader,
    ) -> Result<SessionWriter, SessionError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let fail = |e: String| SessionError {
            file: name.clone(),
            line: None,
            message: e,
        };
        let file = File::create(path).map_err(|e| fail(format!("cannot create the file: {e}")))?;
        let mut writer = SessionWriter {
            out: BufWriter::new(file),
            path: name.clone(),
            records: 0,
            version: header.version,
        };
        let line =
            ron::to_string(header).map_err(|e| fail(format!("cannot write the header: {e}")))?;
        writer
            .write_line(&line)
            .map_err(|e| fail(format!("cannot write: {e}")))?;
        Ok(writer)
    }

    /// Appends one record and flushes it to the file.
    ///
    /// # Errors
    ///
    /// A message naming the file when it cannot be written (disk full, removed), or when the
    /// record is an orientation sample and the header's version is older than
    /// [`ORIENTATION_VERSION`] (declare the device with
    /// [`SessionHeader::with_orientation_devices`]): an older limbfuse would read the file
    /// without a word and lose the device. Likewise a floor plane needs [`FLOOR_VERSION`]
    /// ([`SessionHeader::with_floor_plane`]).
    pub fn write(&mut self, record: &SessionRecord) -> Result<(), SessionError> {
        let path = self.path.clone();
        let fail = move |e: String| SessionError {
            file: path,
            line: None,
            message: e,
        };
        if matches!(record, SessionRecord::DeviceOrientation(_))
            && self.version < ORIENTATION_VERSION
        {
            return Err(fail(format!(
                "an orientation sample needs format version {ORIENTATION_VERSION}, and this file's \
                 header is version {}: declare the device in orientation_devices",
                self.version
            )));
        }
        if matches!(record, SessionRecord::Floor(_)) && self.version < FLOOR_VERSION {
            return Err(fail(format!(
                "a floor plane needs format version {FLOOR_VERSION}, and this file's header is \
                 version {}: declare it with floor_plane",
                self.version
            )));
        }
        let line = match ron::to_string(record) {
            Ok(line) => line,
            Err(e) => return Err(fail(format!("cannot encode a record: {e}"))),
        };
        if let Err(e) = self.write_line(&line) {
            return Err(fail(format!("cannot write: {e}")));
        }
        self.records += 1;
        Ok(())
    }

    fn write_line(&mut self, line: &str) -> std::io::Result<()> {
        self.out.write_all(line.as_bytes())?;
        self.out.write_all(b"\n")?;
        self.out.flush()
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::glam::Vec3;
    use limbfuse::{Joint, JointId};

    fn header() -> SessionHeader {
        SessionHeader::new("test", ImuPlacement::both_arms(), LimbFuseConfig::default())
    }

    fn records() -> Vec<SessionRecord> {
        let mut frame = SkeletonFrame::empty(0.1, 1);
        *frame.joint_mut(JointId::WristLeft) =
            Joint::tracked(Vec3::new(-0.742_318_5, 0.451, 2.000_123));
        vec![
            SessionRecord::Imu(ImuSample {
                timestamp: 0.012_345_678_901,
                device_id: 2,
                accel: Vec3::new(0.1, 9.806_65, -0.333_333_34),
                gyro: Vec3::new(1e-7, -0.0, 3.4e38),
                temperature_c: Some(20.123),
            }),
            SessionRecord::Skeleton(frame),
            SessionRecord::Truth(TruthRecord {
                timestamp: 0.1,
                sequence: Some(3),
                arms: [ArmTruth {
                    shoulder: [0.1, 0.2, 0.3],
                    elbow: [0.4, 0.5, 0.6],
                    wrist: [0.7, 0.8, 0.9],
                    hand: [1.0, 1.1, 1.2],
                }; 2],
                person: 0,
                body_id: 1,
            }),
        ]
    }

    fn write(path: &Path) {
        let mut w = SessionWriter::create(path, &header()).unwrap();
        for r in records() {
            w.write(&r).unwrap();
        }
        assert_eq!(w.records(), 3);
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!(
            "limbfuse-session-{name}-{}.session",
            std::process::id()
        ))
    }

    #[test]
    fn records_round_trip_bit_for_bit() {
        let path = scratch("roundtrip");
        write(&path);
        let s = read_session(&path).unwrap();
        assert_eq!(s.header, header());
        assert!(s.warnings.is_empty());
        let expected: Vec<SensorEvent> = records()
            .into_iter()
            .filter_map(SessionRecord::into_event)
            .collect();
        assert_eq!(s.events, expected);
        assert_eq!(s.truth.len(), 1);
        // Bit for bit, including -0.0 and extreme values.
        if let SensorEvent::Imu(sample) = &s.events[0] {
            assert_eq!(sample.gyro.y.to_bits(), (-0.0f32).to_bits());
            assert_eq!(sample.timestamp.to_bits(), 0.012_345_678_901f64.to_bits());
        }
    }

    #[test]
    fn a_recording_cut_at_any_byte_keeps_every_complete_line() {
        let path = scratch("cut");
        write(&path);
        let full = std::fs::read(&path).unwrap();
        let text = String::from_utf8(full.clone()).unwrap();
        let header_end = text.find('\n').unwrap() + 1;
        let line_ends: Vec<usize> = text.match_indices('\n').map(|(i, _)| i + 1).collect();
        for cut in header_end..=full.len() {
            let partial = String::from_utf8_lossy(&full[..cut]);
            let s = parse_session(&partial, "cut.session")
                .unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
            let complete = line_ends.iter().filter(|&&end| end <= cut).count() - 1;
            let got = s.events.len() + s.truth.len();
            // A record whose newline was cut still parses whole; anything shorter is skipped.
            assert!(
                got == complete || got == complete + 1,
                "cut at {cut}: {got} records, {complete} complete lines"
            );
            if got == complete && cut < full.len() && !partial.ends_with('\n') {
                assert_eq!(s.warnings.len(), 1, "cut at {cut}");
            }
        }
    }

    #[test]
    fn bad_files_name_their_line() {
        let err = parse_session("", "a.session").unwrap_err();
        assert_eq!(err.line, Some(1));
        let err = parse_session("(format: \"other\", version: 1)\n", "a.session").unwrap_err();
        assert!(err.message.contains("\"other\""));
        let err =
            parse_session("(format: \"limbfuse-session\", version: 5)\n", "a.session").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("a.session:1: format version 5 is newer"),
            "{err}"
        );
        let good = ron::to_string(&header()).unwrap();
        let err = parse_session(
            &format!("{good}\nImu(garbage)\nImu(more garbage)\n"),
            "a.session",
        )
        .unwrap_err();
        assert_eq!(err.line, Some(2));
        let err = read_session("/no/such.session").unwrap_err();
        assert!(err.message.contains("cannot read"));
    }

    #[test]
    fn a_version_1_file_reads_as_one_person_on_body_1() {
        // Lines as limbfuse wrote them before several people (the truth line from a recording of
        // `record --simulate --seed 3`).
        let header = "(format:\"limbfuse-session\",version:1,created_by:\"limbfuse 0.1.0\",\
                      source:\"simulator seed 3\",devices:[(device_id:0,side:Left,segment:UpperArm)],\
                      config:(),has_truth:true)";
        let truth = "Truth((timestamp:0.0,sequence:None,arms:((shoulder:(-0.19,0.45,1.99),\
                     elbow:(-0.49,0.45,1.99),wrist:(-0.74,0.45,1.99),hand:(-0.82,0.45,1.99)),\
                     (shoulder:(0.19,0.45,1.99),elbow:(0.49,0.45,1.99),wrist:(0.74,0.45,1.99),\
                     hand:(0.82,0.45,1.99)))))";
        let s = parse_session(&format!("{header}\n{truth}\n"), "old.session").unwrap();
        assert_eq!(s.header.version, 1);
        assert_eq!(s.header.people, 1);
        assert!(s.header.extra_imu_sets.is_empty());
        assert_eq!(s.header.imu_sets().len(), 1);
        assert_eq!((s.truth[0].person, s.truth[0].body_id), (0, 1));
        assert_eq!(s.truth[0].arms[1].wrist, [0.74, 0.45, 1.99]);
        // The shipped recording (version 1) still reads.
        let shipped = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
        );
        assert_eq!(read_session(shipped).unwrap().header.version, 1);
    }

    #[test]
    fn one_person_is_written_as_version_1_as_before_and_several_as_version_2() {
        // One person: not a byte of the new fields, so older limbfuse reads it.
        let single = ron::to_string(&header()).unwrap();
        assert!(single.contains("version:1,"), "{single}");
        assert!(!single.contains("people") && !single.contains("extra_imu_sets"));
        let truth = ron::to_string(&records()[2]).unwrap();
        assert!(
            !truth.contains("person") && !truth.contains("body_id"),
            "{truth}"
        );

        let second: Vec<ImuPlacement> = ImuPlacement::both_arms()
            .into_iter()
            .map(|p| ImuPlacement {
                device_id: p.device_id + 4,
                ..p
            })
            .collect();
        let two = header().with_people(3, vec![second.clone()]);
        assert_eq!(two.version, 2);
        assert_eq!(two.imu_sets(), vec![ImuPlacement::both_arms(), second]);
        assert_eq!(header().with_people(2, Vec::new()).version, 2);
        assert_eq!(header().with_people(1, Vec::new()).version, 1);
        let path = scratch("people");
        let mut w = SessionWriter::create(&path, &two).unwrap();
        let mut frame = SkeletonFrame::empty(0.1, 3);
        *frame.joint_mut(JointId::Head) = Joint::tracked(Vec3::new(1.0, 0.7, 3.0));
        let SessionRecord::Truth(mut t) = records()[2] else {
            unreachable!()
        };
        t.person = 2;
        t.body_id = 3;
        w.write(&SessionRecord::Skeleton(frame)).unwrap();
        w.write(&SessionRecord::Truth(t)).unwrap();
        let s = read_session(&path).unwrap();
        assert_eq!(s.header, two);
        assert_eq!(s.truth, vec![t]);
        // A reader of version 1 only refuses it (as this one refuses version 5).
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("(format:\"limbfuse-session\",version:2,"));
        let newer = text.replacen("version:2,", "version:5,", 1);
        let err = parse_session(&newer, "newer.session").unwrap_err();
        assert!(err.message.contains("version 5 is newer"), "{err}");
    }

    #[test]
    fn orientation_samples_round_trip_in_version_3_and_older_files_still_read() {
        use limbfuse::glam::Quat;
        let sample = |t: f64, acceleration| OrientationSample {
            timestamp: t,
            device_id: 1,
            orientation: Quat::from_xyzw(0.1, -0.2, 0.3, 0.927_361_8).normalize(),
            acceleration,
            rotation_rate: None,
        };
        let samples = [
            sample(0.5, Some(Vec3::new(0.0, -0.25, 1e-7))),
            sample(0.51, None),
        ];
        let v3 = header().with_orientation_devices(vec![1]);
        assert_eq!(v3.version, 3);
        assert_eq!(header().with_people(2, Vec::new()).version_needed(), 2);
        let path = scratch("orientations");
        let mut w = SessionWriter::create(&path, &v3).unwrap();
        for s in samples {
            w.write(&SessionRecord::DeviceOrientation(s)).unwrap();
        }
        w.write(&records()[0]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("(format:\"limbfuse-session\",version:3,"),
            "{text}"
        );
        assert!(text.contains("orientation_devices:[1]"), "{text}");
        // The absent acceleration is not written.
        assert!(
            text.lines()
                .nth(2)
                .is_some_and(|l| !l.contains("acceleration")),
            "{text}"
        );
        let s = read_session(&path).unwrap();
        assert_eq!(s.header, v3);
        assert_eq!(
            s.events[..2],
            samples.map(SensorEvent::Orientation),
            "bit for bit"
        );
        assert!(matches!(s.events[2], SensorEvent::Imu(_)));

        // A file declaring no such device cannot take one: an older reader would drop it unseen.
        let path = scratch("orientations-v1");
        let mut w = SessionWriter::create(&path, &header()).unwrap();
        let err = w
            .write(&SessionRecord::DeviceOrientation(samples[0]))
            .unwrap_err();
        assert!(err.message.contains("version 3"), "{err}");
        assert_eq!(w.records(), 0);
        // Without one, a one-person file is still version 1, a several-people one version 2.
        assert_eq!(header().version, 1);
        assert!(
            !ron::to_string(&header())
                .unwrap()
                .contains("orientation_devices")
        );
    }

    #[test]
    fn floor_planes_round_trip_in_version_4_and_a_file_without_them_is_as_before() {
        let floor = FloorPlane {
            timestamp: 0.0333,
            plane: [0.0, 0.984_807_7, 0.173_648_18, 1.2],
        };
        let v4 = header().with_floor_plane();
        assert_eq!(v4.version, FLOOR_VERSION);
        let path = scratch("floor");
        let mut w = SessionWriter::create(&path, &v4).unwrap();
        w.write(&SessionRecord::Floor(floor)).unwrap();
        w.write(&records()[1]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("(format:\"limbfuse-session\",version:4,"),
            "{text}"
        );
        assert!(text.contains("floor_plane:true"), "{text}");
        assert_eq!(
            text.lines().nth(1),
            Some("Floor((timestamp:0.0333,plane:(0.0,0.9848077,0.17364818,1.2)))")
        );
        let s = read_session(&path).unwrap();
        assert_eq!(s.header, v4);
        assert_eq!(s.events[0], SensorEvent::Floor(floor), "bit for bit");
        assert!(matches!(s.events[1], SensorEvent::Skeleton(_)));

        // A file that did not declare it cannot take one: an older reader would stop at it.
        let path = scratch("floor-v1");
        let mut w = SessionWriter::create(&path, &header()).unwrap();
        let err = w.write(&SessionRecord::Floor(floor)).unwrap_err();
        assert!(err.message.contains("version 4"), "{err}");
        assert!(!ron::to_string(&header()).unwrap().contains("floor_plane"));
    }

    #[test]
    fn the_writer_names_a_path_it_cannot_create() {
        let err = SessionWriter::create("/no/such/dir/x.session", &header()).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/no/such/dir/x.session: cannot create")
        );
    }
}
