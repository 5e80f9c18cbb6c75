//! A rehab exercise on the fused pose: the exercise comes from a RON file
//! (`assets/exercises/*.ron`), the app counts repetitions, shows the live angle and the range of
//! motion reached, warns when the trunk leans to compensate and when the user turns away from the
//! camera, and writes a session report (a CSV of each repetition, a PNG of the angle over time),
//! rewritten after every attempt so it is complete whenever the app closes.
//!
//! ```sh
//! cargo run --release --features render --example rehab -- --pose raises
//! cargo run --release --features render --example rehab -- \
//!     --exercise assets/exercises/shoulder_flexion.ron --serial /dev/ttyACM0 --udp 0.0.0.0:9000
//! ```
//!
//! Options: `--exercise FILE` (default `assets/exercises/shoulder_abduction.ron`),
//! `--report DIR` (default `rehab-report`), and the sources and screenshot options every example
//! takes (`--help`).

mod support;

use std::path::PathBuf;

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::rehab::{ExerciseProgress, LimbFuseExercisePlugin};
use limbfuse::exercise::Phase;
use support::TurnBack;

const OWN_USAGE: &str =
    "  --exercise FILE     the exercise, a RON file (assets/exercises/shoulder_abduction.ron)
  --report DIR        where the session report goes (rehab-report)
";

/// Where the report is written, and for how many attempts it was last written.
#[derive(Resource)]
struct Report {
    dir: PathBuf,
    written_for: Option<usize>,
}

fn main() -> AppExit {
    let mut exercise = PathBuf::from("assets/exercises/shoulder_abduction.ron");
    let mut report = PathBuf::from("rehab-report");
    let app = support::windowed_app("rehab", OWN_USAGE, |option, value| match option {
        "--exercise" => value().map(|v| exercise = v.into()).map(|()| true),
        "--report" => value().map(|v| report = v.into()).map(|()| true),
        _ => Ok(false),
    });
    let mut app = match app {
        Ok((app, _)) => app,
        Err(exit) => return exit,
    };
    // A file of the asset folder loads through the asset server (and reloads when edited, with
    // Bevy's `file_watcher`); any other path is read once.
    let exercise = match exercise.strip_prefix("assets") {
        Ok(in_assets) => LimbFuseExercisePlugin::from_asset(in_assets.to_string_lossy()),
        Err(_) => LimbFuseExercisePlugin::from_file(exercise),
    };
    app.add_plugins(exercise)
        .insert_resource(ClearColor(Color::srgb(0.09, 0.10, 0.13)))
        .insert_resource(Report {
            dir: report,
            written_for: None,
        })
        .add_systems(Startup, spawn_panel)
        .add_systems(Update, update_panel)
        .add_systems(Last, write_report);
    app.run()
}

#[derive(Component)]
struct PanelText;

#[derive(Component)]
struct WarningText;

/// The filled part of the repetitions bar.
#[derive(Component)]
struct RepetitionsFill;

/// The filled part of the live-angle bar (full at the target angle).
#[derive(Component)]
struct AngleFill;

fn spawn_panel(mut commands: Commands) {
    support::spawn_panel(
        &mut commands,
        (
            PanelText,
            Text::new("limbfuse rehab"),
            support::hud_text(20.0),
        ),
    );
    // Two bars top right: repetitions done (green), live angle toward the target (teal).
    let bar = |commands: &mut Commands, top: f32, label: &str, fill: Color, marker: Entity| {
        commands
            .spawn(Node {
                position_type: PositionType::Absolute,
                top: Val::Px(top),
                right: Val::Px(16.0),
                width: Val::Px(360.0),
                flex_direction: FlexDirection::Column,
                row_gap: Val::Px(4.0),
                ..default()
            })
            .with_children(|parent| {
                parent.spawn((Text::new(label), support::hud_text(16.0)));
                parent
                    .spawn((
                        Node {
                            width: Val::Percent(100.0),
                            height: Val::Px(22.0),
                            ..default()
                        },
                        BackgroundColor(Color::srgb(0.25, 0.25, 0.28)),
                    ))
                    .add_child(marker);
            });
        commands.entity(marker).insert((
            Node {
                width: Val::Percent(0.0),
                height: Val::Percent(100.0),
                ..default()
            },
            BackgroundColor(fill),
        ));
    };
    let reps = commands.spawn(RepetitionsFill).id();
    bar(
        &mut commands,
        16.0,
        "repetitions",
        Color::srgb(0.2, 0.8, 0.3),
        reps,
    );
    let angle = commands.spawn(AngleFill).id();
    bar(
        &mut commands,
        76.0,
        "angle toward the target",
        Color::srgb(0.3, 0.75, 0.75),
        angle,
    );
    commands.spawn((
        WarningText,
        Text::new(""),
        TextFont::from_font_size(32.0),
        TextColor(Color::srgb(1.0, 0.3, 0.25)),
        Node {
            position_type: PositionType::Absolute,
            bottom: Val::Px(40.0),
            left: Val::Px(380.0),
            ..default()
        },
    ));
}

