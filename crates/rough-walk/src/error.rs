//! Typed errors of the closed loop.

use thiserror::Error;

/// Everything that can stop a walk before it ends by itself. A fall is not an error: it is a
/// [`crate::WalkOutcome`].
#[derive(Debug, Error)]
pub enum RoughWalkError {
    /// The simulator rejected an input or diverged.
    #[error("simulator: {0}")]
    Sim(#[from] walk_sim::error::SimError),
    /// A terrain spec or generator failed.
    #[error("terrain: {0}")]
    Terrain(#[from] walk_sim::error::TerrainError),
    /// The robot model could not be loaded or evaluated.
    #[error("robot model: {0}")]
    Model(#[from] sot_dynamics::ModelError),
    /// A rigid-body algorithm rejected its input.
    #[error("dynamics: {0}")]
    Dynamics(#[from] sot_dynamics::DynamicsError),
    /// The stack of tasks rejected a task, contact or state.
    #[error("stack of tasks: {0}")]
    Stack(#[from] sot_hqp::stack::StackError),
    /// The pattern generator failed.
    #[error("pattern generator: {0}")]
    PatternGenerator(#[from] walk_mpc::WalkError),
    /// The landing state machine rejected an input.
    #[error("foot compliance: {0}")]
    Compliance(#[from] foot_compliance::ComplianceError),
    /// The stereo reconstruction failed.
    #[error("stereo reconstruction: {0}")]
    Vision(#[from] stereo_tsdf::StereoTsdfError),
    /// The vision worker thread could not start, or stopped (it panicked).
    #[error("vision worker thread: {0}")]
    VisionWorker(String),
    /// Writing the MCAP log failed.
    #[error("MCAP log: {0}")]
    Log(String),
    /// A setting is out of range (`what` names it and the range).
    #[error("invalid setting: {what}")]
    InvalidSetting {
        /// Which setting and why.
        what: String,
    },
    /// The robot model lacks a frame the controller needs.
    #[error("the robot model has no frame `{0}`")]
    MissingFrame(String),
}
