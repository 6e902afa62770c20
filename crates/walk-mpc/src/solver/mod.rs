//! QP solver adapters behind [`QpSolver`](crate::qp::QpSolver).
//!
//! * [`HqpSolver`]: the sot-hqp active set (allocation-free, warm-started): the runtime default.
//! * [`DualActiveSetSolver`]: Goldfarb-Idnani dual active set, allocation-free.
//! * [`ClarabelSolver`]: clarabel's interior point, the reference in tests.

mod clarabel;
mod dual;
mod hqp;

pub use self::clarabel::ClarabelSolver;
pub use self::dual::DualActiveSetSolver;
pub use self::hqp::HqpSolver;
