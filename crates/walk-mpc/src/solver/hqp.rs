//! Adapter to the sot-hqp active-set solver: the QP as a two-level hierarchy.
//!
//! With H = L Lᵀ (Cholesky, L lower triangular),
//! ½ xᵀHx + gᵀx = ½ ‖Lᵀx + L⁻¹g‖² − ½ ‖L⁻¹g‖², so
//! `min ½ xᵀHx + gᵀx s.t. l ≤ Ax ≤ u` is the hierarchy
//! level 1: `l ≤ Ax ≤ u` (hard), level 2: `Lᵀ x = −L⁻¹ g` (least squares).

use sot_hqp::solver::{Level, Settings, Status, Workspace};

use crate::error::QpError;
use crate::qp::{QpOutcome, QpProblem, QpSolver, QpStatus, SizedQpSolver};

/// sot-hqp behind [`QpSolver`], warm-started from the previous active set. All buffers are
/// sized at construction; a solve allocates nothing.
pub struct HqpSolver {
    n: usize,
    m: usize,
    levels: [Level; 2],
    workspace: Workspace,
    settings: Settings,
    chol: Vec<f64>,
    rhs: Vec<f64>,
    row: Vec<f64>,
}

impl std::fmt::Debug for HqpSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HqpSolver")
            .field("n", &self.n)
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

fn backend(e: impl std::fmt::Display) -> QpError {
    QpError::Backend {
        backend: "sot-hqp",
        message: e.to_string(),
    }
}

impl HqpSolver {
    /// A solver for QPs with `n_vars` variables and `n_rows` constraint rows.
    pub fn new(n_vars: usize, n_rows: usize) -> Self {
        Self::with_settings(n_vars, n_rows, Settings::default().max_iterations(500))
    }

    /// The same with explicit sot-hqp settings.
    pub fn with_settings(n_vars: usize, n_rows: usize, settings: Settings) -> Self {
        HqpSolver {
            n: n_vars,
            m: n_rows,
            levels: [
                Level::with_capacity(n_vars, n_rows),
                Level::with_capacity(n_vars, n_vars),
            ],
            workspace: Workspace::new(n_vars, &[n_rows, n_vars]),
            settings,
            chol: vec![0.0; n_vars * n_vars],
            rhs: vec![0.0; n_vars],
            row: vec![0.0; n_vars],
        }
    }

    /// Dense Cholesky H = L Lᵀ into `chol` (lower, row-major); false if H is not positive
    /// definite.
    fn factor(&mut self, h: &[f64]) -> bool {
        let n = self.n;
        let l = &mut self.chol;
        for j in 0..n {
            let mut d = h[j * n + j];
            for k in 0..j {
                d -= l[j * n + k] * l[j * n + k];
            }
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let d = d.sqrt();
            l[j * n + j] = d;
            for i in j + 1..n {
                let mut s = h[i * n + j];
                for k in 0..j {
                    s -= l[i * n + k] * l[j * n + k];
                }
                l[i * n + j] = s / d;
            }
            for i in 0..j {
                l[i * n + j] = 0.0;
            }
        }
        true
    }
}

impl QpSolver for HqpSolver {
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError> {
        qp.check_solution_len(x)?;
        if qp.n_vars() != self.n || qp.n_rows() != self.m {
            return Err(QpError::Dimension {
                what: "QP (solver sized for another problem)",
                got: qp.n_vars() * 1000 + qp.n_rows(),
                expected: self.n * 1000 + self.m,
            });
        }
        let n = self.n;
        if !self.factor(&qp.h) {
            return Ok(QpOutcome {
                status: QpStatus::NumericalError,
                iterations: 0,
            });
        }
        // rhs = −L⁻¹ g (forward substitution).
        for i in 0..n {
            let mut s = -qp.g[i];
            for k in 0..i {
                s -= self.chol[i * n + k] * self.rhs[k];
            }
            self.rhs[i] = s / self.chol[i * n + i];
        }
        let [hard, cost] = &mut self.levels;
        hard.clear();
        for i in 0..self.m {
            hard.push_ineq(qp.a_row(i), qp.lower[i], qp.upper[i])
                .map_err(backend)?;
        }
        cost.clear();
        for i in 0..n {
            // Row i of Lᵀ is column i of L.
            for k in 0..n {
                self.row[k] = if k >= i { self.chol[k * n + i] } else { 0.0 };
            }
            cost.push_eq(&self.row, self.rhs[i]).map_err(backend)?;
        }
        let sol = self
            .workspace
            .solve(&self.levels, &self.settings)
            .map_err(backend)?;
        let status = match sol.status {
            Status::Optimal => QpStatus::Solved,
            Status::Infeasible { .. } => QpStatus::Infeasible,
            Status::IterationLimit => QpStatus::MaxIterations,
        };
        if status.is_usable() {
            x.copy_from_slice(&sol.x);
        }
        Ok(QpOutcome {
            status,
            iterations: sol.iterations,
        })
    }

    fn name(&self) -> &'static str {
        "sot-hqp"
    }
}

impl SizedQpSolver for HqpSolver {
    fn for_dimensions(n_vars: usize, n_rows: usize) -> Self {
        HqpSolver::new(n_vars, n_rows)
    }
}
