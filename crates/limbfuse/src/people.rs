//! People in view: one tracker per body the camera reports, and who wears which IMUs.
//!
//! A skeleton camera labels each person it sees with a body id, and gives them a new one
//! whenever it loses and re-finds them (they step out of view, somebody walks in front). IMUs
//! are worn by a person, not by an id. [`People`] routes a stream with any number of bodies:
//!
//! - every body the camera reports gets a tracker of its own, by the camera alone, from its
//!   first frame ([`PeopleChange::Appeared`]) until it has not been seen for [`BODY_LOST_S`]
//!   ([`PeopleChange::Lost`]);
//! - each [`ImuSet`] is bound to the body that wears it ([`PeopleChange::Bound`]): first by its
//!   [`WearerRule`] (by default the nearest body nobody else wears), then, under
//!   [`WearerRule::Auto`], by motion: the body whose bones turn when the set's IMUs turn
//!   ([`motion_match`]) takes the set over from a body whose bones do not;
//! - when the wearer's id vanishes and a new id appears where it was, that is the camera
//!   re-identifying the wearer: the set moves to the new id at once with its tracker, so the
//!   calibration carries over;
//! - a set whose wearer is lost keeps its tracker (and keeps taking its IMUs' samples), and is
//!   bound again to whoever appears after the loss within [`RETURN_RADIUS_M`] of where the
//!   wearer was (the nearest to that place), or, on the motion evidence, to whoever wears the
//!   IMUs; never to somebody who was in view beside the wearer on their place alone. (A set
//!   whose IMUs never sent a sample, as with a camera alone, simply goes by its rule.)
//! - `Leftmost` and `Rightmost` bind once as many people are in view as such sets are free, so
//!   whoever walks in first is not taken for the leftmost; rules bind in the order `Body`,
//!   places, `Auto`.
//!
//! Time is the stream's: a body is lost once any event (an IMU sample too) is [`BODY_LOST_S`]
//! past its last frame, or at [`People::advance_to`].
//!
//! A second person in view without IMUs is tracked by the camera alone, and takes a set over
//! only on the motion evidence, never by walking past while the wearer is in view.
//!
//! ```
//! use limbfuse::fusion::FusionMethod;
//! use limbfuse::people::{People, PeopleChange};
//! use limbfuse::{ImuPlacement, LimbFuseConfig, SensorEvent, SkeletonFrame};
//!
//! let mut people = People::single(FusionMethod::Limbfuse, &LimbFuseConfig::default(), &ImuPlacement::both_arms());
//! for i in 0..3 {
//!     people.process(&SensorEvent::Skeleton(Box::new(SkeletonFrame::empty(i as f64 / 30.0, 7))));
//! }
//! assert_eq!(people.wearer(0), Some(7));
//! assert_eq!(people.player(), Some(7));
//! assert_eq!(
//!     people.take_changes(),
//!     vec![PeopleChange::Appeared { body_id: 7 }, PeopleChange::Bound { set: 0, body_id: 7, from: None }]
//! );
//! ```

pub mod motion_match;

use std::collections::{BTreeMap, HashMap};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::config::LimbFuseConfig;
use crate::event::{ImuPlacement, SensorEvent};
use crate::fusion::{FusionMethod, LimbTracker, Reset, RestoreError, SavedCalibration};
use crate::imu::{ImuSample, OrientationSample};
use crate::skeleton::{FloorPlane, JointId, SkeletonFrame};
use motion_match::{BoneTurn, ImuSwing};

/// A body not seen for this long has left, s.
pub const BODY_LOST_S: f64 = 0.5;
/// A wearer not seen for this long, while a new id has appeared where it was, has been
/// re-identified, s (four or five camera frames: a frame or two may simply be dropped).
pub const REIDENTIFIED_AFTER_S: f64 = 0.15;
/// How near the wearer's last place a new id must appear to be taken for them, m.
pub const REIDENTIFY_RADIUS_M: f32 = 0.7;
/// Under [`WearerRule::Auto`], another body takes a set over when its motion correlation with
/// the set is at least this …
pub const TAKE_OVER_CORRELATION: f32 = 0.6;
/// … and at least this much above the wearer's …
pub const TAKE_OVER_MARGIN: f32 = 0.4;
/// … for this long, s.
pub const TAKE_OVER_HOLD_S: f64 = 2.0;
/// A set whose wearer was lost (and whose IMUs have sent samples) goes, without motion
/// evidence, only to somebody who appears after the loss within this distance of where the
/// wearer was last seen, m.
pub const RETURN_RADIUS_M: f32 = 1.5;
/// The most bodies tracked at once; frames of further new ids are ignored (and counted), so a
/// stream inventing ids cannot grow the state.
pub const MAX_BODIES: usize = 16;
/// A frame or sample this far behind the newest one means the stream's clock went back (a
/// restart, or an outlier before): time starts again from it, s.
pub const CLOCK_RESET_S: f64 = 1.0;

/// Who wears an IMU set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum WearerRule {
    /// The nearest body to the camera that wears no other set, until the motion says otherwise:
    /// a body whose bones turn with the IMUs takes them over from one whose bones do not.
    #[default]
    Auto,
    /// The body with this camera id (then whoever the camera re-identifies it as).
    Body(u32),
    /// The person standing furthest left, as people facing the camera see it (the smallest
    /// camera-space x), among those wearing no other set.
    Leftmost,
    /// The person standing furthest right, as people facing the camera see it.
    Rightmost,
}

/// The IMUs one person wears, and how to find that person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct ImuSet {
    /// Which IMU sits on which segment. Device ids are unique across sets.
    pub placements: Vec<ImuPlacement>,
    /// Who wears them.
    #[serde(default)]
    pub wearer: WearerRule,
}

impl ImuSet {
    /// A set worn by rule [`WearerRule::Auto`].
    pub fn new(placements: Vec<ImuPlacement>) -> ImuSet {
        ImuSet {
            placements,
            wearer: WearerRule::Auto,
        }
    }

    /// The same set, worn by `rule`.
    pub fn worn_by(mut self, rule: WearerRule) -> ImuSet {
        self.wearer = rule;
        self
    }
}

