//! A Kinect v1 skeleton camera: what it reports of a body, and how wrong it is.
//!
//! Every frame reports the body as it was `latency_s` ago, with these errors, all per joint:
//!
//! - **Depth error** `g(z) = -0.25 + 0.27 z - 0.11 z² + 0.02 z³` m added to `z` (the paper's eq. 2
//!   and fig. 6, which fit it against the true distance). It is 1 cm at 2 m, −7 cm at 1 m and
//!   +35 cm at 4 m.
//! - **Jitter**: white noise, per axis, larger for distal joints (wrists, hands) and growing with
//!   the square of the distance, as structured-light depth noise does.
//! - **Wander**: a slowly varying error (first-order Gauss–Markov, time constant `wander_tau_s`),
//!   the skeleton fit's pose-dependent misplacement of joint centres, growing with distance. This,
//!   not jitter, is what a position filter cannot remove.
//! - **Occlusion**: a forearm pointing at the camera hides its elbow (elbow `Inferred`, extra
//!   error); crossed forearms hide the farther wrist and hand.
//! - **Facing**: past `fluctuation_onset_deg` the far shoulder's position fluctuates (the unsteady
//!   α of the paper's fig. 5), and past `far_arm_onset_deg` the far arm's joints are `Inferred`,
//!   pulled toward the body and sometimes `NotTracked` [§2, §4.1].
//! - **Glitches**: now and then an arm joint jumps tens of centimetres for a frame or three, as
//!   Kinect v1's fit does when it briefly locks onto the wrong body part; the paper's low-pass
//!   filter exists to drop these [§4.1].
//! - No roll along bones: Kinect reports points only [§2].
//!
//! Magnitudes: see [`KinectModel::default`] for every figure and its source.
//!
//! # Against real data
//!
//! `limbfuse eval keraal --data ../shared/data/keraal` compares KERAAL's Kinect v2 with its Vicon
//! (three low-back-pain exercises; Vicon interpolated at each Kinect frame, a rigid fit on seven
//! torso and hand points, each Vicon target's constant offset from its bone fitted out). Raw
//! Kinect's mean arm-direction error, and its frame-to-frame direction noise (the change of
//! Kinect-minus-Vicon between consecutive frames, the motion taken out):
//!
//! | segment | KERAAL, calmest exercise (CTK) | KERAAL, all three | this model, facing the camera at 2 m | this model, turned 60° |
//! | --- | --- | --- | --- | --- |
//! | upper arm, error | 9.5° (right), 12.0° (left) | 12.3° / 19.8° | 5.8° | 17° |
//! | forearm, error | 6.8° / 9.2° | 17.5° / 22.2° | 8.3° | 25° |
//! | upper arm, noise | | 3.5°/frame | 3.2°/frame | |
//! | forearm, noise | | 4.5°/frame | 5.2°/frame | |
//!
//! KERAAL's exercises bend and turn the trunk, which the paper's protocol does not; facing the
//! camera the model sits below KERAAL's calmest exercise for the upper arm and at it for the
//! forearm, and turned away it reaches KERAAL's range. Two parameters come from this data: the
//! elbow's wander (13 → 18 mm, which also brings the simulated Kalkbrenner baseline to the
//! paper's 2.9 cm) and the elbow and wrist jitter (4/6 mm → 4.7/4.0 mm, fitted to the noise rows;
//! `tests/kinect_noise.rs` keeps the model within 30 % of them). The model's forearm noise stays
//! above KERAAL's because of its glitches and its 60 ms lag during the protocol's faster reaches.
//! Kinect v1, which the paper used, is noisier than the v2 in KERAAL, so if anything the model is
//! kind to Kinect.

use glam::{DVec3, Vec3};
use limbfuse::depth::PAPER_ERROR_MODEL;
use limbfuse::polynomial::horner;
use limbfuse::{Joint, JointId, Side, SkeletonFrame, TrackingState};

use crate::body::{BodyState, side_index};
use crate::rng::SimRng;

/// Per-joint-group standard deviations, metres per axis, at 2 m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointNoise {
    /// Head, spine, hips, legs.
    pub torso: f64,
    /// Shoulders.
    pub shoulder: f64,
    /// Elbows.
    pub elbow: f64,
    /// Wrists.
    pub wrist: f64,
    /// Hands.
    pub hand: f64,
}

impl JointNoise {
    fn of(&self, joint: JointId) -> f64 {
        match joint {
            JointId::ShoulderLeft | JointId::ShoulderRight => self.shoulder,
            JointId::ElbowLeft | JointId::ElbowRight => self.elbow,
            JointId::WristLeft | JointId::WristRight => self.wrist,
            JointId::HandLeft | JointId::HandRight => self.hand,
            _ => self.torso,
        }
    }
}

