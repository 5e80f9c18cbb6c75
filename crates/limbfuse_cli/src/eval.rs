//! `limbfuse eval`: the paper's Table 1 on the simulator, for every method, and the sweep over
//! distance and facing angle that shows where each method breaks.

use std::path::Path;

use limbfuse::LimbFuseConfig;
use limbfuse::Side;
use limbfuse::fusion::FusionMethod;
use limbfuse_eval::paper::{TABLE_1, limbfuse_below_both};
use limbfuse_eval::stats::percent_change;
use limbfuse_io::plot::{Chart, Figure, Series};
use limbfuse_sim::eval::{
    ArmResult, ArmsWithImus, JointError, MethodResult, PaperConditions, SweepPoint, TrunkCondition,
    run_paper, run_sweep,
};
use limbfuse_sim::imu::SensorMounting;
use limbfuse_sim::protocol::CalibrationPose;
use serde_json::json;

const EXPLANATION: &str = "Errors in metres: the Euclidean distance from the true joint at each \
Kinect frame, both arms; mean over all frames of the 20 sequences (4 moves x 5 repetitions); \
std = standard deviation of the 20 per-sequence means. Change against kalkbrenner. Per arm: the \
same mean over one arm's frames. n/a: the method gave no pose for that arm (or for any arm) on \
any scored frame.";

/// The `eval paper` flags that name a choice, as typed on the command line.
pub struct PaperFlags<'a> {
    /// `--trunk-motion`: absent, or `standing` (also when given alone), `seated` or `off`.
    pub trunk_motion: Option<&'a str>,
    /// `--imus`.
    pub imus: &'a str,
    /// `--calibration-pose`.
    pub calibration_pose: &'a str,
    /// `--mounting`: absent, `aligned` or `random`.
    pub mounting: Option<&'a str>,
}

impl PaperFlags<'_> {
    /// `base` with these choices, or an error naming the flag and the value it got.
    pub fn conditions(&self, base: PaperConditions) -> Result<PaperConditions, String> {
        let trunk_motion = match self.trunk_motion {
            None | Some("off") => TrunkCondition::Off,
            Some("standing") => TrunkCondition::Standing,
            Some("seated") => TrunkCondition::Seated,
            Some(other) => {
                return Err(format!(
                    "--trunk-motion must be standing or seated (alone it means standing), got {other:?}"
                ));
            }
        };
        let imus = match self.imus {
            "both" => ArmsWithImus::Both,
            "left" => ArmsWithImus::Left,
            "right" => ArmsWithImus::Right,
            "none" => ArmsWithImus::None,
            other => {
                return Err(format!(
                    "--imus must be both, left, right or none, got {other:?}"
                ));
            }
        };
        let calibration_pose = match self.calibration_pose {
            "tpose" => CalibrationPose::Tpose,
            "down" => CalibrationPose::Down,
            other => {
                return Err(format!(
                    "--calibration-pose must be tpose or down, got {other:?}"
                ));
            }
        };
        let mounting = match self.mounting {
            None => None,
            Some("aligned") => Some(SensorMounting::Aligned),
            Some("random") => Some(SensorMounting::Random),
            Some(other) => {
                return Err(format!(
                    "--mounting must be aligned or random, got {other:?}"
                ));
            }
        };
        Ok(PaperConditions {
            trunk_motion,
            imus,
            calibration_pose,
            mounting,
            ..base
        })
    }
}

fn validate(conditions: &PaperConditions) -> Result<(), String> {
    if !(0.5..=6.0).contains(&conditions.distance_m) {
        return Err(format!(
            "--distance must be between 0.5 and 6 m, got {}",
            conditions.distance_m
        ));
    }
    if !(-90.0..=90.0).contains(&conditions.facing_deg) {
        return Err(format!(
            "--facing must be between -90 and 90 degrees, got {}",
            conditions.facing_deg
        ));
    }
    if !(0.0..=0.3).contains(&conditions.kinect_latency_s) {
        return Err(format!(
            "--kinect-latency must be between 0 and 0.3 s, got {}",
            conditions.kinect_latency_s
        ));
    }
    if !(10.0..=1000.0).contains(&conditions.imu_rate_hz) {
        return Err(format!(
            "--imu-rate must be between 10 and 1000 Hz, got {}",
            conditions.imu_rate_hz
        ));
    }
    Ok(())
}

fn joint_json(e: &JointError) -> serde_json::Value {
    json!({"mean_m": e.mean_m, "std_m": e.std_m})
}

/// A joint's figures, `null` where there are none.
fn joint_or_null(
    arm: Option<&ArmResult>,
    pick: fn(&ArmResult) -> &JointError,
) -> serde_json::Value {
    arm.map_or(serde_json::Value::Null, |a| joint_json(pick(a)))
}

fn arm_json(arm: Option<&ArmResult>) -> serde_json::Value {
    match arm {
        Some(_) => json!({
            "elbow": joint_or_null(arm, |a| &a.elbow),
            "wrist": joint_or_null(arm, |a| &a.wrist),
        }),
        None => serde_json::Value::Null,
    }
}

