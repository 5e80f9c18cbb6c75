//! Where samples come from: anything that yields [`SensorEvent`]s in time order, with no engine
//! attached, so the Bevy plugin and the `limbfuse` command read devices the same way.
//!
//! - [`ScriptedSource`]: given frames and samples, released as a clock reaches each one; for
//!   headless tests and recorded sessions ([`session_file`]).
//! - [`ThreadSource`]: a device read on its own thread (reads block), its samples crossing to the
//!   consumer through a bounded channel, so a stalled consumer never blocks the device and a flood
//!   never grows memory without bound: when the channel is full the newest sample is dropped and
//!   counted. Serial IMUs ([`serial_imu`]), UDP skeleton streams ([`udp_skeletons`]), SlimeVR
//!   trackers ([`slimevr_trackers`]) and a VMC sender's trackers and bones (`vmc_input`, feature
//!   `vmc`) are built on it; what they receive that is no sample
//!   (garbage lines, malformed datagrams) is counted too ([`SampleSource::malformed`]).
//! - [`SourceSet`]: several sources under stable ids ([`SourceId`]), started, polled and merged in
//!   time order together; sources can be added and removed while the others run.
//!
//! Besides samples, a device may ask for a reset (a SlimeVR tracker's button:
//! [`SampleSource::take_resets`]); the resets go to the consumer apart from the samples and are
//! no part of a recorded session.
//!
//! ```
//! use std::time::Instant;
//! use limbfuse::{SensorEvent, SkeletonFrame};
//! use limbfuse_io::source::{ScriptedSource, SourceSet, SourceState};
//!
//! let frames = |name: &str, t0: f64| {
//!     let events = (0..3).map(|i| SensorEvent::Skeleton(Box::new(SkeletonFrame::empty(t0 + i as f64, 1))));
//!     ScriptedSource::new(name, events.collect())
//! };
//! let mut sources = SourceSet::new();
//! let a = sources.add(frames("a", 0.0));
//! let b = sources.add(frames("b", 0.5));
//! sources.start(Instant::now());
//! let mut out = Vec::new();
//! sources.poll(1.0, &mut out);
//! assert_eq!(out.len(), 3); // a at 0 and 1, b at 0.5, in time order
//! assert!(out.windows(2).all(|w| w[0].timestamp() <= w[1].timestamp()));
//! sources.remove(a);
//! sources.poll(10.0, &mut out);
//! assert_eq!(sources.status()[0].id, b);
//! assert_eq!(sources.status()[0].events, 3);
//! assert_eq!(sources.status()[0].state, SourceState::Ended);
//! ```

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use limbfuse::fusion::Reset;
use limbfuse::people::ImuSet;
use limbfuse::{ImuPlacement, SensorEvent};

/// The most resets a [`ThreadSource`] holds for its consumer; more before the consumer takes
/// them (a flood of button packets) are dropped.
pub const MAX_PENDING_RESETS: usize = 16;

/// What a source is doing.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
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

impl SourceState {
    /// Whether the source delivers, or may yet deliver, samples (starting, running or
    /// reconnecting).
    pub fn is_live(&self) -> bool {
        matches!(
            self,
            SourceState::Starting | SourceState::Running | SourceState::Reconnecting(_)
        )
    }
}

impl std::fmt::Display for SourceState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SourceState::Starting => write!(f, "starting"),
            SourceState::Running => write!(f, "running"),
            SourceState::Reconnecting(why) => write!(f, "reconnecting ({why})"),
            SourceState::Ended => write!(f, "ended"),
            SourceState::Failed(why) => write!(f, "failed: {why}"),
        }
    }
}

