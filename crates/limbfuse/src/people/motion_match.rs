//! Which body wears an IMU set: the body whose bones turn when the IMUs turn.
//!
//! Over bins of [`BIN_S`], the IMU side of the comparison is how far each of the set's sensors
//! turned (∫|ω| dt) and the camera side is how far the bone carrying it turned (the angle between
//! the bone's direction at one bin boundary and the next). Each sensor's series is paired with
//! its own bone's, and the pairs are compared by their pooled correlation (each segment's mean
//! taken out on its own, so which arm moved counts, not only that an arm moved) over the last
//! [`WINDOW_BINS`] bins, at lags of 0 to [`MAX_LAG_BINS`] bins (the camera is late by up to a
//! quarter of a second), the best lag counting. The wearer's bones turn with the IMUs; anybody else's move independently of
//! them. Roll about the bone moves the IMUs and not the bone, which only lowers the wearer's
//! correlation a little.
//!
//! Without motion there is no evidence: [`score`] is `None` until the IMUs have
//! moved enough over the window ([`MIN_SWING_STD_RAD`]).

use std::collections::VecDeque;

use glam::{Quat, Vec3};

use crate::event::{ImuPlacement, Segment};
use crate::imu::{ImuSample, OrientationSample};
use crate::skeleton::{JointId, Side, SkeletonFrame};

/// Bin length, s: long enough that a moving bone turns well beyond the camera's jitter within a
/// bin (the jitter of a bone's direction does not grow with the bin, its turn does).
pub const BIN_S: f64 = 0.25;
/// Bins compared: the last 20 s.
pub const WINDOW_BINS: usize = 80;
/// The largest camera lag tried, bins (0.25 s).
pub const MAX_LAG_BINS: usize = 1;
/// Fewest bins both sides must share before a score is given (4 s).
const MIN_BINS: usize = 16;
/// The IMUs' turn per bin must vary by at least this much over the window (0.35 rad/s over a
/// bin: several times what gyro noise and bias make of a still arm) for the score to be
/// evidence.
pub const MIN_SWING_STD_RAD: f32 = 0.35 * BIN_S as f32;
/// Longest gap between one IMU's samples that still counts as continuous, s.
const MAX_SAMPLE_GAP_S: f64 = 0.05;

/// The bin an instant falls in.
fn bin_of(t: f64) -> i64 {
    (t / BIN_S).floor() as i64
}

/// A series of per-bin values, the newest last.
#[derive(Debug, Clone, Default)]
struct Series {
    /// The bin of the last value.
    last_bin: Option<i64>,
    values: VecDeque<f32>,
}

impl Series {
    /// Adds `value` to bin `bin`, opening the bins up to it (bins skipped get `None`-like NaN so
    /// they are left out of the comparison).
    fn add(&mut self, bin: i64, value: f32) {
        match self.last_bin {
            Some(last) if bin < last => {} // late sample: its bin has been compared already
            Some(last) if bin == last => {
                if let Some(v) = self.values.back_mut() {
                    *v = if v.is_nan() { value } else { *v + value };
                }
            }
            _ => {
                let gap = self
                    .last_bin
                    .map_or(1, |last| bin.saturating_sub(last).max(1));
                for _ in 1..gap.min(WINDOW_BINS as i64 + MAX_LAG_BINS as i64) {
                    self.values.push_back(f32::NAN);
                }
                self.values.push_back(value);
                self.last_bin = Some(bin);
                while self.values.len() > WINDOW_BINS + MAX_LAG_BINS {
                    self.values.pop_front();
                }
            }
        }
    }

    /// The value of bin `bin`, if known.
    fn at(&self, bin: i64) -> Option<f32> {
        let last = self.last_bin?;
        let back = usize::try_from(last.checked_sub(bin)?).ok()?;
        let index = self.values.len().checked_sub(1 + back)?;
        self.values.get(index).copied().filter(|v| v.is_finite())
    }
}

/// How far each IMU of a set turned, bin by bin.
#[derive(Debug, Clone)]
pub struct ImuSwing {
    placements: Vec<ImuPlacement>,
    last_sample: Vec<Option<f64>>,
    /// The last orientation of each device that sends orientations, not rates.
    last_orientation: Vec<Option<Quat>>,
    series: Vec<Series>,
}

impl ImuSwing {
    /// For the IMUs of `placements`.
    pub fn new(placements: &[ImuPlacement]) -> ImuSwing {
        ImuSwing {
            placements: placements.to_vec(),
            last_sample: vec![None; placements.len()],
            last_orientation: vec![None; placements.len()],
            series: vec![Series::default(); placements.len()],
        }
    }

    /// Takes one sample (of any device: others are ignored).
    pub fn update(&mut self, sample: &ImuSample) {
        self.add_turn(sample.device_id, sample.timestamp, |dt| {
            sample
                .gyro
                .is_finite()
                .then(|| sample.gyro.length() * dt as f32)
        });
    }

