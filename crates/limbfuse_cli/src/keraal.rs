//! `limbfuse eval keraal`: Kinect v2 arm-segment directions against Vicon on KERAAL recordings,
//! raw and after each joint filter.
//!
//! Neither file has timestamps; both span the same movement (the importer spreads them over it).
//! Vicon is interpolated at each Kinect frame, the two are aligned by a rigid fit (Horn's
//! quaternion form of Kabsch) on seven corresponding torso and hand points of the raw Kinect
//! joints, and each Vicon target's constant bone axis (targets sit on the segments, not at joint
//! centres) is fitted to the raw Kinect directions. Each joint filter is then scored against the
//! same alignment and axes, so a filter that lags shows it as error.

use std::path::{Path, PathBuf};

use limbfuse::glam::{DMat3, DQuat, DVec3};
use limbfuse::joint_filter::{
    HoltConfig, JointFilterConfig, LowPassConfig, OneEuroConfig, SkeletonFilter,
};
use limbfuse::{JointId, SkeletonFrame};
use limbfuse_io::import::keraal;
use limbfuse_io::session::{MocapRecord, SessionRecord};
use serde_json::json;

/// Vicon target → Kinect joint pairs for the rigid fit (torso and hands).
const FIT_PAIRS: [(usize, JointId); 7] = [
    (7, JointId::ShoulderRight),
    (8, JointId::ShoulderLeft),
    (9, JointId::HandRight),
    (10, JointId::HandLeft),
    (14, JointId::Head),
    (13, JointId::HipCenter),
    (4, JointId::ShoulderCenter),
];

/// Scored segments: name, Kinect parent and child joints, the Vicon target on the segment.
const SEGMENTS: [(&str, JointId, JointId, usize); 4] = [
    (
        "right upper arm",
        JointId::ShoulderRight,
        JointId::ElbowRight,
        2,
    ),
    (
        "left upper arm",
        JointId::ShoulderLeft,
        JointId::ElbowLeft,
        3,
    ),
    ("right forearm", JointId::ElbowRight, JointId::WristRight, 0),
    ("left forearm", JointId::ElbowLeft, JointId::WristLeft, 1),
];

/// The filters compared, by name.
fn filters() -> [(&'static str, JointFilterConfig); 4] {
    [
        ("raw", JointFilterConfig::Passthrough),
        (
            "low_pass",
            JointFilterConfig::LowPass(LowPassConfig::default()),
        ),
        (
            "one_euro",
            JointFilterConfig::OneEuro(OneEuroConfig::default()),
        ),
        ("holt", JointFilterConfig::Holt(HoltConfig::sdk_default())),
    ]
}

/// Mean and RMS of a set of angles, degrees.
#[derive(Debug, Clone, Copy, Default)]
struct Stats {
    mean: f64,
    rms: f64,
}

impl Stats {
    fn of(values: &[f64]) -> Stats {
        let n = values.len().max(1) as f64;
        Stats {
            mean: values.iter().sum::<f64>() / n,
            rms: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        }
    }
}

/// One segment under one filter: direction error against Vicon, frame-to-frame change, and the
/// frame-to-frame change of the error itself (the noise, with the motion taken out).
#[derive(Debug, Clone, Copy)]
struct SegmentScore {
    error: Stats,
    jitter_deg: f64,
    noise_deg: f64,
}

/// One exercise: its name, the rigid fit's residual, Vicon's own frame-to-frame change per
/// segment (the true motion), and each filter's scores per segment.
struct ExerciseScore {
    name: String,
    fit_residual_m: f64,
    vicon_jitter_deg: Vec<f64>,
    filters: Vec<(&'static str, Vec<SegmentScore>)>,
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b)).to_degrees()
}

