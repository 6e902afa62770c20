//! Typed errors of the stack of tasks.

use crate::solver::HqpError;
use sot_dynamics::DynamicsError;

/// Everything that can be wrong with the input of the stack. Each variant names what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StackError {
    /// No operational frame (link, joint or fixed-joint frame) of the model has this name.
    #[error("the model has no frame named `{0}`")]
    UnknownFrame(String),
    /// No joint of the model has this name.
    #[error("the model has no joint named `{0}`")]
    UnknownJoint(String),
    /// A joint that a posture task cannot address (the free-flyer).
    #[error("joint `{0}` is not a one-degree-of-freedom joint")]
    NotOneDof(String),
    /// A task or contact with this name is already in the stack.
    #[error("a {what} named `{name}` is already in the stack")]
    DuplicateName {
        /// "task" or "contact".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// No task or contact with this name is in the stack.
    #[error("no {what} named `{name}` in the stack")]
    UnknownName {
        /// "task" or "contact".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A task of this name exists but has another type than the one asked for.
    #[error("task `{0}` has another type than the one requested")]
    WrongTaskType(String),
    /// Adding this would exceed a capacity fixed at construction ([`Capacity`](super::Capacity)).
    #[error("capacity exceeded: {what} (capacity {capacity})")]
    CapacityExceeded {
        /// Which capacity.
        what: &'static str,
        /// Its value.
        capacity: usize,
    },
    /// NaN or an infinity in a reference, gain or input (`what` says where).
    #[error("non-finite {what}")]
    NonFinite {
        /// Where.
        what: String,
    },
    /// A parameter outside its valid range (`what` says which and why).
    #[error("invalid parameter: {what}")]
    InvalidParameter {
        /// Which parameter, and the constraint it breaks.
        what: String,
    },
    /// A vector with the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// The expected length.
        expected: usize,
        /// The given length.
        got: usize,
    },
    /// The rigid-body algorithms rejected the input (sizes, NaN in q or v, ...).
    #[error("dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    /// The HQP solver rejected the problem.
    #[error("solver: {0}")]
    Solver(#[from] HqpError),
}

/// Checks that every entry of `x` is finite.
pub(crate) fn check_finite(what: &str, x: &[f64]) -> Result<(), StackError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(StackError::NonFinite {
            what: what.to_string(),
        })
    }
}

/// Checks that `x` is finite and `>= 0`.
pub(crate) fn check_gain(what: &str, x: f64) -> Result<(), StackError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(StackError::InvalidParameter {
            what: format!("{what} = {x} (must be finite and >= 0)"),
        })
    }
}
