//! Error types of the crate.

use std::path::PathBuf;

/// Errors while building a [`Model`](crate::Model) from a robot description.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML or misses required elements.
    #[error("malformed URDF: {0}")]
    MalformedUrdf(String),
    /// A joint uses `<mimic>`, which this crate does not support.
    #[error("joint `{joint}` is a mimic joint, which is not supported")]
    MimicJoint {
        /// The joint.
        joint: String,
    },
    /// A joint type other than revolute, continuous, prismatic or fixed.
    #[error(
        "joint `{joint}` has unsupported type `{kind}` (supported: revolute, continuous, prismatic, fixed)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// The kinematic graph is not a tree with one root.
    #[error("the links do not form a tree: {0}")]
    NotATree(String),
    /// A joint references a link that does not exist.
    #[error("joint `{joint}` references unknown link `{link}`")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A joint axis is zero or not finite.
    #[error("joint `{joint}` has an invalid axis {axis:?}")]
    InvalidAxis {
        /// The joint.
        joint: String,
        /// The axis as written.
        axis: [f64; 3],
    },
    /// A link's mass or inertia is not physically valid.
    #[error("link `{link}` has an invalid inertia: {reason}")]
    InvalidInertia {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A number in the description is NaN or infinite where a finite value is required.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// The dynamics sidecar file is malformed or names an unknown joint.
    #[error("dynamics sidecar {path}: {message}")]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Errors of the algorithms: wrong input sizes or non-finite input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// An input vector has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// The length the model needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An input holds NaN or an infinity.
    #[error("{what}[{index}] is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The first offending index.
        index: usize,
    },
    /// A frame index out of range.
    #[error("frame index {0} out of range")]
    UnknownFrame(usize),
    /// A joint index out of range.
    #[error("joint index {0} out of range")]
    UnknownJoint(usize),
    /// An output matrix has the wrong shape.
    #[error("{what} has shape {got:?}, expected {expected:?}")]
    ShapeMismatch {
        /// Which output.
        what: &'static str,
        /// The shape needed.
        expected: (usize, usize),
        /// The shape given.
        got: (usize, usize),
    },
}

/// Checks the length and finiteness of an input vector.
pub(crate) fn check_vector(
    what: &'static str,
    x: &[f64],
    expected: usize,
) -> Result<(), DynamicsError> {
    if x.len() != expected {
        return Err(DynamicsError::DimensionMismatch {
            what,
            expected,
            got: x.len(),
        });
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(DynamicsError::NonFinite { what, index });
    }
    Ok(())
}
