//! The whole body as a character tool wants it: on a stage with the floor at height 0, as a rest
//! skeleton and each bone's rotation relative to its parent. What the BVH writer
//! ([`export`](crate::export)) and the VMC encoder (`vmc`, feature `vmc`) share.
//!
//! A [`WholeBody`] is in the camera's frame: the floor is somewhere below the sensor and the user
//! a few metres in front of it. A character tool (Blender, a VMC receiver) wants the character
//! standing on its ground at its origin. Three pieces get it there:
//!
//! - [`Ground`]: the floor in camera space, from the camera's floor plane where it reports one
//!   ([`Ground::from_floor_plane`]), otherwise from the feet ([`GroundEstimate`]: a low
//!   percentile of the lower foot's height).
//! - [`Stage`]: camera space to the character's world, Y up with the floor at y = 0, the character
//!   facing +Z (its left +X) when the user faces the camera, the horizontal origin under an anchor
//!   (the first frame's hips).
//! - [`RestSkeleton`]: the T-pose skeleton with the session's bone lengths ([`SkeletonEstimate`]),
//!   as BVH offsets and VMC local positions; [`local_rotation`] is each bone's rotation against
//!   its parent, T-pose = identity.
//!
//! ```
//! use limbfuse::glam::Vec3;
//! use limbfuse::whole_body::{Bone, WholeBody};
//! use limbfuse_io::character::{GroundEstimate, Stage};
//!
//! // A user in a T-pose 2.5 m from a sensor mounted above them.
//! let body = WholeBody::t_pose(Vec3::new(0.2, -0.4, 2.5));
//! let mut feet = GroundEstimate::whole_session();
//! feet.add(&body);
//! let ground = feet.ground().expect("feet seen");
//! let stage = Stage::new(ground, body.head(Bone::Hips));
//! // On the stage the feet are on the floor and the hips straight above the origin.
//! assert!(stage.point(body.tail(Bone::LeftFoot)).y.abs() < 1e-5);
//! let hips = stage.point(body.head(Bone::Hips));
//! assert!(hips.x.abs() < 1e-6 && hips.z.abs() < 1e-6 && hips.y > 0.8);
//! ```

use std::collections::VecDeque;

use limbfuse::glam::{Quat, Vec3};
use limbfuse::whole_body::{Bone, WholeBody};
use limbfuse::{FloorPlane, Side};

/// The floor, camera space: a plane with the side the user stands on up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    /// Unit normal, pointing up from the floor, camera space.
    up: Vec3,
    /// Height of the camera's origin above the floor, m (`d` of the plane `up · p + d = 0`).
    offset: f32,
}

/// Where a [`Ground`] came from, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroundSource {
    /// The camera's own floor plane (Kinect's `vFloorClipPlane`).
    FloorPlane,
    /// A low percentile of the lower foot's height ([`GroundEstimate`]).
    Feet,
}

impl Ground {
    /// The floor from the camera's floor plane `[a, b, c, d]` (`a x + b y + c z + d = 0`, camera
    /// space, Kinect's `vFloorClipPlane`: `(a, b, c)` the floor's up, `d` the sensor's height).
    ///
    /// `None` where it is no floor the user can stand on ([`FloorPlane::up_and_height`]: all
    /// zeros, as a sensor reports before it finds the floor, non-finite, more than 60° from the
    /// camera's up, or too far away).
    pub fn from_floor_plane(plane: [f32; 4]) -> Option<Ground> {
        let (up, offset) = FloorPlane {
            timestamp: 0.0,
            plane,
        }
        .up_and_height()?;
        Some(Ground { up, offset })
    }

    /// A level floor (the camera's y axis vertical) at camera height `floor_y`, m.
    pub fn level(floor_y: f32) -> Ground {
        Ground {
            up: Vec3::Y,
            offset: -floor_y,
        }
    }

    /// The floor's up, a unit vector in camera space.
    pub fn up(&self) -> Vec3 {
        self.up
    }

    /// Height of a camera-space point above the floor, m.
    pub fn height(&self, point: Vec3) -> f32 {
        self.up.dot(point) + self.offset
    }
}