/// What changed among the people in view, in the order it happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeopleChange {
    /// The camera reported a body id for the first time.
    Appeared {
        /// The camera's id.
        body_id: u32,
    },
    /// A body left: not seen for [`BODY_LOST_S`], or re-identified under a new id.
    Lost {
        /// The camera's id.
        body_id: u32,
    },
    /// The camera re-identified a body under a new id (the old id's `Lost` comes just before):
    /// whatever was kept for `from` belongs to `to` now.
    Reidentified {
        /// The old id.
        from: u32,
        /// The new id.
        to: u32,
    },
    /// An IMU set is now worn by `body_id`.
    Bound {
        /// The set's index.
        set: usize,
        /// Who wears it now.
        body_id: u32,
        /// Who wore it before: on a re-identification, the old id (the tracker moved with it).
        from: Option<u32>,
    },
}

#[derive(Debug)]
struct Body {
    first_seen: f64,
    last_seen: f64,
    /// Where the body is: its shoulder centre, or the mean of its joints, camera space; `None`
    /// until a frame placed it.
    place: Option<Vec3>,
    /// Its camera-only tracker, while it wears no set.
    tracker: Option<LimbTracker>,
    bones: BoneTurn,
}

impl Body {
    fn distance_to(&self, point: Vec3) -> f32 {
        self.place.map_or(f32::INFINITY, |p| p.distance(point))
    }
}

#[derive(Debug)]
struct Wearing {
    set: ImuSet,
    body: Option<u32>,
    tracker: LimbTracker,
    swing: ImuSwing,
    /// Who has been showing better motion evidence than the wearer (or, with no wearer, clear
    /// evidence), since when.
    challenger: Option<(u32, f64)>,
    /// The bin the take-over was last considered in.
    considered_bin: i64,
    /// Where and until when the set's last wearer was seen, once they are lost.
    left: Option<(f64, Option<Vec3>)>,
    /// The instant the set was bound at, when it was bound at a body's very first frame, before
    /// the rest of that instant's bodies were seen.
    first_sight: Option<f64>,
}

/// Every body in view, each with its tracker, and the IMU sets bound to their wearers.
#[derive(Debug)]
pub struct People {
    method: FusionMethod,
    config: LimbFuseConfig,
    sets: Vec<Wearing>,
    device_set: HashMap<u32, usize>,
    duplicate_devices: Vec<u32>,
    bodies: BTreeMap<u32, Body>,
    /// The timestamp of the instant whose frames are coming in.
    instant: Option<f64>,
    now: f64,
    changes: Vec<PeopleChange>,
    unknown_devices: u64,
    ignored_frames: u64,
    /// The latest floor the camera found.
    floor: Option<FloorPlane>,
}

/// The method for bodies that wear no IMUs: the camera, corrected unless the method is the raw
/// camera itself.
fn camera_method(method: FusionMethod) -> FusionMethod {
    if method == FusionMethod::KinectRaw {
        FusionMethod::KinectRaw
    } else {
        FusionMethod::KinectCorrected
    }
}

/// Where a body stands: the shoulder centre, else the mean of the finite positions it has.
fn place_of(frame: &SkeletonFrame) -> Option<Vec3> {
    let placed = |j: &&crate::skeleton::Joint| j.has_position() && j.position.is_finite();
    let centre = frame.joint(JointId::ShoulderCenter);
    if placed(&centre) {
        return Some(centre.position);
    }
    let known: Vec<Vec3> = frame
        .joints
        .iter()
        .filter(placed)
        .map(|j| j.position)
        .collect();
    (!known.is_empty()).then(|| known.iter().sum::<Vec3>() / known.len() as f32)
}

/// The order rules are applied in: a named body first, then places, then `Auto`.
fn rule_rank(rule: WearerRule) -> u8 {
    match rule {
        WearerRule::Body(_) => 0,
        WearerRule::Leftmost | WearerRule::Rightmost => 1,
        WearerRule::Auto => 2,
    }
}

impl People {
    /// Tracks the wearers of `sets` with `method`, everybody else by the camera alone. A device
    /// id in more than one set belongs to the first ([`People::duplicate_devices`] lists them).
    pub fn new(method: FusionMethod, config: &LimbFuseConfig, sets: Vec<ImuSet>) -> People {
        let mut device_set = HashMap::new();
        let mut duplicate_devices = Vec::new();
        for (i, set) in sets.iter().enumerate() {
            for p in &set.placements {
                if *device_set.entry(p.device_id).or_insert(i) != i {
                    duplicate_devices.push(p.device_id);
                }
            }
        }
        People {
            method,
            config: config.clone(),
            sets: sets
                .into_iter()
                .map(|set| Wearing {
                    tracker: LimbTracker::new(method, config, &set.placements),
                    swing: ImuSwing::new(&set.placements),
                    set,
                    body: None,
                    challenger: None,
                    considered_bin: i64::MIN,
                    left: None,
                    first_sight: None,
                })
                .collect(),
            device_set,
            duplicate_devices,
            bodies: BTreeMap::new(),
            instant: None,
            now: f64::NEG_INFINITY,
            changes: Vec::new(),
            unknown_devices: 0,
            ignored_frames: 0,
            floor: None,
        }
    }

    /// One IMU set with these placements, worn by rule [`WearerRule::Auto`]: one player.
    pub fn single(
        method: FusionMethod,
        config: &LimbFuseConfig,
        placements: &[ImuPlacement],
    ) -> People {
        People::new(method, config, vec![ImuSet::new(placements.to_vec())])
    }

    /// The method the wearers are tracked with.
    pub fn method(&self) -> FusionMethod {
        self.method
    }

    /// The IMU sets.
    pub fn sets(&self) -> impl Iterator<Item = &ImuSet> {
        self.sets.iter().map(|w| &w.set)
    }

    /// The set a device belongs to, and where on the body it sits.
    pub fn placement_of(&self, device_id: u32) -> Option<(usize, &ImuPlacement)> {
        let &set = self.device_set.get(&device_id)?;
        let placement = self.sets[set]
            .set
            .placements
            .iter()
            .find(|p| p.device_id == device_id)?;
        Some((set, placement))
    }

    /// Device ids named by more than one set (each belongs to the first that names it).
    pub fn duplicate_devices(&self) -> &[u32] {
        &self.duplicate_devices
    }

    /// Takes one event; events come in timestamp order.
    pub fn process(&mut self, event: &SensorEvent) {
        match event {
            SensorEvent::Skeleton(frame) => self.on_skeleton(frame),
            SensorEvent::Imu(sample) => self.on_imu(sample),
            SensorEvent::Orientation(sample) => self.on_orientation(sample),
            SensorEvent::Floor(floor) => self.on_floor(floor),
        }
    }

