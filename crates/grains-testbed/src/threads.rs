//! The threads a bed steps on: Rapier's parallel pipeline (rayon), on one pool per process.
//!
//! The physics does not depend on the number: settling, burial and a probe run are bit for
//! bit the same on one thread and on several (`tests/golden.rs` checks both), so the number is
//! a speed setting, not a bed setting. Measured on 2 cores, one run each: the first 100 samples
//! at MV 0.2 in the validation's 16 x 12 cm sand bed (`examples/probe_speed.rs`) 701 ms a
//! sample on one thread, 624 ms on two (the engine built without the feature: 1135 ms); 625
//! samples in the default sand bed (`benchmarks/testbed_speed.py`) 1332 and 926 ms, for 16 %
//! more CPU time.
//!
//! The default is every core the process may use. Where several processes step beds at once
//! (a calibration's or a study's workers, a test run on several workers), each should use its
//! share: [`set_threads`].

use std::sync::atomic::{AtomicUsize, Ordering};
#[cfg(feature = "parallel")]
use std::sync::{Arc, Mutex};

use crate::TestbedError;

/// The most threads [`set_threads`] accepts.
pub const MAX_THREADS: usize = 256;

/// The number asked for; 0 until [`set_threads`] is called (then the default applies).
static WANTED: AtomicUsize = AtomicUsize::new(0);

/// The pool in use: (threads, the process that built it, the pool).
#[cfg(feature = "parallel")]
static POOL: Mutex<Option<(usize, u32, Arc<rayon::ThreadPool>)>> = Mutex::new(None);

/// Held while a world steps: see [`step_lock`].
#[cfg(feature = "parallel")]
static STEP: Mutex<()> = Mutex::new(());

/// The lock a world holds while it steps, so that the worlds of a process step on the pool one
/// at a time. Rapier 0.36.1's step waits, on a pool worker, for a tree-optimization task it
/// spawned on the same pool; two worlds stepping at once on a two-thread pool can each hold a
/// worker in that wait, with both tasks queued behind them, and wait for ever (seen in the
/// test bed's own tests, two worlds on two threads). They would share the pool's threads
/// anyway, so taking turns costs little. Upstream (dimforge/rapier#1008, open) reports the
/// same wait hanging a single world now and then; the lock does not cover that case.
#[cfg(feature = "parallel")]
pub(crate) fn step_lock() -> std::sync::MutexGuard<'static, ()> {
    STEP.lock().unwrap_or_else(|e| e.into_inner())
}

/// Every core this process may use (its affinity mask), at least 1.
fn default_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).min(MAX_THREADS)
}

/// Sets the number of threads every bed of this process steps on from now on (1 to
/// [`MAX_THREADS`]). Worlds already built keep their pool until they are dropped. A build
/// without the `parallel` feature accepts the number and steps on one thread.
pub fn set_threads(n: usize) -> Result<(), TestbedError> {
    if n == 0 || n > MAX_THREADS {
        return Err(TestbedError::InvalidOption { what: format!("threads must be 1 to {MAX_THREADS}, got {n}") });
    }
    WANTED.store(n, Ordering::Relaxed);
    Ok(())
}

/// The number of threads the next bed steps on (1 in a build without the `parallel` feature).
pub fn threads() -> usize {
    if !cfg!(feature = "parallel") {
        return 1;
    }
    match WANTED.load(Ordering::Relaxed) {
        0 => default_threads(),
        n => n,
    }
}

/// The pool of [`threads`] threads, built on first use and again when the number changes, or
/// in a child of a fork (the parent's pool threads do not exist there: its pool would never
/// run a job). None if the pool cannot be built (then Rapier uses rayon's global pool).
#[cfg(feature = "parallel")]
pub(crate) fn pool() -> Option<Arc<rayon::ThreadPool>> {
    let n = threads();
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((k, owner, p)) = slot.as_ref() {
        if *k == n && *owner == pid {
            return Some(p.clone());
        }
    }
    if let Some((_, owner, old)) = slot.take() {
        if owner != pid {
            // Dropping it would wait for threads that were not forked: leak it instead.
            std::mem::forget(old);
        }
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new().num_threads(n).thread_name(|i| format!("grains-bed-{i}")).build().ok()?,
    );
    *slot = Some((n, pid, p.clone()));
    Some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_number_is_checked_and_kept() {
        assert!(set_threads(0).is_err());
        assert!(set_threads(MAX_THREADS + 1).is_err());
        assert!(threads() >= 1);
    }
}
