//! SlimeVR trackers over UDP: the server side of the SlimeVR tracker protocol, so SlimeVR's Wi-Fi
//! IMU trackers stream their orientations to limbfuse as they would to the SlimeVR server.
//!
//! Two layers:
//!
//! - a pure codec, no sockets: [`parse`] a datagram into a [`TrackerPacket`], [`encode`] one (for
//!   test trackers), and the server's packets ([`handshake_reply`], [`server_heartbeat`],
//!   [`sensor_info_ack`], [`discovery_packet`]);
//! - a blocking [`SlimeVrServer`] on a [`UdpSocket`]: it sends the discovery packet while no
//!   tracker is active (trackers running SlimeVR-Rust's firmware wait for it), answers
//!   handshakes, keeps the trackers alive with heartbeats, keeps per-tracker state by MAC address
//!   (or source address, for a tracker that reports none), counts what it cannot use, and yields
//!   [`TrackerEvent`]s. It is
//!   built to run inside a [`crate::source::ThreadSource`] reader, as
//!   [`crate::udp::UdpSkeletonReceiver`] is: [`crate::source::slimevr_trackers`] does, turning
//!   the readings into samples for fusion with a [`TrackerSamples`].
//!
//! # The datagram (big-endian)
//!
//! | bytes | field |
//! | --- | --- |
//! | 4 | packet type, `u32` (see [`packet_type`]) |
//! | 8 | packet number, `u64`, counting up from the tracker's handshake |
//! | … | payload, by type |
//!
//! Replies to a tracker follow the same layout with packet number 0, except the handshake reply
//! (byte 3, then the text `Hey OVR =D 5`, zero padded to 64 bytes) and the sensor-info
//! acknowledgement (no packet number). `docs/slimevr.md` has every payload and where it was read.
//!
//! # Frames
//!
//! Rotations are the tracker's own quaternions, `x, y, z, w` as sent, in the tracker's frame, in
//! everything the server yields. One function, [`to_limbfuse_orientation`], turns them into
//! limbfuse's convention, where [`TrackerSamples`] makes [`OrientationSample`]s of them for
//! fusion (the source [`crate::source::slimevr_trackers`]).
//!
//! # Trackers on segments
//!
//! A [`SlimeVrConfig`] (RON, [`load_slimevr_config`]) maps each tracker's sensor, by MAC address
//! (or, for a tracker that sends none, by IP address) and sensor id, to a segment, and gives it a
//! device id:
//!
//! ```
//! use limbfuse::{Segment, Side};
//! use limbfuse_io::slimevr::{DEFAULT_DISCOVERY, parse_slimevr_config};
//!
//! let config = parse_slimevr_config(r#"(
//!     trackers: [
//!         (mac: "0A:BB:00:01:FF:10", side: Left, segment: UpperArm),
//!         (mac: "0A:BB:00:01:FF:11", side: Left, segment: Forearm),
//!         // The extension sensor on the same tracker's second port.
//!         (mac: "0A:BB:00:01:FF:11", sensor: 1, side: Right, segment: Forearm, device_id: 7),
//!         // A tracker that sends no MAC address (SlimeVR-Rust's firmware), by its IP address.
//!         (address: "192.168.1.40", side: Right, segment: UpperArm),
//!     ],
//! )"#, "trackers.ron")?;
//! assert_eq!(config.address, "0.0.0.0:6969");
//! assert_eq!(config.discovery, Some(DEFAULT_DISCOVERY));
//! let placements = config.placements();
//! assert_eq!((placements[1].device_id, placements[1].segment), (1, Segment::Forearm));
//! assert_eq!((placements[2].device_id, placements[2].side), (7, Side::Right));
//! assert_eq!(placements[3].device_id, 3);
//! # Ok::<(), limbfuse_io::config::ConfigFileError>(())
//! ```
//!
//! Nothing a sender does can panic the codec or stop the server: a datagram that is too short,
//! truncated or oversized is counted as malformed, a packet type not read here is counted as
//! unknown, and both are dropped.

use std::collections::{BTreeMap, HashMap};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use limbfuse::fusion::Reset;
use limbfuse::glam::{Quat, Vec3};
use limbfuse::{ConfigError, ImuPlacement, OrientationSample, Segment, SensorEvent, Side};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigFileError, EntryProblem, parse_entries, placements_in_order, read_text};

/// The port SlimeVR trackers send to unless told otherwise.
pub const DEFAULT_PORT: u16 = 6969;
/// The default address: every interface, port 6969. Trackers are on Wi-Fi, not on this machine,
/// so unlike the skeleton receiver's loopback default this listens on the network.
pub const DEFAULT_ADDRESS: &str = "0.0.0.0:6969";
/// The text the handshake reply carries after its first byte; a tracker checks it before it
/// accepts the server.
pub const HANDSHAKE_TEXT: &[u8; 12] = b"Hey OVR =D 5";
/// Length of the handshake reply, zero padded, as the SlimeVR server sends it.
pub const HANDSHAKE_REPLY_LEN: usize = 64;
/// Bytes before every payload: the packet type and the packet number.
pub const HEADER_LEN: usize = 12;
/// The largest datagram the server accepts: what fits one Ethernet frame (1500 bytes less the IPv4
/// and UDP headers). Trackers send far less.
pub const MAX_DATAGRAM: usize = 1472;
/// The most trackers the server keeps: a handshake with a new MAC address (or from a new address,
/// without one) beyond it is not answered and is counted ([`SlimeVrCounters::refused`]), so
/// someone on the network making up trackers cannot grow the server's memory or its heartbeats
/// without bound. A SlimeVR full-body set is about 16 trackers.
pub const MAX_TRACKERS: usize = 64;
/// How often the server sends each tracker a heartbeat. A tracker that hears nothing from the
/// server for 3 s drops the connection and shakes hands again, so this must be well under that.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(500);
/// How often the server sends the discovery packet ([`discovery_packet`]) while no tracker is
/// active: every 2 s, as the SlimeVR server does.
pub const DISCOVERY_INTERVAL: Duration = Duration::from_secs(2);
/// How long a tracker counts as active after its last packet. While one is, the server sends no
/// discovery packet. A streaming tracker sends many packets a second, and an idle one still
/// answers the server's heartbeats twice a second; 3 s is the firmware's own timeout for the
/// server.
pub const ACTIVE_TIMEOUT: Duration = Duration::from_secs(3);
/// Where the discovery packet goes unless the config says otherwise: the IPv4 broadcast address,
/// port 6969, so every tracker on the local network hears it.
///
/// The SlimeVR server sends it to the broadcast address of each of the machine's network
/// interfaces (loopback, point-to-point and virtual ones left out), on its own port. This address
/// reaches the network of the machine's default route; on a machine with several networks, give
/// the trackers' network's own broadcast address (`"192.168.1.255:6969"`) in
/// [`SlimeVrConfig::discovery`].
pub const DEFAULT_DISCOVERY: SocketAddr =
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::BROADCAST, DEFAULT_PORT));
/// The firmware text of SlimeVR-Rust's firmware (the `firmware` field of its handshake).
pub const SLIMEVR_RUST_FIRMWARE: &str = "SlimeVR-Rust";

/// Packet type numbers (the first four bytes of a datagram).
pub mod packet_type {
    /// Tracker to server: "still here". Server to tracker it is [`SERVER_HEARTBEAT`].
    pub const HEARTBEAT: u32 = 0;
    /// Server to tracker: discovery, "a server is here" (the same number as a tracker's
    /// heartbeat, the other way). A tracker running SlimeVR-Rust's firmware sends its handshake
    /// only when it gets one.
    pub const DISCOVERY: u32 = 0;
    /// Server to tracker: a heartbeat the tracker answers with [`HEARTBEAT`]. (Tracker to
    /// server, 1 is the deprecated first rotation packet, not read here.)
    pub const SERVER_HEARTBEAT: u32 = 1;
    /// Tracker to server: board, IMU, firmware and MAC address.
    pub const HANDSHAKE: u32 = 3;
    /// Acceleration of one sensor.
    pub const ACCELERATION: u32 = 4;
    /// Ping from the server, echoed by the tracker.
    pub const PING_PONG: u32 = 10;
    /// Battery voltage and level.
    pub const BATTERY_LEVEL: u32 = 12;
    /// One sensor's status and type; the server acknowledges it.
    pub const SENSOR_INFO: u32 = 15;
    /// Rotation of one sensor, with its data type and accuracy.
    pub const ROTATION_DATA: u32 = 17;
    /// A button on the tracker asking for a reset or a pause.
    pub const USER_ACTION: u32 = 21;
    /// Several packets in one datagram; sent only to a server that advertised support for it
    /// (this one does not).
    pub const BUNDLE: u32 = 100;
}

/// A tracker's MAC address: what identifies it across reconnections and new IP addresses, and
/// what the config names it by (written `AA:BB:CC:DD:EE:FF`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MacAddress(pub [u8; 6]);

impl std::fmt::Display for MacAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [a, b, c, d, e, g] = self.0;
        write!(f, "{a:02X}:{b:02X}:{c:02X}:{d:02X}:{e:02X}:{g:02X}")
    }
}

impl serde::Serialize for MacAddress {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Written in a config as the text `"AA:BB:CC:DD:EE:FF"`; a malformed one is an error at its
/// place in the file.
impl<'de> serde::Deserialize<'de> for MacAddress {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<MacAddress, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

impl std::str::FromStr for MacAddress {
    type Err = String;

    /// Reads `AA:BB:CC:DD:EE:FF` (either case, `:` or `-` between the bytes).
    fn from_str(s: &str) -> Result<MacAddress, String> {
        let parts: Vec<&str> = s.split([':', '-']).collect();
        let mut mac = [0u8; 6];
        if parts.len() != 6 {
            return Err(format!("{s:?} is not a MAC address like AA:BB:CC:DD:EE:FF"));
        }
        for (byte, part) in mac.iter_mut().zip(&parts) {
            if part.len() != 2 || !part.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(format!("{s:?} is not a MAC address like AA:BB:CC:DD:EE:FF"));
            }
            *byte = u8::from_str_radix(part, 16)
                .map_err(|_| format!("{s:?} is not a MAC address like AA:BB:CC:DD:EE:FF"))?;
        }
        Ok(MacAddress(mac))
    }
}

/// What a tracker says about itself when it looks for a server.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Handshake {
    /// Board type, the firmware's number for it.
    pub board: u32,
    /// IMU type of the first sensor, the firmware's number for it (newer firmware describes each
    /// sensor in a [`SensorInfo`] instead).
    pub imu: u32,
    /// Microcontroller type, the firmware's number for it.
    pub mcu: u32,
    /// Protocol version the firmware speaks.
    pub protocol_version: u32,
    /// Firmware version text, e.g. `"0.5.3"`; empty for the legacy owoTrack app.
    pub firmware: String,
    /// The MAC address; `None` when the tracker sent none or sent all zeros.
    pub mac: Option<MacAddress>,
}

impl Handshake {
    /// Which firmware sent it, as far as its firmware text tells: [`FirmwareFamily::Rust`] for
    /// SlimeVR-Rust's (the text [`SLIMEVR_RUST_FIRMWARE`]), else [`FirmwareFamily::Cpp`].
    pub fn family(&self) -> FirmwareFamily {
        FirmwareFamily::of(&self.firmware)
    }
}

/// The firmware a tracker runs, where it matters to the protocol: the two families number a
/// sensor's status differently ([`SensorStatus::from_wire`]).
///
/// Told from the handshake's firmware text. SlimeVR-Rust's firmware sends the text
/// [`SLIMEVR_RUST_FIRMWARE`]; the C++ firmware (SlimeVR-Tracker-ESP) sends its build's version,
/// which is a release tag, a branch name, `git-` and a commit, or `UNKNOWN`, and the owoTrack app
/// sends none. Any text but SlimeVR-Rust's is taken for the C++ firmware's numbering, as the
/// SlimeVR server takes every tracker's: a firmware that numbers statuses as SlimeVR-Rust does
/// under another name has its statuses read wrongly (its readings are not affected).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FirmwareFamily {
    /// SlimeVR-Tracker-ESP, the C++ firmware, and anything not known to be SlimeVR-Rust's:
    /// sensor status 0 offline, 1 ok, 2 error.
    Cpp,
    /// SlimeVR-Rust's firmware: sensor status 0 ok, 1 offline (its protocol crate's numbering).
    Rust,
}

