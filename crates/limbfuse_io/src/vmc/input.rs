//! VMC in: a VMC sender's trackers and bones (OSC over UDP) as orientation sources, feature
//! `vmc`. The receiving side of what [`super`] sends.
//!
//! Two layers, as for SlimeVR ([`crate::slimevr`]):
//!
//! - [`VmcSamples`], no sockets: takes decoded OSC packets (bundles, nested ones too, or single
//!   messages) and makes [`OrientationSample`]s of the trackers and bones a [`VmcConfig`] maps;
//! - a blocking [`VmcReceiver`] on a [`UdpSocket`] that decodes datagrams with `rosc` and hands
//!   them to its [`VmcSamples`]; [`crate::source::vmc_input`] runs one on a source's thread.
//!
//! # What is read
//!
//! | address | arguments | taken as |
//! | --- | --- | --- |
//! | `/VMC/Ext/Tra/Pos`, `/VMC/Ext/Hmd/Pos`, `/VMC/Ext/Con/Pos` | serial, `p.x p.y p.z`, `q.x q.y q.z q.w` | the device's orientation in the sender's world, as sent |
//! | `/VMC/Ext/Bone/Pos` | Unity humanoid bone name, position, rotation | the bone's rotation against its parent |
//! | `/VMC/Ext/Root/Pos` | `"root"`, position, rotation (v2.1's scale and offset ignored) | the avatar's turn, under the hips |
//!
//! Arguments past the eighth are ignored; the numbers may be OSC floats or doubles. Any other
//! address (`/VMC/Ext/T`, `/VMC/Ext/OK`, blend shapes, …) is counted as ignored
//! ([`VmcCounters::ignored`]) and skipped.
//!
//! # Frames
//!
//! Positions and rotations arrive in Unity's frame and are converted by [`super::from_unity`],
//! and nowhere else, into the stage's frame (right-handed, Y up, the character facing +Z with its
//! left at +X, as [`crate::character::Stage`]). [`stage_to_earth`] then turns the stage's Y up
//! into the z up of limbfuse's earth frame; the heading stays the sender's, which calibration
//! finds from the camera as it does for any orientation source.
//!
//! A **tracker**'s sample is its rotation so converted: sensor frame = the device's own axes as
//! converted (Unity's with x mirrored), turned so that limbfuse's sensor x is the entry's
//! `bone_axis` (x when left out; the roll about the bone is free, calibration finds it). Trackers
//! are taken as the sender's world orientations, not composed with the root.
//!
//! A **bone**'s local rotations (VRM's normalised humanoid: T-pose = identity at every bone) are
//! composed down the humanoid chain into a world orientation on the stage:
//! `root · Hips · Spine · Chest · [UpperChest] · [Neck] · … · bone`, e.g. for the left forearm
//! `root · Hips · Spine · Chest · [UpperChest] · LeftShoulder · LeftUpperArm · LeftLowerArm`.
//! Each bone of the chain takes its latest rotation: from the same packet where it is there, else
//! the last one received; a bone never received is at rest (identity), which is what Unity's
//! optional bones (`UpperChest`, `Neck`, the shoulders) are on an avatar that lacks them. The
//! neck and shoulders hang from `UpperChest` once one has been received, else from `Chest`. The
//! sample's sensor frame is the bone's segment frame as [`limbfuse::whole_body`] defines it: x
//! along the bone from its head to its tail, y the bone's T-pose reference (up, for the arms), so
//! a VMC bone calibrates as an IMU strapped exactly along it. A mapped bone yields one sample per
//! packet that carries it, after the whole packet has been read (so its parents from the same
//! bundle count).
//!
//! # Counted, never fatal
//!
//! Nothing a sender does can panic the receiver or stop it ([`VmcCounters`]): a datagram `rosc`
//! cannot decode (or one nesting bundles deeper than [`MAX_BUNDLE_DEPTH`]), and a read address
//! whose arguments are of the wrong types, too few, non-finite, or whose rotation is no unit
//! quaternion (off by more than [`limbfuse::input::InputGuard::UNIT_TOLERANCE`]) are malformed;
//! trackers and bones the config does not map are unmapped (a VMC sender sends every bone and
//! device it has, so these are normal and counted apart). The source reports the malformed ones
//! ([`crate::source::SampleSource::malformed`]).
//!
//! # The config
//!
//! ```
//! use limbfuse::{Segment, Side};
//! use limbfuse_io::vmc::input::parse_vmc_config;
//!
//! let config = parse_vmc_config(r#"(
//!     bind: "127.0.0.1:39539",
//!     sources: [
//!         (bone: "LeftUpperArm", side: Left, segment: UpperArm),
//!         (bone: "LeftLowerArm", side: Left, segment: Forearm),
//!         (tracker: "LHR-0A1B2C3D", side: Right, segment: Forearm, device_id: 7),
//!     ],
//! )"#, "vmc_input.ron")?;
//! let placements = config.placements();
//! assert_eq!((placements[1].device_id, placements[1].segment), (1, Segment::Forearm));
//! assert_eq!((placements[2].device_id, placements[2].side), (7, Side::Right));
//! # Ok::<(), limbfuse_io::config::ConfigFileError>(())
//! ```

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use limbfuse::glam::{Quat, Vec3};
use limbfuse::input::InputGuard;
use limbfuse::whole_body::Bone;
use limbfuse::{ConfigError, ImuPlacement, OrientationSample, Segment, SensorEvent, Side};
use rosc::{OscMessage, OscPacket, OscType};
use serde::{Deserialize, Serialize};

