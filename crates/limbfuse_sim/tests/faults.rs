//! Faults injected into simulated sessions: what the fused pose does, and how fast it recovers.
//! `cargo test -p limbfuse_sim --test faults -- --nocapture` prints the table of docs/faults.md.

use limbfuse::fusion::{FusionMethod, LimbTracker, PoseSource};
use limbfuse::glam::Vec3;
use limbfuse::{LimbFuseConfig, SensorEvent, Side, TrackingState};
use limbfuse_sim::body::Facing;
use limbfuse_sim::{SimConfig, SimSession, simulate};

const START: f64 = 40.0;

struct Run {
    /// (time, left wrist error m, right wrist error m, left source, right source)
    frames: Vec<(f64, f64, f64, PoseSource, PoseSource)>,
}

fn run(session: &SimSession, keep: impl Fn(&SensorEvent) -> bool) -> Run {
    run_changed(session, |e| keep(e).then(|| e.clone()))
}

/// Runs the session with each event replaced by what `change` makes of it (`None`: dropped).
fn run_changed(session: &SimSession, change: impl Fn(&SensorEvent) -> Option<SensorEvent>) -> Run {
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    let mut frames = Vec::new();
    let mut truth = session.truth.iter();
    for event in &session.events {
        let is_frame = matches!(event, SensorEvent::Skeleton(_));
        let t = if is_frame { truth.next() } else { None };
        // A dropped frame is still an instant to score: the pose the user sees then.
        if let Some(event) = change(event) {
            tracker.process(&event);
        }
        let Some(t) = t else { continue };
        let (Some(l), Some(r)) = (tracker.arm(Side::Left), tracker.arm(Side::Right)) else {
            continue;
        };
        for p in [
            l.shoulder, l.elbow, l.wrist, l.hand, r.shoulder, r.elbow, r.wrist, r.hand,
        ] {
            assert!(p.is_finite(), "a non-finite pose at {}", t.timestamp);
        }
        let err = |p: limbfuse::glam::Vec3, q: limbfuse::glam::DVec3| p.as_dvec3().distance(q);
        frames.push((
            t.timestamp,
            err(l.wrist, t.arms[0].wrist),
            err(r.wrist, t.arms[1].wrist),
            l.source,
            r.source,
        ));
    }
    Run { frames }
}

impl Run {
    fn mean(&self, from: f64, to: f64, arm: usize) -> f64 {
        let v: Vec<f64> = self
            .frames
            .iter()
            .filter(|f| f.0 >= from && f.0 < to)
            .map(|f| if arm == 0 { f.1 } else { f.2 })
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }

    fn source_at(&self, t: f64, arm: usize) -> PoseSource {
        let f = self.frames.iter().find(|f| f.0 >= t).expect("a frame");
        if arm == 0 { f.3 } else { f.4 }
    }

    /// Seconds after `end` until the 2-s mean error is back within 20 % of its value before.
    fn recovery(&self, end: f64, arm: usize) -> f64 {
        let before = self.mean(START - 15.0, START, arm);
        let mut t = end;
        while t < end + 40.0 {
            if self.mean(t, t + 2.0, arm) <= 1.2 * before {
                return t - end;
            }
            t += 0.1;
        }
        f64::INFINITY
    }
}

fn session(config: SimConfig) -> SimSession {
    simulate(&config)
}

fn default_session() -> SimSession {
    session(SimConfig {
        seed: 61,
        ..SimConfig::default()
    })
}

fn row(name: &str, run: &Run, end: f64, arm: usize, behaviour: &str) -> (f64, f64, f64) {
    let before = run.mean(START - 15.0, START, arm);
    let during = run.mean(START, end, arm);
    let recovery = run.recovery(end, arm);
    println!(
        "| {name} | {behaviour} | {:.1} cm | {:.1} cm | {:.1} s |",
        before * 100.0,
        during * 100.0,
        recovery
    );
    (before, during, recovery)
}

#[test]
fn an_imu_unplugged_for_10_s_hands_its_arm_to_kinect_and_comes_back() {
    let s = default_session();
    let gone = |e: &SensorEvent| !matches!(e, SensorEvent::Imu(i) if i.device_id == 1 && (START..START + 10.0).contains(&i.timestamp));
    let r = run(&s, gone);
    // The forearm follows Kinect while its IMU is gone; the upper arm keeps its own.
    assert_eq!(
        r.source_at(START + 5.0, 0),
        PoseSource::Fused,
        "the left arm rests on its upper-arm IMU and Kinect"
    );
    assert_eq!(
        r.source_at(START + 5.0, 1),
        PoseSource::Fused,
        "the right arm keeps its IMUs"
    );
    let (before, during, recovery) = row(
        "left forearm IMU unplugged 10 s",
        &r,
        START + 10.0,
        0,
        "left arm on Kinect alone, right arm fused",
    );
    assert!(during < 0.08, "{during}");
    assert!(during > before, "without its IMU the arm is worse");
    assert!(recovery < 5.0, "{recovery}");
}

