//! Session commands on real files, a real pseudo-terminal and a real UDP socket.

mod common;

use common::{limbfuse, ok, scratch};
use std::io::Write;
use std::net::UdpSocket;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_str(&ok(out)).unwrap()
}

#[test]
fn a_recorded_simulation_replays_bit_for_bit_and_scores_as_eval_paper() {
    let file = scratch("sim.session");
    let f = file.to_str().unwrap();
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seed",
        "2",
        "--out",
        f,
    ]));
    let digest = |out: String| {
        out.lines()
            .last()
            .unwrap()
            .rsplit(' ')
            .next()
            .unwrap()
            .to_string()
    };
    let first = digest(ok(&limbfuse(&["replay", f])));
    assert_eq!(
        first,
        digest(ok(&limbfuse(&["replay", f, "--as-fast-as-possible"])))
    );

    let session = json(&limbfuse(&["eval", "session", f, "--json"]));
    let paper = json(&limbfuse(&["eval", "paper", "--seed", "2", "--json"]));
    for (s, p) in session["methods"]
        .as_array()
        .unwrap()
        .iter()
        .zip(paper["methods"].as_array().unwrap())
    {
        assert_eq!(s["name"], p["name"]);
        for joint in ["elbow", "wrist"] {
            let a = s[format!("{joint}_error_m")].as_f64().unwrap();
            let b = p[joint]["mean_m"].as_f64().unwrap();
            assert!((a - b).abs() < 1e-9, "{} {joint}: {a} vs {b}", s["name"]);
        }
        // The latency the method found, beside its errors: the simulated Kinect is 60 ms late.
        let latency = &s["camera_latency_estimate_s"];
        if s["name"] == "limbfuse" {
            let latency = latency.as_f64().expect("limbfuse estimates the latency");
            assert!((latency - 0.06).abs() < 0.02, "{latency}");
        } else {
            assert!(latency.is_null(), "{}: {latency}", s["name"]);
        }
    }

    // The same recording with every IMU turned at random: limbfuse finds the mountings, from the
    // protocol's first arm drops (this session has no mounting raise: the arms follow Kinect
    // for the first half minute), and stays well below the paper's method.
    let out = limbfuse(&[
        "eval",
        "session",
        f,
        "--mounting",
        "random",
        "--mounting-seed",
        "3",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        stderr.matches("limbfuse finds the mounting").count(),
        4,
        "{stderr}"
    );
    let remounted = json(&out);
    let wrist = |v: &serde_json::Value, name: &str| {
        v["methods"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name)
            .unwrap()["wrist_error_m"]
            .as_f64()
            .unwrap()
    };
    println!(
        "wrist, IMUs turned at random: limbfuse {:.2} cm (aligned {:.2}), kalkbrenner {:.2} cm (aligned {:.2})",
        wrist(&remounted, "limbfuse") * 100.0,
        wrist(&session, "limbfuse") * 100.0,
        wrist(&remounted, "kalkbrenner") * 100.0,
        wrist(&session, "kalkbrenner") * 100.0,
    );
    assert!(wrist(&remounted, "limbfuse") < 1.6 * wrist(&session, "limbfuse"));
    assert!(wrist(&remounted, "limbfuse") < 0.6 * wrist(&remounted, "kalkbrenner"));
    let bad = limbfuse(&["eval", "session", f, "--mounting", "upside-down"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--mounting must be random"));

    // Cut mid-line: every complete record still loads, the cut one is reported.
    let bytes = std::fs::read(&file).unwrap();
    let cut = scratch("cut.session");
    std::fs::write(&cut, &bytes[..bytes.len() - 123]).unwrap();
    let out = limbfuse(&["replay", cut.to_str().unwrap()]);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cut off"));
}

#[test]
fn the_shipped_keraal_session_replays() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
    );
    let text = ok(&limbfuse(&["replay", file, "--method", "kinect_corrected"]));
    assert!(text.contains("197 events (197 skeleton frames)"), "{text}");
    let v = json(&limbfuse(&[
        "eval",
        "session",
        file,
        "--method",
        "kinect_raw",
        "--json",
    ]));
    let sd = v["methods"][0]["forearm_length"]["std_m"].as_f64().unwrap();
    assert!(sd > 0.001 && sd < 0.1, "{sd}");
}