/// Vicon targets interpolated at `t` (position lerp, orientation nlerp); `None` outside.
fn mocap_at(mocap: &[MocapRecord], t: f64) -> Option<Vec<(DVec3, DQuat)>> {
    let after = mocap.iter().position(|m| m.timestamp >= t)?;
    let b = &mocap[after];
    let a = if after == 0 {
        if b.timestamp > t {
            return None;
        }
        b
    } else {
        &mocap[after - 1]
    };
    let span = b.timestamp - a.timestamp;
    let s = if span > 0.0 {
        (t - a.timestamp) / span
    } else {
        0.0
    };
    let target = |(p, [w, x, y, z]): &([f32; 3], [f32; 4])| {
        (
            DVec3::from_array(p.map(f64::from)),
            DQuat::from_xyzw(f64::from(*x), f64::from(*y), f64::from(*z), f64::from(*w))
                .normalize(),
        )
    };
    Some(
        a.targets
            .iter()
            .zip(&b.targets)
            .map(|(ta, tb)| {
                let ((pa, qa), (pb, mut qb)) = (target(ta), target(tb));
                if qa.dot(qb) < 0.0 {
                    qb = -qb;
                }
                (pa.lerp(pb, s), qa.lerp(qb, s).normalize())
            })
            .collect(),
    )
}

/// The rotation and translation minimising `Σ |R pᵢ + t − qᵢ|²` (Horn 1987): the rotation is the
/// unit eigenvector of the largest eigenvalue of a symmetric 4×4 matrix built from the
/// cross-covariance.
fn rigid_fit(p: &[DVec3], q: &[DVec3]) -> (DQuat, DVec3) {
    let n = p.len().max(1) as f64;
    let (pc, qc) = (p.iter().sum::<DVec3>() / n, q.iter().sum::<DVec3>() / n);
    let mut s = [[0.0f64; 3]; 3];
    for (a, b) in p.iter().zip(q) {
        let (a, b) = ((*a - pc).to_array(), (*b - qc).to_array());
        for (i, row) in s.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += a[i] * b[j];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let m = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let [w, x, y, z] = largest_eigenvector(m);
    let r = DQuat::from_xyzw(x, y, z, w).normalize();
    (r, qc - r * pc)
}

/// Cyclic Jacobi on a symmetric 4×4 matrix: the eigenvector of the largest eigenvalue.
fn largest_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A ← Jᵀ A J: columns p and q, then rows p and q.
                for row in a.iter_mut() {
                    let (x, y) = (row[p], row[q]);
                    row[p] = c * x - s * y;
                    row[q] = s * x + c * y;
                }
                let (row_p, row_q) = (a[p], a[q]);
                a[p] = std::array::from_fn(|k| c * row_p[k] - s * row_q[k]);
                a[q] = std::array::from_fn(|k| s * row_p[k] + c * row_q[k]);
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let best = (0..4)
        .max_by(|&i, &j| a[i][i].total_cmp(&a[j][j]))
        .unwrap_or(0);
    [v[0][best], v[1][best], v[2][best], v[3][best]]
}

fn position(frame: &SkeletonFrame, id: JointId) -> DVec3 {
    frame.joint(id).position.as_dvec3()
}

