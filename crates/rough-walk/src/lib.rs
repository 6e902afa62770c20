//! rough-walk: the closed loop of Ramos et al. 2014 (Fig. 3).
#![warn(missing_docs)]

pub mod controller;
pub mod error;
pub mod estimator;
pub mod geometry;
pub mod log;
pub mod vision;
pub mod walk;

pub use controller::{Controller, ControllerSettings, Sensors};
pub use error::RoughWalkError;
pub use walk::{Goal, Walk, WalkOutcome, WalkReport, WalkSettings};
