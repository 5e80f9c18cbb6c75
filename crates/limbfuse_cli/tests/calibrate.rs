//! `limbfuse calibrate` run as a user runs it: the real binary on real files.

use std::path::PathBuf;
use std::process::{Command, Output};

fn scratch(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limbfuse-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

fn limbfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args(args)
        .output()
        .unwrap()
}

fn json(output: &Output) -> serde_json::Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

#[test]
fn depth_recovers_the_papers_error_model() {
    let g = |z: f64| -0.25 + 0.27 * z - 0.11 * z * z + 0.02 * z * z * z;
    let mut csv = String::from("reference_m,measured_m\n");
    for i in 0..20 {
        let r = 0.8 + 0.16 * i as f64;
        csv += &format!("{r},{}\n", r + g(r));
    }
    let path = scratch("depth.csv", &csv);
    let out = json(&limbfuse(&[
        "calibrate",
        "depth",
        "--input",
        path.to_str().unwrap(),
        "--json",
    ]));
    let coefficients: Vec<f64> = out["coefficients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (a, b) in coefficients.iter().zip([-0.25, 0.27, -0.11, 0.02]) {
        assert!((a - b).abs() < 1e-9, "{coefficients:?}");
    }
    assert!(out["rms_residual_m"].as_f64().unwrap() < 1e-9);

    let text = limbfuse(&["calibrate", "depth", "--input", path.to_str().unwrap()]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("a3 = +0.020000"), "{text}");
    assert!(
        text.contains("correction: [0.250000, -0.270000, 0.110000, -0.020000]"),
        "{text}"
    );
}

#[test]
fn depth_degree_is_honoured() {
    let mut csv = String::from("reference_m,measured_m\n");
    for i in 0..10 {
        let r = 1.0 + 0.3 * i as f64;
        csv += &format!("{r},{}\n", r + 0.01 + 0.02 * r);
    }
    let path = scratch("linear.csv", &csv);
    let out = json(&limbfuse(&[
        "calibrate",
        "depth",
        "--input",
        path.to_str().unwrap(),
        "--degree",
        "1",
        "--json",
    ]));
    let c = out["coefficients"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    assert!((c[1].as_f64().unwrap() - 0.02).abs() < 1e-9);
}

#[test]
fn temperature_recovers_beta() {
    let mut csv = String::from("temperature_c,acc_norm_m_s2\n");
    for i in 0..41 {
        let t = 10.0 + i as f64;
        csv += &format!("{t},{}\n", 9.81 * (1.0 + 0.0011 * (t - 20.0)));
    }
    let path = scratch("temp.csv", &csv);
    let out = json(&limbfuse(&[
        "calibrate",
        "temperature",
        "--input",
        path.to_str().unwrap(),
        "--t0",
        "20",
        "--json",
    ]));
    assert!((out["beta"].as_f64().unwrap() - 0.0011).abs() < 1e-9);
    assert_eq!(out["t0_c"].as_f64().unwrap(), 20.0);
    assert!(out["rms_residual_m_s2"].as_f64().unwrap() < 1e-9);
}

fn assert_fails_with(args: &[&str], expected: &str) {
    let out = limbfuse(args);
    assert!(!out.status.success(), "should fail: {args:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(expected),
        "stderr {stderr:?} lacks {expected:?}"
    );
}

#[test]
fn bad_files_fail_naming_file_line_and_column() {
    let missing = scratch("missing.csv", "reference_m,measured\n1,1\n");
    let p = missing.to_str().unwrap();
    assert_fails_with(
        &["calibrate", "depth", "--input", p],
        &format!("{p}:1: column `measured_m`"),
    );

    let garbage = scratch("garbage.csv", "reference_m,measured_m\n1,1\n2,two\n");
    let p = garbage.to_str().unwrap();
    assert_fails_with(
        &["calibrate", "depth", "--input", p],
        &format!("{p}:3: column `measured_m`: `two` is not a number"),
    );

    let short = scratch("short.csv", "reference_m,measured_m\n1,1.1\n2,2.0\n3,3.1\n");
    let p = short.to_str().unwrap();
    assert_fails_with(&["calibrate", "depth", "--input", p], "give at least 4");

    let one_temp = scratch(
        "onetemp.csv",
        "temperature_c,acc_norm_m_s2\n25,9.8\n25,9.81\n25,9.79\n",
    );
    let p = one_temp.to_str().unwrap();
    assert_fails_with(
        &["calibrate", "temperature", "--input", p],
        "cannot determine",
    );

    assert_fails_with(
        &["calibrate", "depth", "--input", "/no/such/file.csv"],
        "/no/such/file.csv: cannot read the file",
    );
}

#[test]
fn the_shipped_sweeps_give_the_papers_values() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/calibration");
    let out = json(&limbfuse(&[
        "calibrate",
        "temperature",
        "--input",
        &format!("{root}/temperature_sweep.csv"),
        "--json",
    ]));
    assert!((out["beta"].as_f64().unwrap() - 0.0011).abs() < 0.0001);
    let out = json(&limbfuse(&[
        "calibrate",
        "depth",
        "--input",
        &format!("{root}/depth_sweep.csv"),
        "--json",
    ]));
    assert!((out["coefficients"][3].as_f64().unwrap() - 0.02).abs() < 0.002);
}

#[test]
fn config_check_reports_line_and_field() {
    let bad = scratch("bad.ron", "(\n  facing: (\n    window: 0,\n  ),\n)\n");
    let p = bad.to_str().unwrap();
    assert_fails_with(
        &["config", "check", p],
        &format!("{p}:3:5: field `facing.window`"),
    );
    let good = scratch("good.ron", "(madgwick: (gain: 0.05))");
    assert!(
        limbfuse(&["config", "check", good.to_str().unwrap()])
            .status
            .success()
    );
}