fn methods_json(results: &[MethodResult]) -> serde_json::Value {
    results
        .iter()
        .map(|r| {
            json!({
                "name": r.method.name(),
                "applicable": r.is_applicable(),
                "elbow": joint_or_null(r.total.as_ref(), |a| &a.elbow),
                "wrist": joint_or_null(r.total.as_ref(), |a| &a.wrist),
                "arms": {
                    "left": arm_json(r.arm(Side::Left)),
                    "right": arm_json(r.arm(Side::Right)),
                },
            })
        })
        .collect()
}

/// `value` against `baseline` as a signed percentage, `n/a` where there is none.
fn change(value: Option<f64>, baseline: Option<f64>) -> String {
    match value.zip(baseline).and_then(|(v, b)| percent_change(v, b)) {
        Some(c) => format!("{c:+.1}%"),
        None => "n/a".into(),
    }
}

/// A figure in a table cell of `width`, `n/a` where there is none.
fn cell(value: Option<f64>, width: usize) -> String {
    match value {
        Some(v) => format!("{v:>width$.4}"),
        None => format!("{:>width$}", "n/a"),
    }
}

/// Mean elbow and wrist error of a result, if it has figures.
fn means(arm: Option<&ArmResult>) -> (Option<f64>, Option<f64>) {
    (arm.map(|a| a.elbow.mean_m), arm.map(|a| a.wrist.mean_m))
}

fn describe(conditions: &PaperConditions) -> String {
    let trunk = match conditions.trunk_motion {
        TrunkCondition::Off => "trunk still",
        TrunkCondition::Standing => "trunk moving (standing)",
        TrunkCondition::Seated => "trunk moving (seated)",
    };
    let imus = match conditions.imus {
        ArmsWithImus::Both => "IMUs on both arms",
        ArmsWithImus::Left => "IMUs on the left arm only",
        ArmsWithImus::Right => "IMUs on the right arm only",
        ArmsWithImus::None => "no IMUs",
    };
    let calibration = match conditions.calibration_pose {
        CalibrationPose::Tpose => "calibrated in T-pose",
        CalibrationPose::Down => "calibrated with the arms down",
    };
    let mounting = match conditions.mounting {
        None => "",
        Some(SensorMounting::Aligned) => {
            ", IMUs strapped along the bone, arms dropped and raised after calibration"
        }
        Some(SensorMounting::Random) => {
            ", IMUs worn at random (limbfuse finds the mounting from the arms dropped and raised after calibration)"
        }
    };
    format!(
        "{trunk}, Kinect latency {:.0} ms, {imus}, {calibration}{mounting}",
        conditions.kinect_latency_s * 1000.0
    )
}

/// `limbfuse eval paper`, with the default configuration or one read from a RON file.
pub fn paper(
    conditions: PaperConditions,
    config: Option<&Path>,
    json: bool,
) -> Result<String, String> {
    validate(&conditions)?;
    let config = match config {
        Some(path) => limbfuse_io::config::load_config(path).map_err(|e| e.to_string())?,
        None => LimbFuseConfig::default(),
    };
    let results = run_paper(&conditions, &config);
    if json {
        return Ok(json!({
            "protocol": "paper",
            "seed": conditions.seed,
            "distance_m": conditions.distance_m,
            "facing_deg": conditions.facing_deg,
            "imu_rate_hz": conditions.imu_rate_hz,
            "trunk_motion": conditions.trunk_motion.name(),
            "kinect_latency_s": conditions.kinect_latency_s,
            "imus": conditions.imus.name(),
            "calibration_pose": conditions.calibration_pose.name(),
            "mounting": conditions.mounting.map(|m| match m {
                SensorMounting::Aligned => "aligned",
                SensorMounting::Random => "random",
            }),
            "methods": methods_json(&results),
        })
        .to_string());
    }
    let baseline = results
        .iter()
        .find(|r| r.method == FusionMethod::Kalkbrenner)
        .copied()
        .ok_or("the kalkbrenner method is missing")?;
    let (base_elbow, base_wrist) = means(baseline.total.as_ref());
    let mut out = format!(
        "limbfuse eval paper: simulated protocol, seed {}, distance {:.2} m, facing {}°, IMUs at {} Hz\n{}\n\n",
        conditions.seed,
        conditions.distance_m,
        conditions.facing_deg,
        conditions.imu_rate_hz,
        describe(&conditions)
    );
    out += &format!(
        "{:<18} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9}\n",
        "method", "elbow", "elbow std", "wrist", "wrist std", "elbow Δ", "wrist Δ"
    );
    for r in &results {
        let total = r.total.as_ref();
        let (elbow, wrist) = means(total);
        out += &format!(
            "{:<18} {} {} {} {} {:>9} {:>9}\n",
            r.method.name(),
            cell(elbow, 10),
            cell(total.map(|t| t.elbow.std_m), 10),
            cell(wrist, 10),
            cell(total.map(|t| t.wrist.std_m), 10),
            change(elbow, base_elbow),
            change(wrist, base_wrist),
        );
    }
    out += &format!(
        "\nper arm, mean error:\n{:<18} {:>11} {:>11} {:>11} {:>11}\n",
        "method", "left elbow", "left wrist", "right elbow", "right wrist"
    );
    for r in &results {
        let (le, lw) = means(r.arm(Side::Left));
        let (re, rw) = means(r.arm(Side::Right));
        out += &format!(
            "{:<18} {} {} {} {}\n",
            r.method.name(),
            cell(le, 11),
            cell(lw, 11),
            cell(re, 11),
            cell(rw, 11)
        );
    }
    out += "\nthe paper's Table 1 (its own hardware and subjects):\n";
    for row in TABLE_1 {
        out += &format!(
            "{:<18} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>9} {:>9}\n",
            row.method.name(),
            row.elbow.mean_m,
            row.elbow.std_m,
            row.wrist.mean_m,
            row.wrist.std_m,
            change(Some(row.elbow.mean_m), Some(TABLE_1[0].elbow.mean_m)),
            change(Some(row.wrist.mean_m), Some(TABLE_1[0].wrist.mean_m))
        );
    }
    out += "\n";
    out += EXPLANATION;
    Ok(out)
}

