//! A Rerun recording of a run (cargo feature `rerun`): what each frame looked like to the
//! tracker and what it made of it, the map as it grew, and at the end the trajectories and the
//! dense cloud. A file opens later in the Rerun viewer (`rerun FILE.rrd`); a stream goes to a
//! viewer that is already running.
//!
//! Entities (timelines `frame`, the sequence index, and `time`, the depth timestamp):
//! - `world/camera`: the tracked pose (camera to world); `world/camera/image`: the pinhole the
//!   tracker uses (undistorted depth camera), with the images below it in that camera:
//!   `colour` (registered colour, JPEG), `depth` (millimetre PNG), `thermal` (registered
//!   thermal, JPEG), `mask` (segmentation: person / unknown / static, the values of
//!   `rdh_mask::{PERSON, UNKNOWN, STATIC}`), `keypoints/inliers`, `keypoints/outliers`
//!   (matched, rejected by the pose optimisation) and `keypoints/unmatched`;
//! - `world/keyframes` (keyframe centres) and `world/map_points` (verified green, unverified
//!   orange), logged at each new keyframe;
//! - `tracking/log` (state and method per frame), `tracking/features`, `tracking/inliers`,
//!   `tracking/person_share`;
//! - at the end, static: `world/trajectory/estimate`, `world/trajectory/ground_truth` (the
//!   sequence's groundtruth.txt moved onto the estimate, SE(3) as `evo_ape -a` aligns) and
//!   `world/dense_map`.

mod blueprint;
mod encode;
mod frame;
mod summary;

use crate::pipeline::{RunObserver, RunOutput, TrackedFrame};
use anyhow::{Context, Result};
use rdh_core::atomic::{commit_temporary, temporary_sibling};
use rdh_core::undistort::Undistorter;
use rdh_core::Rig;
use std::path::{Path, PathBuf};

/// Where a recording goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RecordingSink {
    /// An `.rrd` file, written atomically when the run ends.
    File(PathBuf),
    /// A running viewer at this gRPC address (a viewer started with `rerun` listens at
    /// `rerun+http://127.0.0.1:9876/proxy`).
    Viewer(String),
}

/// Logs a run to Rerun; hand it to [`crate::pipeline::run`] as (part of) the observer, then
/// call [`RunRecorder::finish`] with the output.
pub struct RunRecorder {
    stream: rerun::RecordingStream,
    /// The file being written and where it goes when the run ends.
    file: Option<(PathBuf, PathBuf)>,
    undistorter: Option<Undistorter>,
    size: [u32; 2],
}

impl std::fmt::Debug for RunRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunRecorder")
            .field("file", &self.file)
            .field("size", &self.size)
            .finish_non_exhaustive()
    }
}

impl RunRecorder {
    /// Start a recording named after `sequence`. Errors: the file's folder cannot be written,
    /// or the address is not a Rerun gRPC URL.
    pub fn new(sink: &RecordingSink, sequence: &Path) -> Result<Self> {
        let name = sequence
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "rdhslam".to_owned());
        let builder = rerun::RecordingStreamBuilder::new("rdhslam")
            .recording_name(name)
            .with_blueprint(blueprint::layout());
        let (stream, file) = match sink {
            RecordingSink::File(path) => {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                }
                let temporary = temporary_sibling(path);
                let stream = builder
                    .save(&temporary)
                    .with_context(|| format!("starting the recording {}", path.display()))?;
                (stream, Some((temporary, path.clone())))
            }
            RecordingSink::Viewer(address) => {
                // The SDK would wait for a viewer that never comes; a run should say so at once.
                check_listening(address)?;
                (
                    builder
                        .connect_grpc_opts(address.clone())
                        .with_context(|| format!("connecting to the Rerun viewer at {address}"))?,
                    None,
                )
            }
        };
        Ok(Self {
            stream,
            file,
            undistorter: None,
            size: [0, 0],
        })
    }

    /// Log the end of the run (trajectories, ground truth when `sequence` has one, the dense
    /// cloud), flush, and move the file into place. Returns the file written, if any.
    pub fn finish(mut self, output: &RunOutput, sequence: &Path) -> Result<Option<PathBuf>> {
        summary::log_run_end(&self.stream, output, sequence)?;
        match &self.file {
            Some(_) => self.stream.flush_blocking(),
            // A viewer that went away must not hold the run.
            None => self.stream.flush_with_timeout(VIEWER_FLUSH_TIMEOUT),
        }
        .context("sending the end of the Rerun recording")?;
        // Dropping the last handle closes the file.
        drop(std::mem::replace(
            &mut self.stream,
            rerun::RecordingStream::disabled(),
        ));
        match self.file.take() {
            Some((temporary, path)) => {
                commit_temporary(&temporary, &path)
                    .with_context(|| format!("writing {}", path.display()))?;
                Ok(Some(path))
            }
            None => Ok(None),
        }
    }
}

/// How long the end of a run waits for a viewer to take what is still in flight.
const VIEWER_FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);

/// An error unless something listens at the host and port of a Rerun gRPC URL
/// (`rerun+http://HOST:PORT/...`).
fn check_listening(address: &str) -> Result<()> {
    use std::net::{TcpStream, ToSocketAddrs};
    let bad = || {
        anyhow::anyhow!(
            "`{address}` is not a Rerun viewer address (like rerun+http://127.0.0.1:9876/proxy)"
        )
    };
    let rest = ["rerun+http://", "rerun+https://", "rerun://"]
        .iter()
        .find_map(|scheme| address.strip_prefix(scheme))
        .ok_or_else(bad)?;
    let authority = rest
        .split('/')
        .next()
        .filter(|a| a.contains(':'))
        .ok_or_else(bad)?;
    let endpoints: Vec<_> = authority
        .to_socket_addrs()
        .map_err(|e| anyhow::anyhow!("{}: {e}", bad()))?
        .collect();
    let timeout = std::time::Duration::from_secs(3);
    if endpoints
        .iter()
        .any(|e| TcpStream::connect_timeout(e, timeout).is_ok())
    {
        Ok(())
    } else {
        anyhow::bail!(
            "no Rerun viewer listens at {address} (start one with `rerun`, or record to a file \
             with --rerun FILE.rrd)"
        )
    }
}

impl Drop for RunRecorder {
    fn drop(&mut self) {
        // A run that ended in an error leaves no half-written recording behind.
        if let Some((temporary, _)) = &self.file {
            if temporary.exists() {
                self.stream.disconnect();
                let _ = std::fs::remove_file(temporary);
            }
        }
    }
}

impl RunObserver for RunRecorder {
    fn frame_done(&mut self, _done: usize, _total: usize) {}

    fn run_started(&mut self, rig: &Rig) -> Result<()> {
        let size = |v: usize| u32::try_from(v).context("image size beyond u32");
        self.size = [size(rig.depth.width)?, size(rig.depth.height)?];
        self.undistorter = Some(Undistorter::new(&rig.depth)?);
        frame::log_camera(&self.stream, rig, self.size)
    }

    fn frame_tracked(&mut self, tracked: &TrackedFrame<'_>) -> Result<()> {
        let undistorter = self
            .undistorter
            .as_ref()
            .context("internal: a frame before the run started")?;
        frame::log_frame(&self.stream, tracked, undistorter, self.size)?;
        if tracked.stats.keyframe {
            frame::log_map(&self.stream, tracked.slam)?;
        }
        Ok(())
    }
}
