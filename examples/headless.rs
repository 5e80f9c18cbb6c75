//! A headless app: N simulated seconds of the paper's protocol through the plugin, then a JSON
//! summary on standard output. A template for your own schedule tests.
//!
//! ```sh
//! cargo run --release --example headless -- [--seconds 30] [--seed 1] [--fps 60]
//! ```
//!
//! Prints `{"frames":…,"bodies":…,"wrist_error_mean_m":…,"alerts":[…]}`, the error measured
//! against the simulator's truth (both wrists, every frame after the T-pose calibration).

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_limbfuse::ScriptedSource;
use bevy_limbfuse::prelude::*;
use limbfuse_sim::body::body_state;
use limbfuse_sim::protocol::Protocol;
use limbfuse_sim::{SimConfig, simulate};

fn arg(name: &str, default: f64) -> Result<f64, String> {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == name) {
        None => Ok(default),
        Some(i) => args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format!("{name} needs a number")),
    }
}

/// What the simulator played, to compute the truth at any instant.
#[derive(Resource)]
struct Truth {
    config: SimConfig,
    protocol: Protocol,
}

#[derive(Resource, Default)]
struct Summary {
    frames: u64,
    bodies: usize,
    error_sum: f64,
    error_count: u64,
    alerts: Vec<String>,
}

fn main() -> std::process::ExitCode {
    let (seconds, seed, fps) = match (
        arg("--seconds", 30.0),
        arg("--seed", 1.0),
        arg("--fps", 60.0),
    ) {
        (Ok(s), Ok(seed), Ok(fps)) if s > 0.0 && fps > 0.0 => (s, seed as u64, fps),
        (Err(e), ..) | (_, Err(e), _) | (.., Err(e)) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::FAILURE;
        }
        _ => {
            eprintln!("error: --seconds and --fps must be positive");
            return std::process::ExitCode::FAILURE;
        }
    };
    let config = SimConfig {
        seed,
        ..SimConfig::default()
    };
    let session = simulate(&config);
    let source = ScriptedSource::new("simulator", session.events.clone())
        .with_placements(session.placements.clone());

    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(source),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / fps,
    )))
    .insert_resource(Truth {
        config,
        protocol: session.protocol.clone(),
    })
    .init_resource::<Summary>()
    .add_systems(Update, (measure, collect_alerts));
    while app.world().resource::<FusedLimbPoses>().session_time < seconds {
        app.update();
    }

    let s = app.world().resource::<Summary>();
    let mean = if s.error_count > 0 {
        s.error_sum / s.error_count as f64
    } else {
        f64::NAN
    };
    println!(
        "{}",
        serde_json::json!({
            "frames": s.frames,
            "bodies": s.bodies,
            "wrist_error_mean_m": if mean.is_finite() { serde_json::json!(mean) } else { serde_json::Value::Null },
            "alerts": s.alerts,
        })
    );
    std::process::ExitCode::SUCCESS
}

/// Both wrists against the truth at the instant the pose rests on.
fn measure(
    poses: Res<FusedLimbPoses>,
    truth: Res<Truth>,
    sensor: Res<SensorPose>,
    mut summary: ResMut<Summary>,
) {
    summary.frames += 1;
    summary.bodies = summary.bodies.max(poses.bodies.len());
    let Some(body) = poses.player().filter(|b| b.calibrated) else {
        return;
    };
    for side in [LimbSide::Left, LimbSide::Right] {
        let Some(arm) = body.arm(sensor.arm_of(side)) else {
            continue;
        };
        let c = &truth.config;
        let state = body_state(&c.subject, &truth.protocol, &c.facing, arm.sample_time);
        let wrist = sensor.point(state.arms[side as usize].wrist.as_vec3());
        summary.error_sum += f64::from(arm.wrist.position.distance(wrist));
        summary.error_count += 1;
    }
}

fn collect_alerts(mut alerts: MessageReader<TrackingAlert>, mut summary: ResMut<Summary>) {
    summary
        .alerts
        .extend(alerts.read().map(|a| format!("{a:?}")));
}