/// Distances and facing angles of `limbfuse eval sweep`.
pub const SWEEP_DISTANCES_M: [f64; 7] = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0];
/// Facing angles of `limbfuse eval sweep`, degrees.
pub const SWEEP_FACINGS_DEG: [f64; 8] = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0];

/// `limbfuse eval sweep`.
pub fn sweep(base: PaperConditions, json: bool, plot: Option<&Path>) -> Result<String, String> {
    validate(&base)?;
    if let Some(path) = plot {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("svg") | Some("png")) {
            return Err(format!(
                "{}: the plot's file name must end in .svg or .png",
                path.display()
            ));
        }
    }
    let points = run_sweep(
        &base,
        &SWEEP_DISTANCES_M,
        &SWEEP_FACINGS_DEG,
        &LimbFuseConfig::default(),
    );
    if let Some(path) = plot {
        figure(&points).save(path).map_err(|e| e.to_string())?;
    }
    if json {
        let rows: Vec<serde_json::Value> = points
            .iter()
            .map(|p| {
                json!({
                    "distance_m": p.conditions.distance_m,
                    "facing_deg": p.conditions.facing_deg,
                    "methods": methods_json(&p.results),
                })
            })
            .collect();
        return Ok(json!({"protocol": "paper", "seed": base.seed, "imu_rate_hz": base.imu_rate_hz, "points": rows}).to_string());
    }
    let mut out = format!(
        "limbfuse eval sweep: simulated protocol, seed {}, IMUs at {} Hz; mean error in metres, elbow / wrist\n\n",
        base.seed, base.imu_rate_hz
    );
    out += &format!("{:>6} {:>6}", "dist", "facing");
    for m in FusionMethod::ALL {
        out += &format!(" {:>17}", m.name());
    }
    out += "\n";
    for p in &points {
        out += &format!(
            "{:>6.1} {:>6.0}",
            p.conditions.distance_m, p.conditions.facing_deg
        );
        for r in &p.results {
            let (elbow, wrist) = means(r.total.as_ref());
            out += &format!(" {}/{:<8}", cell(elbow, 8), cell(wrist, 0));
        }
        out += "\n";
    }
    let beaten = points
        .iter()
        .filter(|p| limbfuse_below_both(&p.results))
        .count();
    out += &format!(
        "\nlimbfuse is below both kalkbrenner and compensated, elbow and wrist, at {beaten} of {} points.\n",
        points.len()
    );
    if let Some(path) = plot {
        out += &format!("plot written to {}\n", path.display());
    }
    out += EXPLANATION;
    Ok(out)
}

/// Four panels: elbow and wrist error against distance (facing 0°) and against facing (2 m).
fn figure(points: &[SweepPoint]) -> Figure {
    let panel = |joint: &str, by_distance: bool| {
        let series = FusionMethod::ALL
            .iter()
            .map(|&m| Series {
                name: m.name().to_string(),
                points: points
                    .iter()
                    .filter(|p| {
                        if by_distance {
                            p.conditions.facing_deg == 0.0
                        } else {
                            p.conditions.distance_m == 2.0
                        }
                    })
                    .filter_map(|p| {
                        let r = p.results.iter().find(|r| r.method == m)?.total?;
                        let x = if by_distance {
                            p.conditions.distance_m
                        } else {
                            p.conditions.facing_deg
                        };
                        let e = if joint == "elbow" {
                            r.elbow.mean_m
                        } else {
                            r.wrist.mean_m
                        };
                        Some((x, e))
                    })
                    .collect(),
            })
            .collect();
        Chart {
            title: if by_distance {
                format!("{joint} error against distance, facing 0°")
            } else {
                format!("{joint} error against facing angle, 2.0 m")
            },
            x_label: if by_distance {
                "distance (m)".into()
            } else {
                "facing angle (°)".into()
            },
            y_label: "mean error (m)".into(),
            series,
        }
    };
    Figure {
        title: "limbfuse eval sweep: where each method breaks".into(),
        charts: vec![
            panel("elbow", true),
            panel("wrist", true),
            panel("elbow", false),
            panel("wrist", false),
        ],
        columns: 2,
    }
}