fn update_panel(
    progress: Res<ExerciseProgress>,
    poses: Res<FusedLimbPoses>,
    turn_back: Res<TurnBack>,
    mut panel: Single<&mut Text, (With<PanelText>, Without<WarningText>)>,
    mut warning: Single<&mut Text, (With<WarningText>, Without<PanelText>)>,
    mut reps_fill: Single<&mut Node, (With<RepetitionsFill>, Without<AngleFill>)>,
    mut angle_fill: Single<&mut Node, (With<AngleFill>, Without<RepetitionsFill>)>,
) {
    let Some(exercise) = progress.exercise() else {
        panel.0 = format!(
            "no exercise: {}",
            progress.error.as_deref().unwrap_or("none given")
        );
        return;
    };
    let mut lines = vec![exercise.name.clone()];
    let counted = progress.state.map_or(0, |s| s.counted);
    match (progress.state, poses.player()) {
        (_, None) => lines.push("step in front of the camera".into()),
        (_, Some(body)) if !body.calibrated => {
            lines.push("stand still for 3 s to start (arms out to the sides is best)".into());
        }
        (None, Some(_)) => lines.push("waiting for the arm and the trunk".into()),
        (Some(state), Some(_)) => {
            lines.push(format!(
                "angle {:.0} deg   start {:.0}, target {:.0}",
                state.angle_deg, exercise.start_deg, exercise.target_deg
            ));
            lines.push(match state.phase {
                Phase::Rest => "at rest: raise the arm".to_string(),
                Phase::Moving => "raise it to the target".to_string(),
                Phase::Holding => format!("hold it ({:.1} s)", exercise.hold_s),
                Phase::Returning => "counted: lower it".to_string(),
            });
        }
    }
    lines.push(format!("repetitions {counted} of {}", exercise.repetitions));
    if let Some((low, high)) = progress.range_of_motion_deg() {
        lines.push(format!("range of motion {low:.0} to {high:.0} deg"));
    }
    let not_counted = progress.repetitions().iter().filter(|r| !r.counted).count();
    if not_counted > 0 {
        lines.push(format!("{not_counted} not held long enough"));
    }
    panel.0 = lines.join("\n");

    reps_fill.width = Val::Percent(100.0 * counted as f32 / exercise.repetitions.max(1) as f32);
    let angle = progress.state.map_or(0.0, |s| s.angle_deg);
    angle_fill.width = Val::Percent((100.0 * angle / exercise.target_deg).clamp(0.0, 100.0));

    warning.0 = if turn_back.0 {
        "Turn back toward the camera".into()
    } else if progress.state.is_some_and(|s| s.compensating) {
        "Keep your trunk upright".into()
    } else {
        String::new()
    };
}

/// Rewrites the report after every attempt, so that it is complete whenever the app closes (a
/// closed window, a crash, the end of the set).
fn write_report(progress: Res<ExerciseProgress>, mut report: ResMut<Report>) {
    let attempts = progress.repetitions().len();
    if attempts == 0 || report.written_for == Some(attempts) {
        return;
    }
    report.written_for = Some(attempts);
    let Some(exercise) = progress.exercise() else {
        return;
    };
    let stem = exercise.name.to_lowercase().replace(' ', "_");
    let (csv, plot) = (
        report.dir.join(format!("{stem}.csv")),
        report.dir.join(format!("{stem}.png")),
    );
    let written = std::fs::create_dir_all(&report.dir)
        .map_err(|e| format!("cannot create {}: {e}", report.dir.display()))
        .and_then(|()| progress.write_report(&csv, &plot));
    match written {
        Ok(()) => info!("session report: {} and {}", csv.display(), plot.display()),
        Err(e) => error!("session report not written: {e}"),
    }
}
