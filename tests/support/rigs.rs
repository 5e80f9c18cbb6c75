//! Rigs for the avatar's tests and benchmark: the shipped mannequin's node tree read from its
//! glTF, and a Mixamo-named A-pose rig built in code.
#![allow(dead_code)] // each user takes what it needs

use std::collections::HashMap;

use bevy::math::{Affine3A, EulerRot};
use bevy::prelude::*;

/// One node of a rig to spawn: name, parent (index), transform relative to the parent.
pub struct Node {
    pub name: String,
    pub parent: Option<usize>,
    pub local: Transform,
}

/// The shipped mannequin's node tree, read from its glTF JSON chunk.
pub fn mannequin() -> Vec<Node> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/models/human-male.glb");
    let bytes = std::fs::read(path).expect("the shipped mannequin");
    assert_eq!(&bytes[0..4], b"glTF");
    let length = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    assert_eq!(&bytes[16..20], b"JSON");
    let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + length]).expect("JSON");
    let gltf_nodes = json["nodes"].as_array().expect("nodes");
    let floats = |v: &serde_json::Value, default: &[f32]| -> Vec<f32> {
        v.as_array().map_or(default.to_vec(), |a| {
            a.iter().map(|x| x.as_f64().unwrap_or(0.0) as f32).collect()
        })
    };
    let mut nodes = Vec::new();
    let mut stack: Vec<(usize, Option<usize>)> = json["scenes"][0]["nodes"]
        .as_array()
        .expect("scene nodes")
        .iter()
        .map(|n| (n.as_u64().expect("index") as usize, None))
        .collect();
    while let Some((index, parent)) = stack.pop() {
        let n = &gltf_nodes[index];
        let t = floats(&n["translation"], &[0.0; 3]);
        let r = floats(&n["rotation"], &[0.0, 0.0, 0.0, 1.0]);
        let s = floats(&n["scale"], &[1.0; 3]);
        nodes.push(Node {
            name: n["name"].as_str().unwrap_or("").to_string(),
            parent,
            local: Transform {
                translation: Vec3::new(t[0], t[1], t[2]),
                rotation: Quat::from_xyzw(r[0], r[1], r[2], r[3]),
                scale: Vec3::new(s[0], s[1], s[2]),
            },
        });
        let me = nodes.len() - 1;
        for c in n["children"].as_array().into_iter().flatten() {
            stack.push((c.as_u64().expect("index") as usize, Some(me)));
        }
    }
    nodes
}

/// A Mixamo-named rig in an A-pose, facing −z in its model, Z-up under an armature node scaled
/// by 0.01 (as Mixamo exports are), each bone's local axes turned by its own odd rotation.
pub fn mixamo_a_pose() -> Vec<Node> {
    // (name, parent name, model position in a Y-up frame facing −z, so the character's left is −x)
    let a = std::f32::consts::FRAC_1_SQRT_2;
    let mut joints: Vec<(&str, &str, Vec3)> = vec![
        ("mixamorig:Hips", "Armature", Vec3::new(0.0, 1.0, 0.0)),
        (
            "mixamorig:Spine",
            "mixamorig:Hips",
            Vec3::new(0.0, 1.1, 0.01),
        ),
        (
            "mixamorig:Spine1",
            "mixamorig:Spine",
            Vec3::new(0.0, 1.25, 0.02),
        ),
        (
            "mixamorig:Spine2",
            "mixamorig:Spine1",
            Vec3::new(0.0, 1.35, 0.02),
        ),
        (
            "mixamorig:Neck",
            "mixamorig:Spine2",
            Vec3::new(0.0, 1.5, 0.0),
        ),
        (
            "mixamorig:Head",
            "mixamorig:Neck",
            Vec3::new(0.0, 1.6, -0.01),
        ),
        (
            "mixamorig:HeadTop_End",
            "mixamorig:Head",
            Vec3::new(0.0, 1.8, -0.01),
        ),
    ];
    for (side, x) in [("Left", -1.0f32), ("Right", 1.0)] {
        let shoulder = Vec3::new(0.05 * x, 1.45, 0.0);
        let arm = Vec3::new(0.18 * x, 1.45, 0.0);
        let dir = Vec3::new(a * x, -a, 0.0);
        let elbow = arm + dir * 0.3;
        let hand = elbow + dir * 0.25;
        let names = [
            format!("mixamorig:{side}Shoulder"),
            format!("mixamorig:{side}Arm"),
            format!("mixamorig:{side}ForeArm"),
            format!("mixamorig:{side}Hand"),
            format!("mixamorig:{side}HandMiddle1"),
            format!("mixamorig:{side}UpLeg"),
            format!("mixamorig:{side}Leg"),
            format!("mixamorig:{side}Foot"),
            format!("mixamorig:{side}ToeBase"),
        ];
        let names: Vec<&'static str> = names
            .into_iter()
            .map(|n| &*Box::leak(n.into_boxed_str()))
            .collect();
        joints.extend([
            (names[0], "mixamorig:Spine2", shoulder),
            (names[1], names[0], arm),
            (names[2], names[1], elbow),
            (names[3], names[2], hand),
            (names[4], names[3], hand + dir * 0.1),
            (names[5], "mixamorig:Hips", Vec3::new(0.1 * x, 0.95, 0.0)),
            (names[6], names[5], Vec3::new(0.1 * x, 0.5, 0.01)),
            (names[7], names[6], Vec3::new(0.1 * x, 0.08, 0.0)),
            (names[8], names[7], Vec3::new(0.1 * x, 0.0, -0.12)),
        ]);
    }
    let armature = Transform::from_rotation(Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2))
        .with_scale(Vec3::splat(0.01));
    let mut nodes = vec![Node {
        name: "Armature".into(),
        parent: None,
        local: armature,
    }];
    let mut model: HashMap<&str, Affine3A> =
        HashMap::from([("Armature", armature.compute_affine())]);
    for (i, (name, parent, position)) in joints.iter().enumerate() {
        // Each bone's own axes: an odd rotation, different for every bone.
        let k = i as f32 + 1.0;
        let axes = Quat::from_euler(EulerRot::XYZ, 0.7 * k, -0.4 * k, 1.3 * k);
        // Every bone keeps the armature's 0.01 scale, so their local offsets are in centimetres.
        let wanted = Affine3A::from_scale_rotation_translation(Vec3::splat(0.01), axes, *position);
        let parent_model = model[parent];
        let local = Transform::from_matrix((parent_model.inverse() * wanted).into());
        let parent_index = nodes.iter().position(|n| n.name == *parent);
        model.insert(name, wanted);
        nodes.push(Node {
            name: name.to_string(),
            parent: parent_index,
            local,
        });
    }
    nodes
}

/// Spawns `nodes` under `root`, each with its name and rest transform; their entities in order.
pub fn spawn(world: &mut World, root: Entity, nodes: &[Node]) -> Vec<Entity> {
    let mut entities: Vec<Entity> = Vec::new();
    for node in nodes {
        let parent = node.parent.map_or(root, |p| entities[p]);
        let e = world
            .spawn((Name::new(node.name.clone()), node.local, ChildOf(parent)))
            .id();
        entities.push(e);
    }
    entities
}
