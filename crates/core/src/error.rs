//! The one error type of the core crate.

use std::path::PathBuf;

/// Everything that can go wrong while reading or writing rdhslam's files.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// An I/O failure on a named file.
    #[error("{path}: {error}")]
    Io {
        /// The file that could not be read or written.
        path: PathBuf,
        /// The underlying error (shown in the message, so not repeated as a source).
        error: std::io::Error,
    },
    /// A text file with a line that does not parse.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        message: String,
    },
    /// A configuration file without a required key.
    #[error("{path}: missing key `{key}`")]
    MissingKey {
        /// The configuration file.
        path: PathBuf,
        /// The key that is absent.
        key: String,
    },
    /// A configuration key whose value has the wrong type or shape.
    #[error("{path}: key `{key}`: {message}")]
    BadValue {
        /// The configuration file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What is wrong with its value.
        message: String,
    },
    /// An image that cannot be decoded or has the wrong format.
    #[error("{path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An image that decodes but holds another pixel format than its reader takes.
    #[error("{path}: {what} must be {expected}, found {found}")]
    PixelFormat {
        /// The image file.
        path: PathBuf,
        /// What the image was read as (`depth`, `colour`, ...).
        what: &'static str,
        /// The formats the reader takes.
        expected: &'static str,
        /// The image's format as decoded (`L16`, `Rgba16`, ...).
        found: String,
        /// Bits per channel of the image as decoded, for callers that read other depths
        /// another way.
        bits_per_channel: u8,
    },
    /// A sequence folder that is structurally unusable.
    #[error("{path}: {message}")]
    Sequence {
        /// The sequence folder or list file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A failure inside OpenCV.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// Invalid arguments to a computation (sizes that do not match, empty input, ...).
    #[error("{0}")]
    Invalid(String),
}

/// Result alias for the core crate.
pub type Result<T> = std::result::Result<T, CoreError>;

impl CoreError {
    /// Wrap an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        CoreError::Io {
            path: path.into(),
            error,
        }
    }
}