use super::{DEFAULT_VMC_PORT, from_unity};
use crate::config::{ConfigFileError, EntryProblem, parse_entries, placements_in_order, read_text};

/// The default address to listen on: every interface, VMC's usual receiver port
/// ([`DEFAULT_VMC_PORT`]). VMC senders are often other machines (a phone, the VR PC); give
/// `127.0.0.1:39539` for a sender on this one only.
pub const DEFAULT_ADDRESS: &str = "0.0.0.0:39539";

/// The largest datagram read whole: UDP's largest over IPv4. A VMC frame of every bone is about
/// 1.7 kB, but senders may bundle more.
pub const MAX_DATAGRAM: usize = 65_507;

/// The deepest bundles may nest (a bundle in a bundle is depth 2); a datagram nesting deeper is
/// malformed and not decoded, so a crafted one cannot recurse the decoder off its stack. Senders
/// nest one or two levels.
pub const MAX_BUNDLE_DEPTH: usize = 8;

/// The addresses read ([module docs](self)).
pub mod address {
    /// A tracker's transform.
    pub const TRACKER: &str = "/VMC/Ext/Tra/Pos";
    /// The head-mounted display's transform, read as a tracker's.
    pub const HMD: &str = "/VMC/Ext/Hmd/Pos";
    /// A controller's transform, read as a tracker's.
    pub const CONTROLLER: &str = "/VMC/Ext/Con/Pos";
    /// A humanoid bone's local transform.
    pub const BONE: &str = "/VMC/Ext/Bone/Pos";
    /// The avatar root's transform.
    pub const ROOT: &str = "/VMC/Ext/Root/Pos";
}

/// The turn from the stage's frame (Y up, [`super::from_unity`]'s result) to limbfuse's earth
/// frame (z up, [`OrientationSample::orientation`]'s): +90° about x, the inverse of the turn
/// limbfuse makes from its earth frame to camera space, so stage Y becomes earth z and stage Z
/// becomes earth −y.
pub fn stage_to_earth() -> Quat {
    Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)
}

/// Unity's optional bone between `Chest` and the neck and shoulders; limbfuse's [`Bone`] has
/// none, but a sender's chain may.
const UPPER_CHEST: &str = "UpperChest";

fn default_address() -> String {
    DEFAULT_ADDRESS.to_string()
}

fn is_x(axis: &[f32; 3]) -> bool {
    *axis == [1.0, 0.0, 0.0]
}

fn x_axis() -> [f32; 3] {
    [1.0, 0.0, 0.0]
}

/// One VMC tracker or bone on one segment: exactly one of `tracker` and `bone`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VmcPlacement {
    /// A tracker's serial, as `/VMC/Ext/Tra/Pos` (or `Hmd`, `Con`) carries it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracker: Option<String>,
    /// A bone's Unity humanoid name, as `/VMC/Ext/Bone/Pos` carries it (`"LeftLowerArm"`; one of
    /// [`Bone::name`]'s, case as written there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bone: Option<String>,
    /// Which arm.
    pub side: Side,
    /// Which segment of it.
    pub segment: Segment,
    /// The device id its samples carry; its index in [`VmcConfig::sources`] when left out.
    #[serde(default)]
    pub device_id: Option<u32>,
    /// Trackers only: the direction along the bone, away from the body, in the tracker's axes as
    /// converted ([module docs](self#frames)); x when left out. A bone's axis is the bone.
    #[serde(default = "x_axis", skip_serializing_if = "is_x")]
    pub bone_axis: [f32; 3],
}

impl VmcPlacement {
    /// A tracker, by serial, on `side`'s `segment`, its axis x.
    pub fn tracker(serial: impl Into<String>, side: Side, segment: Segment) -> VmcPlacement {
        VmcPlacement {
            tracker: Some(serial.into()),
            bone: None,
            side,
            segment,
            device_id: None,
            bone_axis: x_axis(),
        }
    }

    /// A bone on `side`'s `segment`.
    pub fn bone(bone: Bone, side: Side, segment: Segment) -> VmcPlacement {
        VmcPlacement {
            tracker: None,
            bone: Some(bone.name().to_string()),
            side,
            segment,
            device_id: None,
            bone_axis: x_axis(),
        }
    }

