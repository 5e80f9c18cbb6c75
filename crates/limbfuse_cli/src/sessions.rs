//! `limbfuse record`, `replay`, `send` and `eval session`: session files made, played and measured.

use std::io::Write as _;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::Path;
use std::time::{Duration, Instant};

use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::glam::Vec3;
use limbfuse::input::InputGuard;
use limbfuse::people::PeopleChange;
use limbfuse::whole_body::{Bone, StandingFeet, WholeBody};
use limbfuse::{FloorPlane, ImuPlacement, LimbFuseConfig, SensorEvent, Side};
use limbfuse_eval::session::{UserEvaluation, evaluate, has_several_people, router};
use limbfuse_io::character::{Ground, GroundSource};
use limbfuse_io::serial::SerialImuConfig;
use limbfuse_io::session::{
    ArmTruth, SessionHeader, SessionRecord, SessionWriter, TruthRecord, read_session,
};
use limbfuse_io::slimevr::load_slimevr_config;
use limbfuse_io::source::{
    SampleSource, SourceSet, SourceState, serial_imu, slimevr_trackers, udp_skeletons, vmc_input,
};
use limbfuse_io::udp::encode_skeleton;
use limbfuse_io::vmc::{VmcStream, load_vmc_config};
use limbfuse_sim::body::Subject;
use limbfuse_sim::scene::{PasserBy, Reidentification, SecondUser};
use limbfuse_sim::{SimConfig, simulate};
use serde_json::json;

/// What `limbfuse record --simulate` plays.
pub struct Simulation {
    /// The seed.
    pub seed: u64,
    /// From this time on, s, the camera gives the user a new body id.
    pub reidentify_at: Option<f64>,
    /// How long before the re-identification the camera reports no frame of the user, s.
    pub reidentify_gap_s: f64,
    /// Someone without IMUs walks through the view for 10 s from this time, s.
    pub passer_by: Option<f64>,
    /// A second user with IMUs this far to the first user's side, m.
    pub second_user_at: Option<f64>,
}

impl Simulation {
    /// The simulator's configuration, and a description of the scene for the header.
    fn config(&self) -> Result<(SimConfig, String), String> {
        let mut config = SimConfig {
            seed: self.seed,
            ..SimConfig::default()
        };
        let mut source = format!("simulator seed {}", self.seed);
        let scene = &mut config.scene;
        if let Some(spacing) = self.second_user_at {
            if !spacing.is_finite() {
                return Err(format!(
                    "--two-users must be a distance in metres, got {spacing}"
                ));
            }
            let default = SecondUser::default();
            let user = SecondUser {
                subject: Subject {
                    lateral_m: spacing,
                    ..default.subject
                },
                ..default
            };
            source += &format!(
                ", a second user (body {}, IMUs {}) {spacing} m to the side",
                user.body_id,
                device_range(&user.placements)
            );
            scene.second_user = Some(user);
        }
        if let Some(start) = self.passer_by {
            if !(start >= 0.0 && start.is_finite()) {
                return Err(format!(
                    "--passer-by must be a time in seconds, 0 or more, got {start}"
                ));
            }
            let passer = PasserBy {
                start_s: start,
                ..PasserBy::default()
            };
            source += &format!(
                ", a passer-by (body {}) from {start} s for {} s",
                passer.body_id, passer.duration_s
            );
            scene.passer_by = Some(passer);
        }
        if let Some(at) = self.reidentify_at {
            if !(at >= 0.0 && at.is_finite()) {
                return Err(format!(
                    "--reidentify-at must be a time in seconds, 0 or more, got {at}"
                ));
            }
            // The next id nobody else has, as a camera counts its bodies.
            let taken: Vec<u32> = [Some(limbfuse_sim::scene::FIRST_BODY_ID)]
                .into_iter()
                .chain([
                    scene.second_user.as_ref().map(|u| u.body_id),
                    scene.passer_by.as_ref().map(|p| p.body_id),
                ])
                .flatten()
                .collect();
            let body_id = (1..).find(|id| !taken.contains(id)).unwrap_or(u32::MAX);
            let gap = self.reidentify_gap_s;
            if !(gap >= 0.0 && gap.is_finite()) {
                return Err(format!(
                    "--reidentify-gap must be a time in seconds, 0 or more, got {gap}"
                ));
            }
            source += &format!(", the user re-identified as body {body_id} at {at} s");
            if gap > 0.0 {
                source += &format!(" after {gap} s unseen");
            }
            scene.reidentification = Some(Reidentification {
                gap_s: gap,
                ..Reidentification::at(at, body_id)
            });
        }
        Ok((config, source))
    }
}

/// `"4-7"` for devices 4 to 7.
fn device_range(placements: &[ImuPlacement]) -> String {
    let ids = placements.iter().map(|p| p.device_id);
    match (ids.clone().min(), ids.max()) {
        (Some(lo), Some(hi)) if lo != hi => format!("{lo}-{hi}"),
        (Some(lo), _) => lo.to_string(),
        _ => "none".into(),
    }
}

/// Where `limbfuse record` takes its samples from.
pub struct RecordSources {
    /// Record the simulator instead of devices.
    pub simulate: Option<Simulation>,
    /// Serial IMU ports.
    pub serial: Vec<String>,
    /// Baud rate of the serial ports.
    pub baud: u32,
    /// UDP address to receive skeletons on.
    pub udp: Option<String>,
    /// SlimeVR trackers to listen for.
    pub slimevr: Option<SlimeVrRecording>,
    /// A VMC sender's trackers and bones to receive.
    pub vmc: Option<VmcRecording>,
    /// A camera's frames through BlazePose.
    pub camera: Option<CameraRecording>,
}

