//! The stage (floor, light, camera), the figure built from Bevy primitives that the examples drew
//! before the mannequin (`--primitives`), following the player of [`FusedLimbPoses`], and the
//! gizmo overlays: raw Kinect joints, fused joints coloured by provenance, IMU axes, and the
//! facing angle α with the gate's state.

use bevy::prelude::*;
use bevy_limbfuse::mannequin::{ARM_ORANGE, BODY_BLUE, LEG_GREY, SKIN};
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::{LimbFuseSystems, SampleQueue};
use limbfuse::{JointId, SensorEvent, SkeletonFrame, TrackingState};

/// Spawns the floor, the lights and the camera, and with `primitives` the figure of primitives
/// kept on the pose.
pub struct HumanoidPlugin {
    /// Draw the figure of primitives (instead of the mannequin).
    pub primitives: bool,
}

impl Plugin for HumanoidPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Overlay>()
            .init_resource::<RawSkeleton>()
            .add_systems(Startup, (spawn_scene, overlay_on_top));
        if self.primitives {
            app.add_systems(Startup, spawn_figure);
        }
        app.add_systems(
            PreUpdate,
            keep_raw_skeleton
                .after(LimbFuseSystems::Correct)
                .before(LimbFuseSystems::Fuse),
        )
        .add_systems(Update, (pose_humanoid, toggle_overlay, draw_overlay));
    }
}

/// Whether the gizmo overlay is drawn (key G).
#[derive(Resource, Debug, Default)]
pub struct Overlay {
    /// Drawn when true.
    pub visible: bool,
}

/// The camera's latest skeleton frame as it arrived, before any correction: what the overlay
/// draws as "raw Kinect". Kept from the sample queue between the `Correct` and `Fuse` stages.
#[derive(Resource, Debug, Default)]
pub struct RawSkeleton(pub Option<SkeletonFrame>);

/// One piece of the humanoid.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyPart {
    /// Between the hips and the shoulders.
    Torso,
    /// Between the hips.
    Pelvis,
    /// Above the shoulders.
    Head,
    /// A bone of the pose's arm `LimbSide`: 0 upper arm, 1 forearm, 2 hand.
    ArmBone(LimbSide, u8),
    /// A joint ball of the pose's arm: 0 shoulder, 1 elbow, 2 wrist.
    ArmJoint(LimbSide, u8),
    /// A bone of the pose's leg: 0 thigh, 1 shin, 2 foot.
    LegBone(LimbSide, u8),
    /// A knee ball.
    Knee(LimbSide),
}

fn spawn_scene(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let mut material = |color: Color| {
        materials.add(StandardMaterial {
            base_color: color,
            perceptual_roughness: 0.7,
            ..default()
        })
    };
    let floor = material(Color::srgb(0.55, 0.58, 0.55));

    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(8.0, 8.0))),
        MeshMaterial3d(floor),
        Transform::from_xyz(0.0, 0.05, -2.0),
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 8_000.0,
            shadow_maps_enabled: false,
            ..default()
        },
        Transform::from_xyz(2.0, 4.0, 2.0).looking_at(Vec3::new(0.0, 1.0, -2.0), Vec3::Y),
    ));
    commands.insert_resource(GlobalAmbientLight {
        brightness: 400.0,
        ..default()
    });
    // Where the depth sensor stands (world origin, 1 m up: `SensorPose::default`), a little
    // behind and above it, looking at the user.
    commands.spawn((
        Camera3d::default(),
        Msaa::Off,
        Transform::from_xyz(0.0, 1.3, 1.4).looking_at(Vec3::new(0.0, 1.0, -2.0), Vec3::Y),
    ));
}

fn spawn_figure(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let mut material = |color: Color| {
        materials.add(StandardMaterial {
            base_color: color,
            perceptual_roughness: 0.7,
            ..default()
        })
    };
    let (blue, orange, skin, grey) = (
        material(BODY_BLUE),
        material(ARM_ORANGE),
        material(SKIN),
        material(LEG_GREY),
    );
    let cube = meshes.add(Cuboid::new(1.0, 1.0, 1.0));
    let cylinder = meshes.add(Cylinder::new(1.0, 1.0));
    let ball = meshes.add(Sphere::new(1.0).mesh().uv(24, 16));
    let mut part = |part: BodyPart, mesh: &Handle<Mesh>, material: &Handle<StandardMaterial>| {
        commands.spawn((
            part,
            Mesh3d(mesh.clone()),
            MeshMaterial3d(material.clone()),
            Transform::default(),
            Visibility::Hidden,
        ));
    };
    part(BodyPart::Torso, &cube, &blue);
    part(BodyPart::Pelvis, &cube, &blue);
    part(BodyPart::Head, &ball, &skin);
    for side in [LimbSide::Left, LimbSide::Right] {
        for i in 0..3 {
            let (bone, joint) = if i == 2 {
                (&skin, &skin)
            } else {
                (&orange, &orange)
            };
            part(BodyPart::ArmBone(side, i), &cylinder, bone);
            part(BodyPart::ArmJoint(side, i), &ball, joint);
            part(BodyPart::LegBone(side, i), &cylinder, &grey);
        }
        part(BodyPart::Knee(side), &ball, &grey);
    }
}

