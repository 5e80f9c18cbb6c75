//! Exercise files (`assets/exercises/*.ron`) and the session report an exercise leaves: a CSV of
//! every repetition and a plot of the angle over time with the targets.
//!
//! An exercise file names only what differs from [`ExerciseConfig`]'s defaults:
//!
//! ```ron
//! (
//!     name: "Elbow flexion",
//!     angle: ElbowFlexion,
//!     side: Left,
//!     start_deg: 30.0,
//!     target_deg: 110.0,
//!     hold_s: 1.0,
//!     repetitions: 12,
//!     max_trunk_lean_deg: 10.0,
//! )
//! ```
//!
//! A malformed file is an error naming the file, the line and the field, as config files are.

use std::fmt::Write as _;
use std::path::Path;

use limbfuse::exercise::{ExerciseConfig, ExerciseReport};

use crate::FileError;
use crate::config::{ConfigFileError, parse_validated, read_text};
use crate::plot::{Chart, Figure, Series};

/// Parses and validates an exercise from RON text; `origin` names it in errors.
///
/// # Errors
///
/// A [`ConfigFileError`] with the line and the field: unknown field, wrong type, value out of
/// range.
///
/// ```
/// use limbfuse_io::exercise::parse_exercise;
///
/// let exercise = parse_exercise("(name: \"Reach\", target_deg: 120.0)", "inline")?;
/// assert_eq!(exercise.target_deg, 120.0);
///
/// let err = parse_exercise("(\n  target_deg: 10.0,\n  start_deg: 20.0,\n)", "reach.ron").unwrap_err();
/// assert_eq!((err.line, err.field.as_deref()), (Some(2), Some("target_deg")));
/// # Ok::<(), limbfuse_io::config::ConfigFileError>(())
/// ```
pub fn parse_exercise(text: &str, origin: &str) -> Result<ExerciseConfig, ConfigFileError> {
    parse_validated(text, origin, ExerciseConfig::validate)
}

/// Reads, parses and validates the exercise file at `path`.
///
/// # Errors
///
/// As [`parse_exercise`], or the file cannot be read.
pub fn load_exercise(path: impl AsRef<Path>) -> Result<ExerciseConfig, ConfigFileError> {
    let path = path.as_ref();
    parse_exercise(&read_text(path)?, &path.display().to_string())
}

/// The report's CSV: one row per attempt.
pub fn report_csv(report: &ExerciseReport) -> String {
    let mut out = String::from(
        "number,counted,start_s,end_s,peak_deg,held_s,max_trunk_lean_deg,compensated\n",
    );
    for r in &report.repetitions {
        let _ = writeln!(
            out,
            "{},{},{:.3},{:.3},{:.1},{:.2},{:.1},{}",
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
    out
}

/// The report's plot: the angle over time, with the start and target angles.
pub fn report_figure(report: &ExerciseReport) -> Figure {
    let e = &report.exercise;
    let (t0, t1) = match (report.angle_deg.first(), report.angle_deg.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (0.0, 1.0),
    };
    let level = |name: String, deg: f32| Series {
        name,
        points: vec![(t0, f64::from(deg)), (t1, f64::from(deg))],
    };
    let counted = report.repetitions.iter().filter(|r| r.counted).count();
    Figure {
        title: format!("{}: {counted} of {} repetitions", e.name, e.repetitions),
        charts: vec![Chart {
            title: format!("{:?} ({:?} arm)", e.angle, e.side),
            x_label: "time (s)".into(),
            y_label: "angle (deg)".into(),
            series: vec![
                Series {
                    name: "angle".into(),
                    points: report
                        .angle_deg
                        .iter()
                        .map(|(t, a)| (*t, f64::from(*a)))
                        .collect(),
                },
                level(format!("target {:.0}", e.target_deg), e.target_deg),
                level(format!("start {:.0}", e.start_deg), e.start_deg),
            ],
        }],
        columns: 1,
    }
}

/// Writes the report: the CSV to `csv` and the plot to `plot` (`.png` or `.svg`).
///
/// # Errors
///
/// A file that cannot be written, named.
pub fn write_report(
    report: &ExerciseReport,
    csv: impl AsRef<Path>,
    plot: impl AsRef<Path>,
) -> Result<(), FileError> {
    let csv = csv.as_ref();
    std::fs::write(csv, report_csv(report))
        .map_err(|e| FileError::new(csv, format!("cannot write the report: {e}")))?;
    report_figure(report).save(plot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::exercise::{Posture, RepetitionCounter};
    use limbfuse::glam::Vec3;

    #[test]
    fn errors_name_the_line_and_field() {
        let err = parse_exercise("(\n  name: \"x\",\n  hold: 2.0,\n)", "x.ron").unwrap_err();
        assert_eq!(err.line, Some(3));
        assert_eq!(err.field.as_deref(), Some("hold"));
        assert!(err.to_string().starts_with("x.ron:3"), "{err}");
        let err = parse_exercise("(repetitions: \"ten\")", "x.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("repetitions"));
        let err = parse_exercise("(angle: Wrist)", "x.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("angle"));
    }

    #[test]
    fn shipped_exercises_load() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/exercises");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let exercise = load_exercise(&path).unwrap_or_else(|e| panic!("{e}"));
            names.push(exercise.name);
        }
        names.sort();
        assert_eq!(
            names,
            ["Elbow flexion", "Shoulder abduction", "Shoulder flexion"]
        );
    }

    #[test]
    fn a_report_has_a_row_per_attempt_and_a_plot() {
        let mut counter = RepetitionCounter::new(ExerciseConfig {
            hold_s: 0.5,
            ..ExerciseConfig::default()
        });
        for i in 0..400 {
            let t = f64::from(i) / 100.0;
            let up = (1.0..2.0).contains(&t);
            let arm = if up {
                Vec3::new(0.3, 0.02, 0.0)
            } else {
                Vec3::new(0.0, -0.3, 0.0)
            };
            counter.update(t, &Posture::upright_with_right_arm(arm));
        }
        let report = counter.report();
        let csv = report_csv(&report);
        assert_eq!(csv.lines().count(), 2, "{csv}");
        assert!(csv.lines().nth(1).unwrap().starts_with("1,true,1.000,"));
        let dir = std::env::temp_dir().join(format!("limbfuse-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_report(&report, dir.join("r.csv"), dir.join("r.png")).unwrap();
        let png = std::fs::read(dir.join("r.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let err = write_report(&report, dir.join("r.csv"), dir.join("r.jpg")).unwrap_err();
        assert!(err.to_string().contains("r.jpg"));
    }
}
