//! Fits: the rigid transform between two point sets, and the symmetric eigen-solver under it.

use limbfuse::glam::{DQuat, DVec3};

/// The angle between two directions, degrees (0 to 180; either may be of any length but zero).
///
/// `atan2` of the cross and dot products, not `acos` of the normalised dot: it keeps its
/// precision near 0° and 180°, where frame-to-frame jitter lives.
pub fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b)).to_degrees()
}

/// The rotation and translation minimising `Σ |R pᵢ + t − qᵢ|²` (Horn 1987): the rotation is the
/// unit eigenvector of the largest eigenvalue of a symmetric 4×4 matrix built from the
/// cross-covariance. `p[i]` pairs with `q[i]`: the slices have the same length. With no points it
/// is the identity.
///
/// ```
/// use limbfuse::glam::{DQuat, DVec3};
/// use limbfuse_eval::fit::rigid_fit;
///
/// let p = [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ZERO];
/// let r = DQuat::from_rotation_z(0.5);
/// let q: Vec<DVec3> = p.iter().map(|v| r * *v + DVec3::new(1.0, 2.0, 3.0)).collect();
/// let (rotation, translation) = rigid_fit(&p, &q);
/// assert!(rotation.angle_between(r) < 1e-9);
/// assert!(translation.distance(DVec3::new(1.0, 2.0, 3.0)) < 1e-9);
/// ```
pub fn rigid_fit(p: &[DVec3], q: &[DVec3]) -> (DQuat, DVec3) {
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

/// Cyclic Jacobi on a symmetric 4×4 matrix: the unit eigenvector of the largest eigenvalue.
///
/// Only the symmetric part is meaningful; a matrix that is not symmetric gives no useful answer.
///
/// ```
/// use limbfuse_eval::fit::largest_eigenvector;
///
/// let a = [
///     [1.0, 0.0, 0.0, 0.0],
///     [0.0, 5.0, 0.0, 0.0],
///     [0.0, 0.0, 2.0, 0.0],
///     [0.0, 0.0, 0.0, -7.0],
/// ];
/// assert_eq!(largest_eigenvector(a).map(f64::abs), [0.0, 1.0, 0.0, 0.0]);
/// ```
pub fn largest_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    // Jacobi converges quadratically: 4×4 needs a handful of sweeps; 50 is a bound, not a cost.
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

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::glam::EulerRot;

    fn points() -> Vec<DVec3> {
        (0..12)
            .map(|i| {
                let i = f64::from(i);
                DVec3::new(i.sin(), (2.0 * i).cos(), 0.1 * i * i - 1.0)
            })
            .collect()
    }

    #[test]
    fn rigid_fit_recovers_a_known_rotation_and_translation() {
        let r = DQuat::from_euler(EulerRot::XYZ, 0.4, -1.2, 2.5);
        let t = DVec3::new(0.3, -1.0, 2.0);
        let p = points();
        let q: Vec<DVec3> = p.iter().map(|v| r * *v + t).collect();
        let (found, offset) = rigid_fit(&p, &q);
        assert!(found.angle_between(r) < 1e-9, "{found:?}");
        assert!(offset.distance(t) < 1e-9);
    }

    #[test]
    fn rigid_fit_of_a_half_turn_and_of_noisy_points() {
        // 180° about an axis: the quaternion's scalar part is 0, the eigenvector has no w.
        let r = DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.0).normalize(), std::f64::consts::PI);
        let p = points();
        let q: Vec<DVec3> = p.iter().map(|v| r * *v).collect();
        let (found, offset) = rigid_fit(&p, &q);
        assert!(found.angle_between(r) < 1e-9, "{found:?}");
        assert!(offset.length() < 1e-9);
        // Millimetre noise moves the fit by little: the least squares average it out.
        let wobble =
            |i: usize| 1e-3 * DVec3::new((7.0 * i as f64).sin(), (3.0 * i as f64).cos(), 0.0);
        let r = DQuat::from_rotation_y(0.8);
        let noisy: Vec<DVec3> = p
            .iter()
            .enumerate()
            .map(|(i, v)| r * *v + wobble(i))
            .collect();
        let (found, _) = rigid_fit(&p, &noisy);
        assert!(found.angle_between(r).to_degrees() < 0.2, "{found:?}");
    }

    #[test]
    fn the_largest_eigenvector_of_a_symmetric_matrix() {
        // [[2, 1], [1, 2]] has eigenvalue 3 along (1, 1) / √2; the rest is diagonal below it.
        let a = [
            [2.0, 1.0, 0.0, 0.0],
            [1.0, 2.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, -4.0],
        ];
        let v = largest_eigenvector(a);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (v[0].abs() - h).abs() < 1e-12 && (v[1] - v[0]).abs() < 1e-12,
            "{v:?}"
        );
        assert!(v[2].abs() < 1e-12 && v[3].abs() < 1e-12);
    }

    #[test]
    fn angles_between_directions() {
        assert!((angle_deg(DVec3::X, DVec3::Y) - 90.0).abs() < 1e-12);
        assert!((angle_deg(DVec3::X, -2.0 * DVec3::X) - 180.0).abs() < 1e-12);
        assert_eq!(angle_deg(DVec3::Z, 3.0 * DVec3::Z), 0.0);
    }
}
