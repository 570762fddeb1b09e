//! SIGINT and SIGTERM as an orderly stop: the first asks the work to stop and write what it
//! has done, the second also skips the slow final steps, the third quits at once.

use rdhslam::pipeline::stop::StopSignal;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::{Arc, OnceLock};

/// The process's stop signal, set up by [`install`].
static STOP: OnceLock<Arc<StopSignal>> = OnceLock::new();

/// Catch SIGINT and SIGTERM from now on; returns the shared stop signal (the same on every
/// call).
pub fn install() -> anyhow::Result<Arc<StopSignal>> {
    if let Some(stop) = STOP.get() {
        return Ok(stop.clone());
    }
    let stop = Arc::new(StopSignal::new());
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .map_err(|e| anyhow::anyhow!("cannot catch SIGINT/SIGTERM: {e}"))?;
    let shared = stop.clone();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                let name = signal_name(signal);
                match shared.request(signal) {
                    1 => eprintln!(
                        "\nrdhslam: {name}: stopping after the frames in flight and writing what \
                         is done ({name} again: also skip the slow final steps, such as a run's \
                         dense map and map file)"
                    ),
                    2 => eprintln!(
                        "\nrdhslam: {name} again: skipping the final steps ({name} once more: \
                         quit at once)"
                    ),
                    _ => std::process::exit(128 + signal),
                }
            }
        })
        .map_err(|e| anyhow::anyhow!("cannot start the signal thread: {e}"))?;
    Ok(STOP.get_or_init(|| stop).clone())
}

/// The usual name of a signal this module catches.
pub fn signal_name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// The error that ends a command stopped by a signal, after it has written what it did; the
/// process exits with 128 + the signal number (130 for SIGINT, 143 for SIGTERM), as a shell
/// reports a process killed by it.
#[derive(Debug)]
pub struct Interrupted {
    /// The signal number.
    pub signal: i32,
    /// What was kept, for the message.
    pub kept: String,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted by {}: {}",
            signal_name(self.signal),
            self.kept
        )
    }
}

impl std::error::Error for Interrupted {}

impl Interrupted {
    /// The exit code a shell gives a process killed by the signal.
    pub fn exit_code(&self) -> u8 {
        u8::try_from(128 + self.signal).unwrap_or(1)
    }
}
