//! Retargeting, without the ECS: a rig's rest pose in, each driven bone's local rotation out.
//!
//! Every bone is posed by its rotation away from the T-pose, `D` (what
//! [`WholeBody::from_t_pose`](limbfuse::whole_body::WholeBody::from_t_pose) gives, turned into
//! the character's frame). The rig's own T-pose is found from its rest pose, whatever that is: each
//! bone is swung by the shortest arc from its rest direction (head to the next bone's head) onto
//! its T-pose direction, so an A-pose rig, or one whose bones' local axes point anywhere, is
//! handled the same way; a foot keeps its modelled slope (it rests flat on the model's floor) and
//! is swung in heading only. A bone's target rotation in the model is then `D · T`, with `T` its
//! rotation in the rig's T-pose; its local rotation is what its parent's pose leaves to it.

use bevy::math::{Mat3, Quat, Vec3};
use bevy::transform::components::Transform;
use limbfuse::whole_body::Bone;

/// One node of a rig's hierarchy, as it rests: parents come before their children.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestNode {
    /// The parent's index, `None` for a child of the character's root.
    pub parent: Option<usize>,
    /// The node's rest transform relative to its parent.
    pub local: Transform,
}

/// Why a rig cannot be driven.
#[derive(Debug, Clone, PartialEq)]
pub enum RigError {
    /// A bone the avatar needs has no node.
    Missing(Bone),
    /// The rig's rest pose gives no left-right or up direction (both upper arms at one point,
    /// or the neck at the hips).
    Degenerate(&'static str),
}

impl std::fmt::Display for RigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RigError::Missing(bone) => write!(f, "the rig has no {} bone", bone.name()),
            RigError::Degenerate(what) => write!(f, "the rig's rest pose has no {what}"),
        }
    }
}

impl std::error::Error for RigError {}

#[derive(Debug, Clone, PartialEq)]
struct DrivenBone {
    bone: Bone,
    node: usize,
    rest_local: Quat,
    /// Index (in `Rig::bones`) of the nearest driven ancestor.
    ancestor: Option<usize>,
    /// The rest rotation from that ancestor (or the root) to this bone's parent.
    between: Quat,
    /// The bone's model rotation in the rig's T-pose.
    t_pose: Quat,
}

/// A rig ready to pose: its driven bones, in hierarchy order.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    bones: Vec<DrivenBone>,
    /// The body's frame (x left, y up, z forward) in the model.
    body_to_model: Quat,
}

/// The direction, in the model, a bone resting along `rest_dir` is swung onto for the rig's T-pose:
/// the bone's T-pose direction, except a foot's. A foot rests as the model has it, flat on its
/// floor with its ankle-to-toe line sloping as modelled, which is how the user's foot stands at
/// its rest ([`WholeBody::with_standing_feet`](limbfuse::whole_body::WholeBody::with_standing_feet)):
/// only its heading is swung, onto forward.
fn t_pose_direction(bone: Bone, rest_dir: Vec3, body_to_model: Quat) -> Vec3 {
    let t_pose = body_to_model * bone.t_pose_direction();
    if !matches!(bone, Bone::LeftFoot | Bone::RightFoot) {
        return t_pose;
    }
    let up = body_to_model * Vec3::Y;
    let rise = rest_dir.dot(up).clamp(-1.0, 1.0);
    t_pose * (1.0 - rise * rise).sqrt() + up * rise
}

/// Model transforms of the rest pose (rotation and position), parents first.
fn model_rest(nodes: &[RestNode]) -> Vec<(Quat, Vec3)> {
    let mut model: Vec<Transform> = Vec::with_capacity(nodes.len());
    for node in nodes {
        let parent = node.parent.and_then(|p| model.get(p).copied());
        model.push(parent.map_or(node.local, |p| p.mul_transform(node.local)));
    }
    // Rotations composed alone: a rig's scale (Mixamo's 0.01) must not leak into them.
    let mut rotations: Vec<Quat> = Vec::with_capacity(nodes.len());
    for node in nodes {
        let parent = node.parent.and_then(|p| rotations.get(p).copied());
        rotations.push((parent.unwrap_or(Quat::IDENTITY) * node.local.rotation).normalize());
    }
    rotations
        .into_iter()
        .zip(model)
        .map(|(r, t)| (r, t.translation))
        .collect()
}

