//! VMC (Virtual Motion Capture protocol: OSC over UDP) for the whole body, feature `vmc`: the
//! one encoder the Bevy plugin's sender and `limbfuse replay --vmc` both use, and ([`input`]) a
//! receiver that takes a VMC sender's trackers and bones as orientation sources.
//!
//! Each frame is one OSC bundle ([`vmc_bundle`]):
//!
//! - `/VMC/Ext/Root/Pos` `"root"`, position, rotation: the avatar's root, at the stage's origin
//!   with no turn. The body's own motion is in the hips (below): a receiver that applies the
//!   root's transform and then the hips' local one, as EVMC4U does, would move the avatar twice if
//!   the root carried it too (SlimeVR's sender does the same);
//! - a `/VMC/Ext/Bone/Pos` for every [`Bone`], parents first: the VRM name, the local position in
//!   metres (the hips': where they are on the stage, above the floor at y = 0, the horizontal
//!   origin under the first body's hips; every other bone's: its rest offset from its parent, the
//!   session's lengths) and the local rotation `x, y, z, w` against its parent, T-pose = identity
//!   (the hips': the body's rotation on the stage), which is how VRM's normalised humanoid bones
//!   rest;
//! - `/VMC/Ext/T` (seconds) and `/VMC/Ext/OK` (1).
//!
//! Positions and rotations are in Unity's frame, as the protocol's are ([`to_unity`]; its inverse
//! [`from_unity`] is the one conversion the way in uses). A
//! [`VmcStream`] keeps what a live stream needs between frames: the floor (the camera's floor plane,
//! or a running estimate from the feet), the bone lengths (a running median) and the origin.
//!
//! A bundle of the 19 bones is about 1.7 kB, one datagram (fragmented on a network with a
//! 1,500-byte MTU, which receivers' operating systems reassemble).

use limbfuse::FloorPlane;
use limbfuse::glam::{Quat, Vec3};
use limbfuse::whole_body::{Bone, WholeBody};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

pub mod input;

pub use input::{VmcConfig, VmcPlacement, load_vmc_config, parse_vmc_config};

use crate::character::{
    Ground, GroundEstimate, RestSkeleton, SkeletonEstimate, Stage, local_rotation,
};

/// VMC's usual receiver ("Marionette") port: VSeeFace's, EVMC4U's, SlimeVR's.
pub const DEFAULT_VMC_PORT: u16 = 39539;

/// A stage position and rotation (right-handed, Y up, the character facing +Z with its left +X)
/// in Unity's frame, as VMC carries them: left-handed, Y up, the avatar facing +Z with its right
/// at +X. The two differ by a mirror of x: a position's x changes sign, and so do a rotation's y
/// and z components (mirroring turns a rotation about y or z the other way and leaves one about x
/// as it is). The rotation comes back as `[x, y, z, w]`, VMC's order.
pub fn to_unity(position: Vec3, rotation: Quat) -> ([f32; 3], [f32; 4]) {
    (
        [-position.x, position.y, position.z],
        [rotation.x, -rotation.y, -rotation.z, rotation.w],
    )
}

/// The inverse of [`to_unity`]: a position and an `[x, y, z, w]` rotation in Unity's frame, as
/// VMC carries them (left-handed, Y up, the avatar facing +Z with its right at +X), to the stage's
/// frame (right-handed, Y up, the character facing +Z with its left at +X, as [`Stage`] has it).
/// The same mirror of x undoes itself: the position's x and the rotation's y and z change sign.
///
/// The one place VMC's axes are converted on the way in ([`input`]); the rotation comes back as
/// sent, not normalised.
///
/// ```
/// use limbfuse::glam::{Quat, Vec3};
/// use limbfuse_io::vmc::{from_unity, to_unity};
///
/// let (p, q) = (Vec3::new(0.1, 1.2, -0.3), Quat::from_rotation_y(0.7));
/// let (unity_p, unity_q) = to_unity(p, q);
/// assert_eq!(from_unity(unity_p, unity_q), (p, q));
/// ```
pub fn from_unity(position: [f32; 3], rotation: [f32; 4]) -> (Vec3, Quat) {
    let [px, py, pz] = position;
    let [qx, qy, qz, qw] = rotation;
    (Vec3::new(-px, py, pz), Quat::from_xyzw(qx, -qy, -qz, qw))
}

