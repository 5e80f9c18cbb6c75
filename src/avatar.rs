//! A skinned humanoid driven by a body's fused pose: add [`Avatar`] to the entity of your
//! character's scene and [`LimbFuseAvatarPlugin`] to the app.
//!
//! The plugin finds the rig's bones by name ([`RigNaming`]: Unreal/Mesh2Motion, Mixamo, VRM,
//! Unity; or an [`AvatarBoneMap`] for any other rig), captures its rest pose (a T-pose, an A-pose,
//! any bone axes), and from then on writes the bones' local rotations every frame, in the
//! limbfuse schedule after [`LimbFuseSystems::Publish`]:
//!
//! - arms from the fused segments, with the forearm roll only the IMU sees;
//! - hips, spine, chest, neck and head from the camera's torso (lean and twist);
//! - legs from the camera; hands and fingers keep their rest pose relative to the forearm;
//! - the mirror of [`SensorPose`]: with it on, the character is the user's mirror image.
//!
//! A bone whose confidence drops below [`Avatar::min_confidence`] (a joint the camera lost, a
//! body out of view) eases back to its rest pose over [`Avatar::ease_s`] instead of snapping, and
//! eases in again when it returns. The character stays where you put it: its root's transform
//! places and turns it, the pose moves its bones. With [`Avatar::root_motion`] on, the root
//! follows the body instead: it stands under the hips and turns with their heading, on the ground.
//!
//! Where the camera reports its floor ([`FusedLimbPoses::floor`]), the pose is levelled on it
//! before [`SensorPose`] places it, so a camera tilted toward the user leans no character (and
//! [`SensorPose::tilt_deg`] is not applied on top). Only its tilt is taken: the character's height
//! is the root's. The body's published joint positions ([`BodyPose`]) are not levelled.
//!
//! It reads only what any plugin could: the body entities' [`BodyPose`] and [`SensorPose`].
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_limbfuse::avatar::{Avatar, LimbFuseAvatarPlugin};
//! use bevy_limbfuse::prelude::*;
//!
//! fn spawn_character(mut commands: Commands, assets: Res<AssetServer>) {
//!     // With Bevy's glTF support: `WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0)
//!     // .from_asset("models/human-male.glb")))` beside the avatar.
//!     commands.spawn((Avatar::default(), Transform::default()));
//! }
//! # App::new().add_plugins((LimbFusePlugins::default(), LimbFuseAvatarPlugin)).add_systems(Startup, spawn_character);
//! ```

mod bone_map;
mod naming;
pub mod retarget;

use bevy::asset::LoadState;
use bevy::platform::collections::HashSet;
use bevy::prelude::*;
use limbfuse::{FloorPlane, Side};

pub use bone_map::{AvatarBoneMap, AvatarBoneMapLoader, BoneMapError};
pub use limbfuse::whole_body::Bone;
pub use naming::{REQUIRED_BONES, RigNaming};
use retarget::{RestNode, Rig};

use crate::bodies::Player;
use crate::pose::{BodyPose, FusedLimbPoses};
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};
use crate::world_space::SensorPose;

/// Drives the characters that carry [`Avatar`].
#[derive(Debug, Clone, Copy, Default)]
pub struct LimbFuseAvatarPlugin;

/// The systems of [`LimbFuseAvatarPlugin`], in the limbfuse schedule after
/// [`LimbFuseSystems::Publish`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimbFuseAvatarSystems {
    /// New characters' rigs are found and their rest poses captured.
    FindRigs,
    /// Every rig's bones are posed.
    Drive,
}

impl Plugin for LimbFuseAvatarPlugin {
    fn build(&self, app: &mut App) {
        let schedule = LimbFuseSchedule::of(app);
        app.register_type::<Avatar>()
            .register_type::<AvatarFollows>()
            .register_type::<AvatarRig>()
            .configure_sets(
                schedule,
                (
                    LimbFuseAvatarSystems::FindRigs,
                    LimbFuseAvatarSystems::Drive,
                )
                    .chain()
                    .after(LimbFuseSystems::Publish),
            )
            .add_systems(
                schedule,
                (
                    find_rigs.in_set(LimbFuseAvatarSystems::FindRigs),
                    drive_avatars.in_set(LimbFuseAvatarSystems::Drive),
                ),
            );
        if app.world().contains_resource::<AssetServer>() {
            app.init_asset::<AvatarBoneMap>()
                .init_asset_loader::<AvatarBoneMapLoader>();
        }
    }
}

/// Whose pose a character shows.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[reflect(Debug, PartialEq, Default)]
pub enum AvatarFollows {
    /// The body with the [`Player`] marker.
    #[default]
    Player,
    /// This body entity (a [`TrackedBody`](crate::TrackedBody), or any entity with a
    /// [`BodyPose`]).
    Body(Entity),
}