/// Values seen recently (or all of them), for a quantile: a running median or a low percentile
/// that a few outliers cannot move.
#[derive(Debug, Clone, Default)]
pub struct RecentValues {
    values: VecDeque<f32>,
    /// How many to keep; `None` keeps all.
    capacity: Option<usize>,
}

impl RecentValues {
    /// Keeps every value (a whole session's statistic).
    pub fn all() -> RecentValues {
        RecentValues::default()
    }

    /// Keeps the latest `capacity` values (at least one): a running statistic.
    pub fn latest(capacity: usize) -> RecentValues {
        RecentValues {
            values: VecDeque::new(),
            capacity: Some(capacity.max(1)),
        }
    }

    /// Adds a value; non-finite ones are skipped (they say nothing about a quantile).
    pub fn push(&mut self, value: f32) {
        if !value.is_finite() {
            return;
        }
        if let Some(capacity) = self.capacity
            && self.values.len() >= capacity
        {
            self.values.pop_front();
        }
        self.values.push_back(value);
    }

    /// Values kept.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether no value is kept.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The `q` quantile (0 the least, 0.5 the median, 1 the most) of the values kept, the
    /// nearest-rank one; `None` with none.
    pub fn quantile(&self, q: f64) -> Option<f32> {
        if self.values.is_empty() {
            return None;
        }
        let mut sorted: Vec<f32> = self.values.iter().copied().collect();
        let rank = ((sorted.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        let (_, value, _) = sorted.select_nth_unstable_by(rank, f32::total_cmp);
        Some(*value)
    }
}

/// The floor from the feet: a low percentile of the lower foot's height (camera y), where no
/// floor plane is known. The lower of the two feet is on the floor whenever the user stands or
/// walks; a low percentile rather than the least keeps a few noisy frames below the floor from
/// sinking it.
#[derive(Debug, Clone)]
pub struct GroundEstimate {
    heights: RecentValues,
}

impl GroundEstimate {
    /// The percentile of the lower foot's height taken as the floor.
    pub const QUANTILE: f64 = 0.1;

    /// Over every body added (a session file).
    pub fn whole_session() -> GroundEstimate {
        GroundEstimate {
            heights: RecentValues::all(),
        }
    }

    /// Over the latest `frames` bodies added (a live stream: the floor follows a sensor that is
    /// moved).
    pub fn latest(frames: usize) -> GroundEstimate {
        GroundEstimate {
            heights: RecentValues::latest(frames),
        }
    }

    /// Adds a body's lower foot, where the camera saw a foot.
    pub fn add(&mut self, body: &WholeBody) {
        let seen = [Bone::LeftFoot, Bone::RightFoot]
            .into_iter()
            .filter(|&foot| body.seen(foot))
            .map(|foot| body.tail(foot).y);
        if let Some(lowest) = seen.reduce(f32::min) {
            self.heights.push(lowest);
        }
    }

    /// The floor: level (the camera's y taken as vertical) at the percentile; `None` before any
    /// foot was seen.
    pub fn ground(&self) -> Option<Ground> {
        self.heights.quantile(Self::QUANTILE).map(Ground::level)
    }
}

/// The character's world, and the way to it from camera space: Y up with the floor at y = 0, the
/// character facing +Z with its left +X when the user faces the camera (BVH's convention, and
/// glTF's), right-handed, metres, the horizontal origin under an anchor point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    /// Camera space to the stage's axes.
    turn: Quat,
    /// Added after turning: lifts the floor to 0 and the anchor over the origin.
    shift: Vec3,
    ground: Ground,
}

impl Stage {
    /// The stage for `ground` with the origin under `anchor` (camera space; the first frame's
    /// hips, so the character starts at the origin).
    pub fn new(ground: Ground, anchor: Vec3) -> Stage {
        // Tilt the floor's up onto camera y, then half a turn about it: a user facing the camera
        // faces camera −z, the stage's +Z.
        let turn = Quat::from_rotation_y(std::f32::consts::PI)
            * Quat::from_rotation_arc(ground.up(), Vec3::Y);
        let anchor = turn * anchor;
        // After turning, a point's y is `up · p`; the floor is at `−offset`.
        let shift = Vec3::new(-anchor.x, ground.height(Vec3::ZERO), -anchor.z);
        Stage {
            turn: turn.normalize(),
            shift,
            ground,
        }
    }