fn transform(address: &str, name: &str, position: Vec3, rotation: Quat) -> OscPacket {
    let (p, q) = to_unity(position, rotation);
    let mut args = vec![OscType::String(name.to_string())];
    args.extend(p.into_iter().chain(q).map(OscType::Float));
    OscPacket::Message(OscMessage {
        addr: address.to_string(),
        args,
    })
}

/// The OSC bundle for one `body` (camera space) on `stage` with `skeleton`'s lengths, sent at
/// `time_s` (the sender's clock, s): see the [module docs](self).
pub fn vmc_bundle(
    stage: &Stage,
    skeleton: &RestSkeleton,
    body: &WholeBody,
    time_s: f64,
) -> OscPacket {
    let mut content = Vec::with_capacity(Bone::COUNT + 3);
    content.push(transform(
        "/VMC/Ext/Root/Pos",
        "root",
        Vec3::ZERO,
        Quat::IDENTITY,
    ));
    for bone in Bone::ALL {
        let position = match bone {
            Bone::Hips => stage.point(body.head(bone)),
            _ => skeleton.offset(bone),
        };
        content.push(transform(
            "/VMC/Ext/Bone/Pos",
            bone.name(),
            position,
            local_rotation(stage, body, bone),
        ));
    }
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/T".into(),
        args: vec![OscType::Float(time_s as f32)],
    }));
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/OK".into(),
        args: vec![OscType::Int(1)],
    }));
    OscPacket::Bundle(OscBundle {
        // OSC's "immediately".
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    })
}

/// A VMC stream of one body's frames: keeps the floor, the bone lengths and the origin from frame
/// to frame, and encodes each frame's bundle.
#[derive(Debug, Clone)]
pub struct VmcStream {
    floor: Option<Ground>,
    feet: GroundEstimate,
    lengths: SkeletonEstimate,
    anchor: Option<Vec3>,
    /// The estimates' latest values, and the frames added since they were taken.
    estimated: Option<(Option<Ground>, RestSkeleton)>,
    frames_since_estimate: usize,
    /// The camera's floor last stood on ([`VmcStream::stand_on_camera_floor`]).
    camera_floor: Option<FloorPlane>,
}

impl Default for VmcStream {
    fn default() -> Self {
        VmcStream::new()
    }
}

impl VmcStream {
    /// Frames the running estimates look back over: 10 s of a 30 Hz camera, long enough that a
    /// step does not lift the floor, short enough to follow a sensor that is moved.
    pub const WINDOW_FRAMES: usize = 300;

    /// Frames between two looks at the running estimates, after the first window: taking medians
    /// over the window every frame would cost more than the rest of the encoding, and the
    /// estimates move slowly.
    pub const ESTIMATE_EVERY_FRAMES: usize = 30;

    /// A stream with no floor plane (the floor comes from the feet) and no origin yet (the first
    /// body's hips will be).
    pub fn new() -> VmcStream {
        VmcStream {
            floor: None,
            feet: GroundEstimate::latest(Self::WINDOW_FRAMES),
            lengths: SkeletonEstimate::latest(Self::WINDOW_FRAMES),
            anchor: None,
            estimated: None,
            frames_since_estimate: 0,
            camera_floor: None,
        }
    }

    /// Uses this floor from now on (`None`: back to the feet).
    pub fn set_floor(&mut self, floor: Option<Ground>) {
        self.floor = floor;
    }

