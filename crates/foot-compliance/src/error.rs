//! The crate's error type: every bad input gets a variant that names what is wrong.

use thiserror::Error;

/// Errors of the foot-compliance crate. Library code never panics on user input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ComplianceError {
    /// A number in the input is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input carried it.
        what: &'static str,
    },
    /// The sole polygon is not a convex, counter-clockwise quadrilateral of positive area.
    #[error("sole polygon is not convex counter-clockwise with positive area: {why}")]
    InvalidSole {
        /// What check failed.
        why: &'static str,
    },
    /// A settings value is out of its range.
    #[error("invalid setting {name}: {why}")]
    InvalidSetting {
        /// The setting's name.
        name: &'static str,
        /// The range it must be in.
        why: &'static str,
    },
    /// A footprint's times are not ordered (lift-off must come before touchdown).
    #[error("invalid footprint: {why}")]
    InvalidFootprint {
        /// What check failed.
        why: &'static str,
    },
    /// More distinct contact points than the fixed-capacity buffer holds, even after
    /// reducing them to their convex hull.
    #[error("more than {capacity} distinct contact points on the hull of the sole contacts")]
    TooManyContactPoints {
        /// The capacity of the buffer.
        capacity: usize,
    },
    /// The contact name prefix is empty.
    #[error("contact name prefix must not be empty")]
    EmptyName,
}
