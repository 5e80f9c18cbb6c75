//! The avatar plugin retargets by the numbers, headless: on the shipped mannequin (Unreal names,
//! T-pose, Blender's bone axes) and on a rig built here (Mixamo names, A-pose, Z-up with a 0.01
//! scale, every bone's local axes turned at random, facing away from its root), each driven
//! bone's world direction matches the pose's segment within 1° and the forearm roll within 2°.

#[path = "support/rigs.rs"]
mod rigs;

use std::collections::HashMap;

use bevy::prelude::*;
use bevy::transform::TransformPlugin;
use bevy_limbfuse::avatar::{Avatar, AvatarRig, LimbFuseAvatarPlugin, RigNaming};
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::{LegPose, LimbFuseSchedulePlugin};
use limbfuse::fusion::{ArmPose, PoseSource};
use limbfuse::whole_body::{Bone, WholeBody};
use limbfuse::{FloorPlane, Joint, JointId, Side, SkeletonFrame};
use rigs::{Node, mannequin, mixamo_a_pose};

const DIRECTION_TOLERANCE_DEG: f32 = 1.0;
const ROLL_TOLERANCE_DEG: f32 = 2.0;

/// Camera space's turn of the body's frame (x left, y up, z forward) for a user facing it.
fn facing() -> Quat {
    Quat::from_rotation_y(std::f32::consts::PI)
}

/// A pose in the body's frame: the torso's turn about the hips, and each arm's upper and lower
/// segment rotation away from the T-pose.
#[derive(Clone, Copy)]
struct PoseSpec {
    name: &'static str,
    torso: Quat,
    arms: [(Quat, Quat); 2],
}

fn arm_bones(side: Side) -> (Bone, Bone) {
    match side {
        Side::Left => (Bone::LeftUpperArm, Bone::LeftLowerArm),
        Side::Right => (Bone::RightUpperArm, Bone::RightLowerArm),
    }
}

/// The body pose a tracker would publish for `spec`: the camera's frame and the fused arms.
fn body_pose(spec: &PoseSpec, sensor: &SensorPose) -> (BodyPose, WholeBody) {
    body_pose_seen(spec, sensor, Quat::IDENTITY)
}

/// [`body_pose`] seen by a camera turned by `camera` about its origin: what the level camera sees
/// at `p`, it sees at `camera · p`.
fn body_pose_seen(spec: &PoseSpec, sensor: &SensorPose, camera: Quat) -> (BodyPose, WholeBody) {
    let hips = Vec3::new(0.1, -0.1, 2.5);
    let facing = || camera * facing();
    let to_camera = |b: Vec3| camera * hips + facing() * b;
    let torso = |b: Vec3| to_camera(spec.torso * b);
    let mut frame = SkeletonFrame::empty(1.0, 1);
    let mut put = |id: JointId, p: Vec3| *frame.joint_mut(id) = Joint::tracked(p);
    put(JointId::HipCenter, to_camera(Vec3::ZERO));
    put(JointId::Spine, torso(Vec3::Y * 0.12));
    put(JointId::ShoulderCenter, torso(Vec3::Y * 0.42));
    put(JointId::Head, torso(Vec3::Y * 0.64));
    let mut arms = Vec::new();
    for side in [Side::Left, Side::Right] {
        let out = if side == Side::Left { 1.0 } else { -1.0 };
        let shoulder = torso(Vec3::new(0.18 * out, 0.42, 0.0));
        let (upper_bone, lower_bone) = arm_bones(side);
        let (upper_d, lower_d) = spec.arms[side as usize];
        let upper = facing() * upper_d * upper_bone.t_pose_frame();
        let forearm = facing() * lower_d * lower_bone.t_pose_frame();
        let elbow = shoulder + upper * Vec3::X * 0.3;
        let wrist = elbow + forearm * Vec3::X * 0.25;
        let hand = wrist + forearm * Vec3::X * 0.08;
        put(JointId::shoulder(side), shoulder);
        put(JointId::elbow(side), elbow);
        put(JointId::wrist(side), wrist);
        put(JointId::hand(side), hand);
        arms.push(ArmPose {
            timestamp: 1.0,
            shoulder,
            elbow,
            wrist,
            hand,
            upper_arm: upper,
            forearm,
            source: PoseSource::Fused,
        });
        let [hip, knee, ankle, foot] = JointId::leg(side);
        let h = to_camera(Vec3::new(0.09 * out, -0.05, 0.0));
        let k = h + facing() * Vec3::new(0.0, -0.42, 0.03);
        let a = k + facing() * Vec3::new(0.0, -0.4, -0.02);
        put(hip, h);
        put(knee, k);
        put(ankle, a);
        put(foot, a + facing() * Vec3::new(0.0, -0.05, 0.12));
    }
    let whole = WholeBody::from_parts(&frame, [Some(&arms[0]), Some(&arms[1])]).expect("torso");
    let mut pose = BodyPose::new(1);
    pose.calibrated = true;
    pose.kinect_reliable = true;
    pose.set_camera_body(Some(whole));
    let sure = |p: Vec3| JointPose {
        position: sensor.point(p),
        confidence: 1.0,
        provenance: Provenance::Both,
    };
    for side in [Side::Left, Side::Right] {
        let arm = arms[side as usize];
        pose.set_arm(
            sensor.arm_of(side),
            Some(LimbPose {
                shoulder: sure(arm.shoulder),
                elbow: sure(arm.elbow),
                wrist: sure(arm.wrist),
                hand: sure(arm.hand),
                upper_arm: sensor.segment_rotation(arm.upper_arm),
                forearm: sensor.segment_rotation(arm.forearm),
                hand_rotation: sensor.segment_rotation(arm.forearm),
                sample_time: 1.0,
                fresh: true,
                camera: arm,
            }),
        );
        let [hip, knee, ankle, foot] = JointId::leg(side).map(|j| sure(frame.joint(j).position));
        pose.set_leg(
            sensor.arm_of(side),
            Some(LegPose {
                hip,
                knee,
                ankle,
                foot,
                thigh: Quat::IDENTITY,
                shin: Quat::IDENTITY,
            }),
        );
    }
    (pose, whole)
}

