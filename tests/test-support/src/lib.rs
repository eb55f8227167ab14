//! What the project's fuzz tests share.
//!
//! A fuzzer bounds the CPU time of a case when the case returns. A case that never returns (a
//! crafted input that makes the code under test compute for hours, or loop) would hang the
//! test until the CI's timeout, with nothing to say which input did it. [`StallWatch`] ends
//! the test process instead, naming the case, so the seed and the case index reproduce it.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The case in progress: what is fuzzed, the case's index, and when it started.
type RunningCase = (&'static str, usize, Instant);

/// A thread that ends the process with status 101 when one case has run for longer than its
/// limit of wall time: a call stuck in foreign code cannot be interrupted. It stops when the
/// watch is dropped.
pub struct StallWatch(Arc<Mutex<Option<RunningCase>>>);

impl StallWatch {
    /// Starts watching; `describe(what, case)` is the message printed before the process
    /// ends (what to run to reproduce the case).
    pub fn start(limit: Duration, describe: impl Fn(&str, usize) -> String + Send + 'static) -> Self {
        let current: Arc<Mutex<Option<RunningCase>>> = Arc::default();
        let watched = Arc::downgrade(&current);
        std::thread::spawn(move || {
            while let Some(current) = watched.upgrade() {
                if let Some((what, case, since)) = *current.lock().unwrap_or_else(|p| p.into_inner())
                    && since.elapsed() > limit
                {
                    eprintln!("{}", describe(what, case));
                    std::process::exit(101);
                }
                drop(current);
                std::thread::sleep(Duration::from_millis(100).min(limit));
            }
        });
        StallWatch(current)
    }

    /// Case `case` of `what` starts now.
    pub fn case(&self, what: &'static str, case: usize) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some((what, case, Instant::now()));
    }

    /// No case is running (the time until the next [`Self::case`] is not counted).
    pub fn idle(&self) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cases that return in time are let run; a dropped watch's thread ends. (That a stalled
    /// case ends the process is checked by hand: it ends the test binary too.)
    #[test]
    fn cases_in_time_run_and_the_watch_ends_when_dropped() {
        let watch = StallWatch::start(Duration::from_millis(300), |what, case| format!("{what} {case}"));
        for case in 0..5 {
            watch.case("sleep", case);
            std::thread::sleep(Duration::from_millis(50));
        }
        watch.idle();
        std::thread::sleep(Duration::from_millis(400));
        let weak = Arc::downgrade(&watch.0);
        drop(watch);
        assert!(weak.upgrade().is_none());
    }
}