/// A character driven by a body's pose: put it on the root entity of the character's scene.
#[derive(Component, Reflect, Debug, Clone, PartialEq)]
#[reflect(Component, Debug, PartialEq)]
pub struct Avatar {
    /// Whose pose it shows.
    pub follows: AvatarFollows,
    /// Seconds (of session time) a bone takes to ease back to rest when its confidence drops, and
    /// in again when it returns.
    pub ease_s: f32,
    /// Below this confidence (0 to 1) a bone eases back to rest.
    pub min_confidence: f32,
    /// The rig's bone names, for a rig no [`RigNaming`] matches.
    #[reflect(ignore)]
    pub bone_map: Option<Handle<AvatarBoneMap>>,
    /// Move the character with the body (off by default): while the hips are seen, its root's
    /// local x and z are set to the hips' place in the world (through [`SensorPose`], levelled
    /// on the camera's floor where it reports one) and its rotation to their heading about +y;
    /// its height stays yours. The bones then carry the pose without that heading. Meant for a
    /// root without a parent (its local transform is the world's).
    pub root_motion: bool,
}

impl Default for Avatar {
    fn default() -> Self {
        Avatar {
            follows: AvatarFollows::Player,
            ease_s: 0.3,
            min_confidence: 0.3,
            bone_map: None,
            root_motion: false,
        }
    }
}

impl Avatar {
    /// A character that shows `body`'s pose.
    pub fn following(body: Entity) -> Avatar {
        Avatar {
            follows: AvatarFollows::Body(body),
            ..Avatar::default()
        }
    }

    /// A character whose bones are named by `map`.
    pub fn with_bone_map(self, map: Handle<AvatarBoneMap>) -> Avatar {
        Avatar {
            bone_map: Some(map),
            ..self
        }
    }

    /// A character that moves with the body ([`Avatar::root_motion`]).
    pub fn with_root_motion(self) -> Avatar {
        Avatar {
            root_motion: true,
            ..self
        }
    }
}

/// The rig the plugin found under an [`Avatar`] (inserted beside it once the scene's bones are
/// there), and how far each bone is eased in.
#[derive(Component, Reflect, Debug, Clone)]
#[reflect(Component, Debug)]
pub struct AvatarRig {
    /// The naming scheme the bones were found by.
    pub naming: RigNaming,
    #[reflect(ignore)]
    rig: Option<Rig>,
    #[reflect(ignore)]
    entities: Vec<Entity>,
    #[reflect(ignore)]
    weights: [f32; Bone::COUNT],
    #[reflect(ignore)]
    targets: [f32; Bone::COUNT],
    #[reflect(ignore)]
    last_time: Option<f64>,
    /// The heading root motion last turned the root by.
    #[reflect(ignore)]
    heading: Option<Quat>,
}

impl AvatarRig {
    /// The entity of the rig's node that `bone` drives, where the rig has one.
    pub fn bone(&self, bone: Bone) -> Option<Entity> {
        let rig = self.rig.as_ref()?;
        rig.bones()
            .find(|(b, _)| *b == bone)
            .and_then(|(_, node)| self.entities.get(node).copied())
    }

    /// How far (0 rest, 1 the pose) each bone is eased in.
    pub fn weight(&self, bone: Bone) -> f32 {
        self.weights[bone as usize]
    }
}