fn score_exercise(name: String, kinect: &Path, vicon: &Path) -> Result<ExerciseScore, String> {
    let imported = keraal(kinect, Some(vicon)).map_err(|e| e.to_string())?;
    let mut frames = Vec::new();
    let mut mocap = Vec::new();
    for record in imported.records {
        match record {
            SessionRecord::Skeleton(frame) => frames.push(frame),
            SessionRecord::Mocap(m) if m.targets.len() == 17 => mocap.push(m),
            _ => {}
        }
    }
    if mocap.is_empty() {
        return Err(format!("{}: no Vicon rows", vicon.display()));
    }
    // Each filter runs over every frame, in order, at the frames' own times.
    let filtered: Vec<(&str, Vec<SkeletonFrame>)> = filters()
        .into_iter()
        .map(|(name, config)| {
            let mut filter = SkeletonFilter::new(&config);
            (name, frames.iter().map(|f| filter.update(f)).collect())
        })
        .collect();
    // Frames inside Vicon's interval, with Vicon there.
    let paired: Vec<(usize, Vec<(DVec3, DQuat)>)> = frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| mocap_at(&mocap, f.timestamp).map(|m| (i, m)))
        .collect();
    if paired.len() < 10 {
        return Err(format!(
            "{} and {}: fewer than 10 frames overlap",
            kinect.display(),
            vicon.display()
        ));
    }

    // Vicon → Kinect camera, from the raw joints.
    let (mut p, mut q) = (Vec::new(), Vec::new());
    for (i, targets) in &paired {
        for (target, joint) in FIT_PAIRS {
            p.push(targets[target].0);
            q.push(position(&frames[*i], joint));
        }
    }
    let (rotation, translation) = rigid_fit(&p, &q);
    let fit_residual_m = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (rotation * *a + translation).distance(*b))
        .sum::<f64>()
        / p.len() as f64;
    let to_vicon = DMat3::from_quat(rotation.inverse());

    // Each target's bone axis in its own frame, fitted to the raw directions.
    let direction = |frame: &SkeletonFrame, parent: JointId, child: JointId| {
        to_vicon * (position(frame, child) - position(frame, parent)).normalize_or_zero()
    };
    let axes: Vec<DVec3> = SEGMENTS
        .iter()
        .map(|&(_, parent, child, target)| {
            paired
                .iter()
                .map(|(i, m)| m[target].1.inverse() * direction(&frames[*i], parent, child))
                .sum::<DVec3>()
                .normalize_or(DVec3::X)
        })
        .collect();
    let jitter = |dirs: &[DVec3]| {
        let steps: Vec<f64> = dirs.windows(2).map(|w| angle_deg(w[0], w[1])).collect();
        Stats::of(&steps).mean
    };
    let vicon_jitter_deg = SEGMENTS
        .iter()
        .zip(&axes)
        .map(|(&(_, _, _, target), axis)| {
            let dirs: Vec<DVec3> = paired.iter().map(|(_, m)| m[target].1 * *axis).collect();
            jitter(&dirs)
        })
        .collect();
    let filters = filtered
        .iter()
        .map(|(name, frames)| {
            let scores = SEGMENTS
                .iter()
                .zip(&axes)
                .map(|(&(_, parent, child, target), axis)| {
                    let dirs: Vec<DVec3> = paired
                        .iter()
                        .map(|(i, _)| direction(&frames[*i], parent, child))
                        .collect();
                    let truth: Vec<DVec3> =
                        paired.iter().map(|(_, m)| m[target].1 * *axis).collect();
                    let errors: Vec<f64> = truth
                        .iter()
                        .zip(&dirs)
                        .map(|(v, d)| angle_deg(*v, *d))
                        .collect();
                    // |Δ(d − v)| between frames: for unit vectors, radians of noise per frame.
                    let residuals: Vec<DVec3> =
                        dirs.iter().zip(&truth).map(|(d, v)| *d - *v).collect();
                    let noise: Vec<f64> = residuals
                        .windows(2)
                        .map(|w| (w[1] - w[0]).length().to_degrees())
                        .collect();
                    SegmentScore {
                        error: Stats::of(&errors),
                        jitter_deg: jitter(&dirs),
                        noise_deg: Stats::of(&noise).mean,
                    }
                })
                .collect();
            (*name, scores)
        })
        .collect();
    Ok(ExerciseScore {
        name,
        fit_residual_m,
        vicon_jitter_deg,
        filters,
    })
}

/// Kinect/Vicon file pairs in `dir`, with the exercise's name.
fn pairs(dir: &Path) -> Result<Vec<(String, PathBuf, PathBuf)>, String> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: cannot read the folder: {e}", dir.display()))?;
    let mut found: Vec<(String, PathBuf, PathBuf)> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter_map(|kinect| {
            let file = kinect.file_name()?.to_str()?.to_string();
            if !file.contains("-Kinect-") || !file.ends_with(".txt") {
                return None;
            }
            let vicon = kinect.with_file_name(file.replace("-Kinect-", "-Vicon-"));
            let name = file.split("-Kinect-").collect::<Vec<_>>().join("-");
            let name = name.split("-Unknown").next().unwrap_or(&name).to_string();
            vicon.is_file().then_some((name, kinect, vicon))
        })
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(format!(
            "{}: no KERAAL pairs (`…-Kinect-….txt` with its `…-Vicon-….txt`) in the folder",
            dir.display()
        ));
    }
    Ok(found)
}

