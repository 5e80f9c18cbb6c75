//! A rehab exercise counted over a recorded session (`limbfuse exercise`), on the player only.
//!
//! The session goes through the same router as [`crate::session`] ([`crate::session::router`]);
//! the counter sees the frames of the player, the wearer of IMU set 0 (through a camera
//! re-identification, under the new id), with the trunk from the frame and the arms as fused.
//! Somebody walking past, or a second user, is not counted. With one person in view every frame
//! is the player's, and the count is that of one tracker on the whole stream.

use limbfuse::exercise::{ExerciseConfig, ExerciseReport, Posture, RepetitionCounter};
use limbfuse::fusion::FusionMethod;
use limbfuse::people::PeopleChange;
use limbfuse::{SensorEvent, Side};
use limbfuse_io::session::Session;

use crate::session::router;

/// An exercise counted over a session.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionCount {
    /// The counter's report: every attempt, the angle over time, the range of motion.
    pub report: ExerciseReport,
    /// The skeleton frames counted: the player's.
    pub frames: u64,
    /// The body ids the player had on them, in the order they came (more than one after a
    /// re-identification).
    pub bodies: Vec<u32>,
    /// What the router saw happen, with when (s).
    pub changes: Vec<(f64, PeopleChange)>,
}

/// Counts `exercise` over `session`, with the player's arms fused by `method`.
pub fn count_session(
    session: &Session,
    method: FusionMethod,
    exercise: ExerciseConfig,
) -> SessionCount {
    let mut people = router(session, method);
    let mut counter = RepetitionCounter::new(exercise);
    let (mut frames, mut bodies, mut changes) = (0, Vec::new(), Vec::new());
    for event in &session.events {
        people.process(event);
        changes.extend(
            people
                .take_changes()
                .into_iter()
                .map(|c| (event.timestamp(), c)),
        );
        let SensorEvent::Skeleton(frame) = event else {
            continue;
        };
        if people.wearer(0) != Some(frame.body_id) {
            continue;
        }
        frames += 1;
        if bodies.last() != Some(&frame.body_id) {
            bodies.push(frame.body_id);
        }
        // The trunk from the frame, the arms as fused.
        let mut posture = Posture::from_frame(frame);
        if let Some(tracker) = people.tracker(frame.body_id) {
            for (side, arm) in [
                (Side::Left, &mut posture.left),
                (Side::Right, &mut posture.right),
            ] {
                if let Some(pose) = tracker.arm(side) {
                    *arm = [pose.shoulder, pose.elbow, pose.wrist];
                }
            }
        }
        counter.update(frame.timestamp, &posture);
    }
    SessionCount {
        report: counter.report(),
        frames,
        bodies,
        changes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulated::{seed_3, session};
    use limbfuse::fusion::LimbTracker;
    use limbfuse_sim::scene::{PasserBy, Reidentification, SecondUser};

    fn abduction() -> ExerciseConfig {
        limbfuse_io::exercise::load_exercise(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/exercises/shoulder_abduction.ron"
        ))
        .unwrap()
    }

    fn counted(count: &SessionCount) -> usize {
        count
            .report
            .repetitions
            .iter()
            .filter(|r| r.counted)
            .count()
    }

    #[test]
    fn one_person_is_counted_as_one_tracker_on_the_whole_stream_counts_them() {
        let s = session(&seed_3());
        let count = count_session(&s, FusionMethod::Limbfuse, abduction());
        let mut tracker =
            LimbTracker::new(FusionMethod::Limbfuse, &s.header.config, &s.header.devices);
        let mut counter = RepetitionCounter::new(abduction());
        for event in &s.events {
            tracker.process(event);
            if let SensorEvent::Skeleton(frame) = event {
                let mut posture = Posture::from_frame(frame);
                for (side, arm) in [
                    (Side::Left, &mut posture.left),
                    (Side::Right, &mut posture.right),
                ] {
                    if let Some(pose) = tracker.arm(side) {
                        *arm = [pose.shoulder, pose.elbow, pose.wrist];
                    }
                }
                counter.update(frame.timestamp, &posture);
            }
        }
        assert_eq!(count.report, counter.report());
        assert_eq!(count.bodies, [1]);
        assert!(counted(&count) >= 3, "{:?}", count.report.repetitions);
    }

    #[test]
    fn the_player_is_counted_through_a_reidentification_and_nobody_else_is() {
        let alone = count_session(&session(&seed_3()), FusionMethod::Limbfuse, abduction());

        let mut config = seed_3();
        config.scene.reidentification = Some(Reidentification::at(40.0, 2));
        let relabelled = count_session(&session(&config), FusionMethod::Limbfuse, abduction());
        assert_eq!(relabelled.bodies, [1, 2]);
        assert_eq!(counted(&relabelled), counted(&alone));
        // The frames while the router has not yet re-bound the IMUs (about 0.13 s) are not counted.
        assert!(
            alone.frames - relabelled.frames < 10,
            "{} {}",
            alone.frames,
            relabelled.frames
        );

        // Somebody walking past, or a second user playing their own way: the player's count.
        let mut config = seed_3();
        config.scene.passer_by = Some(PasserBy {
            start_s: 40.0,
            ..PasserBy::default()
        });
        let passed = count_session(&session(&config), FusionMethod::Limbfuse, abduction());
        assert_eq!(passed.report, alone.report);
        assert_eq!(
            (passed.bodies.as_slice(), passed.frames),
            (&[1][..], alone.frames)
        );
        let mut config = seed_3();
        config.scene.second_user = Some(SecondUser::default());
        let two = count_session(&session(&config), FusionMethod::Limbfuse, abduction());
        // The second user's protocol runs longer; the first holds the T-pose meanwhile, seen on
        // more frames, but the attempts are the same.
        assert_eq!(two.report.repetitions, alone.report.repetitions);
        let n = alone.report.angle_deg.len();
        assert!(two.report.angle_deg.len() >= n);
        assert_eq!(two.report.angle_deg[..n], alone.report.angle_deg[..]);
        assert!(two.changes.iter().any(|(_, c)| *c
            == PeopleChange::Bound {
                set: 1,
                body_id: 2,
                from: None
            }));
    }
}
