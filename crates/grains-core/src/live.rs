//! The live detector: the real-time loop of the robot, where refits never block `push`.
//!
//! [`LiveDetector`] scores samples exactly as [`ProximityDetector`] does (the same validation,
//! force limit, preprocessing, z-score and alarms) on the same refit schedule, but a refit runs
//! on a worker thread:
//!
//! * `push` writes the sample into a ring shared with the worker (lock-free atomics), and when a
//!   refit is due it posts the sample count — O(1), no allocation, no waiting, no system call.
//!   The worker looks for a request every [`POLL`] (waking it from `push` would be a system
//!   call, and the woken worker may take the pushing thread's core right inside `push`). A refit
//!   requested while the worker is busy replaces the pending one (the worker always fits the
//!   newest window).
//! * The worker copies the window out of the ring and refits it with the synchronous
//!   detector's refitter ([`crate::refit`]: warm-started tuned refits, or the sliding window at
//!   fixed hyperparameters), predicts the horizon into its own buffer, and swaps that buffer into
//!   a mutex-guarded slot
//!   (a double buffer). `push` takes the slot with `try_lock` — it never waits for the worker —
//!   and swaps the new predictions in.
//! * A sample no prediction covers is a fault: `push` stops with [`AlarmReason::ModelFault`]
//!   (fail-safe), never a guess. A refit requested at sample n predicts samples n..n+M*−1 while
//!   the current model covers up to its own horizon, so the live mode needs `stride < horizon`:
//!   the horizon − stride samples between them are the time a refit has to arrive. Before the
//!   first model arrives the detector is warming up, for at most one horizon after the first
//!   window; if the first model has not arrived by then, that is a fault as well.
//!
//! The worker runs [`DEFAULT_WORKER_NICE`] nice levels below the thread that starts it (the
//! one calling `new`, `reset` or `set_worker_nice`; Linux, where the nice value is per thread),
//! under the normal time-sharing policy even when that thread has a real-time one: a refit is
//! seconds of arithmetic, and it should not take a busy core's time from the loop thread. The
//! intent is the usual one for a control loop; `benchmarks/loop_under_load.py` counts the
//! loop's fail-safe stops both ways and, on the development machine, finds no significant
//! difference. Below the loop it still runs at once on an idle core.
//!
//! Which model scores which sample depends on how fast the worker is, so the live mode is not
//! deterministic; [`ProximityDetector`] (refits inside `push`, in order) is, and is what
//! offline replays use. With [`LiveDetector::wait_idle`] after every push the two agree bit for
//! bit (tested).

