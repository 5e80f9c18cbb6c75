//! Resets on demand, and a calibration kept across restarts (ours, after SlimeVR's resets).
//!
//! - **Resets** ([`Reset`], [`LimbTracker::reset`]): a full reset calibrates again from the next
//!   still pose; a yaw reset fits each IMU's heading from Kinect anew; a mounting reset finds
//!   each IMU's mounting again from the next movement ([`crate::mounting`]).
//! - **Saved calibration** ([`SavedCalibration`], [`LimbTracker::saved_calibration`],
//!   [`LimbTracker::restore`]): the bone lengths and each IMU's mounting (sensor frame to
//!   segment), so that a restart needs no calibration pose, and where the arm was. A 6-axis IMU's
//!   earth frame starts anew with its filter, so its heading cannot be kept: where the camera
//!   sees the arm still where it was saved ([`SavedCalibration::STILL_THERE_M`]), the fusion
//!   carries on from the saved pose (the heading that puts each segment where it was, the saved
//!   shoulder); elsewhere each IMU's heading is fitted from Kinect's first views of its bone off
//!   the vertical (a second and a half), the arm following Kinect meanwhile. The feet as the user
//!   stood ([`crate::feet::SavedStance`], [`SavedCalibration::feet`]) are kept too, so the feet's
//!   rest is not measured again from whatever stance the user restarts in.
//! - **When a saved calibration no longer fits**: over the first
//!   [`SavedCalibration::CHECK_FRAMES`] reliable, fully tracked frames of an arm, the camera's
//!   bone lengths are compared with the saved ones; a bone off by more than
//!   [`SavedCalibration::MAX_LENGTH_CHANGE`] of its length (and at least
//!   [`SavedCalibration::MIN_LENGTH_CHANGE_M`]) means someone else, or a moved camera: the arm's
//!   saved calibration is dropped and it calibrates from its next still pose
//!   ([`SavedCalibrationCheck::Rejected`]); the saved feet go with it.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::calibration::{ArmCalibration, ArmCalibrator};
use super::kinect_only::KinectArm;
use super::limbfuse::LimbfuseArm;
use super::{ArmBackEnd, BackEnd, FusionMethod, LimbTracker, segment_index};
use crate::event::Segment;
use crate::feet::SavedStance;
use crate::skeleton::{Side, SkeletonFrame};

/// What a reset starts over ([`LimbTracker::reset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Reset {
    /// Everything: each arm calibrates again from its next still pose (bone lengths, headings,
    /// mountings), following Kinect until then.
    Full,
    /// Each IMU's heading, fitted from Kinect anew over its next views of the bone off the
    /// vertical (half a second and more; the arm follows Kinect meanwhile), after a sensor's
    /// filter drifted or was knocked. The mountings are kept. Limbfuse method only.
    Yaw,
    /// Each IMU's mounting, found anew from the next movement (one arm raise), the arm following
    /// Kinect meanwhile: after a strap slipped or a sensor was put back another way round.
    /// Limbfuse method only.
    Mounting,
}

/// One IMU's saved mounting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SavedImu {
    /// The device.
    pub device_id: u32,
    /// The segment it is worn on.
    pub segment: Segment,
    /// Sensor frame to segment frame ([`crate::fusion::imu_channel::ImuAlignment::sensor_to_segment`]).
    pub sensor_to_segment: Quat,
    /// The segment's orientation (segment frame to camera space) when saved: where the arm
    /// was, to carry on from if it is still there at the restart.
    #[serde(default)]
    pub segment_to_camera: Option<Quat>,
}

/// One arm's saved calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedArm {
    /// Which arm.
    pub side: Side,
    /// Shoulder to elbow, m.
    pub upper_arm_m: f32,
    /// Elbow to wrist, m.
    pub forearm_m: f32,
    /// Wrist to Kinect's hand joint, m.
    pub hand_m: f32,
    /// The shoulder (camera space) when saved, from the fused pose.
    #[serde(default)]
    pub shoulder: Option<Vec3>,
    /// Its IMUs' mountings.
    pub imus: Vec<SavedImu>,
}

