//! `limbfuse eval` as a user runs it.

use std::process::{Command, Output};

fn limbfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn eval_paper_json_has_every_method_and_the_conditions() {
    let out = limbfuse(&[
        "eval",
        "paper",
        "--seed",
        "5",
        "--distance",
        "2.5",
        "--facing",
        "10",
        "--imu-rate",
        "200",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["protocol"], "paper");
    assert_eq!(v["seed"], 5);
    assert_eq!(v["distance_m"], 2.5);
    assert_eq!(v["facing_deg"], 10.0);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "kinect_raw",
            "kinect_corrected",
            "imu_only",
            "kalkbrenner",
            "compensated",
            "limbfuse"
        ]
    );
    for m in v["methods"].as_array().unwrap() {
        for joint in ["elbow", "wrist"] {
            let mean = m[joint]["mean_m"].as_f64().unwrap();
            let std = m[joint]["std_m"].as_f64().unwrap();
            assert!(mean > 0.0 && mean < 1.0 && std >= 0.0, "{m}");
        }
    }
}

#[test]
fn eval_paper_prints_table_1s_layout_and_explains_it() {
    let out = limbfuse(&["eval", "paper"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "kalkbrenner",
        "compensated",
        "limbfuse",
        "elbow std",
        "wrist Δ",
        "Table 1",
        "per-sequence means",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    // Same seed, same table.
    assert_eq!(
        text,
        String::from_utf8(limbfuse(&["eval", "paper"]).stdout).unwrap()
    );
}

#[test]
fn bad_conditions_fail_clearly() {
    let out = limbfuse(&["eval", "paper", "--distance", "12"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--distance must be between"));
    let out = limbfuse(&["eval", "sweep", "--plot", "/tmp/plot.jpg"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".svg or .png"));
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let out = limbfuse(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn eval_paper_with_sensors_worn_at_random_finds_their_mountings() {
    let errors = |mounting: &str| {
        let v = json_of(&[
            "eval",
            "paper",
            "--seed",
            "4",
            "--mounting",
            mounting,
            "--json",
        ]);
        assert_eq!(v["mounting"], mounting);
        let limbfuse = v["methods"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == "limbfuse")
            .unwrap()
            .clone();
        (
            limbfuse["elbow"]["mean_m"].as_f64().unwrap(),
            limbfuse["wrist"]["mean_m"].as_f64().unwrap(),
        )
    };
    let (aligned, random) = (errors("aligned"), errors("random"));
    assert!(
        random.0 < 1.15 * aligned.0 && random.1 < 1.15 * aligned.1,
        "{aligned:?} {random:?}"
    );
    let out = limbfuse(&["eval", "paper", "--mounting", "random"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("IMUs worn at random"), "{text}");
}

#[test]
fn eval_paper_json_carries_the_new_conditions_and_per_arm_figures() {
    let v = json_of(&[
        "eval",
        "paper",
        "--trunk-motion",
        "seated",
        "--kinect-latency",
        "0.1",
        "--imus",
        "left",
        "--calibration-pose",
        "down",
        "--json",
    ]);
    assert_eq!(v["trunk_motion"], "seated");
    assert_eq!(v["kinect_latency_s"], 0.1);
    assert_eq!(v["imus"], "left");
    assert_eq!(v["calibration_pose"], "down");
    for m in v["methods"].as_array().unwrap() {
        let arms = &m["arms"];
        for side in ["left", "right"] {
            let arm = &arms[side];
            if arm.is_null() {
                continue;
            }
            for joint in ["elbow", "wrist"] {
                let mean = arm[joint]["mean_m"].as_f64().unwrap();
                assert!(mean > 0.0 && mean < 2.0, "{m}");
            }
        }
        // The totals lie between the arms' own figures.
        if let (Some(l), Some(r), Some(t)) = (
            arms["left"]["elbow"]["mean_m"].as_f64(),
            arms["right"]["elbow"]["mean_m"].as_f64(),
            m["elbow"]["mean_m"].as_f64(),
        ) {
            assert!(t >= l.min(r) - 1e-12 && t <= l.max(r) + 1e-12, "{m}");
        }
        assert_eq!(m["applicable"], !m["elbow"].is_null());
    }
    // Kinect sees both arms whatever the IMUs.
    let raw = &v["methods"][0];
    assert_eq!(raw["name"], "kinect_raw");
    assert!(raw["arms"]["left"].is_object() && raw["arms"]["right"].is_object());

    // The plain flag means standing; the defaults are the paper's conditions.
    let v = json_of(&["eval", "paper", "--trunk-motion", "--json"]);
    assert_eq!(v["trunk_motion"], "standing");
    let v = json_of(&["eval", "paper", "--json"]);
    assert_eq!(
        (
            &v["trunk_motion"],
            &v["kinect_latency_s"],
            &v["imus"],
            &v["calibration_pose"]
        ),
        (
            &serde_json::json!("off"),
            &serde_json::json!(0.06),
            &serde_json::json!("both"),
            &serde_json::json!("tpose")
        )
    );
}

#[test]
fn eval_paper_prints_per_arm_rows_and_the_conditions() {
    let out = limbfuse(&["eval", "paper", "--imus", "right", "--trunk-motion"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "left elbow",
        "right wrist",
        "IMUs on the right arm only",
        "trunk moving (standing)",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
}

#[test]
fn bad_new_conditions_fail_clearly() {
    for (args, message) in [
        (
            &["--kinect-latency", "0.5"][..],
            "--kinect-latency must be between 0 and 0.3 s, got 0.5",
        ),
        (
            &["--kinect-latency", "-0.01"][..],
            "--kinect-latency must be between",
        ),
        (
            &["--kinect-latency", "NaN"][..],
            "--kinect-latency must be between",
        ),
        (
            &["--imus", "three"][..],
            "--imus must be both, left, right or none, got \"three\"",
        ),
        (
            &["--calibration-pose", "a"][..],
            "--calibration-pose must be tpose or down",
        ),
        (
            &["--trunk-motion", "dancing"][..],
            "--trunk-motion must be standing or seated",
        ),
        (
            &["--mounting", "sideways"][..],
            "--mounting must be aligned or random, got \"sideways\"",
        ),
    ] {
        let out = limbfuse(&[&["eval", "paper"][..], args].concat());
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

#[cfg(not(feature = "render"))]
#[test]
fn eval_webcam_without_the_renderer_says_how_to_build_it() {
    let out = limbfuse(&["eval", "webcam", "--seconds", "1"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--features render"), "{stderr}");
}

#[test]
fn eval_webcam_refuses_a_distance_the_mannequin_does_not_fit() {
    let out = limbfuse(&["eval", "webcam", "--distance", "9"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--distance must be between 1 and 4 m"),
        "{stderr}"
    );
}

#[test]
fn eval_webcam_takes_a_session_or_the_simulators_conditions_not_both() {
    let out = limbfuse(&[
        "eval",
        "webcam",
        "--session",
        "some.session",
        "--trunk-motion",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--session") && stderr.contains("--trunk-motion"),
        "{stderr}"
    );
}

#[test]
fn eval_webcam_names_a_session_file_that_is_not_there() {
    let out = limbfuse(&["eval", "webcam", "--session", "no-such-file.session"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no-such-file.session"), "{stderr}");
}
