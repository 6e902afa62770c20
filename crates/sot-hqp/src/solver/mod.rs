//! Strict lexicographic hierarchical QP (Escande, Mansard & Wieber 2014).
//!
//! Levels `0 ≺ 1 ≺ … ≺ p−1` of rows `a·x = b`, `l ≤ a·x ≤ u` and `l ≤ x_j ≤ u`. Level k
//! minimises `Σ dist(a_i·x, [l_i, u_i])²` over its rows among the points that keep every higher
//! level's optimal violation; the remaining freedom is resolved by the least-norm `x`.
//! Solved by an active set over the whole hierarchy on a hierarchical complete orthogonal
//! decomposition; see [`Workspace`].

mod cold_start;
mod error;
pub(crate) mod kernels;
mod level;
mod settings;
mod workspace;

pub use error::HqpError;
pub use level::{Level, RowKind};
pub use settings::Settings;
pub use workspace::{LevelReport, Solution, Status, Workspace};
