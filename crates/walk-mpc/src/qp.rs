//! The dense QP `min ½ xᵀHx + gᵀx  s.t.  lower ≤ A x ≤ upper`, and the narrow solver trait.

use crate::error::QpError;

/// A dense QP with fixed sizes. H is stored full (symmetric), row-major, n×n; A row-major m×n.
/// Infinite bounds (`f64::NEG_INFINITY`, `f64::INFINITY`) mean "no bound".
#[derive(Clone, Debug, PartialEq)]
pub struct QpProblem {
    n: usize,
    m: usize,
    /// Hessian, n×n row-major (symmetric, positive definite for the walking MPC).
    pub h: Vec<f64>,
    /// Linear term, n.
    pub g: Vec<f64>,
    /// Constraint matrix, m×n row-major.
    pub a: Vec<f64>,
    /// Lower bounds, m.
    pub lower: Vec<f64>,
    /// Upper bounds, m.
    pub upper: Vec<f64>,
}

impl QpProblem {
    /// A zero problem with `n` variables and `m` constraint rows.
    pub fn new(n: usize, m: usize) -> Self {
        QpProblem {
            n,
            m,
            h: vec![0.0; n * n],
            g: vec![0.0; n],
            a: vec![0.0; m * n],
            lower: vec![f64::NEG_INFINITY; m],
            upper: vec![f64::INFINITY; m],
        }
    }
    /// Number of variables.
    pub fn n_vars(&self) -> usize {
        self.n
    }
    /// Number of constraint rows.
    pub fn n_rows(&self) -> usize {
        self.m
    }
    /// Row `i` of A.
    pub fn a_row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }
    /// Row `i` of H.
    pub fn h_row(&self, i: usize) -> &[f64] {
        &self.h[i * self.n..(i + 1) * self.n]
    }
    /// ½ xᵀHx + gᵀx.
    pub fn objective(&self, x: &[f64]) -> f64 {
        let mut f = 0.0;
        for i in 0..self.n {
            let hx: f64 = self.h_row(i).iter().zip(x).map(|(a, b)| a * b).sum();
            f += x[i] * (0.5 * hx + self.g[i]);
        }
        f
    }
    /// Largest violation of `lower ≤ A x ≤ upper` (0 when feasible).
    pub fn max_violation(&self, x: &[f64]) -> f64 {
        (0..self.m)
            .map(|i| {
                let ax: f64 = self.a_row(i).iter().zip(x).map(|(a, b)| a * b).sum();
                (self.lower[i] - ax).max(ax - self.upper[i]).max(0.0)
            })
            .fold(0.0, f64::max)
    }
    /// Checks that a solution buffer has the right length.
    pub fn check_solution_len(&self, x: &[f64]) -> Result<(), QpError> {
        if x.len() != self.n {
            return Err(QpError::Dimension {
                what: "solution",
                got: x.len(),
                expected: self.n,
            });
        }
        Ok(())
    }
}

/// How a QP solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Optimal within the solver's tolerances.
    Solved,
    /// Solved to a reduced accuracy.
    AlmostSolved,
    /// The constraints admit no solution.
    Infeasible,
    /// The iteration limit was reached.
    MaxIterations,
    /// The solver hit a numerical problem.
    NumericalError,
}

impl QpStatus {
    /// Whether the returned `x` may be used.
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }
}

/// Result summary of one solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QpOutcome {
    /// How it ended.
    pub status: QpStatus,
    /// Iterations spent.
    pub iterations: usize,
}

/// A QP solver. `x` holds a warm start on entry (the previous solution, or zeros) and the
/// solution on exit when the status is usable.
pub trait QpSolver {
    /// Solves `qp`.
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError>;
    /// A short name for reports.
    fn name(&self) -> &'static str;
}

/// A solver whose workspace is sized once for QPs of `n` variables and `m` rows.
pub trait SizedQpSolver: QpSolver {
    /// A solver for QPs of `n_vars` variables and `n_rows` rows.
    fn for_dimensions(n_vars: usize, n_rows: usize) -> Self;
}

impl<S: QpSolver + ?Sized> QpSolver for Box<S> {
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError> {
        (**self).solve(qp, x)
    }
    fn name(&self) -> &'static str {
        (**self).name()
    }
}
