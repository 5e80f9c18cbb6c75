//! What the plugin tests of orientation sources (SlimeVR trackers, a VMC sender) share: how the
//! left arm is read, and the checks on what the plugin made of a source that was flooded with
//! 200 garbage datagrams and then turned the forearm while the camera had lost it.

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use limbfuse::Side;

/// The player's left arm, as the plugin publishes it.
pub fn left_arm(app: &App) -> Option<LimbPose> {
    let poses = app.world().resource::<FusedLimbPoses>();
    poses.player()?.arm(Side::Left).cloned()
}

/// Checks the one source's status (named `name_prefix…`): every garbage datagram counted,
/// nothing dropped or rejected, the IMU sampled above 50 Hz.
pub fn assert_garbage_counted_and_nothing_else(app: &App, name_prefix: &str) {
    let status = app.world().resource::<TrackingStatus>();
    let source = &status.sources[0];
    assert!(source.name.starts_with(name_prefix), "{status:?}");
    assert_eq!(source.malformed, 200, "every garbage datagram counted");
    assert_eq!(source.dropped, 0);
    assert!(source.events > 500, "{source:?}");
    assert_eq!(status.rejections.dropped(), 0, "{:?}", status.rejections);
    assert_eq!(status.unknown_devices, 0);
    assert!(
        status.imu_rates_hz.get(&1).is_some_and(|hz| *hz > 50.0),
        "{status:?}"
    );
}

/// How the forearm turned from `before` (the camera just lost it) to the arm now, with the
/// wrist resting on the source: the turn, degrees, and how far the wrist and elbow moved, m.
/// Checks the player is calibrated, every joint finite and the wrist the IMU's.
pub fn forearm_turn(app: &App, before: &LimbPose) -> (f32, f32, f32) {
    let after = left_arm(app).expect("the arm is tracked");
    let poses = app.world().resource::<FusedLimbPoses>();
    assert!(poses.player().is_some_and(|b| b.calibrated));
    for pose in [before, &after] {
        for joint in [&pose.shoulder, &pose.elbow, &pose.wrist, &pose.hand] {
            assert!(joint.position.is_finite(), "{pose:?}");
        }
    }
    assert!(
        matches!(after.wrist.provenance, Provenance::Imu | Provenance::Both),
        "{after:?}"
    );
    let bone = |p: &LimbPose| (p.wrist.position - p.elbow.position).normalize();
    (
        bone(before).angle_between(bone(&after)).to_degrees(),
        before.wrist.position.distance(after.wrist.position),
        before.elbow.position.distance(after.elbow.position),
    )
}
