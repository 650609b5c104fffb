//! Stopping a run from outside it (Ctrl-C in the command line).
//!
//! A process-wide count of stop requests. A run notes the count when it
//! starts, or the one its caller noted earlier and handed it with
//! [`with_count`] (so a request that comes between the two is not lost),
//! and the runner stops at its next controller tick once the count has
//! moved on: within one controller period of simulated time, a few
//! microseconds of wall time. Reading the count is one relaxed atomic
//! load; nothing allocates.
//!
//! A request stops every run in the process that started before it; runs
//! started after it are not affected.

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static REQUESTS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // const-initialised, no destructor: touching it never allocates.
    static NOTED: Cell<Option<u64>> = const { Cell::new(None) };
}

/// Stop requests made so far in this process.
pub fn requests() -> u64 {
    REQUESTS.load(Ordering::Relaxed)
}

/// Asks every run in progress to stop.
pub fn request_stop() {
    REQUESTS.fetch_add(1, Ordering::Relaxed);
}

/// Runs `f` with the runs on this thread started as if at request count `count`.
pub fn with_count<T>(count: u64, f: impl FnOnce() -> T) -> T {
    let before = NOTED.with(|c| c.replace(Some(count)));
    let out = f();
    NOTED.with(|c| c.set(before));
    out
}

/// What a run checks: whether a stop was requested since it started.
#[derive(Debug, Clone, Copy)]
pub struct Watch(u64);

impl Watch {
    /// The watch of a run starting now on this thread.
    pub fn start() -> Self {
        Watch(NOTED.with(|c| c.get()).unwrap_or_else(requests))
    }

    #[inline]
    pub fn stopped(&self) -> bool {
        REQUESTS.load(Ordering::Relaxed) != self.0
    }
}
