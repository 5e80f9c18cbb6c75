//! The avatar: the shipped mannequin driven by the fused pose through `bevy_limbfuse::avatar`
//! (arms with the IMU's forearm roll, torso and legs from the camera), mirrored like a mirror
//! (`--primitives`: the figure of Bevy primitives instead), with a HUD (sources, rates, the
//! method, the facing angle and the paper's turn-back alert) and gizmo overlays.
//!
//! ```sh
//! cargo run --release --features render --example avatar                      # the simulator
//! cargo run --release --features render --example avatar -- --session assets/sessions/keraal_ctk_g3_p1t1.session
//! cargo run --release --features render --example avatar -- --serial /dev/ttyACM0 --udp 0.0.0.0:9000
//! cargo run --release --features render --example avatar -- --calibration my-calibration.ron
//! ```
//!
//! Keys: `M` switches the fusion method (kalkbrenner → compensated → limbfuse; tracking, and the
//! T-pose calibration, restart with it), `R`, `Y` and `O` reset tracking (full: calibrate again
//! from the next still pose; yaw: each IMU's heading fitted from the camera anew; mounting: each
//! IMU's mounting found anew from the next arm raise; see `bevy_limbfuse::restart`), `G` shows
//! the overlays (white: the camera's raw joints;
//! fused joints coloured by provenance, green both devices, blue camera, yellow IMU; the
//! segment axes with the IMU's roll; on the floor, the facing angle α, green while the camera is
//! trusted, red when the facing gate has closed).

mod support;

use std::path::PathBuf;

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::restart::SavedCalibrationCheck;
use bevy_limbfuse::{CalibrationFile, SimulatorSource, Sources};
use support::TurnBack;
use support::command_line::SourceChoice;
use support::humanoid::Overlay;

const OWN_USAGE: &str = "\
  --overlays          start with the overlays shown (G toggles them)
  --calibration FILE  keep the calibration in FILE across runs (restored at start, saved
                      when it changes and at exit)
";

/// The methods `M` cycles through: the paper's baseline, the paper's method, ours.
const METHODS: [FusionMethod; 3] = [
    FusionMethod::Kalkbrenner,
    FusionMethod::Compensated,
    FusionMethod::Limbfuse,
];

fn main() -> AppExit {
    let mut overlays = false;
    let mut calibration = None;
    let app = support::windowed_app("avatar", OWN_USAGE, |option, value| match option {
        "--overlays" => {
            overlays = true;
            Ok(true)
        }
        "--calibration" => {
            calibration = Some(PathBuf::from(value()?));
            Ok(true)
        }
        _ => Ok(false),
    });
    let (mut app, options) = match app {
        Ok(app) => app,
        Err(exit) => return exit,
    };
    if let Some(path) = calibration {
        // Read at the first frame, as `LimbFusePlugins::with_calibration_file` would.
        app.insert_resource(CalibrationFile::new(path));
    }
    app.insert_resource(ClearColor(Color::srgb(0.09, 0.10, 0.13)))
        .insert_resource(Overlay { visible: overlays })
        .insert_resource(SimulatorChosen(options.source == SourceChoice::Simulator))
        .add_systems(Startup, spawn_hud)
        .add_systems(Update, ((switch_method, reset_keys), update_hud).chain());
    app.run()
}

/// Whether the built-in simulator plays: a method switch then restarts it, so that the new
/// method calibrates on the simulated user's T-pose.
#[derive(Resource)]
struct SimulatorChosen(bool);

#[derive(Component)]
struct HudText;

#[derive(Component)]
struct AlertText;

fn spawn_hud(mut commands: Commands) {
    support::spawn_panel(
        &mut commands,
        (HudText, Text::new("limbfuse"), support::hud_text(18.0)),
    );
    commands.spawn((
        AlertText,
        Text::new("Turn back toward the camera"),
        TextFont::from_font_size(34.0),
        TextColor(Color::srgb(1.0, 0.3, 0.25)),
        Node {
            position_type: PositionType::Absolute,
            bottom: Val::Px(40.0),
            left: Val::Px(420.0),
            ..default()
        },
        Visibility::Hidden,
    ));
}