impl FirmwareFamily {
    /// The family of a handshake's firmware text.
    ///
    /// ```
    /// use limbfuse_io::slimevr::FirmwareFamily;
    ///
    /// assert_eq!(FirmwareFamily::of("SlimeVR-Rust"), FirmwareFamily::Rust);
    /// assert_eq!(FirmwareFamily::of("0.5.3"), FirmwareFamily::Cpp);
    /// assert_eq!(FirmwareFamily::of(""), FirmwareFamily::Cpp);
    /// ```
    pub fn of(firmware: &str) -> FirmwareFamily {
        // Its exact text today; a version appended later would still begin with it.
        if firmware.starts_with(SLIMEVR_RUST_FIRMWARE) {
            FirmwareFamily::Rust
        } else {
            FirmwareFamily::Cpp
        }
    }
}

/// What a rotation packet's quaternion is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationKind {
    /// The sensor's fused orientation (data type 1): what trackers stream.
    Normal,
    /// A magnetometer correction (data type 2); the SlimeVR server does not use it either.
    Correction,
    /// A data type not known here.
    Other(u8),
}

impl RotationKind {
    fn from_byte(b: u8) -> RotationKind {
        match b {
            1 => RotationKind::Normal,
            2 => RotationKind::Correction,
            other => RotationKind::Other(other),
        }
    }

    fn to_byte(self) -> u8 {
        match self {
            RotationKind::Normal => 1,
            RotationKind::Correction => 2,
            RotationKind::Other(b) => b,
        }
    }
}

/// A request the wearer made with the tracker's button.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UserAction {
    /// Full reset (2).
    ResetFull,
    /// Yaw reset (3).
    ResetYaw,
    /// Mounting reset (4).
    ResetMounting,
    /// Pause or resume tracking (5).
    PauseTracking,
    /// An action number not known here.
    Other(u8),
}

impl UserAction {
    /// The reset this action asks for: full, yaw or mounting; `None` for a pause or an action not
    /// known here.
    pub fn reset(self) -> Option<Reset> {
        match self {
            UserAction::ResetFull => Some(Reset::Full),
            UserAction::ResetYaw => Some(Reset::Yaw),
            UserAction::ResetMounting => Some(Reset::Mounting),
            UserAction::PauseTracking | UserAction::Other(_) => None,
        }
    }

    fn from_byte(b: u8) -> UserAction {
        match b {
            2 => UserAction::ResetFull,
            3 => UserAction::ResetYaw,
            4 => UserAction::ResetMounting,
            5 => UserAction::PauseTracking,
            other => UserAction::Other(other),
        }
    }

    fn to_byte(self) -> u8 {
        match self {
            UserAction::ResetFull => 2,
            UserAction::ResetYaw => 3,
            UserAction::ResetMounting => 4,
            UserAction::PauseTracking => 5,
            UserAction::Other(b) => b,
        }
    }
}

/// A sensor's state as its tracker reports it.
///
/// The number on the wire depends on the firmware ([`SensorStatus::from_wire`]): the C++ firmware
/// numbers them 0 offline, 1 ok, 2 error; SlimeVR-Rust's, 0 ok, 1 offline. [`parse`] knows no
/// firmware and reads the C++ numbering; the [`SlimeVrServer`] reads each tracker's by the
/// firmware its handshake names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorStatus {
    /// Not present or not working (C++ firmware 0, SlimeVR-Rust 1).
    Offline,
    /// Working (C++ firmware 1, SlimeVR-Rust 0).
    Ok,
    /// Failed (C++ firmware 2; SlimeVR-Rust has none).
    Error,
    /// A status number not known here (the number as sent).
    Other(u8),
}

impl SensorStatus {
    fn from_byte(b: u8) -> SensorStatus {
        SensorStatus::from_wire(b, FirmwareFamily::Cpp)
    }

    /// The status's number on the wire, as the C++ firmware numbers it (what [`encode`] and
    /// [`sensor_info_ack`] write).
    pub fn to_byte(self) -> u8 {
        self.to_wire(FirmwareFamily::Cpp)
    }

    /// The status a sensor-info packet's number means, from a tracker of this firmware family.
    ///
    /// ```
    /// use limbfuse_io::slimevr::{FirmwareFamily, SensorStatus};
    ///
    /// assert_eq!(SensorStatus::from_wire(1, FirmwareFamily::Cpp), SensorStatus::Ok);
    /// assert_eq!(SensorStatus::from_wire(0, FirmwareFamily::Rust), SensorStatus::Ok);
    /// assert_eq!(SensorStatus::from_wire(1, FirmwareFamily::Rust), SensorStatus::Offline);
    /// assert_eq!(SensorStatus::from_wire(2, FirmwareFamily::Rust), SensorStatus::Other(2));
    /// ```
    pub fn from_wire(b: u8, family: FirmwareFamily) -> SensorStatus {
        match (family, b) {
            (FirmwareFamily::Cpp, 0) | (FirmwareFamily::Rust, 1) => SensorStatus::Offline,
            (FirmwareFamily::Cpp, 1) | (FirmwareFamily::Rust, 0) => SensorStatus::Ok,
            (FirmwareFamily::Cpp, 2) => SensorStatus::Error,
            (_, other) => SensorStatus::Other(other),
        }
    }

    /// The status's number on the wire for a tracker of this firmware family (the inverse of
    /// [`SensorStatus::from_wire`]; [`SensorStatus::Error`] is SlimeVR-Rust's offline, the
    /// nearest it has).
    pub fn to_wire(self, family: FirmwareFamily) -> u8 {
        match (family, self) {
            (FirmwareFamily::Cpp, SensorStatus::Offline) => 0,
            (FirmwareFamily::Cpp, SensorStatus::Ok) => 1,
            (FirmwareFamily::Cpp, SensorStatus::Error) => 2,
            (FirmwareFamily::Rust, SensorStatus::Ok) => 0,
            (FirmwareFamily::Rust, SensorStatus::Offline | SensorStatus::Error) => 1,
            (_, SensorStatus::Other(b)) => b,
        }
    }
}

/// One sensor of a tracker, as its tracker describes it (a tracker can carry several IMUs: an
/// extension sensor on a second port, for instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorInfo {
    /// The sensor's id on its tracker, 0 for the first.
    pub sensor_id: u8,
    /// Its state: as the tracker's firmware numbers it, in what the [`SlimeVrServer`] yields; as
    /// the C++ firmware does, in what [`parse`] returns ([`SensorStatus::from_wire`]).
    pub status: SensorStatus,
    /// Its IMU type, the firmware's number for it, where sent.
    pub imu: Option<u8>,
}

/// One decoded packet from a tracker.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackerPacket {
    /// A tracker looking for a server; answer with [`handshake_reply`].
    Handshake(Handshake),
    /// "Still here", the answer to [`server_heartbeat`].
    Heartbeat,
    /// A sensor's orientation, in the tracker's frame (see the module docs).
    Rotation {
        /// The sensor on its tracker.
        sensor_id: u8,
        /// What the quaternion is.
        kind: RotationKind,
        /// The quaternion, as sent (not normalized, not converted).
        rotation: Quat,
        /// The firmware's accuracy or calibration byte.
        accuracy: u8,
    },
    /// A sensor's acceleration, in the tracker's frame, as the firmware sends it.
    Acceleration {
        /// The sensor on its tracker (0 where the packet carries none, as from owoTrack).
        sensor_id: u8,
        /// The acceleration.
        accel: Vec3,
    },
    /// The tracker's battery.
    Battery {
        /// Charge as a fraction, 0 to 1.
        level: f32,
        /// Voltage, where sent (older firmware sends only the level).
        voltage: Option<f32>,
    },
    /// The wearer pressed the tracker's button.
    UserAction {
        /// What they asked for.
        action: UserAction,
    },
    /// A sensor's status; answer with [`sensor_info_ack`] or the tracker sends it again.
    SensorInfo(SensorInfo),
    /// A ping's echo.
    PingPong {
        /// The id the server sent.
        id: u32,
    },
    /// A well-formed packet of a type not read here (temperature, signal strength, feature
    /// flags, bundles, anything newer).
    Other {
        /// Its type number.
        packet_type: u32,
    },
}

/// Why a datagram is no tracker packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MalformedPacket {
    /// The packet type, where the header was complete.
    pub packet_type: Option<u32>,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for MalformedPacket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.packet_type {
            Some(t) => write!(f, "packet type {t}: {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for MalformedPacket {}

/// Reads big-endian fields off a datagram without ever indexing past its end.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.at)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).ok_or("length overflow")?;
        let slice = self.bytes.get(self.at..end).ok_or_else(|| {
            format!(
                "ends at byte {} before its {what} ({n} bytes)",
                self.bytes.len()
            )
        })?;
        self.at = end;
        Ok(slice)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.array::<1>(what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_be_bytes(self.array(what)?))
    }

    fn f32(&mut self, what: &str) -> Result<f32, String> {
        Ok(f32::from_be_bytes(self.array(what)?))
    }
}

/// Decodes one datagram from a tracker, dropping its packet number (see [`parse_numbered`]).
///
/// ```
/// use limbfuse::glam::Quat;
/// use limbfuse_io::slimevr::{RotationKind, TrackerPacket, encode, parse};
///
/// let packet = TrackerPacket::Rotation {
///     sensor_id: 1,
///     kind: RotationKind::Normal,
///     rotation: Quat::from_xyzw(0.0, 0.6, 0.0, 0.8),
///     accuracy: 0,
/// };
/// assert_eq!(parse(&encode(7, &packet))?, packet);
/// assert!(parse(b"garbage").is_err());
/// # Ok::<(), limbfuse_io::slimevr::MalformedPacket>(())
/// ```
///
/// # Errors
///
/// The datagram is shorter than its header or than its packet type's payload, or a handshake's
/// firmware text runs past its end. Bytes after a payload are ignored (newer firmware appends
/// fields), and a packet type not read here is [`TrackerPacket::Other`], not an error.
pub fn parse(datagram: &[u8]) -> Result<TrackerPacket, MalformedPacket> {
    parse_numbered(datagram).map(|(_, packet)| packet)
}

/// Decodes one datagram from a tracker with its packet number (see [`parse`]).
///
/// # Errors
///
/// As [`parse`].
pub fn parse_numbered(datagram: &[u8]) -> Result<(u64, TrackerPacket), MalformedPacket> {
    if datagram.len() < HEADER_LEN {
        return Err(MalformedPacket {
            packet_type: None,
            message: format!(
                "{} bytes, shorter than the {HEADER_LEN}-byte header",
                datagram.len()
            ),
        });
    }
    let mut cursor = Cursor {
        bytes: datagram,
        at: 0,
    };
    let header = (|| -> Result<(u32, u64), String> {
        let packet_type = cursor.u32("packet type")?;
        let number = u64::from_be_bytes(cursor.array("packet number")?);
        Ok((packet_type, number))
    })();
    let (packet_type, number) = header.map_err(|message| MalformedPacket {
        packet_type: None,
        message,
    })?;
    let packet = payload(packet_type, &mut cursor).map_err(|message| MalformedPacket {
        packet_type: Some(packet_type),
        message,
    })?;
    Ok((number, packet))
}

fn payload(ty: u32, c: &mut Cursor<'_>) -> Result<TrackerPacket, String> {
    use self::packet_type as t;
    Ok(match ty {
        t::HEARTBEAT => TrackerPacket::Heartbeat,
        t::HANDSHAKE => TrackerPacket::Handshake(handshake(c)?),
        t::ACCELERATION => {
            let accel = Vec3::new(c.f32("x")?, c.f32("y")?, c.f32("z")?);
            // The owoTrack app sends no sensor id; its one sensor is 0.
            let sensor_id = if c.remaining() > 0 {
                c.u8("sensor id")?
            } else {
                0
            };
            TrackerPacket::Acceleration { sensor_id, accel }
        }
        t::PING_PONG => TrackerPacket::PingPong {
            id: c.u32("ping id")?,
        },
        t::BATTERY_LEVEL => {
            let first = c.f32("battery voltage")?;
            // Older firmware sends the level alone.
            if c.remaining() >= 4 {
                TrackerPacket::Battery {
                    voltage: Some(first),
                    level: c.f32("battery level")?,
                }
            } else {
                TrackerPacket::Battery {
                    voltage: None,
                    level: first,
                }
            }
        }
        t::SENSOR_INFO => {
            let sensor_id = c.u8("sensor id")?;
            let status = SensorStatus::from_byte(c.u8("sensor status")?);
            // Sensor type, config bits, calibration, position, data type and rates follow in
            // newer firmware; only the type is read.
            let imu = if c.remaining() > 0 {
                Some(c.u8("sensor type")?)
            } else {
                None
            };
            TrackerPacket::SensorInfo(SensorInfo {
                sensor_id,
                status,
                imu,
            })
        }
        t::ROTATION_DATA => {
            let sensor_id = c.u8("sensor id")?;
            let kind = RotationKind::from_byte(c.u8("data type")?);
            let (x, y, z, w) = (c.f32("x")?, c.f32("y")?, c.f32("z")?, c.f32("w")?);
            let accuracy = c.u8("accuracy")?;
            TrackerPacket::Rotation {
                sensor_id,
                kind,
                rotation: Quat::from_xyzw(x, y, z, w),
                accuracy,
            }
        }
        t::USER_ACTION => TrackerPacket::UserAction {
            action: UserAction::from_byte(c.u8("action")?),
        },
        other => TrackerPacket::Other { packet_type: other },
    })
}

