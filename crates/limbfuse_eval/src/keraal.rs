//! Kinect v2 arm-segment directions against Vicon on KERAAL recordings, raw and after each joint
//! filter (`limbfuse eval keraal`).
//!
//! Neither file has timestamps; both span the same movement (the importer spreads them over it).
//! Vicon is interpolated at each Kinect frame ([`mocap_at`]), the two are aligned by a rigid fit
//! ([`crate::fit::rigid_fit`]) on seven corresponding torso and hand points of the raw Kinect
//! joints ([`FIT_PAIRS`]), and each Vicon target's constant bone axis (targets sit on the
//! segments, not at joint centres) is fitted to the raw Kinect directions. Each joint filter
//! ([`joint_filters`]) is then scored against the same alignment and axes, so a filter that lags
//! shows it as error.

use std::path::{Path, PathBuf};

use limbfuse::glam::{DMat3, DQuat, DVec3};
use limbfuse::joint_filter::{
    HoltConfig, JointFilterConfig, LowPassConfig, OneEuroConfig, SkeletonFilter,
};
use limbfuse::{JointId, SkeletonFrame};
use limbfuse_io::import::keraal;
use limbfuse_io::session::{MocapRecord, SessionRecord};

use crate::EvalError;
use crate::fit::{angle_deg, rigid_fit};
use crate::stats::{MeanRms, mean};

/// How many targets a KERAAL Vicon row has; rows with fewer are not used.
pub const VICON_TARGETS: usize = 17;

/// Vicon target → Kinect joint pairs for the rigid fit (torso and hands).
pub const FIT_PAIRS: [(usize, JointId); 7] = [
    (7, JointId::ShoulderRight),
    (8, JointId::ShoulderLeft),
    (9, JointId::HandRight),
    (10, JointId::HandLeft),
    (14, JointId::Head),
    (13, JointId::HipCenter),
    (4, JointId::ShoulderCenter),
];

/// One scored arm segment: a Kinect bone and the Vicon target that sits on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Its name, e.g. `"right upper arm"`.
    pub name: &'static str,
    /// The Kinect joint the bone starts at.
    pub parent: JointId,
    /// The Kinect joint the bone ends at.
    pub child: JointId,
    /// The index of the Vicon target on the segment.
    pub target: usize,
}

/// The scored segments, in the order every [`ExerciseScore`] lists them.
pub const SEGMENTS: [Segment; 4] = [
    Segment {
        name: "right upper arm",
        parent: JointId::ShoulderRight,
        child: JointId::ElbowRight,
        target: 2,
    },
    Segment {
        name: "left upper arm",
        parent: JointId::ShoulderLeft,
        child: JointId::ElbowLeft,
        target: 3,
    },
    Segment {
        name: "right forearm",
        parent: JointId::ElbowRight,
        child: JointId::WristRight,
        target: 0,
    },
    Segment {
        name: "left forearm",
        parent: JointId::ElbowLeft,
        child: JointId::WristLeft,
        target: 1,
    },
];