/// `FindRigs`: captures the rest pose of characters whose bones have just been spawned.
fn find_rigs(
    mut commands: Commands,
    avatars: Query<(Entity, &Avatar), Without<AvatarRig>>,
    children: Query<&Children>,
    nodes: Query<(&Transform, Option<&Name>)>,
    maps: Option<Res<Assets<AvatarBoneMap>>>,
    server: Option<Res<AssetServer>>,
    mut reported: Local<HashSet<Entity>>,
) {
    for (root, avatar) in &avatars {
        // Depth first from the root: parents come before their children.
        let mut order: Vec<(Entity, Option<usize>)> = Vec::new();
        let mut stack: Vec<(Entity, Option<usize>)> = children
            .get(root)
            .map(|c| c.iter().rev().map(|e| (e, None)).collect())
            .unwrap_or_default();
        while let Some((entity, parent)) = stack.pop() {
            if nodes.get(entity).is_err() {
                continue;
            }
            order.push((entity, parent));
            let index = order.len() - 1;
            if let Ok(c) = children.get(entity) {
                stack.extend(c.iter().rev().map(|e| (e, Some(index))));
            }
        }
        let names: Vec<&str> = order
            .iter()
            .map(|(e, _)| {
                nodes
                    .get(*e)
                    .ok()
                    .and_then(|(_, n)| n)
                    .map_or("", |n| n.as_str())
            })
            .collect();
        let (naming, bones) = match &avatar.bone_map {
            Some(handle) => {
                let Some(map) = maps.as_ref().and_then(|m| m.get(handle)) else {
                    if let Some(LoadState::Failed(error)) =
                        server.as_ref().and_then(|s| s.get_load_state(handle.id()))
                        && reported.insert(root)
                    {
                        error!("limbfuse: avatar {root}: its bone map did not load: {error}");
                    }
                    continue; // not loaded yet
                };
                let bones: Vec<(Bone, usize)> = Bone::ALL
                    .iter()
                    .filter_map(|b| {
                        let wanted = map.node_name(*b)?;
                        names.iter().position(|n| *n == wanted).map(|i| (*b, i))
                    })
                    .collect();
                (RigNaming::Custom, bones)
            }
            None => {
                let Some(naming) = naming::detect(names.iter().copied()) else {
                    if names.iter().any(|n| !n.is_empty()) && reported.insert(root) {
                        warn!(
                            "limbfuse: avatar {root}: no known bone names under it (Unreal, Mixamo, \
                             VRM, Unity); give it an AvatarBoneMap"
                        );
                    }
                    continue;
                };
                let bones = Bone::ALL
                    .iter()
                    .filter_map(|b| {
                        let wanted = naming.name_of(*b)?;
                        names
                            .iter()
                            .position(|n| naming.plain_name(n) == wanted)
                            .map(|i| (*b, i))
                    })
                    .collect();
                (naming, bones)
            }
        };
        let rest: Vec<RestNode> = order
            .iter()
            .map(|(e, parent)| RestNode {
                parent: *parent,
                local: nodes.get(*e).map(|(t, _)| *t).unwrap_or_default(),
            })
            .collect();
        match Rig::new(&rest, &bones) {
            Ok(rig) => {
                reported.remove(&root);
                debug!(
                    "limbfuse: avatar {root}: a {naming:?} rig, {} bones driven",
                    bones.len()
                );
                commands.entity(root).insert(AvatarRig {
                    naming,
                    rig: Some(rig),
                    entities: order.iter().map(|(e, _)| *e).collect(),
                    weights: [0.0; Bone::COUNT],
                    targets: [0.0; Bone::COUNT],
                    last_time: None,
                    heading: None,
                });
            }
            Err(e) => {
                if reported.insert(root) {
                    warn!("limbfuse: avatar {root}: cannot drive its {naming:?} rig: {e}");
                }
            }
        }
    }
}

/// Camera space as the sensor places it in the world, levelled on the camera's floor where it
/// reports one.
#[derive(Debug, Clone, Copy)]
struct Placement {
    sensor: SensorPose,
    /// Turns the floor's up onto the camera's y.
    level: Quat,
}

impl Placement {
    fn new(sensor: SensorPose, floor: Option<FloorPlane>) -> Placement {
        match floor.and_then(|f| f.up_and_height()).map(|(up, _)| up) {
            // The floor says how the camera is tilted: the sensor's own tilt is not added.
            Some(up) => Placement {
                sensor: SensorPose {
                    tilt_deg: 0.0,
                    ..sensor
                },
                level: Quat::from_rotation_arc(up, Vec3::Y),
            },
            None => Placement {
                sensor,
                level: Quat::IDENTITY,
            },
        }
    }

    fn segment_rotation(&self, camera: Quat) -> Quat {
        self.sensor.segment_rotation(self.level * camera)
    }

    fn point(&self, camera: Vec3) -> Vec3 {
        self.sensor.point(self.level * camera)
    }
}

/// Each bone's rotation from the T-pose in the world and its confidence, for one body: the
/// camera's whole body through the sensor's pose (and mirror), the arms' confidences from the
/// fused arms.
fn pose_of(body: &BodyPose, placement: &Placement) -> ([Quat; Bone::COUNT], [f32; Bone::COUNT]) {
    let sensor = &placement.sensor;
    let mut from_t_pose = [Quat::IDENTITY; Bone::COUNT];
    let mut confidence = [0.0; Bone::COUNT];
    let Some(whole) = body.camera_body() else {
        return (from_t_pose, confidence);
    };
    let torso = if body.kinect_reliable { 0.8 } else { 0.5 };
    for bone in Bone::ALL {
        // The pose's bone shows the user's bone on the mirrored side.
        let source = if sensor.mirror { bone.mirrored() } else { bone };
        // The posed frame, not the segment: a foot at rest is level however the camera places it.
        let world = placement.segment_rotation(whole.posed_frame(source));
        from_t_pose[bone as usize] = (world * bone.t_pose_frame().inverse()).normalize();
        confidence[bone as usize] = if whole.seen(source) { torso } else { 0.0 };
    }
    for side in [Side::Left, Side::Right] {
        let [shoulder, upper, lower, hand] = Bone::arm(side);
        match body.arm(side) {
            Some(arm) => {
                let c = |a: f32, b: f32| a.min(b);
                confidence[shoulder as usize] =
                    confidence[shoulder as usize].min(arm.shoulder.confidence);
                confidence[upper as usize] = c(arm.shoulder.confidence, arm.elbow.confidence);
                confidence[lower as usize] = c(arm.elbow.confidence, arm.wrist.confidence);
                confidence[hand as usize] = c(arm.wrist.confidence, arm.hand.confidence);
            }
            None => {
                for bone in [upper, lower, hand] {
                    confidence[bone as usize] = 0.0;
                }
            }
        }
        let legs = Bone::leg(side);
        match body.leg(side) {
            Some(leg) => {
                let joints = [leg.hip, leg.knee, leg.ankle, leg.foot];
                for (i, bone) in legs.into_iter().enumerate() {
                    confidence[bone as usize] = confidence[bone as usize]
                        .min(joints[i].confidence.min(joints[i + 1].confidence));
                }
            }
            None => {
                for bone in legs {
                    confidence[bone as usize] = 0.0;
                }
            }
        }
    }
    (from_t_pose, confidence)
}

