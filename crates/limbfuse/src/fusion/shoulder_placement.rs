//! The shoulder placed from a camera that cannot measure depth (ours).
//!
//! A webcam sees where each joint is in the picture, and its pose network only guesses how far
//! away the body is, from the body's size in the picture and a size it assumes. That guess is the
//! largest error of a webcam's arm (10–20 cm at 2 m, `docs/evaluation.md`), and the IMUs cannot
//! see it either. Together they can: the IMUs give each bone's direction in camera space and the
//! bone lengths are known, so the arm's shape is known but for where it hangs; one shoulder
//! position puts the shoulder, the elbow and the wrist on the rays the camera saw them on. An arm
//! across the picture tells the distance well, one pointing at the camera not at all, and the
//! camera's guess then decides.
//!
//! The shoulder `S`; a joint at offset `o` from it (`0` for the shoulder itself, `L_u·d_u` for the
//! elbow, `+ L_f·d_f` for the wrist) seen on the ray `m = (x/z, y/z)`:
//! `(S + o)_xy = m·(S + o)_z`, that is `S_x − m_x·S_z = m_x·o_z − o_x` and the same for `y`: two
//! linear equations per joint. With the guess `S_z = z_g` as one more, weighed by
//! [`PRIOR_DEPTH_SIGMA`], `S` is their weighted least-squares solution. The shoulder's own
//! landmark counts least: it is a joint deep in a round body, which the network places on the
//! outline (on the rendered mannequin 14 px from the joint at 2 m, against 5–9 px for the elbow
//! and the wrist). Both shoulders hang on one trunk, so each arm's depth is weighed with the
//! other's ([`on_one_trunk`]).
//!
//! What limits it is the landmarks, not the IMUs: with the mannequin's own bone directions and
//! lengths in place of the IMUs', the picture still places the shoulder 10–15 cm off in depth
//! per frame at 2 m (median), the arm's landmarks spanning some 6 % more than its joints.

use glam::{DMat3, DVec3, Vec3};
use serde::{Deserialize, Serialize};

/// Whether the camera measures depth ([`super::FusionConfig::camera_depth`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum CameraDepth {
    /// A depth camera (Kinect): the shoulder is where the camera puts it.
    #[default]
    Measured,
    /// One picture, no depth (a webcam through a pose network): under the limbfuse method each
    /// shoulder is placed again from the arm's IMUs and its joints in the picture
    /// ([`place_shoulder`]), the camera's depth only a guess.
    Guessed,
}

/// Standard deviation of a webcam's guess of the body's depth, as a fraction of the depth (its
/// error on the rendered evaluation: 9–17 %).
pub const GUESSED_DEPTH_SIGMA: f32 = 0.12;

/// Standard deviation of the guess as the placement's prior, as a fraction of the depth: twice
/// its error, because that error repeats from frame to frame while the track averages the frames
/// as if it did not (0.12–0.5 measured at 2 m: 0.25 the best, `docs/evaluation.md`).
pub const PRIOR_DEPTH_SIGMA: f32 = 0.25;

/// Standard deviation of the elbow's and the wrist's landmark in the picture, as a fraction of
/// the focal length (7 px of a 640×480 webcam's 460 px).
pub const LANDMARK_SIGMA: f32 = 0.015;

/// Standard deviation of the shoulder's landmark, as [`LANDMARK_SIGMA`].
pub const SHOULDER_LANDMARK_SIGMA: f32 = 0.03;

/// Standard deviation of an IMU bone's direction in camera space, rad (its heading, aligned by
/// the camera, is the least certain part).
pub const BONE_DIRECTION_SIGMA_RAD: f32 = 0.08;

/// The shoulder placed by [`place_shoulder`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShoulderFix {
    /// The shoulder, camera space, m.
    pub position: Vec3,
    /// Standard deviation of its depth, m.
    pub depth_sigma_m: f32,
    /// Standard deviation of its position across the picture, m per axis.
    pub image_plane_sigma_m: f32,
}

/// One joint of the arm below the shoulder: where the camera saw it and where the IMUs put it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmJointView {
    /// The joint as the camera placed it, camera space (only its ray counts).
    pub seen: Vec3,
    /// Its offset from the shoulder by the IMUs' bone directions and the bone lengths, m.
    pub offset: Vec3,
    /// The bone length summed from the shoulder, m (what a direction error moves it by).
    pub reach_m: f32,
}