/// What `limbfuse record --frames` or `--webcam` reads.
pub struct CameraRecording {
    /// Where the frames come from.
    pub frames: CameraFrames,
    /// The pose pipeline's settings.
    pub settings: limbfuse_pose::stream::PoseSettings,
}

/// Where a recorded camera's frames come from.
pub enum CameraFrames {
    /// A folder of PNG or JPEG frames, every frame used, at `fps`.
    Folder {
        /// The folder.
        dir: std::path::PathBuf,
        /// Its frame rate, Hz.
        fps: f64,
    },
    /// A webcam (feature `webcam`).
    Webcam {
        /// Its index.
        index: u32,
    },
}

impl CameraRecording {
    /// The camera as a source: the frames opened and the models loaded now, so a bad folder, a
    /// missing camera or a missing model is an error here, naming it.
    fn source(&self) -> Result<limbfuse_io::source::ThreadSource, String> {
        use limbfuse_pose::stream::{FrameFolder, FrameSource};
        let frames: Box<dyn FrameSource> = match &self.frames {
            CameraFrames::Folder { dir, fps } => {
                Box::new(FrameFolder::open(dir, *fps).map_err(|e| e.to_string())?)
            }
            #[cfg(feature = "webcam")]
            CameraFrames::Webcam { index } => Box::new(
                limbfuse_pose::webcam::Webcam::open(limbfuse_pose::webcam::WebcamConfig {
                    index: *index,
                    ..Default::default()
                })
                .map_err(|e| e.to_string())?,
            ),
            #[cfg(not(feature = "webcam"))]
            CameraFrames::Webcam { index } => {
                return Err(format!(
                    "--webcam {index}: this limbfuse was built without webcam support (build it \
                     with `--features webcam`)"
                ));
            }
        };
        let stream = self.settings.stream().map_err(|e| e.to_string())?;
        Ok(limbfuse_io::source::pose_frames(frames, stream))
    }
}

/// What `limbfuse record --vmc-in` receives.
pub struct VmcRecording {
    /// The address to listen on, where given on the command line (else the map file's).
    pub address: Option<String>,
    /// The map file: tracker serials and bone names on segments.
    pub map: std::path::PathBuf,
}

/// What `limbfuse record --slimevr` listens for.
pub struct SlimeVrRecording {
    /// The address to listen on, where given on the command line (else the trackers file's).
    pub address: Option<String>,
    /// The trackers file: MAC addresses and sensors on segments.
    pub trackers: std::path::PathBuf,
}

fn truth_record(t: &limbfuse_sim::TruthFrame) -> TruthRecord {
    let arm = |a: &limbfuse_sim::body::ArmTruth| ArmTruth {
        shoulder: a.shoulder.to_array(),
        elbow: a.elbow.to_array(),
        wrist: a.wrist.to_array(),
        hand: a.hand.to_array(),
    };
    TruthRecord {
        timestamp: t.timestamp,
        sequence: t.sequence.map(|s| s as u32),
        arms: [arm(&t.arms[0]), arm(&t.arms[1])],
        person: t.person as u32,
        body_id: t.body_id,
    }
}

