//! `record --simulate` with people coming and going, and `eval session` scoring the user who
//! wears the IMUs (each user, with two sets).

mod common;

use common::{limbfuse, ok, scratch};
use limbfuse::SensorEvent;
use serde_json::Value;

/// Records `seconds` of simulated seed 3 with `flags` and returns the file.
fn record(name: &str, flags: &[&str]) -> std::path::PathBuf {
    let file = scratch(name);
    let mut args = vec![
        "record",
        "--simulate",
        "--seed",
        "3",
        "--seconds",
        "60",
        "--out",
        file.to_str().unwrap(),
    ];
    args.extend_from_slice(flags);
    ok(&limbfuse(&args));
    file
}

fn eval(file: &std::path::Path) -> Value {
    serde_json::from_str(&ok(&limbfuse(&[
        "eval",
        "session",
        file.to_str().unwrap(),
        "--json",
    ])))
    .unwrap()
}

/// `eval session --json` of 60 s of seed 3 alone, recorded once for every test here.
fn plain() -> &'static Value {
    static PLAIN: std::sync::OnceLock<Value> = std::sync::OnceLock::new();
    PLAIN.get_or_init(|| eval(&record("plain.session", &[])))
}

/// Every method's elbow and wrist error in `got` within 10 % of `alone`'s.
fn within_a_tenth(label: &str, got: &Value, alone: &Value) {
    let (got, alone) = (got.as_array().unwrap(), alone.as_array().unwrap());
    assert_eq!(got.len(), 6);
    for (g, a) in got.iter().zip(alone) {
        assert_eq!(g["name"], a["name"]);
        for joint in ["elbow_error_m", "wrist_error_m"] {
            let (x, y) = (g[joint].as_f64().unwrap(), a[joint].as_f64().unwrap());
            assert!(
                (x / y - 1.0).abs() < 0.1,
                "{label} {} {joint}: {x} against {y} alone",
                g["name"]
            );
        }
    }
}

/// The router's changes as `eval session --json` lists them.
fn changes(v: &Value) -> &Vec<Value> {
    v["people_changes"].as_array().expect("people_changes")
}

#[test]
fn a_reidentified_user_keeps_their_figures_and_imus() {
    // The test: seed 3, every frame after 40 s relabelled from body 1 to body 2.
    let relabelled = record("reidentified.session", &["--reidentify-at", "40"]);
    let session = limbfuse_io::session::read_session(&relabelled).unwrap();
    assert!(
        session
            .header
            .source
            .contains("re-identified as body 2 at 40 s")
    );
    // Still one person: version 1, readable by a limbfuse from before several people.
    assert_eq!(session.header.version, 1);
    for event in &session.events {
        if let SensorEvent::Skeleton(f) = event {
            assert_eq!(f.body_id, if f.timestamp >= 40.0 { 2 } else { 1 });
        }
    }
    assert!(session.truth.iter().all(|t| t.person == 0));
    let a = eval(&relabelled);
    within_a_tenth("re-identified", &a["methods"], &plain()["methods"]);
    let bound = changes(&a)
        .iter()
        .find(|c| c["change"] == "bound" && c["body_id"] == 2)
        .expect("the IMUs follow body 2");
    assert_eq!(bound["from"], 1);
    let t = bound["t"].as_f64().unwrap();
    assert!((40.0..41.0).contains(&t), "re-bound at {t} s");
    assert!(
        changes(&a)
            .iter()
            .any(|c| c["change"] == "lost" && c["body_id"] == 1 && c["t"].as_f64() < Some(41.0))
    );
    // The text names what happened.
    let text = ok(&limbfuse(&[
        "eval",
        "session",
        relabelled.to_str().unwrap(),
    ]));
    assert!(
        text.contains("IMU set 0 bound to body 2 (from body 1)"),
        "{text}"
    );
}

#[test]
fn a_passer_by_is_seen_and_leaves_the_users_figures_and_imus_alone() {
    let passed = record("passer-by.session", &["--passer-by", "40"]);
    let session = limbfuse_io::session::read_session(&passed).unwrap();
    // Two people, one IMU set: version 2, the passer-by's truth their own.
    assert_eq!((session.header.version, session.header.people), (2, 2));
    assert!(session.header.extra_imu_sets.is_empty());
    let theirs = session.truth.iter().filter(|t| t.person == 1).count();
    assert_eq!(theirs, 300);
    assert!(
        session
            .truth
            .iter()
            .all(|t| (t.person == 1) == (t.body_id == 3))
    );
    let a = eval(&passed);
    within_a_tenth("passer-by", &a["methods"], &plain()["methods"]);
    assert!(
        changes(&a)
            .iter()
            .all(|c| !(c["change"] == "bound" && c["body_id"] == 3)),
        "{a}"
    );
    assert!(
        changes(&a)
            .iter()
            .any(|c| c["change"] == "appeared" && c["body_id"] == 3)
    );
}

