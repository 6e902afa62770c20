//! QP solver adapters behind [`QpSolver`](crate::qp::QpSolver).
//!
//! * [`DualActiveSetSolver`]: Goldfarb-Idnani dual active set, warm-started, allocation-free:
//!   the runtime default (inside [`MpcSolver`], the solver of `DefaultMpc`).
//! * [`HqpSolver`]: the sot-hqp active set (allocation-free, warm-started).
//! * [`ClarabelSolver`]: clarabel's interior point, the reference in tests.

mod clarabel;
mod dual;
mod hqp;
mod runtime;

pub use self::clarabel::ClarabelSolver;
pub use self::dual::DualActiveSetSolver;
pub use self::hqp::HqpSolver;
pub use self::runtime::MpcSolver;
