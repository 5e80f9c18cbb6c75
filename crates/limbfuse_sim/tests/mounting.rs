//! Mounting calibration on simulated sensors worn any way round ([`limbfuse::mounting`]).

use limbfuse::fusion::{FusionMethod, LimbTracker, PoseSource};
use limbfuse::glam::{DVec3, Vec3};
use limbfuse::mounting::Mounting;
use limbfuse::{LimbFuseConfig, SensorEvent, Side};
use limbfuse_sim::eval::{MOUNTING_RAISE_S, MethodResult, PaperConditions, evaluate, run_paper};
use limbfuse_sim::imu::SensorMounting;
use limbfuse_sim::{SimSession, simulate};

fn random_session(seed: u64) -> SimSession {
    simulate(
        &PaperConditions {
            seed,
            mounting: Some(SensorMounting::Random),
            ..PaperConditions::default()
        }
        .sim_config(),
    )
}

fn find() -> LimbFuseConfig {
    let mut config = LimbFuseConfig::default();
    config.fusion.mounting = Mounting::Find;
    config
}

/// The angle between a channel's bone axis (sensor frame) and the simulated one, degrees.
fn axis_error_deg(session: &SimSession, tracker: &LimbTracker, channel: usize) -> Option<f32> {
    let c = &tracker.imus()[channel];
    let sim = session.imus.iter().find(|s| s.placement == c.placement)?;
    let truth = (sim.mount.inverse() * DVec3::X).as_vec3();
    let found = c.alignment?.sensor_to_segment.inverse() * Vec3::X;
    Some(found.angle_between(truth).to_degrees())
}

#[test]
fn sensors_worn_any_way_round_are_found_from_one_arm_raise() {
    let session = random_session(14);
    let mut tracker = LimbTracker::new(FusionMethod::Limbfuse, &find(), &session.placements);
    let raise_start = session.protocol.timing.calibration_hold_s;
    let raise_end = raise_start + MOUNTING_RAISE_S;
    let mut found_at = vec![None; session.placements.len()];
    let mut fused_before_raise = 0;
    for event in &session.events {
        tracker.process(event);
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        let t = frame.timestamp;
        for (i, channel) in tracker.imus().iter().enumerate() {
            if found_at[i].is_none() && channel.alignment.is_some() && !channel.finding_mounting() {
                found_at[i] = Some((t, axis_error_deg(&session, &tracker, i)));
            }
        }
        if t < raise_start {
            // Calibrated, but the mounting unknown: the arms are Kinect's.
            for side in [Side::Left, Side::Right] {
                if tracker
                    .arm(side)
                    .is_some_and(|a| a.source != PoseSource::Kinect)
                {
                    fused_before_raise += 1;
                }
            }
        }
    }
    assert_eq!(
        fused_before_raise, 0,
        "no IMU pose before the mounting is known"
    );
    for (i, found) in found_at.iter().enumerate() {
        let Some((t, Some(error))) = *found else {
            panic!("channel {i} never found its mounting");
        };
        println!("channel {i}: found at {t:.2} s, axis {error:.1}° off");
        assert!(
            t > raise_start && t < raise_end + 0.5,
            "channel {i} found at {t} s, not during the raise ({raise_start}–{raise_end} s)"
        );
        assert!(error < 15.0, "channel {i}: {error}° at first");
        let end = axis_error_deg(&session, &tracker, i).expect("aligned");
        println!("channel {i}: axis {end:.1}° off at the end");
        assert!(end < 6.0, "channel {i}: {end}° at the end");
    }
    for side in [Side::Left, Side::Right] {
        assert_eq!(
            tracker.arm(side).map(|a| a.source),
            Some(PoseSource::Fused),
            "{side:?} arm fused at the end"
        );
    }
}

fn limbfuse_errors_cm(results: &[MethodResult]) -> (f64, f64) {
    let total = results
        .iter()
        .find(|r| r.method == FusionMethod::Limbfuse)
        .and_then(|r| r.total)
        .expect("limbfuse scored");
    (total.elbow.mean_m * 100.0, total.wrist.mean_m * 100.0)
}

#[test]
fn worn_at_random_limbfuse_stays_within_15_percent_of_aligned_sensors() {
    let config = LimbFuseConfig::default();
    let conditions = |mounting| PaperConditions {
        seed: 13,
        mounting: Some(mounting),
        ..PaperConditions::default()
    };
    let aligned = run_paper(&conditions(SensorMounting::Aligned), &config);
    let random = run_paper(&conditions(SensorMounting::Random), &config);
    let (a, r) = (limbfuse_errors_cm(&aligned), limbfuse_errors_cm(&random));
    let kalkbrenner = aligned
        .iter()
        .find(|r| r.method == FusionMethod::Kalkbrenner)
        .and_then(|r| r.total)
        .expect("kalkbrenner scored");
    let k = (
        kalkbrenner.elbow.mean_m * 100.0,
        kalkbrenner.wrist.mean_m * 100.0,
    );
    println!(
        "seed 13: aligned {:.2}/{:.2} cm, random {:.2}/{:.2} cm ({:.3}×/{:.3}×), kalkbrenner aligned {:.2}/{:.2} cm",
        a.0,
        a.1,
        r.0,
        r.1,
        r.0 / a.0,
        r.1 / a.1,
        k.0,
        k.1
    );
    assert!(r.0 < 1.15 * a.0 && r.1 < 1.15 * a.1);
    assert!(r.0 < 0.5 * k.0 && r.1 < 0.5 * k.1);
    // The same seed gives the same figures.
    assert_eq!(
        random,
        run_paper(&conditions(SensorMounting::Random), &config)
    );
}

#[test]
fn assuming_x_along_the_bone_fails_on_sensors_worn_at_random() {
    // What the search is for: the same session, the mounting assumed.
    let session = random_session(13);
    let along = evaluate(&session, FusionMethod::Limbfuse, &LimbFuseConfig::default());
    let found = evaluate(&session, FusionMethod::Limbfuse, &find());
    let wrist = |r: &MethodResult| r.total.map_or(f64::INFINITY, |t| t.wrist.mean_m);
    println!(
        "wrist: assumed along the bone {:.1} cm, found {:.1} cm",
        wrist(&along) * 100.0,
        wrist(&found) * 100.0
    );
    assert!(wrist(&along) > 3.0 * wrist(&found));
}