#[test]
fn bad_inputs_fail_clearly() {
    let out = limbfuse(&["replay", "/no/such.session"]);
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("/no/such.session")
    );
    let newer = scratch("newer.session");
    std::fs::write(&newer, "(format:\"limbfuse-session\",version:7)\n").unwrap();
    let out = limbfuse(&["eval", "session", newer.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("version 7 is newer"));
    let out = limbfuse(&["replay", newer.to_str().unwrap(), "--method", "magic"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown method"));
    let out = limbfuse(&[
        "import",
        "utd-mhad",
        "--skeleton",
        "/no/sk.csv",
        "--inertial",
        "/no/in.csv",
        "--out",
        "/tmp/x",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/sk.csv"));
    let out = limbfuse(&[
        "record",
        "--imu-serial",
        "/dev/ttyLIMBFUSE-NOPE",
        "--seconds",
        "1",
        "--out",
        scratch("x").to_str().unwrap(),
    ]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("/dev/ttyLIMBFUSE-NOPE")
    );
    let out = limbfuse(&[
        "record",
        "--skeleton-udp",
        "nonsense",
        "--seconds",
        "1",
        "--out",
        scratch("y").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nonsense"));
}

/// A child's standard error, read on a thread as it comes, so a test can wait for what it says.
#[cfg(unix)]
struct Watched(std::sync::Arc<std::sync::Mutex<String>>);

#[cfg(unix)]
impl Watched {
    fn new(mut from: impl std::io::Read + Send + 'static) -> Watched {
        let text = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let sink = text.clone();
        std::thread::spawn(move || {
            let mut buffer = [0u8; 4096];
            while let Ok(n) = from.read(&mut buffer) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&buffer[..n]));
            }
        });
        Watched(text)
    }

    /// Waits until `done` holds for what was said so far; a generous deadline, since a loaded
    /// machine can be slow to start a debug binary.
    fn wait_for(&self, what: &str, done: impl Fn(&str) -> bool) {
        let deadline = std::time::Instant::now() + Duration::from_secs(60);
        loop {
            let text = self.0.lock().unwrap().clone();
            if done(&text) {
                return;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "timed out waiting for {what}; it said:\n{text}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

#[cfg(unix)]
#[test]
fn record_reads_a_serial_imu_and_a_udp_stream() {
    use serialport::{SerialPort, TTYPort};
    let (mut device, slave) = TTYPort::pair().unwrap();
    let port = slave.name().unwrap();
    drop(slave);
    let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
    let address = probe.local_addr().unwrap().to_string();
    drop(probe);
    let file = scratch("devices.session");
    // No --seconds: the recording runs until the test has seen everything arrive and stops it,
    // as a user stops one with Ctrl-C; no guess at how long a loaded machine takes.
    let mut child = Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args([
            "record",
            "--imu-serial",
            &port,
            "--skeleton-udp",
            &address,
            "--out",
            file.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = Watched::new(child.stderr.take().unwrap());
    // Once it says it records, the port is open and the socket bound: nothing sent is lost.
    stderr.wait_for("the recorder to start", |text| text.contains("recording "));
    // The device: header, samples, a garbage line. The bridge: two skeleton frames.
    device
        .write_all(b"# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200\n")
        .unwrap();
    for i in 0..50u64 {
        writeln!(device, "{},1,0,0,16384,0,0,0,0", i * 5000).unwrap();
    }
    device.write_all(b"junk\n").unwrap();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    for i in 0..2 {
        let frame = limbfuse::SkeletonFrame::empty(i as f64 / 30.0, 1);
        sender
            .send_to(&limbfuse_io::udp::encode_skeleton(&frame, None), &address)
            .unwrap();
    }
    // The live line, rewritten every half second, counts what is already in the file.
    let serial = format!("serial {port}: ");
    stderr.wait_for("the live line to count everything", |text| {
        text.split('\r').any(|line| {
            line.split("  ").any(|part| {
                part.starts_with(&serial) && part.contains("50 events, 1 malformed, 0 dropped")
            }) && line.split("  ").any(|part| {
                part.starts_with("udp ") && part.contains("2 events, 0 malformed, 0 dropped")
            })
        })
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let session = limbfuse_io::session::read_session(&file).unwrap();
    let imu = session
        .events
        .iter()
        .filter(|e| matches!(e, limbfuse::SensorEvent::Imu(_)))
        .count();
    let frames = session.events.len() - imu;
    assert_eq!((imu, frames), (50, 2));
    assert!(
        session
            .events
            .iter()
            .any(|e| matches!(e, limbfuse::SensorEvent::Imu(s) if s.device_id == 1))
    );
}

#[test]
fn record_stops_after_its_seconds_and_sums_up_each_source() {
    let file = scratch("quiet.session");
    let out = limbfuse(&[
        "record",
        "--skeleton-udp",
        "127.0.0.1:0",
        "--seconds",
        "0.3",
        "--out",
        file.to_str().unwrap(),
    ]);
    let text = ok(&out);
    assert!(
        text.contains("0 records (udp 127.0.0.1:")
            && text.contains(": 0 events, 0 malformed, 0 dropped)"),
        "{text}"
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("for 0.3 s"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn send_streams_a_session_over_udp() {
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let address = receiver.local_addr().unwrap().to_string();
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
    );
    let text = ok(&limbfuse(&[
        "send", file, "--to", &address, "--speed", "50",
    ]));
    assert!(text.contains("sent 197 skeleton frames"));
    let mut buffer = [0u8; 2048];
    let (n, _) = receiver.recv_from(&mut buffer).unwrap();
    let datagram = limbfuse_io::udp::decode_skeleton(&buffer[..n]).unwrap();
    assert_eq!(datagram.frame.timestamp, 0.0);
}

/// A copy of the simulated session `from` keeping only the IMU samples `keep` accepts.
fn filtered(from: &std::path::Path, to: &std::path::Path, keep: impl Fn(u32) -> bool) {
    use limbfuse_io::session::{SessionRecord, SessionWriter, TruthRecord};
    let session = limbfuse_io::session::read_session(from).unwrap();
    let mut writer = SessionWriter::create(to, &session.header).unwrap();
    let mut truth = session.truth.iter();
    for event in &session.events {
        if let limbfuse::SensorEvent::Imu(s) = event
            && !keep(s.device_id)
        {
            continue;
        }
        writer.write(&SessionRecord::from_event(event)).unwrap();
        if matches!(event, limbfuse::SensorEvent::Skeleton(_)) {
            let t: &TruthRecord = truth.next().unwrap();
            writer.write(&SessionRecord::Truth(*t)).unwrap();
        }
    }
}

#[test]
fn eval_session_reports_methods_without_their_imus_as_not_applicable() {
    let full = scratch("imus.session");
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seconds",
        "12",
        "--out",
        full.to_str().unwrap(),
    ]));
    let none = scratch("no-imu.session");
    filtered(&full, &none, |_| false);
    let left = scratch("left-imu.session");
    filtered(&full, &left, |id| id < 2);

    let v = json(&limbfuse(&[
        "eval",
        "session",
        none.to_str().unwrap(),
        "--json",
    ]));
    for m in v["methods"].as_array().unwrap() {
        let name = m["name"].as_str().unwrap();
        if name.starts_with("kinect") {
            assert_eq!(m["applicable"], true, "{m}");
            assert!(m["elbow_error_m"].as_f64().unwrap() > 0.0, "{m}");
        } else {
            assert_eq!(m["applicable"], false, "{m}");
            for key in ["elbow_error_m", "wrist_error_m", "elbow_jitter_m", "frames"] {
                assert!(m[key].is_null(), "{name} {key}: {m}");
            }
            assert!(m["reason"].as_str().unwrap().contains("IMU"), "{m}");
        }
    }
    let text = ok(&limbfuse(&["eval", "session", none.to_str().unwrap()]));
    let row = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} row in\n{text}"))
            .to_string()
    };
    assert_eq!(row("limbfuse").matches("n/a").count(), 6, "{text}");
    assert!(!row("kinect_raw").contains("n/a"), "{text}");

    // IMUs on the left arm only: imu_only is measured on that arm alone, the others on both.
    let v = json(&limbfuse(&[
        "eval",
        "session",
        left.to_str().unwrap(),
        "--json",
    ]));
    let method = |name: &str| {
        v["methods"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name)
            .unwrap()
            .clone()
    };
    assert_eq!(method("imu_only")["arms"], serde_json::json!(["left"]));
    assert_eq!(method("imu_only")["applicable"], true);
    assert_eq!(
        method("limbfuse")["arms"],
        serde_json::json!(["left", "right"])
    );
    // Its error is the left arm's alone: the mean over the scored frames (in a sequence, after
    // the calibration) of the left elbow's distance from the truth.
    let session = limbfuse_io::session::read_session(&left).unwrap();
    let config = &session.header.config;
    let mut tracker = limbfuse::fusion::LimbTracker::new(
        limbfuse::fusion::FusionMethod::ImuOnly,
        config,
        &session.header.devices,
    );
    let (mut sum, mut n) = (0.0, 0);
    for event in &session.events {
        tracker.process(event);
        let limbfuse::SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        let truth = session
            .truth
            .iter()
            .find(|t| t.timestamp == frame.timestamp);
        if frame.timestamp < config.fusion.calibration_s + 0.5 {
            continue;
        }
        if let (Some(t), Some(arm)) = (
            truth.filter(|t| t.sequence.is_some()),
            tracker.arm(limbfuse::Side::Left),
        ) {
            sum += arm
                .elbow
                .as_dvec3()
                .distance(limbfuse::glam::DVec3::from_array(t.arms[0].elbow));
            n += 1;
        }
    }
    assert!(n > 100);
    let reported = method("imu_only")["elbow_error_m"].as_f64().unwrap();
    assert!(
        (reported - sum / n as f64).abs() < 1e-9,
        "{reported} vs {}",
        sum / n as f64
    );
    let text = ok(&limbfuse(&["eval", "session", left.to_str().unwrap()]));
    assert!(
        text.contains("imu_only is measured on the arm with IMU samples only"),
        "{text}"
    );
}

#[test]
fn replay_counts_the_streams_rejected_samples() {
    // The router drops a non-finite timestamp before any tracker sees it; replay still counts
    // it, as the one tracker it ran before did.
    let file = scratch("to-spoil.session");
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seconds",
        "5",
        "--out",
        file.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let first = |kind: &str| *lines.iter().skip(50).find(|l| l.starts_with(kind)).unwrap();
    let nan = |line: &str| {
        let start = line.find("timestamp:").unwrap() + "timestamp:".len();
        let end = start + line[start..].find(',').unwrap();
        format!("{}NaN{}", &line[..start], &line[end..])
    };
    let (imu, frame) = (first("Imu("), first("Skeleton("));
    let mut spoiled: Vec<String> = lines[..100].iter().map(|l| l.to_string()).collect();
    // Each once again (not after the last of its device or body), and each with a NaN time.
    spoiled.extend([imu.to_string(), nan(imu), nan(frame), frame.to_string()]);
    spoiled.extend(lines[100..].iter().map(|l| l.to_string()));
    let bad = scratch("spoiled.session");
    std::fs::write(&bad, spoiled.join("\n") + "\n").unwrap();
    let out = ok(&limbfuse(&["replay", bad.to_str().unwrap()]));
    assert!(
        out.contains("rejected: 2 non-finite, 2 out of order;"),
        "{out}"
    );
}

#[cfg(unix)]
#[test]
fn record_takes_a_slimevr_trackers_orientations() {
    use limbfuse::glam::Quat;
    use limbfuse_io::slimevr::{
        EmulatedTracker, Handshake, MacAddress, RotationKind, TrackerPacket,
    };
    let trackers = scratch("trackers.ron");
    std::fs::write(
        &trackers,
        "// One tracker on the left forearm; it shakes hands by itself: no discovery.\n(\n    \
         discovery: None,\n    trackers: [\n        \
         (mac: \"24:0A:C4:11:22:33\", side: Left, segment: Forearm, device_id: 1),\n    ],\n)\n",
    )
    .unwrap();
    let file = scratch("slimevr.session");
    let mut child = Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args([
            "record",
            "--slimevr",
            "127.0.0.1:0",
            "--trackers",
            trackers.to_str().unwrap(),
            "--out",
            file.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = Watched::new(child.stderr.take().unwrap());
    stderr.wait_for("the recorder to start", |text| text.contains("recording "));
    // "recording slimevr 127.0.0.1:PORT into …": the port the system chose.
    let said = stderr.0.lock().unwrap().clone();
    let server: std::net::SocketAddr = said
        .split("recording slimevr ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no address in {said:?}"));
    let mut tracker = EmulatedTracker::new(server).unwrap();
    let handshake = Handshake {
        board: 4,
        imu: 10,
        mcu: 2,
        protocol_version: 19,
        firmware: "0.5.3".into(),
        mac: Some(MacAddress([0x24, 0x0a, 0xc4, 0x11, 0x22, 0x33])),
    };
    let delay = tracker
        .shake_hands(&handshake, Duration::from_secs(1), Duration::from_secs(60))
        .unwrap();
    println!(
        "record --slimevr: handshake answered in {:.3} ms",
        delay.as_secs_f64() * 1e3
    );
    let sent: Vec<Quat> = (0..30)
        .map(|i| Quat::from_rotation_z(0.05 * i as f32) * Quat::from_rotation_x(0.3))
        .collect();
    for rotation in &sent {
        tracker
            .send(&TrackerPacket::Rotation {
                sensor_id: 0,
                kind: RotationKind::Normal,
                rotation: *rotation,
                accuracy: 0,
            })
            .unwrap();
    }
    tracker.send_raw(b"garbage").unwrap();
    stderr.wait_for("the live line to count everything", |text| {
        text.split('\r').any(|line| {
            line.split("  ").any(|part| {
                part.starts_with("slimevr ") && part.contains("30 events, 1 malformed, 0 dropped")
            })
        })
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let session = limbfuse_io::session::read_session(&file).unwrap();
    assert_eq!(session.header.version, 3);
    assert_eq!(session.header.orientation_devices, vec![1]);
    assert!(
        session.header.notes.contains("24:0A:C4:11:22:33"),
        "{:?}",
        session.header
    );
    let got: Vec<Quat> = session
        .events
        .iter()
        .filter_map(|e| match e {
            limbfuse::SensorEvent::Orientation(s) if s.device_id == 1 => Some(s.orientation),
            _ => None,
        })
        .collect();
    assert_eq!(got.len(), 30);
    let worst = got
        .iter()
        .zip(&sent)
        .map(|(a, b)| {
            (limbfuse::glam::Vec4::from(*a) - limbfuse::glam::Vec4::from(*b))
                .abs()
                .max_element()
        })
        .fold(0.0f32, f32::max);
    println!(
        "record --slimevr: 30 orientations recorded, worst difference from those sent {worst:e}"
    );
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn a_bad_trackers_file_is_named_with_its_line() {
    let trackers = scratch("bad-trackers.ron");
    std::fs::write(
        &trackers,
        "(\n    trackers: [\n        (mac: \"24:0A:C4:11:22:33\", side: Left, segment: Forearm),\n        \
         (mac: \"24:0A:C4:11:22\", side: Left, segment: UpperArm),\n    ],\n)\n",
    )
    .unwrap();
    let out = limbfuse(&[
        "record",
        "--slimevr",
        "--trackers",
        trackers.to_str().unwrap(),
        "--seconds",
        "0.1",
        "--out",
        scratch("never.session").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad-trackers.ron:4:") && err.contains("not a MAC address"),
        "{err}"
    );
}

#[test]
fn a_zero_mac_address_in_a_trackers_file_says_to_name_the_tracker_by_its_address() {
    let trackers = scratch("zero-mac-trackers.ron");
    std::fs::write(
        &trackers,
        "(\n    discovery: None,\n    trackers: [\n        \
         (mac: \"00:00:00:00:00:00\", side: Left, segment: Forearm),\n    ],\n)\n",
    )
    .unwrap();
    let out = limbfuse(&[
        "record",
        "--slimevr",
        "127.0.0.1:0",
        "--trackers",
        trackers.to_str().unwrap(),
        "--seconds",
        "0.1",
        "--out",
        scratch("never-zero-mac.session").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("zero-mac-trackers.ron:4:10: field `trackers.mac`")
            && err.contains("write `address: \"192.168.1.40\"`"),
        "{err}"
    );
}

#[cfg(unix)]
#[test]
fn record_takes_a_vmc_senders_tracker_and_bone() {
    use limbfuse::glam::{Quat, Vec4};
    use limbfuse::whole_body::Bone;
    use limbfuse_io::vmc::input::stage_to_earth;
    use limbfuse_io::vmc::{from_unity, to_unity};
    use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
    let map = scratch("vmc_map.ron");
    std::fs::write(
        &map,
        "// A tracker on the right forearm, the sender's left forearm bone.\n(\n    sources: [\n        \
         (tracker: \"LHR-0001\", side: Right, segment: Forearm, device_id: 1),\n        \
         (bone: \"LeftLowerArm\", side: Left, segment: Forearm, device_id: 2),\n    ],\n)\n",
    )
    .unwrap();
    let file = scratch("vmc.session");
    let mut child = Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args([
            "record",
            "--vmc-in",
            "127.0.0.1:0",
            "--vmc-map",
            map.to_str().unwrap(),
            "--out",
            file.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = Watched::new(child.stderr.take().unwrap());
    stderr.wait_for("the recorder to start", |text| text.contains("recording "));
    // "recording vmc 127.0.0.1:PORT into …": the port the system chose.
    let said = stderr.0.lock().unwrap().clone();
    let receiver: std::net::SocketAddr = said
        .split("recording vmc ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no address in {said:?}"));
    let sent: Vec<Quat> = (0..30)
        .map(|i| Quat::from_rotation_z(0.05 * i as f32) * Quat::from_rotation_x(0.3))
        .collect();
    let message = |addr: &str, name: &str, rotation: Quat| {
        let (p, q) = to_unity(limbfuse::glam::Vec3::new(0.1, 1.0, 0.2), rotation);
        let mut args = vec![OscType::String(name.into())];
        args.extend(p.into_iter().chain(q).map(OscType::Float));
        OscPacket::Message(OscMessage {
            addr: addr.into(),
            args,
        })
    };
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    for rotation in &sent {
        let bundle = OscPacket::Bundle(OscBundle {
            timetag: OscTime {
                seconds: 0,
                fractional: 1,
            },
            content: vec![
                message("/VMC/Ext/Tra/Pos", "LHR-0001", *rotation),
                message("/VMC/Ext/Bone/Pos", "LeftLowerArm", rotation.inverse()),
                message("/VMC/Ext/Bone/Pos", "RightLowerArm", *rotation),
            ],
        });
        sender
            .send_to(&rosc::encoder::encode(&bundle).unwrap(), receiver)
            .unwrap();
    }
    sender.send_to(b"garbage", receiver).unwrap();
    stderr.wait_for("the live line to count everything", |text| {
        text.split('\r').any(|line| {
            line.split("  ").any(|part| {
                part.starts_with("vmc ") && part.contains("60 events, 1 malformed, 0 dropped")
            })
        })
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let session = limbfuse_io::session::read_session(&file).unwrap();
    assert_eq!(session.header.orientation_devices, vec![1, 2]);
    assert!(
        session.header.notes.contains("VMC tracker LHR-0001")
            && session.header.notes.contains("VMC bone LeftLowerArm"),
        "{:?}",
        session.header
    );
    let of = |id: u32| -> Vec<Quat> {
        session
            .events
            .iter()
            .filter_map(|e| match e {
                limbfuse::SensorEvent::Orientation(s) if s.device_id == id => Some(s.orientation),
                _ => None,
            })
            .collect()
    };
    let (tracker, bone) = (of(1), of(2));
    assert_eq!((tracker.len(), bone.len()), (30, 30));
    // What the map says: converted from Unity's frame, into limbfuse's z-up earth frame; the bone
    // (its parents never sent: at rest) in its segment frame.
    let difference = |a: Quat, b: Quat| (Vec4::from(a) - Vec4::from(b)).abs().max_element();
    let converted = |q: Quat| {
        let (p, q) = to_unity(limbfuse::glam::Vec3::ZERO, q);
        stage_to_earth() * from_unity(p, q).1
    };
    let worst = sent
        .iter()
        .zip(tracker.iter().zip(&bone))
        .map(|(q, (t, b))| {
            difference(*t, converted(*q)).max(difference(
                *b,
                converted(q.inverse()) * Bone::LeftLowerArm.t_pose_frame(),
            ))
        })
        .fold(0.0f32, f32::max);
    println!(
        "record --vmc-in: 60 orientations recorded, worst difference from those sent {worst:e}"
    );
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn a_bad_vmc_map_is_named_with_its_line() {
    let map = scratch("bad-vmc-map.ron");
    std::fs::write(
        &map,
        "(\n    sources: [\n        (bone: \"LeftLowerArm\", side: Left, segment: Forearm),\n        \
         (bone: \"LeftElbow\", side: Left, segment: UpperArm),\n    ],\n)\n",
    )
    .unwrap();
    let out = limbfuse(&[
        "record",
        "--vmc-in",
        "--vmc-map",
        map.to_str().unwrap(),
        "--seconds",
        "0.1",
        "--out",
        scratch("never.session").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad-vmc-map.ron:4:") && err.contains("LeftElbow"),
        "{err}"
    );
}

#[test]
fn replay_takes_orientation_samples_and_counts_the_non_unit_ones() {
    use limbfuse::glam::Quat;
    use limbfuse::{ImuPlacement, LimbFuseConfig, OrientationSample, SkeletonFrame};
    use limbfuse_io::session::{SessionHeader, SessionRecord, SessionWriter};
    let file = scratch("orientations.session");
    let header = SessionHeader::new(
        "test",
        ImuPlacement::both_arms()[..2].to_vec(),
        LimbFuseConfig::default(),
    )
    .with_orientation_devices(vec![0, 1]);
    let mut writer = SessionWriter::create(&file, &header).unwrap();
    for k in 0..100 {
        let t = f64::from(k) * 0.01;
        for device_id in [0, 1] {
            // One sample is no rotation: twice a unit quaternion.
            let scale = if k == 50 && device_id == 1 { 2.0 } else { 1.0 };
            let sample = OrientationSample {
                timestamp: t,
                device_id,
                orientation: Quat::from_rotation_z(0.1 * t as f32) * scale,
                acceleration: None,
                rotation_rate: None,
            };
            writer
                .write(&SessionRecord::DeviceOrientation(sample))
                .unwrap();
        }
        if k % 3 == 0 {
            writer
                .write(&SessionRecord::Skeleton(SkeletonFrame::empty(t, 1)))
                .unwrap();
        }
    }
    let text = ok(&limbfuse(&["replay", file.to_str().unwrap()]));
    assert!(text.contains("234 events (34 skeleton frames)"), "{text}");
    assert!(
        text.contains("rejected: 0 non-finite, 0 out of order;")
            && text.contains("\nrejected orientations: 1 not of unit length"),
        "{text}"
    );
}