    /// Takes the floor the camera reports: kept as [`People::floor`] where the camera found one
    /// (a plane of zeros, not found, keeps the last one found).
    pub fn on_floor(&mut self, floor: &FloorPlane) {
        if !floor.is_found() {
            return;
        }
        self.floor = Some(*floor);
        // Every tracker measures its feet against it; trackers made later get it when made.
        for wearing in &mut self.sets {
            wearing.tracker.on_floor(floor);
        }
        for tracker in self.bodies.values_mut().filter_map(|b| b.tracker.as_mut()) {
            tracker.on_floor(floor);
        }
    }

    /// The latest floor the camera found, camera space: everyone in view stands on it.
    pub fn floor(&self) -> Option<FloorPlane> {
        self.floor
    }

    /// Moves the clock to `t`, the time of an event: forward, or, far back, from `t` afresh.
    fn clock(&mut self, t: f64) {
        if t < self.now - CLOCK_RESET_S {
            self.instant = None;
            self.now = t;
        } else {
            self.now = self.now.max(t);
        }
    }

    /// Takes one IMU sample.
    pub fn on_imu(&mut self, sample: &ImuSample) {
        let Some(set) = self.set_of_device(sample.timestamp, sample.device_id) else {
            return;
        };
        let wearing = &mut self.sets[set];
        wearing.swing.update(sample);
        wearing.tracker.on_imu(sample);
    }

    /// Takes one orientation from a device that fuses its own, as [`People::on_imu`] takes an
    /// IMU sample: to the tracker of the set the device belongs to.
    pub fn on_orientation(&mut self, sample: &OrientationSample) {
        let Some(set) = self.set_of_device(sample.timestamp, sample.device_id) else {
            return;
        };
        let wearing = &mut self.sets[set];
        wearing.swing.update_orientation(sample);
        wearing.tracker.on_orientation(sample);
    }

    /// What every device sample does first: advances the clock (a camera gone quiet loses its
    /// bodies on the devices' clock too) and finds the set the device belongs to, counting an
    /// unknown device. `None` for a non-finite time or an unknown device.
    fn set_of_device(&mut self, timestamp: f64, device_id: u32) -> Option<usize> {
        if !timestamp.is_finite() {
            return None;
        }
        self.clock(timestamp);
        if self.bodies.values().any(|b| self.is_lost(b, self.now)) {
            self.drop_lost(self.now);
        }
        let set = self.device_set.get(&device_id).copied();
        if set.is_none() {
            self.unknown_devices += 1;
        }
        set
    }

    /// Takes one skeleton frame.
    pub fn on_skeleton(&mut self, frame: &SkeletonFrame) {
        let t = frame.timestamp;
        if !t.is_finite() {
            return;
        }
        self.clock(t);
        // Who wears what is decided between instants, once every body of the last one is in.
        if self.instant.is_some_and(|i| t > i) {
            self.settle(t);
        }
        self.instant = Some(self.instant.map_or(t, |i| i.max(t)));

        let body_id = frame.body_id;
        if !self.bodies.contains_key(&body_id) {
            if self.bodies.len() >= MAX_BODIES {
                self.ignored_frames += 1;
                return;
            }
            self.changes.push(PeopleChange::Appeared { body_id });
            self.bodies.insert(
                body_id,
                Body {
                    first_seen: t,
                    last_seen: t,
                    place: None,
                    tracker: None,
                    bones: BoneTurn::default(),
                },
            );
        }
        if let Some(body) = self.bodies.get_mut(&body_id) {
            body.last_seen = t;
            if let Some(place) = place_of(frame) {
                body.place = Some(place);
            }
            body.bones.update(frame);
        }
        // Somebody alone in view wears a free set of rule `Auto` that never had a wearer from
        // their first frame on, so one player's tracker misses nothing. If others turn out to
        // have appeared in the same instant, `settle` picks again by the rule; the other rules
        // compare the people of an instant, and a set whose wearer left looks for them.
        let only_auto_free = self
            .sets
            .iter()
            .all(|w| w.body.is_some() || w.set.wearer == WearerRule::Auto);
        let just_appeared = self.bodies.get(&body_id).is_some_and(|b| b.first_seen == t);
        if self.bodies.len() == 1
            && just_appeared
            && only_auto_free
            && let Some(set) = self.sets.iter().position(|w| {
                w.body.is_none() && w.set.wearer == WearerRule::Auto && w.left.is_none()
            })
        {
            self.wear(set, body_id, None);
            self.sets[set].first_sight = Some(t);
        }
        match self.sets.iter_mut().find(|w| w.body == Some(body_id)) {
            Some(wearing) => wearing.tracker.on_skeleton(frame),
            None => {
                let (method, config, floor) =
                    (camera_method(self.method), &self.config, self.floor);
                if let Some(body) = self.bodies.get_mut(&body_id) {
                    body.tracker
                        .get_or_insert_with(|| {
                            on_floor(LimbTracker::new(method, config, &[]), floor)
                        })
                        .on_skeleton(frame);
                }
            }
        }
    }

    /// Lets session time pass without events: bodies not seen for [`BODY_LOST_S`] by `now` are
    /// lost. Call it every frame of an app whose camera may go quiet.
    pub fn advance_to(&mut self, now: f64) {
        if now.is_finite() && now > self.now {
            self.now = now;
            self.drop_lost(now);
        }
    }

    /// The body that wears set `set`, if anybody does.
    pub fn wearer(&self, set: usize) -> Option<u32> {
        self.sets.get(set).and_then(|w| w.body)
    }

    /// Which set `body_id` wears, if any.
    pub fn set_worn_by(&self, body_id: u32) -> Option<usize> {
        self.sets.iter().position(|w| w.body == Some(body_id))
    }

    /// "The player": the wearer of the first set; with no IMU sample from any set yet (a camera
    /// alone), the body nearest the camera. `None` while the IMUs' wearer is out of view:
    /// whoever else stands there is not the player.
    pub fn player(&self) -> Option<u32> {
        if let Some(id) = self.wearer(0) {
            return Some(id);
        }
        if self.sets.iter().any(|w| w.swing.has_samples()) {
            return None;
        }
        self.bodies
            .iter()
            .filter(|(_, b)| b.place.is_some())
            .min_by(|a, b| {
                a.1.distance_to(Vec3::ZERO)
                    .total_cmp(&b.1.distance_to(Vec3::ZERO))
            })
            .map(|(&id, _)| id)
    }

    /// The tracker of `body_id`: its set's, if it wears one.
    pub fn tracker(&self, body_id: u32) -> Option<&LimbTracker> {
        match self.sets.iter().find(|w| w.body == Some(body_id)) {
            Some(wearing) => Some(&wearing.tracker),
            None => self.bodies.get(&body_id)?.tracker.as_ref(),
        }
    }