    /// The ground the stage stands on.
    pub fn ground(&self) -> Ground {
        self.ground
    }

    /// A camera-space point on the stage, m.
    pub fn point(&self, camera: Vec3) -> Vec3 {
        self.turn * camera + self.shift
    }

    /// A camera-space direction on the stage.
    pub fn direction(&self, camera: Vec3) -> Vec3 {
        self.turn * camera
    }

    /// The bone's rotation away from its T-pose, on the stage: identity for a user in a T-pose
    /// facing the camera, the turn that takes the rest skeleton's bone to where it is.
    pub fn bone_rotation(&self, body: &WholeBody, bone: Bone) -> Quat {
        // `from_t_pose` takes the body's frame (x left, y up, z forward) to camera space; the
        // stage's axes are the body's frame at rest.
        (self.turn * body.from_t_pose(bone)).normalize()
    }
}

/// The bone's rotation against its parent's, T-pose = identity (for the hips, the root, its
/// rotation on `stage`): what BVH channels and VMC's local rotations carry.
pub fn local_rotation(stage: &Stage, body: &WholeBody, bone: Bone) -> Quat {
    match bone.parent() {
        None => stage.bone_rotation(body, bone),
        // The stage's turn cancels: parent⁻¹ · child of the same frame's rotations.
        Some(parent) => (body.from_t_pose(parent).inverse() * body.from_t_pose(bone)).normalize(),
    }
}

/// Bones with no child: where BVH puts an `End Site`.
pub fn is_leaf(bone: Bone) -> bool {
    !Bone::ALL.iter().any(|b| b.parent() == Some(bone))
}

/// The T-pose skeleton a character is built from: each bone's head relative to its parent's
/// head, in the rest frame (x the character's left, y up, z forward: the stage's axes), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestSkeleton {
    lengths: [f32; Bone::COUNT],
    /// The hip joints (the upper legs' heads) from the hips' head, rest frame, left then right.
    hip_joints: [Vec3; 2],
    /// Each foot's rest slope toward the floor, radians, left then right
    /// ([`WholeBody::foot_slope_rad`]).
    foot_slopes: [f32; 2],
}

impl RestSkeleton {
    /// A skeleton of typical adult lengths ([`Bone::typical_length_m`]), for before any body.
    pub fn typical() -> RestSkeleton {
        RestSkeleton::from_body(&WholeBody::t_pose(Vec3::ZERO))
    }

    /// The skeleton with one body's lengths.
    pub fn from_body(body: &WholeBody) -> RestSkeleton {
        let mut estimate = SkeletonEstimate::whole_session();
        estimate.add(body);
        estimate.skeleton()
    }

    /// The bone's length, m.
    pub fn length(&self, bone: Bone) -> f32 {
        self.lengths[bone as usize]
    }

    /// The bone's head relative to its parent's head, rest frame, m (zero for the hips): BVH's
    /// `OFFSET`, VMC's local position.
    pub fn offset(&self, bone: Bone) -> Vec3 {
        match bone {
            Bone::Hips => Vec3::ZERO,
            Bone::LeftUpperLeg => self.hip_joints[0],
            Bone::RightUpperLeg => self.hip_joints[1],
            _ => bone.parent().map_or(Vec3::ZERO, |parent| self.end(parent)),
        }
    }

    /// The bone's tail relative to its head, rest frame, m: a leaf's BVH `End Site`. A foot
    /// slopes toward the floor as the user stood ([`WholeBody::with_standing_feet`]), so a
    /// standing foot's tail is where the camera saw it.
    pub fn end(&self, bone: Bone) -> Vec3 {
        let foot_slope = bone
            .side()
            .map_or(0.0, |side| self.foot_slopes[side as usize]);
        bone.rest_direction(foot_slope) * self.length(bone)
    }
}

