//! The studio of `eval webcam`: the shipped mannequin, posed from the simulator's truth through
//! the plugin's own avatar, rendered headless by Bevy through a camera of known intrinsics, one
//! frame at a time, with the mannequin's joints where the picture shows them.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use bevy::asset::RenderAssetUsages;
use bevy::camera::RenderTarget;
use bevy::image::Image;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat, TextureUsages};
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use bevy_limbfuse::avatar::{Avatar, AvatarRig, Bone};
use bevy_limbfuse::mannequin::{Faced, Mannequin, MannequinPlugin};
use bevy_limbfuse::world_space::SensorPose;
use bevy_limbfuse::{BodyPose, JointPose, LimbFuseSchedulePlugin, LimbPose, Provenance};
use limbfuse::fusion::{ArmPose, PoseSource};
use limbfuse::whole_body::WholeBody;
use limbfuse::{Joint, JointId, Side, SkeletonFrame};
use limbfuse_pose::RgbFrame;
use limbfuse_sim::body::{ArmTruth, BodyState};

/// Updates allowed for the mannequin to load, or for one picture to come back from the GPU.
const MAX_UPDATES: u32 = 600;

/// Why the studio could not render.
#[derive(Debug)]
pub enum StudioError {
    /// Bevy's renderer did not start (no GPU adapter: software Vulkan needs Mesa's lavapipe).
    NoRenderer(String),
    /// The mannequin's model did not load, or has no rig the avatar knows.
    NoMannequin(String),
    /// A picture did not come back from the GPU.
    NoPicture(String),
    /// A picture could not be written.
    Save {
        /// Where it was to go.
        path: std::path::PathBuf,
        /// Why not.
        why: String,
    },
}

impl fmt::Display for StudioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StudioError::NoRenderer(why) => write!(
                f,
                "the renderer did not start ({why}); a GPU or software Vulkan is needed (Debian: \
                 mesa-vulkan-drivers)"
            ),
            StudioError::NoMannequin(why) => write!(f, "the mannequin did not load: {why}"),
            StudioError::NoPicture(why) => write!(f, "no picture came back from the GPU: {why}"),
            StudioError::Save { path, why } => write!(f, "cannot write {}: {why}", path.display()),
        }
    }
}

impl std::error::Error for StudioError {}

/// The mannequin's arm as it stands, measured on its rig at rest, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proportions {
    /// Between the shoulder joints.
    pub shoulder_width_m: f32,
    /// Shoulder to elbow.
    pub upper_arm_m: f32,
    /// Elbow to wrist.
    pub forearm_m: f32,
    /// The shoulders' height above the floor.
    pub shoulder_height_m: f32,
}

/// One arm's joints in a picture, camera space (the simulator's convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmJoints {
    /// Shoulder joint.
    pub shoulder: Vec3,
    /// Elbow joint.
    pub elbow: Vec3,
    /// Wrist joint.
    pub wrist: Vec3,
}

/// What the studio was asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    /// Picture width, px.
    pub width: u32,
    /// Picture height, px.
    pub height: u32,
    /// The camera's horizontal field of view, degrees.
    pub hfov_deg: f32,
    /// The camera's height above the floor, m.
    pub camera_height_m: f32,
}

/// The pictures the GPU sent back, with the index of the shot each was asked by.
#[derive(Resource, Default, Clone)]
struct Captured(Arc<Mutex<Vec<(usize, Image)>>>);

/// One rendered picture.
#[derive(Debug, Clone)]
pub struct Picture {
    /// Which shot it is: 0 for the first [`Studio::shoot`], and so on.
    pub index: usize,
    /// The picture.
    pub frame: RgbFrame,
    /// Each arm's joints where the picture shows them, camera space, left then right.
    pub joints: [ArmJoints; 2],
}

/// The entity whose [`BodyPose`] the mannequin shows.
#[derive(Component)]
struct Performer;

/// A headless Bevy app with the mannequin, its light and the camera.
pub struct Studio {
    app: App,
    target: Handle<Image>,
    performer: Entity,
    mannequin: Entity,
    sensor: SensorPose,
    shot: Shot,
    /// Shots asked for so far.
    shots: usize,
    /// The shots whose pictures have not come back: their joints, and where to save them.
    waiting: BTreeMap<usize, ([ArmJoints; 2], Option<PathBuf>)>,
}

