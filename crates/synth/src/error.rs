//! The one error type of the synthetic world.

use std::path::PathBuf;

/// Everything that can go wrong while building or writing a synthetic sequence.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A failure in the core formats (images, calibration file, trajectories).
    #[error(transparent)]
    Core(#[from] rdh_core::CoreError),
    /// An I/O failure on a named file or folder.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A configuration that cannot be rendered (sizes, counts, ranges).
    #[error("invalid synthetic configuration: {0}")]
    Config(String),
    /// The output folder is not usable.
    #[error("{path}: {message}")]
    Output {
        /// The folder.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A per-frame person file that does not parse.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Result alias of the synthetic world.
pub type Result<T> = std::result::Result<T, SynthError>;

impl SynthError {
    /// Wrap an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SynthError::Io {
            path: path.into(),
            source,
        }
    }
}