#[test]
fn two_users_are_scored_each_on_their_own() {
    let two = record("two-users.session", &["--two-users"]);
    let session = limbfuse_io::session::read_session(&two).unwrap();
    assert_eq!(session.header.version, 2);
    let second: Vec<u32> = session.header.extra_imu_sets[0]
        .iter()
        .map(|p| p.device_id)
        .collect();
    assert_eq!(second, [4, 5, 6, 7]);
    let v = eval(&two);
    let users = v["users"].as_array().unwrap();
    assert_eq!(users.len(), 2);
    assert_eq!(users[1]["devices"], serde_json::json!([4, 5, 6, 7]));
    // User 0 is the user of the session without the second: the same figures. User 1 plays
    // the protocol their own way: figures of the same order.
    within_a_tenth(
        "two users, user 0",
        &users[0]["methods"],
        &plain()["methods"],
    );
    assert_eq!(v["methods"], users[0]["methods"]);
    for m in users[1]["methods"].as_array().unwrap() {
        let e = m["elbow_error_m"].as_f64().unwrap();
        assert!(e > 0.005 && e < 0.06, "user 1 {}: {e}", m["name"]);
    }
    let bound: Vec<(u64, u64)> = changes(&v)
        .iter()
        .filter(|c| c["change"] == "bound")
        .map(|c| (c["set"].as_u64().unwrap(), c["body_id"].as_u64().unwrap()))
        .collect();
    assert_eq!(bound, [(0, 1), (1, 2)]);
    let text = ok(&limbfuse(&["eval", "session", two.to_str().unwrap()]));
    assert!(
        text.contains("user 1: the wearer of IMU set 1 (devices 4-7)"),
        "{text}"
    );
}

#[test]
fn scene_flags_are_checked() {
    let out = scratch("bad.session");
    let out = out.to_str().unwrap();
    for (flags, says) in [
        (&["--reidentify-at", "-1"][..], "--reidentify-at"),
        (&["--passer-by", "nan"][..], "--passer-by"),
        (&["--two-users", "inf"][..], "--two-users"),
        (
            &["--reidentify-at", "4", "--reidentify-gap", "-1"][..],
            "--reidentify-gap",
        ),
    ] {
        let mut args = vec!["record", "--simulate", "--out", out];
        args.extend_from_slice(flags);
        let run = limbfuse(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success() && stderr.contains(says),
            "{flags:?}: {stderr}"
        );
    }
    // They describe a simulation: without one they are an error.
    let run = limbfuse(&["record", "--passer-by", "3", "--seconds", "1", "--out", out]);
    assert!(!run.status.success());
}

/// The line of `replay`'s output that starts with `prefix`.
fn line<'a>(text: &'a str, prefix: &str) -> &'a str {
    text.lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no {prefix:?} line in {text}"))
}

/// The final wrists `replay` prints, left then right.
fn final_wrists(text: &str) -> Vec<f64> {
    line(text, "final wrists")
        .split(['[', ']', ','])
        .filter_map(|s| s.trim().parse().ok())
        .collect()
}

#[test]
fn replay_follows_the_player_through_a_reidentification_and_past_others() {
    let replay = |file: &std::path::Path| ok(&limbfuse(&["replay", file.to_str().unwrap()]));
    let alone = replay(&record("replay-plain.session", &[]));
    // One person, one id: the output says nothing of people.
    assert!(!alone.contains("the player"), "{alone}");

    let relabelled = replay(&record(
        "replay-reidentified.session",
        &["--reidentify-at", "40"],
    ));
    assert!(
        relabelled.contains("the player (the wearer of IMU set 0): 1797 of the 1801 skeleton frames, body 1, then body 2"),
        "{relabelled}"
    );
    assert!(relabelled.contains("IMU set 0 bound to body 2 (from body 1)"));
    assert!(relabelled.contains("calibrated: true"));
    // The tracker and its calibration moved to body 2: the arms end where they end alone (but
    // for the few frames before the router re-bound the IMUs).
    for (a, b) in final_wrists(&relabelled).iter().zip(final_wrists(&alone)) {
        assert!((a - b).abs() < 0.002, "{relabelled}\nagainst\n{alone}");
    }

    // Somebody walking past 1 m behind: the player's poses are those of the player alone, to
    // the last bit (before, their frames went into the player's tracker).
    let passed = replay(&record("replay-passer-by.session", &["--passer-by", "40"]));
    assert_eq!(
        line(&passed, "rejected:"),
        line(&alone, "rejected:"),
        "{passed}"
    );
    assert_eq!(line(&passed, "final wrists"), line(&alone, "final wrists"));
    assert!(passed.contains("body 3 appeared"));
    // A second user with IMUs of their own: the same.
    let two = replay(&record("replay-two-users.session", &["--two-users"]));
    assert_eq!(line(&two, "rejected:"), line(&alone, "rejected:"), "{two}");
    assert!(two.contains("IMU set 1 bound to body 2"));
}

#[test]
fn exercise_counts_the_player_through_a_reidentification_and_not_a_passer_by() {
    const ABDUCTION: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/exercises/shoulder_abduction.ron"
    );
    let count = |file: &std::path::Path| -> Value {
        serde_json::from_str(&ok(&limbfuse(&[
            "exercise",
            "--exercise",
            ABDUCTION,
            "--session",
            file.to_str().unwrap(),
            "--json",
        ])))
        .unwrap()
    };
    let alone = count(&record("exercise-plain.session", &[]));
    assert!(alone.get("player").is_none(), "{alone}");
    let counted = alone["counted"].as_u64().unwrap();
    assert!(counted >= 3, "{alone}");

    let relabelled = record("exercise-reidentified.session", &["--reidentify-at", "40"]);
    let v = count(&relabelled);
    assert_eq!(v["counted"], counted, "{v}");
    assert_eq!(v["player"]["bodies"], serde_json::json!([1, 2]));
    let text = ok(&limbfuse(&[
        "exercise",
        "--exercise",
        ABDUCTION,
        "--session",
        relabelled.to_str().unwrap(),
    ]));
    assert!(
        text.contains("counted on the player (the wearer of IMU set 0)")
            && text.contains("body 1, then body 2"),
        "{text}"
    );

    // The passer-by's frames are not the player's: the same attempts as alone.
    let v = count(&record(
        "exercise-passer-by.session",
        &["--passer-by", "40"],
    ));
    assert_eq!(v["repetitions"], alone["repetitions"], "{v}");
    assert_eq!(v["player"]["bodies"], serde_json::json!([1]));
}
