//! Error types of the crate.

use crate::geometry::Side;

/// Errors of the QP layer (problem construction or a solver backend).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// A buffer handed to the solver has the wrong length.
    #[error("QP dimension mismatch: {what} has length {got}, expected {expected}")]
    Dimension {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// The backend refused the problem (setup failure).
    #[error("QP backend `{backend}` failed: {message}")]
    Backend {
        /// Name of the backend.
        backend: &'static str,
        /// What it said.
        message: String,
    },
}

/// Errors of the walking pattern generator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WalkError {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration: {what}")]
    InvalidConfig {
        /// Which value and why.
        what: String,
    },
    /// An input (command, pose, state) contains NaN or infinity.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A touchdown was reported for a foot that is not swinging.
    #[error("touchdown of the {side:?} foot reported while it is not the swing foot ({phase})")]
    UnexpectedTouchdown {
        /// The foot reported.
        side: Side,
        /// The current phase, in words.
        phase: &'static str,
    },
    /// The QP layer failed (not a mere non-converged status, which is reported in the status).
    #[error(transparent)]
    Qp(#[from] QpError),
}