impl Studio {
    /// Starts the renderer, loads the mannequin from `assets` (the repository's `assets/`) and
    /// waits until its rig is found and it is painted and faced.
    pub fn open(assets: &Path, shot: Shot) -> Result<Studio, StudioError> {
        // Bevy panics when no adapter is found; the studio reports it instead.
        let quiet = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let started =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| Studio::start(assets, shot)));
        std::panic::set_hook(quiet);
        let mut studio = match started {
            Ok(studio) => studio,
            Err(panic) => {
                let why = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "the renderer panicked".into());
                return Err(StudioError::NoRenderer(why));
            }
        };
        studio.wait_for_mannequin()?;
        Ok(studio)
    }

    fn start(assets: &Path, shot: Shot) -> Studio {
        let mut app = App::new();
        app.add_plugins(
            DefaultPlugins
                .set(WindowPlugin {
                    primary_window: None,
                    exit_condition: ExitCondition::DontExit,
                    ..default()
                })
                .set(RenderPlugin {
                    synchronous_pipeline_compilation: true,
                    ..default()
                })
                .set(AssetPlugin {
                    file_path: assets.display().to_string(),
                    ..default()
                })
                // The studio pumps the frames itself, one picture at a time, rendered in the
                // update that asked for it.
                .disable::<WinitPlugin>()
                .disable::<bevy::render::pipelined_rendering::PipelinedRenderingPlugin>()
                .disable::<bevy::log::LogPlugin>(),
        )
        .add_plugins((LimbFuseSchedulePlugin::default(), MannequinPlugin))
        .init_resource::<Captured>();
        let sensor = SensorPose {
            position: Vec3::new(0.0, shot.camera_height_m, 0.0),
            mirror: false,
            ..SensorPose::default()
        };
        app.insert_resource(sensor);
        app.finish();
        app.cleanup();

        let mut picture = Image::new_uninit(
            Extent3d {
                width: shot.width,
                height: shot.height,
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::RENDER_WORLD,
        );
        picture.texture_descriptor.usage |= TextureUsages::RENDER_ATTACHMENT;
        let world = app.world_mut();
        let target = world.resource_mut::<Assets<Image>>().add(picture);
        let aspect = shot.width as f32 / shot.height as f32;
        let vertical_fov = 2.0 * ((shot.hfov_deg.to_radians() / 2.0).tan() / aspect).atan();
        // The sensor looks along world −z from its position (see `SensorPose`).
        world.spawn((
            Camera3d::default(),
            RenderTarget::Image(target.clone().into()),
            Projection::Perspective(PerspectiveProjection {
                fov: vertical_fov,
                aspect_ratio: aspect,
                near: 0.05,
                far: 50.0,
                ..PerspectiveProjection::default()
            }),
            Transform::from_translation(sensor.position),
            // Multisampling costs software Vulkan more than the whole rest of the picture.
            Msaa::Off,
        ));
        world.insert_resource(ClearColor(Color::srgb(0.78, 0.80, 0.83)));
        world.spawn((
            DirectionalLight {
                illuminance: 9000.0,
                shadow_maps_enabled: false,
                ..default()
            },
            Transform::from_xyz(1.5, 4.0, 2.0).looking_at(Vec3::new(0.0, 1.0, -2.0), Vec3::Y),
        ));
        world.insert_resource(GlobalAmbientLight {
            brightness: 600.0,
            ..default()
        });
        let floor = {
            let mesh = world
                .resource_mut::<Assets<Mesh>>()
                .add(Plane3d::default().mesh().size(12.0, 12.0));
            let material = world
                .resource_mut::<Assets<StandardMaterial>>()
                .add(Color::srgb(0.45, 0.42, 0.38));
            (Mesh3d(mesh), MeshMaterial3d(material))
        };
        world.spawn((floor, Transform::from_xyz(0.0, 0.0, -3.0)));
        let performer = world.spawn((Performer, BodyPose::new(1))).id();
        let model = {
            let assets = world.resource::<AssetServer>();
            Mannequin::scene(assets)
        };
        let mannequin = world
            .spawn((
                model,
                Avatar {
                    ease_s: 0.0,
                    min_confidence: 0.0,
                    root_motion: true,
                    ..Avatar::following(performer)
                },
                Transform::from_xyz(0.0, 0.0, -2.0),
            ))
            .id();
        Studio {
            app,
            target,
            performer,
            mannequin,
            sensor,
            shot,
            shots: 0,
            waiting: BTreeMap::new(),
        }
    }

    fn wait_for_mannequin(&mut self) -> Result<(), StudioError> {
        for _ in 0..MAX_UPDATES {
            self.app.update();
            let world = self.app.world_mut();
            let rigged = world.get::<AvatarRig>(self.mannequin).is_some();
            let mut unfaced = world.query_filtered::<(), (With<SkinnedMesh>, Without<Faced>)>();
            let mut faced = world.query_filtered::<(), With<Faced>>();
            if rigged && unfaced.iter(world).next().is_none() && faced.iter(world).next().is_some()
            {
                // Two more updates: the rest pose propagated to every bone.
                self.app.update();
                self.app.update();
                return Ok(());
            }
            if let Some(load) = world
                .get::<WorldAssetRoot>(self.mannequin)
                .map(|root| root.0.id())
                && let Some(bevy::asset::LoadState::Failed(error)) =
                    world.resource::<AssetServer>().get_load_state(load)
            {
                return Err(StudioError::NoMannequin(error.to_string()));
            }
        }
        Err(StudioError::NoMannequin(format!(
            "no rig found after {MAX_UPDATES} updates"
        )))
    }

    /// The mannequin's arms at rest.
    pub fn proportions(&mut self) -> Option<Proportions> {
        let [left, right] = self.world_arms()?;
        Some(Proportions {
            shoulder_width_m: left.shoulder.distance(right.shoulder),
            upper_arm_m: (left.elbow.distance(left.shoulder)
                + right.elbow.distance(right.shoulder))
                / 2.0,
            forearm_m: (left.wrist.distance(left.elbow) + right.wrist.distance(right.elbow)) / 2.0,
            shoulder_height_m: (left.shoulder.y + right.shoulder.y) / 2.0,
        })
    }

    /// The mannequin's arm joints in the world, left then right.
    fn world_arms(&mut self) -> Option<[ArmJoints; 2]> {
        let world = self.app.world();
        let rig = world.get::<AvatarRig>(self.mannequin)?;
        let at = |bone: Bone| {
            rig.bone(bone)
                .and_then(|e| world.get::<GlobalTransform>(e))
                .map(|t| t.translation())
        };
        let arm = |side: Side| {
            let [_, upper, lower, hand] = Bone::arm(side);
            Some(ArmJoints {
                shoulder: at(upper)?,
                elbow: at(lower)?,
                wrist: at(hand)?,
            })
        };
        Some([arm(Side::Left)?, arm(Side::Right)?])
    }

    /// Poses the mannequin as `state` and asks for its picture, rendered in this very update;
    /// with `save`, the picture is also written there (PNG). The GPU sends pictures back a few
    /// updates later, in order: this returns those that came back during this update, and
    /// [`Studio::develop`] the rest. Asking for the next picture while the last is on its way
    /// renders every pose once.
    pub fn shoot(
        &mut self,
        state: &BodyState,
        save: Option<PathBuf>,
    ) -> Result<Vec<Picture>, StudioError> {
        let pose = body_pose(state, &self.sensor);
        if let Some(mut body) = self.app.world_mut().get_mut::<BodyPose>(self.performer) {
            *body = pose;
        }
        let index = self.shots;
        self.shots += 1;
        let slot = self.app.world().resource::<Captured>().0.clone();
        self.app
            .world_mut()
            .spawn(Screenshot::image(self.target.clone()))
            .observe(move |shot: On<ScreenshotCaptured>| {
                if let Ok(mut slot) = slot.lock() {
                    slot.push((index, shot.image.clone()));
                }
            });
        self.app.update();
        // The avatar posed the rig and the transforms propagated in this update, before the
        // render world extracted it: these are the joints the picture shows.
        let joints = self
            .world_arms()
            .ok_or_else(|| StudioError::NoMannequin("the rig has no arm bones".into()))?;
        self.waiting
            .insert(index, (joints.map(|arm| self.to_camera(arm)), save));
        self.collect()
    }

    /// Updates until every picture asked for came back, and returns them in order.
    pub fn develop(&mut self) -> Result<Vec<Picture>, StudioError> {
        let mut pictures = self.collect()?;
        for _ in 0..MAX_UPDATES {
            if self.waiting.is_empty() {
                return Ok(pictures);
            }
            self.app.update();
            pictures.extend(self.collect()?);
        }
        Err(StudioError::NoPicture(format!(
            "{} pictures still missing after {MAX_UPDATES} updates",
            self.waiting.len()
        )))
    }

    /// The pictures that came back, in the order they were asked for.
    fn collect(&mut self) -> Result<Vec<Picture>, StudioError> {
        let mut arrived = match self.app.world().resource::<Captured>().0.lock() {
            Ok(mut slot) => std::mem::take(&mut *slot),
            Err(_) => {
                return Err(StudioError::NoPicture(
                    "the capture slot was poisoned".into(),
                ));
            }
        };
        arrived.sort_by_key(|(index, _)| *index);
        arrived
            .into_iter()
            .filter_map(|(index, image)| {
                let (joints, save) = self.waiting.remove(&index)?;
                Some(self.to_frame(image, save.as_deref()).map(|frame| Picture {
                    index,
                    frame,
                    joints,
                }))
            })
            .collect()
    }

    fn to_frame(&self, image: Image, save: Option<&Path>) -> Result<RgbFrame, StudioError> {
        let picture = image
            .try_into_dynamic()
            .map_err(|e| StudioError::NoPicture(e.to_string()))?
            .to_rgb8();
        if let Some(path) = save {
            picture.save(path).map_err(|e| StudioError::Save {
                path: path.to_path_buf(),
                why: e.to_string(),
            })?;
        }
        RgbFrame::new(self.shot.width, self.shot.height, picture.into_raw())
            .map_err(|e| StudioError::NoPicture(e.to_string()))
    }

    fn to_camera(&self, arm: ArmJoints) -> ArmJoints {
        let camera = |world: Vec3| camera_point(&self.sensor, world);
        ArmJoints {
            shoulder: camera(arm.shoulder),
            elbow: camera(arm.elbow),
            wrist: camera(arm.wrist),
        }
    }
}