/// The shoulder that puts itself (seen at `shoulder`, whose depth is the camera's guess) and the
/// arm's `joints` on the rays the camera saw them on; `None` where a ray is unusable (a joint
/// behind the camera) or the arm's joints in the picture disagree with its IMUs by far more than
/// their noise (a landmark on the wrong limb).
///
/// ```
/// use limbfuse::fusion::shoulder_placement::{ArmJointView, place_shoulder};
/// use limbfuse::glam::Vec3;
///
/// // A shoulder 2.3 m away, the arm straight out to the side; the camera's guess says 2.0 m
/// // (all 13 % nearer, along their rays).
/// let (shoulder, elbow, wrist) = (
///     Vec3::new(0.2, 0.4, 2.3),
///     Vec3::new(0.5, 0.4, 2.3),
///     Vec3::new(0.75, 0.4, 2.3),
/// );
/// let guess = |p: Vec3| p * (2.0 / 2.3);
/// let fix = place_shoulder(
///     guess(shoulder),
///     &[
///         ArmJointView { seen: guess(elbow), offset: elbow - shoulder, reach_m: 0.3 },
///         ArmJointView { seen: guess(wrist), offset: wrist - shoulder, reach_m: 0.55 },
///     ],
/// )
/// .unwrap();
/// // One frame moves it most of the way, surer than the guess as the prior (25 %, 0.5 m); the
/// // shoulder's track averages the frames.
/// assert!(fix.position.z > 2.15, "{fix:?}");
/// assert!(fix.depth_sigma_m < 0.3, "{fix:?}");
/// ```
pub fn place_shoulder(shoulder: Vec3, joints: &[ArmJointView]) -> Option<ShoulderFix> {
    /// Reduced χ² above which the picture and the IMUs are taken to disagree.
    const MAX_CHI2: f64 = 16.0;
    let guess = f64::from(shoulder.z);
    if !(guess > 0.1 && shoulder.is_finite()) {
        return None;
    }
    // Each joint's two rows, each with its right-hand side and inverse variance, every residual
    // in the picture's units (a fraction of the focal length) by weighing with (z·σ)⁻²; then
    // the guess's. Handed to `visit` rather than collected: nothing is allocated per frame.
    let rows = |visit: &mut dyn FnMut(DVec3, f64, f64)| -> Option<()> {
        let mut joint = |seen: Vec3, offset: DVec3, sigma: f64| -> Option<()> {
            let seen = seen.as_dvec3();
            if !(seen.z > 0.1 && seen.is_finite()) {
                return None;
            }
            let (mx, my) = (seen.x / seen.z, seen.y / seen.z);
            let w = (guess * sigma).powi(-2);
            visit(DVec3::new(1.0, 0.0, -mx), mx * offset.z - offset.x, w);
            visit(DVec3::new(0.0, 1.0, -my), my * offset.z - offset.y, w);
            Some(())
        };
        joint(shoulder, DVec3::ZERO, f64::from(SHOULDER_LANDMARK_SIGMA))?;
        for view in joints {
            let direction = f64::from(view.reach_m * BONE_DIRECTION_SIGMA_RAD) / guess;
            let sigma = (f64::from(LANDMARK_SIGMA).powi(2) + direction.powi(2)).sqrt();
            joint(view.seen, view.offset.as_dvec3(), sigma)?;
        }
        visit(
            DVec3::Z,
            guess,
            (guess * f64::from(PRIOR_DEPTH_SIGMA)).powi(-2),
        );
        Some(())
    };

    let (mut normal, mut rhs) = (DMat3::ZERO, DVec3::ZERO);
    rows(&mut |row, value, w| {
        normal += DMat3::from_cols(row * row.x, row * row.y, row * row.z) * w;
        rhs += row * (value * w);
    })?;
    if normal.determinant().abs() < 1e-12 {
        return None;
    }
    let covariance = normal.inverse();
    let position = covariance * rhs;
    let (mut chi2, mut count) = (0.0, 0usize);
    rows(&mut |row, value, w| {
        chi2 += (row.dot(position) - value).powi(2) * w;
        count += 1;
    })?;
    // Rows less unknowns: 2 per joint besides the shoulder's own two and the guess's one.
    let dof = count.saturating_sub(3).max(1) as f64;
    if !position.is_finite() || position.z < 0.3 || chi2 / dof > MAX_CHI2 {
        return None;
    }
    Some(ShoulderFix {
        position: position.as_vec3(),
        depth_sigma_m: covariance.z_axis.z.sqrt() as f32,
        image_plane_sigma_m: (0.5 * (covariance.x_axis.x + covariance.y_axis.y)).sqrt() as f32,
    })
}