/// The header of a session whose IMUs fuse their own orientation (SlimeVR trackers, a VMC
/// sender), placed as `placements`; the notes say which device each is (`names`, in the same
/// order) and where it is worn.
fn orientation_header(
    description: String,
    placements: Vec<ImuPlacement>,
    names: impl Iterator<Item = String>,
) -> SessionHeader {
    let ids = placements.iter().map(|p| p.device_id).collect();
    let notes = names
        .zip(&placements)
        .map(|(name, p)| {
            format!(
                "{name}: device {} on the {:?} {:?}",
                p.device_id, p.side, p.segment
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let mut header = SessionHeader::new(description, placements, LimbFuseConfig::default())
        .with_orientation_devices(ids);
    header.notes = notes;
    header
}

/// `limbfuse record`.
pub fn record(sources: RecordSources, seconds: Option<f64>, out: &Path) -> Result<String, String> {
    if let Some(s) = seconds
        && !(s > 0.0)
    {
        return Err(format!("--seconds must be positive, got {s}"));
    }
    if let Some(simulation) = sources.simulate {
        return record_simulation(&simulation, seconds, out);
    }
    if sources.serial.is_empty()
        && sources.udp.is_none()
        && sources.slimevr.is_none()
        && sources.vmc.is_none()
        && sources.camera.is_none()
    {
        return Err(
            "nothing to record: give --imu-serial PATH, --slimevr, --vmc-in, --skeleton-udp ADDR, \
             --frames DIR, --webcam or --simulate"
                .into(),
        );
    }
    record_devices(sources, seconds, out)
}

fn record_simulation(
    simulation: &Simulation,
    seconds: Option<f64>,
    out: &Path,
) -> Result<String, String> {
    let (config, source) = simulation.config()?;
    let session = simulate(&config);
    // Person i wears IMU set i, as the session format numbers them.
    let mut header = SessionHeader::new(
        source.clone(),
        session.placements.clone(),
        LimbFuseConfig::default(),
    )
    .with_people(
        session.people.len() as u32,
        session.imu_sets.iter().skip(1).cloned().collect(),
    );
    header.has_truth = true;
    let mut writer = SessionWriter::create(out, &header).map_err(|e| e.to_string())?;
    let end = seconds.unwrap_or(f64::INFINITY);
    let mut truth = session.truth.iter();
    for event in session.events.iter().take_while(|e| e.timestamp() <= end) {
        writer
            .write(&SessionRecord::from_event(event))
            .map_err(|e| e.to_string())?;
        if matches!(event, SensorEvent::Skeleton(_))
            && let Some(t) = truth.next()
        {
            writer
                .write(&SessionRecord::Truth(truth_record(t)))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(format!(
        "{}: {} records from {source}",
        out.display(),
        writer.records()
    ))
}

fn record_devices(
    sources: RecordSources,
    seconds: Option<f64>,
    out: &Path,
) -> Result<String, String> {
    let trackers = match &sources.slimevr {
        Some(recording) => {
            let mut config = load_slimevr_config(&recording.trackers).map_err(|e| e.to_string())?;
            if let Some(address) = &recording.address {
                config.address = address.clone();
            }
            Some(config)
        }
        None => None,
    };
    let vmc = match &sources.vmc {
        Some(recording) => {
            let mut config = load_vmc_config(&recording.map).map_err(|e| e.to_string())?;
            if let Some(address) = &recording.address {
                config.bind = address.clone();
            }
            Some(config)
        }
        None => None,
    };
    let mut header = match (&trackers, &vmc) {
        // Each tracker sensor on the device id the trackers file gives it.
        (Some(config), _) => orientation_header(
            describe(&sources),
            config.placements(),
            config
                .trackers
                .iter()
                .map(|t| format!("SlimeVR {} sensor {}", t.tracker_name(), t.sensor)),
        ),
        // Each VMC tracker or bone on the device id the map file gives it.
        (None, Some(config)) => orientation_header(
            describe(&sources),
            config.placements(),
            config.sources.iter().map(|s| match (&s.tracker, &s.bone) {
                (Some(serial), _) => format!("VMC tracker {serial}"),
                (None, Some(bone)) => format!("VMC bone {bone}"),
                (None, None) => "VMC nothing".into(),
            }),
        ),
        // Port i carries two sensors: ids 2i (upper arm) and 2i + 1 (forearm), left arm first.
        (None, None) => {
            let mut header = SessionHeader::new(
                describe(&sources),
                ImuPlacement::both_arms(),
                LimbFuseConfig::default(),
            );
            header.notes =
                "port 1: left upper arm (sensor 0) and forearm (sensor 1); port 2: right arm"
                    .into();
            header
        }
    };

    // The same sources the Bevy plugin reads: a thread per device, a bounded channel each.
    let mut devices = SourceSet::new();
    let orientation_source = match (trackers, vmc) {
        (Some(config), _) => Some(slimevr_trackers(config)?),
        (None, Some(config)) => Some(vmc_input(config)?),
        (None, None) => None,
    };
    if let Some(source) = orientation_source {
        // The source's name carries the bound address (the system's choice for a port of 0), which
        // the "recording" line below prints for a tracker, a sender, or a test, to send to.
        header.source = [source.name().to_string(), header.source]
            .into_iter()
            .filter(|part| !part.is_empty())
            .collect::<Vec<_>>()
            .join(", ");
        devices.add(source);
    }
    for (i, path) in sources.serial.iter().enumerate() {
        let mut config = SerialImuConfig::new(path.clone());
        config.baud = sources.baud;
        config.stream.device_id = 2 * i as u32;
        devices.add(serial_imu(config));
    }
    if let Some(address) = &sources.udp {
        devices.add(udp_skeletons(address)?);
        // A skeleton datagram may carry the camera's floor plane, recorded when it moves.
        header = header.with_floor_plane();
    }
    if let Some(camera) = &sources.camera {
        // The skeletons the pose pipeline made are what the session keeps.
        let source = camera.source()?;
        header.source = [header.source.clone(), source.name().to_string()]
            .into_iter()
            .filter(|part| !part.is_empty())
            .collect::<Vec<_>>()
            .join(", ");
        devices.add(source);
    }
    let mut writer = SessionWriter::create(out, &header).map_err(|e| e.to_string())?;
    let epoch = Instant::now();
    devices.start(epoch);
    // A port that cannot be opened is an error now, naming it.
    let opened_by = Instant::now() + Duration::from_secs(5);
    loop {
        let status = devices.status();
        if let Some(failed) = status.iter().find_map(|s| match &s.state {
            SourceState::Failed(reason) => Some(reason.clone()),
            _ => None,
        }) {
            return Err(failed);
        }
        let Some(waiting) = status.iter().find(|s| s.state == SourceState::Starting) else {
            break;
        };
        if Instant::now() >= opened_by {
            return Err(format!("{}: did not open within 5 s", waiting.name));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut stderr = std::io::stderr();
    let _ = writeln!(
        stderr,
        "recording {} into {}{}",
        header.source,
        out.display(),
        seconds.map_or(" until stopped (Ctrl-C)".to_string(), |s| format!(
            " for {s} s"
        ))
    );

    let end = seconds.map(|s| epoch + Duration::from_secs_f64(s));
    let mut last_line = Instant::now();
    let mut last_events: Vec<u64> = vec![0; devices.len()];
    // Device sources hand over whatever has arrived, merged in time order.
    let mut batch = Vec::new();
    let mut drain = |devices: &mut SourceSet, writer: &mut SessionWriter| {
        batch.clear();
        devices.poll(f64::INFINITY, &mut batch);
        batch.iter().try_for_each(|event| {
            writer
                .write(&SessionRecord::from_event(event))
                .map_err(|e| e.to_string())
        })
    };
    loop {
        if end.is_some_and(|end| Instant::now() >= end) {
            break;
        }
        drain(&mut devices, &mut writer)?;
        let status = devices.status();
        if !status.iter().any(|s| s.state.is_live()) {
            break;
        }
        let since = last_line.elapsed();
        if since > Duration::from_millis(500) {
            last_line = Instant::now();
            let mut line = format!(
                "\r{:>7.1} s  records {:>8}",
                epoch.elapsed().as_secs_f64(),
                writer.records()
            );
            for (s, last) in status.iter().zip(last_events.iter_mut()) {
                let rate = (s.events - *last) as f64 / since.as_secs_f64();
                *last = s.events;
                let state = match &s.state {
                    SourceState::Reconnecting(_) => " (lost, reopening)",
                    _ => "",
                };
                line += &format!(
                    "  {}: {rate:.0} Hz, {} events, {} malformed, {} dropped{state}",
                    s.name, s.events, s.malformed, s.dropped
                );
            }
            let _ = write!(stderr, "{line}");
            let _ = stderr.flush();
        }
        // The channels hold seconds of samples at device rates; 10 ms keeps the file current
        // without spinning.
        std::thread::sleep(Duration::from_millis(10));
    }
    drain(&mut devices, &mut writer)?;
    let counts: Vec<String> = devices
        .status()
        .iter()
        .map(|s| {
            let pose = s.pose.as_ref().map_or(String::new(), |p| {
                format!(
                    ", {} frames ({} with a pose, {} dropped for newer ones, {:.0} ms each)",
                    p.frames,
                    p.posed,
                    p.dropped_frames,
                    p.mean_inference_us as f64 / 1000.0
                )
            });
            format!(
                "{}: {} events, {} malformed, {} dropped{pose}",
                s.name, s.events, s.malformed, s.dropped
            )
        })
        .collect();
    // Dropping the set stops the readers.
    drop(devices);
    let _ = writeln!(stderr);
    Ok(format!(
        "{}: {} records ({})",
        out.display(),
        writer.records(),
        counts.join("; ")
    ))
}

fn describe(sources: &RecordSources) -> String {
    let mut parts: Vec<String> = sources
        .serial
        .iter()
        .map(|p| format!("serial {p}"))
        .collect();
    if let Some(a) = &sources.udp {
        parts.push(format!("udp {a}"));
    }
    parts.join(", ")
}

pub(crate) fn parse_method(name: &str) -> Result<FusionMethod, String> {
    FusionMethod::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = FusionMethod::ALL.iter().map(|m| m.name()).collect();
        format!("unknown method {name:?}; one of {}", names.join(", "))
    })
}

/// A digest of every pose the tracker produced, to show replays are identical bit for bit.
#[derive(Default)]
struct PoseDigest(u64);

impl PoseDigest {
    fn add(&mut self, v: Vec3) {
        for x in v.to_array() {
            for byte in x.to_bits().to_le_bytes() {
                self.0 ^= u64::from(byte);
                self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
}

/// Where `limbfuse replay` sends the fused pose, and how often.
pub struct ReplayOutputs<'a> {
    /// `--export`: a `.csv` or `.bvh` file.
    pub export: Option<&'a Path>,
    /// `--vmc`: a VMC receiver's `HOST:PORT`.
    pub vmc: Option<&'a str>,
    /// `--rate`: rows (and VMC bundles) a second instead of one per Kinect frame.
    pub rate: Option<f64>,
}

/// `limbfuse replay`.
pub fn replay(
    file: &Path,
    speed: Option<f64>,
    method: &str,
    outputs: ReplayOutputs,
) -> Result<String, String> {
    let ReplayOutputs { export, vmc, rate } = outputs;
    if let Some(r) = rate
        && !(r > 0.0 && r <= 10_000.0)
    {
        return Err(format!("--rate must be between 0 and 10000 Hz, got {r}"));
    }
    let mut exporter = match export {
        None => None,
        Some(path) => Some(Exporter::new(path, rate)?),
    };
    let mut vmc = match vmc {
        None => None,
        Some(address) => Some(VmcOut::new(address)?),
    };
    let method = parse_method(method)?;
    if let Some(s) = speed
        && !(s > 0.0)
    {
        return Err(format!("--speed must be positive, got {s}"));
    }
    let session = read_session(file).map_err(|e| e.to_string())?;
    for warning in &session.warnings {
        eprintln!("warning: {warning}");
    }
    // Routed as an app routes it: the pose, digest and export are the player's (the wearer of
    // IMU set 0), whoever else the camera sees. With one person in view that is one tracker on
    // the whole stream, as before there could be more.
    let mut people = router(&session, method);
    // The stream's rejections, as a tracker's guard on the whole stream counts them: the router
    // drops non-finite timestamps (and devices of no set) before any tracker sees them.
    let mut guard = InputGuard::default();
    let mut changes = Vec::new();
    let mut digest = PoseDigest(0xcbf2_9ce4_8422_2325);
    let start = Instant::now();
    let first = session.events.first().map_or(0.0, |e| e.timestamp());
    let (mut frames, mut player_frames, mut player_bodies) = (0u64, 0u64, Vec::new());
    for event in &session.events {
        if let Some(speed) = speed {
            let due = Duration::from_secs_f64(((event.timestamp() - first) / speed).max(0.0));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        if let (Some(ex), Some(rate), Some(tracker)) =
            (exporter.as_mut(), rate, people.set_tracker(0))
        {
            ex.rows_until(event.timestamp(), first, rate, tracker)?;
        }
        if let (Some(out), Some(rate), Some(tracker)) = (vmc.as_mut(), rate, people.set_tracker(0))
        {
            out.send_until(event.timestamp(), first, rate, tracker);
        }
        // Only the counts matter here; the router and its trackers check the event themselves.
        let _ = match event {
            SensorEvent::Imu(sample) => guard.check_imu(*sample).map(drop),
            SensorEvent::Orientation(sample) => guard.check_orientation(*sample).map(drop),
            SensorEvent::Skeleton(frame) => guard.check_skeleton((**frame).clone()).map(drop),
            SensorEvent::Floor(_) => Ok(()),
        };
        people.process(event);
        // The BVH stands on the first floor the camera reported (one ground for the file, as
        // its origin is under the first hips); the VMC stream on the latest.
        if let Some(floor) = people.floor() {
            if let Some(ex) = exporter.as_mut() {
                ex.stand_on(floor);
            }
            if let Some(out) = vmc.as_mut() {
                out.stand_on(floor);
            }
        }
        changes.extend(
            people
                .take_changes()
                .into_iter()
                .map(|c| (event.timestamp(), c)),
        );
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        frames += 1;
        if people.wearer(0) != Some(frame.body_id) {
            continue;
        }
        player_frames += 1;
        if player_bodies.last() != Some(&frame.body_id) {
            player_bodies.push(frame.body_id);
        }
        let Some(tracker) = people.set_tracker(0) else {
            continue;
        };
        if let (Some(ex), None) = (exporter.as_mut(), rate) {
            ex.row(event.timestamp(), tracker)?;
        }
        if let (Some(out), None) = (vmc.as_mut(), rate) {
            out.send(event.timestamp() - first, tracker);
        }
        for side in [Side::Left, Side::Right] {
            if let Some(arm) = tracker.arm(side) {
                for p in [arm.shoulder, arm.elbow, arm.wrist, arm.hand] {
                    digest.add(p);
                }
            }
        }
    }
    let mut exported = match exporter {
        Some(ex) => format!(
            "\n{}",
            ex.finish(people.set_tracker(0).map(LimbTracker::standing_feet))?
        ),
        None => String::new(),
    };
    if let Some(out) = vmc {
        exported += &format!("\n{}", out.finish());
    }
    let player = people.set_tracker(0);
    let wrist = |side| {
        player
            .and_then(|t| t.arm(side))
            .map(|a| format!("{:.4?}", a.wrist.to_array()))
            .unwrap_or("-".into())
    };
    let r = guard.counts();
    let mut out = format!(
        "{}: {} events ({frames} skeleton frames) over {:.1} s, method {}, calibrated: {}\n\
         final wrists (camera space, m): left {}, right {}\n\
         rejected: {} non-finite, {} out of order; pose digest {:016x}",
        file.display(),
        session.events.len(),
        session.events.last().map_or(0.0, |e| e.timestamp()) - first,
        method.name(),
        player.is_some_and(|t| t.is_calibrated()),
        wrist(Side::Left),
        wrist(Side::Right),
        r.non_finite,
        r.timestamp_not_increasing,
        digest.0
    );
    if r.non_unit_orientations > 0 {
        // Only where there were some: the line is as it was for every session before orientations.
        out += &format!(
            "\nrejected orientations: {} not of unit length",
            r.non_unit_orientations
        );
    }
    if has_several_people(&session) {
        out += &format!(
            "\nthe player (the wearer of IMU set 0): {player_frames} of the {frames} skeleton frames, \
             {}; the wrists, digest and export are theirs\n\
             people in view (the router's changes):\n{}",
            describe_bodies(&player_bodies),
            describe_changes(&changes)
        );
    }
    Ok(out + &exported)
}

/// `"body 1"`, `"body 1, then body 2"`, or `"nobody"`.
pub(crate) fn describe_bodies(bodies: &[u32]) -> String {
    if bodies.is_empty() {
        return "nobody".into();
    }
    bodies
        .iter()
        .map(|b| format!("body {b}"))
        .collect::<Vec<_>>()
        .join(", then ")
}

/// `limbfuse send`.
pub fn send(file: &Path, to: &str, speed: f64) -> Result<String, String> {
    if !(speed > 0.0) {
        return Err(format!("--speed must be positive, got {speed}"));
    }
    let session = read_session(file).map_err(|e| e.to_string())?;
    let socket = UdpSocket::bind("127.0.0.1:0")
        .or_else(|_| UdpSocket::bind("0.0.0.0:0"))
        .map_err(|e| format!("cannot open a UDP socket: {e}"))?;
    socket
        .connect(to)
        .map_err(|e| format!("cannot send to {to}: {e}"))?;
    let start = Instant::now();
    let mut first = None;
    let mut sent = 0u64;
    for event in &session.events {
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        let t0 = *first.get_or_insert(frame.timestamp);
        let due = Duration::from_secs_f64(((frame.timestamp - t0) / speed).max(0.0));
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        // A receiver not (yet) listening is not an error for a stream.
        let _ = socket.send(&encode_skeleton(frame, None));
        sent += 1;
    }
    Ok(format!("sent {sent} skeleton frames to {to}"))
}

/// The router's changes as text, one line each.
pub(crate) fn describe_changes(changes: &[(f64, PeopleChange)]) -> String {
    changes
        .iter()
        .map(|(t, c)| match c {
            PeopleChange::Appeared { body_id } => format!("{t:>8.2} s  body {body_id} appeared"),
            PeopleChange::Lost { body_id } => format!("{t:>8.2} s  body {body_id} lost"),
            PeopleChange::Reidentified { from, to } => {
                format!("{t:>8.2} s  body {from} re-identified as body {to}")
            }
            PeopleChange::Bound { set, body_id, from } => format!(
                "{t:>8.2} s  IMU set {set} bound to body {body_id}{}",
                from.map(|f| format!(" (from body {f})"))
                    .unwrap_or_default()
            ),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The router's changes as JSON objects.
fn changes_json(changes: &[(f64, PeopleChange)]) -> Vec<serde_json::Value> {
    changes
        .iter()
        .map(|(t, c)| match c {
            PeopleChange::Appeared { body_id } => {
                json!({"t": t, "change": "appeared", "body_id": body_id})
            }
            PeopleChange::Lost { body_id } => json!({"t": t, "change": "lost", "body_id": body_id}),
            PeopleChange::Reidentified { from, to } => {
                json!({"t": t, "change": "reidentified", "from": from, "to": to})
            }
            PeopleChange::Bound { set, body_id, from } => {
                json!({"t": t, "change": "bound", "set": set, "body_id": body_id, "from": from})
            }
        })
        .collect()
}

/// `limbfuse eval session`: the figures are [`limbfuse_eval::session`]'s; this formats them.
pub fn eval_session(
    file: &Path,
    method: Option<&str>,
    remount_seed: Option<u64>,
    json: bool,
) -> Result<String, String> {
    let mut session = read_session(file).map_err(|e| e.to_string())?;
    for warning in &session.warnings {
        eprintln!("warning: {warning}");
    }
    if let Some(seed) = remount_seed {
        for (device_id, turn) in limbfuse_eval::session::remount_at_random(&mut session, seed) {
            let (axis, angle) = turn.to_axis_angle();
            eprintln!(
                "IMU {device_id} turned {:.0}° about ({:.2}, {:.2}, {:.2}); limbfuse finds the mounting",
                angle.to_degrees(),
                axis.x,
                axis.y,
                axis.z
            );
        }
    }
    let methods: Vec<FusionMethod> = match method {
        Some(name) => vec![parse_method(name)?],
        None => FusionMethod::ALL.to_vec(),
    };
    let evaluation = evaluate(&session, &methods);
    let users = &evaluation.users;
    let changes = &evaluation.changes;
    let routed = evaluation.several_people;
    let number = |v: f64| {
        if v.is_finite() {
            json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    if json {
        let methods_json = |user: &UserEvaluation| -> Vec<serde_json::Value> {
            user.methods
                .iter()
                .map(|(m, f)| {
                    let f = match f {
                        Ok(f) => f,
                        Err(reason) => {
                            return json!({
                                "name": m.name(),
                                "applicable": false,
                                "reason": reason.reason(),
                                "frames": null,
                                "upper_arm_length": null,
                                "forearm_length": null,
                                "elbow_jitter_m": null,
                                "wrist_jitter_m": null,
                                "elbow_error_m": null,
                                "wrist_error_m": null,
                                "camera_latency_estimate_s": null,
                            });
                        }
                    };
                    let arms: Vec<&str> = [(Side::Left, "left"), (Side::Right, "right")]
                        .into_iter()
                        .filter(|(side, _)| f.arms[*side as usize])
                        .map(|(_, name)| name)
                        .collect();
                    json!({
                        "name": m.name(),
                        "applicable": true,
                        "arms": arms,
                        "frames": f.frames,
                        "upper_arm_length": {"mean_m": number(f.upper_arm.mean()), "std_m": number(f.upper_arm.std())},
                        "forearm_length": {"mean_m": number(f.forearm.mean()), "std_m": number(f.forearm.std())},
                        "elbow_jitter_m": number(f.elbow_jitter.mean()),
                        "wrist_jitter_m": number(f.wrist_jitter.mean()),
                        "elbow_error_m": number(f.elbow_error.mean()),
                        "wrist_error_m": number(f.wrist_error.mean()),
                        "camera_latency_estimate_s": f.camera_latency_estimate_s,
                    })
                })
                .collect()
        };
        // The header always has IMU set 0 (perhaps with no placements): there is a user 0.
        let player = users.first().map(methods_json).unwrap_or_default();
        let mut out = json!({"session": file.display().to_string(), "source": session.header.source, "has_truth": session.header.has_truth, "methods": player});
        if routed {
            out["users"] = users
                .iter()
                .map(|user| {
                    let devices: Vec<u32> = user.placements.iter().map(|p| p.device_id).collect();
                    json!({"imu_set": user.set, "devices": devices, "methods": methods_json(user)})
                })
                .collect();
            out["people_changes"] = changes_json(changes).into();
        }
        return Ok(out.to_string());
    }
    let mut out = format!(
        "{}: {} ({} events{})\n",
        file.display(),
        session.header.source,
        session.events.len(),
        if session.header.has_truth {
            ", with truth"
        } else {
            ""
        },
    );
    let mut reasons = Vec::new();
    let mut imu_only_on_one_arm = false;
    for user in users {
        let set = user.set;
        if users.len() > 1 {
            out += &format!(
                "\nuser {set}: the wearer of IMU set {set} (devices {})",
                device_range(&user.placements)
            );
        }
        out += &format!(
            "\n{:<18} {:>12} {:>12} {:>12} {:>12}",
            "method", "upper arm sd", "forearm sd", "elbow jitter", "wrist jitter"
        );
        if session.header.has_truth {
            out += &format!(" {:>12} {:>12}", "elbow error", "wrist error");
        }
        out += "\n";
        for (m, f) in &user.methods {
            let f = match f {
                Ok(f) => f,
                Err(reason) => {
                    let columns = if session.header.has_truth { 6 } else { 4 };
                    out += &format!("{:<18}", m.name());
                    out += &format!(" {:>12}", "n/a").repeat(columns);
                    out += "\n";
                    let who = if users.len() > 1 {
                        format!("user {set}, ")
                    } else {
                        String::new()
                    };
                    reasons.push(format!("{who}{}: n/a, {reason}", m.name()));
                    continue;
                }
            };
            out += &format!(
                "{:<18} {:>12.4} {:>12.4} {:>12.4} {:>12.4}",
                m.name(),
                f.upper_arm.std(),
                f.forearm.std(),
                f.elbow_jitter.mean(),
                f.wrist_jitter.mean()
            );
            if session.header.has_truth {
                out += &format!(
                    " {:>12.4} {:>12.4}",
                    f.elbow_error.mean(),
                    f.wrist_error.mean()
                );
            }
            out += "\n";
        }
        for (m, f) in &user.methods {
            if let Some(latency) = f.as_ref().ok().and_then(|f| f.camera_latency_estimate_s) {
                out += &format!(
                    "the camera's latency as {} estimated it: {:.1} ms\n",
                    m.name(),
                    1000.0 * latency
                );
            }
        }
        imu_only_on_one_arm |= user.methods.iter().any(|(m, f)| {
            *m == FusionMethod::ImuOnly && f.as_ref().is_ok_and(|f| f.arms != [true, true])
        });
    }
    out += "\nMetres. Bone-length standard deviation over frames (both arms; a rigid arm has 0), mean \
            frame-to-frame movement of elbow and wrist (jitter and motion together), and, where the file \
            carries truth, mean distance from the true joint in the protocol's sequences (the T-pose \
            calibration left out, as `eval paper` does).";
    if routed {
        out += " Each user is measured on their own frames, with the tracker of whoever the router \
                (limbfuse::people) says wears their IMUs.";
    }
    if imu_only_on_one_arm {
        out += " imu_only is measured on the arm with IMU samples only.";
    }
    for reason in reasons {
        out += &format!("\n{reason}");
    }
    if routed {
        out += &format!(
            "\n\npeople in view (the router's changes):\n{}",
            describe_changes(changes)
        );
    }
    Ok(out)
}

/// Writes an imported recording as a session file.
pub fn write_imported(
    imported: &limbfuse_io::import::Imported,
    out: &Path,
) -> Result<String, String> {
    let mut writer = SessionWriter::create(out, &imported.header).map_err(|e| e.to_string())?;
    for record in &imported.records {
        writer.write(record).map_err(|e| e.to_string())?;
    }
    Ok(format!(
        "{}: {} records from {}",
        out.display(),
        writer.records(),
        imported.header.source
    ))
}

/// `replay --vmc`: the whole body to a VMC receiver, through the encoder the plugin uses.
struct VmcOut {
    socket: UdpSocket,
    target: SocketAddr,
    address: String,
    stream: VmcStream,
    /// Bundles made (at `--rate`, the clock of the rows), sent or not.
    bundles: u64,
    /// Bundles the socket took.
    sent: u64,
    /// The first send error, if any (a receiver not listening is not one, on most systems).
    error: Option<String>,
}

impl VmcOut {
    fn new(address: &str) -> Result<VmcOut, String> {
        let bad = |why: String| format!("--vmc {address}: {why}");
        let target = address
            .to_socket_addrs()
            .map_err(|e| bad(format!("not a HOST:PORT address ({e})")))?
            .next()
            .ok_or_else(|| bad("the host has no address".into()))?;
        let socket = UdpSocket::bind(if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        })
        .map_err(|e| bad(format!("cannot open a UDP socket: {e}")))?;
        Ok(VmcOut {
            socket,
            target,
            address: address.to_string(),
            stream: VmcStream::new(),
            bundles: 0,
            sent: 0,
            error: None,
        })
    }

    /// The camera reported its floor: the stream stands on it from now on.
    fn stand_on(&mut self, plane: FloorPlane) {
        self.stream.stand_on_camera_floor(plane);
    }

    /// Sends the tracker's whole body, stamped `t` (session seconds from the first event); false
    /// when the camera does not see the torso (nothing sent).
    fn send(&mut self, t: f64, tracker: &LimbTracker) -> bool {
        let Some(body) = WholeBody::of_tracker(tracker) else {
            return false;
        };
        self.bundles += 1;
        let sent = self.stream.datagram(&body, t).and_then(|bytes| {
            self.socket
                .send_to(&bytes, self.target)
                .map_err(|e| format!("cannot send: {e}"))
        });
        match sent {
            Ok(_) => self.sent += 1,
            Err(e) => {
                self.error.get_or_insert(e);
            }
        }
        true
    }

    /// Bundles at `first + k / rate` for every such time before `until`.
    fn send_until(&mut self, until: f64, first: f64, rate: f64, tracker: &LimbTracker) {
        loop {
            let t = first + self.bundles as f64 / rate;
            if t >= until || !self.send(t - first, tracker) {
                return;
            }
        }
    }

    fn finish(self) -> String {
        let mut out = format!(
            "sent {} VMC bundles to {} ({})",
            self.sent, self.address, self.target
        );
        if let Some(e) = self.error {
            out += &format!("; {} not sent: {e}", self.bundles - self.sent);
        }
        out
    }
}

/// Where `replay --export` writes, by the file's extension.
enum Exporter {
    Csv(limbfuse_io::export::CsvExporter, String),
    Bvh {
        path: std::path::PathBuf,
        frame_time_s: f64,
        frames: Vec<WholeBody>,
        /// The first floor the camera reported, where it did.
        floor: Option<Ground>,
    },
}

impl Exporter {
    fn new(path: &Path, rate: Option<f64>) -> Result<Exporter, String> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("csv") => {
                let csv =
                    limbfuse_io::export::CsvExporter::create(path).map_err(|e| e.to_string())?;
                Ok(Exporter::Csv(csv, path.display().to_string()))
            }
            Some("bvh") => {
                // Fail now, not after the replay, if the file cannot be written.
                std::fs::write(path, b"")
                    .map_err(|e| format!("{}: cannot write the file: {e}", path.display()))?;
                Ok(Exporter::Bvh {
                    path: path.to_path_buf(),
                    frame_time_s: 1.0 / rate.unwrap_or(30.0),
                    frames: Vec::new(),
                    floor: None,
                })
            }
            _ => Err(format!(
                "{}: the export's file name must end in .csv or .bvh",
                path.display()
            )),
        }
    }

    /// The camera reported its floor: a BVH stands on the first one (a CSV has no ground).
    fn stand_on(&mut self, plane: FloorPlane) {
        if let Exporter::Bvh { floor, .. } = self
            && floor.is_none()
        {
            *floor = Ground::from_floor_plane(plane.plane);
        }
    }

    fn row(&mut self, t: f64, tracker: &LimbTracker) -> Result<(), String> {
        let (left, right) = (tracker.arm(Side::Left), tracker.arm(Side::Right));
        match self {
            Exporter::Csv(csv, _) => {
                if left.is_none() && right.is_none() {
                    return Ok(());
                }
                let row = limbfuse_io::export::PoseRow {
                    t,
                    body: 1,
                    arms: [left.as_ref(), right.as_ref()],
                    kinect_reliable: tracker.facing().is_reliable(),
                };
                csv.write(&row).map_err(|e| e.to_string())
            }
            Exporter::Bvh { frames, .. } => {
                // A frame without the torso holds the last pose, so the file keeps time.
                if let Some(body) =
                    WholeBody::of_tracker(tracker).or_else(|| frames.last().copied())
                {
                    frames.push(body);
                }
                Ok(())
            }
        }
    }

    /// Rows at `first + k / rate` for every such time before `until`.
    fn rows_until(
        &mut self,
        until: f64,
        first: f64,
        rate: f64,
        tracker: &LimbTracker,
    ) -> Result<(), String> {
        loop {
            let done = match self {
                Exporter::Csv(csv, _) => csv.rows(),
                Exporter::Bvh { frames, .. } => frames.len() as u64,
            };
            let t = first + done as f64 / rate;
            if t >= until || tracker.arm(Side::Left).is_none() && tracker.arm(Side::Right).is_none()
            {
                return Ok(());
            }
            let before = done;
            self.row(t, tracker)?;
            let after = match self {
                Exporter::Csv(csv, _) => csv.rows(),
                Exporter::Bvh { frames, .. } => frames.len() as u64,
            };
            if after == before {
                return Ok(());
            }
        }
    }

    /// Writes the file; a BVH's feet all rest on `feet`, the player's feet as they stood at
    /// calibration (the rest its End Sites are drawn with).
    fn finish(self, feet: Option<&StandingFeet>) -> Result<String, String> {
        match self {
            Exporter::Csv(mut csv, path) => {
                csv.flush().map_err(|e| e.to_string())?;
                Ok(format!("exported {} rows to {path}", csv.rows()))
            }
            Exporter::Bvh {
                path,
                frame_time_s,
                mut frames,
                floor,
            } => {
                // One rest for the file: the frames before calibration measured theirs as they went.
                if let Some(feet) = feet {
                    for body in &mut frames {
                        *body = body.with_standing_feet(feet);
                    }
                }
                // The camera's floor where the session recorded one, otherwise the feet's.
                let bvh = limbfuse_io::export::write_bvh(&path, &frames, frame_time_s, floor)
                    .map_err(|e| e.to_string())?;
                let hips = frames
                    .first()
                    .map_or(Vec3::ZERO, |body| bvh.stage.point(body.head(Bone::Hips)));
                Ok(format!(
                    "exported {} frames to {} (floor from {}; hips start at {:.2} m above it)",
                    bvh.frames,
                    path.display(),
                    match bvh.ground_source {
                        GroundSource::FloorPlane => "the camera's floor plane",
                        GroundSource::Feet => "the feet",
                    },
                    hips.y
                ))
            }
        }
    }
}