fn switch_method(
    keys: Res<ButtonInput<KeyCode>>,
    mut config: ResMut<LimbFuseActiveConfig>,
    simulator: Res<SimulatorChosen>,
    poses: Res<FusedLimbPoses>,
    mut sources: ResMut<Sources>,
) {
    if !keys.just_pressed(KeyCode::KeyM) {
        return;
    }
    let now = METHODS.iter().position(|m| *m == config.0.fusion.method);
    let next = METHODS[now.map_or(0, |i| (i + 1) % METHODS.len())];
    info!("fusion method: {}", next.name());
    config.0.fusion.method = next;
    if simulator.0 {
        sources.clear();
        sources.add(
            SimulatorSource::seeded(1)
                .looping()
                .starting_at(poses.session_time),
        );
    }
}

/// `R`, `Y`, `O`: a full, yaw or mounting reset, done in the next frame's `Fuse`.
fn reset_keys(keys: Res<ButtonInput<KeyCode>>, mut resets: MessageWriter<TrackingReset>) {
    if keys.just_pressed(KeyCode::KeyR) {
        resets.write(TrackingReset::full());
    }
    if keys.just_pressed(KeyCode::KeyY) {
        resets.write(TrackingReset::yaw());
    }
    if keys.just_pressed(KeyCode::KeyO) {
        resets.write(TrackingReset::mounting());
    }
}

fn update_hud(
    poses: Res<FusedLimbPoses>,
    status: Res<TrackingStatus>,
    config: Res<LimbFuseActiveConfig>,
    turn_back: Res<TurnBack>,
    mut hud: Single<&mut Text, With<HudText>>,
    mut alert: Single<&mut Visibility, With<AlertText>>,
) {
    let mut lines = vec![
        format!(
            "method: {}   (M: switch, G: overlays)",
            config.0.fusion.method.name()
        ),
        "reset: R full, Y yaw, O mounting".to_string(),
    ];
    if let Some(file) = &status.calibration_file {
        lines.push(match &file.error {
            Some(error) => format!("calibration file: {error}"),
            None => format!(
                "calibration file {}: {} saves, sets restored {:?}",
                file.path, file.saves, file.restored_sets
            ),
        });
    }
    for source in &status.sources {
        lines.push(format!(
            "{}: {:?}, {} events, {} dropped, {} malformed",
            source.name, source.state, source.events, source.dropped, source.malformed
        ));
    }
    let imu: Vec<String> = status
        .imu_rates_hz
        .iter()
        .map(|(id, hz)| format!("#{id} {hz:.0}"))
        .collect();
    lines.push(format!(
        "camera {:.0} Hz   IMU {}",
        status.kinect_rate_hz,
        if imu.is_empty() {
            "none".to_string()
        } else {
            format!("{} Hz", imu.join(", "))
        }
    ));
    match poses.player() {
        None => lines.push("no body in view".into()),
        Some(body) => {
            lines.push(match body.facing_deg {
                Some(a) => format!(
                    "facing alpha {a:.0} deg   camera {}",
                    if body.kinect_reliable {
                        "trusted"
                    } else {
                        "not trusted"
                    }
                ),
                None => "facing alpha unknown".into(),
            });
            // Each arm calibrates on its own; say what each one still waits for.
            let waits = status.bodies.iter().find(|b| b.body_id == body.body_id);
            for (side, wait) in ["left", "right"]
                .into_iter()
                .zip(waits.map_or([None; 2], |b| b.calibration_wait))
            {
                if let Some(wait) = wait {
                    lines.push(format!(
                        "{side} arm calibrating: {} (stand still 3 s, arms out is best)",
                        wait.describe()
                    ));
                }
            }
            // How the calibration restored from the file fared, per arm.
            for (side, check) in ["left", "right"]
                .into_iter()
                .zip(waits.map_or([None; 2], |b| b.saved_calibration))
            {
                match check {
                    Some(SavedCalibrationCheck::Checking) => {
                        lines.push(format!("{side} arm: saved calibration being checked"));
                    }
                    Some(SavedCalibrationCheck::Kept) => {
                        lines.push(format!("{side} arm: saved calibration kept"));
                    }
                    Some(SavedCalibrationCheck::Rejected {
                        segment,
                        saved_m,
                        seen_m,
                    }) => lines.push(format!(
                        "{side} arm: saved calibration rejected ({segment:?} {:.0} cm saved,                          {:.0} cm seen)",
                        saved_m * 100.0,
                        seen_m * 100.0
                    )),
                    None => {}
                }
            }
            if let Some(latency) = waits.and_then(|b| b.kinect_latency_s) {
                lines.push(format!(
                    "camera latency {:.0} ms (estimated)",
                    latency * 1000.0
                ));
            }
        }
    }
    hud.0 = lines.join("\n");
    **alert = if turn_back.0 {
        Visibility::Inherited
    } else {
        Visibility::Hidden
    };
}
