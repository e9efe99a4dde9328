//! Errors of the synthesis crate.

/// Everything the solver can refuse.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Options out of range.
    #[error("invalid option: {0}")]
    InvalidOptions(String),
    /// The task does not fit the model (branch names, counts, missing poses).
    #[error("task: {0}")]
    Task(String),
    /// Fewer frames than the design equations need (thesis eq. 5.3).
    #[error(
        "under-determined: {branches} branch(es) with {dof} unknown axes need at least {needed} frames (thesis eq. 5.3), the data has {have}"
    )]
    TooFewFrames {
        /// Branches solved.
        branches: usize,
        /// Free joint axes.
        dof: usize,
        /// Frames needed.
        needed: usize,
        /// Frames given.
        have: usize,
    },
    /// The problem can never be determined: `6 b <= r` (thesis eq. 5.4).
    #[error("no number of frames determines {dof} axes with {branches} branch(es): need 6 b > r (thesis eq. 5.4)")]
    NeverDetermined {
        /// Branches solved.
        branches: usize,
        /// Free joint axes.
        dof: usize,
    },
    /// A model from the kinematics crate was refused.
    #[error(transparent)]
    Kinematics(#[from] handsynth_kinematics::Error),
    /// The numbers went non-finite (e.g. a pose of the data is degenerate).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// A GA checkpoint could not be written or read.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
