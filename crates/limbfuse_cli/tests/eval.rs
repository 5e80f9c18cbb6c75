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