/// What a tracker keeps across a restart: see the module docs. `limbfuse_io::calibration`
/// writes and reads it as RON.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SavedCalibration {
    /// Each calibrated arm.
    pub arms: Vec<SavedArm>,
    /// Each foot as the user stood at calibration, left then right, where it was measured
    /// ([`crate::feet::StandingFeet::saved`]).
    #[serde(default, skip_serializing_if = "no_feet")]
    pub feet: [Option<SavedStance>; 2],
}

fn no_feet(feet: &[Option<SavedStance>; 2]) -> bool {
    feet.iter().all(Option::is_none)
}

impl SavedCalibration {
    /// Frames over which a restored arm's bone lengths are checked against the camera's.
    pub const CHECK_FRAMES: u32 = 30;
    /// A bone whose length the camera sees this fraction away from the saved one does not fit.
    pub const MAX_LENGTH_CHANGE: f32 = 0.2;
    /// … and at least this far, m (Kinect's lengths wander by a few centimetres).
    pub const MIN_LENGTH_CHANGE_M: f32 = 0.05;
    /// A restored arm whose shoulder the camera sees within this of the saved one, m, and each
    /// bone within [`SavedCalibration::STILL_THERE_DEG`] of the saved segment, is where it was
    /// saved: the fusion carries on from the saved pose (shoulder and headings) at once, rather
    /// than fitting the headings from the camera.
    pub const STILL_THERE_M: f32 = 0.05;
    /// See [`SavedCalibration::STILL_THERE_M`], degrees.
    pub const STILL_THERE_DEG: f32 = 15.0;
}

/// How a restored arm's saved calibration fared ([`LimbTracker::saved_calibration_check`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum SavedCalibrationCheck {
    /// Restored; the camera's bone lengths are being compared with the saved ones.
    Checking,
    /// The camera agrees: kept.
    Kept,
    /// The camera saw a bone of another length: dropped, the arm calibrates anew.
    Rejected {
        /// The bone.
        segment: Segment,
        /// Its saved length, m.
        saved_m: f32,
        /// Its length as the camera saw it over the check, m.
        seen_m: f32,
    },
}

/// Why a saved calibration was not restored.
#[derive(Debug, Clone, PartialEq)]
pub enum RestoreError {
    /// Only the limbfuse method finds headings from the camera after a restart; the paper's
    /// methods need the calibration pose.
    Method(FusionMethod),
    /// A saved IMU that the tracker's placements do not have where it was saved.
    UnknownImu(SavedImu),
    /// A tracked arm's IMU that the saved calibration has no mounting for.
    MissingImu {
        /// The arm.
        side: Side,
        /// The IMU's device.
        device_id: u32,
    },
    /// A length that is not a positive number of metres.
    BadLength {
        /// The arm.
        side: Side,
    },
    /// A mounting that is not a unit quaternion.
    BadMounting(SavedImu),
    /// A foot's stance that no camera could have measured ([`SavedStance::is_valid`]).
    BadStance {
        /// The foot's side.
        side: Side,
    },
    /// [`crate::people::People::restore`] was given a set it does not have.
    NoSuchSet(usize),
}

impl std::fmt::Display for RestoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RestoreError::Method(m) => write!(
                f,
                "a saved calibration is restored under the limbfuse method only, not {}",
                m.name()
            ),
            RestoreError::UnknownImu(imu) => write!(
                f,
                "IMU {} on the {:?} is saved but not placed there now",
                imu.device_id, imu.segment
            ),
            RestoreError::MissingImu { side, device_id } => write!(
                f,
                "IMU {device_id} on the {side:?} arm has no saved mounting"
            ),
            RestoreError::BadLength { side } => {
                write!(
                    f,
                    "the {side:?} arm's saved lengths are not positive lengths"
                )
            }
            RestoreError::BadMounting(imu) => write!(
                f,
                "IMU {}'s saved mounting is not a unit quaternion",
                imu.device_id
            ),
            RestoreError::BadStance { side } => write!(
                f,
                "the {side:?} foot's saved stance is not finite or its toes not of unit length"
            ),
            RestoreError::NoSuchSet(set) => write!(f, "there is no IMU set {set}"),
        }
    }
}

