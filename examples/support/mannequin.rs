//! The shipped CC0 mannequin (`assets/models/human-male.glb`) driven by the player's pose through
//! `bevy_limbfuse::avatar`, standing where the player stands, and painted by body part (torso
//! blue, arms orange, head and hands skin, legs grey) from its skin weights, so a screenshot shows
//! at a glance which limb is where.

use bevy::mesh::skinning::SkinnedMesh;
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use bevy_limbfuse::avatar::{Avatar, LimbFuseAvatarPlugin};

use super::humanoid::{ARM_ORANGE, BODY_BLUE, LEG_GREY, SKIN};

/// The model, in the asset folder.
pub const MODEL: &str = "models/human-male.glb";

/// Spawns the mannequin, which stands under the player ([`Avatar::root_motion`]).
pub struct MannequinPlugin;

impl Plugin for MannequinPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(LimbFuseAvatarPlugin)
            .add_systems(Startup, spawn_mannequin)
            .add_systems(Update, paint_by_body_part);
    }
}

/// The mannequin's root.
#[derive(Component, Debug)]
pub struct Mannequin;

/// A skinned mesh already painted.
#[derive(Component, Debug)]
pub struct Painted;

fn spawn_mannequin(mut commands: Commands, assets: Res<AssetServer>) {
    commands.spawn((
        Mannequin,
        // Standing under the player's hips, turned with them.
        Avatar::default().with_root_motion(),
        WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset(MODEL))),
        // Facing the game's camera (+z) until the player is seen.
        Transform::from_xyz(0.0, 0.05, -2.2),
    ));
}

/// The colour of the body part a joint moves.
fn part_colour(joint: &str) -> Color {
    let arm = ["upperarm", "lowerarm"];
    let skin = [
        "hand", "thumb", "index", "middle", "ring", "pinky", "head", "neck",
    ];
    let leg = ["thigh", "calf", "foot", "ball"];
    if arm.iter().any(|p| joint.contains(p)) {
        ARM_ORANGE
    } else if skin.iter().any(|p| joint.contains(p)) {
        SKIN
    } else if leg.iter().any(|p| joint.contains(p)) {
        LEG_GREY
    } else {
        BODY_BLUE
    }
}

/// Paints each vertex the colour of the joint that moves it most (the model's own texture is one
/// grey), once its skinned mesh has been spawned.
#[allow(clippy::type_complexity)]
fn paint_by_body_part(
    mut commands: Commands,
    skinned: Query<(Entity, &Mesh3d, &SkinnedMesh), Without<Painted>>,
    names: Query<&Name>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    for (entity, mesh, skin) in &skinned {
        let Some(mut painted) = meshes.get(&mesh.0).cloned() else {
            continue;
        };
        let colours: Vec<[f32; 4]> = skin
            .joints
            .iter()
            .map(|j| {
                let name = names.get(*j).map_or("", |n| n.as_str());
                part_colour(name).to_linear().to_f32_array()
            })
            .collect();
        let (
            Some(VertexAttributeValues::Uint16x4(joints)),
            Some(VertexAttributeValues::Float32x4(weights)),
        ) = (
            painted.attribute(Mesh::ATTRIBUTE_JOINT_INDEX),
            painted.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT),
        )
        else {
            warn!("mannequin: its mesh has no joint weights to paint by");
            commands.entity(entity).insert(Painted);
            continue;
        };
        let vertex_colours: Vec<[f32; 4]> = joints
            .iter()
            .zip(weights)
            .map(|(j, w)| {
                let strongest = (0..4).max_by(|a, b| w[*a].total_cmp(&w[*b])).unwrap_or(0);
                colours
                    .get(usize::from(j[strongest]))
                    .copied()
                    .unwrap_or([1.0; 4])
            })
            .collect();
        painted.insert_attribute(Mesh::ATTRIBUTE_COLOR, vertex_colours);
        commands.entity(entity).insert((
            Painted,
            Mesh3d(meshes.add(painted)),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::WHITE,
                perceptual_roughness: 0.7,
                ..default()
            })),
        ));
    }
}
