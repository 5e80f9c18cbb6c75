//! The serial reader through real pseudo-terminals: a writer plays the device, including garbage,
//! a burst, a hang-up and a reconnection under the same path (as a udev symlink behaves).

#![cfg(unix)]

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use limbfuse::SensorEvent;
use limbfuse_io::serial::{SerialEvent, SerialHandle, SerialImuConfig, run_serial_imu};
use serialport::{SerialPort, TTYPort};

/// A pseudo-terminal pair whose slave is reachable at `link`; returns the master (the device).
fn plug_in(link: &PathBuf) -> TTYPort {
    let (master, slave) = TTYPort::pair().expect("a pseudo-terminal");
    let name = slave.name().expect("the slave has a path");
    drop(slave); // the reader opens it by path, as it would a real port
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(name, link).unwrap();
    master
}

/// Waits for what another thread does, with a deadline generous for a loaded machine.
fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The next `n` events, and no more. The reader bumps its counter just before it hands a sample
/// on, so a counter at `n` does not mean the channel holds `n` yet: wait for them.
fn take(received: &mpsc::Receiver<SensorEvent>, n: usize) -> Vec<SensorEvent> {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut events = Vec::with_capacity(n);
    while events.len() < n {
        let left = deadline.saturating_duration_since(Instant::now());
        events.push(
            received
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("{} of {n} events arrived", events.len())),
        );
    }
    assert!(received.try_recv().is_err(), "more than {n} events");
    events
}

#[test]
fn a_device_streams_hangs_up_and_comes_back() {
    let link = std::env::temp_dir().join(format!("limbfuse-tty-{}", std::process::id()));
    let mut device = plug_in(&link);
    let config = SerialImuConfig::new(link.display().to_string());
    let handle = SerialHandle::default();
    let (events, received) = mpsc::channel();
    let (states, state_changes) = mpsc::channel();
    let reader = {
        let handle = handle.clone();
        let config = config.clone();
        std::thread::spawn(move || {
            run_serial_imu(
                &config,
                Instant::now(),
                &handle.counters,
                &handle.stop,
                |e| events.send(e).is_ok(),
                |s| {
                    let _ = states.send(s);
                },
            )
        })
    };
    wait_for("the port to open", || {
        handle.counters.open.load(Ordering::Relaxed)
    });

    // A partial line first (we joined mid-stream), the header, samples, garbage, a burst.
    device
        .write_all(b"7,0,1\n# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200\n")
        .unwrap();
    for i in 0..5u64 {
        writeln!(device, "{},0,0,0,16384,131,0,0,-2857", 1000 + i * 5000).unwrap();
    }
    device.write_all(b"\xff\xfe garbage \x00\n1,2,3\n").unwrap();
    let mut burst = String::new();
    for i in 0..500u64 {
        burst += &format!("{},1,0,16384,0,0,0,0,0\n", 30_000 + i * 5000);
    }
    device.write_all(burst.as_bytes()).unwrap();
    device.flush().unwrap();
    wait_for("505 samples", || {
        handle.counters.samples.load(Ordering::Relaxed) >= 505
    });
    assert_eq!(
        handle.counters.garbage.load(Ordering::Relaxed),
        3,
        "partial + binary + short line"
    );

    let samples = take(&received, 505);
    let mut last = f64::NEG_INFINITY;
    for e in &samples {
        let SensorEvent::Imu(s) = e else {
            panic!("only IMU samples")
        };
        assert!(s.timestamp > last, "timestamps increase");
        last = s.timestamp;
        assert!(s.accel.is_finite() && s.gyro.is_finite());
    }
    let SensorEvent::Imu(first) = &samples[0] else {
        unreachable!()
    };
    assert!(
        (first.accel.z - 9.80665).abs() < 1e-4 && (first.gyro.x - 1f32.to_radians()).abs() < 1e-6
    );
    assert!((first.temperature_c.unwrap() - 28.127).abs() < 1e-3);
    let SensorEvent::Imu(burst_sample) = &samples[10] else {
        unreachable!()
    };
    assert_eq!(burst_sample.device_id, 1, "the firmware's id field");

    // Unplug: the reader reports the loss and keeps trying.
    drop(device);
    let _ = std::fs::remove_file(&link);
    wait_for("the loss", || {
        handle.counters.lost.load(Ordering::Relaxed) == 1
    });
    assert!(!handle.counters.open.load(Ordering::Relaxed));
    // Stay unplugged for a few reopen attempts (nothing below depends on how many).
    std::thread::sleep(Duration::from_millis(300));

    // Plug back in at the same path: the reader resumes by itself.
    let mut device = plug_in(&link);
    wait_for("the reopen", || {
        handle.counters.reopened.load(Ordering::Relaxed) == 1
    });
    device
        .write_all(b"# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200\n")
        .unwrap();
    for i in 0..10u64 {
        writeln!(device, "{},0,0,0,16384,0,0,0,0", 5000 + i * 5000).unwrap();
    }
    wait_for("samples after the reconnect", || {
        handle.counters.samples.load(Ordering::Relaxed) >= 515
    });
    let after = take(&received, 10);
    let SensorEvent::Imu(resumed) = &after[0] else {
        unreachable!()
    };
    assert!(
        resumed.timestamp > last,
        "session time goes on across the reconnect"
    );

    handle.stop.store(true, Ordering::Relaxed);
    assert_eq!(reader.join().unwrap(), Ok(()));
    let changes: Vec<SerialEvent> = state_changes.try_iter().collect();
    assert_eq!(changes.len(), 3, "{changes:?}");
    assert!(
        matches!(&changes[1], SerialEvent::Lost(why) if why.contains(&link.display().to_string()))
    );
    let _ = std::fs::remove_file(&link);
}