fn handshake(c: &mut Cursor<'_>) -> Result<Handshake, String> {
    // Every field is optional from the end, as the SlimeVR server reads it: old firmware and the
    // owoTrack app send fewer of them.
    let opt_u32 = |c: &mut Cursor<'_>, what: &str| -> Result<u32, String> {
        if c.remaining() >= 4 {
            c.u32(what)
        } else {
            Ok(0)
        }
    };
    let board = opt_u32(c, "board type")?;
    let imu = opt_u32(c, "IMU type")?;
    let mcu = opt_u32(c, "MCU type")?;
    if c.remaining() >= 12 {
        // Three legacy IMU-info words, always zero.
        c.take(12, "legacy IMU info")?;
    }
    let protocol_version = opt_u32(c, "protocol version")?;
    let firmware = if c.remaining() > 0 {
        let len = usize::from(c.u8("firmware length")?);
        let text = c.take(len, "firmware version")?;
        // ASCII in practice; read byte by byte as Latin-1 so no byte is an error, and stop at a
        // NUL as the SlimeVR server does.
        text.iter()
            .take_while(|&&b| b != 0)
            .map(|&b| char::from(b))
            .collect()
    } else {
        String::new()
    };
    let mac = if c.remaining() >= 6 {
        Some(MacAddress(c.array("MAC address")?)).filter(|m| m.0 != [0; 6])
    } else {
        None
    };
    Ok(Handshake {
        board,
        imu,
        mcu,
        protocol_version,
        firmware,
        mac,
    })
}

fn header(packet_type: u32, number: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(40);
    out.extend_from_slice(&packet_type.to_be_bytes());
    out.extend_from_slice(&number.to_be_bytes());
    out
}

/// Encodes a packet as a tracker sends it, numbered `number` (what test trackers and simulators
/// need; the server itself only parses).
///
/// [`parse`] reads back what this writes, with two exceptions: a firmware text is cut to 255
/// bytes and a character outside Latin-1 becomes `?`; an [`TrackerPacket::Other`] has no payload.
pub fn encode(number: u64, packet: &TrackerPacket) -> Vec<u8> {
    use self::packet_type as t;
    let f32s = |out: &mut Vec<u8>, values: &[f32]| {
        for v in values {
            out.extend_from_slice(&v.to_be_bytes());
        }
    };
    match packet {
        TrackerPacket::Handshake(h) => {
            let mut out = header(t::HANDSHAKE, number);
            for word in [h.board, h.imu, h.mcu, 0, 0, 0, h.protocol_version] {
                out.extend_from_slice(&word.to_be_bytes());
            }
            let firmware: Vec<u8> = h
                .firmware
                .chars()
                .map(|ch| u8::try_from(u32::from(ch)).unwrap_or(b'?'))
                .take(255)
                .collect();
            // At most 255 by the `take` above.
            out.push(firmware.len() as u8);
            out.extend_from_slice(&firmware);
            out.extend_from_slice(&h.mac.map_or([0; 6], |m| m.0));
            out
        }
        TrackerPacket::Heartbeat => header(t::HEARTBEAT, number),
        TrackerPacket::Rotation {
            sensor_id,
            kind,
            rotation,
            accuracy,
        } => {
            let mut out = header(t::ROTATION_DATA, number);
            out.extend_from_slice(&[*sensor_id, kind.to_byte()]);
            f32s(&mut out, &rotation.to_array());
            out.push(*accuracy);
            out
        }
        TrackerPacket::Acceleration { sensor_id, accel } => {
            let mut out = header(t::ACCELERATION, number);
            f32s(&mut out, &accel.to_array());
            out.push(*sensor_id);
            out
        }
        TrackerPacket::Battery { level, voltage } => {
            let mut out = header(t::BATTERY_LEVEL, number);
            match voltage {
                Some(v) => f32s(&mut out, &[*v, *level]),
                None => f32s(&mut out, &[*level]),
            }
            out
        }
        TrackerPacket::UserAction { action } => {
            let mut out = header(t::USER_ACTION, number);
            out.push(action.to_byte());
            out
        }
        TrackerPacket::SensorInfo(info) => {
            let mut out = header(t::SENSOR_INFO, number);
            out.extend_from_slice(&[info.sensor_id, info.status.to_byte()]);
            out.extend(info.imu);
            out
        }
        TrackerPacket::PingPong { id } => {
            let mut out = header(t::PING_PONG, number);
            out.extend_from_slice(&id.to_be_bytes());
            out
        }
        TrackerPacket::Other { packet_type } => header(*packet_type, number),
    }
}

/// The server's answer to a handshake: byte 3, [`HANDSHAKE_TEXT`], zeros to
/// [`HANDSHAKE_REPLY_LEN`] bytes. A tracker takes the address it came from as the server's and
/// starts streaming to it.
pub fn handshake_reply() -> Vec<u8> {
    let mut out = vec![0u8; HANDSHAKE_REPLY_LEN];
    out[0] = 3;
    out[1..1 + HANDSHAKE_TEXT.len()].copy_from_slice(HANDSHAKE_TEXT);
    out
}

/// Whether `datagram` is a handshake reply (what a test tracker waits for).
pub fn is_handshake_reply(datagram: &[u8]) -> bool {
    datagram.first() == Some(&3) && datagram.get(1..13) == Some(HANDSHAKE_TEXT.as_slice())
}

/// The server's heartbeat: type [`packet_type::SERVER_HEARTBEAT`], packet number 0. A tracker
/// answers with a [`TrackerPacket::Heartbeat`], and counts it as a sign of life of the server.
pub fn server_heartbeat() -> Vec<u8> {
    header(packet_type::SERVER_HEARTBEAT, 0)
}

/// The server's discovery packet: type [`packet_type::DISCOVERY`] (0), packet number 0, no
/// payload: 12 bytes, as the SlimeVR server sends it. A tracker running SlimeVR-Rust's firmware
/// answers it with its handshake, sent to the discovery's source address (to port 6969 of it,
/// whatever port the discovery came from); the C++ firmware ignores it (it finds the server by
/// broadcasting its handshake). SlimeVR-Rust's parser refuses a packet with bytes past its
/// payload, so nothing may follow the header.
pub fn discovery_packet() -> Vec<u8> {
    header(packet_type::DISCOVERY, 0)
}

/// Whether `datagram` is a discovery packet (what a test tracker waits for).
pub fn is_discovery(datagram: &[u8]) -> bool {
    datagram == discovery_packet().as_slice()
}

/// The server's acknowledgement of a sensor-info packet: type 15, then the sensor id and the
/// status it acknowledges, with no packet number (the layout the firmware reads). Without it a
/// tracker repeats its sensor info every second.
pub fn sensor_info_ack(sensor_id: u8, status: SensorStatus) -> Vec<u8> {
    let mut out = packet_type::SENSOR_INFO.to_be_bytes().to_vec();
    out.extend_from_slice(&[sensor_id, status.to_byte()]);
    out
}

/// How the server knows a tracker: by its MAC address, or by its source address when it sent
/// none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackerKey {
    /// The tracker's MAC address (what the config maps to segments).
    Mac(MacAddress),
    /// The address it sends from, for a tracker that reports no MAC address.
    Address(SocketAddr),
}

impl std::fmt::Display for TrackerKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrackerKey::Mac(mac) => write!(f, "{mac}"),
            TrackerKey::Address(addr) => write!(f, "{addr}"),
        }
    }
}

/// One measurement of one sensor, stamped on arrival.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerReading {
    /// The tracker.
    pub tracker: TrackerKey,
    /// The sensor on it.
    pub sensor_id: u8,
    /// Session seconds when the datagram arrived (the protocol carries no device time).
    pub timestamp: f64,
    /// The orientation, in the tracker's frame, from a rotation packet.
    pub rotation: Option<Quat>,
    /// The acceleration, in the tracker's frame, from an acceleration packet.
    pub accel: Option<Vec3>,
}

/// What the server hands on.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackerEvent {
    /// A tracker shook hands (new, from a new address, or again because a reply was lost).
    Connected {
        /// The tracker.
        tracker: TrackerKey,
        /// Where it sends from.
        address: SocketAddr,
        /// What it said.
        handshake: Handshake,
    },
    /// A rotation or an acceleration.
    Reading(TrackerReading),
    /// A sensor's status changed or was repeated (read by the tracker's firmware family,
    /// [`Handshake::family`]).
    Sensor {
        /// The tracker.
        tracker: TrackerKey,
        /// The sensor.
        info: SensorInfo,
    },
    /// The tracker's battery.
    Battery {
        /// The tracker.
        tracker: TrackerKey,
        /// Charge as a fraction, 0 to 1.
        level: f32,
        /// Voltage, where sent.
        voltage: Option<f32>,
    },
    /// The wearer pressed the tracker's button.
    UserAction {
        /// The tracker.
        tracker: TrackerKey,
        /// What they asked for.
        action: UserAction,
    },
}

/// Counts the server keeps, readable from another thread (a source's status).
#[derive(Debug, Default)]
pub struct SlimeVrCounters {
    /// Datagrams received.
    pub datagrams: AtomicU64,
    /// Readings handed on.
    pub readings: AtomicU64,
    /// Datagrams that are no tracker packet (too short, truncated, oversized), and readings with
    /// non-finite values.
    pub malformed: AtomicU64,
    /// Well-formed packets of a type not read here.
    pub unknown: AtomicU64,
    /// Packets other than a handshake from an address that has not shaken hands.
    pub strangers: AtomicU64,
    /// Packets numbered at or below one already taken from the same tracker (reordered or
    /// repeated by the network). A packet numbered 0 is never one: it starts the count again.
    pub out_of_order: AtomicU64,
    /// Handshakes of new trackers once [`MAX_TRACKERS`] are known, not answered.
    pub refused: AtomicU64,
    /// Discovery packets sent.
    pub discoveries: AtomicU64,
    /// The server's own discovery packets heard back: a broadcast reaches every socket on its
    /// port, the sender's own too. Dropped, and not counted in [`SlimeVrCounters::rejected`]:
    /// nothing is wrong.
    pub echoes: AtomicU64,
}

