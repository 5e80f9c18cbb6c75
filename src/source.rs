//! Where samples come from: anything that yields [`SensorEvent`]s in time order.
//!
//! Three kinds ship with the plugin:
//!
//! - [`SimulatorSource`]: the built-in simulator (the default when no source is configured),
//!   releasing a seeded, deterministic session as the app's clock reaches each sample.
//! - [`ScriptedSource`]: given frames and samples, released the same way; for a user's own
//!   headless tests.
//! - [`ThreadSource`]: a device read on its own thread (reads block), its samples crossing into the
//!   ECS through a bounded channel, so a stalled frame never blocks the device and a flood never
//!   grows memory without bound: when the channel is full the newest sample is dropped and counted.
//!
//! Serial IMUs, UDP skeleton streams and recorded sessions are built on these.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use bevy::reflect::Reflect;
use limbfuse::{ImuPlacement, SensorEvent};
use limbfuse_sim::{SimConfig, SimSession, simulate};

/// What a source is doing.
#[derive(Reflect, Debug, Clone, PartialEq, Eq)]
#[reflect(Debug, PartialEq)]
pub enum SourceState {
    /// Opening its device, or waiting for its first sample.
    Starting,
    /// Delivering samples.
    Running,
    /// Lost its device and trying to reopen it, with the reason it was lost.
    Reconnecting(String),
    /// Finished: a recording or a simulated session that has played to its end.
    Ended,
    /// Failed, with the reason (a port that does not exist, a device unplugged).
    Failed(String),
}

/// A stream of sensor events for the plugin's `Ingest` stage.
pub trait SampleSource: Send + Sync + 'static {
    /// A short name for status and logs, e.g. `"simulator"` or `"serial /dev/ttyUSB0"`.
    fn name(&self) -> &str;

    /// Called once before the first poll with the session's start (the app's startup instant),
    /// which device sources map their timestamps onto. Starts device threads.
    fn start(&mut self, epoch: Instant) {
        let _ = epoch;
    }

    /// Appends to `out` every event with a timestamp up to `until` (session seconds), in time
    /// order. Device sources ignore `until` and hand over whatever has arrived.
    fn poll(&mut self, until: f64, out: &mut Vec<SensorEvent>);

    /// The source's state.
    fn state(&self) -> SourceState;

    /// Samples lost before they reached the ECS (a full channel).
    fn dropped(&self) -> u64 {
        0
    }

    /// Which IMU sits on which segment, where the source knows.
    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        None
    }
}

/// Events given in advance, released as the clock reaches their timestamps.
///
/// ```
/// use bevy_limbfuse::source::{SampleSource, ScriptedSource, SourceState};
/// use limbfuse::{SensorEvent, SkeletonFrame};
///
/// let frames = (0..3).map(|i| SensorEvent::Skeleton(Box::new(SkeletonFrame::empty(i as f64 * 0.1, 1))));
/// let mut source = ScriptedSource::new("script", frames.collect());
/// let mut out = Vec::new();
/// source.poll(0.15, &mut out);
/// assert_eq!(out.len(), 2);
/// source.poll(1.0, &mut out);
/// assert_eq!(source.state(), SourceState::Ended);
/// ```
#[derive(Debug, Clone)]
pub struct ScriptedSource {
    name: String,
    events: VecDeque<SensorEvent>,
    placements: Option<Vec<ImuPlacement>>,
    released: u64,
}

impl ScriptedSource {
    /// A source that will release `events` (sorted here by timestamp, stably).
    pub fn new(name: impl Into<String>, mut events: Vec<SensorEvent>) -> ScriptedSource {
        events.sort_by(|a, b| a.timestamp().total_cmp(&b.timestamp()));
        ScriptedSource {
            name: name.into(),
            events: events.into(),
            placements: None,
            released: 0,
        }
    }

    /// Declares which IMU is on which segment.
    pub fn with_placements(mut self, placements: Vec<ImuPlacement>) -> ScriptedSource {
        self.placements = Some(placements);
        self
    }
}

impl SampleSource for ScriptedSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self, until: f64, out: &mut Vec<SensorEvent>) {
        while self.events.front().is_some_and(|e| e.timestamp() <= until) {
            if let Some(event) = self.events.pop_front() {
                out.push(event);
                self.released += 1;
            }
        }
    }

    fn state(&self) -> SourceState {
        if self.events.is_empty() {
            SourceState::Ended
        } else if self.released == 0 {
            SourceState::Starting
        } else {
            SourceState::Running
        }
    }

    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        self.placements.clone()
    }
}

/// The built-in simulator: the paper's protocol played by a simulated subject with a Kinect v1
/// and four MPU-6050s (see `limbfuse_sim`), released as the app's clock advances.
///
/// When `looping`, a new session (the next seed) follows the last one, shifted in time, so the
/// simulated user keeps moving.
#[derive(Debug)]
pub struct SimulatorSource {
    config: SimConfig,
    looping: bool,
    script: ScriptedSource,
    session: SimSession,
    offset_s: f64,
}