/// A rotation of `angle` about the world direction of `bone` in the pose `d` (global).
fn rolled(d: Quat, bone: Bone, angle_deg: f32) -> Quat {
    let axis = d * bone.t_pose_direction();
    Quat::from_axis_angle(axis, angle_deg.to_radians()) * d
}

fn poses() -> Vec<PoseSpec> {
    let down = (
        Quat::from_rotation_z(-90f32.to_radians()),
        Quat::from_rotation_z(90f32.to_radians()),
    );
    let forward = (
        Quat::from_rotation_y(-90f32.to_radians()),
        Quat::from_rotation_y(90f32.to_radians()),
    );
    let bent = |roll: f32| {
        let left_upper = Quat::from_rotation_z(-30f32.to_radians());
        let right_upper = Quat::from_rotation_z(20f32.to_radians());
        [
            (
                left_upper,
                rolled(
                    left_upper * Quat::from_rotation_y(-90f32.to_radians()),
                    Bone::LeftLowerArm,
                    roll,
                ),
            ),
            (
                right_upper,
                rolled(
                    right_upper * Quat::from_rotation_y(80f32.to_radians()),
                    Bone::RightLowerArm,
                    -roll,
                ),
            ),
        ]
    };
    let lean =
        Quat::from_rotation_y(15f32.to_radians()) * Quat::from_rotation_x(20f32.to_radians());
    vec![
        PoseSpec {
            name: "T-pose",
            torso: Quat::IDENTITY,
            arms: [(Quat::IDENTITY, Quat::IDENTITY); 2],
        },
        PoseSpec {
            name: "arms down",
            torso: Quat::IDENTITY,
            arms: [(down.0, down.0), (down.1, down.1)],
        },
        PoseSpec {
            name: "arms forward",
            torso: Quat::IDENTITY,
            arms: [(forward.0, forward.0), (forward.1, forward.1)],
        },
        PoseSpec {
            name: "elbows bent",
            torso: Quat::IDENTITY,
            arms: bent(0.0),
        },
        PoseSpec {
            name: "elbows bent, forearms rolled 60°",
            torso: Quat::IDENTITY,
            arms: bent(60.0),
        },
        PoseSpec {
            name: "leaning forward and twisted",
            torso: lean,
            arms: [(lean, lean); 2],
        },
    ]
}

struct Scene {
    app: App,
    root: Entity,
    body: Entity,
    entities: Vec<Entity>,
    names: Vec<String>,
}