/// A cylinder of radius `r` from `a` to `b` (the unit cylinder stands along y).
fn bone(a: Vec3, b: Vec3, r: f32) -> Option<Transform> {
    let d = b - a;
    let length = d.length();
    (length > 1e-4).then(|| Transform {
        translation: (a + b) / 2.0,
        rotation: Quat::from_rotation_arc(Vec3::Y, d / length),
        scale: Vec3::new(r, length, r),
    })
}

fn ball(at: Vec3, r: f32) -> Transform {
    Transform::from_translation(at).with_scale(Vec3::splat(r))
}

/// The trunk's frame: hip centre, shoulder centre, the unit "up" along the spine and the unit
/// line from the pose's right shoulder to its left.
fn trunk(body: &BodyPose) -> Option<(Vec3, Vec3, Vec3, Vec3)> {
    let (left, right) = (body.arm(LimbSide::Left)?, body.arm(LimbSide::Right)?);
    let neck = (left.shoulder.position + right.shoulder.position) / 2.0;
    let hips = match (body.leg(LimbSide::Left), body.leg(LimbSide::Right)) {
        (Some(l), Some(r)) => (l.hip.position + r.hip.position) / 2.0,
        _ => neck - Vec3::Y * 0.5,
    };
    let up = (neck - hips).normalize_or(Vec3::Y);
    let across = (left.shoulder.position - right.shoulder.position).reject_from(up);
    Some((hips, neck, up, across.normalize_or(Vec3::X)))
}