impl std::error::Error for RestoreError {}

/// A restored arm, until the first frame that shows it, then while its lengths are checked.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Restoring {
    pub saved: SavedArm,
    /// Set once the first frame that showed the arm made its calibration.
    pub applied: bool,
    pub seen: [f32; 2],
    pub frames: u32,
    pub check: SavedCalibrationCheck,
}

impl LimbTracker {
    /// Starts over what `reset` names ([`Reset`]). A yaw or mounting reset under a method other
    /// than limbfuse, or of an arm not calibrated yet, does nothing.
    pub fn reset(&mut self, reset: Reset) {
        let limbfuse = self.stages.back_end == BackEnd::Limbfuse;
        match reset {
            Reset::Full => {
                for side in [Side::Left, Side::Right] {
                    self.forget_arm(side);
                }
                // The next still pose may be someone else's stance.
                self.feet.forget();
            }
            Reset::Yaw if limbfuse => {
                for arm in &self.arms {
                    let Some(cal) = arm.calibration else {
                        continue;
                    };
                    for &index in arm.channels.iter().flatten() {
                        let channel = &mut self.imus[index];
                        match channel.alignment {
                            Some(a) if !channel.finding_mounting() => {
                                channel.fit_heading(cal.outward, a.sensor_to_segment);
                            }
                            _ => {}
                        }
                    }
                }
            }
            Reset::Mounting if limbfuse => {
                for arm in &self.arms {
                    let Some(cal) = arm.calibration else {
                        continue;
                    };
                    for &index in arm.channels.iter().flatten() {
                        self.imus[index].find_mounting(cal.outward, None);
                    }
                }
            }
            Reset::Yaw | Reset::Mounting => {}
        }
    }

    /// The arm `side` as before its calibration: its calibrator, back end and IMU alignments
    /// start over; it follows Kinect until its next still pose.
    fn forget_arm(&mut self, side: Side) {
        let config = self.config;
        let arm = &mut self.arms[side as usize];
        arm.calibration = None;
        arm.calibrator = ArmCalibrator::new(side);
        arm.restoring = None;
        arm.back_end = match arm.back_end {
            ArmBackEnd::KinectOnly => ArmBackEnd::KinectOnly,
            ArmBackEnd::ImuOnly(_) => ArmBackEnd::ImuOnly(None),
            ArmBackEnd::Kalkbrenner(_) => ArmBackEnd::Kalkbrenner(None),
            ArmBackEnd::Limbfuse(_) => ArmBackEnd::Limbfuse(LimbfuseArm::new(&config)),
        };
        for &index in arm.channels.iter().flatten() {
            let channel = &mut self.imus[index];
            channel.set_alignment(None);
            channel.mounting = None;
            channel.pending_heading = None;
            channel.resumed = false;
        }
        self.calibrated = self.arms.iter().any(|a| a.calibration.is_some());
    }

    /// What this tracker would keep across a restart: each calibrated arm's bone lengths (as
    /// the method uses them now) and its IMUs' mountings. An arm whose IMU is still finding its
    /// mounting, or is not aligned, is left out.
    pub fn saved_calibration(&self) -> SavedCalibration {
        let mut arms = Vec::new();
        for arm in &self.arms {
            let Some(cal) = arm.calibration else {
                continue;
            };
            let (upper_arm_m, forearm_m) = match &arm.back_end {
                ArmBackEnd::Limbfuse(limbfuse) => limbfuse.bone_lengths(&cal),
                _ => (cal.upper_arm_m, cal.forearm_m),
            };
            let mut imus = Vec::new();
            let mut complete = true;
            for &index in arm.channels.iter().flatten() {
                let channel = &self.imus[index];
                match channel.alignment {
                    Some(a) if !channel.finding_mounting() => imus.push(SavedImu {
                        device_id: channel.placement.device_id,
                        segment: channel.placement.segment,
                        sensor_to_segment: a.sensor_to_segment,
                        segment_to_camera: channel.segment_orientation(),
                    }),
                    _ => complete = false,
                }
            }
            if complete {
                arms.push(SavedArm {
                    side: arm.side,
                    upper_arm_m,
                    forearm_m,
                    hand_m: cal.hand_m,
                    shoulder: arm
                        .pose
                        .filter(|p| p.source == super::PoseSource::Fused)
                        .map(|p| p.shoulder),
                    imus,
                });
            }
        }
        SavedCalibration {
            arms,
            feet: [Side::Left, Side::Right].map(|side| self.feet.saved(side)),
        }
    }

