//! Balloons: they float up around the player, who pops them with either hand. A score and a
//! 60-second timer; `R` starts a new round.
//!
//! ```sh
//! cargo run --release --features render --example balloons
//! cargo run --release --features render --example balloons -- --serial /dev/ttyACM0 --udp 0.0.0.0:9000
//! ```
//!
//! The hands are read in `Update`, after limbfuse's stages ran in `PreUpdate`: the pose a balloon
//! is tested against is this frame's, with no frame of delay. Balloons are hit in the screen's
//! plane (depth is hard to judge on a screen), with a little slack for the hand.

mod support;

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use support::TurnBack;

/// Seconds in a round.
const ROUND_S: f32 = 60.0;
/// A new balloon every so many seconds.
const SPAWN_EVERY_S: f32 = 0.9;
/// Balloon radius, m.
const RADIUS: f32 = 0.11;
/// How far from a balloon's skin a hand still pops it, m.
const HAND_SLACK: f32 = 0.05;
/// Balloons float in a slab around the player's plane, 2 m from the camera.
const PLAY_Z: f32 = -2.0;

fn main() -> AppExit {
    let mut app = match support::windowed_app("balloons", "", |_, _| Ok(false)) {
        Ok((app, _)) => app,
        Err(exit) => return exit,
    };
    app.insert_resource(ClearColor(Color::srgb(0.62, 0.80, 0.90)))
        .insert_resource(Round::new())
        .add_systems(Startup, (spawn_hud, load_balloon_assets))
        .add_systems(
            Update,
            (
                restart_round,
                spawn_balloons,
                float_balloons,
                pop_balloons,
                fade_pops,
                update_hud,
            )
                .chain(),
        );
    app.run()
}

/// The round's state; balloons come from a seeded generator so every round is the same.
#[derive(Resource)]
struct Round {
    score: u32,
    left_s: f32,
    until_next_s: f32,
    rng: u64,
}