    /// The tracker of set `set`, worn or not (it keeps its calibration while its wearer is out
    /// of view).
    pub fn set_tracker(&self, set: usize) -> Option<&LimbTracker> {
        self.sets.get(set).map(|w| &w.tracker)
    }

    /// Resets every IMU set's tracker ([`LimbTracker::reset`]); camera-only bodies have nothing
    /// to reset.
    pub fn reset(&mut self, reset: Reset) {
        for wearing in &mut self.sets {
            wearing.tracker.reset(reset);
        }
    }

    /// What set `set`'s tracker would keep across a restart ([`LimbTracker::saved_calibration`]).
    pub fn saved_calibration(&self, set: usize) -> Option<SavedCalibration> {
        self.sets.get(set).map(|w| w.tracker.saved_calibration())
    }

    /// Restores set `set`'s saved calibration ([`LimbTracker::restore`]), at start. A set
    /// later bound to another body starts afresh, as it always does.
    pub fn restore(&mut self, set: usize, saved: &SavedCalibration) -> Result<(), RestoreError> {
        match self.sets.get_mut(set) {
            Some(wearing) => wearing.tracker.restore(saved),
            None => Err(RestoreError::NoSuchSet(set)),
        }
    }

    /// Every body in view with its tracker, by id.
    pub fn bodies(&self) -> impl Iterator<Item = (u32, &LimbTracker)> {
        self.bodies
            .keys()
            .filter_map(|&id| Some((id, self.tracker(id)?)))
    }

    /// When `body_id` was last seen, s.
    pub fn last_seen(&self, body_id: u32) -> Option<f64> {
        self.bodies.get(&body_id).map(|b| b.last_seen)
    }

    /// The changes since the last call, in the order they happened.
    pub fn take_changes(&mut self) -> Vec<PeopleChange> {
        std::mem::take(&mut self.changes)
    }

    /// IMU samples from devices in no set.
    pub fn unknown_device_samples(&self) -> u64 {
        self.unknown_devices
    }

    /// Frames of new body ids ignored because [`MAX_BODIES`] were in view.
    pub fn ignored_frames(&self) -> u64 {
        self.ignored_frames
    }

    /// How well `body_id`'s bones follow set `set`'s IMUs (a correlation, −1 to 1), or `None`
    /// while the IMUs have not moved enough to tell.
    pub fn motion_match(&self, set: usize, body_id: u32) -> Option<f32> {
        let wearing = self.sets.get(set)?;
        let body = self.bodies.get(&body_id)?;
        motion_match::score(&wearing.swing, &body.bones)
    }

    /// Between instants, at `t` (the next instant's time): who left, who was re-identified, who
    /// wears the free sets, whose motion takes a set over.
    fn settle(&mut self, t: f64) {
        self.drop_lost(t);
        self.follow_reidentified(t);
        self.confirm_first_sight();
        self.bind_free_sets();
        self.take_over_by_motion(t);
    }

    /// Not seen for [`BODY_LOST_S`] by `now`, or seen "later" than a clock that went back.
    fn is_lost(&self, body: &Body, now: f64) -> bool {
        now - body.last_seen > BODY_LOST_S || body.last_seen - now > CLOCK_RESET_S
    }

    fn drop_lost(&mut self, now: f64) {
        let lost: Vec<u32> = self
            .bodies
            .iter()
            .filter(|(_, b)| self.is_lost(b, now))
            .map(|(&id, _)| id)
            .collect();
        for body_id in lost {
            self.remove_body(body_id);
        }
    }

    fn remove_body(&mut self, body_id: u32) -> Option<Body> {
        let gone = self.bodies.remove(&body_id);
        for wearing in self.sets.iter_mut().filter(|w| w.body == Some(body_id)) {
            wearing.body = None;
            wearing.challenger = None;
            wearing.first_sight = None;
            wearing.left = gone.as_ref().map(|b| (b.last_seen, b.place));
        }
        self.changes.push(PeopleChange::Lost { body_id });
        gone
    }

    fn is_worn(&self, body_id: u32) -> bool {
        self.sets.iter().any(|w| w.body == Some(body_id))
    }

    /// In view at the latest instant.
    fn in_view(&self, body: &Body) -> bool {
        self.instant.unwrap_or(self.now) - body.last_seen <= REIDENTIFIED_AFTER_S
    }

    /// A wearer gone quiet while a new id appeared where they were: the same person, re-found.
    /// The set, its tracker and the wearer's motion history go to the new id.
    fn follow_reidentified(&mut self, t: f64) {
        for set in 0..self.sets.len() {
            let Some(old) = self.sets[set].body else {
                continue;
            };
            let Some(gone) = self.bodies.get(&old) else {
                continue;
            };
            let Some(place) = gone
                .place
                .filter(|_| t - gone.last_seen > REIDENTIFIED_AFTER_S)
            else {
                continue;
            };
            let last_seen = gone.last_seen;
            let new = self
                .bodies
                .iter()
                .filter(|&(&id, b)| {
                    id != old
                        && !self.is_worn(id)
                        && b.first_seen >= last_seen - motion_match::BIN_S
                        && b.distance_to(place) <= REIDENTIFY_RADIUS_M
                })
                .min_by(|a, b| a.1.distance_to(place).total_cmp(&b.1.distance_to(place)))
                .map(|(&id, _)| id);
            if let Some(new) = new {
                let gone = self.remove_body(old);
                if let (Some(gone), Some(body)) = (gone, self.bodies.get_mut(&new)) {
                    body.bones = gone.bones;
                }
                self.changes
                    .push(PeopleChange::Reidentified { from: old, to: new });
                self.wear(set, new, Some(old));
            }
        }
    }

    /// A set bound at a body's first frame, before the others of that instant were seen: if
    /// its rule prefers one of them, it goes there (its tracker has seen one frame).
    fn confirm_first_sight(&mut self) {
        for set in 0..self.sets.len() {
            let (Some(at), Some(wearer)) = (self.sets[set].first_sight.take(), self.sets[set].body)
            else {
                continue;
            };
            let nearest = self
                .bodies
                .iter()
                .filter(|&(&id, b)| (id == wearer || !self.is_worn(id)) && b.first_seen == at)
                .min_by(|a, b| {
                    a.1.distance_to(Vec3::ZERO)
                        .total_cmp(&b.1.distance_to(Vec3::ZERO))
                })
                .map(|(&id, _)| id);
            if let Some(nearest) = nearest.filter(|&id| id != wearer) {
                self.start_afresh(set);
                if let Some(body) = self.bodies.get_mut(&wearer) {
                    body.tracker = None; // made afresh, camera-only, at its next frame
                }
                self.wear(set, nearest, None);
            }
        }
    }

