//! `limbfuse eval keraal`: Kinect v2 arm-segment directions against Vicon on KERAAL recordings,
//! raw and after each joint filter. The scoring is [`limbfuse_eval::keraal`]; this formats it.

use std::path::Path;

use limbfuse_eval::keraal::{FIT_PAIRS, SEGMENTS, SegmentScore, evaluate_folder, joint_filters};
use serde_json::json;

/// `limbfuse eval keraal`.
pub fn eval_keraal(dir: &Path, json: bool) -> Result<String, String> {
    let evaluation = evaluate_folder(dir).map_err(|e| e.to_string())?;
    let exercises = &evaluation.exercises;
    let names: Vec<&str> = joint_filters().iter().map(|(n, _)| *n).collect();
    let mean_over =
        |f: usize, s: usize, pick: fn(&SegmentScore) -> f64| evaluation.mean(f, s, pick);
    if json {
        let exercises_json: Vec<serde_json::Value> = exercises
            .iter()
            .map(|e| {
                let filters: serde_json::Map<String, serde_json::Value> = e
                    .filters
                    .iter()
                    .map(|(name, scores)| {
                        let segments: serde_json::Map<String, serde_json::Value> = SEGMENTS
                            .iter()
                            .zip(scores)
                            .map(|(segment, s)| {
                                (
                                    segment.name.to_string(),
                                    json!({"error_mean_deg": s.error.mean, "error_rms_deg": s.error.rms, "jitter_deg": s.jitter_deg, "noise_deg": s.noise_deg}),
                                )
                            })
                            .collect();
                        (name.to_string(), serde_json::Value::Object(segments))
                    })
                    .collect();
                json!({"exercise": e.name, "fit_residual_m": e.fit_residual_m, "vicon_jitter_deg": e.vicon_jitter_deg, "filters": filters})
            })
            .collect();
        let mean: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .enumerate()
            .map(|(f, name)| {
                let error = evaluation.mean_over_segments(f, |x| x.error.mean);
                let jitter = evaluation.mean_over_segments(f, |x| x.jitter_deg);
                let noise = evaluation.mean_over_segments(f, |x| x.noise_deg);
                (
                    name.to_string(),
                    json!({"error_mean_deg": error, "jitter_deg": jitter, "noise_deg": noise}),
                )
            })
            .collect();
        return Ok(json!({"exercises": exercises_json, "mean": mean}).to_string());
    }
    let mut out = String::new();
    for e in exercises {
        out += &format!(
            "{}: rigid fit residual {:.3} m over {} point pairs per frame\n",
            e.name,
            e.fit_residual_m,
            FIT_PAIRS.len()
        );
    }
    out += &format!("\n{:<18}", "error (mean °)");
    for name in &names {
        out += &format!(" {name:>9}");
    }
    out += &format!(" {:>9}\n", "");
    for (s, segment) in SEGMENTS.iter().enumerate() {
        out += &format!("{:<18}", segment.name);
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, |x| x.error.mean));
        }
        out += "\n";
    }
    out += &format!("\n{:<18}", "jitter (°/frame)");
    for name in &names {
        out += &format!(" {name:>9}");
    }
    out += &format!(" {:>9}\n", "vicon");
    for (s, segment) in SEGMENTS.iter().enumerate() {
        out += &format!("{:<18}", segment.name);
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, |x| x.jitter_deg));
        }
        out += &format!(" {:>9.2}\n", evaluation.mean_vicon_jitter(s));
    }
    out += &format!("\n{:<18}", "noise (°/frame)");
    for name in &names {
        out += &format!(" {name:>9}");
    }
    out += "\n";
    for (s, segment) in SEGMENTS.iter().enumerate() {
        out += &format!("{:<18}", segment.name);
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, |x| x.noise_deg));
        }
        out += "\n";
    }
    out += "\nDirection error: angle between Kinect's bone (after each joint filter) and the Vicon \
            target's fitted bone axis, mean over the frames inside Vicon's interval, then over the \
            exercises. Jitter: mean angle between consecutive frames' directions; Vicon's column is \
            the true motion at the same instants. Noise: mean change of (Kinect − Vicon direction) between \
            consecutive frames, the jitter with the motion taken out.";
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_without_pairs_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("limbfuse-keraal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = eval_keraal(&dir, false).unwrap_err();
        assert!(
            err.contains("no KERAAL pairs") && err.contains("limbfuse-keraal"),
            "{err}"
        );
    }
}