    /// Restores a saved calibration at start, in place of the calibration pose: see the module
    /// docs. Each saved arm is applied at the first frame that shows it. Nothing is restored
    /// when an error is returned.
    pub fn restore(&mut self, saved: &SavedCalibration) -> Result<(), RestoreError> {
        if self.stages.back_end != BackEnd::Limbfuse {
            return Err(RestoreError::Method(self.method));
        }
        for arm in &saved.arms {
            let length_ok = |m: f32| m > 0.0 && m < 2.0;
            if !(length_ok(arm.upper_arm_m) && length_ok(arm.forearm_m) && length_ok(arm.hand_m)) {
                return Err(RestoreError::BadLength { side: arm.side });
            }
            let state = &self.arms[arm.side as usize];
            for imu in &arm.imus {
                if !(imu.sensor_to_segment.is_finite()
                    && (imu.sensor_to_segment.length() - 1.0).abs() < 1e-3)
                {
                    return Err(RestoreError::BadMounting(*imu));
                }
                let placed = state.channels[segment_index(imu.segment)]
                    .is_some_and(|i| self.imus[i].placement.device_id == imu.device_id);
                if !placed {
                    return Err(RestoreError::UnknownImu(*imu));
                }
            }
            for &index in state.channels.iter().flatten() {
                let device_id = self.imus[index].placement.device_id;
                if !arm.imus.iter().any(|imu| imu.device_id == device_id) {
                    return Err(RestoreError::MissingImu {
                        side: arm.side,
                        device_id,
                    });
                }
            }
        }
        for (side, stance) in [Side::Left, Side::Right].into_iter().zip(saved.feet) {
            if stance.is_some_and(|s| !s.is_valid()) {
                return Err(RestoreError::BadStance { side });
            }
        }
        for (side, stance) in [Side::Left, Side::Right].into_iter().zip(saved.feet) {
            if let Some(stance) = stance {
                self.feet.restore(side, stance);
            }
        }
        for arm in &saved.arms {
            self.forget_arm(arm.side);
            self.arms[arm.side as usize].restoring = Some(Restoring {
                saved: arm.clone(),
                applied: false,
                seen: [0.0; 2],
                frames: 0,
                check: SavedCalibrationCheck::Checking,
            });
        }
        Ok(())
    }

    /// How the arm's restored calibration fared, where one was restored.
    pub fn saved_calibration_check(&self, side: Side) -> Option<SavedCalibrationCheck> {
        self.arms[side as usize].restoring.as_ref().map(|r| r.check)
    }