/// A stream of sensor events.
///
/// The Bevy plugin drains its sources in its `Ingest` stage every frame; the `limbfuse record`
/// command drains them into a session file. Both go through a [`SourceSet`].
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

    /// Samples lost before they reached the consumer (a full channel).
    fn dropped(&self) -> u64 {
        0
    }

    /// Input the device sent that was no sample and was skipped: serial lines of no known
    /// dialect, datagrams that are not skeleton datagrams or are too large. A count that climbs
    /// says the wiring, the baud rate or the bridge is wrong.
    fn malformed(&self) -> u64 {
        0
    }

    /// Which IMU sits on which segment, where the source knows.
    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        None
    }

    /// The IMU sets and who wears each, where the source knows (a recording or a simulation of
    /// two users); by default one set of [`SampleSource::placements`], worn by
    /// [`WearerRule::Auto`](limbfuse::people::WearerRule::Auto).
    fn imu_sets(&self) -> Option<Vec<ImuSet>> {
        self.placements().map(|p| vec![ImuSet::new(p)])
    }

    /// Appends to `out` the resets the wearer asked for on the device since the last call,
    /// oldest first (a SlimeVR tracker's reset button: [`slimevr_trackers`]). The Bevy plugin
    /// does each as if the game had asked for it; `limbfuse record` does not record them. None by
    /// default.
    fn take_resets(&mut self, out: &mut Vec<Reset>) {
        let _ = out;
    }

    /// A camera source's pose inference ([`SourceStatus::pose`]); `None` by default.
    fn pose_status(&self) -> Option<PoseSourceStatus> {
        None
    }
}

/// Events given in advance, released as the clock reaches their timestamps.
///
/// ```
/// use limbfuse_io::source::{SampleSource, ScriptedSource, SourceState};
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
    imu_sets: Option<Vec<ImuSet>>,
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
            imu_sets: None,
            released: 0,
        }
    }

    /// Declares which IMU is on which segment.
    pub fn with_placements(mut self, placements: Vec<ImuPlacement>) -> ScriptedSource {
        self.placements = Some(placements);
        self
    }

    /// Declares the IMU sets of several people (the first set's placements are also
    /// [`SampleSource::placements`]).
    pub fn with_imu_sets(mut self, sets: Vec<ImuSet>) -> ScriptedSource {
        self.placements = sets.first().map(|s| s.placements.clone());
        self.imu_sets = Some(sets);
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

    fn imu_sets(&self) -> Option<Vec<ImuSet>> {
        self.imu_sets
            .clone()
            .or_else(|| self.placements().map(|p| vec![ImuSet::new(p)]))
    }
}

/// What a [`ThreadSource`] and its reader share.
#[derive(Debug)]
struct Shared {
    state: Mutex<SourceState>,
    dropped: AtomicU64,
    malformed: AtomicU64,
    /// Resets the reader was asked for, not taken yet (at most [`MAX_PENDING_RESETS`]).
    resets: Mutex<VecDeque<Reset>>,
    /// Set when the source is dropped (removed from its set): the reader should return.
    stop: AtomicBool,
}

/// The sending half a [`ThreadSource`]'s reader uses.
#[derive(Debug, Clone)]
pub struct SampleSender {
    sender: SyncSender<SensorEvent>,
    shared: Arc<Shared>,
}