/// A world point in camera space: the inverse of [`SensorPose::point`] for an unmirrored sensor
/// that is neither turned nor tilted (the studio's).
fn camera_point(sensor: &SensorPose, world: Vec3) -> Vec3 {
    let d = world - sensor.position;
    Vec3::new(-d.x, d.y, -d.z)
}

/// The body of `state` as the plugin would publish it: the camera's body with the true arms,
/// every joint seen.
fn body_pose(state: &BodyState, sensor: &SensorPose) -> BodyPose {
    let mut frame = SkeletonFrame::empty(state.t, 1);
    for (i, position) in state.joints.iter().enumerate() {
        if let Some(id) = JointId::from_index(i) {
            *frame.joint_mut(id) = Joint::tracked(position.as_vec3());
        }
    }
    let arms = state.arms.map(|arm| arm_pose(state.t, &arm));
    let mut pose = BodyPose::new(1);
    pose.calibrated = true;
    pose.kinect_reliable = true;
    pose.facing_deg = Some(state.facing_deg as f32);
    pose.set_camera_body(WholeBody::from_parts(
        &frame,
        [Some(&arms[0]), Some(&arms[1])],
    ));
    for side in [Side::Left, Side::Right] {
        let arm = arms[side as usize];
        let joint = |camera: Vec3| JointPose {
            position: sensor.point(camera),
            confidence: 1.0,
            provenance: Provenance::Both,
        };
        pose.set_arm(
            side,
            Some(LimbPose {
                shoulder: joint(arm.shoulder),
                elbow: joint(arm.elbow),
                wrist: joint(arm.wrist),
                hand: joint(arm.hand),
                upper_arm: sensor.segment_rotation(arm.upper_arm),
                forearm: sensor.segment_rotation(arm.forearm),
                hand_rotation: sensor.segment_rotation(arm.forearm),
                sample_time: state.t,
                fresh: true,
                camera: arm,
            }),
        );
    }
    pose
}

fn arm_pose(t: f64, arm: &ArmTruth) -> ArmPose {
    ArmPose {
        timestamp: t,
        shoulder: arm.shoulder.as_vec3(),
        elbow: arm.elbow.as_vec3(),
        wrist: arm.wrist.as_vec3(),
        hand: arm.hand.as_vec3(),
        upper_arm: arm.upper_arm.as_quat(),
        forearm: arm.forearm.as_quat(),
        source: PoseSource::Fused,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_points_go_back_where_the_sensor_put_them() {
        let sensor = SensorPose {
            position: Vec3::new(0.0, 1.1, 0.0),
            mirror: false,
            ..SensorPose::default()
        };
        let camera = Vec3::new(0.3, -0.2, 2.5);
        assert!(camera_point(&sensor, sensor.point(camera)).distance(camera) < 1e-5);
    }
}