    /// At each frame, before calibration: applies a restored arm's saved calibration at the
    /// first frame that shows the arm (`seen`), then checks its lengths over the next reliable
    /// frames; drops it if they do not fit.
    pub(super) fn follow_restored(
        &mut self,
        side: Side,
        frame: &SkeletonFrame,
        seen: Option<&KinectArm>,
    ) {
        let reliable = self.decision.is_reliable();
        let arm = &mut self.arms[side as usize];
        let Some(restoring) = arm.restoring.as_mut() else {
            return;
        };
        let Some(k) = seen else {
            return;
        };
        if !restoring.applied {
            restoring.applied = true;
            let saved = restoring.saved.clone();
            let cal = ArmCalibration {
                shoulder: k.shoulder,
                upper_arm_m: saved.upper_arm_m,
                forearm_m: saved.forearm_m,
                hand_m: saved.hand_m,
                upper_arm_direction: (k.elbow - k.shoulder).normalize_or(Vec3::NEG_Y),
                forearm_direction: (k.wrist - k.elbow).normalize_or(Vec3::NEG_Y),
                outward: super::calibration::outward_direction(frame, side),
                still_until_s: frame.timestamp,
            };
            arm.calibration = Some(cal);
            let still_there = still_there(&saved, k);
            let seen_at = frame.timestamp - self.latency.as_ref().map_or(0.0, |l| l.estimate_s());
            if let ArmBackEnd::Limbfuse(limbfuse) = &mut arm.back_end {
                limbfuse.seed_lengths(saved.upper_arm_m, saved.forearm_m);
                if let (true, Some(shoulder)) = (still_there, saved.shoulder) {
                    limbfuse.seed_shoulder(seen_at, shoulder);
                }
            }
            for imu in &saved.imus {
                let Some(index) = arm.channels[segment_index(imu.segment)] else {
                    continue;
                };
                let channel = &mut self.imus[index];
                let carried_on = still_there
                    && imu
                        .segment_to_camera
                        .is_some_and(|s| channel.carry_on(s, imu.sensor_to_segment));
                if !carried_on {
                    channel.fit_heading(cal.outward, imu.sensor_to_segment);
                }
            }
            self.calibrated = true;
            return;
        }
        if restoring.check != SavedCalibrationCheck::Checking || !reliable || !k.all_tracked() {
            return;
        }
        restoring.seen[0] += k.shoulder.distance(k.elbow);
        restoring.seen[1] += k.elbow.distance(k.wrist);
        restoring.frames += 1;
        if restoring.frames < SavedCalibration::CHECK_FRAMES {
            return;
        }
        let n = restoring.frames as f32;
        let saved = [restoring.saved.upper_arm_m, restoring.saved.forearm_m];
        let misfit = [Segment::UpperArm, Segment::Forearm]
            .into_iter()
            .zip(saved)
            .zip(restoring.seen.map(|s| s / n))
            .find(|((_, saved_m), seen_m)| {
                (seen_m - saved_m).abs()
                    > (SavedCalibration::MAX_LENGTH_CHANGE * saved_m)
                        .max(SavedCalibration::MIN_LENGTH_CHANGE_M)
            });
        match misfit {
            None => restoring.check = SavedCalibrationCheck::Kept,
            Some(((segment, saved_m), seen_m)) => {
                let check = SavedCalibrationCheck::Rejected {
                    segment,
                    saved_m,
                    seen_m,
                };
                self.forget_arm(side);
                // Someone else's arm: their stance is theirs too, measured at the next still pose.
                self.feet.forget();
                let arm = &mut self.arms[side as usize];
                arm.restoring = Some(Restoring {
                    saved: SavedArm {
                        side,
                        upper_arm_m: saved[0],
                        forearm_m: saved[1],
                        hand_m: 0.0,
                        shoulder: None,
                        imus: Vec::new(),
                    },
                    applied: true,
                    seen: [0.0; 2],
                    frames: 0,
                    check,
                });
            }
        }
    }
}

/// Whether the camera sees the arm where it was saved (see [`SavedCalibration::STILL_THERE_M`]).
fn still_there(saved: &SavedArm, k: &KinectArm) -> bool {
    let Some(shoulder) = saved.shoulder else {
        return false;
    };
    let max_cos = SavedCalibration::STILL_THERE_DEG.to_radians().cos();
    let bone_there = |segment: Segment| {
        let (bone, _) = k.bone(segment);
        saved
            .imus
            .iter()
            .find(|imu| imu.segment == segment)
            .and_then(|imu| imu.segment_to_camera)
            .is_none_or(|s| bone.normalize_or_zero().dot(s * Vec3::X) >= max_cos)
    };
    k.shoulder.distance(shoulder) <= SavedCalibration::STILL_THERE_M
        && bone_there(Segment::UpperArm)
        && bone_there(Segment::Forearm)
}