use crate::detector::{AlarmReason, Decision, DetectorConfig, Front, ProximityDetector};
use crate::error::{GrainsError, Result};
use crate::filter::ForcePipeline;
use crate::refit::{FitInfo, Horizon, Refitter, Schedule};
use std::sync::atomic::{fence, AtomicBool, AtomicI32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How often an idle worker looks for a refit request.
pub const POLL: Duration = Duration::from_millis(1);

/// How many nice levels below the thread that starts it the refit worker runs by default
/// (Linux).
pub const DEFAULT_WORKER_NICE: i32 = 10;

/// What `push` and the worker share.
#[derive(Debug)]
struct Shared {
    /// The modelled force samples, sample k at k % len (f64 bits); len = window + horizon.
    ring: Vec<AtomicU64>,
    /// Samples whose slot may already have been written (bumped before the write).
    claimed: AtomicUsize,
    /// The newest refit requested: the sample count n (the window is samples n−M..n−1); 0: none.
    request: AtomicUsize,
    /// The newest request the worker has finished (published).
    completed: AtomicUsize,
    /// A published outcome waits in `slot`.
    ready: AtomicBool,
    /// One published refit: its predictions, or why it failed.
    slot: Mutex<Horizon>,
    stop: AtomicBool,
    /// The worker's nice value once it has lowered its priority; `i32::MIN` until then, or
    /// where it could not (not Linux).
    nice: AtomicI32,
}

/// The GRAINS detector for the robot loop: refits on a worker thread, `push` never waits.
#[derive(Debug)]
pub struct LiveDetector {
    cfg: DetectorConfig,
    front: Front,
    shared: Arc<Shared>,
    /// Held, never joined: see `Drop`.
    worker: Option<JoinHandle<()>>,
    thread: Thread,
    schedule: Schedule,
    current: Horizon,
    spare: Horizon,
    has_model: bool,
    modeled: usize,
    /// A refit whose window ended before this sample failed: request a new one after it.
    retry_after: Option<usize>,
    refits: usize,
    last_fit: Option<FitInfo>,
    last_refit_error: Option<GrainsError>,
    worker_nice: i32,
}

fn check_worker_nice(nice: i32) -> Result<()> {
    if (0..=19).contains(&nice) {
        Ok(())
    } else {
        Err(GrainsError::InvalidArgument {
            name: "worker_nice",
            reason: format!("must be 0..=19 nice levels below the loop, got {nice}"),
        })
    }
}

impl LiveDetector {
    /// A live detector with the given settings; starts its worker thread
    /// ([`DEFAULT_WORKER_NICE`] nice levels below the calling thread).
    pub fn new(cfg: DetectorConfig) -> Result<Self> {
        Self::with_worker_nice(cfg, DEFAULT_WORKER_NICE)
    }

    /// [`LiveDetector::new`] with its worker `nice` levels below the calling thread (as
    /// [`LiveDetector::set_worker_nice`], but the worker is started once, at that level).
    pub fn with_worker_nice(cfg: DetectorConfig, nice: i32) -> Result<Self> {
        check_worker_nice(nice)?;
        cfg.validate()?;
        if cfg.stride >= cfg.horizon {
            return Err(GrainsError::InvalidArgument {
                name: "stride",
                reason: format!(
                    "the live mode needs stride < horizon, got stride {} and horizon {}: a refit needs time to \
                     arrive before the current prediction runs out (horizon - stride samples); use e.g. \
                     stride = horizon / 2",
                    cfg.stride, cfg.horizon
                ),
            });
        }
        let (shared, worker) = spawn(&cfg, nice)?;
        Ok(Self {
            front: Front::new(&cfg)?,
            thread: worker.thread().clone(),
            worker: Some(worker),
            shared,
            schedule: Schedule::new(cfg.window, cfg.stride),
            current: Horizon::new(cfg.horizon),
            spare: Horizon::new(cfg.horizon),
            has_model: false,
            modeled: 0,
            retry_after: None,
            refits: 0,
            last_fit: None,
            last_refit_error: None,
            worker_nice: nice,
            cfg,
        })
    }

    /// Runs the refit worker `nice` levels below the thread calling this (0..=19; 0: the
    /// same priority). It starts a fresh worker, so it is refused once a sample has been
    /// pushed. Where thread priorities are not per thread (not Linux) it changes nothing.
    pub fn set_worker_nice(&mut self, nice: i32) -> Result<()> {
        check_worker_nice(nice)?;
        if self.samples_seen() > 0 {
            return Err(GrainsError::InvalidArgument {
                name: "worker_nice",
                reason: "set it before the first sample: it starts a fresh worker".into(),
            });
        }
        self.worker_nice = nice;
        self.reset()
    }
    /// How many nice levels below the thread that started it the refit worker runs.
    pub fn worker_nice(&self) -> i32 {
        self.worker_nice
    }
    /// The worker's nice value once it has set it (Linux), else None.
    pub fn worker_nice_value(&self) -> Option<i32> {
        Some(self.shared.nice.load(Ordering::Acquire)).filter(|&v| v != i32::MIN)
    }

    /// A live detector with the settings and the preprocessing of `det` (none of its stream
    /// state: the preprocessing starts afresh).
    pub fn from_detector(det: &ProximityDetector) -> Result<Self> {
        Self::from_detector_with_worker_nice(det, DEFAULT_WORKER_NICE)
    }

    /// [`LiveDetector::from_detector`] with its worker `nice` levels below the calling thread.
    pub fn from_detector_with_worker_nice(det: &ProximityDetector, nice: i32) -> Result<Self> {
        let mut live = Self::with_worker_nice(*det.config(), nice)?;
        if let Some(p) = det.preprocess() {
            let mut p = p.clone();
            crate::filter::Stage::reset(&mut p);
            live.front.pre = Some(p);
        }
        Ok(live)
    }

    /// The same detector with a preprocessing stage (as [`ProximityDetector::with_preprocess`]).
    ///
    /// [`ProximityDetector::with_preprocess`]: crate::detector::ProximityDetector::with_preprocess
    pub fn with_preprocess(mut self, pre: ForcePipeline) -> Self {
        self.front.pre = Some(pre);
        self
    }

    /// The settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }
    /// Samples accepted so far.
    pub fn samples_seen(&self) -> usize {
        self.front.check.index
    }
    /// The latched alarm, if any.
    pub fn alarm(&self) -> Option<(usize, AlarmReason)> {
        self.front.alarm
    }
    /// Models received from the worker since the last reset.
    pub fn refits(&self) -> usize {
        self.refits
    }
    /// What the last model received found.
    pub fn last_fit(&self) -> Option<FitInfo> {
        self.last_fit
    }
    /// Why the last failed refit failed (kept until reset).
    pub fn last_refit_error(&self) -> Option<&GrainsError> {
        self.last_refit_error.as_ref()
    }
    /// Whether a model has arrived since the last reset.
    pub fn has_model(&self) -> bool {
        self.has_model
    }

    /// Blocks until the worker has published every refit requested so far (or `timeout`
    /// passes; returns whether it finished). For tests and paced replays, never the robot loop.
    pub fn wait_idle(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            let requested = self.shared.request.load(Ordering::Acquire);
            if requested == 0 || self.shared.completed.load(Ordering::Acquire) == requested {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            thread::sleep(Duration::from_micros(50));
        }
    }

    /// Forgets every sample, model and alarm (the settings stay). The worker is replaced by a
    /// fresh one (a refit still running finishes and is discarded), so this allocates: call it
    /// between runs, not inside the loop.
    pub fn reset(&mut self) -> Result<()> {
        let (shared, worker) = spawn(&self.cfg, self.worker_nice)?;
        stop(&self.shared, &self.thread);
        // The old worker exits after its current refit; nothing reads its results any more.
        drop(self.worker.take());
        self.thread = worker.thread().clone();
        self.worker = Some(worker);
        self.shared = shared;
        self.front.reset();
        self.has_model = false;
        self.modeled = 0;
        self.retry_after = None;
        self.refits = 0;
        self.last_fit = None;
        self.last_refit_error = None;
        Ok(())
    }

    /// Takes a published outcome if there is one (never waits); returns whether it was a failure.
    fn poll(&mut self) -> bool {
        if !self.shared.ready.load(Ordering::Acquire) {
            return false;
        }
        let Ok(mut slot) = self.shared.slot.try_lock() else { return false };
        std::mem::swap(&mut *slot, &mut self.spare);
        self.shared.ready.store(false, Ordering::Release);
        drop(slot);
        match self.spare.error.take() {
            Some(e) => {
                self.last_refit_error = Some(e);
                self.retry_after = Some(self.spare.first);
                true
            }
            None => {
                std::mem::swap(&mut self.current, &mut self.spare);
                self.has_model = true;
                self.refits += 1;
                self.last_fit = self.current.info;
                false
            }
        }
    }

    fn request(&self, n: usize) {
        self.shared.request.store(n, Ordering::Release);
    }

    /// Scores one sample, as [`ProximityDetector::push`], without ever waiting for a refit.
    /// A rejected sample is a typed error and changes nothing. A failed refit is reported in the
    /// decision when its outcome arrives and retried on the newest window.
    ///
    /// [`ProximityDetector::push`]: crate::detector::ProximityDetector::push
    pub fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision> {
        let (index, raw) = self.front.validate(t_s, fx, fy)?;
        let k = self.modeled;
        let refit_failed = self.poll();
        if refit_failed {
            self.front.latch_refused_window(index, self.last_refit_error.as_ref());
        }
        if self.retry_after.is_some_and(|n| k > n) {
            self.retry_after = None;
            self.request(k);
        }
        let Some(force) = self.front.admit(t_s, fx, fy, index, raw)? else {
            return Ok(self.front.still(index, raw, refit_failed));
        };
        let prediction = if self.has_model { self.current.at(k) } else { None };
        // The first model may take up to one horizon to arrive; after that, and once any model
        // has arrived, every sample must be covered.
        let w = self.cfg.window;
        let must_cover = k >= w && (self.has_model || k >= w + self.cfg.horizon);
        let d = self.front.decide(t_s, index, force, prediction, must_cover, refit_failed);
        // Seqlock-style write: claim the slot, then write it (the worker checks the claim count
        // after copying a window, so it never uses a torn one).
        let ring = &self.shared.ring;
        self.shared.claimed.store(k + 1, Ordering::Relaxed);
        fence(Ordering::Release);
        ring[k % ring.len()].store(force.to_bits(), Ordering::Relaxed);
        self.modeled += 1;
        let n = self.modeled;
        if self.schedule.is_due(n) {
            self.request(n);
        }
        Ok(d)
    }
}

impl Drop for LiveDetector {
    /// Tells the worker to stop and does not wait for it: a refit still running finishes on its
    /// own (dropping never blocks, even behind a slow refit), then the thread exits.
    fn drop(&mut self) {
        stop(&self.shared, &self.thread);
        drop(self.worker.take());
    }
}

fn stop(shared: &Shared, thread: &Thread) {
    shared.stop.store(true, Ordering::Release);
    thread.unpark();
}

fn spawn(cfg: &DetectorConfig, nice: i32) -> Result<(Arc<Shared>, JoinHandle<()>)> {
    let creator = own_nice();
    let shared = Arc::new(Shared {
        ring: (0..cfg.window + cfg.horizon).map(|_| AtomicU64::new(0)).collect(),
        claimed: AtomicUsize::new(0),
        request: AtomicUsize::new(0),
        completed: AtomicUsize::new(0),
        ready: AtomicBool::new(false),
        slot: Mutex::new(Horizon::new(cfg.horizon)),
        stop: AtomicBool::new(false),
        nice: AtomicI32::new(i32::MIN),
    });
    let (s, c) = (Arc::clone(&shared), *cfg);
    let worker = thread::Builder::new()
        .name("grains-refit".into())
        .spawn(move || {
            leave_real_time_policy();
            if let Some(v) = creator.and_then(|base| set_own_nice((base + nice).min(19))) {
                s.nice.store(v, Ordering::Release);
            }
            work(&s, &c)
        })
        .map_err(|e| GrainsError::Worker { reason: e.to_string() })?;
    Ok((shared, worker))
}

/// The calling thread's nice value (Linux: per thread), or None elsewhere.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn own_nice() -> Option<i32> {
    // SAFETY: an integer-only system call; `who = 0` is the calling thread on Linux. -1 is
    // both a nice value and the error return, but for the calling thread it cannot fail.
    Some(unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
}

#[cfg(not(target_os = "linux"))]
fn own_nice() -> Option<i32> {
    None
}

/// Sets the calling thread's nice value (raising it needs no privilege); returns it as set.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn set_own_nice(value: i32) -> Option<i32> {
    // SAFETY: integer-only system calls on the calling thread.
    let ok = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, value) } == 0;
    if ok {
        own_nice()
    } else {
        None
    }
}