/// `limbfuse eval keraal`.
pub fn eval_keraal(dir: &Path, json: bool) -> Result<String, String> {
    let exercises: Vec<ExerciseScore> = pairs(dir)?
        .into_iter()
        .map(|(name, kinect, vicon)| score_exercise(name, &kinect, &vicon))
        .collect::<Result<_, _>>()?;
    let names: Vec<&str> = filters().iter().map(|(n, _)| *n).collect();
    // Means over exercises, per filter and segment.
    let mean_over = |f: usize, s: usize, pick: &dyn Fn(&SegmentScore) -> f64| {
        exercises
            .iter()
            .map(|e| pick(&e.filters[f].1[s]))
            .sum::<f64>()
            / exercises.len() as f64
    };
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
                            .map(|((segment, ..), s)| {
                                (
                                    segment.to_string(),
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
                let error = (0..SEGMENTS.len())
                    .map(|s| mean_over(f, s, &|x| x.error.mean))
                    .sum::<f64>()
                    / SEGMENTS.len() as f64;
                let jitter = (0..SEGMENTS.len())
                    .map(|s| mean_over(f, s, &|x| x.jitter_deg))
                    .sum::<f64>()
                    / SEGMENTS.len() as f64;
                let noise = (0..SEGMENTS.len())
                    .map(|s| mean_over(f, s, &|x| x.noise_deg))
                    .sum::<f64>()
                    / SEGMENTS.len() as f64;
                (
                    name.to_string(),
                    json!({"error_mean_deg": error, "jitter_deg": jitter, "noise_deg": noise}),
                )
            })
            .collect();
        return Ok(json!({"exercises": exercises_json, "mean": mean}).to_string());
    }
    let mut out = String::new();
    for e in &exercises {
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
    for (s, (segment, ..)) in SEGMENTS.iter().enumerate() {
        out += &format!("{segment:<18}");
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, &|x| x.error.mean));
        }
        out += "\n";
    }
    out += &format!("\n{:<18}", "jitter (°/frame)");
    for name in &names {
        out += &format!(" {name:>9}");
    }
    out += &format!(" {:>9}\n", "vicon");
    for (s, (segment, ..)) in SEGMENTS.iter().enumerate() {
        out += &format!("{segment:<18}");
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, &|x| x.jitter_deg));
        }
        let vicon =
            exercises.iter().map(|e| e.vicon_jitter_deg[s]).sum::<f64>() / exercises.len() as f64;
        out += &format!(" {vicon:>9.2}\n");
    }
    out += &format!("\n{:<18}", "noise (°/frame)");
    for name in &names {
        out += &format!(" {name:>9}");
    }
    out += "\n";
    for (s, (segment, ..)) in SEGMENTS.iter().enumerate() {
        out += &format!("{segment:<18}");
        for f in 0..names.len() {
            out += &format!(" {:>9.2}", mean_over(f, s, &|x| x.noise_deg));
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
    fn rigid_fit_recovers_a_known_transform() {
        let r = DQuat::from_euler(limbfuse::glam::EulerRot::XYZ, 0.4, -1.2, 2.5);
        let t = DVec3::new(0.3, -1.0, 2.0);
        let p: Vec<DVec3> = (0..12)
            .map(|i| {
                let i = f64::from(i);
                DVec3::new(i.sin(), (2.0 * i).cos(), 0.1 * i * i - 1.0)
            })
            .collect();
        let q: Vec<DVec3> = p.iter().map(|v| r * *v + t).collect();
        let (found, offset) = rigid_fit(&p, &q);
        assert!(found.angle_between(r) < 1e-9, "{found:?}");
        assert!(offset.distance(t) < 1e-9);
    }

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