    /// Stands on the floor the camera reports ([`limbfuse::people::People::floor`]), from the
    /// first one and whenever it changes; a floor given by [`VmcStream::set_floor`] holds until
    /// then. A plane that is no floor ([`FloorPlane::up_and_height`]) changes nothing.
    pub fn stand_on_camera_floor(&mut self, floor: FloorPlane) {
        if self.camera_floor != Some(floor)
            && let Some(ground) = Ground::from_floor_plane(floor.plane)
        {
            self.camera_floor = Some(floor);
            self.floor = Some(ground);
        }
    }

    /// Puts the origin under the next body's hips.
    pub fn reset_origin(&mut self) {
        self.anchor = None;
    }

    /// The bundle for `body` (camera space) at `time_s`, after adding it to the running
    /// estimates.
    pub fn bundle(&mut self, body: &WholeBody, time_s: f64) -> OscPacket {
        self.feet.add(body);
        self.lengths.add(body);
        self.frames_since_estimate += 1;
        // Every frame until the first window is full (the first frames' estimates move most),
        // then every ESTIMATE_EVERY_FRAMES.
        let (feet, skeleton) = match self.estimated {
            Some(estimate)
                if self.frames_since_estimate < Self::ESTIMATE_EVERY_FRAMES
                    && self.lengths.frames() >= Self::WINDOW_FRAMES =>
            {
                estimate
            }
            _ => {
                self.frames_since_estimate = 0;
                *self
                    .estimated
                    .insert((self.feet.ground(), self.lengths.skeleton()))
            }
        };
        let anchor = *self.anchor.get_or_insert(body.head(Bone::Hips));
        // With no foot seen yet, the feet the bones' lengths give are the floor.
        let lowest_foot = body
            .tail(Bone::LeftFoot)
            .y
            .min(body.tail(Bone::RightFoot).y);
        let ground = self
            .floor
            .or(feet)
            .unwrap_or_else(|| Ground::level(lowest_foot));
        let stage = Stage::new(ground, anchor);
        vmc_bundle(&stage, &skeleton, body, time_s)
    }

