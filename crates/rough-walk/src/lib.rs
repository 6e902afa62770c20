#![doc = include_str!("../README.md")]
//!
//! ---
//!
//! Module map: [`controller`] (stack of tasks, pattern generator, foot compliance),
//! [`estimator`] (base state), [`vision`] (stereo → TSDF → ground model), [`walk`] (the loop,
//! fall detector, report), [`log`] (MCAP for Foxglove), [`geometry`] (support hulls),
//! [`support`] (stance support from flickering contact reports).
#![warn(missing_docs)]

pub mod controller;
pub mod error;
pub mod estimator;
pub mod geometry;
pub mod log;
pub mod support;
pub mod vision;
pub mod walk;

pub use controller::{Controller, ControllerSettings, Sensors};
pub use error::RoughWalkError;
pub use walk::{BlindGround, Goal, Walk, WalkOutcome, WalkReport, WalkSettings};