impl SimulatorSource {
    /// A simulator playing `config`'s session once.
    pub fn new(config: SimConfig) -> SimulatorSource {
        let session = simulate(&config);
        SimulatorSource {
            script: shifted_script(&session, 0.0),
            session,
            config,
            looping: false,
            offset_s: 0.0,
        }
    }

    /// A simulator with this seed and every other parameter at its default.
    pub fn seeded(seed: u64) -> SimulatorSource {
        SimulatorSource::new(SimConfig {
            seed,
            ..SimConfig::default()
        })
    }

    /// Plays session after session, for as long as the app runs.
    pub fn looping(mut self) -> SimulatorSource {
        self.looping = true;
        self
    }

    /// Starts the session at session time `offset_s` instead of 0: a simulator added to a
    /// running app (after a method switch, say) then begins with its T-pose now.
    ///
    /// ```
    /// use bevy_limbfuse::{SampleSource, SimulatorSource};
    ///
    /// let mut simulator = SimulatorSource::seeded(1).starting_at(60.0);
    /// let mut events = Vec::new();
    /// simulator.poll(59.9, &mut events);
    /// assert!(events.is_empty());
    /// simulator.poll(60.1, &mut events);
    /// assert!(!events.is_empty() && events.iter().all(|e| e.timestamp() >= 60.0));
    /// ```
    pub fn starting_at(mut self, offset_s: f64) -> SimulatorSource {
        self.offset_s = offset_s;
        self.script = shifted_script(&self.session, offset_s);
        self
    }

    /// The session being played (its truth is what tests and examples measure against); its
    /// timestamps start at [`SimulatorSource::offset_s`].
    pub fn session(&self) -> &SimSession {
        &self.session
    }

    /// When the session being played started, session seconds.
    pub fn offset_s(&self) -> f64 {
        self.offset_s
    }
}

impl SampleSource for SimulatorSource {
    fn name(&self) -> &str {
        "simulator"
    }

    fn poll(&mut self, until: f64, out: &mut Vec<SensorEvent>) {
        self.script.poll(until, out);
        while self.looping && self.script.state() == SourceState::Ended {
            self.offset_s += self.session.protocol.duration_s;
            self.config.seed = self.config.seed.wrapping_add(1);
            self.session = simulate(&self.config);
            self.script = shifted_script(&self.session, self.offset_s);
            self.script.poll(until, out);
        }
    }

    fn state(&self) -> SourceState {
        self.script.state()
    }

    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        Some(self.session.placements.clone())
    }
}

/// The session's events moved `offset_s` later.
fn shifted_script(session: &SimSession, offset_s: f64) -> ScriptedSource {
    let shifted = session.events.iter().cloned().map(|mut e| {
        match &mut e {
            SensorEvent::Skeleton(frame) => frame.timestamp += offset_s,
            SensorEvent::Imu(sample) => sample.timestamp += offset_s,
        }
        e
    });
    ScriptedSource::new("simulator", shifted.collect())
}

/// The sending half a [`ThreadSource`]'s reader uses.
#[derive(Debug, Clone)]
pub struct SampleSender {
    sender: SyncSender<SensorEvent>,
    dropped: Arc<AtomicU64>,
    shared: Arc<Mutex<SourceState>>,
}

impl SampleSender {
    /// Offers one event; when the channel is full it is dropped and counted. Returns `false` once
    /// the plugin side is gone, when the reader should stop.
    pub fn send(&self, event: SensorEvent) -> bool {
        match self.sender.try_send(event) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// Reports the reader's state (`Running` once the device is open, `Failed` with a reason).
    pub fn set_state(&self, state: SourceState) {
        if let Ok(mut shared) = self.shared.lock() {
            *shared = state;
        }
    }
}

/// A device reader: sends what it reads, returns when done (`Ok`) or when it cannot go on (`Err`).
type Reader = Box<dyn FnOnce(SampleSender, Instant) -> Result<(), String> + Send + Sync>;

/// A device read on its own thread, its events crossing into the ECS through a bounded channel.
///
/// The thread starts when the plugin starts the source (or at [`ThreadSource::spawn`]), and gets
/// the session's start instant to map timestamps onto.
///
/// ```
/// use bevy_limbfuse::source::{SampleSource, SourceState, ThreadSource};
///
/// // A reader that cannot open its device: the source reports it, nothing panics.
/// let source = ThreadSource::spawn("serial /dev/ttyUSB9", 1024, |_sender, _epoch| {
///     Err("cannot open /dev/ttyUSB9: no such file".to_string())
/// });
/// std::thread::sleep(std::time::Duration::from_millis(50));
/// assert!(matches!(source.state(), SourceState::Failed(reason) if reason.contains("ttyUSB9")));
/// ```
pub struct ThreadSource {
    name: String,
    receiver: Mutex<Receiver<SensorEvent>>,
    sender: Option<SampleSender>,
    reader: Option<Reader>,
    dropped: Arc<AtomicU64>,
    shared: Arc<Mutex<SourceState>>,
    placements: Option<Vec<ImuPlacement>>,
}

impl std::fmt::Debug for ThreadSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ThreadSource")
            .field("name", &self.name)
            .field("state", &self.state())
            .finish()
    }
}

