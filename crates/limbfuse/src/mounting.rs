//! Mounting calibration (ours): how an IMU sits on its bone, found from the camera.
//!
//! The paper straps each sensor with its x axis along the bone [§3]; people do not. A 6-axis IMU
//! knows its tilt but not its heading, and nothing of how it is worn: the bone's axis in the
//! sensor frame `a` (two unknowns) and the heading `h` of the filter's earth frame in camera space
//! (one more). Each frame in which Kinect sees the bone gives its direction `b` in camera space,
//! and the filter gives the sensor's tilted orientation `p` (sensor frame to camera space before
//! heading), with
//!
//! ```text
//! b = Y(h) · p · a          (Y: rotation about camera +y)
//! ```
//!
//! One still pose leaves a circle of solutions; so does a bone turning about the vertical only
//! (the turn commutes with `Y`). A bone turning about any horizontal axis (one arm raise, an arm
//! dropping to the side) tells both. [`MountingSearch`] solves it by least squares: for a heading
//! `h`, the directions `cᵢ(h) = pᵢ⁻¹ Y(−h) bᵢ` are Kinect's bones brought into the sensor frame;
//! at the true heading they all point along `a`, so `h` maximises `|Σ wᵢ cᵢ(h)|` and `a` is that
//! sum's direction. `Σ wᵢ cᵢ(h) = A cos h + B sin h + C` with three running sums, so the search
//! keeps no history and costs the same after an hour as after a second.
//!
//! # Example
//!
//! ```
//! use glam::{Quat, Vec3};
//! use limbfuse::mounting::MountingSearch;
//!
//! // A sensor worn upside down across the bone (its y axis along it), in an earth frame turned
//! // 70° from the camera's; the arm is raised from hanging to out to the side.
//! let axis = Vec3::Y;
//! let heading = 70f32.to_radians();
//! let mut search = MountingSearch::default();
//! for k in 0..=30 {
//!     let raised = Quat::from_rotation_z(-1.5 * k as f32 / 30.0);
//!     let bone = raised * Vec3::NEG_Y;
//!     let sensor_to_camera = Quat::from_rotation_arc(axis, bone) * Quat::from_rotation_y(0.4);
//!     let tilted = Quat::from_rotation_y(-heading) * sensor_to_camera;
//!     search.update(tilted, bone, 1.0);
//! }
//! let found = search.estimate().expect("the raise tells the mounting");
//! assert!((found.heading_rad - heading).abs() < 1e-3);
//! assert!(found.axis.distance(axis) < 1e-3);
//! ```

use glam::{DVec3, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// How the IMUs are worn, as the fusion assumes it ([`crate::fusion::FusionConfig::mounting`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Mounting {
    /// Each sensor's x axis along its bone, pointing away from the body (the recommended
    /// strapping): tracked from the calibration pose on.
    #[default]
    AlongBone,
    /// Any way round (upside down, across the bone, on the inside of the arm): after the
    /// calibration pose, the arm follows the camera until a movement tells the mounting (one arm
    /// raise, or any turn about a horizontal axis; see [`MountingSearch`]), then its IMUs take
    /// over. Under the limbfuse method only; the paper's methods assume [`Mounting::AlongBone`].
    Find,
}

/// The mounting found by a [`MountingSearch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountingEstimate {
    /// Heading of the filter's earth frame in camera space, radians about camera +y (as
    /// [`crate::fusion::imu_channel::ImuAlignment::heading_rad`]).
    pub heading_rad: f32,
    /// The bone's axis in the sensor frame (unit; from the proximal joint toward the distal).
    pub axis: Vec3,
    /// The heading's standard error estimated from the fit, radians.
    pub heading_sigma_rad: f32,
}

/// Least-squares search for an IMU's mounting and heading from Kinect's bone directions; see the
/// module docs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MountingSearch {
    /// `Σ wᵢ pᵢ⁻¹ (bx, 0, bz)`: the sum's `cos h` part.
    cos_part: DVec3,
    /// `Σ wᵢ pᵢ⁻¹ (−bz, 0, bx)`: the sum's `sin h` part.
    sin_part: DVec3,
    /// `Σ wᵢ pᵢ⁻¹ (0, by, 0)`: the part a heading does not turn.
    fixed_part: DVec3,
    /// `Σ wᵢ (bx² + bz²)`: how much the directions turn with the heading.
    horizontal: f64,
    /// `Σ wᵢ`.
    weight: f64,
}

impl MountingSearch {
    /// Evidence needed, in frames' weight times the spread of the directions' turn with heading
    /// (a bone swung through 90° about a horizontal axis gives about 0.1 per frame).
    pub const MIN_EVIDENCE: f64 = 3.0;
    /// The heading's estimated standard error must be below this, radians (5°): a first
    /// estimate, which the fusion refines over the poses that follow.
    pub const MAX_HEADING_SIGMA_RAD: f64 = 0.087;
    /// Kinect's bone directions are smoothed over frames, so their errors are not independent:
    /// the standard error is inflated by this (about √ of the frames one error lasts).
    const CORRELATION: f64 = 1.0;

