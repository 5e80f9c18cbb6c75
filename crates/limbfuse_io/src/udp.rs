//! Kinect skeletons over UDP: one compact datagram per skeleton frame, from a bridge beside the
//! camera (the Kinect SDK on Windows, or any pose tracker) to limbfuse.
//!
//! # The datagram (little-endian)
//!
//! | bytes | field |
//! | --- | --- |
//! | 4 | magic `LFSK` |
//! | 1 | version, 1 |
//! | 1 | flags: bit 0 set when a floor plane follows |
//! | 2 | reserved, 0 |
//! | 4 | body id, `u32` |
//! | 8 | timestamp, `f64` seconds on the sender's clock |
//! | 20 × 13 | per joint in Kinect v1 SDK order: x, y, z `f32` metres in camera space, tracking state `u8` (0 not tracked, 1 inferred, 2 tracked) |
//! | 16 | optional floor plane `a, b, c, d` `f32` (`ax + by + cz + d = 0`, Kinect's `vFloorClipPlane`) |
//!
//! 280 bytes, or 296 with the floor. A bridge in Python:
//!
//! ```text
//! msg = b"LFSK" + bytes([1, 0, 0, 0]) + struct.pack("<Id", body_id, t)
//! for (x, y, z), state in joints: msg += struct.pack("<fffB", x, y, z, state)
//! sock.sendto(msg, ("127.0.0.1", 7300))
//! ```
//!
//! A floor plane is handed on as a [`SensorEvent::Floor`] before its frame: the first one, then
//! whenever it moves (its up by more than 0.2°, its height by more than 5 mm), and otherwise once a
//! second ([`FLOOR_RESEND_S`]), so a session records it and the character outputs stand on it.
//!
//! The receiver binds 127.0.0.1 by default, reads at most [`MAX_DATAGRAM`] bytes, and counts and
//! drops anything malformed or oversized; nothing a sender does can stop it.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use limbfuse::glam::Vec3;
use limbfuse::{FloorPlane, Joint, JointId, SensorEvent, SkeletonFrame, TrackingState};

use crate::serial::DeviceClock;

/// The datagram's magic bytes.
pub const MAGIC: &[u8; 4] = b"LFSK";
/// The datagram version this crate writes and reads.
pub const DATAGRAM_VERSION: u8 = 1;
/// Size without the floor plane.
pub const DATAGRAM_LEN: usize = 20 + JointId::COUNT * 13;
/// The largest datagram the receiver accepts.
pub const MAX_DATAGRAM: usize = 1024;
/// The default address: loopback, port 7300.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:7300";

/// A decoded datagram.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonDatagram {
    /// The frame, its timestamp on the sender's clock.
    pub frame: SkeletonFrame,
    /// The floor plane, where the sender knows it.
    pub floor: Option<[f32; 4]>,
}