    /// The same with this device id.
    pub fn with_device_id(mut self, device_id: u32) -> VmcPlacement {
        self.device_id = Some(device_id);
        self
    }
}

/// Where to listen for a VMC sender and which of its trackers and bones sits on which segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VmcConfig {
    /// The address to listen on ([`DEFAULT_ADDRESS`] when left out).
    #[serde(default = "default_address")]
    pub bind: String,
    /// The trackers and bones in use; any other is counted as unmapped and skipped.
    pub sources: Vec<VmcPlacement>,
}

impl VmcConfig {
    /// Listening on `bind` for the given trackers and bones.
    pub fn new(bind: impl Into<String>, sources: Vec<VmcPlacement>) -> VmcConfig {
        VmcConfig {
            bind: bind.into(),
            sources,
        }
    }

    /// The device id of entry `index`.
    fn device_id(&self, index: usize) -> u32 {
        self.sources[index].device_id.unwrap_or(index as u32)
    }

    /// Every entry as an IMU placement, in the config's order.
    pub fn placements(&self) -> Vec<ImuPlacement> {
        placements_in_order(
            self.sources
                .iter()
                .map(|s| (s.device_id, s.side, s.segment)),
        )
    }

    /// Checks the map: each entry a tracker or a known bone (not both), named once, one device id
    /// per entry, tracker axes that are directions.
    ///
    /// # Errors
    ///
    /// The field concerned and what is wrong.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.problem()
            .map_or(Ok(()), |p| Err(p.into_config_error()))
    }

    /// The first entry [`VmcConfig::validate`] refuses, and why.
    fn problem(&self) -> Option<EntryProblem> {
        let problem = |entry, field, reason| Some(EntryProblem::new(entry, field, reason));
        for (i, s) in self.sources.iter().enumerate() {
            match (&s.tracker, &s.bone) {
                (Some(_), Some(_)) => {
                    return problem(
                        i,
                        "sources.bone",
                        "an entry is a tracker or a bone, not both",
                    );
                }
                (None, None) => {
                    return problem(i, "sources.tracker", "give a tracker serial or a bone name");
                }
                (None, Some(name)) => {
                    if bone_named(name).is_none() {
                        let names: Vec<&str> = Bone::ALL.iter().map(|b| b.name()).collect();
                        return Some(EntryProblem {
                            entry: i,
                            field: "sources.bone",
                            reason: "no humanoid bone of that name",
                            detail: format!(" ({name:?}; one of {})", names.join(", ")),
                        });
                    }
                    if !is_x(&s.bone_axis) {
                        return problem(
                            i,
                            "sources.bone_axis",
                            "for trackers only: a bone's axis is the bone",
                        );
                    }
                }
                (Some(_), None) => {
                    let axis = Vec3::from_array(s.bone_axis);
                    if !axis.is_finite() || axis.length() < 1e-3 {
                        return problem(i, "sources.bone_axis", "must be a direction, not zero");
                    }
                }
            }
            let earlier = &self.sources[..i];
            if let Some(serial) = &s.tracker
                && earlier.iter().any(|e| e.tracker.as_ref() == Some(serial))
            {
                return problem(
                    i,
                    "sources.tracker",
                    "an earlier entry names the same tracker",
                );
            }
            if let Some(bone) = &s.bone
                && earlier.iter().any(|e| e.bone.as_ref() == Some(bone))
            {
                return problem(i, "sources.bone", "an earlier entry names the same bone");
            }
            if (0..i).any(|j| self.device_id(j) == self.device_id(i)) {
                return problem(
                    i,
                    "sources.device_id",
                    "an earlier entry has the same device id",
                );
            }
        }
        None
    }
}

/// The [`Bone`] a Unity humanoid name names, exactly as [`Bone::name`] writes it.
fn bone_named(name: &str) -> Option<Bone> {
    Bone::ALL.into_iter().find(|b| b.name() == name)
}

/// Parses and validates a [`VmcConfig`] from RON; `origin` names it in errors.
///
/// # Errors
///
/// A [`ConfigFileError`] naming the line and field: RON that does not parse, an unknown field, or
/// what [`VmcConfig::validate`] refuses (placed at the entry concerned).
pub fn parse_vmc_config(text: &str, origin: &str) -> Result<VmcConfig, ConfigFileError> {
    // Placed at the entry's `side` key: every entry has one.
    parse_entries(text, origin, VmcConfig::problem, |_, p| {
        ("sources.side", p.entry)
    })
}

/// Reads, parses and validates the [`VmcConfig`] file at `path`.
///
/// # Errors
///
/// As [`parse_vmc_config`], or a [`ConfigFileError`] naming the file when it cannot be read.
pub fn load_vmc_config(path: impl AsRef<std::path::Path>) -> Result<VmcConfig, ConfigFileError> {
    let path = path.as_ref();
    parse_vmc_config(&read_text(path)?, &path.display().to_string())
}

