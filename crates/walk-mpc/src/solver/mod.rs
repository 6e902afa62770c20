//! QP solver adapters behind [`QpSolver`](crate::qp::QpSolver).

mod clarabel;

pub use self::clarabel::ClarabelSolver;