/// The joint filters compared, by name, in the order every [`ExerciseScore`] lists them: none
/// (`raw`), then each at its defaults (Holt at the Kinect SDK's).
pub fn joint_filters() -> [(&'static str, JointFilterConfig); 4] {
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

/// One segment under one filter: direction error against Vicon, frame-to-frame change, and the
/// frame-to-frame change of the error itself (the noise, with the motion taken out), degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentScore {
    /// The angle between Kinect's bone and the Vicon target's fitted bone axis, over the frames
    /// inside Vicon's interval.
    pub error: MeanRms,
    /// The mean angle between consecutive frames' directions, °/frame.
    pub jitter_deg: f64,
    /// The mean change of (Kinect − Vicon direction) between consecutive frames, °/frame.
    pub noise_deg: f64,
}

/// One exercise (a Kinect/Vicon pair): the rigid fit's residual, Vicon's own frame-to-frame
/// change per segment (the true motion), and each filter's scores per segment.
#[derive(Debug, Clone, PartialEq)]
pub struct ExerciseScore {
    /// The exercise's name, e.g. `"G3-CTK-P1T1"`.
    pub name: String,
    /// The mean distance between the fitted Vicon points and their Kinect joints, m.
    pub fit_residual_m: f64,
    /// Per segment ([`SEGMENTS`] order): the mean angle between consecutive Vicon directions,
    /// °/frame.
    pub vicon_jitter_deg: Vec<f64>,
    /// Per filter ([`joint_filters`] order): its name and its scores per segment.
    pub filters: Vec<(&'static str, Vec<SegmentScore>)>,
}

/// Vicon targets interpolated at `t` (position lerp, orientation nlerp on the shorter arc), as
/// `(position, orientation)` with the orientation a unit quaternion; `None` outside the
/// records' interval. `mocap` is in time order.
pub fn mocap_at(mocap: &[MocapRecord], t: f64) -> Option<Vec<(DVec3, DQuat)>> {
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

fn position(frame: &SkeletonFrame, id: JointId) -> DVec3 {
    frame.joint(id).position.as_dvec3()
}

/// Imports a Kinect/Vicon pair and scores it ([`score_frames`]).
pub fn score_exercise(
    name: String,
    kinect: &Path,
    vicon: &Path,
) -> Result<ExerciseScore, EvalError> {
    let imported = keraal(kinect, Some(vicon))?;
    let mut frames = Vec::new();
    let mut mocap = Vec::new();
    for record in imported.records {
        match record {
            SessionRecord::Skeleton(frame) => frames.push(frame),
            SessionRecord::Mocap(m) if m.targets.len() == VICON_TARGETS => mocap.push(m),
            _ => {}
        }
    }
    if mocap.is_empty() {
        return Err(EvalError::NoViconRows {
            vicon: vicon.to_path_buf(),
        });
    }
    score_frames(name, &frames, &mocap).ok_or_else(|| EvalError::TooLittleOverlap {
        kinect: kinect.to_path_buf(),
        vicon: vicon.to_path_buf(),
    })
}

/// Scores Kinect `frames` (in time order) against Vicon `mocap` (in time order, on the frames'
/// clock, positions in metres); `None` where fewer than 10 frames fall inside Vicon's interval,
/// too few to fit. A frame next to a Vicon row with fewer than [`VICON_TARGETS`] targets is left
/// out ([`score_exercise`] passes only full rows).
pub fn score_frames(
    name: String,
    frames: &[SkeletonFrame],
    mocap: &[MocapRecord],
) -> Option<ExerciseScore> {
    // Each filter runs over every frame, in order, at the frames' own times.
    let filtered: Vec<(&str, Vec<SkeletonFrame>)> = joint_filters()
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
        .filter_map(|(i, f)| mocap_at(mocap, f.timestamp).map(|m| (i, m)))
        .filter(|(_, m)| m.len() >= VICON_TARGETS)
        .collect();
    if paired.len() < 10 {
        return None;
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
        .map(|s| {
            paired
                .iter()
                .map(|(i, m)| m[s.target].1.inverse() * direction(&frames[*i], s.parent, s.child))
                .sum::<DVec3>()
                .normalize_or(DVec3::X)
        })
        .collect();
    let jitter = |dirs: &[DVec3]| {
        let steps: Vec<f64> = dirs.windows(2).map(|w| angle_deg(w[0], w[1])).collect();
        mean(&steps)
    };
    let vicon_jitter_deg = SEGMENTS
        .iter()
        .zip(&axes)
        .map(|(s, axis)| {
            let dirs: Vec<DVec3> = paired.iter().map(|(_, m)| m[s.target].1 * *axis).collect();
            jitter(&dirs)
        })
        .collect();
    let filters = filtered
        .iter()
        .map(|(name, frames)| {
            let scores = SEGMENTS
                .iter()
                .zip(&axes)
                .map(|(s, axis)| {
                    let dirs: Vec<DVec3> = paired
                        .iter()
                        .map(|(i, _)| direction(&frames[*i], s.parent, s.child))
                        .collect();
                    let truth: Vec<DVec3> =
                        paired.iter().map(|(_, m)| m[s.target].1 * *axis).collect();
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
                        error: MeanRms::of(&errors),
                        jitter_deg: jitter(&dirs),
                        noise_deg: mean(&noise),
                    }
                })
                .collect();
            (*name, scores)
        })
        .collect();
    Some(ExerciseScore {
        name,
        fit_residual_m,
        vicon_jitter_deg,
        filters,
    })
}

/// A KERAAL exercise's two files.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct KeraalPair {
    /// The exercise's name: the file name without `-Kinect` and what follows `-Unknown`.
    pub name: String,
    /// The `…-Kinect-….txt` file.
    pub kinect: PathBuf,
    /// The matching `…-Vicon-….txt` file.
    pub vicon: PathBuf,
}

/// The Kinect/Vicon file pairs in `dir`, by name; an error if there are none.
pub fn find_pairs(dir: &Path) -> Result<Vec<KeraalPair>, EvalError> {
    let entries = std::fs::read_dir(dir).map_err(|source| EvalError::Folder {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<KeraalPair> = entries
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
            vicon.is_file().then_some(KeraalPair {
                name,
                kinect,
                vicon,
            })
        })
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(EvalError::NoKeraalPairs {
            dir: dir.to_path_buf(),
        });
    }
    Ok(found)
}

/// Every exercise of a KERAAL folder, scored.
#[derive(Debug, Clone, PartialEq)]
pub struct KeraalEvaluation {
    /// Each pair's scores, by name.
    pub exercises: Vec<ExerciseScore>,
}

impl KeraalEvaluation {
    /// The mean over the exercises of `pick` of filter `filter`'s scores on segment `segment`
    /// (indices into [`joint_filters`] and [`SEGMENTS`]); NaN without exercises.
    ///
    /// # Panics
    ///
    /// When `filter` or `segment` is out of range.
    pub fn mean(&self, filter: usize, segment: usize, pick: impl Fn(&SegmentScore) -> f64) -> f64 {
        self.exercises
            .iter()
            .map(|e| pick(&e.filters[filter].1[segment]))
            .sum::<f64>()
            / self.exercises.len() as f64
    }

    /// [`KeraalEvaluation::mean`] averaged over the segments.
    ///
    /// # Panics
    ///
    /// When `filter` is out of range.
    pub fn mean_over_segments(&self, filter: usize, pick: impl Fn(&SegmentScore) -> f64) -> f64 {
        (0..SEGMENTS.len())
            .map(|s| self.mean(filter, s, &pick))
            .sum::<f64>()
            / SEGMENTS.len() as f64
    }

    /// Vicon's own frame-to-frame change on segment `segment`, mean over the exercises, °/frame.
    ///
    /// # Panics
    ///
    /// When `segment` is out of range.
    pub fn mean_vicon_jitter(&self, segment: usize) -> f64 {
        self.exercises
            .iter()
            .map(|e| e.vicon_jitter_deg[segment])
            .sum::<f64>()
            / self.exercises.len() as f64
    }
}

/// Scores every pair in `dir` ([`find_pairs`], [`score_exercise`]).
pub fn evaluate_folder(dir: &Path) -> Result<KeraalEvaluation, EvalError> {
    let exercises = find_pairs(dir)?
        .into_iter()
        .map(|pair| score_exercise(pair.name, &pair.kinect, &pair.vicon))
        .collect::<Result<_, _>>()?;
    Ok(KeraalEvaluation { exercises })
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::Joint;

    /// Vicon's frame from the camera's: a turn and an offset, metres.
    fn to_vicon() -> (DQuat, DVec3) {
        (
            DQuat::from_rotation_z(0.7) * DQuat::from_rotation_x(-1.2),
            DVec3::new(1.5, -0.4, 0.9),
        )
    }

    /// Arms swinging for `n` frames at 30 Hz, seen by Kinect with a deterministic pseudo-random
    /// `noise_m` on every joint, and by Vicon exactly (at the same instants).
    fn recording(n: usize, noise_m: f64) -> (Vec<SkeletonFrame>, Vec<MocapRecord>) {
        let (turn, offset) = to_vicon();
        let mut seed = 12345u64;
        let mut random = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let (mut frames, mut mocap) = (Vec::new(), Vec::new());
        for i in 0..n {
            let t = i as f64 / 30.0;
            let mut joints = vec![
                (JointId::HipCenter, DVec3::new(0.0, 0.0, 2.0)),
                (JointId::Head, DVec3::new(0.0, 0.65, 2.0)),
                (JointId::ShoulderCenter, DVec3::new(0.0, 0.45, 2.0)),
            ];
            let mut targets = vec![(DVec3::ZERO, DQuat::IDENTITY); VICON_TARGETS];
            for (right, sign) in [(true, 1.0f64), (false, -1.0)] {
                let shoulder = DVec3::new(-0.18 * sign, 0.45, 2.0);
                let upper = DQuat::from_rotation_z(sign * (0.3 + 1.2 * (0.8 * t).sin().abs()));
                let fore = upper * DQuat::from_rotation_x(0.2 + 0.9 * (1.1 * t).sin().abs());
                let elbow = shoulder + upper * DVec3::new(0.0, -0.3, 0.0);
                let wrist = elbow + fore * DVec3::new(0.0, -0.25, 0.0);
                let hand = wrist + fore * DVec3::new(0.0, -0.08, 0.0);
                let [s, e, w, h] = if right {
                    [
                        JointId::ShoulderRight,
                        JointId::ElbowRight,
                        JointId::WristRight,
                        JointId::HandRight,
                    ]
                } else {
                    [
                        JointId::ShoulderLeft,
                        JointId::ElbowLeft,
                        JointId::WristLeft,
                        JointId::HandLeft,
                    ]
                };
                joints.extend([(s, shoulder), (e, elbow), (w, wrist), (h, hand)]);
                // Targets 0/1 on the forearms, 2/3 on the upper arms, turning with them.
                let k = usize::from(!right);
                targets[k] = (turn * elbow + offset, turn * fore);
                targets[2 + k] = (turn * shoulder + offset, turn * upper);
            }
            let mut frame = SkeletonFrame::empty(t, 1);
            for &(id, p) in &joints {
                let seen = p + DVec3::new(random(), random(), random()) * noise_m;
                *frame.joint_mut(id) = Joint::tracked(seen.as_vec3());
                if let Some(&(target, _)) = FIT_PAIRS.iter().find(|(_, j)| *j == id) {
                    targets[target] = (turn * p + offset, DQuat::IDENTITY);
                }
            }
            frames.push(frame);
            mocap.push(MocapRecord {
                timestamp: t,
                targets: targets
                    .iter()
                    .map(|(p, q)| {
                        (
                            p.as_vec3().to_array(),
                            [q.w as f32, q.x as f32, q.y as f32, q.z as f32],
                        )
                    })
                    .collect(),
            });
        }
        (frames, mocap)
    }

    #[test]
    fn an_exact_recording_scores_no_error_and_noise_shows_as_noise() {
        let (frames, mocap) = recording(300, 0.0);
        let exact = score_frames("exact".into(), &frames, &mocap).unwrap();
        // f32 positions in the files: sub-millimetre residual, hundredths of a degree.
        assert!(exact.fit_residual_m < 1e-5, "{}", exact.fit_residual_m);
        let (name, raw) = &exact.filters[0];
        assert_eq!(*name, "raw");
        for (segment, (score, vicon)) in
            SEGMENTS.iter().zip(raw.iter().zip(&exact.vicon_jitter_deg))
        {
            assert!(
                score.error.mean < 0.01,
                "{}: {:?}",
                segment.name,
                score.error
            );
            assert!(
                score.noise_deg < 0.01,
                "{}: {}",
                segment.name,
                score.noise_deg
            );
            // The camera's jitter is the true motion, Vicon's.
            assert!((score.jitter_deg - vicon).abs() < 0.01 && *vicon > 0.5);
        }

        let (frames, mocap) = recording(300, 0.02);
        let noisy = score_frames("noisy".into(), &frames, &mocap).unwrap();
        let noise = |filter: usize| {
            noisy.filters[filter]
                .1
                .iter()
                .map(|s| s.noise_deg)
                .sum::<f64>()
        };
        assert!(noise(0) > 1.0, "{}", noise(0));
        // The one-euro filter takes much of it out.
        assert_eq!(noisy.filters[2].0, "one_euro");
        assert!(
            noise(2) < 0.8 * noise(0),
            "{} against {}",
            noise(2),
            noise(0)
        );
        // Averages over one exercise are that exercise's.
        let evaluation = KeraalEvaluation {
            exercises: vec![noisy.clone()],
        };
        assert_eq!(
            evaluation.mean(0, 1, |s| s.noise_deg),
            noisy.filters[0].1[1].noise_deg
        );
        assert_eq!(evaluation.mean_vicon_jitter(3), noisy.vicon_jitter_deg[3]);
        let over = evaluation.mean_over_segments(0, |s| s.error.mean);
        assert!(
            (over - noisy.filters[0].1.iter().map(|s| s.error.mean).sum::<f64>() / 4.0).abs()
                < 1e-12
        );
    }

    #[test]
    fn too_short_an_overlap_has_no_score() {
        let (frames, mocap) = recording(9, 0.0);
        assert!(score_frames("short".into(), &frames, &mocap).is_none());
        // Vicon rows with too few targets are not paired.
        let (frames, mut mocap) = recording(40, 0.0);
        for m in &mut mocap {
            m.targets.truncate(10);
        }
        assert!(score_frames("few targets".into(), &frames, &mocap).is_none());
    }

    #[test]
    fn vicon_is_interpolated_between_its_rows_and_not_outside_them() {
        let row = |t: f64, x: f32, q: DQuat| MocapRecord {
            timestamp: t,
            targets: vec![(
                [x, 0.0, 0.0],
                [q.w as f32, q.x as f32, q.y as f32, q.z as f32],
            )],
        };
        let (a, b) = (DQuat::IDENTITY, DQuat::from_rotation_y(1.0));
        // The second row's quaternion given on the far side of the sphere: the same orientation.
        let mocap = [row(1.0, 0.0, a), row(2.0, 4.0, -b)];
        let [(p, q)] = mocap_at(&mocap, 1.25).unwrap()[..] else {
            panic!("one target");
        };
        assert!((p.x - 1.0).abs() < 1e-6, "{p}");
        // nlerp, not slerp: a quarter of the way in time is a hair short of a quarter turn.
        assert!(
            q.angle_between(DQuat::from_rotation_y(0.25)) < 0.01,
            "{q:?}"
        );
        assert!(mocap_at(&mocap, 0.5).is_none());
        assert!(mocap_at(&mocap, 2.5).is_none());
        assert_eq!(mocap_at(&mocap, 1.0).unwrap()[0].0, DVec3::ZERO);
    }

    #[test]
    fn a_folder_without_pairs_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("limbfuse-eval-keraal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A Kinect file alone is not a pair.
        std::fs::write(dir.join("G1-Kinect-CTK-P1T1-Unknown-C-0.txt"), "").unwrap();
        let err = evaluate_folder(&dir).unwrap_err();
        assert!(matches!(err, EvalError::NoKeraalPairs { .. }));
        assert!(
            err.to_string().contains("no KERAAL pairs")
                && err.to_string().contains("limbfuse-eval-keraal")
        );
        std::fs::write(dir.join("G1-Vicon-CTK-P1T1-Unknown-C-0.txt"), "").unwrap();
        let pairs = find_pairs(&dir).unwrap();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0].name, "G1-CTK-P1T1");
    }
}
