//! VMC output (feature `vmc`): the fused arms sent as Virtual Motion Capture bone messages, OSC
//! over UDP, to 127.0.0.1:39539 by default (VSeeFace's, SlimeVR's and other receivers' port).
//!
//! Each send is one OSC bundle: `/VMC/Ext/Root/Pos` ("root", position, rotation), a
//! `/VMC/Ext/Bone/Pos` per tracked humanoid bone (`LeftUpperArm`, `LeftLowerArm`, `LeftHand`, and
//! the right ones: name, local position in metres, local rotation `x, y, z, w`), `/VMC/Ext/T`
//! (seconds) and `/VMC/Ext/OK` (1). Coordinates are Unity's, as the protocol's are: Y up, left-handed,
//! the avatar facing +Z. Local rotations are relative to the parent bone with the T-pose as
//! identity, which is how VRM avatars' normalised humanoid bones rest.
//!
//! Point a receiver at it: in VSeeFace, General settings → "OSC/VMC receiver" on, port 39539,
//! and "Apply VMC tracking" for the arms.

use std::net::{SocketAddr, UdpSocket};

use bevy::prelude::*;
use limbfuse::Side;
use limbfuse::glam::{Quat, Vec3};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

use crate::pose::FusedLimbPoses;
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};
use crate::world_space::SensorPose;

/// VMC's default receiver port.
pub const DEFAULT_VMC_PORT: u16 = 39539;

/// Sends the fused pose as VMC messages.
#[derive(Debug, Clone)]
pub struct LimbFuseVmcPlugin {
    /// Where to send.
    pub target: SocketAddr,
    /// Sends per second of session time.
    pub rate_hz: f64,
}

impl Default for LimbFuseVmcPlugin {
    fn default() -> Self {
        LimbFuseVmcPlugin {
            target: SocketAddr::from(([127, 0, 0, 1], DEFAULT_VMC_PORT)),
            rate_hz: 60.0,
        }
    }
}

/// The sender's socket and counters.
#[derive(Resource, Debug)]
pub struct VmcSender {
    socket: Option<UdpSocket>,
    target: SocketAddr,
    period_s: f64,
    next_s: f64,
    /// Bundles sent.
    pub sent: u64,
    /// Why sending stopped or never started.
    pub error: Option<String>,
}

impl Plugin for LimbFuseVmcPlugin {
    fn build(&self, app: &mut App) {
        let (socket, error) = match UdpSocket::bind(if self.target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        }) {
            Ok(s) => (Some(s), None),
            Err(e) => {
                error!("limbfuse: VMC output off: cannot open a UDP socket: {e}");
                (None, Some(e.to_string()))
            }
        };
        let schedule = LimbFuseSchedule::of(app);
        app.insert_resource(VmcSender {
            socket,
            target: self.target,
            period_s: 1.0 / self.rate_hz.max(1.0),
            next_s: 0.0,
            sent: 0,
            error,
        })
        .add_systems(schedule, send_vmc.after(LimbFuseSystems::Publish));
    }
}

/// Right-handed (Y up, facing +Z: the BVH frame) to Unity's left-handed frame: mirror x.
fn unity_position(v: Vec3) -> [f32; 3] {
    [-v.x, v.y, v.z]
}

fn unity_rotation(q: Quat) -> [f32; 4] {
    [q.x, -q.y, -q.z, q.w]
}

fn bone(name: &str, position: [f32; 3], rotation: [f32; 4]) -> OscPacket {
    let mut args = vec![OscType::String(name.to_string())];
    args.extend(position.into_iter().chain(rotation).map(OscType::Float));
    OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Bone/Pos".into(),
        args,
    })
}

/// Sends the player's arms; reads only what any plugin could (the published poses).
fn send_vmc(
    poses: Option<Res<FusedLimbPoses>>,
    sensor: Option<Res<SensorPose>>,
    mut sender: ResMut<VmcSender>,
) {
    let Some(poses) = poses else { return };
    let sensor = sensor.map(|s| *s).unwrap_or_default();
    let now = poses.session_time;
    if now < sender.next_s {
        return;
    }
    sender.next_s = now + sender.period_s;
    let Some(body) = poses.player() else {
        return;
    };
    // The user's arms in the camera's frame, as the method gave them.
    let arm = |side| body.arm(sensor.arm_of(side)).map(|a| a.camera);
    let (Some(left), Some(right)) = (arm(Side::Left), arm(Side::Right)) else {
        return;
    };
    let (root, rotations) = limbfuse_io::export::bvh_local_rotations(&left, &right);
    let body = limbfuse_io::export::BvhBody::from_poses(&left, &right);
    let mut content = vec![OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Root/Pos".into(),
        args: std::iter::once(OscType::String("root".into()))
            .chain(
                unity_position(root / 100.0)
                    .into_iter()
                    .chain(unity_rotation(Quat::IDENTITY))
                    .map(OscType::Float),
            )
            .collect(),
    })];
    let names = [
        ("LeftUpperArm", 1, Vec3::X * body.shoulder_width_m / 2.0),
        ("LeftLowerArm", 2, Vec3::X * body.upper_arm_m),
        ("LeftHand", 3, Vec3::X * body.forearm_m),
        ("RightUpperArm", 4, -Vec3::X * body.shoulder_width_m / 2.0),
        ("RightLowerArm", 5, -Vec3::X * body.upper_arm_m),
        ("RightHand", 6, -Vec3::X * body.forearm_m),
    ];
    for (name, index, offset) in names {
        content.push(bone(
            name,
            unity_position(offset),
            unity_rotation(rotations[index]),
        ));
    }
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/T".into(),
        args: vec![OscType::Float(now as f32)],
    }));
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/OK".into(),
        args: vec![OscType::Int(1)],
    }));
    let packet = OscPacket::Bundle(OscBundle {
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    });
    let sender = &mut *sender;
    let Some(socket) = sender.socket.as_ref() else {
        return;
    };
    match rosc::encoder::encode(&packet) {
        // A receiver that is not listening is not an error for a stream.
        Ok(bytes) => {
            let _ = socket.send_to(&bytes, sender.target);
            sender.sent += 1;
        }
        Err(e) => sender.error = Some(format!("cannot encode VMC: {e}")),
    }
}
