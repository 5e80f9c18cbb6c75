//! The bone naming schemes characters come with, and which one a rig uses.

use bevy::reflect::Reflect;
use limbfuse::whole_body::Bone;

/// A rig's bone naming scheme, detected from its bone names (or given as a map).
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum RigNaming {
    /// Unreal's mannequin and Mesh2Motion: `pelvis`, `spine_01`, `upperarm_l`, `lowerarm_l`, …
    Unreal,
    /// Mixamo: `mixamorig:Hips`, `mixamorig:LeftArm`, `mixamorig:LeftForeArm`, … (any prefix
    /// before the `:`).
    Mixamo,
    /// VRM humanoid: `hips`, `spine`, `leftUpperArm`, `leftLowerArm`, …
    Vrm,
    /// Unity's `HumanBodyBones`: `Hips`, `Spine`, `LeftUpperArm`, `LeftLowerArm`, …
    Unity,
    /// Names from an [`AvatarBoneMap`](super::AvatarBoneMap).
    Custom,
}

impl RigNaming {
    /// The schemes tried, in this order, when a rig has no map.
    pub const DETECTED: [RigNaming; 4] = [
        RigNaming::Unreal,
        RigNaming::Mixamo,
        RigNaming::Vrm,
        RigNaming::Unity,
    ];

    /// The bone's name in this scheme (`None` for [`RigNaming::Custom`], whose names are the
    /// map's). Mixamo's are without the `mixamorig:` prefix.
    pub fn name_of(self, bone: Bone) -> Option<&'static str> {
        use Bone as B;
        let names: [&'static str; Bone::COUNT] = match self {
            RigNaming::Unreal => [
                "pelvis",
                "spine_01",
                // spine_03 (the upper chest) then follows spine_02 as it rests.
                "spine_02",
                "neck_01",
                "head",
                "clavicle_l",
                "upperarm_l",
                "lowerarm_l",
                "hand_l",
                "clavicle_r",
                "upperarm_r",
                "lowerarm_r",
                "hand_r",
                "thigh_l",
                "calf_l",
                "foot_l",
                "thigh_r",
                "calf_r",
                "foot_r",
            ],
            RigNaming::Mixamo => [
                "Hips",
                "Spine",
                "Spine1",
                "Neck",
                "Head",
                "LeftShoulder",
                "LeftArm",
                "LeftForeArm",
                "LeftHand",
                "RightShoulder",
                "RightArm",
                "RightForeArm",
                "RightHand",
                "LeftUpLeg",
                "LeftLeg",
                "LeftFoot",
                "RightUpLeg",
                "RightLeg",
                "RightFoot",
            ],
            RigNaming::Vrm => [
                "hips",
                "spine",
                "chest",
                "neck",
                "head",
                "leftShoulder",
                "leftUpperArm",
                "leftLowerArm",
                "leftHand",
                "rightShoulder",
                "rightUpperArm",
                "rightLowerArm",
                "rightHand",
                "leftUpperLeg",
                "leftLowerLeg",
                "leftFoot",
                "rightUpperLeg",
                "rightLowerLeg",
                "rightFoot",
            ],
            RigNaming::Unity => Bone::ALL.map(B::name),
            RigNaming::Custom => return None,
        };
        Some(names[bone as usize])
    }

    /// A node name as this scheme spells bones: Mixamo's loses its `prefix:`.
    pub fn plain_name(self, node_name: &str) -> &str {
        match self {
            RigNaming::Mixamo => node_name
                .rsplit_once(':')
                .map_or(node_name, |(_, name)| name),
            _ => node_name,
        }
    }
}

/// The bones a rig must have for the avatar to drive it.
pub const REQUIRED_BONES: [Bone; 5] = [
    Bone::Hips,
    Bone::LeftUpperArm,
    Bone::LeftLowerArm,
    Bone::RightUpperArm,
    Bone::RightLowerArm,
];

/// The first scheme whose required bones are all among `names`.
pub fn detect<'a>(names: impl Iterator<Item = &'a str> + Clone) -> Option<RigNaming> {
    RigNaming::DETECTED.into_iter().find(|scheme| {
        REQUIRED_BONES.iter().all(|bone| {
            let wanted = scheme.name_of(*bone);
            names
                .clone()
                .any(|name| Some(scheme.plain_name(name)) == wanted)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_scheme_is_told_apart_by_its_arm_names() {
        for scheme in RigNaming::DETECTED {
            let names: Vec<String> = Bone::ALL
                .iter()
                .filter_map(|b| scheme.name_of(*b))
                .map(|n| {
                    if scheme == RigNaming::Mixamo {
                        format!("mixamorig:{n}")
                    } else {
                        n.to_string()
                    }
                })
                .collect();
            assert_eq!(
                detect(names.iter().map(String::as_str)),
                Some(scheme),
                "{names:?}"
            );
        }
        assert_eq!(
            detect(["Bip01 Pelvis", "Bip01 L UpperArm"].into_iter()),
            None
        );
    }
}
