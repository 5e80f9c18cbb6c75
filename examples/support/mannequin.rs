//! The shipped mannequin ([`bevy_limbfuse::mannequin`]) driven by the player's pose through
//! `bevy_limbfuse::avatar`, standing where the player stands.

use bevy::prelude::*;
use bevy_limbfuse::avatar::Avatar;
use bevy_limbfuse::mannequin::{Mannequin, MannequinPlugin as Looks};

/// Spawns the mannequin, which stands under the player ([`Avatar::root_motion`]).
pub struct MannequinPlugin;

impl Plugin for MannequinPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(Looks).add_systems(Startup, spawn_mannequin);
    }
}

fn spawn_mannequin(mut commands: Commands, assets: Res<AssetServer>) {
    commands.spawn((
        Mannequin::scene(&assets),
        // Standing under the player's hips, turned with them.
        Avatar::default().with_root_motion(),
        // Facing the game's camera (+z) until the player is seen.
        Transform::from_xyz(0.0, 0.05, -2.2),
    ));
}
