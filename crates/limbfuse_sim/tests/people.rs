//! People come and go: the camera re-identifies the user, a second person walks through the
//! view, two users wear their own IMUs. The acceptance figures: the user is tracked as
//! well as alone (every method's elbow and wrist error within 10 %), and the IMUs stay with (or
//! follow) the person wearing them.

use limbfuse::fusion::FusionMethod;
use limbfuse::people::PeopleChange;
use limbfuse::{LimbFuseConfig, SensorEvent};
use limbfuse_sim::eval::{MethodResult, evaluate, evaluate_person, router};
use limbfuse_sim::scene::{PasserBy, Reidentification, SecondUser};
use limbfuse_sim::{Role, SimConfig, SimSession, simulate};

fn seed(seed: u64) -> SimConfig {
    SimConfig {
        seed,
        ..SimConfig::default()
    }
}

/// Asserts `got`'s elbow and wrist means are within 10 % of `alone`'s.
fn within_a_tenth(label: &str, got: &MethodResult, alone: &MethodResult) {
    let (Some(g), Some(a)) = (got.total, alone.total) else {
        panic!(
            "{label}: {:?} has no figures ({got:?}, {alone:?})",
            got.method
        );
    };
    for (joint, g, a) in [
        ("elbow", g.elbow.mean_m, a.elbow.mean_m),
        ("wrist", g.wrist.mean_m, a.wrist.mean_m),
    ] {
        eprintln!(
            "{label} {:<16} {joint}: {g:.4} m against {a:.4} m alone ({:+.1} %)",
            got.method.name(),
            (g / a - 1.0) * 100.0
        );
        assert!(
            (g / a - 1.0).abs() < 0.1,
            "{label} {:?} {joint}: {g} m against {a} m alone",
            got.method
        );
    }
}

/// The wearer of each IMU set after one event, with the event's timestamp.
type Wearers = (f64, Vec<Option<u32>>);

/// Every change the router (as [`router`] makes it, `limbfuse` method) reports over the
/// session, with the timestamp of the event that caused it, and the wearers after every event.
fn routing(session: &SimSession) -> (Vec<(f64, PeopleChange)>, Vec<Wearers>) {
    let mut people = router(session, FusionMethod::Limbfuse, &LimbFuseConfig::default());
    let (mut changes, mut wearers) = (Vec::new(), Vec::new());
    for event in &session.events {
        people.process(event);
        let t = event.timestamp();
        changes.extend(people.take_changes().into_iter().map(|c| (t, c)));
        wearers.push((
            t,
            (0..session.imu_sets.len())
                .map(|s| people.wearer(s))
                .collect(),
        ));
    }
    (changes, wearers)
}

fn frames(session: &SimSession) -> impl Iterator<Item = &limbfuse::SkeletonFrame> {
    session.events.iter().filter_map(|e| match e {
        SensorEvent::Skeleton(f) => Some(&**f),
        _ => None,
    })
}

#[test]
fn a_reidentified_user_keeps_every_methods_figures_and_their_imus_within_a_second() {
    // The case: seed 3, every frame from 40 s on relabelled from body 1 to body 2.
    let plain = simulate(&seed(3));
    let relabelled = simulate(&SimConfig {
        scene: limbfuse_sim::scene::Scene {
            reidentification: Some(Reidentification::at(40.0, 2)),
            ..Default::default()
        },
        ..seed(3)
    });
    // The very same stream, but for the body id from 40 s on.
    assert_eq!(relabelled.events.len(), plain.events.len());
    for (a, b) in relabelled.events.iter().zip(&plain.events) {
        match (a, b) {
            (SensorEvent::Skeleton(a), SensorEvent::Skeleton(b)) => {
                assert_eq!(a.body_id, if a.timestamp >= 40.0 { 2 } else { 1 });
                assert_eq!((a.timestamp, a.joints), (b.timestamp, b.joints));
            }
            _ => assert_eq!(a, b),
        }
    }
    assert_eq!(relabelled.people[0].body_ids, vec![(0.0, 1), (40.0, 2)]);

    let config = LimbFuseConfig::default();
    for method in FusionMethod::ALL {
        within_a_tenth(
            "re-identified at 40 s",
            &evaluate(&relabelled, method, &config),
            &evaluate(&plain, method, &config),
        );
    }

    let first_new = frames(&relabelled)
        .find(|f| f.body_id == 2)
        .map(|f| f.timestamp)
        .expect("frames of body 2");
    let (changes, _) = routing(&relabelled);
    let when = |wanted: PeopleChange| {
        changes
            .iter()
            .find(|(_, c)| *c == wanted)
            .map(|(t, _)| *t)
            .unwrap_or_else(|| panic!("no {wanted:?} in {changes:?}"))
    };
    for change in [
        PeopleChange::Appeared { body_id: 2 },
        PeopleChange::Lost { body_id: 1 },
        PeopleChange::Bound {
            set: 0,
            body_id: 2,
            from: Some(1),
        },
    ] {
        let t = when(change);
        eprintln!("{change:?} at {t:.3} s (body 2's first frame at {first_new:.3} s)");
        assert!(
            (first_new..first_new + 1.0).contains(&t),
            "{change:?} at {t} s, body 2 first seen at {first_new} s"
        );
    }
    // Nothing else: the set never went anywhere but to the user.
    assert!(
        changes.iter().all(|(_, c)| !matches!(
            c,
            PeopleChange::Bound { body_id, .. } if *body_id != 1 && *body_id != 2
        )),
        "{changes:?}"
    );
}

