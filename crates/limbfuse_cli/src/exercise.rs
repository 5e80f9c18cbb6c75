//! `limbfuse exercise`: an exercise counted over a recorded session, with its report.

use std::path::Path;

use limbfuse_eval::exercise::count_session;
use limbfuse_eval::session::has_several_people;
use limbfuse_io::session::read_session;
use serde_json::json;

use crate::sessions::{describe_bodies, describe_changes, parse_method};

/// Where the report goes.
pub struct ReportFiles<'a> {
    /// One row per attempt.
    pub csv: Option<&'a Path>,
    /// The angle over time (`.png` or `.svg`).
    pub plot: Option<&'a Path>,
}

/// `limbfuse exercise --exercise FILE --session FILE`.
pub fn run_exercise(
    exercise: &Path,
    session: &Path,
    method: Option<&str>,
    report: ReportFiles<'_>,
    json: bool,
) -> Result<String, String> {
    let config = limbfuse_io::exercise::load_exercise(exercise).map_err(|e| e.to_string())?;
    let session_data = read_session(session).map_err(|e| e.to_string())?;
    for warning in &session_data.warnings {
        eprintln!("warning: {warning}");
    }
    let method = match method {
        Some(name) => parse_method(name)?,
        None => session_data.header.config.fusion.method,
    };
    // Counted on the player, the wearer of IMU set 0, as an app's rehab screen counts them.
    let count = count_session(&session_data, method, config);
    let result = &count.report;
    if let Some(csv) = report.csv {
        std::fs::write(csv, limbfuse_io::exercise::report_csv(result))
            .map_err(|e| format!("{}: cannot write the report: {e}", csv.display()))?;
    }
    if let Some(plot) = report.plot {
        limbfuse_io::exercise::report_figure(result)
            .save(plot)
            .map_err(|e| e.to_string())?;
    }
    let counted = result.repetitions.iter().filter(|r| r.counted).count();
    let routed = has_several_people(&session_data);
    if json {
        let mut out = json!({
            "exercise": result.exercise.name,
            "method": method.name(),
            "counted": counted,
            "target": result.exercise.repetitions,
            "range_of_motion_deg": result.range_of_motion_deg.map(|(lo, hi)| [lo, hi]),
            "repetitions": result.repetitions,
        });
        // Only where somebody else could have been counted, so one person's output is as it was.
        if routed {
            out["player"] = json!({"imu_set": 0, "frames": count.frames, "bodies": count.bodies});
        }
        return Ok(out.to_string());
    }
    let mut out = format!(
        "{} on {} ({}): {counted} of {} repetitions counted",
        result.exercise.name,
        session.display(),
        method.name(),
        result.exercise.repetitions
    );
    if let Some((lo, hi)) = result.range_of_motion_deg {
        out += &format!(", range of motion {lo:.0}–{hi:.0}°");
    }
    out += "\n\n  #  counted   start s     end s   peak °   held s   lean °  compensated\n";
    for r in &result.repetitions {
        out += &format!(
            "{:>3}  {:>7}  {:>8.2}  {:>8.2}  {:>7.1}  {:>7.2}  {:>7.1}  {}\n",
            r.number,
            r.counted,
            r.start_s,
            r.end_s,
            r.peak_deg,
            r.held_s,
            r.max_trunk_lean_deg,
            r.compensated
        );
    }
    if routed {
        out += &format!(
            "\ncounted on the player (the wearer of IMU set 0): {} skeleton frames, {}\n\
             people in view (the router's changes):\n{}\n",
            count.frames,
            describe_bodies(&count.bodies),
            describe_changes(&count.changes)
        );
    }
    Ok(out)
}