fn scene(nodes: &[Node], root_transform: Transform, sensor: SensorPose) -> Scene {
    scene_easing(nodes, root_transform, sensor, 0.0)
}

fn scene_easing(
    nodes: &[Node],
    root_transform: Transform,
    sensor: SensorPose,
    ease_s: f32,
) -> Scene {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        LimbFuseSchedulePlugin::default(),
        LimbFuseAvatarPlugin,
    ))
    .insert_resource(sensor);
    let body = app.world_mut().spawn(BodyPose::new(1)).id();
    let root = app
        .world_mut()
        .spawn((
            Avatar {
                ease_s,
                ..Avatar::following(body)
            },
            root_transform,
        ))
        .id();
    let entities = rigs::spawn(app.world_mut(), root, nodes);
    Scene {
        app,
        root,
        body,
        entities,
        names: nodes.iter().map(|n| n.name.clone()).collect(),
    }
}

impl Scene {
    fn show(&mut self, pose: BodyPose) -> &GlobalTransforms {
        self.app.world_mut().entity_mut(self.body).insert(pose);
        self.app.update();
        self.app.update();
        self.app.world_mut().flush();
        let transforms: Vec<GlobalTransform> = self
            .entities
            .iter()
            .map(|e| *self.app.world().get::<GlobalTransform>(*e).expect("global"))
            .collect();
        self.app.insert_resource(GlobalTransforms(transforms));
        self.app.world().resource::<GlobalTransforms>()
    }

    fn rig(&self) -> &AvatarRig {
        self.app
            .world()
            .get::<AvatarRig>(self.root)
            .expect("the rig was found")
    }

    fn node(&self, bone: Bone) -> Option<usize> {
        let entity = self.rig().bone(bone)?;
        self.entities.iter().position(|e| *e == entity)
    }
}

#[derive(Resource, Clone)]
struct GlobalTransforms(Vec<GlobalTransform>);

/// Each driven bone of the rig, its node and its world direction, head to tail (the next bone's
/// head, else the mean of the node's children).
fn bone_directions(
    scene: &Scene,
    nodes: &[Node],
    globals: &[GlobalTransform],
) -> Vec<(Bone, usize, Vec3)> {
    let position = |i: usize| globals[i].translation();
    let mut out = Vec::new();
    for bone in Bone::ALL {
        let Some(node) = scene.node(bone) else {
            continue;
        };
        let tail = bone
            .next_in_chain()
            .and_then(|b| scene.node(b))
            .map(position)
            .or_else(|| {
                let children: Vec<Vec3> = nodes
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| n.parent == Some(node))
                    .map(|(i, _)| position(i))
                    .collect();
                (!children.is_empty())
                    .then(|| children.iter().sum::<Vec3>() / children.len() as f32)
            });
        if let Some(tail) = tail {
            out.push((bone, node, (tail - position(node)).normalize()));
        }
    }
    out
}

fn is_foot(bone: Bone) -> bool {
    matches!(bone, Bone::LeftFoot | Bone::RightFoot)
}

/// The world direction the pose gives `bone` (the user's other side's under a mirror).
fn pose_direction(whole: &WholeBody, sensor: &SensorPose, bone: Bone) -> Vec3 {
    let source = if sensor.mirror { bone.mirrored() } else { bone };
    sensor
        .direction(whole.tail(source) - whole.head(source))
        .normalize()
}

