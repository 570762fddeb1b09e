//! Safe Rust face of the C++ backend, and the only user of the (private) `cxx` bridge.
//!
//! Tracking features: ORB extraction with a static mask and brute-force matching
//! ([`extract_orb`], [`match_descriptors`]); pose-only optimisation on Ceres
//! ([`optimize_pose`]); a frame-to-frame RGB-D visual odometry built from both
//! ([`RgbdOdometry`]).
//! Bundle adjustment of poses and points with outlier rounds ([`bundle_adjust`]). The dense
//! map's PCL filters and OctoMap are in [`crate::dense`].
//!
//! Every fallible call returns [`SlamError`] with the C++ exception's message.
//! Files are written atomically: C++ writes a temporary sibling, Rust syncs it and renames it onto
//! the final name, so an interrupted run never leaves a half-written map.

mod ba;
mod map_file;
mod odometry;
mod orb;
mod place_database;
mod pose;
mod system;
#[cfg(feature = "test-hooks")]
pub mod test_hooks;
#[cfg(feature = "test-hooks")]
mod triangulation;
mod vocabulary;

pub use ba::{bundle_adjust, BaObservation, BaPose, BaResult, BaSettings};
pub use odometry::{OdometrySettings, OdometryStep, RgbdOdometry};
pub use orb::{
    extract_orb, hamming, match_descriptors, DescriptorMatch, MatchOptions, OrbFeatures,
    OrbKeypoint, OrbSettings, DESCRIPTOR_BYTES,
};
pub use place_database::{KeyframeDatabase, PlaceCandidate};
pub use pose::{optimize_pose, Pinhole, PoseEstimate, PoseObservation, PoseOptimSettings};
pub use system::{
    FeatureMask, FrameStats, LocalBaRecord, MapPoint, MappingStats, SlamSettings, SlamSystem,
    TrackedKeypoint, TrackingMethod, TrackingState, DEFAULT_BASELINE_M, DEFAULT_TH_DEPTH,
};
// Loop closing.
pub use system::{LoopClosingSettings, LoopCounters, LoopEvent};
pub use vocabulary::{BowVector, TrainOptions, Vocabulary, VocabularyInfo};

use rdh_core::atomic::{commit_temporary, temporary_sibling};
use rdh_core::CoreError;
use std::path::{Path, PathBuf};

/// Everything that can go wrong in the C++ backend or around it.
#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    /// The C++ backend rejected the arguments or failed; the C++ exception's message.
    #[error("{0}")]
    Backend(String),
    /// An argument the Rust side rejects before calling C++.
    #[error("{0}")]
    InvalidArgument(String),
    /// C++ could not write an output file.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file that was to be written.
        path: PathBuf,
        /// The C++ message (it names the temporary file actually opened).
        message: String,
    },
    /// Syncing or renaming a finished output file failed.
    #[error(transparent)]
    Output(#[from] CoreError),
    /// A path the C++ side cannot take (it takes UTF-8 paths).
    #[error("path is not valid UTF-8: {}", .0.display())]
    NonUtf8Path(PathBuf),
}

impl From<cxx::Exception> for SlamError {
    fn from(e: cxx::Exception) -> Self {
        SlamError::Backend(e.what().to_owned())
    }
}

/// Let C++ write `path`'s temporary sibling, then sync it and rename it onto `path`.
pub(crate) fn write_atomically<F>(path: &Path, write: F) -> Result<(), SlamError>
where
    F: FnOnce(&str) -> Result<(), cxx::Exception>,
{
    let tmp = temporary_sibling(path);
    let tmp_str = tmp
        .to_str()
        .ok_or_else(|| SlamError::NonUtf8Path(path.to_owned()))?;
    if let Err(e) = write(tmp_str) {
        let _ = std::fs::remove_file(&tmp);
        return Err(SlamError::Write {
            path: path.to_owned(),
            message: e.what().to_owned(),
        });
    }
    if let Err(e) = std::fs::File::open(&tmp).and_then(|f| f.sync_all()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(CoreError::io(path, e).into());
    }
    commit_temporary(&tmp, path)?;
    Ok(())
}
