//! Typed errors of the simulator and of the terrain module.

use std::path::PathBuf;

/// Errors while building, loading or saving a terrain.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    /// The name is not one of the generators (`flat`, `gravel`, `rough`, `obstacles`, `slope`, `stairs`).
    #[error(
        "unknown terrain `{0}` (expected one of flat, gravel, rough, obstacles, slope, stairs)"
    )]
    UnknownTerrain(String),
    /// The TOML text of a spec could not be parsed.
    #[error("malformed terrain spec: {0}")]
    MalformedSpec(String),
    /// A spec parameter is out of its valid range.
    #[error("invalid terrain parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name as written in the spec.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// The heightfield data file does not match the grid of its spec.
    #[error("heightfield data {path}: {reason}")]
    MalformedHeightfield {
        /// Data file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("terrain file {path}: {source}")]
    Io {
        /// File involved.
        path: PathBuf,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The robot model could not be loaded.
    #[error("robot model: {0}")]
    Model(#[from] sot_dynamics::ModelError),
    /// A dynamics algorithm rejected its input.
    #[error("dynamics: {0}")]
    Dynamics(#[from] sot_dynamics::DynamicsError),
    /// A terrain could not be built or loaded.
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    /// The model has no collision box on a body named as a foot.
    #[error("foot `{0}` has no collision box (the sole must be the bottom face of a box)")]
    MissingFootCollision(String),
    /// A foot body name does not exist in the model.
    #[error("unknown foot body or frame `{0}`")]
    UnknownFoot(String),
    /// A frame needed by a sensor does not exist in the model.
    #[error("unknown frame `{0}`")]
    UnknownFrame(String),
    /// A vector has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length the model needs.
        expected: usize,
    },
    /// An input contains NaN or infinity.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFiniteInput {
        /// Which input.
        what: &'static str,
        /// Index of the first bad entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A setting is out of range.
    #[error("invalid setting `{name}` = {value}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// Value.
        value: f64,
        /// Valid range.
        reason: &'static str,
    },
    /// The state became non-finite; the simulation is stopped and stays stopped.
    #[error("simulation diverged at step {step} (t = {time:.4} s): {report}")]
    Diverged {
        /// Step index at which the state became non-finite.
        step: u64,
        /// Simulated time.
        time: f64,
        /// What became non-finite, with the last finite state summary.
        report: String,
    },
    /// The mass matrix could not be factorised (not positive definite).
    #[error("mass matrix is not positive definite at step {0}")]
    SingularMassMatrix(u64),
}
