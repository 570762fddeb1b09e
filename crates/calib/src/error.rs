//! The one error type of the calibration crate.

use std::path::PathBuf;

/// Everything that can go wrong while calibrating.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The board geometry cannot be used.
    #[error("bad board: {0}")]
    BadBoard(String),
    /// A camera's image folder (a modality) does not exist.
    #[error("{camera}: image folder {path} does not exist")]
    MissingModality {
        /// The camera (`rgb`, `ir`, `thermal`, `left`, ...).
        camera: String,
        /// The folder that was expected.
        path: PathBuf,
    },
    /// A camera's folder holds no image matching its pattern.
    #[error("{camera}: no images in {path}")]
    NoImages {
        /// The camera.
        camera: String,
        /// The folder or pattern.
        path: PathBuf,
    },
    /// The cameras' images could not be matched into synchronous views.
    #[error("cannot match views: {0}")]
    NoCommonViews(String),
    /// Two images of one camera differ in size.
    #[error(
        "{camera}: images differ in size: {first} is {first_size:?}, {other} is {other_size:?}"
    )]
    MismatchedImageSize {
        /// The camera.
        camera: String,
        /// The first image of the camera.
        first: PathBuf,
        /// Its (width, height).
        first_size: (usize, usize),
        /// The image that differs.
        other: PathBuf,
        /// Its (width, height).
        other_size: (usize, usize),
    },
    /// No image of a camera shows the complete board.
    #[error("{camera}: the {cols}x{rows} board was not found in any of its {images} images")]
    NoBoardFound {
        /// The camera.
        camera: String,
        /// Inner corners per row.
        cols: usize,
        /// Inner corners per column.
        rows: usize,
        /// Images tried.
        images: usize,
    },
    /// Too few views to calibrate a camera or a camera pair.
    #[error("{what}: only {usable} usable views, at least {needed} are needed{detail}")]
    NotEnoughViews {
        /// The camera or pair.
        what: String,
        /// Views that could be used.
        usable: usize,
        /// Views needed.
        needed: usize,
        /// Which views were dropped and why (may be empty).
        detail: String,
    },
    /// Per-view extrinsics that do not agree with each other.
    #[error("{pair}: the per-view extrinsics disagree: {message}")]
    InconsistentExtrinsics {
        /// The camera pair.
        pair: String,
        /// What disagrees.
        message: String,
    },
    /// A numerical step failed or produced something unusable.
    #[error("{0}")]
    Numerical(String),
    /// Invalid arguments (unknown camera, wrong lengths, ...).
    #[error("{0}")]
    Invalid(String),
    /// Reading or writing a file in the core formats failed.
    #[error(transparent)]
    Core(#[from] rdh_core::CoreError),
    /// An I/O failure on a named path.
    #[error("{path}: {error}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A failure inside OpenCV.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Result alias for the calibration crate.
pub type Result<T> = std::result::Result<T, CalibError>;

impl CalibError {
    /// Wrap an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        CalibError::Io {
            path: path.into(),
            error,
        }
    }
}