impl Rig {
    /// The rig of `nodes` with `bones` mapped to node indices.
    ///
    /// # Errors
    ///
    /// A required bone (hips, both upper and lower arms) is missing, or the rest pose has no
    /// left-right or up direction.
    pub fn new(nodes: &[RestNode], bones: &[(Bone, usize)]) -> Result<Rig, RigError> {
        let rest = model_rest(nodes);
        let node_of = |bone: Bone| {
            bones
                .iter()
                .find(|(b, n)| *b == bone && *n < nodes.len())
                .map(|(_, n)| *n)
        };
        for bone in super::naming::REQUIRED_BONES {
            node_of(bone).ok_or(RigError::Missing(bone))?;
        }
        let head = |bone: Bone| node_of(bone).map(|n| rest[n].1);
        let (Some(hips), Some(left), Some(right)) = (
            head(Bone::Hips),
            head(Bone::LeftUpperArm),
            head(Bone::RightUpperArm),
        ) else {
            return Err(RigError::Missing(Bone::Hips));
        };
        let x = (left - right)
            .try_normalize()
            .ok_or(RigError::Degenerate("left-right direction"))?;
        let top = head(Bone::Neck)
            .or(head(Bone::Head))
            .unwrap_or((left + right) / 2.0);
        let up = top - hips;
        let y = (up - x * x.dot(up))
            .try_normalize()
            .ok_or(RigError::Degenerate("up direction"))?;
        let body_to_model = Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y))).normalize();

        let mut mapped: Vec<(Bone, usize)> = Bone::ALL
            .iter()
            .filter_map(|b| node_of(*b).map(|n| (*b, n)))
            .collect();
        mapped.sort_by_key(|(_, n)| *n);
        let mut driven: Vec<DrivenBone> = Vec::with_capacity(mapped.len());
        for (bone, node) in mapped {
            // The rest direction: to the next bone's head, else to the mean of the node's
            // children, else none (the bone is taken to rest in its T-pose direction).
            let children: Vec<Vec3> = nodes
                .iter()
                .enumerate()
                .filter(|(_, n)| n.parent == Some(node))
                .map(|(i, _)| rest[i].1)
                .collect();
            let tail = bone
                .next_in_chain()
                .and_then(head)
                .or_else(|| {
                    (!children.is_empty())
                        .then(|| children.iter().sum::<Vec3>() / children.len() as f32)
                })
                .filter(|t| t.distance(rest[node].1) > 1e-6);
            let swing = tail.map_or(Quat::IDENTITY, |t| {
                let rest_dir = (t - rest[node].1).normalize();
                Quat::from_rotation_arc(rest_dir, t_pose_direction(bone, rest_dir, body_to_model))
            });
            let mut ancestor = None;
            let mut up_the_tree = nodes[node].parent;
            while let Some(p) = up_the_tree {
                if let Some(i) = driven.iter().position(|d| d.node == p) {
                    ancestor = Some(i);
                    break;
                }
                up_the_tree = nodes[p].parent;
            }
            let parent_rest = nodes[node].parent.map_or(Quat::IDENTITY, |p| rest[p].0);
            let between = match ancestor {
                Some(i) => rest[driven[i].node].0.inverse() * parent_rest,
                None => parent_rest,
            };
            driven.push(DrivenBone {
                bone,
                node,
                rest_local: nodes[node].local.rotation,
                ancestor,
                between: between.normalize(),
                t_pose: (swing * rest[node].0).normalize(),
            });
        }
        Ok(Rig {
            bones: driven,
            body_to_model,
        })
    }

    /// The body's frame (x the character's left, y up, z forward) in the model, as found from the
    /// rest pose.
    pub fn body_to_model(&self) -> Quat {
        self.body_to_model
    }

    /// The driven bones and their nodes, in hierarchy order.
    pub fn bones(&self) -> impl Iterator<Item = (Bone, usize)> + '_ {
        self.bones.iter().map(|b| (b.bone, b.node))
    }

    /// Each driven bone's local rotation for a pose: `from_t_pose[bone]` is the bone's rotation
    /// away from its T-pose in the body's frame (x left, y up, z forward), `weight[bone]` how far
    /// (0 to 1) to go from the bone's rest toward it. Calls `write(node, local_rotation)` in
    /// hierarchy order.
    pub fn pose(
        &self,
        from_t_pose: &[Quat; Bone::COUNT],
        weight: &[f32; Bone::COUNT],
        mut write: impl FnMut(usize, Quat),
    ) {
        let mut model = [Quat::IDENTITY; Bone::COUNT];
        let to_model = self.body_to_model;
        for (i, bone) in self.bones.iter().enumerate() {
            let parent = bone.ancestor.map_or(Quat::IDENTITY, |a| model[a]) * bone.between;
            let b = bone.bone as usize;
            let target = to_model * from_t_pose[b] * to_model.inverse() * bone.t_pose;
            let target_local = (parent.inverse() * target).normalize();
            let w = weight[b].clamp(0.0, 1.0);
            let local = if w >= 1.0 {
                target_local
            } else {
                bone.rest_local.slerp(target_local, w).normalize()
            };
            model[i] = parent * local;
            write(bone.node, local);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A T-pose stick rig: hips, spine up, both arms out along ±x, each bone's local +y along
    /// the bone (as Blender exports them).
    fn stick_rig() -> (Vec<RestNode>, Vec<(Bone, usize)>) {
        let along = |d: Vec3| Quat::from_rotation_arc(Vec3::Y, d);
        let mut nodes = Vec::new();
        let mut bones = Vec::new();
        let mut add = |parent: Option<usize>, t: Vec3, r: Quat, bone: Option<Bone>| {
            nodes.push(RestNode {
                parent,
                local: Transform::from_translation(t).with_rotation(r),
            });
            if let Some(b) = bone {
                bones.push((b, nodes.len() - 1));
            }
            nodes.len() - 1
        };
        let hips = add(
            None,
            Vec3::new(0.0, 1.0, 0.0),
            Quat::IDENTITY,
            Some(Bone::Hips),
        );
        let chest = add(Some(hips), Vec3::Y * 0.4, Quat::IDENTITY, Some(Bone::Chest));
        for (s, upper, lower) in [
            (1.0, Bone::LeftUpperArm, Bone::LeftLowerArm),
            (-1.0, Bone::RightUpperArm, Bone::RightLowerArm),
        ] {
            let r = along(Vec3::X * s);
            let u = add(Some(chest), Vec3::new(0.2 * s, 0.1, 0.0), r, Some(upper));
            let l = add(Some(u), Vec3::Y * 0.3, Quat::IDENTITY, Some(lower));
            add(Some(l), Vec3::Y * 0.25, Quat::IDENTITY, None);
        }
        (nodes, bones)
    }

    #[test]
    fn at_rest_everywhere_the_rig_keeps_its_rest_rotations() {
        let (nodes, bones) = stick_rig();
        let rig = Rig::new(&nodes, &bones).expect("a rig");
        assert!(rig.body_to_model().angle_between(Quat::IDENTITY) < 1e-5);
        rig.pose(
            &[Quat::IDENTITY; Bone::COUNT],
            &[1.0; Bone::COUNT],
            |node, local| {
                let rest = nodes[node].local.rotation;
                assert!(local.angle_between(rest) < 1e-4, "node {node}");
            },
        );
    }

    #[test]
    fn a_missing_arm_is_named() {
        let (nodes, mut bones) = stick_rig();
        bones.retain(|(b, _)| *b != Bone::RightLowerArm);
        assert_eq!(
            Rig::new(&nodes, &bones),
            Err(RigError::Missing(Bone::RightLowerArm))
        );
    }

    #[test]
    fn zero_weight_is_the_rest_pose() {
        let (nodes, bones) = stick_rig();
        let rig = Rig::new(&nodes, &bones).expect("a rig");
        rig.pose(
            &[Quat::from_rotation_z(1.0); Bone::COUNT],
            &[0.0; Bone::COUNT],
            |node, local| assert!(local.angle_between(nodes[node].local.rotation) < 1e-5),
        );
    }
}