/// Encodes one frame.
///
/// ```
/// use limbfuse::SkeletonFrame;
/// use limbfuse_io::udp::{decode_skeleton, encode_skeleton};
///
/// let frame = SkeletonFrame::empty(1.5, 7);
/// let bytes = encode_skeleton(&frame, Some([0.0, 1.0, 0.0, 1.0]));
/// assert_eq!(bytes.len(), 296);
/// assert_eq!(decode_skeleton(&bytes)?.frame, frame);
/// # Ok::<(), String>(())
/// ```
pub fn encode_skeleton(frame: &SkeletonFrame, floor: Option<[f32; 4]>) -> Vec<u8> {
    let mut out = Vec::with_capacity(DATAGRAM_LEN + 16);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[DATAGRAM_VERSION, u8::from(floor.is_some()), 0, 0]);
    out.extend_from_slice(&frame.body_id.to_le_bytes());
    out.extend_from_slice(&frame.timestamp.to_le_bytes());
    for joint in &frame.joints {
        for v in joint.position.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(match joint.state {
            TrackingState::NotTracked => 0,
            TrackingState::Inferred => 1,
            TrackingState::Tracked => 2,
        });
    }
    if let Some(plane) = floor {
        for v in plane {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Decodes one datagram.
///
/// # Errors
///
/// Why it is not a skeleton datagram: the wrong size, magic or version, or a bad tracking state.
/// Non-finite coordinates are passed on (the input guard demotes those joints).
pub fn decode_skeleton(bytes: &[u8]) -> Result<SkeletonDatagram, String> {
    if bytes.len() < DATAGRAM_LEN {
        return Err(format!(
            "{} bytes, a skeleton datagram has at least {DATAGRAM_LEN}",
            bytes.len()
        ));
    }
    if &bytes[..4] != MAGIC {
        return Err("no LFSK magic".into());
    }
    if bytes[4] != DATAGRAM_VERSION {
        return Err(format!(
            "version {} (this limbfuse reads {DATAGRAM_VERSION})",
            bytes[4]
        ));
    }
    let has_floor = bytes[5] & 1 == 1;
    let expected = DATAGRAM_LEN + if has_floor { 16 } else { 0 };
    if bytes.len() != expected {
        return Err(format!("{} bytes, expected {expected}", bytes.len()));
    }
    let f32_at =
        |i: usize| f32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let body_id = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    let mut t = [0u8; 8];
    t.copy_from_slice(&bytes[12..20]);
    let timestamp = f64::from_le_bytes(t);
    let mut frame = SkeletonFrame::empty(timestamp, body_id);
    for (k, joint) in frame.joints.iter_mut().enumerate() {
        let at = 20 + k * 13;
        let state = match bytes[at + 12] {
            0 => TrackingState::NotTracked,
            1 => TrackingState::Inferred,
            2 => TrackingState::Tracked,
            other => return Err(format!("joint {k} has tracking state {other}")),
        };
        *joint = Joint {
            position: Vec3::new(f32_at(at), f32_at(at + 4), f32_at(at + 8)),
            state,
        };
    }
    let floor = has_floor.then(|| {
        let at = DATAGRAM_LEN;
        [f32_at(at), f32_at(at + 4), f32_at(at + 8), f32_at(at + 12)]
    });
    Ok(SkeletonDatagram { frame, floor })
}

/// Counters a receiver keeps.
#[derive(Debug, Default)]
pub struct UdpCounters {
    /// Frames handed on.
    pub frames: AtomicU64,
    /// Datagrams that were not skeleton datagrams.
    pub malformed: AtomicU64,
    /// Datagrams over [`MAX_DATAGRAM`] bytes.
    pub oversized: AtomicU64,
}

/// A bound UDP skeleton receiver.
#[derive(Debug)]
pub struct UdpSkeletonReceiver {
    socket: UdpSocket,
}

impl UdpSkeletonReceiver {
    /// Binds `address` (use [`DEFAULT_ADDRESS`] unless the bridge runs on another machine).
    ///
    /// # Errors
    ///
    /// The address is malformed or cannot be bound (in use): the message names it.
    pub fn bind(address: &str) -> Result<UdpSkeletonReceiver, String> {
        let addr: SocketAddr = address
            .parse()
            .map_err(|e| format!("{address:?} is not an address like 127.0.0.1:7300: {e}"))?;
        let socket =
            UdpSocket::bind(addr).map_err(|e| format!("cannot listen on UDP {addr}: {e}"))?;
        socket
            .set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(|e| format!("UDP {addr}: {e}"))?;
        Ok(UdpSkeletonReceiver { socket })
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Receives until `stop` is set or `emit` returns `false`; timestamps mapped onto session
    /// time (`clock` is the session's start).
    pub fn run(
        &self,
        clock: Instant,
        counters: &UdpCounters,
        stop: &AtomicBool,
        mut emit: impl FnMut(SensorEvent) -> bool,
    ) {
        let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
        let mut device_clock = DeviceClock::default();
        let mut last_floor = None;
        while !stop.load(Ordering::Relaxed) {
            let n = match self.socket.recv_from(&mut buffer) {
                Ok((n, _)) => n,
                // Timeouts, and the errors a peer's ICMP can raise: keep listening.
                Err(_) => continue,
            };
            if n > MAX_DATAGRAM {
                counters.oversized.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            match decode_skeleton(&buffer[..n]) {
                Ok(datagram) => {
                    let mut frame = datagram.frame;
                    let sender = frame.timestamp.is_finite().then_some(frame.timestamp);
                    frame.timestamp =
                        device_clock.session_time(sender, clock.elapsed().as_secs_f64());
                    counters.frames.fetch_add(1, Ordering::Relaxed);
                    // The floor before the frame it came with, when it moved or once a second: a
                    // sensor sends it with every frame, and it changes when the sensor is moved.
                    if let Some(plane) = datagram.floor {
                        let floor = FloorPlane {
                            timestamp: frame.timestamp,
                            plane,
                        };
                        if floor_due(last_floor.as_ref(), &floor) {
                            last_floor = Some(floor);
                            if !emit(SensorEvent::Floor(floor)) {
                                return;
                            }
                        }
                    }
                    if !emit(SensorEvent::Skeleton(Box::new(frame))) {
                        return;
                    }
                }
                Err(_) => {
                    counters.malformed.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

/// A floor that has not moved is handed on again this often, s (session time), so a consumer that
/// starts late, or a recording cut from the middle, has it within a second.
pub const FLOOR_RESEND_S: f64 = 1.0;

/// Whether `floor` is to be handed on after `last` (the one handed on before): a floor at all
/// ([`FloorPlane::up_and_height`]), and the first, or [`FLOOR_RESEND_S`] after `last`, or moved
/// from it (its up by more than 0.2°, its height by more than 5 mm).
fn floor_due(last: Option<&FloorPlane>, floor: &FloorPlane) -> bool {
    let Some((up, height)) = floor.up_and_height() else {
        return false;
    };
    let Some(last) = last else {
        return true;
    };
    match last.up_and_height() {
        Some((last_up, last_height)) => {
            floor.timestamp - last.timestamp >= FLOOR_RESEND_S
                || up.angle_between(last_up).to_degrees() > 0.2
                || (height - last_height).abs() > 0.005
        }
        None => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_with_and_without_floor() {
        let mut frame = SkeletonFrame::empty(12.25, 3);
        *frame.joint_mut(JointId::HandRight) = Joint::tracked(Vec3::new(0.3, -0.1, 2.2));
        frame.joint_mut(JointId::Head).state = TrackingState::Inferred;
        for floor in [None, Some([0.0, 0.99, 0.1, 1.05])] {
            let bytes = encode_skeleton(&frame, floor);
            let back = decode_skeleton(&bytes).unwrap();
            assert_eq!(back.frame, frame);
            assert_eq!(back.floor, floor);
        }
        assert_eq!(encode_skeleton(&frame, None).len(), 280);
    }

    #[test]
    fn a_floor_is_handed_on_when_it_moves() {
        let at = |timestamp: f64, plane: [f32; 4]| FloorPlane { timestamp, plane };
        let level = at(0.0, [0.0, 1.0, 0.0, 1.2]);
        let moved = |plane| floor_due(Some(&level), &at(0.1, plane));
        assert!(floor_due(None, &level));
        assert!(!moved([0.0, 2.0, 0.0, 2.4]), "the same plane, scaled");
        assert!(!moved([0.0, 1.0, 0.001, 1.203]));
        assert!(moved([0.0, 1.0, 0.0, 1.21]));
        let tilted = 1f32.to_radians();
        assert!(moved([0.0, tilted.cos(), tilted.sin(), 1.2]));
        assert!(!floor_due(None, &at(0.0, [0.0; 4])), "no floor found");
        assert!(!moved([f32::NAN, 1.0, 0.0, 1.2]));
        // Unmoved, it comes again a second on.
        assert!(floor_due(Some(&level), &at(FLOOR_RESEND_S, level.plane)));
    }

    #[test]
    fn malformed_datagrams_are_named() {
        let good = encode_skeleton(&SkeletonFrame::empty(0.0, 1), None);
        assert!(
            decode_skeleton(&good[..100])
                .unwrap_err()
                .contains("100 bytes")
        );
        let mut bad = good.clone();
        bad[0] = b'X';
        assert!(decode_skeleton(&bad).unwrap_err().contains("magic"));
        let mut bad = good.clone();
        bad[4] = 9;
        assert!(decode_skeleton(&bad).unwrap_err().contains("version 9"));
        let mut bad = good.clone();
        bad[20 + 12] = 7;
        assert!(decode_skeleton(&bad).unwrap_err().contains("state 7"));
        let mut bad = good.clone();
        bad.push(0);
        assert!(decode_skeleton(&bad).is_err());
    }
}
