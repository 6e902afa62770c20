//! The solver of [`DefaultMpc`](crate::DefaultMpc): the fastest exact one by default, sot-hqp
//! on request, behind one type.

use super::{DualActiveSetSolver, HqpSolver};
use crate::error::QpError;
use crate::qp::{QpOutcome, QpProblem, QpSolver, SizedQpSolver};

/// The runtime QP solver of [`DefaultMpc`](crate::DefaultMpc). Sized construction
/// ([`SizedQpSolver::for_dimensions`], used by `DefaultMpc::standing`) picks the dual active
/// set, the fastest exact solver on the walking QPs; an explicit [`HqpSolver`] (converted with
/// `From`, e.g. `DefaultMpc::with_feet(cfg, HqpSolver::new(n, m), ..)`) keeps sot-hqp. Both
/// reach the same optimum and allocate nothing per solve.
// One per generator, made once: the variants' inline sizes (a few hundred bytes of buffer
// handles) do not matter, an extra indirection on every solve would.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum MpcSolver {
    /// Goldfarb-Idnani dual active set, warm-started (the default).
    DualActiveSet(DualActiveSetSolver),
    /// sot-hqp's hierarchical active set.
    Hqp(HqpSolver),
}

impl MpcSolver {
    /// The dual active set for QPs of `n_vars` variables and `n_rows` rows.
    pub fn new(n_vars: usize, n_rows: usize) -> Self {
        MpcSolver::DualActiveSet(DualActiveSetSolver::new(n_vars, n_rows))
    }
}

impl From<DualActiveSetSolver> for MpcSolver {
    fn from(s: DualActiveSetSolver) -> Self {
        MpcSolver::DualActiveSet(s)
    }
}

impl From<HqpSolver> for MpcSolver {
    fn from(s: HqpSolver) -> Self {
        MpcSolver::Hqp(s)
    }
}

impl QpSolver for MpcSolver {
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError> {
        match self {
            MpcSolver::DualActiveSet(s) => s.solve(qp, x),
            MpcSolver::Hqp(s) => s.solve(qp, x),
        }
    }
    fn name(&self) -> &'static str {
        match self {
            MpcSolver::DualActiveSet(s) => s.name(),
            MpcSolver::Hqp(s) => s.name(),
        }
    }
}

impl SizedQpSolver for MpcSolver {
    fn for_dimensions(n_vars: usize, n_rows: usize) -> Self {
        MpcSolver::new(n_vars, n_rows)
    }
}