    /// [`bundle`](Self::bundle), encoded as one UDP datagram's bytes.
    ///
    /// # Errors
    ///
    /// OSC cannot encode it (it always can: names and numbers only); the message says why.
    pub fn datagram(&mut self, body: &WholeBody, time_s: f64) -> Result<Vec<u8>, String> {
        rosc::encoder::encode(&self.bundle(body, time_s))
            .map_err(|e| format!("cannot encode a VMC bundle: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn messages(packet: &OscPacket) -> Vec<OscMessage> {
        let OscPacket::Bundle(bundle) = packet else {
            panic!("a bundle")
        };
        bundle
            .content
            .iter()
            .map(|p| match p {
                OscPacket::Message(m) => m.clone(),
                OscPacket::Bundle(_) => panic!("a flat bundle"),
            })
            .collect()
    }

    fn floats(message: &OscMessage) -> Vec<f32> {
        message.args[1..]
            .iter()
            .map(|a| match a {
                OscType::Float(f) => *f,
                other => panic!("{other:?}"),
            })
            .collect()
    }

    #[test]
    fn unity_mirrors_x() {
        let turn = Quat::from_rotation_y(0.5) * Quat::from_rotation_x(0.2);
        let (p, q) = to_unity(Vec3::new(1.0, 2.0, 3.0), turn);
        assert_eq!(p, [-1.0, 2.0, 3.0]);
        // The mirrored rotation turns the mirrored vector where the mirror of the turned one is.
        let mirror = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
        let unity = Quat::from_xyzw(q[0], q[1], q[2], q[3]);
        let v = Vec3::new(0.3, -0.2, 0.9);
        assert!((unity * mirror(v) - mirror(turn * v)).length() < 1e-6);
    }

    #[test]
    fn from_unity_undoes_to_unity_both_ways() {
        let cases = [
            (
                Vec3::new(1.0, 2.0, 3.0),
                Quat::from_rotation_y(0.5) * Quat::from_rotation_x(0.2),
            ),
            (Vec3::new(-0.4, 0.0, 7.5), Quat::from_rotation_z(-2.9)),
            (Vec3::ZERO, Quat::from_xyzw(0.1, -0.7, 0.3, 0.5).normalize()),
        ];
        for (p, q) in cases {
            // Exactly: a sign change is exact in floating point.
            let (unity_p, unity_q) = to_unity(p, q);
            assert_eq!(from_unity(unity_p, unity_q), (p, q));
            let (back_p, back_q) = from_unity(p.to_array(), q.to_array());
            assert_eq!(to_unity(back_p, back_q), (p.to_array(), q.to_array()));
            // And it is the mirror: Unity's turn of a Unity vector, converted, is the converted
            // turn of the converted vector.
            let v = [0.3, -0.2, 0.9];
            let (stage_v, _) = from_unity(v, [0.0, 0.0, 0.0, 1.0]);
            let unity_turned = Quat::from_array(unity_q) * Vec3::from_array(v);
            let (expected, _) = from_unity(unity_turned.to_array(), [0.0, 0.0, 0.0, 1.0]);
            assert!((q * stage_v - expected).length() < 1e-6);
        }
    }

    #[test]
    fn a_t_pose_is_every_bone_at_rest_standing_on_the_origin() {
        let body = WholeBody::t_pose(Vec3::new(0.2, -0.3, 2.5));
        let mut stream = VmcStream::new();
        let bytes = stream.datagram(&body, 1.5).expect("encodes");
        let (_, packet) = rosc::decoder::decode_udp(&bytes).expect("decodes");
        let messages = messages(&packet);
        assert_eq!(messages[0].addr, "/VMC/Ext/Root/Pos");
        assert_eq!(floats(&messages[0]), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let bones: Vec<&OscMessage> = messages
            .iter()
            .filter(|m| m.addr == "/VMC/Ext/Bone/Pos")
            .collect();
        assert_eq!(bones.len(), Bone::COUNT);
        for (message, bone) in bones.iter().zip(Bone::ALL) {
            assert_eq!(message.args[0], OscType::String(bone.name().into()));
            let v = floats(message);
            let q = Quat::from_xyzw(v[3], v[4], v[5], v[6]);
            assert!((q.length() - 1.0).abs() < 1e-4, "{bone:?} {q}");
            assert!(q.angle_between(Quat::IDENTITY) < 1e-3, "{bone:?} {q}");
        }
        // The hips straight above the origin; the left hand on the avatar's left, Unity's −x.
        let hips = floats(bones[0]);
        assert!(
            hips[0].abs() < 1e-5 && hips[2].abs() < 1e-5 && hips[1] > 0.8,
            "{hips:?}"
        );
        let left_arm = floats(bones[Bone::LeftUpperArm as usize]);
        assert!(left_arm[0] < -0.1, "{left_arm:?}");
        assert_eq!(
            messages.last().map(|m| m.addr.as_str()),
            Some("/VMC/Ext/OK")
        );
        assert!(
            messages
                .iter()
                .any(|m| m.addr == "/VMC/Ext/T" && m.args == [OscType::Float(1.5)])
        );
    }

    #[test]
    fn the_origin_stays_under_the_first_hips_and_a_floor_plane_wins() {
        let mut stream = VmcStream::new();
        let first = WholeBody::t_pose(Vec3::new(0.0, 0.0, 2.5));
        let _ = stream.bundle(&first, 0.0);
        // Half a metre to the sensor's left (camera +x): the avatar's right, Unity's +x.
        let moved = WholeBody::t_pose(Vec3::new(0.5, 0.0, 2.5));
        let hips = floats(&messages(&stream.bundle(&moved, 0.1))[1]);
        assert!((hips[0] - 0.5).abs() < 1e-5, "{hips:?}");
        // A floor plane 1.5 m below the sensor, level: the hips' height is from it.
        stream.set_floor(Ground::from_floor_plane([0.0, 1.0, 0.0, 1.5]));
        let hips = floats(&messages(&stream.bundle(&moved, 0.2))[1]);
        assert!((hips[1] - 1.5).abs() < 1e-5, "{hips:?}");
    }
}