impl SampleSender {
    /// Offers one event; when the channel is full it is dropped and counted. Returns `false` once
    /// the consumer is gone or the source was dropped, when the reader should stop.
    pub fn send(&self, event: SensorEvent) -> bool {
        if self.is_stopped() {
            return false;
        }
        match self.sender.try_send(event) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// Reports the reader's state (`Running` once the device is open, `Failed` with a reason).
    pub fn set_state(&self, state: SourceState) {
        if let Ok(mut shared) = self.shared.state.lock() {
            *shared = state;
        }
    }

    /// Counts `n` pieces of input that were no sample (see [`SampleSource::malformed`]).
    pub fn count_malformed(&self, n: u64) {
        self.shared.malformed.fetch_add(n, Ordering::Relaxed);
    }

    /// Hands the consumer a reset the wearer asked for on the device (see
    /// [`SampleSource::take_resets`]). Returns `false` when [`MAX_PENDING_RESETS`] are already
    /// waiting and this one is dropped.
    pub fn request_reset(&self, reset: Reset) -> bool {
        match self.shared.resets.lock() {
            Ok(mut resets) if resets.len() < MAX_PENDING_RESETS => {
                resets.push_back(reset);
                true
            }
            _ => false,
        }
    }

    /// Whether the source was dropped: a reader that waits on its device (a port being reopened,
    /// a socket with nothing to read) checks this, since it may never get to [`SampleSender::send`].
    pub fn is_stopped(&self) -> bool {
        self.shared.stop.load(Ordering::Relaxed)
    }

    /// The flag behind [`SampleSender::is_stopped`], for readers that take one (as
    /// [`crate::serial::run_serial_imu`] and [`crate::udp::UdpSkeletonReceiver::run`] do).
    pub fn stop_flag(&self) -> &AtomicBool {
        &self.shared.stop
    }
}

/// A device reader: sends what it reads, returns when done (`Ok`) or when it cannot go on (`Err`).
type Reader = Box<dyn FnOnce(SampleSender, Instant) -> Result<(), String> + Send + Sync>;

/// Reads a count the reader keeps itself (see [`ThreadSource::with_malformed_count`]).
type Counter = Box<dyn Fn() -> u64 + Send + Sync>;

/// Reads the pose inference's status (see [`ThreadSource::with_pose_status`]).
type PoseStatusReader = Box<dyn Fn() -> PoseSourceStatus + Send + Sync>;

/// A device read on its own thread, its events crossing to the consumer through a bounded
/// channel.
///
/// The thread starts when the source is started (or at [`ThreadSource::spawn`]), and gets the
/// session's start instant to map timestamps onto. Each poll takes at most the channel's
/// capacity, so a consumer's batch stays bounded however fast the device sends. Dropping the
/// source (removing it from its [`SourceSet`]) tells the reader to stop.
///
/// ```
/// use std::time::{Duration, Instant};
/// use limbfuse_io::source::{SampleSource, SourceState, ThreadSource};
///
/// // A reader that cannot open its device: the source reports it, nothing panics.
/// let source = ThreadSource::spawn("serial /dev/ttyUSB9", 1024, |_sender, _epoch| {
///     Err("cannot open /dev/ttyUSB9: no such file".to_string())
/// });
/// // The reader runs on its own thread: wait for it rather than guess how long it takes.
/// let deadline = Instant::now() + Duration::from_secs(30);
/// while source.state() == SourceState::Starting && Instant::now() < deadline {
///     std::thread::sleep(Duration::from_millis(1));
/// }
/// assert!(matches!(source.state(), SourceState::Failed(reason) if reason.contains("ttyUSB9")));
/// ```
pub struct ThreadSource {
    name: String,
    capacity: usize,
    receiver: Mutex<Receiver<SensorEvent>>,
    sender: Option<SampleSender>,
    reader: Option<Reader>,
    shared: Arc<Shared>,
    malformed_count: Option<Counter>,
    pose_status: Option<PoseStatusReader>,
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
        let capacity = capacity.max(1);
        let (sender, receiver) = sync_channel(capacity);
        let shared = Arc::new(Shared {
            state: Mutex::new(SourceState::Starting),
            dropped: AtomicU64::new(0),
            malformed: AtomicU64::new(0),
            resets: Mutex::new(VecDeque::new()),
            stop: AtomicBool::new(false),
        });
        ThreadSource {
            name: name.into(),
            capacity,
            receiver: Mutex::new(receiver),
            sender: Some(SampleSender {
                sender,
                shared: shared.clone(),
            }),
            reader: Some(Box::new(reader)),
            shared,
            malformed_count: None,
            pose_status: None,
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

    /// Adds a count of malformed input that the reader keeps in counters of its own (the serial
    /// reader's garbage lines, the UDP receiver's bad datagrams) to what it counts through
    /// [`SampleSender::count_malformed`].
    pub fn with_malformed_count(
        mut self,
        count: impl Fn() -> u64 + Send + Sync + 'static,
    ) -> ThreadSource {
        self.malformed_count = Some(Box::new(count));
        self
    }

    /// Reports pose inference the reader does (a camera source: [`SampleSource::pose_status`]).
    pub fn with_pose_status(
        mut self,
        status: impl Fn() -> PoseSourceStatus + Send + Sync + 'static,
    ) -> ThreadSource {
        self.pose_status = Some(Box::new(status));
        self
    }

    /// The most events one poll hands over: the channel's capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

impl Drop for ThreadSource {
    fn drop(&mut self) {
        // Not joined: a reader blocked in a read would hold up whoever dropped the source (a
        // frame). Readers check the flag at least every read timeout and return.
        self.shared.stop.store(true, Ordering::Relaxed);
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
            && let Ok(mut state) = self.shared.state.lock()
        {
            *state = SourceState::Failed(format!("cannot start its thread: {err}"));
        }
    }

    fn poll(&mut self, _until: f64, out: &mut Vec<SensorEvent>) {
        if let Ok(receiver) = self.receiver.get_mut() {
            // At most one channel's worth: a reader refilling the channel while it is drained
            // would otherwise make the batch as large as it is fast.
            out.extend(receiver.try_iter().take(self.capacity));
        }
    }

    fn state(&self) -> SourceState {
        self.shared
            .state
            .lock()
            .map_or(SourceState::Failed("state lock poisoned".into()), |s| {
                s.clone()
            })
    }

    fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    fn malformed(&self) -> u64 {
        self.shared.malformed.load(Ordering::Relaxed)
            + self.malformed_count.as_ref().map_or(0, |c| c())
    }

    fn placements(&self) -> Option<Vec<ImuPlacement>> {
        self.placements.clone()
    }

    fn take_resets(&mut self, out: &mut Vec<Reset>) {
        if let Ok(mut resets) = self.shared.resets.lock() {
            out.extend(resets.drain(..));
        }
    }

    fn pose_status(&self) -> Option<PoseSourceStatus> {
        self.pose_status.as_ref().map(|status| status())
    }
}

/// A serial IMU ([`crate::serial`]) as a source: read on its own thread, lost and reopened with
/// backoff when unplugged, garbage lines counted ([`SampleSource::malformed`]) and skipped.
/// Dropping the source stops the reader, even while it waits for an unplugged port.
pub fn serial_imu(config: crate::serial::SerialImuConfig) -> ThreadSource {
    let name = format!("serial {}", config.path);
    let counters = Arc::new(crate::serial::SerialCounters::default());
    let garbage = counters.clone();
    ThreadSource::new(name, 4096, move |sender, epoch| {
        let report = sender.clone();
        crate::serial::run_serial_imu(
            &config,
            epoch,
            &counters,
            sender.stop_flag(),
            |event| sender.send(event),
            |change| {
                report.set_state(match change {
                    crate::serial::SerialEvent::Opened => SourceState::Running,
                    crate::serial::SerialEvent::Lost(why) => SourceState::Reconnecting(why),
                })
            },
        )
    })
    .with_malformed_count(move || garbage.garbage.load(Ordering::Relaxed))
}

/// A camera's frames through BlazePose ([`limbfuse_pose`]) as a skeleton source (feature
/// `pose`): `frames` is a webcam or a folder of images ([`limbfuse_pose::stream::FrameFolder`]),
/// `stream` the pipeline, the camera model and the body id to report.
///
/// Inference runs on the source's own thread, never the consumer's; a live camera's frames pass
/// through a one-frame mailbox, so a slow machine drops frames (counted in
/// [`PoseSourceStatus::dropped_frames`]) rather than falling behind. Each frame with a person
/// becomes a [`SensorEvent::Skeleton`] in camera space; a frame without one is counted, and
/// why is in [`PoseSourceStatus::no_pose`]. A camera that goes away shows as
/// [`SourceState::Reconnecting`] until it is back; one that cannot go on fails the source.
#[cfg(feature = "pose")]
pub fn pose_frames(
    frames: Box<dyn limbfuse_pose::stream::FrameSource>,
    stream: limbfuse_pose::stream::PoseStream,
) -> ThreadSource {
    use limbfuse_pose::stream::{NoPoseReason, PoseEvent, PoseStats};
    let name = frames.name();
    let stats = Arc::new(PoseStats::default());
    let counters = stats.clone();
    // The reader must be `Sync`; a camera need only be `Send`, and only the reader's thread
    // touches it.
    let parts = Mutex::new(Some((frames, stream)));
    ThreadSource::new(name, 64, move |sender, epoch| {
        let Some((frames, stream)) = parts.lock().ok().and_then(|mut p| p.take()) else {
            return Err("started twice".to_string());
        };
        sender.set_state(SourceState::Running);
        let stop = sender.stop_flag();
        stream
            .run(frames, epoch, stop, &stats, |event| match event {
                PoseEvent::Skeleton(lifted) => {
                    sender.set_state(SourceState::Running);
                    sender.send(SensorEvent::Skeleton(Box::new(lifted.frame)))
                }
                PoseEvent::NoPose {
                    reason: NoPoseReason::CameraLost,
                    ..
                } => {
                    sender.set_state(SourceState::Reconnecting(
                        NoPoseReason::CameraLost.describe().into(),
                    ));
                    !sender.is_stopped()
                }
                PoseEvent::NoPose { .. } => {
                    sender.set_state(SourceState::Running);
                    !sender.is_stopped()
                }
            })
            .map_err(|e| e.to_string())
    })
    .with_pose_status(move || {
        let s = counters.snapshot();
        PoseSourceStatus {
            frames: s.frames,
            dropped_frames: s.dropped,
            inferred: s.inferred,
            posed: s.posed,
            mean_inference_us: (s.mean_inference_ms * 1000.0) as u64,
            last_inference_us: (s.last_inference_ms * 1000.0) as u64,
            no_pose: s.no_pose.map(|reason| reason.describe().to_string()),
        }
    })
}

/// A UDP skeleton stream ([`crate::udp`]) as a source, bound at once so a bad or busy address is
/// an error here rather than later. Datagrams that are not skeleton datagrams, or are too large,
/// are counted ([`SampleSource::malformed`]) and skipped.
///
/// # Errors
///
/// The address cannot be parsed or bound; the message names it.
pub fn udp_skeletons(address: &str) -> Result<ThreadSource, String> {
    let receiver = crate::udp::UdpSkeletonReceiver::bind(address)?;
    // The bound address, so a port of 0 shows the one the system chose.
    let name = format!(
        "udp {}",
        receiver
            .local_addr()
            .map_or(address.to_string(), |a| a.to_string())
    );
    let counters = Arc::new(crate::udp::UdpCounters::default());
    let bad = counters.clone();
    Ok(ThreadSource::new(name, 1024, move |sender, epoch| {
        sender.set_state(SourceState::Running);
        receiver.run(epoch, &counters, sender.stop_flag(), |event| {
            sender.send(event)
        });
        Ok(())
    })
    .with_malformed_count(move || {
        bad.malformed.load(Ordering::Relaxed) + bad.oversized.load(Ordering::Relaxed)
    }))
}

/// SlimeVR trackers ([`crate::slimevr`]) as a source: the server side of their protocol on
/// `config.address`, bound at once so a bad or busy address (another SlimeVR server running?) is
/// an error here. It sends the discovery packet to `config.discovery` while no tracker is active
/// (trackers running SlimeVR-Rust's firmware wait for it;
/// [`crate::slimevr::SlimeVrServer::with_discovery`]), answers handshakes so trackers stream, and
/// hands on each rotation of a tracker sensor the config maps (by MAC address, or by IP address
/// for a tracker without one) as an [`limbfuse::OrientationSample`] in limbfuse's frame
/// ([`crate::slimevr::to_limbfuse_orientation`]), with the sensor's acceleration where one came.
/// The source declares the config's placements ([`SampleSource::placements`]).
///
/// Counted as [`SampleSource::malformed`] and dropped: datagrams that are no tracker packet,
/// packet types not read, packets from addresses that never shook hands, repeated or reordered
/// packets ([`crate::slimevr::SlimeVrCounters::rejected`]), and readings from sensors the config
/// does not map (a count that climbs with trackers streaming says a tracker's MAC address, or
/// the IP address of one without a MAC address, is missing from the config).
///
/// A tracker's reset button (user actions 2, 3 and 4: full, yaw and mounting reset) on a tracker
/// the config maps is handed on as a [`Reset`] ([`SampleSource::take_resets`];
/// [`crate::slimevr::TrackerSamples::reset`]). Pause and unknown actions are ignored.
///
/// # Errors
///
/// The address cannot be parsed or bound, or the socket cannot be allowed to broadcast the
/// discovery packet; the message names it.
pub fn slimevr_trackers(config: crate::slimevr::SlimeVrConfig) -> Result<ThreadSource, String> {
    let mut server =
        crate::slimevr::SlimeVrServer::bind(&config.address)?.with_discovery(config.discovery)?;
    let name = format!(
        "slimevr {}",
        server
            .local_addr()
            .map_or(config.address.clone(), |a| a.to_string())
    );
    let placements = config.placements();
    let counters = server.counters();
    let unmapped = Arc::new(AtomicU64::new(0));
    let unmapped_seen = unmapped.clone();
    Ok(ThreadSource::new(name, 4096, move |sender, epoch| {
        sender.set_state(SourceState::Running);
        let mut samples = crate::slimevr::TrackerSamples::new(config);
        server.run(epoch, sender.stop_flag(), |event| {
            if let Some(reset) = samples.reset(&event) {
                sender.request_reset(reset);
            }
            let sample = samples.sample(&event);
            unmapped.store(samples.unmapped(), Ordering::Relaxed);
            sample.is_none_or(|sample| sender.send(sample))
        });
        Ok(())
    })
    .with_placements(placements)
    .with_malformed_count(move || counters.rejected() + unmapped_seen.load(Ordering::Relaxed)))
}

/// A VMC sender's trackers and bones ([`crate::vmc::input`], feature `vmc`) as a source: a VMC
/// receiver on `config.bind`, bound at once so a bad or busy address (a VMC receiver such as
/// VSeeFace already on the port?) is an error here. Each `/VMC/Ext/Tra/Pos` (or `Hmd`, `Con`)
/// tracker and `/VMC/Ext/Bone/Pos` bone the config maps becomes an
/// [`limbfuse::OrientationSample`] in limbfuse's frame, stamped on arrival, a bone's composed from
/// its chain's local rotations (the module docs say how). The source declares the config's
/// placements ([`SampleSource::placements`]).
///
/// Counted as [`SampleSource::malformed`] and dropped: datagrams that are no OSC packet (or nest
/// bundles too deep), and tracker, bone and root messages whose arguments cannot be read
/// (wrong types, too few, non-finite, no unit rotation). Trackers and bones the config does not
/// map, and addresses not read, are skipped without counting as malformed: a VMC sender sends
/// every bone it has ([`crate::vmc::input::VmcCounters`] counts them).
///
/// # Errors
///
/// The address cannot be parsed or bound; the message names it.
#[cfg(feature = "vmc")]
pub fn vmc_input(config: crate::vmc::VmcConfig) -> Result<ThreadSource, String> {
    let placements = config.placements();
    let mut receiver = crate::vmc::input::VmcReceiver::bind(config.clone())?;
    let name = format!(
        "vmc {}",
        receiver
            .local_addr()
            .map_or(config.bind.clone(), |a| a.to_string())
    );
    let counters = receiver.counters();
    Ok(ThreadSource::new(name, 4096, move |sender, epoch| {
        sender.set_state(SourceState::Running);
        receiver.run(epoch, sender.stop_flag(), |event| sender.send(event));
        Ok(())
    })
    .with_placements(placements)
    .with_malformed_count(move || counters.malformed()))
}

/// A recorded session file ([`crate::session`]) as a source, played at the consumer's pace.
///
/// # Errors
///
/// The file cannot be read or parsed; the message names the file and line.
pub fn session_file(
    path: impl AsRef<std::path::Path>,
) -> Result<ScriptedSource, crate::session::SessionError> {
    let session = crate::session::read_session(path.as_ref())?;
    let sets = session
        .header
        .imu_sets()
        .into_iter()
        .map(ImuSet::new)
        .collect();
    Ok(ScriptedSource::new(
        format!("session {}", path.as_ref().display()),
        session.events,
    )
    .with_imu_sets(sets))
}

/// A source's place in a [`SourceSet`]: given when it is added, never reused, unchanged when
/// other sources are added or removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct SourceId(u64);

impl SourceId {
    /// The id as a number (ids count up from 0 in the order sources were added to their set).
    pub fn get(self) -> u64 {
        self.0
    }
}

impl std::fmt::Display for SourceId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "source #{}", self.0)
    }
}

