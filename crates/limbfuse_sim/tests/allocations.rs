//! The fusion allocates nothing per sample once warmed up: counted with a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use limbfuse::LimbFuseConfig;
use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse_sim::{SimConfig, simulate};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn no_allocation_per_sample_after_warm_up() {
    let session = simulate(&SimConfig::default());
    for method in FusionMethod::ALL {
        let mut tracker = LimbTracker::new(method, &LimbFuseConfig::default(), &session.placements);
        let (warm, rest): (Vec<_>, Vec<_>) =
            session.events.iter().partition(|e| e.timestamp() < 10.0);
        for event in warm {
            tracker.process(event);
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for event in &rest {
            tracker.process(event);
        }
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            during,
            0,
            "{} allocated {during} times over {} samples",
            method.name(),
            rest.len()
        );
        assert!(tracker.is_calibrated());
    }
}
