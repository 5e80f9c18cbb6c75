//! What the windowed examples share: the command line (sources, `--screenshot`), the window, the
//! shipped mannequin driven by the fused pose (or, with `--primitives`, a figure of Bevy
//! primitives) with the overlays, and the paper's turn-back alert.
//!
//! Each example declares `mod support;`; nothing here is part of the library's API, but every
//! piece is small enough to copy into a game.

pub mod command_line;
pub mod humanoid;
pub mod mannequin;
pub mod screenshot;

use bevy::prelude::*;
use bevy::window::{PresentMode, WindowResolution};
use bevy_limbfuse::prelude::*;

use command_line::{Options, USAGE};
use humanoid::HumanoidPlugin;
use screenshot::ScreenshotPlugin;

/// The app every windowed example starts from: the command line parsed (`own` takes the
/// example's own options, described by `own_usage`), a 1280 × 720 window titled after `name`,
/// limbfuse on the chosen source, the humanoid, [`TurnBack`], and the screenshot if asked for.
///
/// `Err` carries the exit for `--help` (success) or a bad command line (failure, said why).
pub fn windowed_app(
    name: &str,
    own_usage: &str,
    own: impl FnMut(&str, &mut dyn FnMut() -> Result<String, String>) -> Result<bool, String>,
) -> Result<(App, Options), AppExit> {
    let usage = format!("usage: {name} [options]\n{own_usage}{USAGE}");
    let options = match Options::parse(own) {
        Ok(Some(options)) => options,
        Ok(None) => {
            println!("{usage}");
            return Err(AppExit::Success);
        }
        Err(e) => {
            eprintln!("error: {e}\n\n{usage}");
            return Err(AppExit::error());
        }
    };
    let plugin = options.plugin().map_err(|e| {
        eprintln!("error: {e}");
        AppExit::error()
    })?;
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title: format!("limbfuse {name}"),
                    resolution: WindowResolution::from((1280, 720)),
                    present_mode: PresentMode::AutoNoVsync,
                    ..default()
                }),
                ..default()
            })
            // The repository's asset folder, wherever the example binary is run from.
            .set(bevy::asset::AssetPlugin {
                file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").to_string(),
                ..default()
            }),
        plugin,
        HumanoidPlugin {
            primitives: options.primitives,
        },
    ))
    .init_resource::<TurnBack>()
    .add_systems(PreUpdate, follow_alerts.after(LimbFuseSystems::Publish));
    if !options.primitives {
        app.add_plugins(mannequin::MannequinPlugin);
    }
    if let Some(path) = &options.screenshot {
        app.add_plugins(ScreenshotPlugin {
            path: path.clone(),
            frames: options.frames,
        });
    }
    Ok((app, options))
}

/// Whether the paper's alert to turn back to the camera (§4.1) is up: set by
/// `TrackingAlert::TurnedAway`, cleared by `BackInRange`, before `Update` reads it.
#[derive(Resource, Debug, Default)]
pub struct TurnBack(pub bool);

fn follow_alerts(mut alerts: MessageReader<TrackingAlert>, mut turn_back: ResMut<TurnBack>) {
    for alert in alerts.read() {
        match alert {
            TrackingAlert::TurnedAway { .. } => turn_back.0 = true,
            TrackingAlert::BackInRange { .. } => turn_back.0 = false,
            _ => {}
        }
    }
}

/// Light HUD text of `size` pixels.
pub fn hud_text(size: f32) -> (TextFont, TextColor) {
    (
        TextFont::from_font_size(size),
        TextColor(Color::srgb(0.92, 0.94, 0.96)),
    )
}

/// Spawns the translucent dark panel at the window's top left, holding `text` (a `Text`, with
/// the marker the example updates it by).
pub fn spawn_panel(commands: &mut Commands, text: impl Bundle) {
    commands
        .spawn((
            Node {
                position_type: PositionType::Absolute,
                top: Val::Px(12.0),
                left: Val::Px(12.0),
                padding: UiRect::all(Val::Px(10.0)),
                ..default()
            },
            BackgroundColor(Color::srgba(0.0, 0.0, 0.0, 0.55)),
        ))
        .with_child(text);
}