impl ThreadSource {
    /// A source whose `reader` will run on its own thread with a channel of `capacity` events.
    /// The reader sends what it reads and returns when done (`Ok`: ended) or when it cannot go on
    /// (`Err`: failed).
    pub fn new<F>(name: impl Into<String>, capacity: usize, reader: F) -> ThreadSource
    where
        F: FnOnce(SampleSender, Instant) -> Result<(), String> + Send + Sync + 'static,
    {
        let (sender, receiver) = sync_channel(capacity.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        let shared = Arc::new(Mutex::new(SourceState::Starting));
        ThreadSource {
            name: name.into(),
            receiver: Mutex::new(receiver),
            sender: Some(SampleSender {
                sender,
                dropped: dropped.clone(),
                shared: shared.clone(),
            }),
            reader: Some(Box::new(reader)),
            dropped,
            shared,
            placements: None,
        }
    }

    /// A source whose thread starts now, its epoch now.
    pub fn spawn<F>(name: impl Into<String>, capacity: usize, reader: F) -> ThreadSource
    where
        F: FnOnce(SampleSender, Instant) -> Result<(), String> + Send + Sync + 'static,
    {
        let mut source = ThreadSource::new(name, capacity, reader);
        source.start(Instant::now());
        source
    }

    /// Declares which IMU is on which segment.
    pub fn with_placements(mut self, placements: Vec<ImuPlacement>) -> ThreadSource {
        self.placements = Some(placements);
        self
    }
}

impl SampleSource for ThreadSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn start(&mut self, epoch: Instant) {
        let (Some(handle), Some(reader)) = (self.sender.take(), self.reader.take()) else {
            return;
        };
        let state = handle.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("limbfuse {}", self.name))
            .spawn(move || {
                let end = match reader(handle, epoch) {
                    Ok(()) => SourceState::Ended,
                    Err(reason) => SourceState::Failed(reason),
                };
                state.set_state(end);
            });
        if let Err(err) = spawned
            && let Ok(mut state) = self.shared.lock()
        {
            *state = SourceState::Failed(format!("cannot start its thread: {err}"));
        }
    }

    fn poll(&mut self, _until: f64, out: &mut Vec<SensorEvent>) {
        if let Ok(receiver) = self.receiver.get_mut() {
            out.extend(receiver.try_iter());
        }
    }

    fn state(&self) -> SourceState {
        self.shared
            .lock()
            .map_or(SourceState::Failed("state lock poisoned".into()), |s| {
                s.clone()
            })
    }

    fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        self.placements.clone()
    }
}

/// A serial IMU ([`limbfuse_io::serial`]) as a source: read on its own thread, lost and reopened
/// with backoff when unplugged, garbage lines counted and skipped.
pub fn serial_imu(config: limbfuse_io::serial::SerialImuConfig) -> ThreadSource {
    let name = format!("serial {}", config.path);
    ThreadSource::new(name, 4096, move |sender, epoch| {
        let handle = limbfuse_io::serial::SerialHandle::default();
        let report = sender.clone();
        limbfuse_io::serial::run_serial_imu(
            &config,
            epoch,
            &handle.counters,
            &handle.stop,
            |event| sender.send(event),
            |change| {
                report.set_state(match change {
                    limbfuse_io::serial::SerialEvent::Opened => SourceState::Running,
                    limbfuse_io::serial::SerialEvent::Lost(why) => SourceState::Reconnecting(why),
                })
            },
        )
    })
}

/// A UDP skeleton stream ([`limbfuse_io::udp`]) as a source, bound at once so a bad or busy
/// address is an error here rather than later.
///
/// # Errors
///
/// The address cannot be parsed or bound; the message names it.
pub fn udp_skeletons(address: &str) -> Result<ThreadSource, String> {
    let receiver = limbfuse_io::udp::UdpSkeletonReceiver::bind(address)?;
    // The bound address, so a port of 0 shows the one the system chose.
    let name = format!(
        "udp {}",
        receiver
            .local_addr()
            .map_or(address.to_string(), |a| a.to_string())
    );
    Ok(ThreadSource::new(name, 1024, move |sender, epoch| {
        sender.set_state(SourceState::Running);
        let counters = limbfuse_io::udp::UdpCounters::default();
        let stop = std::sync::atomic::AtomicBool::new(false);
        receiver.run(epoch, &counters, &stop, |event| sender.send(event));
        Ok(())
    }))
}

/// A recorded session file ([`limbfuse_io::session`]) as a source, played at the app's pace.
///
/// # Errors
///
/// The file cannot be read or parsed; the message names the file and line.
pub fn session_file(
    path: impl AsRef<std::path::Path>,
) -> Result<ScriptedSource, limbfuse_io::session::SessionError> {
    let session = limbfuse_io::session::read_session(path.as_ref())?;
    Ok(ScriptedSource::new(
        format!("session {}", path.as_ref().display()),
        session.events,
    )
    .with_placements(session.header.devices))
}
