//! `limbfuse eval broad`: orientation filters on the BROAD benchmark's recordings, scored with
//! BROAD's inclination error (heading ignored, as a 6-axis IMU cannot see it).

use std::path::{Path, PathBuf};

use limbfuse::LimbFuseConfig;
use limbfuse::glam::{DQuat, Quat};
use limbfuse::madgwick::{Madgwick, MadgwickConfig};
use limbfuse::vqf::{Vqf, VqfConfig};
use limbfuse_io::import::broad;
use limbfuse_io::session::SessionRecord;
use serde_json::json;

/// The filters `eval broad` can run: the paper's Madgwick (gain 0.033), our port of VQF with the
/// reference's parameters (accelerometer step every sample), and the limbfuse method's filter
/// (VQF with the default [`limbfuse::vqf::VqfConfig`]).
pub const FILTERS: [&str; 3] = ["madgwick", "vqf", "limbfuse"];

/// One of [`FILTERS`], ready to run.
enum Filter {
    Madgwick(Madgwick),
    Vqf(Box<Vqf>),
}

impl Filter {
    fn new(name: &str, config: &LimbFuseConfig) -> Filter {
        match name {
            "madgwick" => Filter::Madgwick(Madgwick::new(MadgwickConfig {
                gain: config.madgwick.gain,
            })),
            "vqf" => Filter::Vqf(Box::new(Vqf::new(VqfConfig {
                max_correction_rate_hz: f32::MAX,
                ..VqfConfig::default()
            }))),
            _ => Filter::Vqf(Box::new(Vqf::new(config.vqf))),
        }
    }

    /// The orientation after one sample; the first sample only starts the filter.
    fn update(&mut self, sample: &limbfuse::ImuSample, dt: Option<f64>) -> Quat {
        match (self, dt) {
            (Filter::Madgwick(m), None) => {
                m.level_from_accel(sample.accel);
                m.orientation()
            }
            (Filter::Madgwick(m), Some(dt)) => m.update(sample.gyro, sample.accel, dt as f32),
            // VQF levels itself from the first sample; it needs a period to start with.
            (Filter::Vqf(v), dt) => v.update(
                sample.gyro,
                sample.accel,
                dt.unwrap_or(BROAD_PERIOD_S) as f32,
            ),
        }
    }
}

/// BROAD's sampling period, s (285.714 Hz).
const BROAD_PERIOD_S: f64 = 1.0 / 285.714;

/// BROAD's inclination error between two sensor-to-earth orientations, degrees:
/// with `e = q_est ⊗ q_ref⁻¹`, `2·acos(min(1, √(e_w² + e_z²)))`.
pub fn inclination_error_deg(estimate: DQuat, reference: DQuat) -> f64 {
    let e = estimate.normalize() * reference.normalize().inverse();
    2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos().to_degrees()
}

/// Runs one filter online over a trial; returns the inclination RMSE over the scored rows.
fn score(records: &[SessionRecord], filter: &str, config: &LimbFuseConfig) -> f64 {
    let mut estimator = Filter::new(filter, config);
    let mut last_t: Option<f64> = None;
    let mut current = Quat::IDENTITY;
    let (mut sum_sq, mut n) = (0.0, 0usize);
    for record in records {
        match record {
            SessionRecord::Imu(sample) => {
                current = estimator.update(sample, last_t.map(|t| sample.timestamp - t));
                last_t = Some(sample.timestamp);
            }
            SessionRecord::Orientation(reference) if reference.scored => {
                let [w, x, y, z] = reference.orientation;
                let estimate = DQuat::from_xyzw(
                    current.x.into(),
                    current.y.into(),
                    current.z.into(),
                    current.w.into(),
                );
                let err = inclination_error_deg(estimate, DQuat::from_xyzw(x, y, z, w));
                sum_sq += err * err;
                n += 1;
            }
            _ => {}
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum_sq / n as f64).sqrt()
    }
}

fn trials(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: cannot read the folder: {e}", dir.display()))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .filter(|p| {
            std::fs::read_to_string(p)
                .ok()
                .and_then(|t| t.lines().next().map(|h| h.starts_with("t_s,gyr_x_rad_s")))
                .unwrap_or(false)
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!(
            "{}: no BROAD trial CSV files (t_s,gyr_x_rad_s,…) in the folder",
            dir.display()
        ));
    }
    Ok(files)
}