#[test]
fn a_missing_port_or_a_file_that_is_no_port_is_a_clear_error() {
    let handle = SerialHandle::default();
    let run = |path: &str| {
        run_serial_imu(
            &SerialImuConfig::new(path),
            Instant::now(),
            &handle.counters,
            &handle.stop,
            |_| true,
            |_| {},
        )
    };
    let err = run("/dev/ttyLIMBFUSE-NOPE").unwrap_err();
    assert!(err.contains("/dev/ttyLIMBFUSE-NOPE"), "{err}");

    // A path that exists but is no serial port.
    let not_a_port =
        std::env::temp_dir().join(format!("limbfuse-not-a-port-{}", std::process::id()));
    std::fs::write(&not_a_port, b"").unwrap();
    let err = run(&not_a_port.display().to_string()).unwrap_err();
    assert!(err.contains(&not_a_port.display().to_string()), "{err}");
    let _ = std::fs::remove_file(&not_a_port);

    let mut bad = SerialImuConfig::new("/dev/null");
    bad.stream.remap.0 = [1, 1, 3];
    let err = run_serial_imu(
        &bad,
        Instant::now(),
        &handle.counters,
        &handle.stop,
        |_| true,
        |_| {},
    )
    .unwrap_err();
    assert!(err.contains("remap"), "{err}");
}

#[test]
fn the_serial_source_counts_garbage_and_stops_when_dropped() {
    use limbfuse_io::source::{SampleSource, SourceState, serial_imu};
    let link = std::env::temp_dir().join(format!("limbfuse-tty-source-{}", std::process::id()));
    let mut device = plug_in(&link);
    let mut source = serial_imu(SerialImuConfig::new(link.display().to_string()));
    source.start(Instant::now());
    wait_for("the port to open", || {
        source.state() == SourceState::Running
    });
    device
        .write_all(b"# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200\n")
        .unwrap();
    device.write_all(b"garbage\n1,2,3\n").unwrap();
    writeln!(device, "1000,0,0,0,16384,0,0,0,0").unwrap();
    device.write_all(b"\xff\n").unwrap();
    writeln!(device, "6000,0,0,0,16384,0,0,0,0").unwrap();
    device.flush().unwrap();
    let mut events = Vec::new();
    // The last sample follows the garbage: once it is in, the garbage has been counted.
    wait_for("two samples", || {
        source.poll(f64::INFINITY, &mut events);
        events.len() == 2
    });
    assert_eq!((source.malformed(), source.dropped()), (3, 0));

    // Unplugged for good: the source reports the loss; dropped, its reader stops reopening.
    drop(device);
    let _ = std::fs::remove_file(&link);
    wait_for("the loss", || {
        matches!(source.state(), SourceState::Reconnecting(_))
    });
    #[cfg(target_os = "linux")]
    assert_eq!(reader_threads(), 1);
    drop(source);
    #[cfg(target_os = "linux")]
    wait_for("the reader to end", || reader_threads() == 0);
}

/// Threads of this process named as `ThreadSource` names a serial reader (Linux keeps the
/// first 15 bytes of a name); no other test in this file starts one.
#[cfg(target_os = "linux")]
fn reader_threads() -> usize {
    std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter_map(|task| std::fs::read_to_string(task.ok()?.path().join("comm")).ok())
        .filter(|name| name.trim_end() == "limbfuse serial")
        .count()
}