/// The rest skeleton's lengths as the median over the bodies added, so that a few bad frames do
/// not stretch a bone. Only bones the camera saw count; one it never saw keeps its typical length.
#[derive(Debug, Clone)]
pub struct SkeletonEstimate {
    lengths: Vec<RecentValues>,
    /// Per side, per axis of the rest frame.
    hip_joints: Vec<RecentValues>,
    /// Per side.
    foot_slopes: Vec<RecentValues>,
}

impl SkeletonEstimate {
    /// Over every body added (a session file).
    pub fn whole_session() -> SkeletonEstimate {
        SkeletonEstimate::with(RecentValues::all())
    }

    /// Over the latest `frames` bodies added (a live stream).
    pub fn latest(frames: usize) -> SkeletonEstimate {
        SkeletonEstimate::with(RecentValues::latest(frames))
    }

    fn with(empty: RecentValues) -> SkeletonEstimate {
        SkeletonEstimate {
            lengths: vec![empty.clone(); Bone::COUNT],
            hip_joints: vec![empty.clone(); 6],
            foot_slopes: vec![empty; 2],
        }
    }

    /// Bodies the estimate holds (at most the window's length).
    pub fn frames(&self) -> usize {
        // Every body adds its hip joints.
        self.hip_joints[0].len()
    }

    /// Adds a body's lengths and its feet's rest slopes.
    pub fn add(&mut self, body: &WholeBody) {
        for side in [Side::Left, Side::Right] {
            self.foot_slopes[side as usize].push(body.foot_slope_rad(side));
        }
        for bone in Bone::ALL {
            if body.seen(bone) {
                self.lengths[bone as usize].push(body.length(bone));
            }
        }
        // The hip joints in the hips' rest frame: the segment frame's coordinates, turned into
        // the body's frame by the hips' T-pose frame.
        let hips = body.segment(Bone::Hips);
        for (side, leg) in [Bone::LeftUpperLeg, Bone::RightUpperLeg]
            .into_iter()
            .enumerate()
        {
            let local = Bone::Hips.t_pose_frame()
                * (hips.inverse() * (body.head(leg) - body.head(Bone::Hips)));
            for (axis, value) in local.to_array().into_iter().enumerate() {
                self.hip_joints[3 * side + axis].push(value);
            }
        }
    }

    /// The skeleton: median lengths (and feet's rest slopes), typical ones for bones never seen.
    pub fn skeleton(&self) -> RestSkeleton {
        let typical = WholeBody::t_pose(Vec3::ZERO);
        let mut lengths = [0.0; Bone::COUNT];
        for bone in Bone::ALL {
            lengths[bone as usize] = self.lengths[bone as usize]
                .quantile(0.5)
                .unwrap_or(bone.typical_length_m());
        }
        let hip_joint = |side: usize, leg: Bone| {
            let axis = |a: usize| self.hip_joints[3 * side + a].quantile(0.5);
            match (axis(0), axis(1), axis(2)) {
                (Some(x), Some(y), Some(z)) => Vec3::new(x, y, z),
                // The T-pose body faces the camera: turn its offset into the rest frame.
                _ => {
                    Quat::from_rotation_y(std::f32::consts::PI)
                        * (typical.head(leg) - typical.head(Bone::Hips))
                }
            }
        };
        RestSkeleton {
            lengths,
            hip_joints: [
                hip_joint(0, Bone::LeftUpperLeg),
                hip_joint(1, Bone::RightUpperLeg),
            ],
            foot_slopes: [0, 1].map(|side| self.foot_slopes[side].quantile(0.5).unwrap_or(0.0)),
        }
    }
}

