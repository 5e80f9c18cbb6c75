//! `limbfuse`: the command-line tool of the limbfuse project.
//!
//! ```text
//! limbfuse calibrate depth --input FILE.csv [--degree 3] [--json]
//! limbfuse calibrate temperature --input FILE.csv [--t0 25] [--json]
//! limbfuse eval paper [--seed N] [--distance M] [--facing DEG] [--imu-rate HZ] [--trunk-motion [standing|seated]]
//!                     [--kinect-latency S] [--imus both|left|right|none] [--calibration-pose tpose|down]
//!                     [--mounting aligned|random] [--json]
//! limbfuse eval sweep [--seed N] [--imu-rate HZ] [--json] [--plot FILE.png|.svg]
//! limbfuse eval session FILE [--method NAME] [--mounting random [--mounting-seed N]] [--json]
//! limbfuse eval broad --data DIR [--filter NAME|all] [--json]
//! limbfuse eval keraal --data DIR [--json]
//! limbfuse eval webcam [--seed N] [--seconds S] [--trunk-motion] [--distance M] [--hfov DEG] [--model full|lite] [--models DIR] [--assets DIR] [--save-frames DIR] [--pose-cache DIR] [--session FILE] [--no-arm-length] [--json]   (feature render)
//! limbfuse exercise --exercise FILE --session FILE [--method NAME] [--report-csv F] [--plot F] [--json]
//! limbfuse record (--simulate [--seed N] [--reidentify-at S [--reidentify-gap S]] [--passer-by START_S] [--two-users [SPACING_M]] | (--imu-serial PATH[,PATH…] [--baud N] | --slimevr [ADDR] --trackers FILE.ron | --vmc-in [ADDR] --vmc-map FILE.ron) [--skeleton-udp ADDR | --frames DIR [--fps HZ] | --webcam [INDEX]] [--hfov DEG] [--mirrored] [--pose-model full|lite] [--arm-length M]) [--seconds S] --out FILE
//! limbfuse replay FILE [--speed X | --as-fast-as-possible] [--method NAME] [--export OUT.csv|OUT.bvh] [--vmc HOST:PORT] [--rate HZ]
//! limbfuse send FILE [--to ADDR] [--speed X]
//! limbfuse import utd-mhad --skeleton FILE --inertial FILE --out FILE
//! limbfuse import keraal --kinect FILE [--vicon FILE] --out FILE
//! limbfuse import broad --input FILE --out FILE
//! limbfuse pose FILE… [--model full|lite] [--hfov DEG] [--models DIR] [--json]
//! limbfuse config check [FILE.ron]
//! limbfuse config default
//! ```
//!
//! Every command prints its result on standard output and its errors, naming the file, line and
//! column, on standard error, and exits non-zero on failure.

