//! `limbfuse replay --vmc`: the whole body's VMC bundles, decoded off a real UDP socket.

mod common;

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{limbfuse, ok, scratch};
use limbfuse::glam::Vec3;
use limbfuse_io::vmc::from_unity;
use rosc::{OscMessage, OscPacket, OscType};

/// Every bone a humanoid receiver needs, by its VRM name.
const BONES: [&str; 19] = [
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "LeftShoulder",
    "LeftUpperArm",
    "LeftLowerArm",
    "LeftHand",
    "RightShoulder",
    "RightUpperArm",
    "RightLowerArm",
    "RightHand",
    "LeftUpperLeg",
    "LeftLowerLeg",
    "LeftFoot",
    "RightUpperLeg",
    "RightLowerLeg",
    "RightFoot",
];

fn floats(message: &OscMessage) -> Vec<f32> {
    message.args[1..]
        .iter()
        .map(|a| match a {
            OscType::Float(f) => *f,
            other => panic!("{}: not a float: {other:?}", message.addr),
        })
        .collect()
}

#[test]
fn replay_sends_every_bone_and_the_root_to_a_vmc_receiver() {
    let session = scratch("vmc.session");
    ok(&limbfuse(&[
        "record",
        "--simulate",
        "--seed",
        "3",
        "--seconds",
        "12",
        "--out",
        session.to_str().unwrap(),
    ]));
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    // Short reads: the loop below ends on the process's exit, not on a clock.
    receiver
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let target = receiver.local_addr().unwrap().to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_limbfuse"))
        .args([
            "replay",
            session.to_str().unwrap(),
            "--vmc",
            &target,
            "--as-fast-as-possible",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut bundles = Vec::new();
    let mut buffer = vec![0u8; 65536];
    let mut exited = false;
    loop {
        match receiver.recv_from(&mut buffer) {
            Ok((n, _)) => bundles.push(buffer[..n].to_vec()),
            // Nothing more after the process has gone: every datagram it sent is in.
            Err(_) if exited => break,
            Err(_) => {}
        }
        exited = exited || child.try_wait().unwrap().is_some();
    }
    let out = child.wait_with_output().unwrap();
    let stdout = ok(&out);
    let sent: usize = stdout
        .lines()
        .find_map(|l| l.strip_prefix("sent "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count of bundles sent in {stdout}"));
    eprintln!("received {} of the {sent} bundles sent", bundles.len());
    // The replay sends one bundle a Kinect frame (30 Hz) once the torso is in view.
    assert!(sent > 200, "{stdout}");
    // Loopback keeps what the receiver's buffer holds; a few may drop when it fills.
    assert!(
        !bundles.is_empty() && bundles.len() <= sent,
        "{} received",
        bundles.len()
    );

    let mut standing_feet_deg: Vec<f32> = Vec::new();
    for (k, bytes) in bundles.iter().enumerate() {
        let (_, packet) = rosc::decoder::decode_udp(bytes).unwrap();
        let OscPacket::Bundle(bundle) = packet else {
            panic!("datagram {k}: not a bundle")
        };
        let messages: Vec<OscMessage> = bundle
            .content
            .into_iter()
            .map(|p| match p {
                OscPacket::Message(m) => m,
                OscPacket::Bundle(_) => panic!("datagram {k}: a nested bundle"),
            })
            .collect();
        let root = messages
            .iter()
            .find(|m| m.addr == "/VMC/Ext/Root/Pos")
            .unwrap_or_else(|| panic!("datagram {k}: no root"));
        assert_eq!(root.args[0], OscType::String("root".into()));
        assert_eq!(floats(root).len(), 7);
        let bones: Vec<&OscMessage> = messages
            .iter()
            .filter(|m| m.addr == "/VMC/Ext/Bone/Pos")
            .collect();
        let names: Vec<String> = bones
            .iter()
            .map(|m| match &m.args[0] {
                OscType::String(s) => s.clone(),
                other => panic!("datagram {k}: bone name {other:?}"),
            })
            .collect();
        assert_eq!(names, BONES, "datagram {k}");
        for (bone, name) in bones.iter().zip(&names) {
            let v = floats(bone);
            assert_eq!(v.len(), 7, "{name}");
            assert!(v.iter().all(|x| x.is_finite()), "{name}: {v:?}");
            let norm = v[3..].iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!(
                (norm - 1.0).abs() < 1e-4,
                "datagram {k}, {name}: |q| = {norm}"
            );
        }
        // The hips stand above the floor the feet are on, about a metre up.
        let hips = floats(bones[0]);
        assert!((0.6..1.3).contains(&hips[1]), "datagram {k}: hips {hips:?}");
        // The simulated user stands throughout (only the arms move): after calibration (the
        // protocol's first 3 s), with the rest foot kept as the camera saw it standing then, the
        // feet stay level, not turned down by the camera's ankle-to-foot slope.
        let time = messages
            .iter()
            .find(|m| m.addr == "/VMC/Ext/T")
            .and_then(|m| match m.args[0] {
                OscType::Float(t) => Some(t),
                _ => None,
            })
            .unwrap_or_else(|| panic!("datagram {k}: no time"));
        if time >= 4.0 {
            standing_feet_deg.extend(feet_elevation_deg(&bones).map(f32::abs));
        }
        assert_eq!(
            messages.last().map(|m| m.addr.as_str()),
            Some("/VMC/Ext/OK")
        );
    }
    // The rest foot takes the camera's standing slope away (it was 28° toes down); what is left
    // is the camera's own wander of the ankle and foot joints (5 mm each over a 9 cm foot in the
    // simulator: about 4° of pitch), which a bundle shows as it is.
    standing_feet_deg.sort_by(f32::total_cmp);
    let n = standing_feet_deg.len();
    assert!(n > 400, "{n} feet standing");
    let mean = standing_feet_deg.iter().sum::<f32>() / n as f32;
    let p95 = standing_feet_deg[n * 95 / 100];
    let worst = standing_feet_deg[n - 1];
    eprintln!(
        "standing, after calibration ({} bundles): feet from level {mean:.2}° mean, \
         {p95:.2}° 95th percentile, {worst:.2}° worst",
        n / 2
    );
    assert!(mean < 2.0, "the feet are {mean}° from level on average");
    assert!(p95 < 5.0, "95 % of the feet within {p95}° of level");
}

/// Each foot's forward axis above (+) or below (−) the receiver's horizontal, degrees, left then
/// right: the bones' local rotations composed down the leg from the hips.
fn feet_elevation_deg(bones: &[&OscMessage]) -> [f32; 2] {
    let rotation = |name: &str| {
        let bone = bones
            .iter()
            .find(|m| m.args[0] == OscType::String(name.into()))
            .unwrap_or_else(|| panic!("no {name}"));
        let v = floats(bone);
        from_unity([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]]).1
    };
    ["Left", "Right"].map(|side| {
        let global = rotation("Hips")
            * rotation(&format!("{side}UpperLeg"))
            * rotation(&format!("{side}LowerLeg"))
            * rotation(&format!("{side}Foot"));
        // The rest frame's forward is +Z, up +Y.
        (global * Vec3::Z).y.clamp(-1.0, 1.0).asin().to_degrees()
    })
}

#[test]
fn a_bad_vmc_address_is_named() {
    let session = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/sessions/keraal_ctk_g3_p1t1.session"
    );
    for address in ["no-port-here", "127.0.0.1:notaport"] {
        let out = limbfuse(&["replay", session, "--vmc", address]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{address}");
        assert!(
            stderr.contains(&format!("--vmc {address}")) && stderr.contains("HOST:PORT"),
            "{stderr}"
        );
    }
}
