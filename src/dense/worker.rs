//! The dense stage's own thread: keyframes go to it through a bounded queue, so tracking only
//! hands the frame over (a move) and never waits for the back-projection, unless the worker
//! falls [`QUEUE`] keyframes behind. The worker's result does not depend on timing: clouds are
//! keyed by keyframe timestamp and the map is built from them only after the last frame.

use super::DenseMapper;
use anyhow::{anyhow, Context, Result};
use rdh_core::undistort::Undistorter;
use rdh_core::RdhFrame;
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

/// Keyframes that may wait for the worker (about 2 MB each) before tracking blocks.
const QUEUE: usize = 8;

/// One keyframe's images, as [`DenseMapper::capture`] takes them.
pub struct KeyframeImages {
    /// Depth timestamp, seconds.
    pub timestamp: f64,
    /// The registered (distorted) frame.
    pub rdh: RdhFrame,
    /// The person mask (255 person, 128 unknown, 0 static), `None` = no mask.
    pub person: Option<Vec<u8>>,
    /// The undistorted depth in metres the tracker saw.
    pub depth: Vec<f32>,
}

/// A [`DenseMapper`] running in its own thread.
pub struct DenseWorker {
    sender: Option<SyncSender<KeyframeImages>>,
    thread: Option<JoinHandle<Result<DenseMapper>>>,
}

impl DenseWorker {
    /// Start the thread; it resamples keyframes with its own `undistorter`.
    pub fn spawn(mut mapper: DenseMapper, undistorter: Undistorter) -> Result<Self> {
        let (sender, receiver) = sync_channel::<KeyframeImages>(QUEUE);
        let thread = std::thread::Builder::new()
            .name("dense".into())
            .spawn(move || -> Result<DenseMapper> {
                for kf in receiver {
                    mapper
                        .capture(
                            kf.timestamp,
                            &kf.rdh,
                            kf.person.as_deref(),
                            &kf.depth,
                            &undistorter,
                        )
                        .with_context(|| format!("dense cloud of keyframe t={}", kf.timestamp))?;
                }
                Ok(mapper)
            })
            .context("cannot start the dense mapping thread")?;
        Ok(DenseWorker {
            sender: Some(sender),
            thread: Some(thread),
        })
    }

    /// Queue a keyframe. If the worker has stopped on an error, that error is returned.
    pub fn capture(&mut self, images: KeyframeImages) -> Result<()> {
        let sent = match &self.sender {
            Some(sender) => sender.send(images).is_ok(),
            None => false,
        };
        if sent {
            return Ok(());
        }
        // The receiver is gone only when the thread ended early, i.e. on an error.
        match self.join() {
            Ok(_) => Err(anyhow!("internal: the dense mapping thread stopped early")),
            Err(e) => Err(e),
        }
    }

    /// Wait for every queued keyframe and return the mapper.
    pub fn finish(mut self) -> Result<DenseMapper> {
        self.join()
    }

    fn join(&mut self) -> Result<DenseMapper> {
        // Closing the queue ends the worker's loop once it has drained.
        self.sender = None;
        let thread = self
            .thread
            .take()
            .ok_or_else(|| anyhow!("internal: the dense mapping thread was already joined"))?;
        thread
            .join()
            .map_err(|_| anyhow!("internal: the dense mapping thread panicked"))?
    }
}

impl Drop for DenseWorker {
    fn drop(&mut self) {
        // On an early return of the run, do not leave the thread behind.
        self.sender = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::dense::DenseSettings;
    use crate::slam::Pinhole;
    use rdh_core::{Distortion, Image, PinholeCamera};

    const W: usize = 8;
    const H: usize = 6;

    fn worker() -> DenseWorker {
        let camera = PinholeCamera::new(W, H, [5.0, 5.0, 4.0, 3.0], Distortion::default());
        let pinhole = Pinhole {
            fx: 5.0,
            fy: 5.0,
            cx: 4.0,
            cy: 3.0,
        };
        let settings = DenseSettings {
            stride: 1,
            mask_dilation: 0,
            ..DenseSettings::default()
        };
        let mapper = DenseMapper::new(settings, pinhole, W, H).unwrap();
        DenseWorker::spawn(mapper, Undistorter::new(&camera).unwrap()).unwrap()
    }

    fn keyframe(timestamp: f64, width: usize) -> KeyframeImages {
        let mut valid = Image::new(width, H, 1);
        valid.data.fill(255);
        KeyframeImages {
            timestamp,
            rdh: RdhFrame {
                timestamp,
                depth: Image::new(width, H, 1),
                rgb: Image::new(width, H, 3),
                rgb_valid: valid,
                thermal: Image::new(width, H, 1),
                thermal_valid: Image::new(width, H, 1),
            },
            person: None,
            depth: vec![1.0; width * H],
        }
    }

    #[test]
    fn every_queued_keyframe_is_captured_before_finish_returns() {
        let mut w = worker();
        for k in 0..20 {
            w.capture(keyframe(k as f64, W)).unwrap();
        }
        let mapper = w.finish().unwrap();
        assert_eq!(mapper.captured(), 20);
    }

    #[test]
    fn an_error_in_the_worker_reaches_the_caller() {
        let mut w = worker();
        w.capture(keyframe(0.0, W + 1)).unwrap_or(());
        let mut failed = None;
        for k in 1..(QUEUE + 4) {
            if let Err(e) = w.capture(keyframe(k as f64, W)) {
                failed = Some(format!("{e:#}"));
                break;
            }
        }
        let message = match failed {
            Some(m) => m,
            None => format!("{:#}", w.finish().err().unwrap()),
        };
        assert!(message.contains("not 8x6"), "{message}");
        assert!(message.contains("t=0"), "{message}");
    }
}
