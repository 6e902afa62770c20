//! Typed errors of the hierarchical QP.

/// Everything that can be wrong with the input of the solver. Each variant names what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HqpError {
    /// A row's coefficient vector does not have one entry per variable.
    #[error("row has {got} coefficients but the level has {expected} variables")]
    RowLength { expected: usize, got: usize },
    /// A level was built for another number of variables than the workspace.
    #[error("level {level} has {got} variables but the workspace was sized for {expected}")]
    LevelVariables {
        level: usize,
        expected: usize,
        got: usize,
    },
    /// A push would exceed the capacity given to [`Level::with_capacity`](super::Level::with_capacity).
    #[error("level is full: its capacity is {capacity} rows")]
    LevelFull { capacity: usize },
    /// More levels than the workspace was sized for.
    #[error("{got} levels given but the workspace was sized for {capacity}")]
    TooManyLevels { capacity: usize, got: usize },
    /// A level has more rows than the workspace was sized for.
    #[error("level {level} has {rows} rows but the workspace was sized for {capacity}")]
    LevelTooLarge {
        level: usize,
        rows: usize,
        capacity: usize,
    },
    /// NaN or an infinity where a finite number is required (`what` says where).
    #[error("non-finite {what}: {value}")]
    NonFinite { what: &'static str, value: f64 },
    /// `lower > upper`, or a bound that no finite value can satisfy (`lower = +inf`, `upper = -inf`).
    #[error("invalid bounds: lower {lower} and upper {upper}")]
    InvalidBounds { lower: f64, upper: f64 },
    /// A simple bound on a variable that does not exist.
    #[error("variable index {var} out of range for {n_vars} variables")]
    VariableOutOfRange { var: usize, n_vars: usize },
    /// A setting outside its valid range.
    #[error("invalid setting `{name}`: {value}")]
    InvalidSetting { name: &'static str, value: f64 },
}
