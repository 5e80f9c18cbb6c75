//! The shipped CC0 mannequin (`assets/models/human-male.glb` in the repository), ready to be
//! driven as an [`Avatar`](crate::avatar::Avatar): painted by body part (torso blue, arms
//! orange, head and hands skin, legs grey) from its skin weights, so a picture shows at a glance
//! which limb is where, and given a face (eyes, nose, mouth) on its head bone, so a pose network
//! looking at a render can tell its front from its back.
//!
//! For prototypes without a character of their own, the examples, and the rendered evaluation
//! (`limbfuse eval webcam`). Only the skinned meshes under a [`Mannequin`] are touched; your own
//! characters keep their looks.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_limbfuse::avatar::Avatar;
//! use bevy_limbfuse::mannequin::{Mannequin, MannequinPlugin};
//!
//! fn spawn(mut commands: Commands, assets: Res<AssetServer>) {
//!     commands.spawn((Mannequin::scene(&assets), Avatar::default(), Transform::default()));
//! }
//! App::new().add_plugins(MannequinPlugin).add_systems(Startup, spawn);
//! ```

use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;

use crate::avatar::LimbFuseAvatarPlugin;

/// The model, relative to the asset folder (the repository's `assets/`).
pub const MODEL: &str = "models/human-male.glb";

/// The torso's colour.
pub const BODY_BLUE: Color = Color::srgb(0.16, 0.36, 0.86);
/// The arms' colour.
pub const ARM_ORANGE: Color = Color::srgb(0.96, 0.50, 0.10);
/// The head's and hands' colour.
pub const SKIN: Color = Color::srgb(0.93, 0.76, 0.62);
/// The legs' colour.
pub const LEG_GREY: Color = Color::srgb(0.25, 0.27, 0.33);

/// Paints every [`Mannequin`] by body part and gives it a face once its meshes have loaded (and
/// adds [`LimbFuseAvatarPlugin`] if the app has none, to drive it).
#[derive(Debug, Clone, Copy, Default)]
pub struct MannequinPlugin;

impl Plugin for MannequinPlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<LimbFuseAvatarPlugin>() {
            app.add_plugins(LimbFuseAvatarPlugin);
        }
        app.add_systems(Update, (paint_by_body_part, give_faces));
    }
}

/// The root of a mannequin: its scene is spawned under it ([`Mannequin::scene`]).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Mannequin;

impl Mannequin {
    /// The marker and the model's scene, to spawn with an `Avatar` and a `Transform`.
    pub fn scene(assets: &AssetServer) -> (Mannequin, WorldAssetRoot) {
        (
            Mannequin,
            WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset(MODEL))),
        )
    }
}

/// A mannequin's skinned mesh, painted.
#[derive(Component, Debug)]
pub struct Painted;