/// One source's state and counters.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct SourceStatus {
    /// The source's id in its set.
    pub id: SourceId,
    /// The source's name.
    pub name: String,
    /// What it is doing.
    pub state: SourceState,
    /// Events it delivered.
    pub events: u64,
    /// Events lost before reaching the consumer (a full channel).
    pub dropped: u64,
    /// Input from the device that was no sample (garbage serial lines, malformed or oversized
    /// datagrams), counted and skipped.
    pub malformed: u64,
    /// A camera source's pose inference: frames, frames dropped for newer ones, inference time,
    /// why the last frame had no pose. `None` for other sources.
    pub pose: Option<PoseSourceStatus>,
}

/// What a camera source's pose inference is doing ([`SourceStatus::pose`]).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct PoseSourceStatus {
    /// Frames the camera delivered.
    pub frames: u64,
    /// Frames replaced by a newer one before inference reached them (inference slower than the
    /// camera).
    pub dropped_frames: u64,
    /// Frames through the pose pipeline so far.
    pub inferred: u64,
    /// Frames that gave a pose.
    pub posed: u64,
    /// Mean time a frame takes through the pose pipeline, µs.
    pub mean_inference_us: u64,
    /// The last frame's time through the pipeline, µs.
    pub last_inference_us: u64,
    /// Why the last frame gave no pose (no person in view, the person left the frame, a corrupt
    /// frame, the camera gone); `None` while there is a pose.
    pub no_pose: Option<String>,
}

