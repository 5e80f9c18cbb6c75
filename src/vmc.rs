//! VMC output (feature `vmc`): the player's whole body sent as Virtual Motion Capture bone
//! messages, OSC over UDP, to 127.0.0.1:39539 by default (VSeeFace's, SlimeVR's and other
//! receivers' port).
//!
//! Each send is one OSC bundle, made by [`limbfuse_io::vmc`] (the encoder `limbfuse replay --vmc`
//! uses too): `/VMC/Ext/Root/Pos` (`"root"` at the origin), a `/VMC/Ext/Bone/Pos` for every
//! humanoid bone ([`limbfuse::whole_body::Bone`]: `Hips`, `Spine`, `Chest`, `Neck`, `Head`, the
//! shoulders, arms, hands, legs and feet: name, local position in metres, local rotation
//! `x, y, z, w`), `/VMC/Ext/T` (seconds) and `/VMC/Ext/OK` (1). The body is the player's
//! [`BodyPose::camera_body`](crate::pose::BodyPose::camera_body): the camera's torso, head and
//! legs with the fused arms, the user's own sides (never mirrored). Coordinates are Unity's, as
//! the protocol's are: Y up, left-handed, the avatar facing +Z. The hips carry the body's position
//! (the floor at height 0: the camera's floor plane where a source reports one,
//! [`FusedLimbPoses::floor`], or one given by [`VmcSender::set_floor`], and otherwise a
//! running estimate of the feet; the horizontal origin under the first body's hips) and
//! rotation; every other bone's rotation is relative to its parent with the
//! T-pose as identity, which is how VRM avatars' normalised humanoid bones rest.
//!
//! Point a receiver at it: in VSeeFace, General settings → "OSC/VMC receiver" on, port 39539,
//! and "Apply VMC tracking" for the body.

use std::net::{SocketAddr, UdpSocket};

use bevy::prelude::*;
use limbfuse_io::character::Ground;
use limbfuse_io::vmc::VmcStream;

use crate::pose::FusedLimbPoses;
use crate::schedule::{LimbFuseSchedule, LimbFuseSystems};

/// VMC's default receiver port.
pub const DEFAULT_VMC_PORT: u16 = limbfuse_io::vmc::DEFAULT_VMC_PORT;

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

/// The sender's socket, stream state and counters.
#[derive(Resource, Debug)]
pub struct VmcSender {
    socket: Option<UdpSocket>,
    target: SocketAddr,
    period_s: f64,
    next_s: f64,
    stream: VmcStream,
    /// Bundles sent.
    pub sent: u64,
    /// Why sending stopped or never started.
    pub error: Option<String>,
}

impl VmcSender {
    /// Places the floor from now on (for instance a floor plane measured apart from the camera,
    /// through [`Ground::from_floor_plane`]); `None` goes back to the feet's running estimate.
    /// The camera's own floor plane ([`FusedLimbPoses::floor`]) is taken without this, and
    /// replaces whatever this set when it first comes and whenever it moves.
    pub fn set_floor(&mut self, floor: Option<Ground>) {
        self.stream.set_floor(floor);
    }

    /// Puts the horizontal origin under the next body's hips (a new player, a moved sensor).
    pub fn reset_origin(&mut self) {
        self.stream.reset_origin();
    }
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
            stream: VmcStream::new(),
            sent: 0,
            error,
        })
        .add_systems(schedule, send_vmc.after(LimbFuseSystems::Publish));
    }
}

/// Sends the player's whole body; reads only what any plugin could (the published poses).
fn send_vmc(poses: Option<Res<FusedLimbPoses>>, mut sender: ResMut<VmcSender>) {
    let Some(poses) = poses else { return };
    let now = poses.session_time;
    if now < sender.next_s {
        return;
    }
    sender.next_s = now + sender.period_s;
    let Some(body) = poses.player().and_then(|p| p.camera_body()) else {
        return;
    };
    let sender = &mut *sender;
    if sender.socket.is_none() {
        return;
    }
    if let Some(floor) = poses.floor {
        sender.stream.stand_on_camera_floor(floor);
    }
    match sender.stream.datagram(body, now) {
        Ok(bytes) => {
            if let Some(socket) = sender.socket.as_ref() {
                // A receiver that is not listening is not an error for a stream.
                let _ = socket.send_to(&bytes, sender.target);
                sender.sent += 1;
            }
        }
        Err(e) => sender.error = Some(e),
    }
}
