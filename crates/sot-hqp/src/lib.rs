//! # sot-hqp
//!
//! A strict lexicographic hierarchical quadratic program (HQP) solver, [`solver`], and (behind the
//! default `stack` feature) the inverse-dynamics stack of tasks built on it.
//!
//! ```
//! use sot_hqp::solver::{Level, Settings, Status, Workspace};
//!
//! // Level 0: x0 + x1 = 1 (hard). Level 1: x0 = 2 and x1 = 2 (conflict with level 0).
//! let mut hard = Level::with_capacity(2, 1);
//! hard.push_eq(&[1.0, 1.0], 1.0)?;
//! let mut soft = Level::with_capacity(2, 3);
//! soft.push_eq(&[1.0, 0.0], 2.0)?;
//! soft.push_eq(&[0.0, 1.0], 2.0)?;
//! soft.push_bound(1, f64::NEG_INFINITY, 0.0)?; // x1 ≤ 0
//!
//! let mut ws = Workspace::new(2, &[1, 3]);
//! let sol = ws.solve(&[hard, soft], &Settings::default())?;
//! assert_eq!(sol.status, Status::Optimal);
//! // Along x0 + x1 = 1, with x1 ≤ 0 penalised too: minimise (x0−2)² + (x1−2)² + max(x1,0)².
//! assert!((sol.x[0] + sol.x[1] - 1.0).abs() < 1e-12);
//! # Ok::<(), sot_hqp::solver::HqpError>(())
//! ```

pub mod solver;
#[cfg(feature = "stack")]
pub mod stack;