/// Checks every driven bone of the rig against the poses; returns the worst direction error and
/// the worst roll error, degrees.
fn check_rig(
    nodes: Vec<Node>,
    root: Transform,
    sensor: SensorPose,
    naming: RigNaming,
) -> (f32, f32) {
    let mut scene = scene(&nodes, root, sensor);
    let mut worst_direction = 0.0f32;
    let mut rotations: HashMap<&str, Vec<Quat>> = HashMap::new();
    for spec in poses() {
        let (pose, whole) = body_pose(&spec, &sensor);
        let globals = scene.show(pose).0.clone();
        assert_eq!(scene.rig().naming, naming);
        // The feet rest as the model has them (`a_standing_foot_rests_as_the_model_has_it`).
        for (bone, node, shown) in bone_directions(&scene, &nodes, &globals)
            .into_iter()
            .filter(|(b, _, _)| !is_foot(*b))
        {
            let expected = pose_direction(&whole, &sensor, bone);
            let error = shown.angle_between(expected).to_degrees();
            assert!(
                error < DIRECTION_TOLERANCE_DEG,
                "{}: {} ({}) points {error:.2}° from the pose ({shown} against {expected})",
                spec.name,
                bone.name(),
                scene.names[node]
            );
            worst_direction = worst_direction.max(error);
        }
        for bone in [Bone::LeftLowerArm, Bone::RightLowerArm] {
            let node = scene.node(bone).expect("forearm");
            rotations
                .entry(bone.name())
                .or_default()
                .push(globals[node].rotation());
        }
    }
    // Poses 3 and 4 differ only by each forearm rolled 60° about itself (the right one the other
    // way): the rig's forearm must turn by that roll about its own direction.
    let mut worst_roll = 0.0f32;
    let specs = poses();
    let (bent, _) = body_pose(&specs[3], &sensor);
    let user_roll = |bone: Bone| {
        if bone == Bone::LeftLowerArm {
            60.0f32
        } else {
            -60.0
        }
    };
    for bone in [Bone::LeftLowerArm, Bone::RightLowerArm] {
        let r = &rotations[bone.name()];
        let source = if sensor.mirror { bone.mirrored() } else { bone };
        let roll = user_roll(source);
        let whole = bent.camera_body().expect("whole body");
        let axis = sensor
            .direction(whole.tail(source) - whole.head(source))
            .normalize();
        // The mirror shows the user's other forearm, its roll turned the other way.
        let roll = if sensor.mirror { -roll } else { roll };
        let expected = Quat::from_axis_angle(axis, roll.to_radians());
        let shown = r[4] * r[3].inverse();
        let error = shown.angle_between(expected).to_degrees();
        assert!(
            error < ROLL_TOLERANCE_DEG,
            "{}: the forearm roll is {error:.2}° off",
            bone.name()
        );
        worst_roll = worst_roll.max(error);
    }
    (worst_direction, worst_roll)
}

fn plain() -> SensorPose {
    SensorPose {
        mirror: false,
        ..SensorPose::default()
    }
}

#[test]
fn the_shipped_mannequin_follows_every_pose() {
    let (direction, roll) = check_rig(
        mannequin(),
        Transform::default(),
        plain(),
        RigNaming::Unreal,
    );
    println!("mannequin: worst bone direction {direction:.3}°, worst forearm roll {roll:.3}°");
}

#[test]
fn the_mannequin_mirrors_the_user() {
    let (direction, roll) = check_rig(
        mannequin(),
        Transform::default(),
        SensorPose::default(),
        RigNaming::Unreal,
    );
    println!(
        "mannequin, mirrored: worst bone direction {direction:.3}°, worst forearm roll {roll:.3}°"
    );
}

#[test]
fn a_mixamo_rig_in_an_a_pose_with_odd_bone_axes_follows_every_pose() {
    // The rig faces −z in its model; turned half a turn, the character faces +z like the user.
    let root = Transform::from_rotation(Quat::from_rotation_y(std::f32::consts::PI));
    let (direction, roll) = check_rig(mixamo_a_pose(), root, plain(), RigNaming::Mixamo);
    println!(
        "Mixamo A-pose rig: worst bone direction {direction:.3}°, worst forearm roll {roll:.3}°"
    );
}

/// The left arm's confidence drops at 1.5 s: it eases back to rest over `ease_s` of session time,
/// the same whatever the frame rate.
fn ease_out(step_s: f64) -> Vec<(f64, f32, f32)> {
    let sensor = plain();
    let mut scene = scene_easing(&mannequin(), Transform::default(), sensor, 0.3);
    let arms_down = poses()[1];
    let (sure, whole) = body_pose(&arms_down, &sensor);
    let mut unsure = sure.clone();
    if let Some(mut arm) = unsure.arm(Side::Left).copied() {
        arm.elbow.confidence = 0.1;
        unsure.set_arm(Side::Left, Some(arm));
    }
    let expected = sensor
        .direction(whole.tail(Bone::LeftUpperArm) - whole.head(Bone::LeftUpperArm))
        .normalize();
    let mut trace = Vec::new();
    let steps = (1.0 / step_s).round() as usize;
    for i in 0..=steps {
        let t = 1.0 + i as f64 * step_s;
        scene.app.insert_resource(FusedLimbPoses {
            session_time: t,
            ..FusedLimbPoses::default()
        });
        let pose = if t < 1.5 - 1e-9 {
            sure.clone()
        } else {
            unsure.clone()
        };
        let globals = scene.show(pose).0.clone();
        let (upper, lower) = (
            scene.node(Bone::LeftUpperArm).expect("upper arm"),
            scene.node(Bone::LeftLowerArm).expect("forearm"),
        );
        let shown = (globals[lower].translation() - globals[upper].translation()).normalize();
        let weight = scene.rig().weight(Bone::LeftUpperArm);
        trace.push((t, weight, shown.angle_between(expected).to_degrees()));
    }
    trace
}