struct Entry {
    id: SourceId,
    source: Box<dyn SampleSource>,
    started: bool,
    events: u64,
}

/// Several sources, each under a stable [`SourceId`], drained together in time order.
///
/// A source added later is started by the next [`SourceSet::start`]; removing one (a serial IMU
/// unplugged for good) leaves the others and their counters as they were, and drops it, which
/// stops a [`ThreadSource`]'s reader.
#[derive(Default)]
pub struct SourceSet {
    entries: Vec<Entry>,
    next_id: u64,
}

impl std::fmt::Debug for SourceSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list()
            .entries(self.entries.iter().map(|e| (e.id, e.source.name())))
            .finish()
    }
}

impl SourceSet {
    /// An empty set.
    pub fn new() -> SourceSet {
        SourceSet::default()
    }

    /// Adds a source; it starts at the next [`SourceSet::start`].
    pub fn add(&mut self, source: impl SampleSource) -> SourceId {
        self.add_boxed(Box::new(source))
    }

    /// Adds a boxed source; it starts at the next [`SourceSet::start`].
    pub fn add_boxed(&mut self, source: Box<dyn SampleSource>) -> SourceId {
        let id = SourceId(self.next_id);
        self.next_id += 1;
        self.entries.push(Entry {
            id,
            source,
            started: false,
            events: 0,
        });
        id
    }

