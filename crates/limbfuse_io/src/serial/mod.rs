//! Serial IMUs: an Arduino (or any board) streaming text lines over USB serial.
//!
//! [`run_serial_imu`] reads one port on the calling thread until told to stop: it parses each line
//! ([`line`](mod@line)), turns device timestamps into session time ([`DeviceClock`]), and hands samples to
//! a callback. The faults a user meets are handled where they happen:
//!
//! - a port that does not exist or is busy when first opened: an error naming it;
//! - the port unplugged later: reported as lost, reopened with backoff (0.1 s doubling to 2 s),
//!   and resumed when the device is back, without restarting anything;
//! - a partial or garbage line: counted and skipped.

pub mod line;

use std::io::{ErrorKind, Read};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use limbfuse::{ImuSample, SensorEvent};
use serde::{Deserialize, Serialize};

use line::{Line, LineParser, StreamConfig};

/// One serial IMU port.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialImuConfig {
    /// The port, e.g. `/dev/ttyUSB0`, `/dev/ttyACM0` or `COM3`.
    pub path: String,
    /// Baud rate (the shipped firmware uses [`FIRMWARE_BAUD`]).
    pub baud: u32,
    /// How to read its lines.
    #[serde(default)]
    pub stream: StreamConfig,
}

/// The baud rate of the shipped firmware (`assets/firmware/limbfuse_mpu6050`): two sensors at
/// 200 Hz need more than 115200, and 500000 is exact on 16 MHz boards.
pub const FIRMWARE_BAUD: u32 = 500_000;

impl SerialImuConfig {
    /// A port at the firmware's [`FIRMWARE_BAUD`] with the default stream settings.
    pub fn new(path: impl Into<String>) -> SerialImuConfig {
        SerialImuConfig {
            path: path.into(),
            baud: FIRMWARE_BAUD,
            stream: StreamConfig::default(),
        }
    }
}

/// Maps a device's own clock onto session time.
///
/// The first sample anchors the device clock to the host's; after that the device's timestamps
/// (steadier than USB arrival times) are used, re-anchored if they jump (a reset) or drift more
/// than half a second from the host. Without device timestamps, the host's arrival time is used.
#[derive(Debug, Clone, Default)]
pub struct DeviceClock {
    offset: Option<f64>,
    last: Option<f64>,
}

impl DeviceClock {
    /// The session time of a sample that arrived at `host_s` with device time `device_s`.
    pub fn session_time(&mut self, device_s: Option<f64>, host_s: f64) -> f64 {
        let t = match device_s {
            None => host_s,
            Some(device) => {
                let offset = *self.offset.get_or_insert(host_s - device);
                let t = device + offset;
                if (t - host_s).abs() > 0.5 || self.last.is_some_and(|last| t <= last) {
                    self.offset = Some(host_s - device);
                    host_s
                } else {
                    t
                }
            }
        };
        // Never backwards: equal host times still give increasing timestamps.
        let t = match self.last {
            Some(last) if t <= last => last + 1e-6,
            _ => t,
        };
        self.last = Some(t);
        t
    }
}

/// Counters a reader keeps, shared with whoever watches it.
#[derive(Debug, Default)]
pub struct SerialCounters {
    /// Samples handed on.
    pub samples: AtomicU64,
    /// Lines that were not samples of any dialect.
    pub garbage: AtomicU64,
    /// Times the port was lost.
    pub lost: AtomicU64,
    /// Times it was reopened after being lost.
    pub reopened: AtomicU64,
    /// Whether the port is open right now.
    pub open: AtomicBool,
}

/// What a reader reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum SerialEvent {
    /// The port is open and being read.
    Opened,
    /// The port went away; reopening.
    Lost(String),
}

fn open(config: &SerialImuConfig) -> Result<Box<dyn serialport::SerialPort>, String> {
    serialport::new(&config.path, config.baud)
        .timeout(Duration::from_millis(50))
        .open()
        .map_err(|e| format!("cannot open serial port {}: {e}", config.path))
}