#[test]
fn a_bone_that_loses_confidence_eases_back_to_rest_at_any_frame_rate() {
    let coarse = ease_out(0.05);
    let fine = ease_out(0.025);
    let at = |trace: &[(f64, f32, f32)], t: f64| {
        *trace
            .iter()
            .find(|(time, ..)| (time - t).abs() < 1e-6)
            .expect("a frame at t")
    };
    // Eased in from rest by 1.3 s, posed exactly.
    let (_, w, error) = at(&coarse, 1.45);
    assert_eq!(w, 1.0);
    assert!(error < DIRECTION_TOLERANCE_DEG, "{error}");
    // Half-way back 0.15 s after the drop, at both frame rates.
    for trace in [&coarse, &fine] {
        let (_, w, error) = at(trace, 1.65);
        assert!((w - 0.5).abs() < 1e-3, "weight {w}");
        assert!(
            error > 20.0 && error < 70.0,
            "half-way is {error}° from the pose"
        );
    }
    // Back at rest by 0.3 s after it: the rig's own upper arm is horizontal, 90° from the arm
    // down, turned a few degrees by the clavicle it hangs from, which is still driven.
    let (_, w, error) = at(&coarse, 1.8);
    assert!(w < 1e-4, "weight {w}");
    assert!(
        error > 80.0 && error < 100.0,
        "rest is {error}° from the pose"
    );
    for (c, f) in coarse.iter().zip(fine.iter().step_by(2)) {
        assert!((c.1 - f.1).abs() < 1e-4, "{c:?} against {f:?}");
    }
}