    /// Removes a source and hands it back (dropping it stops a [`ThreadSource`]'s reader);
    /// `None` if no source has this id.
    pub fn remove(&mut self, id: SourceId) -> Option<Box<dyn SampleSource>> {
        let index = self.entries.iter().position(|e| e.id == id)?;
        Some(self.entries.remove(index).source)
    }

    /// Removes every source.
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// The source with this id.
    pub fn get(&self, id: SourceId) -> Option<&dyn SampleSource> {
        self.entries.iter().find(|e| e.id == id).map(|e| &*e.source)
    }

    /// The source with this id, to change it.
    pub fn get_mut(&mut self, id: SourceId) -> Option<&mut dyn SampleSource> {
        self.entries
            .iter_mut()
            .find(|e| e.id == id)
            .map(|e| &mut *e.source as &mut dyn SampleSource)
    }

    /// The id of the first source (in the order added) with this name.
    pub fn find(&self, name: &str) -> Option<SourceId> {
        self.entries
            .iter()
            .find(|e| e.source.name() == name)
            .map(|e| e.id)
    }

    /// Every source with its id, in the order they were added.
    pub fn iter(&self) -> impl Iterator<Item = (SourceId, &dyn SampleSource)> {
        self.entries.iter().map(|e| (e.id, &*e.source))
    }

