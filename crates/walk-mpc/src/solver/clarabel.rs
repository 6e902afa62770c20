//! Adapter to the clarabel interior-point solver (the reference; it allocates per solve).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::error::QpError;
use crate::qp::{QpOutcome, QpProblem, QpSolver, QpStatus};

/// clarabel behind [`QpSolver`]: `l ≤ Ax ≤ u` becomes `[A; −A] x + s = [u; −l]`, s ≥ 0
/// (infinite bounds dropped). No warm start (interior point).
#[derive(Clone, Debug)]
pub struct ClarabelSolver {
    /// Absolute and relative gap / feasibility tolerance.
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iterations: u32,
}

impl Default for ClarabelSolver {
    fn default() -> Self {
        ClarabelSolver {
            tolerance: 1e-9,
            max_iterations: 200,
        }
    }
}

fn csc_from_dense(rows: usize, cols: usize, get: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..cols {
        for i in 0..rows {
            let v = get(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

impl QpSolver for ClarabelSolver {
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError> {
        qp.check_solution_len(x)?;
        let n = qp.n_vars();
        let p = csc_from_dense(n, n, |i, j| if i <= j { qp.h[i * n + j] } else { 0.0 });
        // Rows of the stacked constraint [A; −A] whose bound is finite.
        let mut sel: Vec<(usize, f64, f64)> = Vec::new();
        for i in 0..qp.n_rows() {
            if qp.upper[i].is_finite() {
                sel.push((i, 1.0, qp.upper[i]));
            }
            if qp.lower[i].is_finite() {
                sel.push((i, -1.0, -qp.lower[i]));
            }
        }
        let a = csc_from_dense(sel.len(), n, |r, j| sel[r].1 * qp.a[sel[r].0 * n + j]);
        let b: Vec<f64> = sel.iter().map(|s| s.2).collect();
        let cones = [SupportedConeT::NonnegativeConeT(sel.len())];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(self.max_iterations)
            .tol_gap_abs(self.tolerance)
            .tol_gap_rel(self.tolerance)
            .tol_feas(self.tolerance)
            .build()
            .map_err(|e| QpError::Backend {
                backend: "clarabel",
                message: format!("{e:?}"),
            })?;
        let mut solver = DefaultSolver::new(&p, &qp.g, &a, &b, &cones, settings).map_err(|e| {
            QpError::Backend {
                backend: "clarabel",
                message: format!("{e:?}"),
            }
        })?;
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => QpStatus::NumericalError,
        };
        if status.is_usable() {
            x.copy_from_slice(&solver.solution.x);
        }
        Ok(QpOutcome {
            status,
            iterations: solver.solution.iterations as usize,
        })
    }

    fn name(&self) -> &'static str {
        "clarabel"
    }
}
