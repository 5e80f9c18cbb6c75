//! `limbfuse exercise` over the shipped KERAAL recording (a Kinect v2 rehab session in which the
//! patient raises both arms overhead three times, the first from rest).

mod common;

use common::{limbfuse, ok, scratch};

const SESSION: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
);
const ABDUCTION: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/exercises/shoulder_abduction.ron"
);

#[test]
fn counts_the_recording_and_writes_the_report() {
    let (csv, plot) = (scratch("keraal-report.csv"), scratch("keraal-report.png"));
    let out = ok(&limbfuse(&[
        "exercise",
        "--exercise",
        ABDUCTION,
        "--session",
        SESSION,
        "--report-csv",
        csv.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    // Raised from rest once; the next two raises start from ~105°, above the start angle, so
    // they continue the same attempt rather than count anew.
    assert_eq!(v["counted"], 1, "{v}");
    let rep = &v["repetitions"][0];
    assert!(rep["peak_deg"].as_f64().unwrap() > 150.0, "{rep}");
    assert!(rep["held_s"].as_f64().unwrap() > 1.0);
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 2, "{rows}");
    assert!(std::fs::read(&plot).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn a_malformed_exercise_is_named_with_its_line() {
    let bad = scratch("bad-exercise.ron");
    std::fs::write(&bad, "(\n  name: \"Reach\",\n  angle: Wrist,\n)").unwrap();
    let out = limbfuse(&[
        "exercise",
        "--exercise",
        bad.to_str().unwrap(),
        "--session",
        SESSION,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad-exercise.ron:3") && err.contains("angle"),
        "{err}"
    );
}