    /// Binds every set nobody wears to a body in view by its rule: a named body first, then the
    /// places (`Leftmost`, `Rightmost`: only once as many people are in view as such sets are
    /// free, so the first to walk in is not taken for whoever stands leftmost), then `Auto`
    /// (the nearest). A set whose wearer was lost, and whose IMUs have sent samples, goes only
    /// to somebody who appeared since within [`RETURN_RADIUS_M`] of where the wearer was (the
    /// nearest to that place), or, on the motion evidence, to whoever wears the IMUs
    /// ([`People::take_over_by_motion`]).
    fn bind_free_sets(&mut self) {
        let mut order: Vec<usize> = (0..self.sets.len())
            .filter(|&s| self.sets[s].body.is_none())
            .collect();
        order.sort_by_key(|&s| rule_rank(self.sets[s].set.wearer));
        let spatial_free = order
            .iter()
            .filter(|&&s| rule_rank(self.sets[s].set.wearer) == 1)
            .count();
        for set in order {
            if self.sets[set].body.is_some() {
                continue;
            }
            let rule = self.sets[set].set.wearer;
            let left = self.sets[set]
                .left
                .filter(|_| self.sets[set].swing.has_samples() && rule_rank(rule) != 0);
            let free: Vec<(u32, &Body)> = self
                .bodies
                .iter()
                .filter(|&(&id, b)| !self.is_worn(id) && self.in_view(b) && b.place.is_some())
                .filter(|(_, b)| {
                    left.is_none_or(|(seen, place)| {
                        b.first_seen >= seen - motion_match::BIN_S
                            && place.is_none_or(|p| b.distance_to(p) <= RETURN_RADIUS_M)
                    })
                })
                .map(|(&id, b)| (id, b))
                .collect();
            let x = |b: &Body| b.place.map_or(0.0, |p| p.x);
            let chosen = match rule {
                WearerRule::Body(wanted) => free.iter().find(|(id, _)| *id == wanted),
                _ if rule_rank(rule) == 1 && left.is_none() && free.len() < spatial_free => None,
                WearerRule::Leftmost => free.iter().min_by(|a, b| x(a.1).total_cmp(&x(b.1))),
                WearerRule::Rightmost => free.iter().max_by(|a, b| x(a.1).total_cmp(&x(b.1))),
                WearerRule::Auto => {
                    let from = left.and_then(|(_, place)| place).unwrap_or(Vec3::ZERO);
                    free.iter()
                        .min_by(|a, b| a.1.distance_to(from).total_cmp(&b.1.distance_to(from)))
                }
            }
            .map(|(id, _)| *id);
            if let Some(body_id) = chosen {
                self.wear(set, body_id, None);
            }
        }
    }

    /// Under [`WearerRule::Auto`], a body whose bones follow the IMUs clearly better than the
    /// wearer's, for [`TAKE_OVER_HOLD_S`], takes the set over: a body nobody wears, or the wearer
    /// of another `Auto` set whose IMUs follow this set's wearer as clearly (two players who
    /// were guessed the wrong way round swap). A set of any rule whose wearer was lost goes the
    /// same way to a body whose bones clearly follow its IMUs. The trackers start afresh where
    /// the set changes person: what was calibrated was calibrated on the wrong person.
    fn take_over_by_motion(&mut self, t: f64) {
        let bin = (t / motion_match::BIN_S).floor() as i64;
        let clearly =
            |r: f32, than: f32| r >= TAKE_OVER_CORRELATION && r - than >= TAKE_OVER_MARGIN;
        for set in 0..self.sets.len() {
            let wearing = &self.sets[set];
            let wearer = wearing.body;
            let lost_wearer = wearer.is_none() && wearing.left.is_some();
            // An `Auto` set with a wearer, or any set whose wearer was lost.
            let considered =
                lost_wearer || (wearer.is_some() && wearing.set.wearer == WearerRule::Auto);
            if !considered || wearing.considered_bin == bin {
                continue;
            }
            self.sets[set].considered_bin = bin;
            let candidates: Vec<(u32, Option<usize>)> = self
                .bodies
                .keys()
                .filter(|&&id| Some(id) != wearer)
                .filter_map(|&id| match self.set_worn_by(id) {
                    None => Some((id, None)),
                    Some(other)
                        if wearer.is_some() && self.sets[other].set.wearer == WearerRule::Auto =>
                    {
                        Some((id, Some(other)))
                    }
                    Some(_) => None,
                })
                .collect();
            if candidates.is_empty() {
                continue; // nobody to take over
            }
            let own = wearer
                .and_then(|w| self.motion_match(set, w))
                .unwrap_or(0.0);
            let best = candidates
                .iter()
                .filter_map(|&(id, other)| {
                    let r = self.motion_match(set, id)?;
                    if !clearly(r, own) {
                        return None;
                    }
                    if let (Some(other), Some(wearer)) = (other, wearer) {
                        let theirs = self.motion_match(other, wearer)?;
                        let their_own = self.motion_match(other, id).unwrap_or(0.0);
                        if !clearly(theirs, their_own) {
                            return None;
                        }
                    }
                    Some((id, other, r))
                })
                .max_by(|a, b| a.2.total_cmp(&b.2));
            let Some((id, other, _)) = best else {
                self.sets[set].challenger = None;
                continue;
            };
            let since = match self.sets[set].challenger {
                Some((c, since)) if c == id => since,
                _ => t,
            };
            self.sets[set].challenger = Some((id, since));
            if t - since < TAKE_OVER_HOLD_S {
                continue;
            }
            self.start_afresh(set);
            if let Some(wearer) = wearer
                && let Some(body) = self.bodies.get_mut(&wearer)
            {
                body.tracker = None; // made afresh, camera-only, at its next frame
            }
            self.wear(set, id, wearer);
            if let (Some(other), Some(wearer)) = (other, wearer) {
                self.start_afresh(other);
                self.wear(other, wearer, Some(id));
            }
        }
    }

    fn start_afresh(&mut self, set: usize) {
        let wearing = &mut self.sets[set];
        let tracker = LimbTracker::new(self.method, &self.config, &wearing.set.placements);
        wearing.tracker = on_floor(tracker, self.floor);
    }