#[test]
fn a_passer_by_changes_the_users_figures_by_less_than_a_tenth_and_never_takes_their_imus() {
    let plain = simulate(&seed(3));
    let passer = PasserBy::default();
    let session = simulate(&SimConfig {
        scene: limbfuse_sim::scene::Scene {
            passer_by: Some(passer),
            ..Default::default()
        },
        ..seed(3)
    });
    // A second body, with its own truth, seen for 10 s at the user's instants, and no IMUs.
    assert_eq!(session.people.len(), 2);
    assert_eq!(session.people[1].role, Role::PasserBy);
    assert_eq!(session.imu_sets.len(), 1);
    let theirs: Vec<f64> = frames(&session)
        .filter(|f| f.body_id == passer.body_id)
        .map(|f| f.timestamp)
        .collect();
    assert_eq!(theirs.len(), 300);
    assert!(theirs[0] >= 40.0 && *theirs.last().unwrap() < 50.0);
    let truth: Vec<_> = session.truth.iter().filter(|t| t.person == 1).collect();
    assert_eq!(truth.len(), 300);
    assert!(truth.iter().all(|t| t.body_id == 3 && t.sequence.is_none()));
    // The user's stream is the one without the passer-by, bit for bit.
    assert_eq!(session.only(0).events, plain.events);

    let config = LimbFuseConfig::default();
    for method in FusionMethod::ALL {
        within_a_tenth(
            "passer-by 40-50 s",
            &evaluate(&session, method, &config),
            &evaluate(&plain, method, &config),
        );
    }

    let (changes, wearers) = routing(&session);
    assert!(
        wearers.iter().all(|(_, w)| w[0] != Some(passer.body_id)),
        "the passer-by took the IMUs: {changes:?}"
    );
    assert!(
        wearers
            .iter()
            .filter(|(t, _)| *t > 0.1)
            .all(|(_, w)| w[0] == Some(1)),
        "{changes:?}"
    );
    assert!(changes.contains(&(40.0, PeopleChange::Appeared { body_id: 3 })));
}

#[test]
fn two_users_are_each_tracked_within_a_tenth_of_their_figures_alone() {
    let session = simulate(&SimConfig {
        scene: limbfuse_sim::scene::Scene {
            second_user: Some(SecondUser::default()),
            ..Default::default()
        },
        ..seed(3)
    });
    assert_eq!(session.imu_sets.len(), 2);
    let ids: Vec<u32> = session.imu_sets[1].iter().map(|p| p.device_id).collect();
    assert_eq!(ids, [4, 5, 6, 7]);
    // Both at the camera's every instant, two frames of one timestamp.
    let second: Vec<f64> = frames(&session)
        .filter(|f| f.body_id == 2)
        .map(|f| f.timestamp)
        .collect();
    let first: Vec<f64> = frames(&session)
        .filter(|f| f.body_id == 1)
        .map(|f| f.timestamp)
        .collect();
    assert_eq!(first, second);
    // The first user alone is the session without the second, up to where that one ends.
    let plain = simulate(&seed(3));
    let alone = session.only(0);
    let end = plain.duration_s;
    let before: Vec<&SensorEvent> = alone
        .events
        .iter()
        .filter(|e| e.timestamp() < end - 0.02)
        .collect();
    assert_eq!(
        before.len(),
        plain.events.partition_point(|e| e.timestamp() < end - 0.02)
    );
    assert!(before.iter().zip(&plain.events).all(|(a, b)| *a == b));

    let config = LimbFuseConfig::default();
    let second_alone = session.only(1);
    for method in FusionMethod::ALL {
        within_a_tenth(
            "two users, user 0",
            &evaluate_person(&session, method, &config, 0),
            &evaluate(&plain, method, &config),
        );
        within_a_tenth(
            "two users, user 1",
            &evaluate_person(&session, method, &config, 1),
            &evaluate(&second_alone, method, &config),
        );
    }

    let (changes, wearers) = routing(&session);
    assert!(
        wearers
            .iter()
            .filter(|(t, _)| *t > 0.1)
            .all(|(_, w)| *w == [Some(1), Some(2)]),
        "{changes:?}"
    );
}