/// Both shoulders' fixes (left, right) taken together: the shoulders share one trunk, whose
/// distance each arm measures with errors of its own, so each shoulder's depth is its own fix's
/// weighed with the other's, moved by the difference between the two fixes' depths as the camera
/// guessed it (`guessed_gap_m`, right less left; the trunk's turn, which the pose network sees
/// well). Each shoulder stays on the ray of its own fix.
pub fn on_one_trunk(
    fixes: [Option<ShoulderFix>; 2],
    guessed_gap_m: f32,
) -> [Option<ShoulderFix>; 2] {
    /// Standard deviation of the guessed difference of the shoulders' depths, m.
    const GAP_SIGMA_M: f32 = 0.05;
    let [Some(left), Some(right)] = fixes else {
        return fixes;
    };
    let joined = |own: ShoulderFix, other: ShoulderFix, gap: f32| {
        let (w_own, w_other) = (
            own.depth_sigma_m.powi(-2),
            (other.depth_sigma_m.powi(2) + GAP_SIGMA_M.powi(2)).recip(),
        );
        let depth =
            (own.position.z * w_own + (other.position.z + gap) * w_other) / (w_own + w_other);
        ShoulderFix {
            position: own.position * (depth / own.position.z),
            depth_sigma_m: (w_own + w_other).powf(-0.5),
            image_plane_sigma_m: own.image_plane_sigma_m,
        }
    };
    [
        Some(joined(left, right, -guessed_gap_m)),
        Some(joined(right, left, guessed_gap_m)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn views(shoulder: Vec3, elbow: Vec3, wrist: Vec3, k: f32) -> (Vec3, [ArmJointView; 2]) {
        (
            shoulder * k,
            [
                ArmJointView {
                    seen: elbow * k,
                    offset: elbow - shoulder,
                    reach_m: 0.3,
                },
                ArmJointView {
                    seen: wrist * k,
                    offset: wrist - shoulder,
                    reach_m: 0.55,
                },
            ],
        )
    }

    #[test]
    fn an_arm_across_the_picture_gives_the_depth() {
        // Hanging and across: a guess 15 % off each time; the more of the arm the picture shows,
        // the nearer. Forward and up, the upper arm along the ray: only the forearm tells.
        let s = Vec3::new(-0.2, 0.35, 2.5);
        for (e, w, recovered) in [
            (
                Vec3::new(-0.22, 0.05, 2.5),
                Vec3::new(-0.23, -0.2, 2.45),
                0.5,
            ),
            (Vec3::new(0.05, 0.25, 2.4), Vec3::new(0.3, 0.3, 2.45), 0.5),
            (Vec3::new(-0.2, 0.35, 2.2), Vec3::new(-0.1, 0.6, 2.0), 0.1),
        ] {
            for k in [0.85, 1.15] {
                let (seen, joints) = views(s, e, w, k);
                let fix = place_shoulder(seen, &joints).unwrap();
                let error = fix.position.distance(s);
                assert!(error < (1.0 - recovered) * seen.distance(s), "{fix:?}");
                assert!(error < 2.0 * fix.depth_sigma_m, "{fix:?}");
                // Surer than the prior alone.
                assert!(fix.depth_sigma_m < PRIOR_DEPTH_SIGMA * seen.z, "{fix:?}");
                assert!(fix.image_plane_sigma_m < fix.depth_sigma_m, "{fix:?}");
            }
        }
    }

    #[test]
    fn one_trunk_averages_the_arms_and_keeps_the_gap() {
        let fix = |x: f32, z: f32, sigma: f32| ShoulderFix {
            position: Vec3::new(x, 0.4, z),
            depth_sigma_m: sigma,
            image_plane_sigma_m: 0.02,
        };
        // The right shoulder 0.1 m further than the left; the left arm says 2.0, the right 2.3.
        let [left, right] =
            on_one_trunk([Some(fix(0.2, 2.0, 0.1)), Some(fix(-0.2, 2.3, 0.1))], 0.1)
                .map(Option::unwrap);
        assert!(left.position.z > 2.0 && left.position.z < 2.2, "{left:?}");
        assert!(
            (right.position.z - left.position.z - 0.1).abs() < 0.05,
            "{right:?}"
        );
        assert!(left.depth_sigma_m < 0.1);
        // On its own fix's ray.
        assert!((left.position.x / left.position.z - 0.1).abs() < 1e-6);
        // One arm alone is left as it is.
        let one = [Some(fix(0.2, 2.0, 0.1)), None];
        assert_eq!(on_one_trunk(one, 0.1), one);
    }

    #[test]
    fn an_arm_along_the_ray_leaves_the_guess() {
        // Pointing straight at the camera along the shoulder's ray: nothing to tell the depth by.
        let s = Vec3::new(0.0, 0.0, 2.5);
        let (seen, joints) = views(s, Vec3::new(0.0, 0.0, 2.2), Vec3::new(0.0, 0.0, 1.95), 0.9);
        let fix = place_shoulder(seen, &joints).unwrap();
        assert!((fix.position.z - seen.z).abs() < 1e-3, "{fix:?}");
        assert!(fix.depth_sigma_m > 0.25, "{fix:?}");
    }

    #[test]
    fn a_joint_behind_the_camera_or_on_another_limb_is_no_fix() {
        let s = Vec3::new(0.0, 0.0, 2.5);
        let (seen, mut joints) = views(s, Vec3::new(0.3, 0.0, 2.5), Vec3::new(0.55, 0.0, 2.5), 1.0);
        assert!(place_shoulder(seen, &joints).is_some());
        joints[1].seen.z = -1.0;
        assert_eq!(place_shoulder(seen, &joints), None);
        assert_eq!(place_shoulder(Vec3::NAN, &joints[..1]), None);
        // The wrist seen on the other side of the body.
        joints[1].seen = Vec3::new(-0.6, -0.3, 2.5);
        assert_eq!(place_shoulder(seen, &joints), None);
    }
}
