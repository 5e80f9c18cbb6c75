//! Orientation filters on the BROAD benchmark's recordings, scored with BROAD's inclination
//! error (heading ignored, as a 6-axis IMU cannot see it) (`limbfuse eval broad`).

use std::path::{Path, PathBuf};

use limbfuse::glam::{DQuat, Quat};
use limbfuse::madgwick::{Madgwick, MadgwickConfig};
use limbfuse::vqf::{Vqf, VqfConfig};
use limbfuse::{ImuSample, LimbFuseConfig};
use limbfuse_io::import::broad;
use limbfuse_io::session::SessionRecord;

use crate::EvalError;
use crate::stats::mean;

/// BROAD's sampling period, s (285.714 Hz).
pub const BROAD_PERIOD_S: f64 = 1.0 / 285.714;

/// An orientation filter the BROAD evaluation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BroadFilter {
    /// The paper's Madgwick, at the configuration's gain (0.033 by default).
    Madgwick,
    /// Our port of VQF with the reference's parameters (an accelerometer step every sample).
    Vqf,
    /// The limbfuse method's filter: VQF with the configuration's [`VqfConfig`].
    Limbfuse,
}

impl BroadFilter {
    /// Every filter, in the order the evaluation reports them.
    pub const ALL: [BroadFilter; 3] = [
        BroadFilter::Madgwick,
        BroadFilter::Vqf,
        BroadFilter::Limbfuse,
    ];

