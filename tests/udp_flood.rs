//! A UDP flood on loopback: far more valid skeleton datagrams than the source's bounded channel
//! holds. Memory stays bounded (a counting allocator watches the live heap), each frame takes at
//! most one channel's worth of events, and what did not fit is counted as dropped.
//!
//! What the test asserts does not depend on how the threads are scheduled. The first flood is
//! sent while the app does not update (the consumer is stopped), and the test waits until the
//! device thread has taken everything the socket delivered before it lets the app run: then
//! exactly one channel's worth is handed over and the rest was dropped and counted, on a busy
//! machine as on a quiet one. (The test that this replaces let the app update during the flood,
//! and on a quiet machine it sometimes drained the channel fast enough that nothing was dropped.)
//! The second flood runs while the app updates, and only what holds however the threads
//! interleave is asserted of it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_limbfuse::prelude::*;
use bevy_limbfuse::source::{SourceId, Sources, udp_skeletons};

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

/// The channel capacity of `udp_skeletons`.
const CAPACITY: u64 = 1024;
/// Datagrams of the flood sent while the app is stopped.
const STOPPED_FLOOD: usize = 20_000;
/// Sent back to back, then the test waits for the device thread to take them: few enough that
/// the socket's receive buffer (about 200 KiB by default on Linux) holds a whole burst.
const BURST: usize = 64;
/// Datagrams of the flood sent while the app updates.
const RUNNING_FLOOD: usize = 100_000;

/// What the test sends to a source's socket, and how it knows the source has caught up.
struct Sender {
    socket: UdpSocket,
    address: String,
}

impl Sender {
    /// Waits until the device thread has handled every datagram sent so far: a malformed datagram
    /// sent after them is counted once the thread has reached it, and a socket delivers in order.
    /// It is sent again now and then, in case the socket had no room for it.
    fn wait_until_taken(&self, app: &App, id: SourceId) {
        let malformed = || {
            app.world()
                .resource::<Sources>()
                .get(id)
                .map(|s| s.malformed())
                .expect("the source is still there")
        };
        let before = malformed();
        let deadline = Instant::now() + Duration::from_secs(60);
        while malformed() == before {
            let _ = self.socket.send_to(b"sentinel", &self.address);
            let resend = Instant::now() + Duration::from_millis(250);
            while malformed() == before && Instant::now() < resend {
                std::thread::sleep(Duration::from_micros(200));
            }
            assert!(
                Instant::now() < deadline,
                "the device thread never caught up"
            );
        }
    }
}

fn events(app: &App) -> u64 {
    app.world().resource::<TrackingStatus>().sources[0].events
}

#[test]
fn a_flood_is_bounded_and_counted() {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        LimbFusePlugins::default().with_source(udp_skeletons("127.0.0.1:0").unwrap()),
    ));
    app.update();
    let (id, address) = {
        let source = &app.world().resource::<TrackingStatus>().sources[0];
        (
            source.id,
            source.name.trim_start_matches("udp ").to_string(),
        )
    };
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
    let sender = Sender {
        socket: UdpSocket::bind("127.0.0.1:0").unwrap(),
        address: address.clone(),
    };
    // Warm up: let the app reach its steady allocations before measuring.
    for _ in 0..20 {
        app.update();
    }
    let live_before = LIVE.load(Ordering::Relaxed);
    let mut live_peak = live_before;

    // 1. The consumer stopped: the flood fills the channel and the rest is dropped.
    for burst in 0..STOPPED_FLOOD / BURST {
        for i in burst * BURST..(burst + 1) * BURST {
            let _ = sender.socket.send_to(&frames[i % frames.len()], &address);
        }
        sender.wait_until_taken(&app, id);
        live_peak = live_peak.max(LIVE.load(Ordering::Relaxed));
    }
    let sent = (STOPPED_FLOOD / BURST * BURST) as u64;
    let before = events(&app);
    app.update();
    let taken = events(&app) - before;
    let dropped = app.world().resource::<TrackingStatus>().sources[0].dropped;
    live_peak = live_peak.max(LIVE.load(Ordering::Relaxed));
    println!(
        "consumer stopped: {sent} datagrams sent in bursts of {BURST}, {taken} taken in one \
         frame, {dropped} dropped and counted by the bounded queue, {} lost at the socket",
        sent - taken - dropped
    );
    assert_eq!(taken, CAPACITY, "one frame takes exactly a full channel");
    assert!(
        dropped >= sent / 2 && taken + dropped <= sent,
        "what did not fit was dropped and counted: {dropped}"
    );
    app.update();
    assert_eq!(
        events(&app) - before,
        taken,
        "nothing was left behind in the socket"
    );

    // 2. The app running during a flood sent as fast as the socket takes it: however the threads
    // interleave, no frame takes more than a channel's worth and nothing grows without bound.
    let done = Arc::new(AtomicBool::new(false));
    let flood = {
        let (done, frames, address) = (done.clone(), frames.clone(), address.clone());
        std::thread::spawn(move || {
            let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
            for i in 0..RUNNING_FLOOD {
                let _ = socket.send_to(&frames[i % frames.len()], &address);
            }
            done.store(true, Ordering::Relaxed);
        })
    };
    let (mut updates, mut most_in_one_frame) = (0u64, 0u64);
    let mut last = events(&app);
    let deadline = Instant::now() + Duration::from_secs(120);
    while !done.load(Ordering::Relaxed) {
        assert!(Instant::now() < deadline, "the flood did not end");
        app.update();
        updates += 1;
        let now = events(&app);
        most_in_one_frame = most_in_one_frame.max(now - last);
        last = now;
        live_peak = live_peak.max(LIVE.load(Ordering::Relaxed));
    }
    flood.join().unwrap();
    sender.wait_until_taken(&app, id);
    app.update();
    let now = events(&app);
    most_in_one_frame = most_in_one_frame.max(now - last);
    live_peak = live_peak.max(LIVE.load(Ordering::Relaxed));
    let source = app.world().resource::<TrackingStatus>().sources[0].clone();
    let growth = live_peak - live_before;
    println!(
        "app running: {RUNNING_FLOOD} datagrams sent, {} taken, {} dropped by the bounded queue \
         (the rest by the socket); {updates} updates meanwhile, at most {most_in_one_frame} \
         events in one; live heap grew by at most {} KiB over both floods",
        now - before - taken,
        source.dropped - dropped,
        growth / 1024
    );
    assert!(most_in_one_frame <= CAPACITY, "{most_in_one_frame}");
    assert!(now - before - taken + source.dropped - dropped <= RUNNING_FLOOD as u64);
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