#[cfg(not(target_os = "linux"))]
fn set_own_nice(_value: i32) -> Option<i32> {
    None
}

/// A thread inherits its creator's scheduling policy: under a real-time one (a loop thread run
/// with SCHED_FIFO or SCHED_RR) the nice value counts for nothing and the worker would share
/// the loop's real-time priority. The worker moves itself to the normal policy (leaving a
/// real-time policy needs no privilege).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn leave_real_time_policy() {
    // SAFETY: `sched_getscheduler`/`sched_setscheduler` on the calling thread (pid 0), the
    // latter reading a local, initialised `sched_param`.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        if policy == libc::SCHED_FIFO || policy == libc::SCHED_RR {
            let param = libc::sched_param { sched_priority: 0 };
            libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn leave_real_time_policy() {}

/// The worker: fit the newest requested window, publish, sleep until the next request.
fn work(shared: &Shared, cfg: &DetectorConfig) {
    let m = cfg.window;
    let cap = shared.ring.len();
    let mut refitter =
        Refitter::new(m, cfg.horizon, cfg.stride, cfg.optimize, cfg.refit_gp(), cfg.unstable_window_mads);
    let mut train_y = vec![0.0; m];
    let mut scratch = Horizon::new(cfg.horizon);
    let mut taken = 0;
    loop {
        if shared.stop.load(Ordering::Acquire) {
            return;
        }
        let n = shared.request.load(Ordering::Acquire);
        if n == 0 || n == taken {
            thread::park_timeout(POLL);
            continue;
        }
        taken = n;
        for (j, y) in train_y.iter_mut().enumerate() {
            *y = f64::from_bits(shared.ring[(n - m + j) % cap].load(Ordering::Relaxed));
        }
        fence(Ordering::Acquire);
        let claimed = shared.claimed.load(Ordering::Relaxed);
        scratch.first = n;
        scratch.info = None;
        scratch.error = None;
        let fitted = if claimed > n - m + cap {
            Err(GrainsError::RefitTooLate { at_sample: n })
        } else {
            refitter.refit(n, &train_y, &mut scratch)
        };
        match fitted {
            Ok(info) => scratch.info = Some(info),
            Err(e) => scratch.error = Some(e),
        }
        // A poisoned slot only means a panic elsewhere while it was held; the data is plain.
        let mut slot = shared.slot.lock().unwrap_or_else(PoisonError::into_inner);
        std::mem::swap(&mut *slot, &mut scratch);
        shared.ready.store(true, Ordering::Release);
        drop(slot);
        shared.completed.store(n, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::{Detector, State};
    use crate::kernel::Hyper;

    fn cfg(optimize: bool) -> DetectorConfig {
        let mut c = DetectorConfig::new(4.0, Hyper::new(0.3, 1.0, 80.0, 0.01).unwrap()).unwrap();
        (c.window, c.horizon, c.stride, c.optimize) = (400, 200, 100, optimize);
        c
    }

    fn stream(n: usize, ramp_at: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        crate::detector::tests::stream(n, 80.0, ramp_at, 0.02, 7)
    }

    #[test]
    fn waiting_after_every_push_equals_the_synchronous_detector() {
        let (t, fx, fy) = stream(1400, 1100);
        let reference = ProximityDetector::new(cfg(true)).unwrap().run(&t, &fx, &fy).unwrap();
        let mut live = LiveDetector::from_detector(&ProximityDetector::new(cfg(true)).unwrap()).unwrap();
        for i in 0..t.len() {
            let d = live.push(t[i], fx[i], fy[i]).unwrap();
            assert!(live.wait_idle(Duration::from_secs(30)));
            assert_eq!(d.z.to_bits(), reference.z[i].to_bits(), "sample {i}");
            assert_eq!(d.std.to_bits(), reference.std[i].to_bits(), "sample {i}");
        }
        assert_eq!(live.alarm(), reference.stop);
        assert!(matches!(live.alarm(), Some((s, AlarmReason::ZScore)) if s >= 1100));
        // Fits after samples 400, 500, ..., 1400; the last one is taken in by the next push.
        assert_eq!(live.refits(), 10);
    }

    /// With fixed hyperparameters both detectors refit from the sliding window (the spectral
    /// engine) or the dense engine, and agree bit for bit as with optimisation on.
    #[test]
    fn waiting_after_every_push_equals_the_synchronous_detector_with_fixed_hyperparameters() {
        let (t, fx, fy) = stream(1400, 1100);
        for engine in [crate::gp::Engine::Auto, crate::gp::Engine::Dense] {
            let mut c = cfg(false);
            c.gp.engine = engine;
            let mut sync = ProximityDetector::new(c).unwrap();
            let reference = sync.run(&t, &fx, &fy).unwrap();
            assert_eq!(sync.uses_sliding_window(), engine == crate::gp::Engine::Auto);
            let mut live = LiveDetector::from_detector(&sync).unwrap();
            for i in 0..t.len() {
                let d = live.push(t[i], fx[i], fy[i]).unwrap();
                assert!(live.wait_idle(Duration::from_secs(30)));
                assert_eq!(d.z.to_bits(), reference.z[i].to_bits(), "{engine:?} sample {i}");
                assert_eq!(d.mean.to_bits(), reference.mean[i].to_bits(), "{engine:?} sample {i}");
                assert_eq!(d.std.to_bits(), reference.std[i].to_bits(), "{engine:?} sample {i}");
            }
            assert_eq!(live.alarm(), reference.stop);
            assert!(matches!(live.alarm(), Some((s, AlarmReason::ZScore)) if s >= 1100), "{engine:?}");
            assert_eq!(live.refits(), 10);
        }
    }

    #[test]
    fn a_model_that_does_not_arrive_in_time_is_a_fault_not_a_guess() {
        // A dense refit of 1500 points takes far longer than pushing 20 samples does.
        let mut c = cfg(false);
        (c.window, c.horizon, c.stride) = (1500, 20, 10);
        c.gp.engine = crate::gp::Engine::Dense;
        let (t, fx, fy) = stream(1600, usize::MAX);
        let mut live = LiveDetector::new(c).unwrap();
        let mut decisions = Vec::new();
        for i in 0..t.len() {
            decisions.push(live.push(t[i], fx[i], fy[i]).unwrap());
        }
        // Warming up through the first window and the first model's horizon, with no z at all;
        // then a fail-safe stop: no model, no guess.
        assert!(decisions[..1520].iter().all(|d| d.state == State::WarmingUp && d.z.is_nan()));
        assert_eq!(decisions[1520].alarm, Some((1520, AlarmReason::ModelFault)));
        assert!(decisions[1520..].iter().all(|d| d.state == State::Proximity && d.z.is_nan()));
        // The worker still delivers: after waiting, the model is there.
        assert!(live.wait_idle(Duration::from_secs(60)));
        live.push(t[1599] + 0.016, 1.0, 0.0).unwrap();
        assert!(live.has_model());
    }

    #[test]
    fn failed_refits_are_reported_and_fail_safe() {
        let mut c = cfg(false);
        (c.window, c.horizon, c.stride, c.threshold, c.force_limit_n) = (10, 5, 4, 1e300, None);
        let mut live = LiveDetector::new(c).unwrap();
        let mut decisions = Vec::new();
        for i in 0..40 {
            let f = if i == 12 { 1e160 } else { 1.0 + 0.1 * (i as f64).sin() };
            decisions.push(live.push(i as f64 / 62.5, f, 0.0).unwrap());
            assert!(live.wait_idle(Duration::from_secs(10)));
        }
        assert!(decisions.iter().any(|d| d.refit_failed));
        assert!(matches!(live.last_refit_error(), Some(GrainsError::NonFiniteObjective { .. })));
        let (at, reason) = live.alarm().expect("a fail-safe stop");
        assert_eq!(reason, AlarmReason::ModelFault);
        assert!((15..=22).contains(&at), "{at}");
        // Retries on the newest window succeed once sample 12 has left it.
        assert!(decisions[35].z.is_finite());
        live.reset().unwrap();
        assert!(live.alarm().is_none() && live.last_refit_error().is_none() && !live.has_model());
        assert_eq!(live.samples_seen(), 0);
    }

    #[test]
    fn a_gap_and_an_unstable_first_window_are_latched_faults() {
        let (t, fx, fy) = stream(700, usize::MAX);
        let mut live = LiveDetector::new(cfg(false)).unwrap();
        live.push(t[0], fx[0], fy[0]).unwrap();
        assert!(matches!(live.push(t[0] + 1.0, fx[1], fy[1]), Err(GrainsError::SampleGap { .. })));
        let d = live.push(t[0] + 1.016, fx[1], fy[1]).unwrap();
        assert_eq!((d.state, d.alarm), (State::Proximity, Some((1, AlarmReason::Gap))));
        let mut live = LiveDetector::new(cfg(false)).unwrap();
        let mut last = None;
        for i in 0..t.len() {
            let x = if i >= 300 { fx[i] + 50.0 } else { fx[i] };
            last = Some(live.push(t[i], x, fy[i]).unwrap());
            assert!(live.wait_idle(Duration::from_secs(10)));
        }
        assert!(matches!(live.alarm(), Some((400, AlarmReason::UnstableWindow))), "{:?}", live.alarm());
        assert!(last.unwrap().fault());
    }

    #[test]
    fn rejected_samples_change_nothing_and_bad_settings_are_errors() {
        let mut live = LiveDetector::new(cfg(false)).unwrap();
        live.push(0.0, 1.0, 0.0).unwrap();
        assert!(matches!(live.push(-1.0, 1.0, 0.0), Err(GrainsError::TimeNotIncreasing { .. })));
        assert!(matches!(live.push(0.016, f64::NAN, 0.0), Err(GrainsError::NonFinite { .. })));
        assert_eq!(live.samples_seen(), 1);
        assert_eq!(live.alarm(), Some((1, AlarmReason::BadSample)));
        let mut bad = cfg(false);
        bad.stride = 0;
        assert!(LiveDetector::new(bad).is_err());
        bad.stride = bad.horizon;
        assert!(matches!(LiveDetector::new(bad), Err(GrainsError::InvalidArgument { name: "stride", .. })));
        // A worker started at its own nice level, which is checked before any thread starts.
        assert_eq!(LiveDetector::with_worker_nice(cfg(false), 3).unwrap().worker_nice(), 3);
        for nice in [-1, 20] {
            let err = LiveDetector::with_worker_nice(cfg(false), nice).err();
            assert!(matches!(err, Some(GrainsError::InvalidArgument { name: "worker_nice", .. })), "{nice}");
        }
    }

    /// The worker's nice value, once it has set it.
    fn settled_nice(live: &LiveDetector) -> Option<i32> {
        let deadline = Instant::now() + Duration::from_secs(5);
        while live.worker_nice_value().is_none() && Instant::now() < deadline {
            thread::sleep(Duration::from_millis(1));
        }
        live.worker_nice_value()
    }

    #[test]
    fn the_worker_runs_below_the_loop_thread() {
        let mut live = LiveDetector::new(cfg(false)).unwrap();
        assert_eq!(live.worker_nice(), DEFAULT_WORKER_NICE);
        if let Some(base) = own_nice() {
            assert_eq!(settled_nice(&live), Some((base + DEFAULT_WORKER_NICE).min(19)));
            live.set_worker_nice(3).unwrap();
            assert_eq!(settled_nice(&live), Some((base + 3).min(19)));
            assert_eq!(own_nice(), Some(base), "the loop thread keeps its priority");
        } else {
            assert_eq!(settled_nice(&live), None);
        }
        for bad in [-1, 20] {
            assert!(matches!(live.set_worker_nice(bad), Err(GrainsError::InvalidArgument { name: "worker_nice", .. })));
        }
        assert_eq!(live.worker_nice(), 3, "a refused setting changes nothing");
        live.push(0.0, 1.0, 0.0).unwrap();
        assert!(matches!(live.set_worker_nice(5), Err(GrainsError::InvalidArgument { name: "worker_nice", .. })));
        assert_eq!((live.worker_nice(), live.samples_seen()), (3, 1), "the stream is kept");
    }

    /// The scheduling policy (field 41 of /proc/self/task/TID/stat) of every refit worker.
    #[cfg(target_os = "linux")]
    fn worker_policies() -> Vec<u32> {
        let mut out = Vec::new();
        for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
            let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
            if comm.trim() != "grains-refit" {
                continue;
            }
            let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else { continue };
            // Fields after the command name, which is in parentheses: field 3 is the first.
            let rest = &stat[stat.rfind(')').unwrap() + 2..];
            out.push(rest.split(' ').nth(41 - 3).unwrap().parse().unwrap());
        }
        out
    }

    #[test]
    #[cfg(target_os = "linux")]
    #[allow(unsafe_code)]
    fn a_worker_started_by_a_real_time_thread_runs_under_the_normal_policy() {
        let handle = thread::spawn(|| {
            // SAFETY: the calling thread's policy, from a local, initialised parameter.
            let param = libc::sched_param { sched_priority: 1 };
            if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
                return None; // not permitted here (no CAP_SYS_NICE): nothing to check
            }
            let live = LiveDetector::new(cfg(false)).unwrap();
            let nice = settled_nice(&live);
            let policies = worker_policies();
            drop(live);
            Some((nice, policies))
        });
        let Some((nice, policies)) = handle.join().unwrap() else {
            eprintln!("SCHED_FIFO not permitted: the real-time case is not checked");
            return;
        };
        assert!(nice.is_some(), "the worker set its nice value");
        assert!(!policies.is_empty());
        assert!(policies.iter().all(|&p| p == libc::SCHED_OTHER as u32), "{policies:?}");
    }
}