    /// Adds one frame: the sensor's orientation from the filter tilted into camera space but not
    /// yet turned by a heading (`earth_to_camera_tilt · sensor_to_earth`), Kinect's bone
    /// direction at the same instant (camera space; normalised here) and the frame's weight.
    /// A bone of zero length or a non-finite input is skipped.
    pub fn update(&mut self, sensor_to_tilted: Quat, bone: Vec3, weight: f32) {
        let Some(b) = bone.try_normalize() else {
            return;
        };
        if !(weight > 0.0 && weight.is_finite() && sensor_to_tilted.is_finite()) {
            return;
        }
        let back = sensor_to_tilted.normalize().as_dquat().inverse();
        let (b, w) = (b.as_dvec3(), f64::from(weight));
        self.cos_part += w * (back * DVec3::new(b.x, 0.0, b.z));
        self.sin_part += w * (back * DVec3::new(-b.z, 0.0, b.x));
        self.fixed_part += w * (back * DVec3::new(0.0, b.y, 0.0));
        self.horizontal += w * (b.x * b.x + b.z * b.z);
        self.weight += w;
    }

    /// Total weight taken.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// Weight taken times how far from vertical the bones were (`Σ wᵢ (bx² + bz²)`): what a
    /// heading is fitted from.
    pub fn horizontal_weight(&self) -> f64 {
        self.horizontal
    }

    /// The mounting, once the bone has turned enough (about a horizontal axis) to tell it:
    /// `None` before, or while two headings fit nearly as well.
    pub fn estimate(&self) -> Option<MountingEstimate> {
        // The agreement every 5°: where the best heading is looked for, and any rival peak.
        let grid: [f64; GRID] = std::array::from_fn(|k| self.agreement(grid_heading(k)));
        let (heading, agreement, evidence) = self.best_heading(&grid)?;
        if evidence < Self::MIN_EVIDENCE {
            return None;
        }
        // Scatter of the brought-in directions about their mean: |mean| ≈ 1 − σ²/2.
        let sigma = (2.0 * (1.0 - agreement)).max(0.0).sqrt();
        let heading_sigma = Self::CORRELATION * sigma / evidence.sqrt();
        if heading_sigma > Self::MAX_HEADING_SIGMA_RAD {
            return None;
        }
        // A second peak that fits almost as well: the two headings are not told apart yet.
        let rival = (0..GRID)
            .filter(|&k| {
                let (before, after) = (grid[(k + GRID - 1) % GRID], grid[(k + 1) % GRID]);
                grid[k] >= before
                    && grid[k] >= after
                    && angle_between(grid_heading(k), heading) > 2.0 * GRID_STEP_RAD
            })
            .map(|k| grid[k])
            .fold(0.0, f64::max);
        if rival > agreement - (1.0 - agreement).max(0.002) * 4.0 {
            return None;
        }
        let axis = self.sum(heading).normalize_or_zero().as_vec3();
        Some(MountingEstimate {
            heading_rad: heading as f32,
            axis: axis.try_normalize()?,
            heading_sigma_rad: heading_sigma as f32,
        })
    }

    /// The heading that best fits an axis already known (a restored or earlier mounting):
    /// `Σ wᵢ a · cᵢ(h)` is maximal at `atan2(a · B, a · A)`. `None` before any bone off the
    /// vertical.
    pub fn heading_for_axis(&self, axis: Vec3) -> Option<f32> {
        let a = axis.try_normalize()?.as_dvec3();
        let (x, y) = (a.dot(self.cos_part), a.dot(self.sin_part));
        (x.hypot(y) > 1e-6 * self.weight.max(1.0)).then(|| y.atan2(x) as f32)
    }

    /// `Σ wᵢ cᵢ(h)`.
    fn sum(&self, h: f64) -> DVec3 {
        self.cos_part * h.cos() + self.sin_part * h.sin() + self.fixed_part
    }

    /// `|Σ wᵢ cᵢ(h)| / Σ wᵢ`: 1 when every direction agrees.
    fn agreement(&self, h: f64) -> f64 {
        self.sum(h).length() / self.weight
    }

