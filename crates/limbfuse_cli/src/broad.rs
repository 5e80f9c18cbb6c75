//! `limbfuse eval broad`: orientation filters on the BROAD benchmark's recordings, scored with
//! BROAD's inclination error. The scoring is [`limbfuse_eval::broad`]; this formats it.

use std::path::Path;

use limbfuse::LimbFuseConfig;
use limbfuse_eval::broad::{BroadFilter, evaluate_folder, mean_score};
use serde_json::json;

/// `limbfuse eval broad`.
pub fn eval_broad(dir: &Path, filter: &str, json: bool) -> Result<String, String> {
    let filters: Vec<BroadFilter> = if filter == "all" {
        BroadFilter::ALL.to_vec()
    } else if let Some(f) = BroadFilter::from_name(filter) {
        vec![f]
    } else {
        let names: Vec<&str> = BroadFilter::ALL.iter().map(|f| f.name()).collect();
        return Err(format!(
            "unknown filter {filter:?}; one of {}, or all",
            names.join(", ")
        ));
    };
    let rows =
        evaluate_folder(dir, &filters, &LimbFuseConfig::default()).map_err(|e| e.to_string())?;
    if json {
        let trials: Vec<serde_json::Value> = rows
            .iter()
            .map(|t| json!({"trial": t.name, "filters": t.scores.iter().map(|(f, v)| (f.name().to_string(), json!(v))).collect::<serde_json::Map<_, _>>()}))
            .collect();
        let means: serde_json::Map<String, serde_json::Value> = filters
            .iter()
            .map(|&f| (f.name().to_string(), json!(mean_score(&rows, f))))
            .collect();
        return Ok(json!({"trials": trials, "mean": means}).to_string());
    }
    let mut out = format!("{:<46}", "trial");
    for f in &filters {
        out += &format!(" {:>10}", f.name());
    }
    out += "\n";
    for t in &rows {
        out += &format!("{:<46}", t.name);
        for (_, v) in &t.scores {
            out += &format!(" {v:>10.3}");
        }
        out += "\n";
    }
    out += &format!("{:<46}", "mean");
    for &f in &filters {
        out += &format!(" {:>10.3}", mean_score(&rows, f));
    }
    out += "\n\nInclination RMSE in degrees over the `movement` rows (BROAD's error, heading ignored), each \
            filter run online in 6D (gyroscope + accelerometer) at the recording's rate.";
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_tilted_sensor_scores_near_zero_and_a_folder_without_trials_is_an_error() {
        let dir = std::env::temp_dir().join(format!("limbfuse-broad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Tilted 20° about x, still: the accelerometer sees gravity in the sensor frame.
        let q = limbfuse::glam::DQuat::from_rotation_x(20f64.to_radians());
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