/// The turn about +y that faces the body's frame (x left, y up, z forward) where `hips` (the hips'
/// rotation from the T-pose, world) faces on the ground.
fn heading_of(hips: Quat) -> Quat {
    let (forward, up) = (hips * Vec3::Z, hips * Vec3::Y);
    // The more the body leans, the more its up tells the heading (lying face down, only it
    // does): forward and up lean opposite ways along the heading, and blend with no jump.
    let along = forward - up * forward.y;
    Quat::from_rotation_y(along.x.atan2(along.z))
}

/// `Drive`: poses every character's bones from its body's pose, and moves the roots of those
/// with root motion.
#[allow(clippy::too_many_arguments)]
fn drive_avatars(
    mut avatars: Query<(Entity, &Avatar, &mut AvatarRig)>,
    player: Query<&BodyPose, With<Player>>,
    bodies: Query<&BodyPose>,
    poses: Option<Res<FusedLimbPoses>>,
    sensor: Option<Res<SensorPose>>,
    time: Res<Time>,
    mut transforms: Query<&mut Transform>,
) {
    let sensor = sensor.map(|s| *s).unwrap_or_default();
    let placement = Placement::new(sensor, poses.as_ref().and_then(|p| p.floor));
    // Session time where the stages run, so easing is the same at any frame rate.
    let now = poses
        .as_ref()
        .map_or(time.elapsed_secs_f64(), |p| p.session_time);
    for (root, avatar, mut rig) in &mut avatars {
        let body = match avatar.follows {
            AvatarFollows::Player => player.iter().next(),
            AvatarFollows::Body(entity) => bodies.get(entity).ok(),
        };
        let (mut from_t_pose, confidence) = body
            .map_or(([Quat::IDENTITY; Bone::COUNT], [0.0; Bone::COUNT]), |b| {
                pose_of(b, &placement)
            });
        let rig = &mut *rig;
        if avatar.root_motion {
            if confidence[Bone::Hips as usize] >= avatar.min_confidence
                && let Some(hips) = body.and_then(BodyPose::camera_body)
            {
                let heading = heading_of(from_t_pose[Bone::Hips as usize]);
                rig.heading = Some(heading);
                if let Ok(mut transform) = transforms.get_mut(root) {
                    let at = placement.point(hips.head(Bone::Hips));
                    transform.translation.x = at.x;
                    transform.translation.z = at.z;
                    transform.rotation = heading;
                }
            }
            // The root carries the heading it was last turned by (the hips unseen, it stays);
            // the bones the rest of the pose.
            if let Some(heading) = rig.heading {
                for rotation in &mut from_t_pose {
                    *rotation = (heading.inverse() * *rotation).normalize();
                }
            }
        }
        let dt = rig.last_time.map_or(0.0, |t| (now - t).max(0.0)) as f32;
        rig.last_time = Some(now);
        let step = if avatar.ease_s > 0.0 {
            dt / avatar.ease_s
        } else {
            1.0
        };
        // Each bone moves toward the target it had since the last frame, so a change eases from
        // the frame it is seen, whatever the frame rate.
        for ((weight, target), c) in rig.weights.iter_mut().zip(&mut rig.targets).zip(confidence) {
            *weight = if *target >= *weight {
                (*weight + step).min(*target)
            } else {
                (*weight - step).max(*target)
            };
            *target = if c >= avatar.min_confidence { 1.0 } else { 0.0 };
        }
        let Some(solver) = rig.rig.as_ref() else {
            continue;
        };
        let entities = &rig.entities;
        solver.pose(&from_t_pose, &rig.weights, |node, local| {
            if let Some(mut transform) =
                entities.get(node).and_then(|e| transforms.get_mut(*e).ok())
            {
                transform.rotation = local;
            }
        });
    }
}