    /// The best heading, its agreement and the evidence (weight times the spread of the
    /// directions' turn with heading), once anything was taken; `grid` is the agreement every 5°.
    fn best_heading(&self, grid: &[f64; GRID]) -> Option<(f64, f64, f64)> {
        if !(self.weight > 0.0) {
            return None;
        }
        let step = GRID_STEP_RAD;
        let mut best = (0..GRID)
            .map(|k| (grid_heading(k), grid[k]))
            .fold(
                (0.0, f64::NEG_INFINITY),
                |b, c| if c.1 > b.1 { c } else { b },
            )
            .0;
        // Golden-section search within a step either side.
        let (mut lo, mut hi) = (best - step, best + step);
        let ratio = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..40 {
            let (m1, m2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
            if self.agreement(m1) < self.agreement(m2) {
                lo = m1;
            } else {
                hi = m2;
            }
        }
        best = wrap((lo + hi) / 2.0);
        // The directions' derivatives dcᵢ/dh have |dcᵢ|² = bx² + bz²; their mean is
        // −A sin h + B cos h over Σ wᵢ. Their spread is what a wrong heading shows.
        let mean_turn = (self.sin_part * best.cos() - self.cos_part * best.sin()) / self.weight;
        let spread = (self.horizontal / self.weight - mean_turn.length_squared()).max(0.0);
        Some((best, self.agreement(best), spread * self.weight))
    }
}

/// Headings tried before the best is refined: every 5°.
const GRID: usize = 72;
const GRID_STEP_RAD: f64 = std::f64::consts::TAU / GRID as f64;

fn grid_heading(k: usize) -> f64 {
    k as f64 * GRID_STEP_RAD
}

/// `h` in (−π, π].
fn wrap(h: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let h = h.rem_euclid(tau);
    if h > std::f64::consts::PI { h - tau } else { h }
}

/// The angle between two headings, in [0, π].
fn angle_between(a: f64, b: f64) -> f64 {
    wrap(a - b).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of a bone raised from hanging to out to the side (rotation about the camera's z),
    /// worn with `axis` along the bone and rolled `roll` about it, in an earth frame at `heading`.
    fn raise(search: &mut MountingSearch, axis: Vec3, roll: f32, heading: f32, noise: f32) {
        let mut state = 12345u32;
        let mut jitter = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        for k in 0..=45 {
            let raised = Quat::from_rotation_z(-1.5 * k as f32 / 45.0);
            let bone = raised * Vec3::NEG_Y;
            let sensor_to_camera =
                Quat::from_rotation_arc(axis, bone) * Quat::from_axis_angle(axis, roll);
            let tilted = Quat::from_rotation_y(-heading) * sensor_to_camera;
            let seen = bone + noise * Vec3::new(jitter(), jitter(), jitter());
            search.update(tilted, seen, 1.0);
        }
    }

    #[test]
    fn a_raise_tells_any_mounting_and_heading() {
        for (axis, roll, heading_deg) in [
            (Vec3::X, 0.0, 0.0),
            (Vec3::NEG_X, 1.0, 120.0),
            (Vec3::new(0.3, -0.8, 0.5).normalize(), 2.5, -75.0),
            (Vec3::Z, -0.7, 179.0),
        ] {
            let heading = (heading_deg as f32).to_radians();
            let mut search = MountingSearch::default();
            raise(&mut search, axis, roll, heading, 0.0);
            let found = search.estimate().expect("told");
            assert!(
                angle_between(f64::from(found.heading_rad), f64::from(heading)) < 1e-3,
                "{heading_deg}: {}",
                found.heading_rad.to_degrees()
            );
            assert!(
                found.axis.angle_between(axis) < 1e-3,
                "{axis}: {}",
                found.axis
            );
            let known = search.heading_for_axis(axis).expect("off vertical");
            assert!(angle_between(f64::from(known), f64::from(heading)) < 1e-3);
        }
    }

    #[test]
    fn kinect_noise_costs_a_degree_or_two() {
        let axis = Vec3::new(-0.2, 0.9, 0.4).normalize();
        let heading = 33f32.to_radians();
        let mut search = MountingSearch::default();
        // Two raises with noise of about 3° on each direction.
        raise(&mut search, axis, 0.8, heading, 0.09);
        raise(&mut search, axis, 0.8, heading, 0.09);
        let found = search.estimate().expect("told despite the noise");
        let heading_error = angle_between(f64::from(found.heading_rad), f64::from(heading));
        assert!(
            heading_error < 2f64.to_radians(),
            "{}",
            heading_error.to_degrees()
        );
        assert!(found.axis.angle_between(axis) < 2f32.to_radians());
    }

    #[test]
    fn a_still_bone_or_a_turn_about_the_vertical_tells_nothing() {
        let axis = Vec3::new(0.0, 0.6, 0.8);
        let heading = 0.5f32;
        let mut still = MountingSearch::default();
        let mut swing = MountingSearch::default();
        for k in 0..90 {
            let bone = Vec3::X;
            let worn = Quat::from_rotation_arc(axis, bone);
            still.update(Quat::from_rotation_y(-heading) * worn, bone, 1.0);
            // Arms forward: a horizontal swing of 90°, a turn about the vertical.
            let turn = Quat::from_rotation_y(k as f32 / 90.0 * 1.57);
            swing.update(
                Quat::from_rotation_y(-heading) * turn * worn,
                turn * bone,
                1.0,
            );
        }
        assert_eq!(still.estimate(), None);
        assert_eq!(swing.estimate(), None);
        assert_eq!(MountingSearch::default().estimate(), None);
    }

    #[test]
    fn bad_input_is_skipped() {
        let mut search = MountingSearch::default();
        search.update(Quat::IDENTITY, Vec3::ZERO, 1.0);
        search.update(Quat::IDENTITY, Vec3::NAN, 1.0);
        search.update(Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0), Vec3::X, 1.0);
        search.update(Quat::IDENTITY, Vec3::X, f32::NAN);
        assert_eq!(search.weight(), 0.0);
        assert_eq!(search.estimate(), None);
    }
}
