//! `limbfuse eval`: the paper's Table 1 on the simulator, for every method, and the sweep over
//! distance and facing angle that shows where each method breaks.

use std::path::Path;

use limbfuse::LimbFuseConfig;
use limbfuse::fusion::FusionMethod;
use limbfuse_io::plot::{Chart, Figure, Series};
use limbfuse_sim::eval::{
    JointError, MethodResult, PaperConditions, SweepPoint, run_paper, run_sweep,
};
use serde_json::json;

/// The paper's Table 1, metres: (method, elbow mean, elbow std, wrist mean, wrist std).
const TABLE_1: [(&str, f64, f64, f64, f64); 2] = [
    ("kalkbrenner", 0.029, 0.006, 0.036, 0.010),
    ("compensated", 0.026, 0.005, 0.032, 0.009),
];

const EXPLANATION: &str = "Errors in metres: the Euclidean distance from the true joint at each \
Kinect frame, both arms; mean over all frames of the 20 sequences (4 moves x 5 repetitions); \
std = standard deviation of the 20 per-sequence means. Change against kalkbrenner.";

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

fn methods_json(results: &[MethodResult]) -> serde_json::Value {
    results
        .iter()
        .map(|r| json!({"name": r.method.name(), "elbow": joint_json(&r.elbow), "wrist": joint_json(&r.wrist)}))
        .collect()
}

fn change(value: f64, baseline: f64) -> String {
    format!("{:+.1}%", 100.0 * (value - baseline) / baseline)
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
            "methods": methods_json(&results),
        })
        .to_string());
    }
    let baseline = results
        .iter()
        .find(|r| r.method == FusionMethod::Kalkbrenner)
        .copied()
        .ok_or("the kalkbrenner method is missing")?;
    let mut out = format!(
        "limbfuse eval paper: simulated protocol, seed {}, distance {:.2} m, facing {}°, IMUs at {} Hz\n\n",
        conditions.seed, conditions.distance_m, conditions.facing_deg, conditions.imu_rate_hz
    );
    out += &format!(
        "{:<18} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9}\n",
        "method", "elbow", "elbow std", "wrist", "wrist std", "elbow Δ", "wrist Δ"
    );
    for r in &results {
        out += &format!(
            "{:<18} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>9} {:>9}\n",
            r.method.name(),
            r.elbow.mean_m,
            r.elbow.std_m,
            r.wrist.mean_m,
            r.wrist.std_m,
            change(r.elbow.mean_m, baseline.elbow.mean_m),
            change(r.wrist.mean_m, baseline.wrist.mean_m),
        );
    }
    out += "\nthe paper's Table 1 (its own hardware and subjects):\n";
    for (name, em, es, wm, ws) in TABLE_1 {
        out += &format!(
            "{:<18} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>9} {:>9}\n",
            name,
            em,
            es,
            wm,
            ws,
            change(em, TABLE_1[0].1),
            change(wm, TABLE_1[0].3)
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
            out += &format!(" {:>8.4}/{:<8.4}", r.elbow.mean_m, r.wrist.mean_m);
        }
        out += "\n";
    }
    let beaten = points
        .iter()
        .filter(|p| {
            let get = |m| p.results.iter().find(|r| r.method == m);
            match (
                get(FusionMethod::Limbfuse),
                get(FusionMethod::Kalkbrenner),
                get(FusionMethod::Compensated),
            ) {
                (Some(l), Some(k), Some(c)) => {
                    l.elbow.mean_m < k.elbow.mean_m.min(c.elbow.mean_m)
                        && l.wrist.mean_m < k.wrist.mean_m.min(c.wrist.mean_m)
                }
                _ => false,
            }
        })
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
                        let r = p.results.iter().find(|r| r.method == m)?;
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
