//! `limbfuse exercise`: an exercise counted over a recorded session, with its report.

use std::path::Path;

use limbfuse::exercise::{Posture, RepetitionCounter};
use limbfuse::fusion::LimbTracker;
use limbfuse::{SensorEvent, Side};
use limbfuse_io::session::read_session;
use serde_json::json;

use crate::sessions::parse_method;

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
    let mut tracker = LimbTracker::new(
        method,
        &session_data.header.config,
        &session_data.header.devices,
    );
    let mut counter = RepetitionCounter::new(config);
    for event in &session_data.events {
        tracker.process(event);
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        // The trunk from the frame, the arms as fused.
        let mut posture = Posture::from_frame(frame);
        for (side, arm) in [
            (Side::Left, &mut posture.left),
            (Side::Right, &mut posture.right),
        ] {
            if let Some(pose) = tracker.arm(side) {
                *arm = [pose.shoulder, pose.elbow, pose.wrist];
            }
        }
        counter.update(frame.timestamp, &posture);
    }
    let result = counter.report();
    if let Some(csv) = report.csv {
        std::fs::write(csv, limbfuse_io::exercise::report_csv(&result))
            .map_err(|e| format!("{}: cannot write the report: {e}", csv.display()))?;
    }
    if let Some(plot) = report.plot {
        limbfuse_io::exercise::report_figure(&result)
            .save(plot)
            .map_err(|e| e.to_string())?;
    }
    let counted = result.repetitions.iter().filter(|r| r.counted).count();
    if json {
        return Ok(json!({
            "exercise": result.exercise.name,
            "method": method.name(),
            "counted": counted,
            "target": result.exercise.repetitions,
            "range_of_motion_deg": result.range_of_motion_deg.map(|(lo, hi)| [lo, hi]),
            "repetitions": result.repetitions,
        })
        .to_string());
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
    Ok(out)
}
