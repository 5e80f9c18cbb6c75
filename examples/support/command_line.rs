//! The options every windowed example takes: where the sensor data comes from, and
//! `--screenshot FILE --frames N`.

use std::path::PathBuf;

use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{serial_imu, session_file, udp_skeletons};
use bevy_limbfuse::{ScriptedSource, SimulatorSource};
use limbfuse_sim::posed::{self, StandingPose};

/// The options shared by every example, after the example's own were taken out.
pub const USAGE: &str = "\
sources (default: the built-in simulator playing the paper's protocol, looping):
  --session FILE      play a recorded session (.session, see `limbfuse record`)
  --serial PORT       read an MPU-6050 IMU on a serial port (repeat for each IMU)
  --udp ADDRESS       receive skeleton frames over UDP, e.g. 0.0.0.0:9000
  --webcam INDEX      a webcam as the camera, through BlazePose, e.g. --webcam 0 (build with
                      --features render,webcam)
  --image-folder DIR  a folder of PNG or JPEG frames at 30 fps as the camera, through BlazePose
                      (build with --features render,pose)
  --pose NAME         a scripted user, camera only: raised (T-pose, then the right arm up
                      and out), down (arms down), raises (the right arm raised to the side
                      and lowered, again and again), turned (turning 70 degrees away)
tests that look:
  --primitives        draw the figure of primitives instead of the mannequin
  --screenshot FILE   save the window as FILE (.png) once the scene is ready, and exit
  --frames N          frames rendered after the scene is ready before the screenshot (60);
                      with --screenshot, every frame advances the clock by 1/30 s";

/// Where the sensor data comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceChoice {
    /// The built-in simulator.
    Simulator,
    /// A recorded session file.
    Session(PathBuf),
    /// Serial IMUs and, optionally, a camera: a UDP skeleton stream, a webcam or a folder of
    /// frames.
    Devices {
        /// Serial ports, one IMU each.
        serial: Vec<String>,
        /// The UDP address skeleton frames arrive at.
        udp: Option<String>,
        /// A webcam or a folder of frames through the pose pipeline.
        camera: Option<CameraChoice>,
    },
    /// A scripted still or repeating pose.
    Pose(ScriptedPose),
}

/// A camera whose frames go through BlazePose.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraChoice {
    /// `--webcam INDEX`.
    Webcam(u32),
    /// `--image-folder DIR`, 30 fps.
    Folder(PathBuf),
}

impl CameraChoice {
    /// The camera as a source, with the pose pipeline's default settings.
    #[cfg(feature = "pose")]
    fn source(&self) -> Result<bevy_limbfuse::source::ThreadSource, String> {
        use bevy_limbfuse::source::{PoseSettings, frame_folder};
        let settings = PoseSettings::default();
        match self {
            CameraChoice::Folder(dir) => {
                frame_folder(dir, 30.0, &settings).map_err(|e| e.to_string())
            }
            #[cfg(feature = "webcam")]
            CameraChoice::Webcam(index) => bevy_limbfuse::source::webcam(
                bevy_limbfuse::source::WebcamConfig {
                    index: *index,
                    ..Default::default()
                },
                &settings,
            )
            .map_err(|e| e.to_string()),
            #[cfg(not(feature = "webcam"))]
            CameraChoice::Webcam(_) => Err(
                "this example was built without the webcam feature: cargo run --release \
                 --features render,webcam --example avatar -- --webcam 0"
                    .into(),
            ),
        }
    }

    #[cfg(not(feature = "pose"))]
    fn source(&self) -> Result<bevy_limbfuse::source::ThreadSource, String> {
        Err(
            "this example was built without the pose feature: cargo run --release \
             --features render,webcam --example avatar -- --webcam 0"
                .into(),
        )
    }
}

/// The scripted users of `--pose`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptedPose {
    /// T-pose for the calibration, then the right arm raised 150° to the side.
    Raised,
    /// T-pose, then both arms down.
    Down,
    /// T-pose, then the right arm raised to 110° and lowered every 6 s, held 2 s.
    Raises,
    /// T-pose, then turning 70° away from the camera over 2 s, the right arm raised.
    Turned,
}

impl ScriptedPose {
    fn from_name(name: &str) -> Option<ScriptedPose> {
        match name {
            "raised" => Some(ScriptedPose::Raised),
            "down" => Some(ScriptedPose::Down),
            "raises" => Some(ScriptedPose::Raises),
            "turned" => Some(ScriptedPose::Turned),
            _ => None,
        }
    }