/// The Kinect v1 model's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct KinectModel {
    /// Frame rate (Kinect v1: 30 Hz).
    pub rate_hz: f64,
    /// Age of the body a frame shows, s. Kinect v1's skeleton pipeline is commonly measured at
    /// 60–100 ms end to end, part of which is display; 60 ms is charged to the camera here.
    pub latency_s: f64,
    /// The depth error model `g(z)`, ascending powers (paper eq. 2).
    pub depth_error: Vec<f64>,
    /// White jitter per axis at 2 m, growing with (z/2)².
    pub jitter: JointNoise,
    /// Slowly varying fit error per axis at 2 m, growing with z/2.
    pub wander: JointNoise,
    /// Time constant of the wander, s.
    pub wander_tau_s: f64,
    /// Extra error of an occluded joint, per axis, m.
    pub occlusion_error_m: f64,
    /// Facing angle where the far shoulder starts to fluctuate, degrees.
    pub fluctuation_onset_deg: f64,
    /// Far-shoulder fluctuation per axis per 10° beyond the onset, m.
    pub fluctuation_per_10deg_m: f64,
    /// Facing angle beyond which the far arm is self-occluded, degrees (the paper: about 50°).
    pub far_arm_onset_deg: f64,
    /// Wander of the far arm's joints once fully occluded, per axis, m.
    pub far_arm_error_m: f64,
    /// How far the occluded far arm is pulled toward its shoulder (fraction of its reach).
    pub far_arm_collapse: f64,
    /// Chance per frame that an occluded far wrist or hand is `NotTracked`.
    pub far_arm_lost_probability: f64,
    /// Chance per frame that an arm joint (elbow, wrist, hand) jumps away, as Kinect v1's joints
    /// do when the fit briefly locks onto the wrong body part.
    pub glitch_probability: f64,
    /// Size of such a jump, m (drawn uniformly from half to one and a half times this).
    pub glitch_m: f64,
    /// Longest such a jump lasts, frames (drawn uniformly from 1 to this).
    pub glitch_max_frames: u32,
}

impl Default for KinectModel {
    fn default() -> Self {
        KinectModel {
            rate_hz: 30.0,
            latency_s: 0.06,
            depth_error: PAPER_ERROR_MODEL.to_vec(),
            // Frame-to-frame noise: a few millimetres at 2 m. Elbow and wrist are fitted to the
            // frame-to-frame direction noise of KERAAL's real Kinect (`limbfuse eval keraal`:
            // 3.5°/frame upper arm, 4.5°/frame forearm; module docs), the hand scaled with the
            // wrist. Structured-light depth noise grows with the square of the distance
            // (Khoshelham & Elberink, Sensors 2012), hence the (z/2)².
            jitter: JointNoise {
                torso: 0.002,
                shoulder: 0.002,
                elbow: 0.0047,
                wrist: 0.004,
                hand: 0.0053,
            },
            // The fit error that dominates the position error; elbow from the KERAAL comparison
            // (module docs), others scaled by how Kinect's error grows down the arm.
            wander: JointNoise {
                torso: 0.005,
                shoulder: 0.006,
                elbow: 0.018,
                wrist: 0.017,
                hand: 0.02,
            },
            wander_tau_s: 0.5,
            occlusion_error_m: 0.025,
            fluctuation_onset_deg: 40.0,
            fluctuation_per_10deg_m: 0.012,
            far_arm_onset_deg: 50.0,
            far_arm_error_m: 0.08,
            far_arm_collapse: 0.3,
            far_arm_lost_probability: 0.1,
            glitch_probability: 0.004,
            glitch_m: 0.25,
            glitch_max_frames: 3,
        }
    }
}

/// A running Kinect: the model with its random state.
#[derive(Debug, Clone)]
pub struct KinectCamera {
    model: KinectModel,
    rng: SimRng,
    wander: [DVec3; JointId::COUNT],
    far_arm: [DVec3; JointId::COUNT],
    glitches: [(u32, DVec3); JointId::COUNT],
    last_t: Option<f64>,
}

impl KinectCamera {
    /// A camera with its own random stream.
    pub fn new(model: KinectModel, rng: SimRng) -> KinectCamera {
        KinectCamera {
            model,
            rng,
            wander: [DVec3::ZERO; JointId::COUNT],
            far_arm: [DVec3::ZERO; JointId::COUNT],
            glitches: [(0, DVec3::ZERO); JointId::COUNT],
            last_t: None,
        }
    }

    /// The model.
    pub fn model(&self) -> &KinectModel {
        &self.model
    }

