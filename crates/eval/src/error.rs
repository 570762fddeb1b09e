//! The one error type of the evaluation crate.

use thiserror::Error;

/// Everything that can go wrong while evaluating trajectories.
#[derive(Debug, Error)]
pub enum EvalError {
    /// A trajectory handed to an evaluation has no poses.
    #[error("the {0} trajectory is empty")]
    EmptyTrajectory(&'static str),

    /// A timestamp or position is NaN or infinite.
    #[error("the {0} trajectory contains a non-finite timestamp or position")]
    NonFinite(&'static str),

    /// Timestamp association found no pair of poses within the allowed time difference.
    #[error(
        "found no matching timestamps between the first ({first} poses) and second ({second} \
         poses) trajectory with max. time diff {max_diff} s and time offset {offset} s"
    )]
    NoAssociation {
        /// Number of poses in the first trajectory.
        first: usize,
        /// Number of poses in the second trajectory.
        second: usize,
        /// The maximum allowed time difference, seconds.
        max_diff: f64,
        /// The time offset added to the second trajectory's stamps, seconds.
        offset: f64,
    },

    /// Two trajectories that must correspond pose by pose have different lengths.
    #[error("trajectories must have the same number of poses, found {0} and {1}")]
    LengthMismatch(usize, usize),

    /// An option is out of its valid range; the message names it.
    #[error("invalid option: {0}")]
    InvalidOption(String),

    /// Umeyama alignment is not possible for this point set (too few points, or the points
    /// are identical or collinear, so the rotation is not determined).
    #[error("Umeyama alignment is not possible: {0}")]
    DegenerateAlignment(String),

    /// The RPE delta selected no pose pair.
    #[error("RPE delta = {delta} ({unit}) produced no pose pairs; try a smaller delta")]
    NoPairs {
        /// The delta value.
        delta: f64,
        /// Its unit, `frames` or `m`.
        unit: &'static str,
    },

    /// Statistics were asked for an empty list of errors.
    #[error("no error values to compute statistics of")]
    NoErrors,
}

/// Result with [`EvalError`].
pub type Result<T> = std::result::Result<T, EvalError>;