    /// The pose at `t`, session seconds.
    fn at(self, t: f64) -> StandingPose {
        // Longer than the tracker's calibration window (2.5 s).
        if t < 3.0 {
            return StandingPose::t_pose();
        }
        let right_abduction_deg = match self {
            ScriptedPose::Raised | ScriptedPose::Turned => 150.0,
            ScriptedPose::Down => 5.0,
            ScriptedPose::Raises => {
                // 1 s up, 2 s held, 1 s down, 2 s rest; smooth in between.
                let phase = (t - 3.0) % 6.0;
                let up = match phase {
                    p if p < 1.0 => p,
                    p if p < 3.0 => 1.0,
                    p if p < 4.0 => 4.0 - p,
                    _ => 0.0,
                };
                let smooth = up * up * (3.0 - 2.0 * up);
                5.0 + 105.0 * smooth as f32
            }
        };
        let turn_deg = match self {
            ScriptedPose::Turned => 70.0 * ((t - 3.0) / 2.0).min(1.0) as f32,
            _ => 0.0,
        };
        StandingPose {
            right_abduction_deg,
            turn_deg,
            ..StandingPose::default()
        }
    }
}

/// The parsed shared options.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Where the data comes from.
    pub source: SourceChoice,
    /// `--screenshot FILE`.
    pub screenshot: Option<PathBuf>,
    /// `--frames N`.
    pub frames: u32,
    /// `--primitives`: the figure of primitives instead of the mannequin.
    pub primitives: bool,
}

impl Options {
    /// Parses the shared options, `None` for `--help`; `own` takes an example's own options
    /// (it is given the option and a way to take its value, and returns whether it knew it).
    pub fn parse(
        mut own: impl FnMut(&str, &mut dyn FnMut() -> Result<String, String>) -> Result<bool, String>,
    ) -> Result<Option<Options>, String> {
        let mut args = std::env::args().skip(1);
        let mut options = Options {
            source: SourceChoice::Simulator,
            screenshot: None,
            frames: 60,
            primitives: false,
        };
        let mut serial = Vec::new();
        let mut udp = None;
        let mut camera = None;
        while let Some(arg) = args.next() {
            let mut value = || args.next().ok_or_else(|| format!("{arg} needs a value"));
            match arg.as_str() {
                "--help" | "-h" => return Ok(None),
                "--session" => options.source = SourceChoice::Session(value()?.into()),
                "--serial" => serial.push(value()?),
                "--udp" => udp = Some(value()?),
                "--webcam" => {
                    let index = value()?;
                    camera = Some(CameraChoice::Webcam(index.parse().map_err(|_| {
                        format!("--webcam {index}: expected the camera's index, e.g. 0")
                    })?));
                }
                "--image-folder" => camera = Some(CameraChoice::Folder(value()?.into())),
                "--pose" => {
                    let name = value()?;
                    let pose = ScriptedPose::from_name(&name)
                        .ok_or_else(|| format!("--pose {name}: expected raised, down or raises"))?;
                    options.source = SourceChoice::Pose(pose);
                }
                "--primitives" => options.primitives = true,
                "--screenshot" => options.screenshot = Some(value()?.into()),
                "--frames" => {
                    let n = value()?;
                    options.frames = n
                        .parse()
                        .map_err(|_| format!("--frames {n}: expected a whole number"))?;
                }
                other => {
                    let name = other.to_string();
                    if !own(&name, &mut value)? {
                        return Err(format!("unknown option {name}"));
                    }
                }
            }
        }
        if udp.is_some() && camera.is_some() {
            return Err("--udp and --webcam / --image-folder are two cameras: give one".into());
        }
        if !serial.is_empty() || udp.is_some() || camera.is_some() {
            options.source = SourceChoice::Devices {
                serial,
                udp,
                camera,
            };
        }
        Ok(Some(options))
    }

    /// The plugin with the chosen source.
    pub fn plugin(&self) -> Result<LimbFusePlugins, String> {
        let plugin = LimbFusePlugins::default();
        Ok(match &self.source {
            SourceChoice::Simulator => plugin.with_source(SimulatorSource::seeded(1).looping()),
            SourceChoice::Session(path) => {
                plugin.with_source(session_file(path).map_err(|e| e.to_string())?)
            }
            SourceChoice::Devices {
                serial,
                udp,
                camera,
            } => {
                let mut plugin = plugin;
                for port in serial {
                    plugin = plugin.with_source(serial_imu(
                        bevy_limbfuse::io::serial::SerialImuConfig::new(port.clone()),
                    ));
                }
                if let Some(choice) = camera {
                    let camera = choice.source()?;
                    // A camera alone: no IMU to wait for at calibration.
                    plugin = plugin.with_source(if serial.is_empty() {
                        camera.with_placements(Vec::new())
                    } else {
                        camera
                    });
                }
                if let Some(address) = udp {
                    let camera = udp_skeletons(address)?;
                    // A camera alone: no IMU to wait for at calibration.
                    plugin = plugin.with_source(if serial.is_empty() {
                        camera.with_placements(Vec::new())
                    } else {
                        camera
                    });
                }
                plugin
            }
            SourceChoice::Pose(pose) => {
                let pose = *pose;
                // Ten minutes of frames at 30 Hz (about 6 MB).
                let events = posed::script(600.0, 30.0, move |t| pose.at(t));
                plugin.with_source(
                    ScriptedSource::new("scripted pose", events).with_placements(Vec::new()),
                )
            }
        })
    }
}