// `!(x > 0.0)` is deliberate: unlike `x <= 0.0` it also rejects NaN from the command line.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod broad;
mod calibrate;
mod eval;
mod exercise;
mod keraal;
mod pose;
mod sessions;
mod webcam_eval;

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
    /// Count a rehab exercise (a RON file) over a recorded session and write its report.
    Exercise {
        /// The exercise file, e.g. assets/exercises/shoulder_abduction.ron.
        #[arg(long)]
        exercise: PathBuf,
        /// The session file.
        #[arg(long)]
        session: PathBuf,
        /// The fusion method (default: the one in the session's config).
        #[arg(long)]
        method: Option<String>,
        /// Write one CSV row per attempt here.
        #[arg(long = "report-csv")]
        report_csv: Option<PathBuf>,
        /// Plot the angle over time with the targets here (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// BlazePose's 33 landmarks of still images (PNG or JPEG) and the skeleton lifted from them.
    Pose {
        /// The images.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// The landmark network.
        #[arg(long, value_enum, default_value_t = pose::ModelArg::Full)]
        model: pose::ModelArg,
        /// The camera's horizontal field of view, degrees (lifting to camera space).
        #[arg(long, value_name = "DEG", default_value_t = limbfuse_pose::lift::CameraIntrinsics::TYPICAL_WEBCAM_HFOV_DEG)]
        hfov: f32,
        /// The folder holding the ONNX models (default: $LIMBFUSE_POSE_MODELS, else the
        /// repository's assets/pose).
        #[arg(long, value_name = "DIR")]
        models: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Record serial IMUs and a UDP skeleton stream (or the simulator) into a session file.
    Record {
        /// Record the simulated protocol instead of devices.
        #[arg(long, conflicts_with_all = ["imu_serial", "skeleton_udp", "slimevr", "vmc_in"])]
        simulate: bool,
        /// Seed of the simulation.
        #[arg(long, default_value_t = 1, requires = "simulate")]
        seed: u64,
        /// Simulation: from this time on, s, every frame of the user carries a new body id, as
        /// when the camera loses and re-finds them.
        #[arg(
            long = "reidentify-at",
            value_name = "S",
            allow_negative_numbers = true,
            requires = "simulate"
        )]
        reidentify_at: Option<f64>,
        /// Simulation: with --reidentify-at, the camera reports no frame of the user for this
        /// long before it (the time it took to find them again), s.
        #[arg(
            long = "reidentify-gap",
            value_name = "S",
            default_value_t = 0.0,
            allow_negative_numbers = true,
            requires = "reidentify_at"
        )]
        reidentify_gap: f64,
        /// Simulation: someone without IMUs walks through the view, 1 m behind the user, for
        /// 10 s from this time, s.
        #[arg(
            long = "passer-by",
            value_name = "START_S",
            allow_negative_numbers = true,
            requires = "simulate"
        )]
        passer_by: Option<f64>,
        /// Simulation: a second user wearing IMUs 4-7, playing the protocol their own way, this
        /// far to the first user's right, m (default 1.7: their T-poses just clear each other).
        #[arg(
            long = "two-users",
            value_name = "SPACING_M",
            num_args = 0..=1,
            default_missing_value = "1.7",
            allow_negative_numbers = true,
            requires = "simulate"
        )]
        two_users: Option<f64>,
        /// Serial ports of the IMUs, comma-separated (port 1: left arm, port 2: right arm).
        #[arg(long = "imu-serial", value_delimiter = ',')]
        imu_serial: Vec<String>,
        /// Baud rate of the serial ports (the limbfuse firmware uses 500000).
        #[arg(long, default_value_t = 500_000)]
        baud: u32,
        /// Address to receive skeleton datagrams on, e.g. 127.0.0.1:7300.
        #[arg(long = "skeleton-udp")]
        skeleton_udp: Option<String>,
        /// Listen for SlimeVR trackers (the SlimeVR server's side of their UDP protocol) on this
        /// address (default: the trackers file's, else 0.0.0.0:6969); needs --trackers.
        #[arg(
            long,
            value_name = "ADDR",
            num_args = 0..=1,
            default_missing_value = "",
            requires = "trackers",
            conflicts_with = "imu_serial"
        )]
        slimevr: Option<String>,
        /// The SlimeVR trackers file (RON): each tracker's MAC address (or, for a tracker that
        /// sends none, its IP address) and sensor mapped to a segment, and where to send the
        /// discovery packet (see `limbfuse_io::slimevr::SlimeVrConfig`).
        #[arg(long, value_name = "FILE.ron", requires = "slimevr")]
        trackers: Option<PathBuf>,
        /// Receive a VMC sender's trackers and bones (OSC over UDP) on this address (default: the
        /// map file's, else 0.0.0.0:39539); needs --vmc-map.
        #[arg(
            long = "vmc-in",
            value_name = "ADDR",
            num_args = 0..=1,
            default_missing_value = "",
            requires = "vmc_map",
            conflicts_with_all = ["imu_serial", "slimevr"]
        )]
        vmc_in: Option<String>,
        /// The VMC map file (RON): each tracker serial or bone name mapped to a segment (see
        /// `limbfuse_io::vmc::VmcConfig`, and assets/vmc_input.ron).
        #[arg(long = "vmc-map", value_name = "FILE.ron", requires = "vmc_in")]
        vmc_map: Option<PathBuf>,
        /// A folder of PNG or JPEG frames as the camera, through BlazePose (every frame used,
        /// at --fps).
        #[arg(long, value_name = "DIR", conflicts_with_all = ["simulate", "skeleton_udp"])]
        frames: Option<PathBuf>,
        /// A webcam as the camera, through BlazePose (feature `webcam`): its index (default 0).
        #[arg(
            long,
            value_name = "INDEX",
            num_args = 0..=1,
            default_missing_value = "0",
            conflicts_with_all = ["simulate", "skeleton_udp", "frames"]
        )]
        webcam: Option<u32>,
        /// The frame rate of --frames, Hz.
        #[arg(long, value_name = "HZ", default_value_t = 30.0, requires = "frames")]
        fps: f64,
        /// The camera's horizontal field of view, degrees (--frames, --webcam).
        #[arg(long, value_name = "DEG", default_value_t = limbfuse_pose::lift::CameraIntrinsics::TYPICAL_WEBCAM_HFOV_DEG)]
        hfov: f32,
        /// The camera's frames are mirrored (a selfie view): flipped back before inference.
        #[arg(long)]
        mirrored: bool,
        /// The landmark network for --frames and --webcam.
        #[arg(long = "pose-model", value_enum, default_value_t = pose::ModelArg::Full)]
        pose_model: pose::ModelArg,
        /// The user's arm, shoulder to wrist, m (--frames, --webcam): sets the body's size and so
        /// its distance from the camera (default: the pose network's guess).
        #[arg(long = "arm-length", value_name = "M", value_parser = arm_length)]
        arm_length: Option<f32>,
        /// Stop after this many seconds (devices: of wall time; the simulator: of session time).
        #[arg(long)]
        seconds: Option<f64>,
        /// The session file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run fusion over a session file and print where it ended.
    Replay {
        /// The session file.
        file: PathBuf,
        /// Play at this multiple of real time.
        #[arg(long, conflicts_with = "as_fast_as_possible")]
        speed: Option<f64>,
        /// Play as fast as the machine can (the default, except with `--vmc`: real time).
        #[arg(long = "as-fast-as-possible")]
        as_fast_as_possible: bool,
        /// The fusion method.
        #[arg(long, default_value = "limbfuse")]
        method: String,
        /// Write the fused pose to this file: `.csv` (every Kinect frame, or at `--rate`) or `.bvh`.
        #[arg(long)]
        export: Option<PathBuf>,
        /// Send the whole body to a VMC receiver (VSeeFace, EVMC4U, …) at HOST:PORT, e.g.
        /// 127.0.0.1:39539, at every Kinect frame or at `--rate`.
        #[arg(long, value_name = "HOST:PORT")]
        vmc: Option<String>,
        /// Export (and send VMC) at this rate, Hz, instead of at every Kinect frame (BVH: default 30).
        #[arg(long)]
        rate: Option<f64>,
    },
    /// Turn a public dataset's recording into a session file.
    #[command(subcommand)]
    Import(ImportCommand),
    /// Send a session's skeleton frames as UDP datagrams, as a Kinect bridge would.
    Send {
        /// The session file.
        file: PathBuf,
        /// Where to send.
        #[arg(long, default_value = limbfuse_io::udp::DEFAULT_ADDRESS)]
        to: String,
        /// Play at this multiple of real time.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
    },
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
        /// Move the trunk during the sequences (lean, twist, sway, step): `standing` (the
        /// default when the flag is given alone) or `seated`.
        #[arg(long = "trunk-motion", value_name = "standing|seated", num_args = 0..=1, default_missing_value = "standing")]
        trunk_motion: Option<String>,
        /// The camera's latency, s, 0 to 0.3 (the methods are not told).
        #[arg(
            long = "kinect-latency",
            default_value_t = 0.06,
            allow_negative_numbers = true
        )]
        kinect_latency: f64,
        /// Which arms wear IMUs: both, left, right or none.
        #[arg(long, value_name = "both|left|right|none", default_value = "both")]
        imus: String,
        /// The arms' pose while the user calibrates: tpose, or down (then raised into T-pose).
        #[arg(
            long = "calibration-pose",
            value_name = "tpose|down",
            default_value = "tpose"
        )]
        calibration_pose: String,
        /// How the IMUs are worn: aligned (x along the bone) or random (each turned at random;
        /// limbfuse finds the mounting). Either adds the mounting movement after calibration
        /// (arms dropped to the sides and raised again, 3 s).
        #[arg(long, value_name = "aligned|random")]
        mounting: Option<String>,
        /// A configuration file (RON) to run instead of the defaults.
        #[arg(long)]
        config: Option<PathBuf>,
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
    /// Orientation filters on BROAD recordings, scored with BROAD's inclination error.
    Broad {
        /// The folder of BROAD trial CSV files.
        #[arg(long)]
        data: PathBuf,
        /// One filter, or `all`.
        #[arg(long, default_value = "all")]
        filter: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Kinect v2 arm-segment directions against Vicon on KERAAL recordings, raw and after each
    /// joint filter.
    Keraal {
        /// The folder of KERAAL `…-Kinect-….txt` / `…-Vicon-….txt` pairs.
        #[arg(long)]
        data: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The protocol seen by a webcam: the mannequin rendered from the simulator's truth, every
    /// frame through BlazePose, fused with the simulated IMUs (needs the `render` feature).
    Webcam {
        /// Seed of the simulated session.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Only the protocol's first seconds (default: all of it, 114 s).
        #[arg(long)]
        seconds: Option<f64>,
        /// Move the trunk during the sequences (standing: lean, twist, sway, step).
        #[arg(long = "trunk-motion")]
        trunk_motion: bool,
        /// Distance from the camera, m.
        #[arg(long, default_value_t = 2.0)]
        distance: f64,
        /// The camera's horizontal field of view, degrees.
        #[arg(long, value_name = "DEG", default_value_t = limbfuse_pose::lift::CameraIntrinsics::TYPICAL_WEBCAM_HFOV_DEG)]
        hfov: f32,
        /// The landmark network.
        #[arg(long, value_enum, default_value_t = pose::ModelArg::Full)]
        model: pose::ModelArg,
        /// The folder holding the ONNX models (default: $LIMBFUSE_POSE_MODELS, else the
        /// repository's assets/pose).
        #[arg(long, value_name = "DIR")]
        models: Option<PathBuf>,
        /// The folder holding the mannequin (`models/human-male.glb`; default: the repository's
        /// assets).
        #[arg(long, value_name = "DIR")]
        assets: Option<PathBuf>,
        /// Also write every rendered picture into this folder (PNG).
        #[arg(long = "save-frames", value_name = "DIR")]
        save_frames: Option<PathBuf>,
        /// Keep what BlazePose found in each picture in this folder, one file per seed and
        /// settings, and read it from there next time instead of rendering and posing again.
        #[arg(long = "pose-cache", value_name = "DIR")]
        pose_cache: Option<PathBuf>,
        /// A recorded session with truth (a DIODEM session, say) in place of the simulator: its
        /// arms' truth poses the mannequin, its own IMUs are fused.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["seed", "seconds", "trunk_motion", "distance"])]
        session: Option<PathBuf>,
        /// Lift with the network's guess of the body's size, not the mannequin's arm length (the
        /// figure a user gives as `--arm-length`).
        #[arg(long = "no-arm-length")]
        no_arm_length: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Consistency figures of a session file (and errors against truth where it has truth).
    Session {
        /// The session file.
        file: PathBuf,
        /// Only this method (default: all).
        #[arg(long)]
        method: Option<String>,
        /// `random`: turn every IMU's signals by its own random rotation first, as if strapped
        /// any way round, and have limbfuse find the mountings (the paper's methods assume x
        /// along the bone).
        #[arg(long, value_name = "random")]
        mounting: Option<String>,
        /// Seed of `--mounting random`'s rotations.
        #[arg(long, default_value_t = 1)]
        mounting_seed: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum ImportCommand {
    /// UTD-MHAD: a Kinect v1 skeleton and a wrist IMU.
    #[command(name = "utd-mhad")]
    UtdMhad {
        /// The `*_skeleton.csv` file.
        #[arg(long)]
        skeleton: PathBuf,
        /// The `*_inertial.csv` file.
        #[arg(long)]
        inertial: PathBuf,
        /// The session file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// KERAAL: a Kinect v2 recording and, optionally, its Vicon reference.
    Keraal {
        /// The `*-Kinect-*.txt` file.
        #[arg(long)]
        kinect: PathBuf,
        /// The matching `*-Vicon-*.txt` file.
        #[arg(long)]
        vicon: Option<PathBuf>,
        /// The session file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// BROAD: one IMU with its optical reference orientation.
    Broad {
        /// The trial's CSV file.
        #[arg(long)]
        input: PathBuf,
        /// The session file to write.
        #[arg(long)]
        out: PathBuf,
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

/// `--arm-length`: a length in metres a human arm could have.
fn arm_length(text: &str) -> Result<f32, String> {
    let metres: f32 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a length in metres"))?;
    if (0.3..=1.2).contains(&metres) {
        Ok(metres)
    } else {
        Err(format!(
            "an arm of {metres} m? Shoulder to wrist is 0.3 to 1.2 m (an adult's is about 0.55)"
        ))
    }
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
            trunk_motion,
            kinect_latency,
            imus,
            calibration_pose,
            mounting,
            config,
            json,
        }) => eval::PaperFlags {
            trunk_motion: trunk_motion.as_deref(),
            imus: &imus,
            calibration_pose: &calibration_pose,
            mounting: mounting.as_deref(),
        }
        .conditions(limbfuse_sim::eval::PaperConditions {
            seed,
            distance_m: distance,
            facing_deg: facing,
            imu_rate_hz: imu_rate,
            kinect_latency_s: kinect_latency,
            ..Default::default()
        })
        .and_then(|conditions| eval::paper(conditions, config.as_deref(), json)),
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
        Command::Eval(EvalCommand::Broad { data, filter, json }) => {
            broad::eval_broad(&data, &filter, json)
        }
        Command::Eval(EvalCommand::Keraal { data, json }) => keraal::eval_keraal(&data, json),
        Command::Eval(EvalCommand::Webcam {
            seed,
            seconds,
            trunk_motion,
            distance,
            hfov,
            model,
            models,
            assets,
            save_frames,
            pose_cache,
            session,
            no_arm_length,
            json,
        }) => webcam_eval::eval_webcam(&webcam_eval::WebcamEvalOptions {
            seed,
            seconds,
            trunk_motion,
            distance_m: distance,
            hfov_deg: hfov,
            model: model.into(),
            model_dir: models.unwrap_or_else(limbfuse_pose::default_model_dir),
            assets: assets.unwrap_or_else(webcam_eval::default_assets),
            save_frames,
            pose_cache,
            session,
            arm_length: !no_arm_length,
            json,
        }),
        Command::Eval(EvalCommand::Session {
            file,
            method,
            mounting,
            mounting_seed,
            json,
        }) => {
            let remount = match mounting.as_deref() {
                None => Ok(None),
                Some("random") => Ok(Some(mounting_seed)),
                Some(other) => Err(format!("--mounting must be random, got {other:?}")),
            };
            remount
                .and_then(|remount| sessions::eval_session(&file, method.as_deref(), remount, json))
        }
        Command::Record {
            simulate,
            seed,
            reidentify_at,
            reidentify_gap,
            passer_by,
            two_users,
            imu_serial,
            baud,
            skeleton_udp,
            slimevr,
            trackers,
            vmc_in,
            vmc_map,
            frames,
            webcam,
            fps,
            hfov,
            mirrored,
            pose_model,
            arm_length,
            seconds,
            out,
        } => sessions::record(
            sessions::RecordSources {
                simulate: simulate.then_some(sessions::Simulation {
                    seed,
                    reidentify_at,
                    reidentify_gap_s: reidentify_gap,
                    passer_by,
                    second_user_at: two_users,
                }),
                serial: imu_serial,
                baud,
                udp: skeleton_udp,
                slimevr: slimevr.map(|address| sessions::SlimeVrRecording {
                    address: (!address.is_empty()).then_some(address),
                    trackers: trackers.unwrap_or_default(),
                }),
                vmc: vmc_in.map(|address| sessions::VmcRecording {
                    address: (!address.is_empty()).then_some(address),
                    map: vmc_map.unwrap_or_default(),
                }),
                camera: match (frames, webcam) {
                    (Some(dir), _) => Some(sessions::CameraFrames::Folder { dir, fps }),
                    (None, Some(index)) => Some(sessions::CameraFrames::Webcam { index }),
                    (None, None) => None,
                }
                .map(|frames| sessions::CameraRecording {
                    frames,
                    settings: limbfuse_pose::stream::PoseSettings {
                        model: pose_model.into(),
                        hfov_deg: hfov,
                        mirrored,
                        arm_length_m: arm_length,
                        ..Default::default()
                    },
                }),
            },
            seconds,
            &out,
        ),
        Command::Exercise {
            exercise,
            session,
            method,
            report_csv,
            plot,
            json,
        } => exercise::run_exercise(
            &exercise,
            &session,
            method.as_deref(),
            exercise::ReportFiles {
                csv: report_csv.as_deref(),
                plot: plot.as_deref(),
            },
            json,
        ),
        Command::Replay {
            file,
            speed,
            as_fast_as_possible,
            method,
            export,
            vmc,
            rate,
        } => {
            // A VMC receiver shows the motion as it arrives: play in real time unless told.
            let speed = match (speed, vmc.is_some() && !as_fast_as_possible) {
                (None, true) => Some(1.0),
                (speed, _) => speed,
            };
            sessions::replay(
                &file,
                speed,
                &method,
                sessions::ReplayOutputs {
                    export: export.as_deref(),
                    vmc: vmc.as_deref(),
                    rate,
                },
            )
        }
        Command::Pose {
            files,
            model,
            hfov,
            models,
            json,
        } => pose::pose(pose::PoseRequest {
            files: &files,
            model,
            models_dir: models.as_deref(),
            hfov_deg: hfov,
            json,
        }),
        Command::Send { file, to, speed } => sessions::send(&file, &to, speed),
        Command::Import(command) => {
            let (imported, out) = match command {
                ImportCommand::UtdMhad {
                    skeleton,
                    inertial,
                    out,
                } => (limbfuse_io::import::utd_mhad(&skeleton, &inertial), out),
                ImportCommand::Keraal { kinect, vicon, out } => {
                    (limbfuse_io::import::keraal(&kinect, vicon.as_deref()), out)
                }
                ImportCommand::Broad { input, out } => (limbfuse_io::import::broad(&input), out),
            };
            imported
                .map_err(|e| e.to_string())
                .and_then(|i| sessions::write_imported(&i, &out))
        }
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