/// Reads `config`'s port until `stop` is set or `emit` returns `false`.
///
/// `clock` is the session's start. Samples go to `emit`; state changes to `report`.
///
/// # Errors
///
/// The port cannot be opened at first (it does not exist, is busy, or access is denied): the
/// message names the port. Later losses are not errors: the reader reopens the port.
pub fn run_serial_imu(
    config: &SerialImuConfig,
    clock: Instant,
    counters: &SerialCounters,
    stop: &AtomicBool,
    mut emit: impl FnMut(SensorEvent) -> bool,
    mut report: impl FnMut(SerialEvent),
) -> Result<(), String> {
    if !config.stream.remap.is_valid() {
        return Err(format!(
            "{}: the axis remap {:?} is not a signed permutation of 1, 2, 3",
            config.path, config.stream.remap.0
        ));
    }
    let mut port = open(config)?;
    counters.open.store(true, Ordering::Relaxed);
    report(SerialEvent::Opened);
    let mut parser = LineParser::new(config.stream);
    let mut device_clock = DeviceClock::default();
    let mut pending: Vec<u8> = Vec::with_capacity(256);
    let mut buffer = [0u8; 1024];
    // A line longer than this is garbage; drop it rather than grow without bound.
    const MAX_LINE: usize = 512;

    while !stop.load(Ordering::Relaxed) {
        let read = port.read(&mut buffer);
        let n = match read {
            Ok(0) => Err(std::io::Error::new(
                ErrorKind::UnexpectedEof,
                "the device hung up",
            )),
            Ok(n) => Ok(n),
            Err(e)
                if e.kind() == ErrorKind::TimedOut
                    || e.kind() == ErrorKind::WouldBlock
                    || e.kind() == ErrorKind::Interrupted =>
            {
                continue;
            }
            Err(e) => Err(e),
        };
        let n = match n {
            Ok(n) => n,
            Err(e) => {
                counters.open.store(false, Ordering::Relaxed);
                counters.lost.fetch_add(1, Ordering::Relaxed);
                report(SerialEvent::Lost(format!("{}: {e}", config.path)));
                pending.clear();
                match reopen(config, stop) {
                    Some(p) => {
                        port = p;
                        counters.open.store(true, Ordering::Relaxed);
                        counters.reopened.fetch_add(1, Ordering::Relaxed);
                        report(SerialEvent::Opened);
                        // The first line after a reconnect is likely partial.
                        parser = LineParser::new(config.stream);
                        continue;
                    }
                    None => return Ok(()),
                }
            }
        };
        for &byte in &buffer[..n] {
            if byte != b'\n' {
                if pending.len() < MAX_LINE {
                    pending.push(byte);
                } else if pending.len() == MAX_LINE {
                    pending.push(0);
                }
                continue;
            }
            let host = clock.elapsed().as_secs_f64();
            let outcome = if pending.len() > MAX_LINE {
                Line::Garbage("line too long".into())
            } else {
                parser.parse(&String::from_utf8_lossy(&pending))
            };
            pending.clear();
            match outcome {
                Line::Sample(s) => {
                    let sample = ImuSample {
                        timestamp: device_clock.session_time(s.device_time_s, host),
                        device_id: s.device_id,
                        accel: s.accel,
                        gyro: s.gyro,
                        temperature_c: s.temperature_c,
                    };
                    counters.samples.fetch_add(1, Ordering::Relaxed);
                    if !emit(SensorEvent::Imu(sample)) {
                        return Ok(());
                    }
                }
                Line::Garbage(_) => {
                    counters.garbage.fetch_add(1, Ordering::Relaxed);
                }
                Line::Header | Line::Ignored => {}
            }
        }
    }
    Ok(())
}

/// Tries to reopen a lost port with backoff, until it opens or `stop` is set.
fn reopen(config: &SerialImuConfig, stop: &AtomicBool) -> Option<Box<dyn serialport::SerialPort>> {
    let mut wait = Duration::from_millis(100);
    loop {
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if let Ok(port) = open(config) {
            return Some(port);
        }
        wait = (wait * 2).min(Duration::from_secs(2));
    }
}

/// Shared counters and a stop flag, for running a reader on a thread.
#[derive(Debug, Clone, Default)]
pub struct SerialHandle {
    /// The counters.
    pub counters: Arc<SerialCounters>,
    /// Set to stop the reader.
    pub stop: Arc<AtomicBool>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_time_is_anchored_then_followed() {
        let mut clock = DeviceClock::default();
        assert_eq!(clock.session_time(Some(100.0), 5.0), 5.0);
        // USB jitter in the host time does not move the samples.
        assert!((clock.session_time(Some(100.01), 5.03) - 5.01).abs() < 1e-9);
        // A device reset (time backwards) re-anchors.
        let t = clock.session_time(Some(0.5), 5.2);
        assert_eq!(t, 5.2);
        assert!((clock.session_time(Some(0.51), 5.2) - 5.21).abs() < 1e-9);
        // No device time: host time, but never backwards.
        let mut host = DeviceClock::default();
        assert_eq!(host.session_time(None, 1.0), 1.0);
        assert!(host.session_time(None, 1.0) > 1.0);
    }
}