    /// Takes one orientation from a device that fuses its own (of any device: others are
    /// ignored): the turn since the device's last orientation, or its rotation rate where it
    /// sends one.
    pub fn update_orientation(&mut self, sample: &OrientationSample) {
        let Some(i) = self.index_of(sample.device_id) else {
            return;
        };
        let q = sample.orientation;
        let previous = if q.is_finite() {
            self.last_orientation[i].replace(q)
        } else {
            None
        };
        self.add_turn(sample.device_id, sample.timestamp, |dt| {
            match sample.rotation_rate {
                Some(rate) => rate.is_finite().then(|| rate.length() * dt as f32),
                None => previous
                    .map(|p| p.angle_between(q))
                    .filter(|a| a.is_finite()),
            }
        });
    }

    fn index_of(&self, device_id: u32) -> Option<usize> {
        self.placements
            .iter()
            .position(|p| p.device_id == device_id)
    }

    /// Adds what `turn` makes of the time since the device's last sample (its angle turned, rad)
    /// to the device's series.
    fn add_turn(&mut self, device_id: u32, timestamp: f64, turn: impl FnOnce(f64) -> Option<f32>) {
        let Some(i) = self.index_of(device_id) else {
            return;
        };
        // Only a newer sample moves the device on: an older one would count its span twice.
        let previous = self.last_sample[i];
        if previous.is_some_and(|p| timestamp <= p) {
            return;
        }
        self.last_sample[i] = Some(timestamp);
        let Some(dt) = previous
            .map(|p| timestamp - p)
            .filter(|dt| *dt <= MAX_SAMPLE_GAP_S)
        else {
            return;
        };
        if let Some(angle) = turn(dt) {
            self.series[i].add(bin_of(timestamp), angle);
        }
    }

    /// Whether any of the set's IMUs has sent a sample.
    pub fn has_samples(&self) -> bool {
        self.last_sample.iter().any(Option::is_some)
    }

    /// The bin of the newest sample.
    fn last_bin(&self) -> Option<i64> {
        self.series.iter().filter_map(|s| s.last_bin).max()
    }
}

/// How far a body's bones turned, bin by bin: one series per arm segment.
#[derive(Debug, Clone, Default)]
pub struct BoneTurn {
    /// Per segment (left upper arm, left forearm, right upper arm, right forearm): the bone's
    /// direction at the start of the current bin, and the series.
    segments: [SegmentTurn; 4],
}

#[derive(Debug, Clone, Default)]
struct SegmentTurn {
    bin: Option<i64>,
    at_bin_start: Option<Vec3>,
    series: Series,
}

fn segment_index(side: Side, segment: Segment) -> usize {
    side as usize * 2
        + match segment {
            Segment::UpperArm => 0,
            Segment::Forearm => 1,
        }
}

impl BoneTurn {
    /// Takes one skeleton frame of the body.
    pub fn update(&mut self, frame: &SkeletonFrame) {
        let bin = bin_of(frame.timestamp);
        for side in [Side::Left, Side::Right] {
            for segment in [Segment::UpperArm, Segment::Forearm] {
                let (from, to) = match segment {
                    Segment::UpperArm => (JointId::shoulder(side), JointId::elbow(side)),
                    Segment::Forearm => (JointId::elbow(side), JointId::wrist(side)),
                };
                let (a, b) = (frame.joint(from), frame.joint(to));
                let direction = (a.has_position() && b.has_position())
                    .then(|| (b.position - a.position).try_normalize())
                    .flatten();
                self.segments[segment_index(side, segment)].update(bin, direction);
            }
        }
    }
}

impl SegmentTurn {
    fn update(&mut self, bin: i64, direction: Option<Vec3>) {
        if self.bin.is_some_and(|b| bin > b) {
            // A bin closed: its turn is the angle from its first direction to the next bin's.
            if let (Some(start), Some(end), Some(b)) = (self.at_bin_start, direction, self.bin) {
                self.series.add(b, start.angle_between(end));
            }
            self.at_bin_start = None;
        }
        if self.bin.is_none_or(|b| bin > b) {
            self.bin = Some(bin);
        }
        if self.at_bin_start.is_none() {
            self.at_bin_start = direction;
        }
    }
}

