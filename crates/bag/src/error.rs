//! The one error type of the bag crate.

use std::path::PathBuf;

/// Everything that can go wrong while reading a recorded bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// An I/O failure on a named file.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file that is not a bag of a supported kind, or whose structure is broken before any
    /// message could be read.
    #[error("{path}: {message}")]
    Format {
        /// The bag file or folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The bag ends or breaks in the middle: the messages before `messages_read` are good.
    #[error("{path}: damaged {position}, after {messages_read} whole messages{last}: {message}",
        last = .last_topic.as_ref().map(|t| format!(" (the last on {t})")).unwrap_or_default())]
    Damaged {
        /// The bag file.
        path: PathBuf,
        /// Where the damage is (`at byte N`, `at row N`).
        position: String,
        /// Messages read before the damage.
        messages_read: usize,
        /// Topic of the last whole message.
        last_topic: Option<String>,
        /// What went wrong.
        message: String,
    },
    /// A message that cannot be decoded or used.
    #[error("{path}: topic {topic}, message {index}: {message}")]
    Message {
        /// The bag.
        path: PathBuf,
        /// The message's topic.
        topic: String,
        /// Index of the message among the messages of its topic (0-based).
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// A topic the user asked for that the bag does not have, or that has the wrong type.
    #[error("{path}: {message}")]
    Topic {
        /// The bag.
        path: PathBuf,
        /// What is wrong, with the topics the bag has.
        message: String,
    },
    /// An error of the core types (image sizes, calibration output).
    #[error(transparent)]
    Core(#[from] rdh_core::CoreError),
}

/// Result alias for the bag crate.
pub type Result<T> = std::result::Result<T, BagError>;

impl BagError {
    /// Wrap an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        BagError::Io {
            path: path.into(),
            error,
        }
    }

    /// A format error.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        BagError::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}