impl SlimeVrCounters {
    /// Everything that was received and dropped: what a source reports as malformed.
    pub fn rejected(&self) -> u64 {
        [
            &self.malformed,
            &self.unknown,
            &self.strangers,
            &self.out_of_order,
            &self.refused,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// What the server knows of one tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerState {
    /// How it is known.
    pub key: TrackerKey,
    /// Where it last shook hands from; replies go there.
    pub address: SocketAddr,
    /// Its last handshake.
    pub handshake: Handshake,
    /// Its sensors, by id, as last reported in sensor-info packets.
    pub sensors: BTreeMap<u8, SensorInfo>,
    /// Its battery, as last reported: level (0 to 1) and voltage.
    pub battery: Option<(f32, Option<f32>)>,
    /// Packets taken from it since its handshake.
    pub packets: u64,
    /// When its last datagram arrived (the server's clock: [`SlimeVrServer::poll_at`]); it is
    /// active, and no discovery packet is sent, until [`ACTIVE_TIMEOUT`] after.
    pub last_heard: Instant,
    /// The highest packet number taken since its handshake.
    last_number: Option<u64>,
}

impl TrackerState {
    /// Its firmware family, which says how its sensors' statuses are numbered.
    pub fn family(&self) -> FirmwareFamily {
        self.handshake.family()
    }

    /// Whether it counts as active at `now`: heard from less than [`ACTIVE_TIMEOUT`] before.
    pub fn is_active(&self, now: Instant) -> bool {
        now.saturating_duration_since(self.last_heard) < ACTIVE_TIMEOUT
    }
}

/// The server side of the SlimeVR protocol on one UDP socket, blocking.
///
/// Call [`SlimeVrServer::poll_once`] in a loop (or [`SlimeVrServer::run`]) on a thread of its
/// own: each call waits up to the socket's read timeout (50 ms) for one datagram, answers it where
/// the protocol asks for an answer, and sends the trackers their heartbeats when due, and the
/// discovery packet when due ([`SlimeVrServer::with_discovery`]).
///
/// # Discovery
///
/// Trackers running SlimeVR-Rust's firmware send their handshake only when a discovery packet
/// ([`discovery_packet`]) reaches them. With a discovery address set, the server sends one there
/// at its first poll and then every [`DISCOVERY_INTERVAL`] while no tracker is active (none heard
/// from in the last [`ACTIVE_TIMEOUT`]), as the SlimeVR server does. So, as with the SlimeVR
/// server, a SlimeVR-Rust tracker switched on while another tracker streams is not discovered
/// until every tracker has been silent for [`ACTIVE_TIMEOUT`]: switch such trackers on before
/// the others, or all together. Trackers of the C++ firmware find the server themselves, by
/// broadcasting their handshake, and ignore discovery packets.
#[derive(Debug)]
pub struct SlimeVrServer {
    socket: UdpSocket,
    trackers: Vec<TrackerState>,
    by_address: HashMap<SocketAddr, usize>,
    counters: Arc<SlimeVrCounters>,
    buffer: Vec<u8>,
    last_heartbeat: Option<Instant>,
    discovery: Option<SocketAddr>,
    last_discovery: Option<Instant>,
}

/// Where a server bound to `local` sends discovery packets asked to go to `to`: nowhere, when it
/// is bound to a loopback address and `to` is not one (a tracker elsewhere could not reach a
/// server only this machine can reach, so the packet would be noise on the network).
pub fn discovery_target(local: SocketAddr, to: Option<SocketAddr>) -> Option<SocketAddr> {
    to.filter(|to| !local.ip().is_loopback() || to.ip().is_loopback())
}

impl SlimeVrServer {
    /// Binds `address` ([`DEFAULT_ADDRESS`] for real trackers; `127.0.0.1:0` in tests).
    ///
    /// # Errors
    ///
    /// The address is malformed or cannot be bound (in use: another SlimeVR server?); the message
    /// names it.
    pub fn bind(address: &str) -> Result<SlimeVrServer, String> {
        let addr: SocketAddr = address
            .parse()
            .map_err(|e| format!("{address:?} is not an address like 0.0.0.0:6969: {e}"))?;
        let socket =
            UdpSocket::bind(addr).map_err(|e| format!("cannot listen on UDP {addr}: {e}"))?;
        // Short, so a stop flag is seen promptly and heartbeats go out on time with no traffic.
        socket
            .set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(|e| format!("UDP {addr}: {e}"))?;
        Ok(SlimeVrServer {
            socket,
            trackers: Vec::new(),
            by_address: HashMap::new(),
            counters: Arc::new(SlimeVrCounters::default()),
            buffer: vec![0u8; MAX_DATAGRAM + 1],
            last_heartbeat: None,
            discovery: None,
            last_discovery: None,
        })
    }

    /// Sends the discovery packet to `to` while no tracker is active (see the type's docs);
    /// `None`, the default of [`SlimeVrServer::bind`], sends none. A server bound to a loopback
    /// address sends none to another address ([`discovery_target`]).
    ///
    /// # Errors
    ///
    /// `to` is an IPv6 address and the server listens on IPv4, or the other way round (but for
    /// [`DEFAULT_DISCOVERY`], which a server on IPv6 leaves out), or the socket cannot be allowed
    /// to broadcast.
    pub fn with_discovery(mut self, to: Option<SocketAddr>) -> Result<SlimeVrServer, String> {
        let local = self
            .socket
            .local_addr()
            .map_err(|e| format!("UDP socket: {e}"))?;
        // The default is IPv4's broadcast: a server on IPv6 simply has no default discovery (as
        // before there was any); an address the user wrote in the other family is an error.
        let to = to.filter(|to| *to != DEFAULT_DISCOVERY || local.is_ipv4());
        if let Some(to) = to
            && to.is_ipv4() != local.is_ipv4()
        {
            return Err(format!(
                "cannot send discovery to {to} from UDP {local}: one is IPv4, the other IPv6"
            ));
        }
        self.discovery = discovery_target(local, to);
        if let Some(SocketAddr::V4(to)) = self.discovery
            && local.is_ipv4()
            && !to.ip().is_loopback()
        {
            // Sending to a broadcast address needs SO_BROADCAST; unicast is not affected.
            self.socket
                .set_broadcast(true)
                .map_err(|e| format!("UDP {local}: cannot send broadcasts: {e}"))?;
        }
        Ok(self)
    }

    /// Where discovery packets go, if anywhere.
    pub fn discovery(&self) -> Option<SocketAddr> {
        self.discovery
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The counters, shared: a source reads them from its consumer's thread.
    pub fn counters(&self) -> Arc<SlimeVrCounters> {
        self.counters.clone()
    }

    /// The trackers that have shaken hands, in the order they first did.
    pub fn trackers(&self) -> &[TrackerState] {
        &self.trackers
    }

    /// Waits up to the read timeout for one datagram, handles it, and appends what it yields to
    /// `out`; sends heartbeats and the discovery packet when due. `epoch` is the session's start,
    /// readings are stamped in seconds since it. Returns whether a datagram arrived.
    pub fn poll_once(&mut self, epoch: Instant, out: &mut Vec<TrackerEvent>) -> bool {
        self.poll_with(Instant::now, epoch, out)
    }

    /// As [`SlimeVrServer::poll_once`], on a clock of the caller's: the server takes it to be
    /// `now` throughout, for what is due (heartbeats, discovery), for when a tracker was last
    /// heard from, and for the readings' timestamps (`now` less `epoch`). For tests that step
    /// the clock: the waiting for a datagram is still real.
    pub fn poll_at(&mut self, now: Instant, epoch: Instant, out: &mut Vec<TrackerEvent>) -> bool {
        self.poll_with(|| now, epoch, out)
    }

    fn poll_with(
        &mut self,
        clock: impl Fn() -> Instant,
        epoch: Instant,
        out: &mut Vec<TrackerEvent>,
    ) -> bool {
        self.send_due(clock());
        let (n, from) = match self.socket.recv_from(&mut self.buffer) {
            Ok(received) => received,
            // Timeouts, and the errors a peer's ICMP can raise: nothing to handle.
            Err(_) => return false,
        };
        let at = clock();
        self.counters.datagrams.fetch_add(1, Ordering::Relaxed);
        if n > MAX_DATAGRAM {
            self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            return true;
        }
        if self.is_own_discovery(from, n) {
            self.counters.echoes.fetch_add(1, Ordering::Relaxed);
            return true;
        }
        let timestamp = at.saturating_duration_since(epoch).as_secs_f64();
        match parse_numbered(&self.buffer[..n]) {
            Ok((number, packet)) => self.handle(from, number, packet, at, timestamp, out),
            Err(_) => {
                self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
        }
        true
    }

    /// Whether the `n` bytes received from `from` are this server's own discovery broadcast,
    /// heard back: a discovery packet from this server's port at an address no tracker sends
    /// from.
    fn is_own_discovery(&self, from: SocketAddr, n: usize) -> bool {
        self.discovery.is_some()
            && !self.by_address.contains_key(&from)
            && self
                .local_addr()
                .is_some_and(|local| local.port() == from.port())
            && is_discovery(&self.buffer[..n])
    }

    /// Receives until `stop` is set or `emit` returns `false` (the shape a
    /// [`crate::source::ThreadSource`] reader wants).
    pub fn run(
        &mut self,
        epoch: Instant,
        stop: &AtomicBool,
        mut emit: impl FnMut(TrackerEvent) -> bool,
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

    /// Sends what is due at `now`: heartbeats, the discovery packet.
    fn send_due(&mut self, now: Instant) {
        self.heartbeat_if_due(now);
        self.discover_if_due(now);
    }

    fn heartbeat_if_due(&mut self, now: Instant) {
        if self
            .last_heartbeat
            .is_some_and(|last| now.saturating_duration_since(last) < HEARTBEAT_INTERVAL)
        {
            return;
        }
        self.last_heartbeat = Some(now);
        let beat = server_heartbeat();
        for tracker in &self.trackers {
            // A send that fails (a tracker gone from the network) is not the server's failure.
            let _ = self.socket.send_to(&beat, tracker.address);
        }
    }

    fn discover_if_due(&mut self, now: Instant) {
        let Some(to) = self.discovery else {
            return;
        };
        if self
            .last_discovery
            .is_some_and(|last| now.saturating_duration_since(last) < DISCOVERY_INTERVAL)
            || self.trackers.iter().any(|t| t.is_active(now))
        {
            return;
        }
        self.last_discovery = Some(now);
        // A send that fails (no network yet) is tried again at the next interval.
        if self.socket.send_to(&discovery_packet(), to).is_ok() {
            self.counters.discoveries.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn handle(
        &mut self,
        from: SocketAddr,
        number: u64,
        packet: TrackerPacket,
        at: Instant,
        timestamp: f64,
        out: &mut Vec<TrackerEvent>,
    ) {
        if let TrackerPacket::Handshake(handshake) = packet {
            let Some(key) = self.shake_hands(from, handshake.clone(), at) else {
                self.counters.refused.fetch_add(1, Ordering::Relaxed);
                return;
            };
            // Answered every time: a tracker repeats its handshake until a reply reaches it.
            let _ = self.socket.send_to(&handshake_reply(), from);
            out.push(TrackerEvent::Connected {
                tracker: key,
                address: from,
                handshake,
            });
            return;
        }
        let Some(&index) = self.by_address.get(&from) else {
            self.counters.strangers.fetch_add(1, Ordering::Relaxed);
            return;
        };
        // Any packet is a sign of life, even one not read here.
        self.trackers[index].last_heard = at;
        if let TrackerPacket::Other { .. } = packet {
            // Counted before the sequence check, and not allowed to advance the sequence: a
            // packet this server cannot read must not make it drop the next real ones.
            self.counters.unknown.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let tracker = &mut self.trackers[index];
        // Number 0 starts the count again, as the SlimeVR server takes it: SlimeVR-Rust's
        // firmware, restarted, numbers from 0 without a handshake (it shakes hands only on
        // discovery, and a server that still hears from it sends none).
        if number != 0 && tracker.last_number.is_some_and(|last| number <= last) {
            self.counters.out_of_order.fetch_add(1, Ordering::Relaxed);
            return;
        }
        tracker.last_number = Some(number);
        tracker.packets += 1;
        let key = tracker.key;
        let reading = |sensor_id, rotation, accel| TrackerReading {
            tracker: key,
            sensor_id,
            timestamp,
            rotation,
            accel,
        };
        match packet {
            TrackerPacket::Rotation {
                sensor_id,
                kind,
                rotation,
                ..
            } => {
                if kind != RotationKind::Normal {
                    // Magnetometer corrections and unknown kinds are no orientation.
                    return;
                }
                if !rotation.is_finite() {
                    self.counters.malformed.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                self.counters.readings.fetch_add(1, Ordering::Relaxed);
                out.push(TrackerEvent::Reading(reading(
                    sensor_id,
                    Some(rotation),
                    None,
                )));
            }
            TrackerPacket::Acceleration { sensor_id, accel } => {
                if !accel.is_finite() {
                    self.counters.malformed.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                self.counters.readings.fetch_add(1, Ordering::Relaxed);
                out.push(TrackerEvent::Reading(reading(sensor_id, None, Some(accel))));
            }
            TrackerPacket::Battery { level, voltage } => {
                tracker.battery = Some((level, voltage));
                out.push(TrackerEvent::Battery {
                    tracker: key,
                    level,
                    voltage,
                });
            }
            TrackerPacket::UserAction { action } => {
                out.push(TrackerEvent::UserAction {
                    tracker: key,
                    action,
                });
            }
            TrackerPacket::SensorInfo(sent) => {
                // Acknowledged with the number it sent (`parse` read it as the C++ firmware
                // numbers it); read as its own firmware numbers it.
                let _ = self
                    .socket
                    .send_to(&sensor_info_ack(sent.sensor_id, sent.status), from);
                let info = SensorInfo {
                    status: SensorStatus::from_wire(sent.status.to_byte(), tracker.family()),
                    ..sent
                };
                tracker.sensors.insert(info.sensor_id, info);
                out.push(TrackerEvent::Sensor { tracker: key, info });
            }
            // Signs of life: taken (they advance the sequence), nothing to hand on.
            TrackerPacket::Heartbeat | TrackerPacket::PingPong { .. } => {}
            TrackerPacket::Handshake(_) | TrackerPacket::Other { .. } => {}
        }
    }

    /// Finds or creates the tracker for a handshake from `from`, and points its address there;
    /// `None` for a new tracker when [`MAX_TRACKERS`] are known.
    fn shake_hands(
        &mut self,
        from: SocketAddr,
        handshake: Handshake,
        at: Instant,
    ) -> Option<TrackerKey> {
        let key = handshake
            .mac
            .map_or(TrackerKey::Address(from), TrackerKey::Mac);
        // By MAC first (a tracker that came back with a new IP address), else by address.
        let existing = self
            .trackers
            .iter()
            .position(|t| t.key == key)
            .or_else(|| self.by_address.get(&from).copied());
        let index = match existing {
            Some(i) => {
                let tracker = &mut self.trackers[i];
                self.by_address.remove(&tracker.address);
                tracker.key = key;
                tracker.address = from;
                tracker.handshake = handshake;
                tracker.last_heard = at;
                // A handshake restarts the tracker's packet numbers.
                tracker.last_number = None;
                i
            }
            None if self.trackers.len() >= MAX_TRACKERS => return None,
            None => {
                self.trackers.push(TrackerState {
                    key,
                    address: from,
                    handshake,
                    sensors: BTreeMap::new(),
                    battery: None,
                    packets: 0,
                    last_heard: at,
                    last_number: None,
                });
                self.trackers.len() - 1
            }
        };
        self.by_address.insert(from, index);
        Some(key)
    }
}

/// A tracker's side of the protocol over UDP, as the firmware behaves: it shakes hands until the
/// server answers, then sends packets numbered up from its handshake. For tests, demos and
/// simulators: no real tracker needed to exercise a server.
#[derive(Debug)]
pub struct EmulatedTracker {
    socket: UdpSocket,
    server: SocketAddr,
    number: u64,
}

impl EmulatedTracker {
    /// A tracker on a fresh socket of this machine's loopback interface, sending to `server`.
    ///
    /// # Errors
    ///
    /// The socket cannot be bound or configured.
    pub fn new(server: SocketAddr) -> std::io::Result<EmulatedTracker> {
        let socket = UdpSocket::bind("127.0.0.1:0")?;
        socket.set_read_timeout(Some(Duration::from_millis(5)))?;
        Ok(EmulatedTracker {
            socket,
            server,
            number: 0,
        })
    }

    /// The address it sends from.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Sends `handshake` (packet number 0) until the server's reply comes, every `retry`, for at
    /// most `wait`; returns how long the reply took after the handshake it followed (the last
    /// one sent: a reply to an earlier one would make this shorter, never longer). Packet numbers
    /// start over.
    ///
    /// # Errors
    ///
    /// No reply within `wait`, or the socket fails.
    pub fn shake_hands(
        &mut self,
        handshake: &Handshake,
        retry: Duration,
        wait: Duration,
    ) -> Result<Duration, String> {
        let deadline = Instant::now() + wait;
        let datagram = encode(0, &TrackerPacket::Handshake(handshake.clone()));
        while Instant::now() < deadline {
            let sent = Instant::now();
            self.socket
                .send_to(&datagram, self.server)
                .map_err(|e| format!("cannot send the handshake: {e}"))?;
            let until = (sent + retry).min(deadline);
            while let Some(left) = until.checked_duration_since(Instant::now()) {
                if self.receive(left).is_some_and(|d| is_handshake_reply(&d)) {
                    self.number = 0;
                    return Ok(sent.elapsed());
                }
            }
        }
        Err(format!(
            "no handshake reply from {} within {wait:?}",
            self.server
        ))
    }

    /// Sends one packet, numbered after the last.
    ///
    /// # Errors
    ///
    /// The socket fails.
    pub fn send(&mut self, packet: &TrackerPacket) -> std::io::Result<()> {
        self.number += 1;
        self.socket
            .send_to(&encode(self.number, packet), self.server)
            .map(drop)
    }

    /// Sends raw bytes from the tracker's socket (garbage, for tests).
    ///
    /// # Errors
    ///
    /// The socket fails.
    pub fn send_raw(&self, datagram: &[u8]) -> std::io::Result<()> {
        self.socket.send_to(datagram, self.server).map(drop)
    }

    /// The next datagram from anywhere within `wait`, if any.
    pub fn receive(&self, wait: Duration) -> Option<Vec<u8>> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; MAX_DATAGRAM];
        loop {
            if let Ok((n, _)) = self.socket.recv_from(&mut buf) {
                return Some(buf[..n].to_vec());
            }
            if Instant::now() >= deadline {
                return None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn handshake(mac: Option<[u8; 6]>) -> Handshake {
        Handshake {
            board: 4,
            imu: 10,
            mcu: 2,
            protocol_version: 19,
            firmware: "0.5.3".into(),
            mac: mac.map(MacAddress),
        }
    }

    #[test]
    fn every_packet_round_trips() {
        let packets = [
            TrackerPacket::Handshake(handshake(Some([1, 2, 3, 4, 5, 0xAB]))),
            TrackerPacket::Handshake(handshake(None)),
            TrackerPacket::Heartbeat,
            TrackerPacket::Rotation {
                sensor_id: 1,
                kind: RotationKind::Normal,
                rotation: Quat::from_xyzw(0.1, -0.2, 0.3, 0.927_361_8),
                accuracy: 3,
            },
            TrackerPacket::Rotation {
                sensor_id: 0,
                kind: RotationKind::Correction,
                rotation: Quat::IDENTITY,
                accuracy: 0,
            },
            TrackerPacket::Acceleration {
                sensor_id: 2,
                accel: Vec3::new(0.5, -9.8, 1.25),
            },
            TrackerPacket::Battery {
                level: 0.75,
                voltage: Some(3.9),
            },
            TrackerPacket::Battery {
                level: 0.5,
                voltage: None,
            },
            TrackerPacket::UserAction {
                action: UserAction::ResetYaw,
            },
            TrackerPacket::UserAction {
                action: UserAction::Other(77),
            },
            TrackerPacket::SensorInfo(SensorInfo {
                sensor_id: 1,
                status: SensorStatus::Ok,
                imu: Some(10),
            }),
            TrackerPacket::PingPong { id: 0xDEAD_BEEF },
            TrackerPacket::Other { packet_type: 20 },
        ];
        for (i, packet) in packets.iter().enumerate() {
            let bytes = encode(i as u64 + 40, packet);
            assert_eq!(
                parse_numbered(&bytes),
                Ok((i as u64 + 40, packet.clone())),
                "{packet:?}"
            );
        }
    }

    #[test]
    fn the_layout_is_the_firmwares() {
        let bytes = encode(
            5,
            &TrackerPacket::Rotation {
                sensor_id: 1,
                kind: RotationKind::Normal,
                rotation: Quat::from_xyzw(0.0, 0.0, 0.0, 1.0),
                accuracy: 0,
            },
        );
        // Type 17, number 5, sensor 1, data type 1, x y z w, accuracy.
        assert_eq!(&bytes[..12], &[0, 0, 0, 17, 0, 0, 0, 0, 0, 0, 0, 5]);
        assert_eq!(&bytes[12..14], &[1, 1]);
        assert_eq!(&bytes[26..30], &1.0f32.to_be_bytes());
        assert_eq!(bytes.len(), 31);

        let reply = handshake_reply();
        assert_eq!(reply.len(), 64);
        assert_eq!(&reply[..13], b"\x03Hey OVR =D 5");
        assert!(is_handshake_reply(&reply));
        assert!(!is_handshake_reply(&reply[..10]));
        assert_eq!(server_heartbeat(), [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(sensor_info_ack(1, SensorStatus::Ok), [0, 0, 0, 15, 1, 1]);
    }

    #[test]
    fn short_and_truncated_packets_are_named() {
        assert!(parse(&[0; 11]).unwrap_err().message.contains("11 bytes"));
        let full = encode(
            1,
            &TrackerPacket::Rotation {
                sensor_id: 0,
                kind: RotationKind::Normal,
                rotation: Quat::IDENTITY,
                accuracy: 0,
            },
        );
        let err = parse(&full[..full.len() - 1]).unwrap_err();
        assert_eq!(err.packet_type, Some(17));
        assert!(err.message.contains("accuracy"), "{err}");
        // A firmware length past the end of the handshake.
        let mut hs = encode(0, &TrackerPacket::Handshake(handshake(None)));
        hs.truncate(HEADER_LEN + 28 + 1 + 2);
        assert!(parse(&hs).unwrap_err().message.contains("firmware"));
    }

    #[test]
    fn old_and_new_firmware_layouts_are_read() {
        // The newer firmware appends a tracker type and vendor strings: ignored.
        let mut hs = encode(0, &TrackerPacket::Handshake(handshake(Some([9; 6]))));
        hs.extend_from_slice(&[0, 3, b'a', b'b', b'c']);
        assert_eq!(
            parse(&hs),
            Ok(TrackerPacket::Handshake(handshake(Some([9; 6]))))
        );
        // The owoTrack app's handshake: board, IMU and MCU only.
        let mut owo = header(3, 0);
        for w in [1u32, 2, 3] {
            owo.extend_from_slice(&w.to_be_bytes());
        }
        let TrackerPacket::Handshake(h) = parse(&owo).unwrap() else {
            panic!("not a handshake")
        };
        assert_eq!((h.board, h.imu, h.mcu, h.mac), (1, 2, 3, None));
        assert_eq!(h.firmware, "");
        // Acceleration without a sensor id.
        let mut accel = header(4, 0);
        for v in [1.0f32, 2.0, 3.0] {
            accel.extend_from_slice(&v.to_be_bytes());
        }
        assert_eq!(
            parse(&accel),
            Ok(TrackerPacket::Acceleration {
                sensor_id: 0,
                accel: Vec3::new(1.0, 2.0, 3.0)
            })
        );
    }

    #[test]
    fn the_shipped_trackers_file_is_both_arms() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/slimevr_trackers.ron"
        );
        let config = load_slimevr_config(path).unwrap();
        assert_eq!(config.address, DEFAULT_ADDRESS);
        assert_eq!(config.placements(), ImuPlacement::both_arms());
        assert!(
            config
                .trackers
                .iter()
                .all(|t| t.bone_axis == [1.0, 0.0, 0.0])
        );
    }

    #[test]
    fn readings_become_samples_on_their_device_ids_in_limbfuses_frame() {
        let mac = MacAddress([1, 2, 3, 4, 5, 6]);
        let placement = |sensor, bone_axis| TrackerPlacement {
            bone_axis,
            ..TrackerPlacement::by_mac(mac, sensor, Side::Right, Segment::Forearm)
        };
        let config = SlimeVrConfig::new(
            DEFAULT_ADDRESS,
            vec![placement(0, [1.0, 0.0, 0.0]), placement(1, [0.0, 2.0, 0.0])],
        );
        let mut samples = TrackerSamples::new(config);
        let reading = |sensor_id, t, rotation, accel| {
            TrackerEvent::Reading(TrackerReading {
                tracker: TrackerKey::Mac(mac),
                sensor_id,
                timestamp: t,
                rotation,
                accel,
            })
        };
        let q = Quat::from_rotation_y(0.4);
        // An acceleration waits for its sensor's next rotation.
        assert_eq!(samples.sample(&reading(1, 0.1, None, Some(Vec3::Y))), None);
        let Some(SensorEvent::Orientation(s)) = samples.sample(&reading(1, 0.2, Some(q), None))
        else {
            panic!("a sample")
        };
        assert_eq!((s.device_id, s.timestamp), (1, 0.2));
        // Its bone axis, the tracker's y, is limbfuse's x, in the orientation and the
        // acceleration alike.
        assert!((s.orientation * Vec3::X).distance(q * Vec3::Y) < 1e-6);
        assert!(s.acceleration.unwrap().distance(Vec3::X) < 1e-6);
        let Some(SensorEvent::Orientation(s)) = samples.sample(&reading(0, 0.3, Some(q), None))
        else {
            panic!("a sample")
        };
        assert_eq!((s.device_id, s.orientation, s.acceleration), (0, q, None));
        // Unmapped: another sensor, a tracker known only by its address.
        assert_eq!(samples.sample(&reading(2, 0.4, Some(q), None)), None);
        let stranger = TrackerEvent::Reading(TrackerReading {
            tracker: TrackerKey::Address("127.0.0.1:9".parse().unwrap()),
            sensor_id: 0,
            timestamp: 0.5,
            rotation: Some(q),
            accel: None,
        });
        assert_eq!(samples.sample(&stranger), None);
        assert_eq!(samples.unmapped(), 2);

        // A reset button on a mapped tracker is a reset; elsewhere, or a pause, is none.
        let action = |tracker, action| TrackerEvent::UserAction { tracker, action };
        for (action_byte, reset) in [
            (UserAction::ResetFull, Reset::Full),
            (UserAction::ResetYaw, Reset::Yaw),
            (UserAction::ResetMounting, Reset::Mounting),
        ] {
            assert_eq!(
                samples.reset(&action(TrackerKey::Mac(mac), action_byte)),
                Some(reset)
            );
        }
        assert_eq!(
            samples.reset(&action(TrackerKey::Mac(mac), UserAction::PauseTracking)),
            None
        );
        let other = MacAddress([9; 6]);
        assert_eq!(
            samples.reset(&action(TrackerKey::Mac(other), UserAction::ResetFull)),
            None
        );
        assert_eq!(
            samples.reset(&action(
                TrackerKey::Address("127.0.0.1:9".parse().unwrap()),
                UserAction::ResetFull
            )),
            None
        );
        assert_eq!(
            samples.sample(&action(TrackerKey::Mac(mac), UserAction::ResetYaw)),
            None
        );
    }

    #[test]
    fn a_trackers_file_names_what_is_wrong() {
        let err = parse_slimevr_config(
            "(trackers: [\n  (mac: \"01:02:03:04:05:06\", side: Left, segment: Forearm, bone_axis: (0.0, 0.0, 0.0)),\n])",
            "t.ron",
        )
        .unwrap_err();
        assert_eq!(err.field.as_deref(), Some("trackers.bone_axis"), "{err}");
        let err = parse_slimevr_config(
            "(trackers: [(mac: \"01:02:03:04:05:06\", side: Left, segment: Elbow)])",
            "t.ron",
        )
        .unwrap_err();
        assert!(err.to_string().contains("Elbow"), "{err}");
        let err = parse_slimevr_config(
            "(trackers: [\n (mac: \"01:02:03:04:05:06\", side: Left, segment: Forearm, device_id: 3),\n (mac: \"01:02:03:04:05:07\", side: Left, segment: UpperArm, device_id: 3),\n])",
            "t.ron",
        )
        .unwrap_err();
        assert_eq!(err.field.as_deref(), Some("trackers.device_id"), "{err}");
        // Placed at the entry that repeats an earlier one, not at the first.
        assert_eq!(err.line, Some(3), "{err}");
        assert!(err.message.starts_with("entry 2: "), "{err}");
        let err = parse_slimevr_config(
            "(trackers: [\n (mac: \"01:02:03:04:05:06\", side: Left, segment: Forearm),\n (mac: \"01:02:03:04:05:07\", side: Left, segment: UpperArm),\n (mac: \"01:02:03:04:05:06\", side: Right, segment: UpperArm),\n])",
            "t.ron",
        )
        .unwrap_err();
        assert_eq!(
            (err.line, err.field.as_deref()),
            (Some(4), Some("trackers.mac")),
            "{err}"
        );
    }

    #[test]
    fn past_the_most_trackers_a_new_one_is_refused_and_a_known_one_still_shakes_hands() {
        let mut server = SlimeVrServer::bind("127.0.0.1:0").unwrap();
        let address = server.local_addr().unwrap();
        let epoch = Instant::now();
        let mut events = Vec::new();
        let mut shake = |socket: &UdpSocket, mac: u8, server: &mut SlimeVrServer| {
            let packet = TrackerPacket::Handshake(handshake(Some([2, 0, 0, 0, 0, mac])));
            socket.send_to(&encode(0, &packet), address).unwrap();
            // Each datagram is handled before the next is sent: counts are exact.
            let deadline = Instant::now() + Duration::from_secs(30);
            while !server.poll_once(epoch, &mut events) {
                assert!(Instant::now() < deadline, "the handshake did not arrive");
            }
        };
        let sockets: Vec<UdpSocket> = (0..MAX_TRACKERS + 2)
            .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
            .collect();
        for (i, socket) in sockets.iter().enumerate() {
            shake(socket, i as u8, &mut server);
        }
        assert_eq!(server.trackers().len(), MAX_TRACKERS);
        assert_eq!(server.counters().refused.load(Ordering::Relaxed), 2);
        assert_eq!(server.counters().rejected(), 2);
        // The refused got no reply; a known tracker back on another socket is still answered.
        sockets[MAX_TRACKERS]
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let mut buf = [0u8; 64];
        let mut replies = 0;
        while let Ok(n) = sockets[MAX_TRACKERS].recv(&mut buf) {
            replies += usize::from(is_handshake_reply(&buf[..n]));
        }
        assert_eq!(replies, 0);
        shake(&sockets[MAX_TRACKERS + 1], 0, &mut server);
        assert_eq!(server.trackers().len(), MAX_TRACKERS);
        assert_eq!(
            server.trackers()[0].address,
            sockets[MAX_TRACKERS + 1].local_addr().unwrap()
        );
        assert_eq!(server.counters().refused.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn a_tracker_without_a_mac_address_is_named_by_its_address() {
        let text = "(trackers: [
            (mac: \"01:02:03:04:05:06\", side: Left, segment: UpperArm),
            (address: \"192.168.1.40\", side: Left, segment: Forearm),
            (address: \"192.168.1.41:6969\", sensor: 1, side: Right, segment: Forearm),
        ])";
        let config = parse_slimevr_config(text, "t.ron").unwrap();
        let at = |a: &str| TrackerKey::Address(a.parse().unwrap());
        // Any port of an address given without one; only its port of one given with one.
        assert_eq!(config.find(at("192.168.1.40:51000"), 0).unwrap().0, 1);
        assert_eq!(config.find(at("192.168.1.41:6969"), 1).unwrap().0, 2);
        assert!(config.find(at("192.168.1.41:6970"), 1).is_none());
        assert!(config.find(at("192.168.1.41:6969"), 0).is_none());
        // An IPv4 tracker reaching a dual-stack server.
        assert_eq!(
            config.find(at("[::ffff:192.168.1.40]:6969"), 0).unwrap().0,
            1
        );
        // An address entry is for a tracker without a MAC address only.
        let mac = MacAddress([1, 2, 3, 4, 5, 6]);
        assert_eq!(config.find(TrackerKey::Mac(mac), 0).unwrap().0, 0);
        assert!(config.find(at("1.2.3.4:6969"), 0).is_none());
        assert_eq!(config.trackers[2].tracker_name(), "192.168.1.41:6969");
        // It reads back what it writes.
        let pretty = ron::ser::PrettyConfig::new().struct_names(false);
        let written = ron::ser::to_string_pretty(&config, pretty).unwrap();
        assert_eq!(parse_slimevr_config(&written, "again").unwrap(), config);

        let mut samples = TrackerSamples::new(config);
        let reading = TrackerEvent::Reading(TrackerReading {
            tracker: at("192.168.1.40:6969"),
            sensor_id: 0,
            timestamp: 1.0,
            rotation: Some(Quat::IDENTITY),
            accel: None,
        });
        let Some(SensorEvent::Orientation(s)) = samples.sample(&reading) else {
            panic!("a sample")
        };
        assert_eq!(s.device_id, 1);
        assert_eq!(samples.unmapped(), 0);
        let press = |tracker| TrackerEvent::UserAction {
            tracker,
            action: UserAction::ResetYaw,
        };
        assert_eq!(
            samples.reset(&press(at("192.168.1.40:6969"))),
            Some(Reset::Yaw)
        );
        assert_eq!(samples.reset(&press(at("192.168.1.42:6969"))), None);
    }

    #[test]
    fn a_zero_mac_address_in_a_trackers_file_says_to_write_the_address() {
        let text = "(\n  trackers: [\n    (address: \"10.0.0.2\", side: Left, segment: UpperArm),\n    (side: Left, segment: Forearm,\n     mac: \"00:00:00:00:00:00\"),\n  ],\n)";
        let err = parse_slimevr_config(text, "t.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("trackers.mac"), "{err}");
        // At the entry's own `mac` key: the first in the file, on the entry's second line.
        assert_eq!((err.line, err.column), (Some(5), Some(6)), "{err}");
        assert!(err.message.starts_with("entry 2: "), "{err}");
        assert!(err.message.contains("write `address: "), "{err}");
        assert!(
            err.to_string()
                .starts_with("t.ron:5:6: field `trackers.mac`: "),
            "{err}"
        );
    }

    #[test]
    fn each_entry_names_its_tracker_once() {
        let err = |text: &str| parse_slimevr_config(text, "t.ron").unwrap_err();
        let e = err(
            "(trackers: [\n (mac: \"01:02:03:04:05:06\", side: Left, segment: Forearm),\n (side: Left, segment: UpperArm),\n])",
        );
        assert_eq!(
            (e.line, e.field.as_deref()),
            (Some(3), Some("trackers.mac")),
            "{e}"
        );
        assert!(e.message.contains("names no tracker"), "{e}");
        let e = err(
            "(trackers: [\n (mac: \"01:02:03:04:05:06\", side: Left, segment: Forearm),\n (mac: \"01:02:03:04:05:07\",\n  address: \"10.0.0.2\", side: Left, segment: UpperArm),\n])",
        );
        assert_eq!(
            (e.line, e.field.as_deref()),
            (Some(4), Some("trackers.address")),
            "{e}"
        );
        assert!(e.message.contains("both"), "{e}");
        // Overlapping addresses name the same tracker.
        let e = err(
            "(trackers: [\n (address: \"10.0.0.2:6969\", side: Left, segment: Forearm),\n (address: \"10.0.0.2\", side: Left, segment: UpperArm),\n])",
        );
        assert_eq!(
            (e.line, e.field.as_deref()),
            (Some(3), Some("trackers.address")),
            "{e}"
        );
        // Two ports of one address are two trackers.
        parse_slimevr_config("(trackers: [\n (address: \"10.0.0.2:6969\", side: Left, segment: Forearm),\n (address: \"10.0.0.2:6970\", side: Left, segment: UpperArm),\n])", "t.ron").unwrap();
        let e = err("(trackers: [\n (address: \"10.0.0\", side: Left, segment: Forearm),\n])");
        assert_eq!(
            (e.line, e.field.as_deref()),
            (Some(2), Some("trackers.address")),
            "{e}"
        );
        assert!(e.message.contains("not an IP address"), "{e}");
    }

    #[test]
    fn the_discovery_address_is_read_with_its_default_port_or_turned_off() {
        let read = |text: &str| parse_slimevr_config(text, "t.ron");
        assert_eq!(
            read("(trackers: [])").unwrap().discovery,
            Some(DEFAULT_DISCOVERY)
        );
        assert_eq!(
            read("(discovery: None, trackers: [])").unwrap().discovery,
            None
        );
        let at = |a: &str| Some(a.parse::<SocketAddr>().unwrap());
        assert_eq!(
            read("(discovery: \"192.168.1.255\", trackers: [])")
                .unwrap()
                .discovery,
            at("192.168.1.255:6969")
        );
        assert_eq!(
            read("(discovery: Some(\"127.0.0.1:7000\"), trackers: [])")
                .unwrap()
                .discovery,
            at("127.0.0.1:7000")
        );
        let err = read("(\n  discovery: \"everyone\",\n  trackers: [],\n)").unwrap_err();
        assert_eq!(
            (err.line, err.field.as_deref()),
            (Some(2), Some("discovery")),
            "{err}"
        );
        assert!(err.message.contains("255.255.255.255:6969"), "{err}");
    }

    #[test]
    fn a_server_on_loopback_sends_discovery_nowhere_else() {
        let loopback: SocketAddr = "127.0.0.1:6969".parse().unwrap();
        let everywhere: SocketAddr = "0.0.0.0:6969".parse().unwrap();
        let tracker: SocketAddr = "127.0.0.1:40000".parse().unwrap();
        assert_eq!(discovery_target(loopback, Some(DEFAULT_DISCOVERY)), None);
        assert_eq!(discovery_target(loopback, Some(tracker)), Some(tracker));
        assert_eq!(
            discovery_target(everywhere, Some(DEFAULT_DISCOVERY)),
            Some(DEFAULT_DISCOVERY)
        );
        assert_eq!(discovery_target(everywhere, None), None);
        // Nothing is sent: the server is bound to loopback.
        let server = SlimeVrServer::bind("127.0.0.1:0")
            .unwrap()
            .with_discovery(Some(DEFAULT_DISCOVERY))
            .unwrap();
        assert_eq!(server.discovery(), None);
        let err = SlimeVrServer::bind("127.0.0.1:0")
            .unwrap()
            .with_discovery(Some("[::1]:6969".parse().unwrap()))
            .unwrap_err();
        assert!(err.contains("IPv6"), "{err}");
        // A server on IPv6 (where the machine has it) starts without the IPv4 default.
        if let Ok(server) = SlimeVrServer::bind("[::1]:0") {
            let server = server.with_discovery(Some(DEFAULT_DISCOVERY)).unwrap();
            assert_eq!(server.discovery(), None);
        }
    }

    #[test]
    fn the_servers_own_discovery_heard_back_is_no_stranger() {
        // A broadcast reaches the sender's own port; on loopback, a discovery sent to itself.
        let server = SlimeVrServer::bind("127.0.0.1:0").unwrap();
        let own = server.local_addr();
        let mut server = server.with_discovery(own).unwrap();
        let counters = server.counters();
        let t0 = Instant::now();
        let mut events = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(30);
        while counters.echoes.load(Ordering::Relaxed) == 0 {
            assert!(Instant::now() < deadline, "the discovery did not come back");
            server.poll_at(t0, t0, &mut events);
        }
        assert_eq!(counters.discoveries.load(Ordering::Relaxed), 1);
        assert_eq!(counters.rejected(), 0);
        assert!(events.is_empty());
        // The same bytes from another port are a stranger's.
        let other = UdpSocket::bind("127.0.0.1:0").unwrap();
        other.send_to(&discovery_packet(), own.unwrap()).unwrap();
        while !server.poll_at(t0, t0, &mut events) {
            assert!(Instant::now() < deadline, "the datagram did not arrive");
        }
        assert_eq!(counters.strangers.load(Ordering::Relaxed), 1);
        assert_eq!(counters.echoes.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn the_discovery_packet_is_a_bare_header_of_type_0() {
        assert_eq!(discovery_packet(), [0u8; 12]);
        assert!(is_discovery(&[0; 12]));
        assert!(!is_discovery(&[0; 13]));
        assert!(!is_discovery(&server_heartbeat()));
    }

    #[test]
    fn sensor_status_is_read_by_firmware_family() {
        use FirmwareFamily::{Cpp, Rust};
        let family = |firmware: &str| {
            Handshake {
                firmware: firmware.into(),
                ..handshake(None)
            }
            .family()
        };
        assert_eq!(family("SlimeVR-Rust"), Rust);
        for cpp in ["0.5.3", "v0.6.1", "main", "git-1a2b3c4", "UNKNOWN", ""] {
            assert_eq!(family(cpp), Cpp, "{cpp:?}");
        }
        for (byte, cpp, rust) in [
            (0, SensorStatus::Offline, SensorStatus::Ok),
            (1, SensorStatus::Ok, SensorStatus::Offline),
            (2, SensorStatus::Error, SensorStatus::Other(2)),
            (9, SensorStatus::Other(9), SensorStatus::Other(9)),
        ] {
            assert_eq!(SensorStatus::from_wire(byte, Cpp), cpp);
            assert_eq!(SensorStatus::from_wire(byte, Rust), rust);
            assert_eq!(cpp.to_wire(Cpp), byte);
            assert_eq!(rust.to_wire(Rust), byte);
        }
    }

    #[test]
    fn mac_addresses_print_and_parse() {
        let mac = MacAddress([0x0a, 0xbb, 0, 1, 0xff, 0x10]);
        assert_eq!(mac.to_string(), "0A:BB:00:01:FF:10");
        assert_eq!("0a-bb-00-01-ff-10".parse(), Ok(mac));
        assert!("0A:BB:00:01:FF".parse::<MacAddress>().is_err());
        assert!("0A:BB:00:01:FF:1G".parse::<MacAddress>().is_err());
        assert!("0A:BB:00:01:FF:100".parse::<MacAddress>().is_err());
        assert!("0A:BB:00:01:FF:+1".parse::<MacAddress>().is_err());
    }
}

/// A SlimeVR rotation (sensor to the tracker's world, as the tracker sends it) in limbfuse's
/// convention: sensor frame to a z-up earth frame, the sensor's x along the bone.
///
/// The earth side needs no turn. The SlimeVR server takes a tracker's quaternion into its own
/// y-up world by premultiplying a −90° turn about x (`docs/slimevr.md`, the axes offset in
/// `TrackersUDPServer.kt`): that is the turn from a z-up frame to a y-up one, the very turn
/// limbfuse makes from its earth frame to camera space. So the tracker's world is z-up, as
/// limbfuse's earth frame is; its heading is the tracker's own, which calibration finds from the
/// camera as it does for a 6-axis filter's.
///
/// The sensor side: limbfuse takes a sensor's x axis to lie along the bone. `bone_axis` is the
/// direction along the bone (away from the body) in the tracker's sensor frame, `Vec3::X` for a
/// tracker strapped that way; otherwise the rotation is turned so that limbfuse's sensor x is that
/// axis. The roll about the bone is free either way (calibration finds it).
///
/// This has been reasoned from the server's source and checked against the protocol test tracker
/// only, not against a real tracker.
///
/// ```
/// use limbfuse::glam::{Quat, Vec3};
/// use limbfuse_io::slimevr::to_limbfuse_orientation;
///
/// let q = Quat::from_rotation_z(0.5);
/// assert_eq!(to_limbfuse_orientation(q, Vec3::X), q);
/// // A tracker strapped with its y axis along the bone: limbfuse's x is the tracker's y.
/// let turned = to_limbfuse_orientation(Quat::IDENTITY, Vec3::Y);
/// assert!((turned * Vec3::X).distance(Vec3::Y) < 1e-6);
/// ```
pub fn to_limbfuse_orientation(rotation: Quat, bone_axis: Vec3) -> Quat {
    rotation * limbfuse_sensor_to_tracker_sensor(bone_axis)
}

/// The sensor side of [`to_limbfuse_orientation`]: limbfuse's sensor frame (x along the bone) to
/// the tracker's.
fn limbfuse_sensor_to_tracker_sensor(bone_axis: Vec3) -> Quat {
    Quat::from_rotation_arc(Vec3::X, bone_axis.normalize_or(Vec3::X))
}

fn default_address() -> String {
    DEFAULT_ADDRESS.to_string()
}

fn default_discovery() -> Option<SocketAddr> {
    Some(DEFAULT_DISCOVERY)
}

/// Reads the config's `discovery`: `None`, or an address as text (its port 6969 when it gives
/// none), written bare or in `Some(…)`.
fn deserialize_discovery<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<SocketAddr>, D::Error> {
    let Some(text) = Option::<String>::deserialize(deserializer)? else {
        return Ok(None);
    };
    let address: TrackerAddress = text.parse().map_err(|_| {
        serde::de::Error::custom(format!(
            "{text:?} is not an address like 255.255.255.255:6969 (or None, to send no discovery)"
        ))
    })?;
    Ok(Some(SocketAddr::new(
        address.ip,
        address.port.unwrap_or(DEFAULT_PORT),
    )))
}

fn is_x(axis: &[f32; 3]) -> bool {
    *axis == [1.0, 0.0, 0.0]
}

fn x_axis() -> [f32; 3] {
    [1.0, 0.0, 0.0]
}

/// A tracker's IP address, and its port where given: how a trackers file names a tracker that
/// sends no MAC address (SlimeVR-Rust's firmware sends `00:00:00:00:00:00`, the owoTrack app
/// none), which the server knows by the address it sends from ([`TrackerKey::Address`]).
///
/// Written `"192.168.1.40"` (any port) or `"192.168.1.40:6969"` (that port only;
/// `"[fe80::1]:6969"` for IPv6). SlimeVR-Rust's firmware always sends from port 6969; other
/// trackers may send from a new port after each restart, so the IP alone is the usual choice.
/// Give the tracker a fixed IP address in the Wi-Fi router (a DHCP reservation), or it may come
/// back on another one.
///
/// ```
/// use limbfuse_io::slimevr::TrackerAddress;
///
/// let any_port: TrackerAddress = "192.168.1.40".parse()?;
/// assert!(any_port.matches("192.168.1.40:51000".parse().unwrap()));
/// let one_port: TrackerAddress = "192.168.1.40:6969".parse()?;
/// assert!(!one_port.matches("192.168.1.40:51000".parse().unwrap()));
/// assert_eq!(one_port.to_string(), "192.168.1.40:6969");
/// # Ok::<(), String>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrackerAddress {
    /// The IP address.
    pub ip: IpAddr,
    /// The port; `None` for any.
    pub port: Option<u16>,
}

impl TrackerAddress {
    /// Whether a tracker sending from `from` is the one this names.
    pub fn matches(&self, from: SocketAddr) -> bool {
        // An IPv4 tracker reaching a dual-stack server arrives as ::ffff:a.b.c.d.
        from.ip().to_canonical() == self.ip.to_canonical()
            && self.port.is_none_or(|port| port == from.port())
    }

    /// Whether some address matches both.
    pub fn overlaps(&self, other: &TrackerAddress) -> bool {
        self.ip.to_canonical() == other.ip.to_canonical()
            && (self.port.is_none() || other.port.is_none() || self.port == other.port)
    }
}

impl std::fmt::Display for TrackerAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.port {
            Some(port) => write!(f, "{}", SocketAddr::new(self.ip, port)),
            None => write!(f, "{}", self.ip),
        }
    }
}

impl std::str::FromStr for TrackerAddress {
    type Err = String;

    /// Reads `192.168.1.40` or `192.168.1.40:6969` (IPv6: `fe80::1` or `[fe80::1]:6969`).
    fn from_str(s: &str) -> Result<TrackerAddress, String> {
        if let Ok(address) = s.parse::<SocketAddr>() {
            return Ok(TrackerAddress {
                ip: address.ip(),
                port: Some(address.port()),
            });
        }
        s.parse::<IpAddr>()
            .map(|ip| TrackerAddress { ip, port: None })
            .map_err(|_| {
                format!("{s:?} is not an IP address like 192.168.1.40 or 192.168.1.40:6969")
            })
    }
}

impl serde::Serialize for TrackerAddress {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Written in a config as the text `"192.168.1.40"` or `"192.168.1.40:6969"`; a malformed one is
/// an error at its place in the file.
impl<'de> serde::Deserialize<'de> for TrackerAddress {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> Result<TrackerAddress, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// One tracker sensor on one segment.
///
/// The tracker is named by exactly one of `mac` and `address`: its MAC address, or, for a
/// tracker that sends none (all zeros), its IP address. An `address` entry matches only a
/// tracker without a MAC address: one that sends a MAC address is known by it, wherever it sends
/// from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerPlacement {
    /// The tracker's MAC address, as its handshake (and the SlimeVR server's tracker list) shows
    /// it. Not `00:00:00:00:00:00`: a tracker that sends that has none, and is named by its
    /// `address`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mac: Option<MacAddress>,
    /// The IP address (and port, where given) of a tracker that sends no MAC address.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub address: Option<TrackerAddress>,
    /// The sensor on the tracker: 0 the main IMU, 1 an extension (0 when left out).
    #[serde(default)]
    pub sensor: u8,
    /// Which arm.
    pub side: Side,
    /// Which segment of it.
    pub segment: Segment,
    /// The device id its samples carry; its index in [`SlimeVrConfig::trackers`] when left out.
    #[serde(default)]
    pub device_id: Option<u32>,
    /// The direction along the bone, away from the body, in the tracker's sensor frame (see
    /// [`to_limbfuse_orientation`]); its x axis when left out.
    #[serde(default = "x_axis", skip_serializing_if = "is_x")]
    pub bone_axis: [f32; 3],
}

impl TrackerPlacement {
    /// Sensor `sensor` of the tracker with this MAC address on `side`'s `segment`: device id by
    /// its index, x axis along the bone.
    pub fn by_mac(mac: MacAddress, sensor: u8, side: Side, segment: Segment) -> TrackerPlacement {
        TrackerPlacement {
            mac: Some(mac),
            ..TrackerPlacement::unnamed(sensor, side, segment)
        }
    }

    /// Sensor `sensor` of the tracker without a MAC address at this address on `side`'s
    /// `segment`: device id by its index, x axis along the bone.
    pub fn by_address(
        address: TrackerAddress,
        sensor: u8,
        side: Side,
        segment: Segment,
    ) -> TrackerPlacement {
        TrackerPlacement {
            address: Some(address),
            ..TrackerPlacement::unnamed(sensor, side, segment)
        }
    }

    fn unnamed(sensor: u8, side: Side, segment: Segment) -> TrackerPlacement {
        TrackerPlacement {
            mac: None,
            address: None,
            sensor,
            side,
            segment,
            device_id: None,
            bone_axis: x_axis(),
        }
    }

    /// Whether this entry names the tracker the server knows as `key`: by its MAC address, or,
    /// for a tracker without one, by the address it sends from.
    pub fn names(&self, key: TrackerKey) -> bool {
        match key {
            TrackerKey::Mac(mac) => self.mac == Some(mac),
            TrackerKey::Address(from) => self.address.is_some_and(|a| a.matches(from)),
        }
    }

    /// The tracker as the entry names it: its MAC address or its IP address, as written.
    pub fn tracker_name(&self) -> String {
        match (self.mac, self.address) {
            (Some(mac), _) => mac.to_string(),
            (None, Some(address)) => address.to_string(),
            (None, None) => "no tracker".into(),
        }
    }

    /// Whether this entry and `other` name a tracker in common (the same MAC address, or
    /// overlapping addresses).
    fn same_tracker(&self, other: &TrackerPlacement) -> bool {
        self.mac.is_some() && self.mac == other.mac
            || self
                .address
                .zip(other.address)
                .is_some_and(|(a, b)| a.overlaps(&b))
    }
}

/// Where to listen for SlimeVR trackers, where to send the discovery packet, and which sensor
/// sits on which segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlimeVrConfig {
    /// The address to listen on ([`DEFAULT_ADDRESS`] when left out). Trackers running
    /// SlimeVR-Rust's firmware answer discovery at port 6969 whatever port it came from, so they
    /// reach a server on port 6969 only.
    #[serde(default = "default_address")]
    pub address: String,
    /// Where to send the discovery packet while no tracker is active, so that trackers running
    /// SlimeVR-Rust's firmware shake hands ([`SlimeVrServer`]'s docs); `None` to send none.
    /// [`DEFAULT_DISCOVERY`] (the IPv4 broadcast address, port 6969) when left out. Written
    /// `"192.168.1.255:6969"` (or without the port: 6969) or `None`. A server listening on a
    /// loopback address sends none elsewhere ([`discovery_target`]).
    #[serde(
        default = "default_discovery",
        deserialize_with = "deserialize_discovery"
    )]
    pub discovery: Option<SocketAddr>,
    /// The tracker sensors in use; readings of any other are counted
    /// ([`crate::source::slimevr_trackers`]) and dropped.
    pub trackers: Vec<TrackerPlacement>,
}

impl SlimeVrConfig {
    /// Listening on `address` for the given trackers, sending discovery to [`DEFAULT_DISCOVERY`]
    /// ([`SlimeVrConfig::with_discovery`] to change it).
    pub fn new(address: impl Into<String>, trackers: Vec<TrackerPlacement>) -> SlimeVrConfig {
        SlimeVrConfig {
            address: address.into(),
            discovery: default_discovery(),
            trackers,
        }
    }

    /// The same, sending the discovery packet to `to` (`None`: none).
    pub fn with_discovery(mut self, to: Option<SocketAddr>) -> SlimeVrConfig {
        self.discovery = to;
        self
    }

    /// The device id of tracker entry `index`.
    fn device_id(&self, index: usize) -> u32 {
        self.trackers[index].device_id.unwrap_or(index as u32)
    }

    /// Every tracker sensor as an IMU placement, in the config's order.
    pub fn placements(&self) -> Vec<ImuPlacement> {
        placements_in_order(
            self.trackers
                .iter()
                .map(|t| (t.device_id, t.side, t.segment)),
        )
    }

    /// The entry for a tracker's sensor, with its device id.
    pub fn find(&self, tracker: TrackerKey, sensor: u8) -> Option<(u32, &TrackerPlacement)> {
        self.index_of(tracker, sensor)
            .map(|i| (self.device_id(i), &self.trackers[i]))
    }

    fn index_of(&self, tracker: TrackerKey, sensor: u8) -> Option<usize> {
        self.trackers
            .iter()
            .position(|t| t.names(tracker) && t.sensor == sensor)
    }

    /// Checks the map: each entry names its tracker by exactly one of a MAC address (not all
    /// zeros) and an IP address, one entry per sensor, one device id per entry, bone axes that
    /// are directions.
    ///
    /// # Errors
    ///
    /// The field concerned and what is wrong.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.problem()
            .map_or(Ok(()), |p| Err(p.into_config_error()))
    }

    /// The first entry [`SlimeVrConfig::validate`] refuses, and why.
    fn problem(&self) -> Option<EntryProblem> {
        let problem = |entry, field, reason| Some(EntryProblem::new(entry, field, reason));
        for (i, t) in self.trackers.iter().enumerate() {
            match (t.mac, t.address) {
                (None, None) => {
                    return problem(
                        i,
                        "trackers.mac",
                        "names no tracker: give its `mac`, or its `address` for a tracker that \
                         sends no MAC address",
                    );
                }
                (Some(_), Some(_)) => {
                    return problem(
                        i,
                        "trackers.address",
                        "gives both `mac` and `address`: name the tracker by one, its MAC \
                         address, or its IP address where it sends no MAC address",
                    );
                }
                (Some(MacAddress([0, 0, 0, 0, 0, 0])), None) => {
                    return problem(
                        i,
                        "trackers.mac",
                        "00:00:00:00:00:00 is no MAC address: a tracker that sends it (as \
                         SlimeVR-Rust's firmware does) is known by its IP address; write \
                         `address: \"192.168.1.40\"` (its IP address, or \"IP:PORT\" for one \
                         port) in place of `mac`",
                    );
                }
                _ => {}
            }
            let earlier = &self.trackers[..i];
            if let Some(e) = earlier
                .iter()
                .find(|e| e.same_tracker(t) && e.sensor == t.sensor)
            {
                let field = if e.mac.is_some() {
                    "trackers.mac"
                } else {
                    "trackers.address"
                };
                return problem(
                    i,
                    field,
                    "an earlier entry names the same tracker and sensor",
                );
            }
            if (0..i).any(|j| self.device_id(j) == self.device_id(i)) {
                return problem(
                    i,
                    "trackers.device_id",
                    "an earlier entry has the same device id",
                );
            }
            let axis = Vec3::from_array(t.bone_axis);
            if !axis.is_finite() || axis.length() < 1e-3 {
                return problem(i, "trackers.bone_axis", "must be a direction, not zero");
            }
        }
        None
    }

    /// Where in the file a problem of entry `entry` with `field` stands: the `n`-th key of
    /// the path returned. The entry's own key for a field it writes (entries may write `mac` or
    /// `address`, so the `n`-th entry's is not the `n`-th such key), else its `side`, a key every
    /// entry has.
    fn key_of(&self, entry: usize, field: &str) -> (&'static str, usize) {
        let written = |f: fn(&TrackerPlacement) -> bool| {
            f(&self.trackers[entry]).then(|| self.trackers[..entry].iter().filter(|t| f(t)).count())
        };
        let place = match field {
            "trackers.mac" => written(|t| t.mac.is_some()).map(|n| ("trackers.mac", n)),
            "trackers.address" => written(|t| t.address.is_some()).map(|n| ("trackers.address", n)),
            "trackers.device_id" => {
                written(|t| t.device_id.is_some()).map(|n| ("trackers.device_id", n))
            }
            _ => None,
        };
        place.unwrap_or(("trackers.side", entry))
    }
}

/// Parses and validates a [`SlimeVrConfig`] from RON; `origin` names it in errors.
///
/// # Errors
///
/// A [`ConfigFileError`] naming the line and field: RON that does not parse, an unknown field, a
/// malformed MAC or IP address, or what [`SlimeVrConfig::validate`] refuses (a MAC address of all
/// zeros among them: the message says to write the tracker's `address` instead).
///
/// ```
/// use limbfuse_io::slimevr::parse_slimevr_config;
///
/// let text = "(trackers: [\n  (mac: \"00:00:00:00:00:00\", side: Left, segment: Forearm),\n])";
/// let err = parse_slimevr_config(text, "trackers.ron").unwrap_err();
/// assert_eq!((err.line, err.field.as_deref()), (Some(2), Some("trackers.mac")));
/// assert!(err.message.contains("address: \"192.168.1.40\""), "{err}");
/// ```
pub fn parse_slimevr_config(text: &str, origin: &str) -> Result<SlimeVrConfig, ConfigFileError> {
    // The RON first; then what is wrong with an entry, placed at that entry's key for the field.
    parse_entries(text, origin, SlimeVrConfig::problem, |config, p| {
        config.key_of(p.entry, p.field)
    })
}

/// Reads, parses and validates the [`SlimeVrConfig`] file at `path`.
///
/// # Errors
///
/// As [`parse_slimevr_config`], or a [`ConfigFileError`] naming the file when it cannot be read.
pub fn load_slimevr_config(
    path: impl AsRef<std::path::Path>,
) -> Result<SlimeVrConfig, ConfigFileError> {
    let path = path.as_ref();
    parse_slimevr_config(&read_text(path)?, &path.display().to_string())
}

/// Turns the server's readings into limbfuse's samples: one [`OrientationSample`] per rotation of
/// a sensor the config maps, in limbfuse's frame ([`to_limbfuse_orientation`]), carrying the
/// sensor's acceleration when one arrived since its previous rotation (the tracker sends them in
/// separate packets).
#[derive(Debug, Clone)]
pub struct TrackerSamples {
    config: SlimeVrConfig,
    /// The acceleration waiting for its sensor's next rotation, by config entry.
    pending_accel: Vec<Option<Vec3>>,
    /// Readings from sensors the config does not map.
    unmapped: u64,
}

impl TrackerSamples {
    /// For the trackers of `config`.
    pub fn new(config: SlimeVrConfig) -> TrackerSamples {
        TrackerSamples {
            pending_accel: vec![None; config.trackers.len()],
            config,
            unmapped: 0,
        }
    }

    /// The sample a server event makes, if any.
    pub fn sample(&mut self, event: &TrackerEvent) -> Option<SensorEvent> {
        let TrackerEvent::Reading(reading) = event else {
            return None;
        };
        // By MAC address, or by the address it sends from for a tracker without one.
        let Some(index) = self.config.index_of(reading.tracker, reading.sensor_id) else {
            self.unmapped += 1;
            return None;
        };
        let device_id = self.config.device_id(index);
        let bone_axis = Vec3::from_array(self.config.trackers[index].bone_axis);
        if let Some(accel) = reading.accel {
            // Linear acceleration in the sensor frame (believed; unverified on a real tracker),
            // into limbfuse's sensor frame as the orientation is.
            self.pending_accel[index] =
                Some(limbfuse_sensor_to_tracker_sensor(bone_axis).inverse() * accel);
        }
        let rotation = reading.rotation?;
        Some(SensorEvent::Orientation(OrientationSample {
            timestamp: reading.timestamp,
            device_id,
            orientation: to_limbfuse_orientation(rotation, bone_axis),
            acceleration: self.pending_accel[index].take(),
            rotation_rate: None,
        }))
    }

    /// The reset a server event asks for: a reset button ([`UserAction::reset`]) pressed on a
    /// tracker the config maps (any of its sensors; by MAC address, or by IP address for a
    /// tracker without one). A tracker the config does not map resets nothing: it may be someone
    /// else's on the network.
    pub fn reset(&self, event: &TrackerEvent) -> Option<Reset> {
        let TrackerEvent::UserAction { tracker, action } = event else {
            return None;
        };
        if !self.config.trackers.iter().any(|t| t.names(*tracker)) {
            return None;
        }
        action.reset()
    }

    /// Readings from sensors the config does not map (among them trackers without a MAC address
    /// that no `address` entry names), dropped.
    pub fn unmapped(&self) -> u64 {
        self.unmapped
    }

    /// The config.
    pub fn config(&self) -> &SlimeVrConfig {
        &self.config
    }
}
