//! Stopping a run early in good order.
//!
//! A [`StopSignal`] is shared between whoever asks for the stop (the command line's signal
//! handler on SIGINT/SIGTERM) and the pipeline, which looks at it between frames: after the
//! first request it reads no more frames, lets tracking and local mapping finish the frames in
//! flight and writes what was done; after the second it also skips the slow final steps (the
//! dense map and the sparse-map file).

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

/// A request to stop, shared across threads.
#[derive(Debug, Default)]
pub struct StopSignal {
    requests: AtomicUsize,
    /// The first request's signal number (0 = none, or a request without a signal).
    signal: AtomicI32,
}

impl StopSignal {
    /// A signal nobody has raised yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Ask for a stop, `signal` being the POSIX signal number behind it (0 for none); returns
    /// how many requests there have been, this one included.
    pub fn request(&self, signal: i32) -> usize {
        // Only the first request's signal decides the exit code.
        let _ = self
            .signal
            .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
        self.requests.fetch_add(1, Ordering::SeqCst) + 1
    }

    /// A stop was asked for: read no more input.
    pub fn is_requested(&self) -> bool {
        self.requests.load(Ordering::SeqCst) >= 1
    }

    /// A second stop was asked for: skip the slow final steps too.
    pub fn skip_final_steps(&self) -> bool {
        self.requests.load(Ordering::SeqCst) >= 2
    }

    /// The signal of the first request, if it came from one.
    pub fn signal(&self) -> Option<i32> {
        Some(self.signal.load(Ordering::SeqCst)).filter(|&s| s != 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_signal_is_kept_and_requests_are_counted() {
        let stop = StopSignal::new();
        assert!(!stop.is_requested());
        assert_eq!(stop.signal(), None);
        assert_eq!(stop.request(15), 1);
        assert!(stop.is_requested() && !stop.skip_final_steps());
        assert_eq!(stop.request(2), 2);
        assert!(stop.skip_final_steps());
        assert_eq!(stop.signal(), Some(15));
    }
}