#[test]
fn a_user_re_found_after_a_second_unseen_keeps_their_figures_and_imus() {
    // The camera loses the user at 41 s and finds them again as body 2 at 42 s; the IMUs keep
    // streaming meanwhile.
    let plain = simulate(&seed(3));
    let session = simulate(&SimConfig {
        scene: limbfuse_sim::scene::Scene {
            reidentification: Some(Reidentification {
                gap_s: 1.0,
                ..Reidentification::at(42.0, 2)
            }),
            ..Default::default()
        },
        ..seed(3)
    });
    let missing = plain.truth.len() - session.truth.len();
    assert_eq!(missing, 30, "a second of frames unseen");
    assert!(
        frames(&session).all(|f| !(41.0..42.0).contains(&f.timestamp)),
        "no frame in the gap"
    );
    let config = LimbFuseConfig::default();
    for method in FusionMethod::ALL {
        within_a_tenth(
            "re-found after 1 s",
            &evaluate(&session, method, &config),
            &evaluate(&plain, method, &config),
        );
    }
    let (changes, wearers) = routing(&session);
    let bound = changes
        .iter()
        .find(|(_, c)| matches!(c, PeopleChange::Bound { body_id: 2, .. }))
        .map(|(t, _)| *t);
    assert!(
        bound.is_some_and(|t| (42.0..43.0).contains(&t)),
        "{changes:?}"
    );
    assert!(
        wearers
            .iter()
            .filter(|(t, _)| *t >= 43.0)
            .all(|(_, w)| w[0] == Some(2))
    );
}

#[test]
fn a_user_re_found_after_a_second_while_a_passer_by_is_in_view_keeps_their_imus() {
    // The camera loses the user at 41 s and re-finds them as body 4 at 42 s, while somebody
    // walks past behind them (38-48 s).
    let plain = simulate(&seed(3));
    let session = simulate(&SimConfig {
        scene: limbfuse_sim::scene::Scene {
            reidentification: Some(Reidentification {
                gap_s: 1.0,
                ..Reidentification::at(42.0, 4)
            }),
            passer_by: Some(PasserBy {
                start_s: 38.0,
                ..PasserBy::default()
            }),
            ..Default::default()
        },
        ..seed(3)
    });
    let (changes, wearers) = routing(&session);
    assert!(
        wearers.iter().all(|(_, w)| w[0] != Some(3)),
        "the passer-by took the IMUs: {changes:?}"
    );
    // The re-found user wears them again within a second of appearing, and to the end (the
    // scores below skip frames nobody wears the set on, so they alone would not show it).
    assert!(
        wearers
            .iter()
            .filter(|(t, _)| *t >= 43.0)
            .all(|(_, w)| w[0] == Some(4)),
        "the re-found user did not get the IMUs back: {changes:?}"
    );
    let config = LimbFuseConfig::default();
    let (with, without) = (
        evaluate(&session, FusionMethod::Limbfuse, &config),
        evaluate(&plain, FusionMethod::Limbfuse, &config),
    );
    // Only the camera's 1-s gap goes unscored (31 frames here).
    assert!(
        with.frames + 40 >= without.frames,
        "{} frames scored against {}",
        with.frames,
        without.frames
    );
    for method in FusionMethod::ALL {
        within_a_tenth(
            "re-found after 1 s, passer-by in view",
            &evaluate(&session, method, &config),
            &evaluate(&plain, method, &config),
        );
    }
}
