//! Each person the camera sees is an entity, as Bevy's gamepads are: spawned when the camera
//! first reports the body ([`BodyAppeared`]), despawned once it has not been seen for
//! [`limbfuse::people::BODY_LOST_S`] or the camera re-identified it under a new id
//! ([`BodyLost`]). Its pose is its [`BodyPose`](crate::BodyPose) component, written in
//! [`LimbFuseSystems::Publish`](crate::LimbFuseSystems::Publish).
//!
//! The one-player case stays one line: the body wearing the first IMU set (or, with no IMUs,
//! the body nearest the camera) carries the [`Player`] marker.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_limbfuse::prelude::*;
//!
//! fn right_hand(player: Single<&BodyPose, With<Player>>) {
//!     if let Some(arm) = player.arm(LimbSide::Right) {
//!         info!("right hand at {}", arm.hand.position);
//!     }
//! }
//!
//! fn everybody(bodies: Query<(&TrackedBody, &BodyPose, Option<&ImuWearer>)>) {
//!     for (body, pose, wearer) in &bodies {
//!         info!("body {} calibrated {} wears set {:?}", body.body_id, pose.calibrated, wearer.map(|w| w.set));
//!     }
//! }
//! # App::new().add_systems(Update, (right_hand, everybody));
//! ```

use bevy::prelude::*;

/// A person the camera reports, by the camera's body id.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq, Eq)]
#[reflect(Component, Debug, PartialEq)]
pub struct TrackedBody {
    /// The camera's id for the body.
    pub body_id: u32,
}

/// "The player": the body that wears the first IMU set, or, with no IMU set worn, the body
/// nearest the camera. At most one entity has it.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[reflect(Component, Debug, PartialEq, Default)]
pub struct Player;

/// The body wears this IMU set (its index in [`ImuSets`](crate::ImuSets)).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq, Eq)]
#[reflect(Component, Debug, PartialEq)]
pub struct ImuWearer {
    /// The set's index.
    pub set: usize,
}

/// A body came into view: its entity has just been spawned.
#[derive(Message, Reflect, Debug, Clone, Copy, PartialEq, Eq)]
#[reflect(Debug, PartialEq)]
pub struct BodyAppeared {
    /// The body's entity.
    pub entity: Entity,
    /// The camera's id for it.
    pub body_id: u32,
}

/// A body left the view, or the camera re-identified it under a new id: its entity is being
/// despawned.
#[derive(Message, Reflect, Debug, Clone, Copy, PartialEq, Eq)]
#[reflect(Debug, PartialEq)]
pub struct BodyLost {
    /// The body's entity (despawned by the time you read this).
    pub entity: Entity,
    /// The camera's id for it.
    pub body_id: u32,
}