#[test]
fn kinect_missing_for_10_s_leaves_the_imus_in_charge() {
    let s = default_session();
    let r = run(
        &s,
        |e| !matches!(e, SensorEvent::Skeleton(f) if (START..START + 10.0).contains(&f.timestamp)),
    );
    // Frames are the clock of the error series: during the outage there are none to score, so
    // look at the source on the IMU samples' poses through the first frame after.
    let (_, during, recovery) = row(
        "Kinect frames missing 10 s",
        &r,
        START + 10.0,
        1,
        "IMU chain on the last shoulder, source `imu`",
    );
    assert!(during < 0.06, "{during}");
    // Back from the outage, the heading the gyroscopes drifted is pulled in with `heading_tau_s`.
    assert!(recovery < 5.0, "{recovery}");
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &s.placements,
    );
    for e in s.events.iter().filter(|e| e.timestamp() < START + 5.0) {
        if !matches!(e, SensorEvent::Skeleton(f) if f.timestamp >= START) {
            tracker.process(e);
        }
    }
    assert_eq!(
        tracker.arm(Side::Right).map(|a| a.source),
        Some(PoseSource::Imu)
    );
}

#[test]
fn both_lost_at_once_hold_and_recover() {
    let s = default_session();
    let r = run(&s, |e| match e {
        SensorEvent::Skeleton(f) => !(START..START + 10.0).contains(&f.timestamp),
        SensorEvent::Imu(i) => !(i.device_id == 1 && (START..START + 10.0).contains(&i.timestamp)),
        SensorEvent::Orientation(_) | SensorEvent::Floor(_) => {
            unreachable!("the simulator sends raw samples and no floor")
        }
    });
    let (_, during, recovery) = row(
        "Kinect and the left forearm IMU both lost 10 s",
        &r,
        START + 10.0,
        0,
        "left arm held, right arm on its IMUs",
    );
    assert!(during < 0.5, "{during}");
    assert!(recovery < 5.0, "{recovery}");
}

#[test]
fn turned_90_degrees_for_20_s() {
    let s = session(SimConfig {
        seed: 62,
        facing: Facing::Keyframes(vec![
            (START, 0.0),
            (START + 1.0, 90.0),
            (START + 20.0, 90.0),
            (START + 21.0, 0.0),
        ]),
        ..SimConfig::default()
    });
    let r = run(&s, |_| true);
    let (_, during, recovery) = row(
        "user turned 90° for 20 s",
        &r,
        START + 21.0,
        0,
        "far arm on its IMUs, Kinect gated off",
    );
    assert!(during < 0.12, "{during}");
    assert!(recovery < 5.0, "{recovery}");
}

#[test]
fn an_imu_at_half_its_rate() {
    let s = default_session();
    let mut n = 0u64;
    let keep = move |e: &SensorEvent| match e {
        SensorEvent::Imu(i) if i.device_id == 0 => {
            n += 1;
            n.is_multiple_of(2)
        }
        _ => true,
    };
    let cell = std::cell::RefCell::new(keep);
    let r = run(&s, |e| (cell.borrow_mut())(e));
    let full = run(&s, |_| true);
    let (_, during, _) = row(
        "left upper-arm IMU at half rate (whole session)",
        &r,
        START + 10.0,
        0,
        "fused as usual",
    );
    assert!(
        during < 1.2 * full.mean(START, START + 10.0, 0) + 0.002,
        "{during}"
    );
}

#[test]
fn a_gyroscope_saturating_in_fast_swings() {
    // Clipped at ±60 °/s for 10 s: the protocol's moves peak near 110 °/s, so every swing in the
    // window saturates, as a ±250 °/s MPU-6050 would in a fast game swing.
    let s = default_session();
    let limit = 60f32.to_radians();
    let r = run_changed(&s, |e| match e {
        SensorEvent::Imu(i) if (START..START + 10.0).contains(&i.timestamp) => {
            let mut i = *i;
            i.gyro = i.gyro.clamp(Vec3::splat(-limit), Vec3::splat(limit));
            Some(SensorEvent::Imu(i))
        }
        other => Some(other.clone()),
    });
    let (before, during, recovery) = row(
        "all gyroscopes saturating at ±60 °/s for 10 s",
        &r,
        START + 10.0,
        0,
        "clipping detected; the arm follows Kinect through the swing, then its IMU re-levels",
    );
    assert!(
        during > before,
        "saturation must show: {during} vs {before}"
    );
    // Undetected, the lost rotation left the wrist 13.5 cm off with a 15 s recovery.
    assert!(during < 0.05, "{during}");
    assert!(recovery < 5.0, "{recovery}");
}

#[test]
fn the_user_walks_out_of_view_and_back() {
    // Frames keep coming but track no one for 10 s (the camera sees an empty room).
    let s = default_session();
    let r = run_changed(&s, |e| match e {
        SensorEvent::Skeleton(f) if (START..START + 10.0).contains(&f.timestamp) => {
            let mut f = (**f).clone();
            for joint in f.joints.iter_mut() {
                joint.state = TrackingState::NotTracked;
            }
            Some(SensorEvent::Skeleton(Box::new(f)))
        }
        other => Some(other.clone()),
    });
    let (_, during, recovery) = row(
        "user out of view 10 s (frames with nobody tracked)",
        &r,
        START + 10.0,
        1,
        "arms on their IMU chains from the last shoulder position",
    );
    assert!(during < 0.06, "{during}");
    assert!(recovery < 5.0, "{recovery}");
}