    /// The frame reported at `timestamp` for the body as it was `latency_s` earlier (`seen`).
    pub fn frame(&mut self, timestamp: f64, seen: &BodyState) -> SkeletonFrame {
        let m = &self.model;
        let dt = self.last_t.map_or(1.0 / m.rate_hz, |last| timestamp - last);
        self.last_t = Some(timestamp);
        let keep = (-dt / m.wander_tau_s).exp();
        let fresh = (1.0 - keep * keep).sqrt();

        let facing = seen.facing_deg.abs();
        // Positive facing turns the left shoulder away (see crate::body).
        let far_side = if seen.facing_deg >= 0.0 {
            Side::Left
        } else {
            Side::Right
        };
        let far_weight = ((facing - (m.far_arm_onset_deg - 10.0)) / 15.0).clamp(0.0, 1.0);
        let far_occluded = facing > m.far_arm_onset_deg;

        let mut frame = SkeletonFrame::empty(timestamp, 1);
        for id in JointId::ALL {
            let truth = seen.joints[id as usize];
            let scale = truth.z / 2.0;
            let i = id as usize;
            self.wander[i] =
                self.wander[i] * keep + self.rng.gaussian3(m.wander.of(id) * scale) * fresh;
            let mut measured =
                truth + self.wander[i] + self.rng.gaussian3(m.jitter.of(id) * scale * scale);
            let mut state = TrackingState::Tracked;

            if id == JointId::shoulder(far_side) && facing > m.fluctuation_onset_deg {
                let sigma = m.fluctuation_per_10deg_m * (facing - m.fluctuation_onset_deg) / 10.0;
                measured += self.rng.gaussian3(sigma);
                if far_occluded {
                    state = TrackingState::Inferred;
                }
            }
            if is_distal_of(id, far_side) && far_weight > 0.0 {
                self.far_arm[i] = self.far_arm[i] * keep
                    + self.rng.gaussian3(m.far_arm_error_m * far_weight) * fresh;
                let shoulder = seen.joints[JointId::shoulder(far_side) as usize];
                measured += self.far_arm[i] - (truth - shoulder) * m.far_arm_collapse * far_weight;
                if far_occluded {
                    state = TrackingState::Inferred;
                    let lost = matches!(
                        id,
                        JointId::WristLeft
                            | JointId::WristRight
                            | JointId::HandLeft
                            | JointId::HandRight
                    ) && self.rng.uniform() < m.far_arm_lost_probability;
                    if lost {
                        state = TrackingState::NotTracked;
                    }
                }
            }
            if is_arm_joint(id) {
                let (frames_left, offset) = &mut self.glitches[i];
                if *frames_left == 0 && self.rng.uniform() < m.glitch_probability {
                    let direction = self.rng.gaussian3(1.0).normalize_or(DVec3::X);
                    *offset = direction * m.glitch_m * self.rng.range(0.5, 1.5);
                    *frames_left = 1 + (self.rng.uniform() * m.glitch_max_frames as f64) as u32;
                    *frames_left = (*frames_left).min(m.glitch_max_frames.max(1));
                }
                if *frames_left > 0 {
                    *frames_left -= 1;
                    measured += *offset;
                }
            }
            measured.z += horner(&m.depth_error, truth.z);
            *frame.joint_mut(id) = Joint {
                position: if state == TrackingState::NotTracked {
                    Vec3::ZERO
                } else {
                    measured.as_vec3()
                },
                state,
            };
        }
        self.occlusions(seen, &mut frame);
        frame
    }

    /// Self-occlusion by the arms' own pose.
    fn occlusions(&mut self, seen: &BodyState, frame: &mut SkeletonFrame) {
        let sigma = self.model.occlusion_error_m;
        for side in [Side::Left, Side::Right] {
            let arm = &seen.arms[side_index(side)];
            // A forearm pointing at the camera (within 30°) hides its elbow behind the hand.
            let toward_camera = (arm.elbow - arm.wrist).normalize().dot(DVec3::Z);
            if toward_camera > 30f64.to_radians().cos() {
                self.occlude(frame, JointId::elbow(side), sigma);
            }
        }
        // Crossed forearms: the wrist farther from the camera is hidden.
        let (l, r) = (&seen.arms[0], &seen.arms[1]);
        let close = (l.wrist - r.wrist).truncate().length() < 0.12
            || crosses(l.elbow, l.wrist, r.elbow, r.wrist);
        if close {
            let hidden = if l.wrist.z > r.wrist.z {
                Side::Left
            } else {
                Side::Right
            };
            self.occlude(frame, JointId::wrist(hidden), sigma);
            self.occlude(frame, JointId::hand(hidden), sigma);
        }
    }

    fn occlude(&mut self, frame: &mut SkeletonFrame, id: JointId, sigma: f64) {
        let joint = frame.joint_mut(id);
        if joint.state == TrackingState::NotTracked {
            return;
        }
        joint.position += self.rng.gaussian3(sigma).as_vec3();
        joint.state = TrackingState::Inferred;
    }
}

fn is_arm_joint(id: JointId) -> bool {
    [Side::Left, Side::Right]
        .into_iter()
        .any(|side| is_distal_of(id, side))
}

fn is_distal_of(id: JointId, side: Side) -> bool {
    id == JointId::elbow(side) || id == JointId::wrist(side) || id == JointId::hand(side)
}

/// Whether two forearms cross in the image plane (x, y).
fn crosses(a0: DVec3, a1: DVec3, b0: DVec3, b1: DVec3) -> bool {
    let cross =
        |o: DVec3, p: DVec3, q: DVec3| (p.x - o.x) * (q.y - o.y) - (p.y - o.y) * (q.x - o.x);
    let d1 = cross(b0, b1, a0);
    let d2 = cross(b0, b1, a1);
    let d3 = cross(a0, a1, b0);
    let d4 = cross(a0, a1, b1);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}