/// Counts a [`VmcReceiver`] (or a [`VmcSamples`]) keeps, readable from another thread.
#[derive(Debug, Default)]
pub struct VmcCounters {
    /// Datagrams received.
    pub datagrams: AtomicU64,
    /// Orientation samples made.
    pub samples: AtomicU64,
    /// Datagrams that are no OSC packet (or nest bundles past [`MAX_BUNDLE_DEPTH`]), and messages
    /// to a read address with arguments that cannot be read: what the source reports as
    /// malformed.
    pub malformed: AtomicU64,
    /// Well-formed tracker and bone messages for serials and names the config does not map.
    pub unmapped: AtomicU64,
    /// Messages to addresses not read here.
    pub ignored: AtomicU64,
}

impl VmcCounters {
    fn add(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }

    /// [`VmcCounters::malformed`], read.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }

    /// [`VmcCounters::unmapped`], read.
    pub fn unmapped(&self) -> u64 {
        self.unmapped.load(Ordering::Relaxed)
    }

    /// [`VmcCounters::ignored`], read.
    pub fn ignored(&self) -> u64 {
        self.ignored.load(Ordering::Relaxed)
    }
}

/// Which entry a message is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Key {
    /// One of limbfuse's bones.
    Bone(Bone),
    /// Unity's `UpperChest`, in the chain but never mapped.
    UpperChest,
}

/// Turns decoded VMC packets into limbfuse's samples for the trackers and bones a [`VmcConfig`]
/// maps (see the [module docs](self)), keeping each bone's latest local rotation and the root's.
#[derive(Debug, Clone)]
pub struct VmcSamples {
    config: VmcConfig,
    /// Per entry: the bone it maps, for bone entries.
    entry_bones: Vec<Option<Bone>>,
    /// The latest local rotation of each bone, stage frame.
    locals: [Option<Quat>; Bone::COUNT],
    upper_chest: Option<Quat>,
    root: Quat,
    /// Bones whose message came in the packet being read.
    fresh: [bool; Bone::COUNT],
    counters: Arc<VmcCounters>,
}

impl VmcSamples {
    /// For the trackers and bones of `config` (assumed valid: an entry that names neither, or an
    /// unknown bone, never matches).
    pub fn new(config: VmcConfig) -> VmcSamples {
        VmcSamples {
            entry_bones: config
                .sources
                .iter()
                .map(|s| s.bone.as_deref().and_then(bone_named))
                .collect(),
            config,
            locals: [None; Bone::COUNT],
            upper_chest: None,
            root: Quat::IDENTITY,
            fresh: [false; Bone::COUNT],
            counters: Arc::new(VmcCounters::default()),
        }
    }

    /// The counters, shared.
    pub fn counters(&self) -> Arc<VmcCounters> {
        self.counters.clone()
    }

    /// The config.
    pub fn config(&self) -> &VmcConfig {
        &self.config
    }

    /// Decodes one datagram and appends its samples, stamped `timestamp` (session seconds), to
    /// `out`; one that cannot be decoded is counted as malformed. Returns whether it decoded.
    pub fn datagram(&mut self, bytes: &[u8], timestamp: f64, out: &mut Vec<SensorEvent>) -> bool {
        VmcCounters::add(&self.counters.datagrams);
        if bundle_depth(bytes, 1) > MAX_BUNDLE_DEPTH {
            VmcCounters::add(&self.counters.malformed);
            return false;
        }
        match rosc::decoder::decode_udp(bytes) {
            // A bundle with an element that does not decode comes back cut short, the rest left.
            Ok(([], packet)) => {
                self.packet(&packet, timestamp, out);
                true
            }
            _ => {
                VmcCounters::add(&self.counters.malformed);
                false
            }
        }
    }

    /// Reads one decoded packet (a message, or a bundle with everything nested in it) and
    /// appends its samples, stamped `timestamp`, to `out`: each mapped tracker as its message
    /// comes, then each mapped bone whose message the packet carried, in the config's order.
    pub fn packet(&mut self, packet: &OscPacket, timestamp: f64, out: &mut Vec<SensorEvent>) {
        self.fresh = [false; Bone::COUNT];
        self.walk(packet, timestamp, out);
        for (index, bone) in self.entry_bones.iter().enumerate() {
            let Some(bone) = *bone else { continue };
            if !self.fresh[bone as usize] {
                continue;
            }
            let orientation = stage_to_earth() * self.world(bone) * bone.t_pose_frame();
            out.push(self.sample(index, orientation, timestamp));
        }
    }

    fn walk(&mut self, packet: &OscPacket, timestamp: f64, out: &mut Vec<SensorEvent>) {
        match packet {
            OscPacket::Message(message) => self.message(message, timestamp, out),
            OscPacket::Bundle(bundle) => {
                for inner in &bundle.content {
                    self.walk(inner, timestamp, out);
                }
            }
        }
    }

