//! # limbfuse_sim
//!
//! Sensor data with a known truth, for tests, demos and the evaluation: seeded, deterministic
//! ground-truth arm motions (the paper's four test moves, §4.3), a Kinect v1 model (the depth error
//! of eq. 2, jitter, tracking states, the unreliable far arm beyond about 50° of facing angle) and
//! an MPU-6050 model (noise, bias drifting with temperature, the gain error of eq. 4, warm-up to
//! body temperature).
//!
//! The crate is being built; see the project's simulator issue.
#![warn(missing_docs)]
