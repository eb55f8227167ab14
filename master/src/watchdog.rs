//! The step time limit: a thread that watches the master's [`Activity`] while a run steps,
//! and calls a [`HangHandler`] when no `fmi2DoStep` has returned for longer than the limit.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::activity::Activity;

/// Details of a step that did not return within the time limit.
#[derive(Debug, Clone)]
pub struct HangReport {
    pub unit: String,
    pub time: f64,
    pub limit: Duration,
    /// The FMI function that was called last (`fmi2DoStep` unless the exchange hangs).
    pub function: &'static str,
}

/// What to do about a hang. Called from the watchdog thread: the stuck foreign call cannot be
/// interrupted, so a handler typically reports and ends the process.
pub type HangHandler = Arc<dyn Fn(&HangReport) + Send + Sync>;

/// The default handler: reports the unit, function and time on stderr and exits with status
/// 124. Result files already written are complete (they are written atomically).
pub fn exit_on_hang() -> HangHandler {
    Arc::new(|r: &HangReport| {
        eprintln!(
            "error: {}: {} from t = {} has not returned after {:?}, the step time limit; stopping",
            r.unit, r.function, r.time, r.limit
        );
        std::process::exit(124);
    })
}

/// A watch over one run: set up before the stepping loop, told when it is over.
pub(crate) struct Watchdog {
    limit: Option<Duration>,
    /// `(name, whether it is an FMI 3.0 FMU)` by unit index.
    units: Vec<(String, bool)>,
    handler: HangHandler,
    /// Set when the run is over, so the watching thread stops.
    finished: (Mutex<bool>, Condvar),
}

impl Watchdog {
    /// A watch with `limit` (none: nothing is watched) over units named `units` (in the order
    /// the activity indexes them).
    pub(crate) fn new(limit: Option<Duration>, units: Vec<(String, bool)>, handler: HangHandler) -> Self {
        Watchdog { limit, units, handler, finished: (Mutex::new(false), Condvar::new()) }
    }

    /// Runs `body` while a thread watches `act` (when there is a limit), and stops the watch
    /// when `body` returns.
    pub(crate) fn guard<R>(&self, act: &Activity, body: impl FnOnce() -> R) -> R {
        std::thread::scope(|scope| {
            let watcher = self.limit.map(|limit| scope.spawn(move || self.watch(act, limit)));
            let result = body();
            *self.finished.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            self.finished.1.notify_all();
            if let Some(w) = watcher {
                let _ = w.join();
            }
            result
        })
    }

    /// Wakes four times per limit; reports once when the step count has not moved for longer
    /// than the limit.
    fn watch(&self, act: &Activity, limit: Duration) {
        let tick = (limit / 4).max(Duration::from_millis(1));
        let mut seen = act.steps.load(Ordering::Acquire);
        let mut since = Instant::now();
        let (lock, cv) = &self.finished;
        let mut done = lock.lock().unwrap_or_else(|p| p.into_inner());
        while !*done {
            done = cv.wait_timeout(done, tick).unwrap_or_else(|p| p.into_inner()).0;
            if *done {
                return;
            }
            let now = act.steps.load(Ordering::Acquire);
            if now != seen {
                seen = now;
                since = Instant::now();
            } else if since.elapsed() > limit {
                let (unit, call, time) = act.snapshot();
                let (unit, fmi3) = self.units.get(unit).cloned().unwrap_or_default();
                (self.handler)(&HangReport { unit, time, limit, function: call.function_in(fmi3) });
                return;
            }
        }
    }
}