/// `limbfuse eval broad`.
pub fn eval_broad(dir: &Path, filter: &str, json: bool) -> Result<String, String> {
    let filters: Vec<&str> = if filter == "all" {
        FILTERS.to_vec()
    } else if FILTERS.contains(&filter) {
        vec![filter]
    } else {
        return Err(format!(
            "unknown filter {filter:?}; one of {}, or all",
            FILTERS.join(", ")
        ));
    };
    let config = LimbFuseConfig::default();
    let mut rows = Vec::new();
    for path in trials(dir)? {
        let imported = broad(&path).map_err(|e| e.to_string())?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let scores: Vec<(&str, f64)> = filters
            .iter()
            .map(|f| (*f, score(&imported.records, f, &config)))
            .collect();
        rows.push((name, scores));
    }
    let mean = |f: &str| {
        let values: Vec<f64> = rows
            .iter()
            .filter_map(|(_, s)| s.iter().find(|(n, _)| *n == f).map(|(_, v)| *v))
            .collect();
        values.iter().sum::<f64>() / values.len().max(1) as f64
    };
    if json {
        let trials: Vec<serde_json::Value> = rows
            .iter()
            .map(|(name, scores)| json!({"trial": name, "filters": scores.iter().map(|(f, v)| (f.to_string(), json!(v))).collect::<serde_json::Map<_, _>>()}))
            .collect();
        let means: serde_json::Map<String, serde_json::Value> = filters
            .iter()
            .map(|f| (f.to_string(), json!(mean(f))))
            .collect();
        return Ok(json!({"trials": trials, "mean": means}).to_string());
    }
    let mut out = format!("{:<46}", "trial");
    for f in &filters {
        out += &format!(" {f:>10}");
    }
    out += "\n";
    for (name, scores) in &rows {
        out += &format!("{name:<46}");
        for (_, v) in scores {
            out += &format!(" {v:>10.3}");
        }
        out += "\n";
    }
    out += &format!("{:<46}", "mean");
    for f in &filters {
        out += &format!(" {:>10.3}", mean(f));
    }
    out += "\n\nInclination RMSE in degrees over the `movement` rows (BROAD's error, heading ignored), each \
            filter run online in 6D (gyroscope + accelerometer) at the recording's rate.";
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inclination_ignores_heading_and_sees_tilt() {
        let reference = DQuat::from_rotation_x(0.2);
        let turned = DQuat::from_rotation_z(1.3) * reference;
        assert!(inclination_error_deg(turned, reference) < 1e-6);
        let tilted = DQuat::from_rotation_y(10f64.to_radians()) * reference;
        assert!((inclination_error_deg(tilted, reference) - 10.0).abs() < 1e-6);
    }

    #[test]
    fn a_still_tilted_sensor_scores_near_zero_and_a_folder_without_trials_is_an_error() {
        let dir = std::env::temp_dir().join(format!("limbfuse-broad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Tilted 20° about x, still: the accelerometer sees gravity in the sensor frame.
        let q = DQuat::from_rotation_x(20f64.to_radians());
        let g = q.inverse() * limbfuse::glam::DVec3::new(0.0, 0.0, 9.81);
        let mut text = String::from(
            "t_s,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,acc_x_m_s2,acc_y_m_s2,acc_z_m_s2,mag_x_uT,mag_y_uT,mag_z_uT,ref_qw,ref_qx,ref_qy,ref_qz,movement\n",
        );
        for i in 0..2000 {
            text += &format!(
                "{},1e-4,0,0,{},{},{},0,0,0,{},{},{},{},1\n",
                i as f64 * 0.0035,
                g.x,
                g.y,
                g.z,
                q.w,
                q.x,
                q.y,
                q.z
            );
        }
        std::fs::write(dir.join("01_still.csv"), text).unwrap();
        let out = eval_broad(&dir, "madgwick", true).unwrap();
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let rmse = v["mean"]["madgwick"].as_f64().unwrap();
        assert!(rmse < 0.1, "{rmse}");
        assert_eq!(v["trials"][0]["trial"], "01_still");
        assert!(
            eval_broad(&dir, "kalman", false)
                .unwrap_err()
                .contains("unknown filter")
        );
        let empty = dir.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        assert!(
            eval_broad(&empty, "all", false)
                .unwrap_err()
                .contains("no BROAD trial")
        );
    }
}