    fn wear(&mut self, set: usize, body_id: u32, from: Option<u32>) {
        if let Some(body) = self.bodies.get_mut(&body_id) {
            body.tracker = None;
        }
        let wearing = &mut self.sets[set];
        wearing.body = Some(body_id);
        wearing.challenger = None;
        wearing.left = None;
        wearing.first_sight = None;
        self.changes
            .push(PeopleChange::Bound { set, body_id, from });
    }
}

/// `tracker` told of the camera's floor, where there is one.
fn on_floor(mut tracker: LimbTracker, floor: Option<FloorPlane>) -> LimbTracker {
    if let Some(floor) = floor {
        tracker.on_floor(&floor);
    }
    tracker
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::Segment;
    use crate::skeleton::{Joint, Side};

    /// A standing body at `x` (camera space), its left forearm at `angle` from hanging.
    fn body(t: f64, body_id: u32, x: f32, z: f32, angle: f32) -> SensorEvent {
        let mut f = SkeletonFrame::empty(t, body_id);
        let at = |dx: f32, y: f32| Joint::tracked(Vec3::new(x + dx, y, z));
        *f.joint_mut(JointId::ShoulderCenter) = at(0.0, 1.45);
        *f.joint_mut(JointId::ShoulderLeft) = at(-0.2, 1.4);
        *f.joint_mut(JointId::ElbowLeft) = at(-0.2, 1.1);
        *f.joint_mut(JointId::WristLeft) = Joint::tracked(
            Vec3::new(x - 0.2, 1.1, z) + 0.25 * Vec3::new(0.0, -angle.cos(), -angle.sin()),
        );
        *f.joint_mut(JointId::ShoulderRight) = at(0.2, 1.4);
        *f.joint_mut(JointId::ElbowRight) = at(0.2, 1.1);
        *f.joint_mut(JointId::WristRight) = at(0.2, 0.85);
        SensorEvent::Skeleton(Box::new(f))
    }

    #[test]
    fn the_camera_floor_reaches_every_tracker_even_those_made_after_it() {
        let mut people = People::new(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            vec![ImuSet::new(forearm_imu())],
        );
        assert_eq!(people.floor(), None);
        let pitch = 10f32.to_radians();
        let floor = FloorPlane {
            timestamp: 0.0,
            plane: [0.0, pitch.cos(), -pitch.sin(), 1.1],
        };
        people.process(&SensorEvent::Floor(floor));
        // A plane of zeros (a camera that lost the floor) keeps the one found.
        people.process(&SensorEvent::Floor(FloorPlane {
            timestamp: 0.1,
            plane: [0.0; 4],
        }));
        assert_eq!(people.floor(), Some(floor));
        let up = Vec3::new(0.0, pitch.cos(), -pitch.sin());
        // Two bodies appear after the floor came: each tracker (the wearer's, made with the
        // people, and a bystander's, made when seen) measures its feet against it.
        people.process(&body(0.2, 4, -0.5, 2.5, 0.0));
        people.process(&body(0.2, 5, 0.5, 2.5, 0.0));
        let ups: Vec<Vec3> = people
            .bodies()
            .map(|(_, t)| t.standing_feet().floor_up())
            .collect();
        assert_eq!(ups.len(), 2);
        assert!(ups.iter().all(|u| u.angle_between(up) < 1e-5), "{ups:?}");
    }

    /// One IMU on the left forearm, device `device_id`.
    fn forearm_imu_numbered(device_id: u32) -> Vec<ImuPlacement> {
        vec![ImuPlacement {
            device_id,
            side: Side::Left,
            segment: Segment::Forearm,
        }]
    }

    fn forearm_imu() -> Vec<ImuPlacement> {
        forearm_imu_numbered(1)
    }

    fn swing(t: f64) -> f32 {
        (1.2 * (t * 1.3).sin() * (t * 0.37).sin().max(0.0)) as f32
    }

    fn imu(t: f64, device_id: u32, angle: impl Fn(f64) -> f32) -> SensorEvent {
        let rate = (angle(t + 0.005) - angle(t - 0.005)) / 0.01;
        SensorEvent::Imu(ImuSample {
            timestamp: t,
            device_id,
            accel: Vec3::new(0.0, 0.0, 9.81),
            gyro: Vec3::new(rate, 0.0, 0.0),
            temperature_c: None,
        })
    }

    /// Plays `seconds` of a scene: IMU samples at 100 Hz, and at 30 Hz the frames `frames(t)`
    /// gives.
    fn play(
        people: &mut People,
        from: f64,
        seconds: f64,
        frames: impl Fn(f64) -> Vec<SensorEvent>,
    ) {
        let start = (from * 300.0).round() as i64;
        for tick in start..start + (seconds * 300.0) as i64 {
            let t = tick as f64 / 300.0;
            if tick % 3 == 0 {
                people.process(&imu(t, 1, swing));
            }
            if tick % 10 == 0 {
                for event in frames(t) {
                    people.process(&event);
                }
            }
        }
    }

    fn people() -> People {
        People::single(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            &forearm_imu(),
        )
    }

    #[test]
    fn a_reidentified_wearer_keeps_the_imus_and_their_tracker() {
        let mut p = people();
        play(&mut p, 0.0, 5.0, |t| vec![body(t, 1, 0.0, 2.0, swing(t))]);
        assert_eq!(p.wearer(0), Some(1));
        p.take_changes();
        play(&mut p, 5.0, 1.0, |t| vec![body(t, 2, 0.01, 2.0, swing(t))]);
        assert_eq!(p.wearer(0), Some(2));
        let changes = p.take_changes();
        assert_eq!(
            changes,
            vec![
                PeopleChange::Appeared { body_id: 2 },
                PeopleChange::Lost { body_id: 1 },
                PeopleChange::Reidentified { from: 1, to: 2 },
                PeopleChange::Bound {
                    set: 0,
                    body_id: 2,
                    from: Some(1)
                },
            ]
        );
        assert!(p.tracker(1).is_none());
        assert_eq!(p.bodies().count(), 1);
        assert_eq!(
            p.tracker(2).map(|t| t.method()),
            Some(FusionMethod::Limbfuse)
        );
    }

    #[test]
    fn a_new_id_far_from_the_wearer_is_somebody_else() {
        let mut p = people();
        play(&mut p, 0.0, 2.0, |t| vec![body(t, 1, 0.0, 2.0, 0.0)]);
        play(&mut p, 2.0, 0.3, |t| vec![body(t, 2, 1.5, 3.0, 0.0)]);
        // Not where the wearer was: the wearer is merely out of sight, not re-identified.
        assert_eq!(p.wearer(0), Some(1));
        p.take_changes();
        // Once the wearer is lost, the set waits for them: a stranger 1.8 m from where they
        // stood, without motion to show they wear the IMUs, is not taken for them, nor for
        // the player.
        play(&mut p, 2.3, 0.5, |t| vec![body(t, 2, 1.5, 3.0, 0.0)]);
        assert_eq!(p.take_changes(), vec![PeopleChange::Lost { body_id: 1 }]);
        assert_eq!((p.wearer(0), p.player()), (None, None));
    }

    #[test]
    fn a_lost_wearers_imus_go_to_whoever_moves_with_them() {
        let mut p = people();
        play(&mut p, 0.0, 2.0, |t| vec![body(t, 1, 0.0, 2.0, swing(t))]);
        // The wearer leaves; somebody far away puts the IMUs on and moves with them.
        play(&mut p, 2.0, 12.0, |t| {
            vec![body(t, 2, 1.5, 3.0, swing(t - 0.1))]
        });
        assert_eq!(p.wearer(0), Some(2));
        assert!(p.take_changes().contains(&PeopleChange::Bound {
            set: 0,
            body_id: 2,
            from: None
        }));
    }

    #[test]
    fn a_lost_wearers_imus_wait_for_them_not_for_whoever_stood_beside_them() {
        let mut p = people();
        play(&mut p, 0.0, 1.0, |t| vec![body(t, 1, 0.0, 2.0, 0.0)]);
        play(&mut p, 1.0, 2.0, |t| {
            vec![body(t, 1, 0.0, 2.0, 0.0), body(t, 5, 1.2, 2.5, 0.0)]
        });
        // The wearer is out of view for a second; the bystander stays.
        play(&mut p, 3.0, 1.0, |t| vec![body(t, 5, 1.2, 2.5, 0.0)]);
        assert!(
            p.take_changes()
                .contains(&PeopleChange::Lost { body_id: 1 })
        );
        assert_eq!(p.wearer(0), None, "the bystander is somebody else");
        // The wearer is re-found under a new id.
        play(&mut p, 4.0, 0.5, |t| {
            vec![body(t, 5, 1.2, 2.5, 0.0), body(t, 6, 0.05, 2.0, 0.0)]
        });
        assert_eq!(p.wearer(0), Some(6));
    }

    #[test]
    fn a_passer_by_never_takes_the_imus() {
        let mut p = people();
        let passer = |t: f64| (0.8 * (t * 3.1).sin()) as f32;
        play(&mut p, 0.0, 3.0, |t| vec![body(t, 1, 0.0, 2.0, swing(t))]);
        play(&mut p, 3.0, 10.0, |t| {
            vec![
                body(t, 1, 0.0, 2.0, swing(t)),
                body(t, 5, -1.5 + 0.3 * (t - 3.0) as f32, 1.6, passer(t)),
            ]
        });
        assert_eq!(p.wearer(0), Some(1));
        assert!(p.motion_match(0, 1).is_some_and(|r| r > 0.8));
        assert!(p.motion_match(0, 5).is_some_and(|r| r < 0.4));
        assert_eq!(
            p.tracker(5).map(|t| t.method()),
            Some(FusionMethod::KinectCorrected)
        );
        play(&mut p, 13.0, 1.0, |t| vec![body(t, 1, 0.0, 2.0, swing(t))]);
        assert!(
            p.take_changes()
                .contains(&PeopleChange::Lost { body_id: 5 })
        );
        assert_eq!(p.wearer(0), Some(1));
    }

    #[test]
    fn the_body_that_moves_with_the_imus_takes_them_from_a_wrong_first_guess() {
        let mut p = people();
        // Body 3 is nearer, so the rule picks it first; body 4 wears the IMUs.
        play(&mut p, 0.0, 12.0, |t| {
            vec![
                body(t, 3, 0.8, 1.5, 0.3),
                body(t, 4, -0.5, 2.5, swing(t - 0.1)),
            ]
        });
        assert_eq!(p.wearer(0), Some(4));
        let changes = p.take_changes();
        assert!(changes.contains(&PeopleChange::Bound {
            set: 0,
            body_id: 3,
            from: None
        }));
        assert!(changes.contains(&PeopleChange::Bound {
            set: 0,
            body_id: 4,
            from: Some(3)
        }));
        assert_eq!(
            p.tracker(3).map(|t| t.method()),
            Some(FusionMethod::KinectCorrected)
        );
    }

    #[test]
    fn two_players_guessed_the_wrong_way_round_swap_on_the_motion() {
        let other = |t: f64| (0.9 * (t * 2.1 + 1.0).sin() * (t * 0.29 + 0.5).sin().max(0.0)) as f32;
        let nine = forearm_imu_numbered(9);
        let sets = vec![ImuSet::new(forearm_imu()), ImuSet::new(nine)];
        let mut p = People::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), sets);
        // Body 3 is nearer and moves with device 9; body 4 moves with device 1.
        for tick in 0..(14.0 * 300.0) as i64 {
            let t = tick as f64 / 300.0;
            if tick % 3 == 0 {
                p.process(&imu(t, 1, swing));
                p.process(&imu(t, 9, other));
            }
            if tick % 10 == 0 {
                p.process(&body(t, 3, 0.6, 1.5, other(t - 0.1)));
                p.process(&body(t, 4, -0.5, 2.5, swing(t - 0.1)));
            }
        }
        assert_eq!((p.wearer(0), p.wearer(1)), (Some(4), Some(3)));
        let changes = p.take_changes();
        assert!(changes.contains(&PeopleChange::Bound {
            set: 0,
            body_id: 3,
            from: None
        }));
        assert!(changes.contains(&PeopleChange::Bound {
            set: 0,
            body_id: 4,
            from: Some(3)
        }));
        assert!(changes.contains(&PeopleChange::Bound {
            set: 1,
            body_id: 3,
            from: Some(4)
        }));
    }

    #[test]
    fn two_sets_go_to_the_people_their_rules_name() {
        let mut sets = vec![
            ImuSet::new(forearm_imu()).worn_by(WearerRule::Rightmost),
            ImuSet::new(forearm_imu_numbered(9)).worn_by(WearerRule::Leftmost),
        ];
        let mut p = People::new(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            sets.clone(),
        );
        play(&mut p, 0.0, 1.0, |t| {
            vec![body(t, 1, -0.4, 2.0, 0.0), body(t, 2, 0.4, 2.0, 0.0)]
        });
        assert_eq!((p.wearer(0), p.wearer(1)), (Some(2), Some(1)));
        assert_eq!(p.player(), Some(2));

        sets[0].wearer = WearerRule::Body(1);
        sets[1].wearer = WearerRule::Auto;
        let mut p = People::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), sets);
        play(&mut p, 0.0, 1.0, |t| {
            vec![body(t, 1, -0.4, 2.0, 0.0), body(t, 2, 0.4, 2.0, 0.0)]
        });
        assert_eq!((p.wearer(0), p.wearer(1)), (Some(1), Some(2)));
    }

    #[test]
    fn places_wait_for_both_players_whoever_walks_in_first() {
        let nine = forearm_imu_numbered(9);
        let sets = vec![
            ImuSet::new(forearm_imu()).worn_by(WearerRule::Leftmost),
            ImuSet::new(nine).worn_by(WearerRule::Rightmost),
        ];
        let mut p = People::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), sets);
        // The player on the right comes in alone: nobody is bound yet.
        play(&mut p, 0.0, 1.0, |t| vec![body(t, 2, 0.4, 2.0, 0.0)]);
        assert_eq!((p.wearer(0), p.wearer(1)), (None, None));
        play(&mut p, 1.0, 0.5, |t| {
            vec![body(t, 2, 0.4, 2.0, 0.0), body(t, 1, -0.4, 2.0, 0.0)]
        });
        assert_eq!((p.wearer(0), p.wearer(1)), (Some(1), Some(2)));
    }

    #[test]
    fn a_named_body_goes_before_auto_whatever_the_order_of_the_sets() {
        let nine = forearm_imu_numbered(9);
        let sets = vec![
            ImuSet::new(forearm_imu()),
            ImuSet::new(nine).worn_by(WearerRule::Body(1)),
        ];
        let mut p = People::new(FusionMethod::Limbfuse, &LimbFuseConfig::default(), sets);
        play(&mut p, 0.0, 0.5, |t| {
            vec![body(t, 1, -0.4, 2.0, 0.0), body(t, 2, 0.4, 2.0, 0.0)]
        });
        assert_eq!((p.wearer(0), p.wearer(1)), (Some(2), Some(1)));
    }

    #[test]
    fn auto_picks_the_nearest_of_people_appearing_together() {
        let mut p = people();
        // The far one's frame comes first in the instant.
        play(&mut p, 0.0, 0.5, |t| {
            vec![body(t, 7, 0.5, 3.5, 0.0), body(t, 8, -0.3, 2.0, 0.0)]
        });
        assert_eq!(p.wearer(0), Some(8));
        assert_eq!(
            p.tracker(7).map(|t| t.method()),
            Some(FusionMethod::KinectCorrected)
        );
    }

    #[test]
    fn a_body_without_joints_is_nobody_to_bind_or_play() {
        let mut p = People::new(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            Vec::new(),
        );
        for i in 0..10 {
            let t = f64::from(i) / 30.0;
            p.process(&SensorEvent::Skeleton(Box::new(SkeletonFrame::empty(t, 3))));
            p.process(&body(t, 4, 0.0, 3.0, 0.0));
        }
        assert_eq!(p.player(), Some(4));
    }

    #[test]
    fn a_clock_outlier_does_not_freeze_the_stream() {
        let mut p = people();
        play(&mut p, 0.0, 1.0, |t| vec![body(t, 1, 0.0, 2.0, 0.0)]);
        p.process(&body(1e9, 5, 0.0, 2.0, 0.0));
        play(&mut p, 1.0, 2.0, |t| vec![body(t, 1, 0.0, 2.0, 0.0)]);
        // Time went on from the normal frames: the outlier's body is gone, the wearer kept.
        assert!(p.last_seen(5).is_none());
        assert_eq!(p.wearer(0), Some(1));
        assert!(p.last_seen(1).is_some_and(|t| t > 2.9));
    }

    #[test]
    fn a_stream_inventing_ids_is_capped() {
        let mut p = people();
        for id in 0..40 {
            p.process(&body(0.0, id, 0.1 * id as f32, 2.0, 0.0));
        }
        assert_eq!(p.bodies().count(), MAX_BODIES);
        assert_eq!(p.ignored_frames(), 40 - MAX_BODIES as u64);
        let dup = People::new(
            FusionMethod::Limbfuse,
            &LimbFuseConfig::default(),
            vec![ImuSet::new(forearm_imu()), ImuSet::new(forearm_imu())],
        );
        assert_eq!(dup.duplicate_devices(), &[1]);
    }

    #[test]
    fn a_quiet_stream_loses_its_bodies_when_time_is_advanced() {
        let mut p = people();
        for i in 0..30 {
            p.process(&body(f64::from(i) / 30.0, 1, 0.0, 2.0, 0.0));
        }
        p.take_changes();
        // No event at all, not even IMU samples: only the app's clock says time passes.
        p.advance_to(1.2);
        assert!(p.take_changes().is_empty(), "0.23 s is no loss");
        p.advance_to(1.6);
        assert_eq!(p.take_changes(), vec![PeopleChange::Lost { body_id: 1 }]);
        assert_eq!((p.wearer(0), p.bodies().count()), (None, 0));
        // Time going back is ignored.
        p.advance_to(0.5);
        assert!(p.take_changes().is_empty());
    }

    #[test]
    fn a_lost_wearer_keeps_the_calibration_for_whoever_comes_back() {
        let mut p = people();
        play(&mut p, 0.0, 2.0, |t| vec![body(t, 1, 0.0, 2.0, 0.0)]);
        play(&mut p, 2.0, 2.0, |_| Vec::new());
        // The camera is quiet; time passes on the IMUs, and the app says so.
        p.advance_to(4.0);
        assert_eq!(p.wearer(0), None);
        assert_eq!(p.bodies().count(), 0);
        assert!(p.set_tracker(0).is_some());
        play(&mut p, 4.0, 0.5, |t| vec![body(t, 8, 1.0, 2.5, 0.0)]);
        assert_eq!(p.wearer(0), Some(8));
        assert_eq!(p.player(), Some(8));
    }

    #[test]
    fn samples_of_devices_in_no_set_are_counted() {
        let mut p = people();
        p.process(&imu(0.0, 42, swing));
        p.process(&imu(0.01, 1, swing));
        assert_eq!(p.unknown_device_samples(), 1);
    }
}