    /// How many sources there are.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Starts every source not started yet, on the session's start `epoch`.
    pub fn start(&mut self, epoch: Instant) {
        for entry in self.entries.iter_mut().filter(|e| !e.started) {
            entry.source.start(epoch);
            entry.started = true;
        }
    }

    /// Appends to `out` what every started source has up to `until` (session seconds), the new
    /// events sorted by timestamp (stably: each source's own order is kept among equal
    /// timestamps). A source not started yet is not polled.
    pub fn poll(&mut self, until: f64, out: &mut Vec<SensorEvent>) {
        let first = out.len();
        for entry in self.entries.iter_mut().filter(|e| e.started) {
            let before = out.len();
            entry.source.poll(until, out);
            entry.events += (out.len() - before) as u64;
        }
        out[first..].sort_by(|a, b| a.timestamp().total_cmp(&b.timestamp()));
    }

    /// Takes the resets every started source was asked for since the last call
    /// ([`SampleSource::take_resets`]), source by source in the order they were added, each with
    /// its source's id.
    pub fn take_resets(&mut self) -> Vec<(SourceId, Reset)> {
        let mut out = Vec::new();
        let mut resets = Vec::new();
        for entry in self.entries.iter_mut().filter(|e| e.started) {
            entry.source.take_resets(&mut resets);
            out.extend(resets.drain(..).map(|r| (entry.id, r)));
        }
        out
    }