fn pose_humanoid(
    poses: Res<FusedLimbPoses>,
    mut parts: Query<(&BodyPart, &mut Transform, &mut Visibility)>,
) {
    let body = poses.player();
    let trunk = body.and_then(trunk);
    for (part, mut transform, mut visibility) in &mut parts {
        let placed = body.and_then(|body| place(*part, body, trunk));
        *visibility = if placed.is_some() {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
        if let Some(placed) = placed {
            *transform = placed;
        }
    }
}

fn place(
    part: BodyPart,
    body: &BodyPose,
    trunk: Option<(Vec3, Vec3, Vec3, Vec3)>,
) -> Option<Transform> {
    match part {
        BodyPart::Torso | BodyPart::Pelvis | BodyPart::Head => {
            let (hips, neck, up, across) = trunk?;
            let rotation = Quat::from_mat3(&Mat3::from_cols(across, up, across.cross(up)));
            let width = body
                .arm(LimbSide::Left)?
                .shoulder
                .position
                .distance(body.arm(LimbSide::Right)?.shoulder.position);
            Some(match part {
                BodyPart::Torso => Transform {
                    translation: (hips + neck) / 2.0 + up * 0.02,
                    rotation,
                    scale: Vec3::new(width * 0.9, hips.distance(neck) + 0.04, 0.2),
                },
                BodyPart::Pelvis => Transform {
                    translation: hips - up * 0.04,
                    rotation,
                    scale: Vec3::new(width * 0.75, 0.16, 0.19),
                },
                _ => ball(neck + up * 0.2, 0.11),
            })
        }
        BodyPart::ArmBone(side, i) => {
            let arm = body.arm(side)?;
            let joints = [arm.shoulder, arm.elbow, arm.wrist, arm.hand];
            let r = [0.05, 0.042, 0.035][usize::from(i)];
            bone(
                joints[usize::from(i)].position,
                joints[usize::from(i) + 1].position,
                r,
            )
        }
        BodyPart::ArmJoint(side, i) => {
            let arm = body.arm(side)?;
            let joints = [arm.shoulder, arm.elbow, arm.wrist];
            Some(ball(
                joints[usize::from(i)].position,
                [0.06, 0.048, 0.04][usize::from(i)],
            ))
        }
        BodyPart::LegBone(side, i) => {
            let leg = body.leg(side)?;
            let joints = [leg.hip, leg.knee, leg.ankle, leg.foot];
            bone(
                joints[usize::from(i)].position,
                joints[usize::from(i) + 1].position,
                [0.075, 0.06, 0.045][usize::from(i)],
            )
        }
        BodyPart::Knee(side) => Some(ball(body.leg(side)?.knee.position, 0.065)),
    }
}

/// The overlay is drawn over the body (the joints it marks are inside the limbs), a little wider.
fn overlay_on_top(mut store: ResMut<GizmoConfigStore>) {
    let (config, _) = store.config_mut::<DefaultGizmoConfigGroup>();
    config.depth_bias = -1.0;
    config.line.width = 3.0;
}

fn keep_raw_skeleton(queue: Res<SampleQueue>, mut raw: ResMut<RawSkeleton>) {
    if let Some(frame) = queue.0.iter().rev().find_map(|e| match e {
        SensorEvent::Skeleton(frame) => Some(frame),
        _ => None,
    }) {
        raw.0 = Some((**frame).clone());
    }
}

fn toggle_overlay(keys: Res<ButtonInput<KeyCode>>, mut overlay: ResMut<Overlay>) {
    if keys.just_pressed(KeyCode::KeyG) {
        overlay.visible = !overlay.visible;
    }
}

/// Provenance colours of the fused joints.
pub fn provenance_color(provenance: Provenance) -> Color {
    match provenance {
        Provenance::Both => Color::srgb(0.2, 0.9, 0.3),
        Provenance::Kinect => Color::srgb(0.3, 0.7, 1.0),
        Provenance::Imu => Color::srgb(1.0, 0.85, 0.2),
        Provenance::Predicted => Color::srgb(0.9, 0.2, 0.2),
    }
}

fn draw_overlay(
    overlay: Res<Overlay>,
    poses: Res<FusedLimbPoses>,
    raw: Res<RawSkeleton>,
    sensor: Res<SensorPose>,
    mut gizmos: Gizmos,
) {
    if !overlay.visible {
        return;
    }
    if let Some(frame) = &raw.0 {
        for joint in frame.joints.iter() {
            if joint.state != TrackingState::NotTracked {
                let at = sensor.point(joint.position);
                gizmos.sphere(Isometry3d::from_translation(at), 0.025, Color::WHITE);
            }
        }
        // The bones the camera reports, thin and white.
        for side in [LimbSide::Left, LimbSide::Right] {
            let chain = [
                JointId::shoulder(side),
                JointId::elbow(side),
                JointId::wrist(side),
                JointId::hand(side),
            ];
            for pair in chain.windows(2) {
                let (a, b) = (frame.joint(pair[0]), frame.joint(pair[1]));
                if a.state != TrackingState::NotTracked && b.state != TrackingState::NotTracked {
                    gizmos.line(
                        sensor.point(a.position),
                        sensor.point(b.position),
                        Color::WHITE,
                    );
                }
            }
        }
    }
    let Some(body) = poses.player() else { return };
    for side in [LimbSide::Left, LimbSide::Right] {
        let Some(arm) = body.arm(side) else { continue };
        for joint in [arm.shoulder, arm.elbow, arm.wrist, arm.hand] {
            gizmos.sphere(
                Isometry3d::from_translation(joint.position),
                0.035,
                provenance_color(joint.provenance),
            );
        }
        // The segment frames (x along the bone, with the IMU's roll where an IMU contributes).
        for (a, b, rotation) in [
            (arm.shoulder, arm.elbow, arm.upper_arm),
            (arm.elbow, arm.wrist, arm.forearm),
        ] {
            let at = (a.position + b.position) / 2.0;
            gizmos.axes(
                Transform::from_translation(at).with_rotation(rotation),
                0.12,
            );
        }
    }
    // The facing angle α on the floor: toward the camera, and where the chest points; green
    // while the camera is trusted, red when the gate has closed.
    if let Some((hips, _, up, across)) = trunk(body) {
        let floor = Vec3::new(hips.x, 0.07, hips.z);
        let chest = across.cross(up).with_y(0.0).normalize_or(Vec3::Z);
        let gate = if body.kinect_reliable {
            Color::srgb(0.2, 0.9, 0.3)
        } else {
            Color::srgb(1.0, 0.2, 0.2)
        };
        gizmos.line(floor, floor + Vec3::Z * 0.6, Color::srgb(0.6, 0.6, 0.6));
        gizmos.arrow(floor, floor + chest * 0.6, gate);
    }
}