    fn message(&mut self, message: &OscMessage, timestamp: f64, out: &mut Vec<SensorEvent>) {
        let addr = message.addr.as_str();
        let is_tracker = [address::TRACKER, address::HMD, address::CONTROLLER].contains(&addr);
        if !(is_tracker || addr == address::BONE || addr == address::ROOT) {
            VmcCounters::add(&self.counters.ignored);
            return;
        }
        let Some((name, position, rotation)) = transform_args(&message.args) else {
            VmcCounters::add(&self.counters.malformed);
            return;
        };
        let (_, rotation) = from_unity(position, rotation);
        let rotation = rotation.normalize();
        if addr == address::ROOT {
            self.root = rotation;
        } else if is_tracker {
            let found = self
                .config
                .sources
                .iter()
                .position(|s| s.tracker.as_deref() == Some(name));
            let Some(index) = found else {
                VmcCounters::add(&self.counters.unmapped);
                return;
            };
            let axis = Vec3::from_array(self.config.sources[index].bone_axis);
            let sensor = Quat::from_rotation_arc(Vec3::X, axis.normalize_or(Vec3::X));
            let orientation = stage_to_earth() * rotation * sensor;
            out.push(self.sample(index, orientation, timestamp));
        } else {
            let key = if name == UPPER_CHEST {
                Some(Key::UpperChest)
            } else {
                bone_named(name).map(Key::Bone)
            };
            match key {
                Some(Key::UpperChest) => self.upper_chest = Some(rotation),
                Some(Key::Bone(bone)) => {
                    self.locals[bone as usize] = Some(rotation);
                    self.fresh[bone as usize] = true;
                }
                None => {}
            }
            let mapped =
                matches!(key, Some(Key::Bone(bone)) if self.entry_bones.contains(&Some(bone)));
            if !mapped {
                VmcCounters::add(&self.counters.unmapped);
            }
        }
    }

    /// The bone's world rotation on the stage: the root's and the chain's latest local rotations
    /// from the hips down, composed.
    fn world(&self, bone: Bone) -> Quat {
        let mut chain = Vec::with_capacity(8);
        let mut at = Some(Key::Bone(bone));
        while let Some(key) = at {
            chain.push(key);
            at = match key {
                Key::UpperChest => Some(Key::Bone(Bone::Chest)),
                Key::Bone(Bone::Neck | Bone::LeftShoulder | Bone::RightShoulder)
                    if self.upper_chest.is_some() =>
                {
                    Some(Key::UpperChest)
                }
                Key::Bone(b) => b.parent().map(Key::Bone),
            };
        }
        let local = |key: Key| match key {
            Key::UpperChest => self.upper_chest,
            Key::Bone(b) => self.locals[b as usize],
        };
        chain
            .iter()
            .rev()
            .fold(self.root, |world, &key| {
                world * local(key).unwrap_or(Quat::IDENTITY)
            })
            .normalize()
    }

    fn sample(&self, index: usize, orientation: Quat, timestamp: f64) -> SensorEvent {
        VmcCounters::add(&self.counters.samples);
        SensorEvent::Orientation(OrientationSample {
            timestamp,
            device_id: self.config.device_id(index),
            orientation: orientation.normalize(),
            acceleration: None,
            rotation_rate: None,
        })
    }
}

/// A transform message's arguments: a name, then seven finite numbers (position, then a unit
/// rotation `x, y, z, w`); more are ignored. `None` when they cannot be read.
fn transform_args(args: &[OscType]) -> Option<(&str, [f32; 3], [f32; 4])> {
    let (OscType::String(name), numbers) = args.split_first()? else {
        return None;
    };
    let mut values = [0.0f32; 7];
    for (value, arg) in values.iter_mut().zip(numbers.get(..7)?) {
        *value = match *arg {
            OscType::Float(f) => f,
            OscType::Double(d) => d as f32,
            _ => return None,
        };
        if !value.is_finite() {
            return None;
        }
    }
    let [px, py, pz, qx, qy, qz, qw] = values;
    let length = Quat::from_xyzw(qx, qy, qz, qw).length();
    // The numbers are finite, and so is the length.
    if (length - 1.0).abs() > InputGuard::UNIT_TOLERANCE {
        return None;
    }
    Some((name.as_str(), [px, py, pz], [qx, qy, qz, qw]))
}

/// How deep the bundles of an OSC datagram nest (0 for a message, 1 for a flat bundle), looked at
/// before decoding and no further than one past [`MAX_BUNDLE_DEPTH`]. Elements whose sizes do not
/// add up stop the look (the decoder refuses them).
fn bundle_depth(bytes: &[u8], depth: usize) -> usize {
    const TAG: &[u8] = b"#bundle\0";
    if !bytes.starts_with(TAG) {
        return depth - 1;
    }
    if depth > MAX_BUNDLE_DEPTH {
        return depth;
    }
    let mut deepest = depth;
    // The tag and the time tag, then elements: a big-endian size and that many bytes.
    let mut rest = bytes.get(16..).unwrap_or(&[]);
    while let Some((size, after)) = rest.split_first_chunk::<4>() {
        let size = u32::from_be_bytes(*size) as usize;
        let Some(element) = after.get(..size) else {
            break;
        };
        deepest = deepest.max(bundle_depth(element, depth + 1));
        if deepest > MAX_BUNDLE_DEPTH {
            break;
        }
        rest = &after[size..];
    }
    deepest
}

