//! A UDP flood on loopback: a bounded burst of valid skeleton datagrams, sent as fast as the
//! socket takes them, while the app keeps updating. Memory stays bounded (a counting allocator
//! watches the live heap), each frame takes a bounded number of events, and what did not fit is
//! counted as dropped.

use std::alloc::{GlobalAlloc, Layout, System};
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::udp_skeletons;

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
static ALLOCATOR: Counting = Counting;

const DATAGRAMS: usize = 200_000;

#[test]
fn a_flood_is_bounded_and_counted() {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(udp_skeletons("127.0.0.1:0").unwrap()),
    ));
    app.update();
    let address = app.world().resource::<TrackingStatus>().sources[0]
        .name
        .trim_start_matches("udp ")
        .to_string();
    let session = bevy_limbfuse::io::session::read_session(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/sessions/keraal_ctk_g3_p1t1.session"
    ))
    .unwrap();
    let frames: Vec<Vec<u8>> = session
        .events
        .iter()
        .filter_map(|e| match e {
            limbfuse::SensorEvent::Skeleton(f) => Some(f),
            _ => None,
        })
        .map(|f| bevy_limbfuse::io::udp::encode_skeleton(f, None))
        .collect();
    // Warm up: let the app reach its steady allocations before measuring.
    for _ in 0..20 {
        app.update();
    }
    let live_before = LIVE.load(Ordering::Relaxed);

    let done = Arc::new(AtomicBool::new(false));
    let sender = {
        let done = done.clone();
        std::thread::spawn(move || {
            let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
            for i in 0..DATAGRAMS {
                let _ = socket.send_to(&frames[i % frames.len()], &address);
            }
            done.store(true, Ordering::Relaxed);
        })
    };
    let (mut updates, mut most_in_one_frame, mut live_peak) = (0u64, 0u64, 0i64);
    let mut last_events = 0;
    let started = Instant::now();
    while !done.load(Ordering::Relaxed) && started.elapsed() < Duration::from_secs(60) {
        app.update();
        updates += 1;
        let events = app.world().resource::<TrackingStatus>().sources[0].events;
        most_in_one_frame = most_in_one_frame.max(events - last_events);
        last_events = events;
        live_peak = live_peak.max(LIVE.load(Ordering::Relaxed));
    }
    sender.join().unwrap();
    for _ in 0..20 {
        app.update();
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = app.world().resource::<TrackingStatus>();
    let source = &status.sources[0];
    let growth = live_peak - live_before;
    println!(
        "{DATAGRAMS} datagrams sent: {} taken, {} dropped by the bounded queue (the rest by the \
         kernel's socket buffer); {updates} updates meanwhile, at most {most_in_one_frame} \
         events in one; live heap grew by at most {} KiB",
        source.events,
        source.dropped,
        growth / 1024
    );
    assert!(source.events > 0 && source.events < DATAGRAMS as u64);
    assert!(
        source.dropped > 0,
        "the flood must overflow the bounded queue"
    );
    assert!(updates > 1, "frames kept running during the flood");
    assert!(
        growth < 4 * 1024 * 1024,
        "the live heap grew by {growth} bytes during the flood"
    );
    let poses = app.world().resource::<FusedLimbPoses>();
    let arm = poses
        .player()
        .and_then(|b| b.arm(LimbSide::Left))
        .expect("still tracking");
    assert!(arm.wrist.position.is_finite());
}