/// Updates until `done` holds: the asset server loads on its own threads, so a deadline of wall
/// time generous for a loaded machine, not a count of frames.
fn update_until(app: &mut App, what: &str, done: impl Fn(&World) -> bool) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        app.update();
        if done(app.world()) {
            return;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

#[test]
fn a_rig_no_scheme_knows_is_driven_through_a_bone_map_file() {
    use bevy_limbfuse::avatar::AvatarBoneMap;
    let dir = std::env::temp_dir().join(format!("limbfuse-avatar-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch assets");
    // The Mixamo rig renamed as 3ds Max's Biped names its bones.
    let rename = |name: &str| name.replace("mixamorig:", "Bip01 ");
    let nodes: Vec<Node> = mixamo_a_pose()
        .into_iter()
        .map(|n| Node {
            name: rename(&n.name),
            ..n
        })
        .collect();
    let pairs = [
        (Bone::Hips, "Hips"),
        (Bone::Spine, "Spine"),
        (Bone::Chest, "Spine1"),
        (Bone::Neck, "Neck"),
        (Bone::Head, "Head"),
        (Bone::LeftUpperArm, "LeftArm"),
        (Bone::LeftLowerArm, "LeftForeArm"),
        (Bone::RightUpperArm, "RightArm"),
        (Bone::RightLowerArm, "RightForeArm"),
    ];
    let entries: Vec<String> = pairs
        .iter()
        .map(|(bone, name)| format!("        {:?}: \"Bip01 {name}\",", bone.name()))
        .collect();
    std::fs::write(
        dir.join("biped.bones.ron"),
        format!(
            "// Our bones to the rig's nodes.\n(\n    bones: {{\n{}\n    }},\n)\n",
            entries.join("\n")
        ),
    )
    .expect("the map");
    std::fs::write(
        dir.join("typo.bones.ron"),
        "(\n    bones: {\n        \"LeftUperArm\": \"x\",\n    },\n)\n",
    )
    .expect("the bad map");

    let sensor = plain();
    let root = Transform::from_rotation(Quat::from_rotation_y(std::f32::consts::PI));
    let mut scene = scene(&nodes, root, sensor);
    scene.app.add_plugins(bevy::asset::AssetPlugin {
        file_path: dir.display().to_string(),
        ..default()
    });
    // The plugin was added before the asset server here: register the loader as it would.
    scene
        .app
        .init_asset::<AvatarBoneMap>()
        .init_asset_loader::<bevy_limbfuse::avatar::AvatarBoneMapLoader>();
    let server = scene.app.world().resource::<AssetServer>().clone();
    let map = server.load::<AvatarBoneMap>("biped.bones.ron");
    let typo = server.load::<AvatarBoneMap>("typo.bones.ron");
    let mut avatar = scene
        .app
        .world_mut()
        .get_mut::<Avatar>(scene.root)
        .expect("avatar");
    avatar.bone_map = Some(map);
    let root_entity = scene.root;
    update_until(&mut scene.app, "the rig", |w| {
        w.get::<AvatarRig>(root_entity).is_some()
    });
    assert_eq!(scene.rig().naming, RigNaming::Custom);
    assert!(
        scene.rig().bone(Bone::LeftShoulder).is_none(),
        "not in the map"
    );

    let (pose, whole) = body_pose(&poses()[2], &sensor);
    let globals = scene.show(pose).0.clone();
    let (upper, lower) = (
        scene.node(Bone::LeftUpperArm).expect("mapped"),
        scene.node(Bone::LeftLowerArm).expect("mapped"),
    );
    let shown = (globals[lower].translation() - globals[upper].translation()).normalize();
    let expected = sensor
        .direction(whole.tail(Bone::LeftUpperArm) - whole.head(Bone::LeftUpperArm))
        .normalize();
    let error = shown.angle_between(expected).to_degrees();
    assert!(error < DIRECTION_TOLERANCE_DEG, "{error}°");

    update_until(&mut scene.app, "the bad map to fail", |w| {
        matches!(
            w.resource::<AssetServer>().get_load_state(typo.id()),
            Some(bevy::asset::LoadState::Failed(_))
        )
    });
    let Some(bevy::asset::LoadState::Failed(error)) = server.get_load_state(typo.id()) else {
        unreachable!("waited for it");
    };
    let message = error.to_string();
    assert!(
        message.contains("typo.bones.ron") && message.contains("LeftUperArm"),
        "{message}"
    );
}

#[test]
fn with_root_motion_the_character_stands_under_the_hips_and_turns_with_them() {
    let sensor = plain();
    let nodes = mannequin();
    let mut moving = scene(&nodes, Transform::from_xyz(0.0, 0.05, -2.0), sensor);
    moving
        .app
        .world_mut()
        .get_mut::<Avatar>(moving.root)
        .expect("avatar")
        .root_motion = true;
    // In a T-pose, turned a quarter about the vertical (and so moved about the camera).
    let turn = Quat::from_rotation_y(90f32.to_radians());
    let spec = poses()[0];
    let (pose, whole) = body_pose_seen(&spec, &sensor, turn);
    let globals = moving.show(pose).0.clone();
    let root = *moving
        .app
        .world()
        .get::<Transform>(moving.root)
        .expect("root");
    let hips = sensor.point(whole.head(Bone::Hips));
    let heading = root.rotation.angle_between(turn).to_degrees();
    println!(
        "root motion: root at ({:.3}, {:.3}, {:.3}), hips at ({:.3}, {:.3}), heading {heading:.3}° off",
        root.translation.x, root.translation.y, root.translation.z, hips.x, hips.z
    );
    assert!(
        (root.translation.x - hips.x).abs() < 1e-5 && (root.translation.z - hips.z).abs() < 1e-5
    );
    assert_eq!(root.translation.y, 0.05, "the height stays the game's");
    assert!(
        heading < 0.5,
        "the root turns with the hips: {heading}° off"
    );
    // The arms and torso still point where the user's do: the heading moved to the root.
    for (bone, _, shown) in bone_directions(&moving, &nodes, &globals)
        .into_iter()
        .filter(|(b, _, _)| !is_foot(*b))
    {
        let error = shown
            .angle_between(pose_direction(&whole, &sensor, bone))
            .to_degrees();
        assert!(
            error < DIRECTION_TOLERANCE_DEG,
            "{}: {error:.2}° off",
            bone.name()
        );
    }
    // Off by default: the root stays where the game put it.
    let mut fixed = scene(&nodes, Transform::from_xyz(0.0, 0.05, -2.0), sensor);
    let (pose, _) = body_pose_seen(&spec, &sensor, turn);
    fixed.show(pose);
    let root = fixed
        .app
        .world()
        .get::<Transform>(fixed.root)
        .expect("root");
    assert_eq!(*root, Transform::from_xyz(0.0, 0.05, -2.0));
}

#[test]
fn a_camera_tilted_toward_the_floor_leans_no_character_once_it_reports_the_floor() {
    let sensor = plain();
    let nodes = mannequin();
    // Pitched 10° down toward the user: the level camera's up leans toward it.
    let camera = Quat::from_rotation_x(-10f32.to_radians());
    let spec = poses()[1];
    let shown = |floor: Option<FloorPlane>, camera: Quat| {
        let mut scene = scene(&nodes, Transform::default(), sensor);
        scene.app.insert_resource(FusedLimbPoses {
            floor,
            ..FusedLimbPoses::default()
        });
        let (pose, _) = body_pose_seen(&spec, &sensor, camera);
        let globals = scene.show(pose).0.clone();
        bone_directions(&scene, &nodes, &globals)
    };
    // What a level camera shows, bone by bone.
    let level = shown(None, Quat::IDENTITY);
    let worst = |floor: Option<FloorPlane>| {
        shown(floor, camera)
            .into_iter()
            .zip(&level)
            .map(|((bone, _, tilted), (same, _, level))| {
                assert_eq!(bone, *same);
                tilted.angle_between(*level).to_degrees()
            })
            .fold(0.0f32, f32::max)
    };
    let up = camera * Vec3::Y;
    let with = worst(Some(FloorPlane {
        timestamp: 0.0,
        plane: [up.x, up.y, up.z, 1.1],
    }));
    let without = worst(None);
    println!(
        "camera pitched 10°: worst bone {with:.3}° from the level camera's with its floor plane, {without:.3}° without"
    );
    assert!(with < DIRECTION_TOLERANCE_DEG, "{with}° with the floor");
    assert!(
        without > 9.0,
        "{without}°: without the floor the tilt shows"
    );
}

#[test]
fn a_standing_foot_rests_as_the_model_has_it() {
    use limbfuse::whole_body::StandingFeet;

    let sensor = plain();
    let nodes = mannequin();
    let mut scene = scene(&nodes, Transform::default(), sensor);
    // The rig at rest: a body it cannot see eases every bone to rest at once (ease 0).
    let rest = scene.show(BodyPose::new(1)).0.clone();
    let rise = |scene: &Scene, globals: &[GlobalTransform], bone: Bone| {
        let (_, _, d) = bone_directions(scene, &nodes, globals)
            .into_iter()
            .find(|(b, _, _)| *b == bone)
            .expect("a foot");
        d.y.clamp(-1.0, 1.0).asin().to_degrees()
    };
    let modelled = [Bone::LeftFoot, Bone::RightFoot].map(|b| rise(&scene, &rest, b));
    // Standing, the camera's foot joint 23° below the ankle, as the feet were measured standing.
    let (mut pose, whole) = body_pose(&poses()[0], &sensor);
    let mut frame = SkeletonFrame::empty(1.0, 1);
    for side in [Side::Left, Side::Right] {
        let [hip, knee, ankle, foot] = JointId::leg(side);
        for (id, bone_end) in [
            (hip, whole.head(Bone::leg(side)[0])),
            (knee, whole.tail(Bone::leg(side)[0])),
            (ankle, whole.tail(Bone::leg(side)[1])),
            (foot, whole.tail(Bone::leg(side)[2])),
        ] {
            *frame.joint_mut(id) = Joint::tracked(bone_end);
        }
    }
    let mut feet = StandingFeet::default();
    feet.update(&frame, true);
    pose.set_camera_body(Some(whole.with_standing_feet(&feet)));
    let standing = scene.show(pose).0.clone();
    for (i, bone) in [Bone::LeftFoot, Bone::RightFoot].into_iter().enumerate() {
        let shown = rise(&scene, &standing, bone);
        println!(
            "{}: modelled {:.2}° from level, standing {shown:.2}°",
            bone.name(),
            modelled[i]
        );
        assert!(
            (shown - modelled[i]).abs() < 1.0,
            "{}: {shown}° against the model's {}°",
            bone.name(),
            modelled[i]
        );
    }
}