/// A VMC receiver on one UDP socket, blocking: call [`VmcReceiver::poll_once`] in a loop (or
/// [`VmcReceiver::run`]) on a thread of its own; each call waits up to the socket's read timeout
/// (50 ms) for one datagram.
#[derive(Debug)]
pub struct VmcReceiver {
    socket: UdpSocket,
    buffer: Vec<u8>,
    samples: VmcSamples,
}

impl VmcReceiver {
    /// Binds `config.bind` ([`DEFAULT_ADDRESS`] for a sender; `127.0.0.1:0` in tests).
    ///
    /// # Errors
    ///
    /// The address is malformed or cannot be bound (in use: a VMC receiver such as VSeeFace
    /// already on the port?); the message names it.
    pub fn bind(config: VmcConfig) -> Result<VmcReceiver, String> {
        let address = config.bind.clone();
        let addr: SocketAddr = address.parse().map_err(|e| {
            format!("{address:?} is not an address like 0.0.0.0:{DEFAULT_VMC_PORT}: {e}")
        })?;
        let socket =
            UdpSocket::bind(addr).map_err(|e| format!("cannot listen on UDP {addr}: {e}"))?;
        // Short, so a stop flag is seen promptly.
        socket
            .set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(|e| format!("UDP {addr}: {e}"))?;
        Ok(VmcReceiver {
            socket,
            // One byte more than the largest datagram, so none is cut short unseen.
            buffer: vec![0u8; MAX_DATAGRAM + 1],
            samples: VmcSamples::new(config),
        })
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The counters, shared: a source reads them from its consumer's thread.
    pub fn counters(&self) -> Arc<VmcCounters> {
        self.samples.counters()
    }

    /// Waits up to the read timeout for one datagram, and appends its samples to `out`, stamped
    /// with its arrival in seconds since `epoch` (the session's start). Returns whether a
    /// datagram arrived.
    pub fn poll_once(&mut self, epoch: Instant, out: &mut Vec<SensorEvent>) -> bool {
        let n = match self.socket.recv_from(&mut self.buffer) {
            Ok((n, _)) => n,
            // Timeouts, and the errors a peer's ICMP can raise: nothing to handle.
            Err(_) => return false,
        };
        let timestamp = epoch.elapsed().as_secs_f64();
        self.samples
            .datagram(&self.buffer[..n.min(MAX_DATAGRAM)], timestamp, out);
        true
    }

    /// Receives until `stop` is set or `emit` returns `false` (the shape a
    /// [`crate::source::ThreadSource`] reader wants).
    pub fn run(
        &mut self,
        epoch: Instant,
        stop: &AtomicBool,
        mut emit: impl FnMut(SensorEvent) -> bool,
    ) {
        let mut events = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            self.poll_once(epoch, &mut events);
            for event in events.drain(..) {
                if !emit(event) {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rosc::{OscBundle, OscTime};

    fn transform(addr: &str, name: &str, rotation: [f32; 4]) -> OscPacket {
        let mut args = vec![OscType::String(name.into())];
        args.extend(
            [0.1, 0.2, 0.3]
                .into_iter()
                .chain(rotation)
                .map(OscType::Float),
        );
        OscPacket::Message(OscMessage {
            addr: addr.into(),
            args,
        })
    }

    fn bundle(content: Vec<OscPacket>) -> OscPacket {
        OscPacket::Bundle(OscBundle {
            timetag: OscTime {
                seconds: 0,
                fractional: 1,
            },
            content,
        })
    }

    /// The largest difference between two rotations' components, the same rotation's two signs
    /// alike (`angle_between` is too coarse near zero in f32).
    trait Difference {
        fn difference(self, other: Quat) -> f32;
    }

    impl Difference for Quat {
        fn difference(self, other: Quat) -> f32 {
            let other = if self.dot(other) < 0.0 { -other } else { other };
            (limbfuse::glam::Vec4::from(self) - limbfuse::glam::Vec4::from(other))
                .abs()
                .max_element()
        }
    }

    fn orientations(out: &[SensorEvent]) -> Vec<(u32, Quat)> {
        out.iter()
            .map(|e| match e {
                SensorEvent::Orientation(s) => (s.device_id, s.orientation),
                other => panic!("{other:?}"),
            })
            .collect()
    }

    fn arm_config() -> VmcConfig {
        VmcConfig::new(
            "127.0.0.1:0",
            vec![
                VmcPlacement::bone(Bone::LeftUpperArm, Side::Left, Segment::UpperArm),
                VmcPlacement::bone(Bone::LeftLowerArm, Side::Left, Segment::Forearm),
                VmcPlacement::tracker("T1", Side::Right, Segment::Forearm),
            ],
        )
    }

    #[test]
    fn bones_compose_down_the_chain_with_the_root_on_top_and_upper_chest_where_sent() {
        let mut samples = VmcSamples::new(arm_config());
        let q = |angle: f32| Quat::from_rotation_z(angle);
        let unity = |r: Quat| super::super::to_unity(Vec3::ZERO, r).1;
        let mut out = Vec::new();
        // The whole chain in one bundle, the mapped bones before their parents.
        samples.packet(
            &bundle(vec![
                transform(address::BONE, "LeftLowerArm", unity(q(0.5))),
                transform(address::BONE, "LeftUpperArm", unity(q(0.4))),
                bundle(vec![
                    transform(address::ROOT, "root", unity(Quat::from_rotation_y(1.0))),
                    transform(address::BONE, "Hips", unity(q(0.1))),
                    transform(address::BONE, "Spine", unity(q(0.1))),
                    transform(address::BONE, "Chest", unity(q(0.1))),
                    transform(address::BONE, "LeftShoulder", unity(q(0.2))),
                ]),
                transform(address::BONE, "LeftHand", unity(q(1.0))),
            ]),
            0.5,
            &mut out,
        );
        let world = |angle: f32| stage_to_earth() * Quat::from_rotation_y(1.0) * q(angle);
        let got = orientations(&out);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].0, 0);
        assert!(
            got[0]
                .1
                .difference(world(0.9) * Bone::LeftUpperArm.t_pose_frame())
                < 1e-5,
            "{got:?}"
        );
        assert!(
            got[1]
                .1
                .difference(world(1.4) * Bone::LeftLowerArm.t_pose_frame())
                < 1e-5
        );
        // The forearm alone: its parents as last received. Then an upper chest arrives, between
        // the chest and the shoulder.
        out.clear();
        samples.packet(
            &transform(address::BONE, "LeftLowerArm", unity(q(0.0))),
            0.6,
            &mut out,
        );
        let got = orientations(&out);
        assert_eq!(got.len(), 1);
        assert!(
            got[0]
                .1
                .difference(world(0.9) * Bone::LeftLowerArm.t_pose_frame())
                < 1e-5
        );
        out.clear();
        samples.packet(
            &bundle(vec![
                transform(address::BONE, UPPER_CHEST, unity(q(0.3))),
                transform(address::BONE, "LeftLowerArm", unity(q(0.0))),
            ]),
            0.7,
            &mut out,
        );
        let got = orientations(&out);
        assert!(
            got[0]
                .1
                .difference(world(1.2) * Bone::LeftLowerArm.t_pose_frame())
                < 1e-5
        );
        // A tracker as it comes, an unmapped one not. Unmapped: the first bundle's five bones
        // (hips, spine, chest, shoulder, hand), the upper chest and the controller T2.
        out.clear();
        let turn = Quat::from_rotation_x(0.3);
        samples.packet(
            &transform(address::TRACKER, "T1", unity(turn)),
            0.8,
            &mut out,
        );
        samples.packet(
            &transform(address::CONTROLLER, "T2", unity(turn)),
            0.8,
            &mut out,
        );
        let got = orientations(&out);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, 2);
        assert!(got[0].1.difference(stage_to_earth() * turn) < 1e-6);
        let counters = samples.counters();
        assert_eq!(counters.unmapped(), 6 + 1);
        assert_eq!((counters.malformed(), counters.ignored()), (0, 0));
    }

    #[test]
    fn wrong_arguments_are_malformed_and_other_addresses_ignored() {
        let mut samples = VmcSamples::new(arm_config());
        let mut out = Vec::new();
        let message = |addr: &str, args: Vec<OscType>| {
            OscPacket::Message(OscMessage {
                addr: addr.into(),
                args,
            })
        };
        let floats = |v: &[f32]| v.iter().map(|f| OscType::Float(*f)).collect::<Vec<_>>();
        let with_name = |name: &str, v: &[f32]| {
            let mut args = vec![OscType::String(name.into())];
            args.extend(floats(v));
            args
        };
        let bad = [
            // Too few, a wrong type, no name, non-finite, no unit rotation.
            message(address::TRACKER, with_name("T1", &[0.0; 6])),
            message(address::TRACKER, {
                let mut a = with_name("T1", &[0.0; 6]);
                a.push(OscType::Int(1));
                a
            }),
            message(
                address::BONE,
                floats(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
            ),
            message(
                address::BONE,
                with_name("LeftUpperArm", &[0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0, 1.0]),
            ),
            message(
                address::ROOT,
                with_name("root", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            ),
            message(
                address::TRACKER,
                with_name("T1", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f32::INFINITY]),
            ),
        ];
        for packet in &bad {
            samples.packet(packet, 0.0, &mut out);
        }
        samples.packet(&message("/VMC/Ext/T", floats(&[1.0])), 0.0, &mut out);
        samples.packet(
            &message("/VMC/Ext/OK", vec![OscType::Int(1)]),
            0.0,
            &mut out,
        );
        // Doubles and extra arguments (v2.1's root scale) are read.
        let mut args = vec![OscType::String("T1".into())];
        args.extend([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 9.0].map(OscType::Double));
        samples.packet(&message(address::TRACKER, args), 0.0, &mut out);
        assert!(!samples.datagram(b"garbage", 0.0, &mut out));
        assert!(!samples.datagram(&[], 0.0, &mut out));
        let counters = samples.counters();
        assert_eq!(counters.malformed(), bad.len() as u64 + 2);
        assert_eq!(counters.ignored(), 2);
        assert_eq!(orientations(&out).len(), 1);
    }

    #[test]
    fn bundles_nested_too_deep_are_malformed_before_decoding() {
        let mut samples = VmcSamples::new(arm_config());
        let unity = super::super::to_unity(Vec3::ZERO, Quat::IDENTITY).1;
        let nested = |depth: usize| {
            let mut packet = transform(address::TRACKER, "T1", unity);
            for _ in 0..depth {
                packet = bundle(vec![packet]);
            }
            rosc::encoder::encode(&packet).unwrap()
        };
        let mut out = Vec::new();
        assert!(samples.datagram(&nested(MAX_BUNDLE_DEPTH), 0.0, &mut out));
        assert_eq!(out.len(), 1);
        assert!(!samples.datagram(&nested(MAX_BUNDLE_DEPTH + 1), 0.0, &mut out));
        // Thousands deep, as a crafted datagram could be: refused without recursing.
        assert!(!samples.datagram(&nested(3000), 0.0, &mut out));
        assert_eq!(out.len(), 1);
        assert_eq!(samples.counters().malformed(), 2);
        // A bundle whose element sizes run past its end: the decoder's to refuse.
        let mut cut = nested(2);
        cut.truncate(cut.len() - 3);
        assert!(!samples.datagram(&cut, 0.0, &mut out));
        assert_eq!(samples.counters().malformed(), 3);
    }

    #[test]
    fn the_shipped_input_file_is_both_arms() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/vmc_input.ron");
        let config = load_vmc_config(path).unwrap();
        assert_eq!(config.bind, DEFAULT_ADDRESS);
        assert_eq!(config.placements(), ImuPlacement::both_arms());
    }

    #[test]
    fn an_input_file_names_what_is_wrong() {
        let err = parse_vmc_config(
            "(sources: [\n (bone: \"LeftLowerArm\", side: Left, segment: Forearm),\n (bone: \"LeftElbow\", side: Left, segment: Forearm),\n])",
            "v.ron",
        )
        .unwrap_err();
        assert_eq!(
            (err.line, err.field.as_deref()),
            (Some(3), Some("sources.bone")),
            "{err}"
        );
        assert!(err.message.contains("LeftElbow"), "{err}");
        let err = parse_vmc_config(
            "(sources: [(tracker: \"A\", bone: \"LeftLowerArm\", side: Left, segment: Forearm)])",
            "v.ron",
        )
        .unwrap_err();
        assert!(err.message.contains("not both"), "{err}");
        let err =
            parse_vmc_config("(sources: [(side: Left, segment: Forearm)])", "v.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sources.tracker"), "{err}");
        let err = parse_vmc_config(
            "(sources: [\n (tracker: \"A\", side: Left, segment: Forearm, device_id: 1),\n (tracker: \"B\", side: Left, segment: UpperArm),\n])",
            "v.ron",
        )
        .unwrap_err();
        assert_eq!(
            (err.line, err.field.as_deref()),
            (Some(3), Some("sources.device_id")),
            "{err}"
        );
        let err = parse_vmc_config(
            "(sources: [(tracker: \"A\", side: Left, segment: Forearm), (tracker: \"A\", side: Right, segment: Forearm)])",
            "v.ron",
        )
        .unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sources.tracker"), "{err}");
        let err = parse_vmc_config(
            "(sources: [(bone: \"LeftLowerArm\", side: Left, segment: Forearm, bone_axis: (0.0, 1.0, 0.0))])",
            "v.ron",
        )
        .unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sources.bone_axis"), "{err}");
        let err = parse_vmc_config(
            "(sources: [(tracker: \"A\", side: Left, segment: Forearm, bone_axis: (0.0, 0.0, 0.0))])",
            "v.ron",
        )
        .unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sources.bone_axis"), "{err}");
        let err = parse_vmc_config("(bind: \"x\", sourcs: [])", "v.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("sourcs"), "{err}");
    }
}
