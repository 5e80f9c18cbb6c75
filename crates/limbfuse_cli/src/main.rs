//! `limbfuse`: the command-line tool of the limbfuse project.
//!
//! ```text
//! limbfuse calibrate depth --input FILE.csv [--degree 3] [--json]
//! limbfuse calibrate temperature --input FILE.csv [--t0 25] [--json]
//! limbfuse eval paper [--seed N] [--distance M] [--facing DEG] [--imu-rate HZ] [--json]
//! limbfuse eval sweep [--seed N] [--imu-rate HZ] [--json] [--plot FILE.png|.svg]
//! limbfuse config check [FILE.ron]
//! limbfuse config default
//! ```
//!
//! Every command prints its result on standard output and its errors, naming the file, line and
//! column, on standard error, and exits non-zero on failure.

mod calibrate;
mod eval;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Kinect + IMU limb tracking: calibration, configuration and evaluation tools.
#[derive(Debug, Parser)]
#[command(name = "limbfuse", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fit a sensor model from measurements and print the config to paste.
    #[command(subcommand)]
    Calibrate(CalibrateCommand),
    /// Measure every fusion method on the simulated protocol of the paper.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Check or print a configuration file.
    #[command(subcommand)]
    Config(ConfigCommand),
}

#[derive(Debug, Subcommand)]
enum CalibrateCommand {
    /// Fit the Kinect depth error model g(z) [eq. 2] from `reference_m,measured_m` rows.
    Depth {
        /// CSV file with the columns `reference_m` (true distance) and `measured_m` (Kinect's).
        #[arg(long)]
        input: PathBuf,
        /// Degree of the polynomial (the paper uses 3).
        #[arg(long, default_value_t = 3)]
        degree: usize,
        /// Print `{"coefficients":[a0,…],"rms_residual_m":…}` instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Fit the accelerometer temperature factor β [eq. 4] from `temperature_c,acc_norm_m_s2` rows at rest.
    Temperature {
        /// CSV file with the columns `temperature_c` and `acc_norm_m_s2`, sensor at rest.
        #[arg(long)]
        input: PathBuf,
        /// Reference temperature T0 in °C.
        #[arg(long, default_value_t = 25.0)]
        t0: f64,
        /// Print `{"beta":…,"t0_c":…,"rms_residual_m_s2":…}` instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum EvalCommand {
    /// The paper's Table 1 (elbow and wrist error) for every method, at one distance and facing.
    Paper {
        /// Seed of the simulated session.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Distance from the camera, m.
        #[arg(long, default_value_t = 2.0)]
        distance: f64,
        /// The user's rotation to the camera, degrees.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        facing: f64,
        /// IMU sample rate, Hz.
        #[arg(long = "imu-rate", default_value_t = 100.0)]
        imu_rate: f64,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// The same over distances 1.0–4.0 m and facing angles 0–70°.
    Sweep {
        /// Seed of the simulated sessions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// IMU sample rate, Hz.
        #[arg(long = "imu-rate", default_value_t = 100.0)]
        imu_rate: f64,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// Also draw error against distance and facing per method (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
enum ConfigCommand {
    /// Parse and validate a config file (default `assets/limbfuse.ron`).
    Check {
        /// The RON file.
        #[arg(default_value = "assets/limbfuse.ron")]
        file: PathBuf,
    },
    /// Print the default configuration as RON.
    Default,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Calibrate(CalibrateCommand::Depth {
            input,
            degree,
            json,
        }) => calibrate::depth(&input, degree, json),
        Command::Calibrate(CalibrateCommand::Temperature { input, t0, json }) => {
            calibrate::temperature(&input, t0, json)
        }
        Command::Eval(EvalCommand::Paper {
            seed,
            distance,
            facing,
            imu_rate,
            json,
        }) => eval::paper(
            limbfuse_sim::eval::PaperConditions {
                seed,
                distance_m: distance,
                facing_deg: facing,
                imu_rate_hz: imu_rate,
            },
            json,
        ),
        Command::Eval(EvalCommand::Sweep {
            seed,
            imu_rate,
            json,
            plot,
        }) => eval::sweep(
            limbfuse_sim::eval::PaperConditions {
                seed,
                imu_rate_hz: imu_rate,
                ..Default::default()
            },
            json,
            plot.as_deref(),
        ),
        Command::Config(ConfigCommand::Check { file }) => limbfuse_io::config::load_config(&file)
            .map(|_| format!("{}: ok", file.display()))
            .map_err(|e| e.to_string()),
        Command::Config(ConfigCommand::Default) => Ok(limbfuse_io::config::to_ron_string(
            &limbfuse::LimbFuseConfig::default(),
        )),
    };
    match result {
        Ok(text) => {
            println!("{text}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
