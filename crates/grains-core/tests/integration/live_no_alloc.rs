//! `LiveDetector::push` allocates nothing after warm-up, refits included (they run on the
//! worker thread). A counting allocator records the allocations of the pushing thread only.
#![allow(unsafe_code)] // a GlobalAlloc is an unsafe trait

use grains_core::detector::DetectorConfig;
use grains_core::kernel::Hyper;
use grains_core::live::LiveDetector;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static TRACKED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if TRACKED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count();
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn force(i: usize) -> (f64, f64) {
    let phase = 2.0 * PI * i as f64 / 80.0;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    let mag = 2.0 + 0.5 * phase.sin() + 0.2 * (2.0 * phase).cos() + 0.05 * noise;
    (mag * phase.cos(), mag * phase.sin())
}

#[test]
fn push_allocates_nothing_after_warm_up() {
    let mut cfg = DetectorConfig::new(1e9, Hyper::new(0.3, 1.0, 80.0, 0.01).unwrap()).unwrap();
    (cfg.window, cfg.horizon, cfg.stride) = (400, 200, 50);
    let mut live = LiveDetector::new(cfg).unwrap();
    let push = |live: &mut LiveDetector, i: usize| {
        let (fx, fy) = force(i);
        live.push(i as f64 / 62.5, fx, fy).unwrap()
    };
    for i in 0..450 {
        push(&mut live, i);
    }
    TRACKED.with(|t| t.set(true));
    let mut scored = 0;
    for i in 450..2000 {
        // Paced so that refits arrive and are swapped in on this thread's pushes: after each
        // scheduled refit (every 50 samples) the worker is given the time it takes, however
        // slow the machine (a fixed 2 ms pause was too short on a loaded 2-core machine: only
        // 930 of 1550 samples were scored in one run of three).
        let d = push(&mut live, i);
        scored += usize::from(d.z.is_finite());
        if i % 50 == 1 {
            assert!(live.wait_idle(Duration::from_secs(30)), "a refit took over 30 s");
        }
    }
    TRACKED.with(|t| t.set(false));
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0, "push allocated");
    assert!(scored > 1000, "only {scored} samples were scored: the models did not arrive");
}