impl Round {
    fn new() -> Round {
        Round {
            score: 0,
            left_s: ROUND_S,
            until_next_s: 0.0,
            rng: 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// A uniform number in [0, 1) (xorshift64*).
    fn random(&mut self) -> f32 {
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[derive(Component)]
struct Balloon {
    rise_m_per_s: f32,
    sway_phase: f32,
    base_x: f32,
}

/// A popped balloon's burst, drawn as a growing ring for a moment.
#[derive(Component)]
struct Pop {
    at: Vec3,
    color: Color,
    age_s: f32,
}

#[derive(Resource)]
struct BalloonAssets {
    mesh: Handle<Mesh>,
    materials: Vec<(Handle<StandardMaterial>, Color)>,
}

#[derive(Component)]
struct HudText;

fn load_balloon_assets(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let colors = [
        Color::srgb(0.9, 0.15, 0.2),
        Color::srgb(0.95, 0.85, 0.15),
        Color::srgb(0.3, 0.8, 0.3),
        Color::srgb(0.65, 0.3, 0.85),
    ];
    commands.insert_resource(BalloonAssets {
        mesh: meshes.add(Sphere::new(RADIUS).mesh().uv(24, 16)),
        materials: colors
            .iter()
            .map(|&c| {
                (
                    materials.add(StandardMaterial {
                        base_color: c,
                        perceptual_roughness: 0.3,
                        ..default()
                    }),
                    c,
                )
            })
            .collect(),
    });
}

fn spawn_hud(mut commands: Commands) {
    support::spawn_panel(
        &mut commands,
        (HudText, Text::new(""), support::hud_text(26.0)),
    );
}

fn restart_round(
    keys: Res<ButtonInput<KeyCode>>,
    mut commands: Commands,
    mut round: ResMut<Round>,
    balloons: Query<Entity, With<Balloon>>,
) {
    if keys.just_pressed(KeyCode::KeyR) {
        *round = Round::new();
        for balloon in &balloons {
            commands.entity(balloon).despawn();
        }
    }
}

fn spawn_balloons(
    mut commands: Commands,
    time: Res<Time>,
    poses: Res<FusedLimbPoses>,
    assets: Res<BalloonAssets>,
    mut round: ResMut<Round>,
) {
    // The round starts once the player is calibrated.
    if round.left_s <= 0.0 || !poses.player().is_some_and(|b| b.calibrated) {
        return;
    }
    let dt = time.delta_secs();
    round.left_s = (round.left_s - dt).max(0.0);
    round.until_next_s -= dt;
    while round.until_next_s <= 0.0 {
        round.until_next_s += SPAWN_EVERY_S;
        // Within arm's reach of a player at the centre: 0.3 to 0.9 m to either side.
        let side = if round.random() < 0.5 { -1.0 } else { 1.0 };
        let x = side * (0.3 + 0.6 * round.random());
        let pick = (round.random() * assets.materials.len() as f32) as usize;
        let (material, _) = &assets.materials[pick.min(assets.materials.len() - 1)];
        let balloon = Balloon {
            rise_m_per_s: 0.25 + 0.2 * round.random(),
            sway_phase: round.random() * std::f32::consts::TAU,
            base_x: x,
        };
        commands.spawn((
            balloon,
            Mesh3d(assets.mesh.clone()),
            MeshMaterial3d(material.clone()),
            Transform::from_xyz(x, 0.2, PLAY_Z),
        ));
    }
}

fn float_balloons(
    mut commands: Commands,
    time: Res<Time>,
    mut balloons: Query<(Entity, &Balloon, &mut Transform)>,
) {
    let t = time.elapsed_secs();
    for (entity, balloon, mut transform) in &mut balloons {
        transform.translation.y += balloon.rise_m_per_s * time.delta_secs();
        transform.translation.x = balloon.base_x + 0.05 * (t * 1.3 + balloon.sway_phase).sin();
        if transform.translation.y > 2.6 {
            commands.entity(entity).despawn();
        }
    }
}

fn pop_balloons(
    mut commands: Commands,
    poses: Res<FusedLimbPoses>,
    assets: Res<BalloonAssets>,
    mut round: ResMut<Round>,
    balloons: Query<(Entity, &Transform, &MeshMaterial3d<StandardMaterial>), With<Balloon>>,
) {
    if round.left_s <= 0.0 {
        return;
    }
    let Some(body) = poses.player() else { return };
    let hands: Vec<Vec2> = [LimbSide::Left, LimbSide::Right]
        .iter()
        .filter_map(|side| body.arm(*side))
        .filter(|arm| arm.hand.confidence > 0.2)
        .map(|arm| arm.hand.position.truncate())
        .collect();
    for (entity, transform, material) in &balloons {
        let at = transform.translation;
        if hands
            .iter()
            .any(|hand| hand.distance(at.truncate()) < RADIUS + HAND_SLACK)
        {
            round.score += 1;
            let color = assets
                .materials
                .iter()
                .find(|(m, _)| *m == material.0)
                .map_or(Color::WHITE, |(_, c)| *c);
            commands.entity(entity).despawn();
            commands.spawn(Pop {
                at,
                color,
                age_s: 0.0,
            });
        }
    }
}

fn fade_pops(
    mut commands: Commands,
    time: Res<Time>,
    mut pops: Query<(Entity, &mut Pop)>,
    mut gizmos: Gizmos,
) {
    for (entity, mut pop) in &mut pops {
        pop.age_s += time.delta_secs();
        if pop.age_s > 0.3 {
            commands.entity(entity).despawn();
            continue;
        }
        let r = RADIUS * (1.0 + 4.0 * pop.age_s);
        gizmos.circle(Isometry3d::from_translation(pop.at), r, pop.color);
    }
}

fn update_hud(
    round: Res<Round>,
    poses: Res<FusedLimbPoses>,
    turn_back: Res<TurnBack>,
    mut hud: Single<&mut Text, With<HudText>>,
) {
    hud.0 = match poses.player() {
        Some(_) if turn_back.0 => "Turn back toward the camera".to_string(),
        None => "Step in front of the camera".to_string(),
        Some(body) if !body.calibrated => {
            "Stand still to start (arms out to the sides is best)".to_string()
        }
        Some(_) if round.left_s <= 0.0 => {
            format!("Time! Score {}   (R: play again)", round.score)
        }
        Some(_) => format!("Score {}   Time {:.0} s", round.score, round.left_s.ceil()),
    };
}