    /// Its name: `madgwick`, `vqf` or `limbfuse`.
    pub fn name(self) -> &'static str {
        match self {
            BroadFilter::Madgwick => "madgwick",
            BroadFilter::Vqf => "vqf",
            BroadFilter::Limbfuse => "limbfuse",
        }
    }

    /// The filter of that [`BroadFilter::name`].
    pub fn from_name(name: &str) -> Option<BroadFilter> {
        BroadFilter::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// A [`BroadFilter`], running.
enum Estimator {
    Madgwick(Madgwick),
    Vqf(Box<Vqf>),
}

impl Estimator {
    fn new(filter: BroadFilter, config: &LimbFuseConfig) -> Estimator {
        match filter {
            BroadFilter::Madgwick => Estimator::Madgwick(Madgwick::new(MadgwickConfig {
                gain: config.madgwick.gain,
            })),
            BroadFilter::Vqf => Estimator::Vqf(Box::new(Vqf::new(VqfConfig {
                max_correction_rate_hz: f32::MAX,
                ..VqfConfig::default()
            }))),
            BroadFilter::Limbfuse => Estimator::Vqf(Box::new(Vqf::new(config.vqf))),
        }
    }

    /// The orientation after one sample; the first sample only starts the filter.
    fn update(&mut self, sample: &ImuSample, dt: Option<f64>) -> Quat {
        match (self, dt) {
            (Estimator::Madgwick(m), None) => {
                m.level_from_accel(sample.accel);
                m.orientation()
            }
            (Estimator::Madgwick(m), Some(dt)) => m.update(sample.gyro, sample.accel, dt as f32),
            // VQF levels itself from the first sample; it needs a period to start with.
            (Estimator::Vqf(v), dt) => v.update(
                sample.gyro,
                sample.accel,
                dt.unwrap_or(BROAD_PERIOD_S) as f32,
            ),
        }
    }
}

/// BROAD's inclination error between two sensor-to-earth orientations, degrees:
/// with `e = q_est ⊗ q_ref⁻¹`, `2·acos(min(1, √(e_w² + e_z²)))`.
pub fn inclination_error_deg(estimate: DQuat, reference: DQuat) -> f64 {
    let e = estimate.normalize() * reference.normalize().inverse();
    2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos().to_degrees()
}

/// Runs `filter` online over a trial's records (IMU samples and reference orientations, in time
/// order); the inclination RMSE over the scored references, degrees, NaN without any.
pub fn score_trial(records: &[SessionRecord], filter: BroadFilter, config: &LimbFuseConfig) -> f64 {
    let mut estimator = Estimator::new(filter, config);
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

/// The BROAD trial CSV files in `dir` (those whose header starts `t_s,gyr_x_rad_s`), sorted; an
/// error if there are none.
pub fn find_trials(dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let entries = std::fs::read_dir(dir).map_err(|source| EvalError::Folder {
        path: dir.to_path_buf(),
        source,
    })?;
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
        return Err(EvalError::NoBroadTrials {
            dir: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// One trial's scores.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialScore {
    /// The trial: its file name without `.csv`.
    pub name: String,
    /// Each filter's inclination RMSE, degrees, in the order asked for.
    pub scores: Vec<(BroadFilter, f64)>,
}

/// Runs each of `filters` over every trial in `dir` ([`find_trials`], [`score_trial`]).
pub fn evaluate_folder(
    dir: &Path,
    filters: &[BroadFilter],
    config: &LimbFuseConfig,
) -> Result<Vec<TrialScore>, EvalError> {
    let mut rows = Vec::new();
    for path in find_trials(dir)? {
        let imported = broad(&path)?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let scores = filters
            .iter()
            .map(|&f| (f, score_trial(&imported.records, f, config)))
            .collect();
        rows.push(TrialScore { name, scores });
    }
    Ok(rows)
}

/// `filter`'s mean RMSE over the trials that ran it; 0 over none.
pub fn mean_score(trials: &[TrialScore], filter: BroadFilter) -> f64 {
    let values: Vec<f64> = trials
        .iter()
        .filter_map(|t| t.scores.iter().find(|(f, _)| *f == filter).map(|(_, v)| *v))
        .collect();
    mean(&values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::glam::DVec3;

    #[test]
    fn inclination_ignores_heading_and_sees_tilt() {
        let reference = DQuat::from_rotation_x(0.2);
        let turned = DQuat::from_rotation_z(1.3) * reference;
        assert!(inclination_error_deg(turned, reference) < 1e-6);
        let tilted = DQuat::from_rotation_y(10f64.to_radians()) * reference;
        assert!((inclination_error_deg(tilted, reference) - 10.0).abs() < 1e-6);
    }

    #[test]
    fn filters_by_name() {
        for f in BroadFilter::ALL {
            assert_eq!(BroadFilter::from_name(f.name()), Some(f));
        }
        assert_eq!(BroadFilter::from_name("kalman"), None);
    }

    /// A still sensor tilted 20° about x, at BROAD's rate, every row scored.
    fn still_tilted_trial() -> String {
        let q = DQuat::from_rotation_x(20f64.to_radians());
        let g = q.inverse() * DVec3::new(0.0, 0.0, 9.81);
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
        text
    }

    #[test]
    fn a_still_tilted_sensor_scores_near_zero_for_every_filter() {
        let dir = std::env::temp_dir().join(format!("limbfuse-eval-broad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("01_still.csv"), still_tilted_trial()).unwrap();
        std::fs::write(dir.join("notes.csv"), "a,b\n1,2\n").unwrap(); // not a trial
        let config = LimbFuseConfig::default();
        let trials = evaluate_folder(&dir, &BroadFilter::ALL, &config).unwrap();
        assert_eq!(trials.len(), 1);
        assert_eq!(trials[0].name, "01_still");
        for f in BroadFilter::ALL {
            let rmse = mean_score(&trials, f);
            assert!(rmse < 0.1, "{}: {rmse}", f.name());
        }
        // No references scored: no figure.
        assert!(score_trial(&[], BroadFilter::Vqf, &config).is_nan());
    }

    #[test]
    fn a_folder_without_trials_is_an_error_naming_it() {
        let dir =
            std::env::temp_dir().join(format!("limbfuse-eval-broad-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = evaluate_folder(&dir, &BroadFilter::ALL, &LimbFuseConfig::default()).unwrap_err();
        assert!(matches!(err, EvalError::NoBroadTrials { .. }));
        assert!(
            err.to_string().contains("limbfuse-eval-broad-empty"),
            "{err}"
        );
        let missing = dir.join("no-such-folder");
        let err = find_trials(&missing).unwrap_err();
        assert!(err.to_string().contains("cannot read the folder"), "{err}");
    }
}