    /// Every source's state and counters, in the order they were added.
    pub fn status(&self) -> Vec<SourceStatus> {
        self.entries
            .iter()
            .map(|e| SourceStatus {
                id: e.id,
                name: e.source.name().to_string(),
                state: e.source.state(),
                events: e.events,
                dropped: e.source.dropped(),
                malformed: e.source.malformed(),
                pose: e.source.pose_status(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::SkeletonFrame;

    fn frame(t: f64) -> SensorEvent {
        SensorEvent::Skeleton(Box::new(SkeletonFrame::empty(t, 1)))
    }

    #[test]
    fn ids_are_stable_and_never_reused() {
        let mut set = SourceSet::new();
        let a = set.add(ScriptedSource::new("a", vec![frame(0.0)]));
        let b = set.add(ScriptedSource::new("b", vec![frame(0.0)]));
        assert_eq!(
            set.remove(a).map(|s| s.name().to_string()),
            Some("a".into())
        );
        assert!(set.remove(a).is_none());
        let c = set.add(ScriptedSource::new("c", vec![frame(0.0)]));
        assert!(c != a && c != b);
        assert_eq!(set.find("c"), Some(c));
        assert_eq!(set.iter().map(|(id, _)| id).collect::<Vec<_>>(), [b, c]);
        // c was added after a start: it is not polled until it is started.
        set.start(Instant::now());
        let mut out = Vec::new();
        set.poll(1.0, &mut out);
        assert_eq!(out.len(), 2);
        let status = set.status();
        assert_eq!((status[0].id, status[0].events), (b, 1));
        assert_eq!((status[1].id, status[1].events), (c, 1));
    }

    #[test]
    fn a_poll_takes_at_most_one_channel() {
        let mut source = ThreadSource::new("burst", 8, |sender, _| {
            for i in 0..100 {
                sender.send(frame(i as f64));
            }
            Ok(())
        });
        source.start(Instant::now());
        let deadline = Instant::now() + std::time::Duration::from_secs(30);
        while source.state() != SourceState::Ended {
            assert!(Instant::now() < deadline, "the reader did not end");
            std::thread::yield_now();
        }
        let mut out = Vec::new();
        source.poll(f64::INFINITY, &mut out);
        assert_eq!(out.len(), 8);
        assert_eq!(source.dropped(), 92);
    }

    #[test]
    fn dropping_a_thread_source_stops_its_reader() {
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let source = ThreadSource::spawn("waits", 8, move |sender, _| {
            while !sender.is_stopped() {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            let _ = done_tx.send(());
            Ok(())
        });
        drop(source);
        assert!(
            done_rx
                .recv_timeout(std::time::Duration::from_secs(30))
                .is_ok()
        );
    }

    #[test]
    fn resets_a_reader_asks_for_reach_the_set_bounded_and_in_order() {
        let mut set = SourceSet::new();
        let quiet = set.add(ScriptedSource::new("quiet", vec![frame(0.0)]));
        let buttons = set.add(ThreadSource::new("buttons", 8, |sender, _| {
            assert!(sender.request_reset(Reset::Yaw));
            assert!(sender.request_reset(Reset::Mounting));
            for _ in 0..100 {
                sender.request_reset(Reset::Full);
            }
            Ok(())
        }));
        assert!(set.take_resets().is_empty(), "not started: nothing");
        set.start(Instant::now());
        let deadline = Instant::now() + std::time::Duration::from_secs(30);
        while set.get(buttons).unwrap().state() != SourceState::Ended {
            assert!(Instant::now() < deadline, "the reader did not end");
            std::thread::yield_now();
        }
        let resets = set.take_resets();
        assert_eq!(resets.len(), MAX_PENDING_RESETS);
        assert_eq!(
            resets[..2],
            [(buttons, Reset::Yaw), (buttons, Reset::Mounting)]
        );
        assert!(resets.iter().all(|(id, _)| *id != quiet));
        assert!(set.take_resets().is_empty(), "taken once");
    }
}
