//! An hour of tracking at full speed: memory stays flat, no NaN, no slow drift.
//!
//! One simulated session of the paper's protocol with 166 repetitions of each move (61 minutes,
//! four IMUs at 100 Hz, Kinect at 30 Hz), generated up front, then fed to the `limbfuse` method.
//! A counting allocator watches the live heap, and `/proc/self/status` the resident memory, at
//! 5 and at 60 minutes of session time. `cargo test --release -p limbfuse_sim --test
//! long_session -- --nocapture` prints the figures.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicI64, Ordering};

use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::{LimbFuseConfig, SensorEvent, Side};
use limbfuse_sim::protocol::ProtocolTiming;
use limbfuse_sim::{SimConfig, simulate};

struct Counting;

static LIVE: AtomicI64 = AtomicI64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Resident memory now, KiB (Linux); `None` elsewhere.
fn resident_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn an_hour_stays_flat_and_accurate() {
    let session = simulate(&SimConfig {
        seed: 8,
        timing: ProtocolTiming {
            repetitions: 166,
            ..ProtocolTiming::default()
        },
        ..SimConfig::default()
    });
    let end = session.events.last().map_or(0.0, |e| e.timestamp());
    assert!(end > 3600.0, "the session lasts {end} s");
    let mut tracker = LimbTracker::new(
        FusionMethod::Limbfuse,
        &LimbFuseConfig::default(),
        &session.placements,
    );
    let mut truth = session.truth.iter();
    // Sum and count of the wrist error (both arms) per minute.
    let mut minutes = vec![(0.0f64, 0u64); (end / 60.0) as usize + 1];
    let mut marks: Vec<(f64, i64, Option<u64>)> = Vec::new();
    for event in &session.events {
        tracker.process(event);
        let t = event.timestamp();
        if marks.len() < 2 && t >= [300.0, 3600.0][marks.len()] {
            marks.push((t, LIVE.load(Ordering::Relaxed), resident_kib()));
        }
        if !matches!(event, SensorEvent::Skeleton(_)) {
            continue;
        }
        let Some(true_pose) = truth.next() else {
            continue;
        };
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let Some(arm) = tracker.arm(side) else {
                continue;
            };
            assert!(
                arm.wrist.is_finite() && arm.elbow.is_finite(),
                "non-finite pose at {t}"
            );
            let minute = &mut minutes[(t / 60.0) as usize];
            minute.0 += arm.wrist.as_dvec3().distance(true_pose.arms[s].wrist);
            minute.1 += 1;
        }
    }
    let mean = |m: &(f64, u64)| m.0 / m.1.max(1) as f64;
    let first = minutes[1..6].iter().map(mean).sum::<f64>() / 5.0;
    let last = mean(&minutes[59]);
    let per_minute: Vec<f64> = minutes[1..60].iter().map(mean).collect();
    let (lowest, highest) = per_minute
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), &m| (lo.min(m), hi.max(m)));
    let ((t5, live5, rss5), (t60, live60, rss60)) = (marks[0], marks[1]);
    println!(
        "live heap {live5} B at {t5:.0} s, {live60} B at {t60:.0} s; resident {rss5:?} KiB, \
         {rss60:?} KiB; wrist error minutes 1-5 {:.2} cm, minute 59 {:.2} cm (minutes 1-59 \
         between {:.2} and {:.2} cm)",
        first * 100.0,
        last * 100.0,
        lowest * 100.0,
        highest * 100.0
    );
    // The tracker's own heap is a few kilobytes of history; an hour must not add to it.
    assert!(
        (live60 - live5).abs() < 64 * 1024,
        "heap {live5} -> {live60}"
    );
    assert!(
        last <= 1.2 * first,
        "minute 59 {last} against minutes 1-5 {first}"
    );
    // The protocol runs each move for a quarter of an hour; when the move changes the strap-axis
    // refinement has to follow (before it was bounded, one minute reached 6.1 cm).
    assert!(highest < 0.03, "a minute reached {highest} m");
}