/// Where each bone's head and tail are on `stage` when `skeleton` takes `body`'s rotations with its
/// hips at the body's: what a character tool shows for the frame (the rest skeleton's lengths, not
/// the frame's own). Heads then tails, indexed by bone.
pub fn posed_skeleton(
    stage: &Stage,
    skeleton: &RestSkeleton,
    body: &WholeBody,
) -> ([Vec3; Bone::COUNT], [Vec3; Bone::COUNT]) {
    let mut heads = [Vec3::ZERO; Bone::COUNT];
    let mut tails = [Vec3::ZERO; Bone::COUNT];
    let mut global = [Quat::IDENTITY; Bone::COUNT];
    for bone in Bone::ALL {
        let (head, rotation) = match bone.parent() {
            None => (
                stage.point(body.head(bone)),
                local_rotation(stage, body, bone),
            ),
            Some(parent) => {
                let parent_global = global[parent as usize];
                (
                    heads[parent as usize] + parent_global * skeleton.offset(bone),
                    parent_global * local_rotation(stage, body, bone),
                )
            }
        };
        let i = bone as usize;
        global[i] = rotation;
        heads[i] = head;
        tails[i] = head + rotation * skeleton.end(bone);
    }
    (heads, tails)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_floor_plane_gives_heights_and_a_bad_one_is_refused() {
        // A sensor 1.2 m up, pitched down 10°: the floor's up leans toward the sensor (−z).
        let pitch = 10f32.to_radians();
        let up = Vec3::new(0.0, pitch.cos(), -pitch.sin());
        let ground =
            Ground::from_floor_plane([up.x * 2.0, up.y * 2.0, up.z * 2.0, 2.4]).expect("a floor");
        assert!((ground.up() - up).length() < 1e-6);
        assert!((ground.height(Vec3::ZERO) - 1.2).abs() < 1e-6);
        assert!(ground.height(-up * 1.2).abs() < 1e-6);
        assert_eq!(Ground::from_floor_plane([0.0; 4]), None);
        assert_eq!(Ground::from_floor_plane([0.0, f32::NAN, 0.0, 1.0]), None);
        assert_eq!(Ground::from_floor_plane([1.0, 0.1, 0.0, 1.0]), None);
    }

    #[test]
    fn quantiles_are_nearest_rank_and_windows_forget() {
        let mut all = RecentValues::all();
        let mut latest = RecentValues::latest(3);
        for v in [5.0, 1.0, 4.0, 2.0, 3.0, f32::NAN] {
            all.push(v);
            latest.push(v);
        }
        assert_eq!(all.len(), 5);
        assert_eq!(all.quantile(0.0), Some(1.0));
        assert_eq!(all.quantile(0.5), Some(3.0));
        assert_eq!(all.quantile(1.0), Some(5.0));
        assert_eq!(latest.quantile(0.0), Some(2.0));
        assert_eq!(RecentValues::all().quantile(0.5), None);
    }

    #[test]
    fn the_rest_skeleton_rebuilds_a_t_pose_where_it_stands() {
        let body = WholeBody::t_pose(Vec3::new(0.3, -0.5, 2.2));
        let skeleton = RestSkeleton::from_body(&body);
        let mut feet = GroundEstimate::whole_session();
        feet.add(&body);
        let stage = Stage::new(feet.ground().expect("feet"), body.head(Bone::Hips));
        let (heads, tails) = posed_skeleton(&stage, &skeleton, &body);
        for bone in Bone::ALL {
            let i = bone as usize;
            assert!(
                heads[i].distance(stage.point(body.head(bone))) < 1e-5,
                "{bone:?}"
            );
            assert!(
                tails[i].distance(stage.point(body.tail(bone))) < 1e-5,
                "{bone:?}"
            );
            assert!((skeleton.length(bone) - bone.typical_length_m()).abs() < 1e-5);
            assert!(local_rotation(&stage, &body, bone).angle_between(Quat::IDENTITY) < 1e-3);
        }
        // The character's left is +X, forward +Z.
        assert!(tails[Bone::LeftHand as usize].x > 0.5);
        assert!(tails[Bone::LeftFoot as usize].z > 0.05);
        assert!(is_leaf(Bone::Head) && is_leaf(Bone::RightFoot) && !is_leaf(Bone::Chest));
    }
}