/// Whether `entity` is part of a mannequin's scene.
fn in_mannequin(
    entity: Entity,
    parents: &Query<&ChildOf>,
    roots: &Query<(), With<Mannequin>>,
) -> bool {
    parents.iter_ancestors(entity).any(|a| roots.contains(a))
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

/// Paints each vertex of a mannequin the colour of the joint that moves it most (the model's own texture is one
/// grey), once its skinned mesh has been spawned.
#[allow(clippy::type_complexity)]
fn paint_by_body_part(
    mut commands: Commands,
    skinned: Query<(Entity, &Mesh3d, &SkinnedMesh), Without<Painted>>,
    names: Query<&Name>,
    parents: Query<&ChildOf>,
    roots: Query<(), With<Mannequin>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    for (entity, mesh, skin) in &skinned {
        if !in_mannequin(entity, &parents, &roots) {
            continue;
        }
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

/// A mannequin's skinned mesh whose head has its face.
#[derive(Component, Debug)]
pub struct Faced;

/// Gives each mannequin's head a face once its mesh and inverse bind poses have loaded.
// A system: each parameter is one query or resource it reads.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn give_faces(
    mut commands: Commands,
    skinned: Query<(Entity, &Mesh3d, &SkinnedMesh), Without<Faced>>,
    names: Query<&Name>,
    parents: Query<&ChildOf>,
    roots: Query<(), With<Mannequin>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    bindposes: Res<Assets<SkinnedMeshInverseBindposes>>,
) {
    for (entity, mesh, skin) in &skinned {
        if !in_mannequin(entity, &parents, &roots) {
            continue;
        }
        let (Some(mesh), Some(inverse_bind)) = (
            meshes.get(&mesh.0).cloned(),
            bindposes.get(&skin.inverse_bindposes),
        ) else {
            continue;
        };
        add_face(
            &mut commands,
            &mesh,
            skin,
            &inverse_bind[..],
            &names,
            &mut meshes,
            &mut materials,
        );
        commands.entity(entity).insert(Faced);
    }
}

/// Eyes, a nose and a mouth on the head bone, placed on the front of the head's own vertices (in
/// the mesh's bind space, carried into the bone's frame by its inverse bind matrix), so they
/// follow the head however it is posed.
#[allow(clippy::too_many_arguments)]
fn add_face(
    commands: &mut Commands,
    mesh: &Mesh,
    skin: &SkinnedMesh,
    inverse_bind: &[Mat4],
    names: &Query<&Name>,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
) {
    let Some(head) = skin
        .joints
        .iter()
        .position(|j| names.get(*j).is_ok_and(|n| n.as_str() == "head"))
    else {
        warn!("mannequin: no head joint to put a face on");
        return;
    };
    let (
        Some(VertexAttributeValues::Float32x3(positions)),
        Some(VertexAttributeValues::Uint16x4(joints)),
        Some(VertexAttributeValues::Float32x4(weights)),
    ) = (
        mesh.attribute(Mesh::ATTRIBUTE_POSITION),
        mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX),
        mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT),
    )
    else {
        return;
    };
    let on_head: Vec<Vec3> = positions
        .iter()
        .zip(joints.iter().zip(weights))
        .filter(|(_, (j, w))| (0..4).any(|i| usize::from(j[i]) == head && w[i] > 0.05))
        .map(|(p, _)| Vec3::from_array(*p))
        .collect();
    let (Some(&bind), false) = (inverse_bind.get(head), on_head.is_empty()) else {
        warn!("mannequin: no vertex on the head to put a face on");
        return;
    };
    let min = on_head.iter().fold(Vec3::INFINITY, |a, &b| a.min(b));
    let max = on_head.iter().fold(Vec3::NEG_INFINITY, |a, &b| a.max(b));
    let size = max - min;
    let centre_x = (min.x + max.x) / 2.0;
    // The model faces +z: the front of the head is its largest z (the head is low-poly, too
    // few vertices to follow its profile).
    let material = |materials: &mut Assets<StandardMaterial>, colour: Color| {
        materials.add(StandardMaterial {
            base_color: colour,
            unlit: true,
            ..default()
        })
    };
    debug!(
        "mannequin: a face on {} head vertices, {min:?} to {max:?}",
        on_head.len()
    );
    let white = material(materials, Color::srgb(0.97, 0.97, 0.95));
    let dark = material(materials, Color::srgb(0.05, 0.04, 0.04));
    let lips = material(materials, Color::srgb(0.6, 0.12, 0.12));
    let hair = materials.add(StandardMaterial {
        base_color: Color::srgb(0.14, 0.09, 0.06),
        perceptual_roughness: 0.9,
        ..default()
    });
    let skin_tone = material(materials, Color::srgb(0.85, 0.62, 0.5));
    let ball = meshes.add(Sphere::new(1.0).mesh().uv(16, 8));
    // A face of a person's proportions, in head heights `h` (crown to chin, about 22 cm): the
    // eyes halfway down, 0.29 h apart, the nose and the mouth below them. Cartoon eyes or a
    // helmet of hair read as a mask to BlazePose, which then takes the front for the back.
    let h = size.y;
    let eye_height = max.y - 0.5 * h;
    let nose_height = eye_height - 0.17 * h;
    let mouth_height = eye_height - 0.3 * h;
    let face = max.z - 0.01 * h;
    let mut parts = Vec::new();
    for side in [-1.0, 1.0] {
        let x = centre_x + side * 0.145 * h;
        parts.push((
            Vec3::new(x, eye_height, face - 0.03 * h),
            Vec3::new(0.07 * h, 0.04 * h, 0.04 * h),
            white.clone(),
        ));
        parts.push((
            Vec3::new(x, eye_height, face - 0.005 * h),
            Vec3::splat(0.03 * h),
            dark.clone(),
        ));
        parts.push((
            Vec3::new(x, eye_height + 0.09 * h, face - 0.02 * h),
            Vec3::new(0.08 * h, 0.012 * h, 0.03 * h),
            dark.clone(),
        ));
    }
    parts.push((
        Vec3::new(centre_x, nose_height + 0.05 * h, face + 0.01 * h),
        Vec3::new(0.06 * h, 0.12 * h, 0.06 * h),
        skin_tone.clone(),
    ));
    parts.push((
        Vec3::new(centre_x, mouth_height, face - 0.03 * h),
        Vec3::new(0.13 * h, 0.025 * h, 0.04 * h),
        lips,
    ));
    // Hair over the crown and the back of the head down to the nape, its front edge a hairline
    // above the brows; ears on the sides at the eyes' height, behind them.
    let centre_z = (min.z + max.z) / 2.0;
    parts.push((
        Vec3::new(centre_x, max.y - 0.3 * h, centre_z - 0.12 * size.z),
        Vec3::new(0.4 * h, 0.4 * h, 0.5 * size.z),
        hair,
    ));
    for side in [-1.0, 1.0] {
        parts.push((
            Vec3::new(centre_x + side * 0.36 * h, eye_height - 0.07 * h, centre_z),
            Vec3::new(0.04 * h, 0.12 * h, 0.08 * h),
            skin_tone.clone(),
        ));
    }
    let joint = skin.joints[head];
    commands.entity(joint).with_children(|head| {
        for (at, scale, material) in parts {
            let in_mesh = Mat4::from_scale_rotation_translation(scale, Quat::IDENTITY, at);
            head.spawn((
                Mesh3d(ball.clone()),
                MeshMaterial3d(material),
                Transform::from_matrix(bind * in_mesh),
            ));
        }
    });
}