/// The correlation of a body's bone turns with an IMU set's turns, at the best lag; `None` while
/// there is too little motion or too little overlap to tell.
pub fn score(imus: &ImuSwing, bones: &BoneTurn) -> Option<f32> {
    let last = imus.last_bin()?;
    let mut best: Option<f32> = None;
    for lag in 0..=MAX_LAG_BINS as i64 {
        // Pooled over the segments: each segment's own means taken out, then one correlation.
        let (mut n, mut segments, mut sgg, mut skk, mut sgk) =
            (0usize, 0usize, 0.0f32, 0.0f32, 0.0f32);
        for (p, swing) in imus.placements.iter().zip(&imus.series) {
            let turn = &bones.segments[segment_index(p.side, p.segment)].series;
            // Camera bin b is compared with IMU bin b − lag; the newest camera bin is complete one
            // bin behind the newest IMU bin.
            // Two passes over the window, means then sums: no buffer (this runs every bin for
            // every body and set).
            let pairs = || {
                (1..=WINDOW_BINS as i64).filter_map(|back| {
                    let bin = last.saturating_sub(back);
                    Some((swing.at(bin.saturating_sub(lag))?, turn.at(bin)?))
                })
            };
            let (count, sum_g, sum_k) = pairs()
                .fold((0usize, 0.0f32, 0.0f32), |(c, a, b), (g, k)| {
                    (c + 1, a + g, b + k)
                });
            if count == 0 {
                continue;
            }
            let (mg, mk) = (sum_g / count as f32, sum_k / count as f32);
            for (g, k) in pairs() {
                sgg += (g - mg) * (g - mg);
                skk += (k - mk) * (k - mk);
                sgk += (g - mg) * (k - mk);
            }
            n += count;
            segments += 1;
        }
        // The bins each segment that took part shares, on average.
        let bins = n / segments.max(1);
        if bins < MIN_BINS || (sgg / n as f32).sqrt() < MIN_SWING_STD_RAD || skk <= 0.0 {
            continue;
        }
        let r = sgk / (sgg * skk).sqrt();
        if r.is_finite() && best.is_none_or(|b| r > b) {
            best = Some(r);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    /// An arm swinging its forearm by `angle(t)` about the elbow, at 30 Hz, with IMU samples at
    /// 100 Hz on the forearm turning with it, optionally `lag_s` late on the camera.
    fn frames_and_samples(
        angle: impl Fn(f64) -> f32,
        camera_angle: impl Fn(f64) -> f32,
        seconds: f64,
    ) -> (Vec<SkeletonFrame>, Vec<ImuSample>) {
        let frame = |t: f64| {
            let mut f = SkeletonFrame::empty(t, 1);
            let a = camera_angle(t);
            *f.joint_mut(JointId::ShoulderLeft) = Joint::tracked(Vec3::new(-0.2, 1.4, 2.0));
            *f.joint_mut(JointId::ElbowLeft) = Joint::tracked(Vec3::new(-0.2, 1.1, 2.0));
            *f.joint_mut(JointId::WristLeft) = Joint::tracked(
                Vec3::new(-0.2, 1.1, 2.0) + 0.25 * Vec3::new(0.0, -a.cos(), -a.sin()),
            );
            f
        };
        let frames = (0..(seconds * 30.0) as usize)
            .map(|i| frame(i as f64 / 30.0))
            .collect();
        let samples = (0..(seconds * 100.0) as usize)
            .map(|i| {
                let t = i as f64 / 100.0;
                let rate = (angle(t + 0.005) - angle(t - 0.005)) / 0.01;
                ImuSample {
                    timestamp: t,
                    device_id: 1,
                    accel: Vec3::new(0.0, 0.0, 9.81),
                    gyro: Vec3::new(rate, 0.0, 0.0),
                    temperature_c: None,
                }
            })
            .collect();
        (frames, samples)
    }

    fn run(frames: &[SkeletonFrame], samples: &[ImuSample]) -> Option<f32> {
        let placements = [ImuPlacement {
            device_id: 1,
            side: Side::Left,
            segment: Segment::Forearm,
        }];
        let mut imus = ImuSwing::new(&placements);
        let mut bones = BoneTurn::default();
        let (mut i, mut j) = (0, 0);
        while i < frames.len() || j < samples.len() {
            if j >= samples.len()
                || (i < frames.len() && frames[i].timestamp <= samples[j].timestamp)
            {
                bones.update(&frames[i]);
                i += 1;
            } else {
                imus.update(&samples[j]);
                j += 1;
            }
        }
        score(&imus, &bones)
    }

    /// A bursty swing: still, then a few seconds of motion, irregularly.
    fn swing(t: f64) -> f32 {
        (1.2 * (t * 1.3).sin() * (t * 0.37).sin().max(0.0)) as f32
    }

    #[test]
    fn the_wearer_correlates_even_with_the_camera_late() {
        let (frames, samples) = frames_and_samples(swing, |t| swing(t - 0.15), 14.0);
        let r = run(&frames, &samples).expect("enough motion");
        assert!(r > 0.8, "wearer's correlation {r}");
    }

    #[test]
    fn somebody_moving_on_their_own_does_not_correlate() {
        let other = |t: f64| (0.9 * (t * 2.1 + 1.0).sin() * (t * 0.23 + 2.0).cos().max(0.0)) as f32;
        let (frames, samples) = frames_and_samples(swing, other, 14.0);
        let r = run(&frames, &samples).expect("enough motion");
        assert!(r < 0.4, "a stranger's correlation {r}");
    }

    #[test]
    fn still_imus_give_no_evidence() {
        let (frames, samples) = frames_and_samples(|_| 0.0, swing, 14.0);
        assert_eq!(run(&frames, &samples), None);
    }

    #[test]
    fn too_short_a_window_gives_no_evidence() {
        let (frames, samples) = frames_and_samples(swing, swing, 3.0);
        assert_eq!(run(&frames, &samples), None);
    }
}
