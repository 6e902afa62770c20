//! A dense dual active-set QP solver (Goldfarb & Idnani 1983), specialised to the small,
//! strictly convex QPs of the walking MPC and free of allocations after construction.
//!
//! It starts from the unconstrained minimum `x = −H⁻¹g` and adds the most violated constraint
//! at each step, keeping the multipliers of the active set nonnegative (dropping a constraint
//! when one would become negative). The active constraints' normals are kept in a QR form
//! `L⁻¹ N = Q [R; 0]` through `J = L⁻ᵀ Q` (H = L Lᵀ), updated by Givens rotations.

use crate::error::QpError;
use crate::qp::{QpOutcome, QpProblem, QpSolver, QpStatus, SizedQpSolver};

/// Goldfarb-Idnani dual active set behind [`QpSolver`]. Every buffer is sized at construction;
/// a solve allocates nothing. H must be positive definite (it is for the walking MPC).
#[derive(Clone, Debug)]
pub struct DualActiveSetSolver {
    n: usize,
    m: usize,
    /// Iteration limit (constraint additions and deletions).
    pub max_iterations: usize,
    /// Violation (relative to the row norm) below which a constraint counts as satisfied.
    pub tolerance: f64,
    l: Vec<f64>,
    /// L⁻¹ (row-major) of the cached factorisation, and the H it factors: only the rows of H
    /// that changed since the last solve are refactored (for the walking MPC, the footstep
    /// rows; the jerk block is constant).
    linv: Vec<f64>,
    h_cache: Vec<f64>,
    cached: bool,
    j: Vec<f64>,
    r: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    rr: Vec<f64>,
    u: Vec<f64>,
    active: Vec<usize>,
    is_active: Vec<bool>,
    row_norm: Vec<f64>,
    np: Vec<f64>,
}

impl DualActiveSetSolver {
    /// A solver for QPs with `n_vars` variables and `n_rows` two-sided rows.
    pub fn new(n_vars: usize, n_rows: usize) -> Self {
        let n = n_vars;
        DualActiveSetSolver {
            n,
            m: n_rows,
            max_iterations: 10 * (n + n_rows),
            tolerance: 1e-10,
            l: vec![0.0; n * n],
            linv: vec![0.0; n * n],
            h_cache: vec![0.0; n * n],
            cached: false,
            j: vec![0.0; n * n],
            r: vec![0.0; n * n],
            d: vec![0.0; n],
            z: vec![0.0; n],
            rr: vec![0.0; n + 1],
            u: vec![0.0; n + 1],
            active: vec![0; n + 1],
            is_active: vec![false; 2 * n_rows],
            row_norm: vec![0.0; n_rows],
            np: vec![0.0; n],
        }
    }

    /// Constraint `c` as `nᵀx ≥ b`: c < m is the upper bound of row c (n = −a, b = −u), c ≥ m
    /// the lower bound of row c − m (n = a, b = l). Writes n into `np`, returns b.
    fn constraint(qp: &QpProblem, m: usize, c: usize, np: &mut [f64]) -> f64 {
        if c < m {
            for (o, a) in np.iter_mut().zip(qp.a_row(c)) {
                *o = -a;
            }
            -qp.upper[c]
        } else {
            np.copy_from_slice(qp.a_row(c - m));
            qp.lower[c - m]
        }
    }

    /// Adds the constraint whose `d = Jᵀ n` is in `self.d` at position `iq`; false when it is
    /// linearly dependent on the active ones.
    fn add_constraint(&mut self, iq: usize) -> bool {
        let n = self.n;
        for jj in (iq + 1..n).rev() {
            let (mut cc, mut ss) = (self.d[jj - 1], self.d[jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            self.d[jj] = 0.0;
            ss /= h;
            cc /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                self.d[jj - 1] = -h;
            } else {
                self.d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            let (lo, hi) = self.j.split_at_mut(jj * n);
            for (p, q) in lo[(jj - 1) * n..].iter_mut().zip(&mut hi[..n]) {
                let (t1, t2) = (*p, *q);
                let a = t1 * cc + t2 * ss;
                *p = a;
                *q = xny * (t1 + a) - t2;
            }
        }
        for i in 0..=iq {
            self.r[i * n + iq] = self.d[i];
        }
        let scale = (0..=iq)
            .map(|i| self.r[i * n + i].abs())
            .fold(1e-300, f64::max);
        self.d[iq].abs() > 1e-12 * scale
    }

    /// Drops the active constraint at position `pos` (of `iq` active, the candidate's
    /// multiplier in `u[iq]` moves down with the others).
    fn delete_constraint(&mut self, pos: usize, iq: &mut usize) {
        let n = self.n;
        let c = self.active[pos];
        self.is_active[c] = false;
        for k in pos..*iq - 1 {
            self.active[k] = self.active[k + 1];
            self.u[k] = self.u[k + 1];
            for i in 0..n {
                self.r[i * n + k] = self.r[i * n + k + 1];
            }
        }
        self.active[*iq - 1] = self.active[*iq];
        self.u[*iq - 1] = self.u[*iq];
        self.u[*iq] = 0.0;
        for i in 0..n {
            self.r[i * n + *iq - 1] = 0.0;
        }
        *iq -= 1;
        let q = *iq;
        for jj in pos..q {
            let (mut cc, mut ss) = (self.r[jj * n + jj], self.r[(jj + 1) * n + jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[(jj + 1) * n + jj] = 0.0;
            if cc < 0.0 {
                self.r[jj * n + jj] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[jj * n + jj] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in jj + 1..q {
                let t1 = self.r[jj * n + k];
                let t2 = self.r[(jj + 1) * n + k];
                let a = t1 * cc + t2 * ss;
                self.r[jj * n + k] = a;
                self.r[(jj + 1) * n + k] = xny * (t1 + a) - t2;
            }
            let (lo, hi) = self.j.split_at_mut((jj + 1) * n);
            for (p, q) in lo[jj * n..].iter_mut().zip(&mut hi[..n]) {
                let (t1, t2) = (*p, *q);
                let a = t1 * cc + t2 * ss;
                *p = a;
                *q = xny * (a + t1) - t2;
            }
        }
    }
}

impl QpSolver for DualActiveSetSolver {
    fn solve(&mut self, qp: &QpProblem, x: &mut [f64]) -> Result<QpOutcome, QpError> {
        qp.check_solution_len(x)?;
        if qp.n_vars() != self.n || qp.n_rows() != self.m {
            return Err(QpError::Dimension {
                what: "QP rows (solver sized for another problem)",
                got: qp.n_rows(),
                expected: self.m,
            });
        }
        let (n, m) = (self.n, self.m);
        let fail = |status| {
            Ok(QpOutcome {
                status,
                iterations: 0,
            })
        };
        // H = L Lᵀ, refactoring only from the first row whose lower triangle changed.
        let h = &qp.h;
        let c0 = if self.cached {
            (0..n)
                .find(|&i| h[i * n..i * n + i + 1] != self.h_cache[i * n..i * n + i + 1])
                .unwrap_or(n)
        } else {
            0
        };
        for i in c0..n {
            for c in 0..=i {
                let mut s = h[i * n + c];
                for k in 0..c {
                    s -= self.l[i * n + k] * self.l[c * n + k];
                }
                if i == c {
                    if !(s > 0.0 && s.is_finite()) {
                        self.cached = false;
                        return fail(QpStatus::NumericalError);
                    }
                    self.l[i * n + i] = s.sqrt();
                } else {
                    self.l[i * n + c] = s / self.l[c * n + c];
                }
            }
            // Row i of L⁻¹.
            for c in 0..=i {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for k in c..i {
                    s -= self.l[i * n + k] * self.linv[k * n + c];
                }
                self.linv[i * n + c] = s / self.l[i * n + i];
            }
            self.h_cache[i * n..i * n + i + 1].copy_from_slice(&h[i * n..i * n + i + 1]);
        }
        self.cached = true;
        // J = L⁻ᵀ, stored transposed (`j` holds Jᵀ row-major, so the columns of J that the
        // Givens rotations mix are contiguous): Jᵀ = L⁻¹.
        self.j.copy_from_slice(&self.linv);
        // x = −H⁻¹ g = −J Jᵀ g.
        for i in 0..n {
            self.d[i] = self.j[i * n..(i + 1) * n]
                .iter()
                .zip(&qp.g)
                .map(|(a, b)| a * b)
                .sum();
        }
        x.fill(0.0);
        for k in 0..n {
            let dk = self.d[k];
            for (xi, jk) in x.iter_mut().zip(&self.j[k * n..(k + 1) * n]) {
                *xi -= dk * jk;
            }
        }
        for i in 0..m {
            self.row_norm[i] = qp
                .a_row(i)
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
                .max(1e-300);
        }
        self.is_active.fill(false);
        self.r.fill(0.0);
        let mut iq = 0usize;
        let mut iterations = 0usize;
        loop {
            // Step 1: the most violated constraint (relative to its row norm).
            let mut p = usize::MAX;
            let mut worst = -self.tolerance;
            for i in 0..m {
                let ax: f64 = qp.a_row(i).iter().zip(x.iter()).map(|(a, b)| a * b).sum();
                let inv = 1.0 / self.row_norm[i];
                if !self.is_active[i] && qp.upper[i].is_finite() {
                    let s = (qp.upper[i] - ax) * inv;
                    if s < worst {
                        worst = s;
                        p = i;
                    }
                }
                if !self.is_active[m + i] && qp.lower[i].is_finite() {
                    let s = (ax - qp.lower[i]) * inv;
                    if s < worst {
                        worst = s;
                        p = m + i;
                    }
                }
            }
            if p == usize::MAX {
                return Ok(QpOutcome {
                    status: QpStatus::Solved,
                    iterations,
                });
            }
            let bp = Self::constraint(qp, m, p, &mut self.np);
            let mut sp = self
                .np
                .iter()
                .zip(x.iter())
                .map(|(a, b)| a * b)
                .sum::<f64>()
                - bp;
            self.u[iq] = 0.0;
            self.active[iq] = p;
            // Step 2: move until p is active, dropping constraints whose multiplier hits 0.
            loop {
                iterations += 1;
                if iterations > self.max_iterations {
                    return Ok(QpOutcome {
                        status: QpStatus::MaxIterations,
                        iterations,
                    });
                }
                for i in 0..n {
                    self.d[i] = self.j[i * n..(i + 1) * n]
                        .iter()
                        .zip(&self.np)
                        .map(|(a, b)| a * b)
                        .sum();
                }
                self.z.fill(0.0);
                for k in iq..n {
                    let dk = self.d[k];
                    for (zi, jk) in self.z.iter_mut().zip(&self.j[k * n..(k + 1) * n]) {
                        *zi += dk * jk;
                    }
                }
                for i in (0..iq).rev() {
                    let mut s = self.d[i];
                    for k in i + 1..iq {
                        s -= self.r[i * n + k] * self.rr[k];
                    }
                    self.rr[i] = s / self.r[i * n + i];
                }
                // Dual step length t1 (a multiplier reaching zero) and primal t2.
                let (mut t1, mut drop) = (f64::INFINITY, usize::MAX);
                for k in 0..iq {
                    if self.rr[k] > 0.0 {
                        let t = self.u[k] / self.rr[k];
                        if t < t1 {
                            t1 = t;
                            drop = k;
                        }
                    }
                }
                let zn: f64 = self.z.iter().zip(&self.np).map(|(a, b)| a * b).sum();
                let znorm: f64 = self.z.iter().map(|v| v * v).sum::<f64>().sqrt();
                let t2 = if znorm > 1e-14 * self.row_norm[p % m] && zn > 0.0 {
                    -sp / zn
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return Ok(QpOutcome {
                        status: QpStatus::Infeasible,
                        iterations,
                    });
                }
                if t2.is_infinite() {
                    // Dual step only.
                    for k in 0..iq {
                        self.u[k] -= t * self.rr[k];
                    }
                    self.u[iq] += t;
                    self.delete_constraint(drop, &mut iq);
                    continue;
                }
                for i in 0..n {
                    x[i] += t * self.z[i];
                }
                for k in 0..iq {
                    self.u[k] -= t * self.rr[k];
                }
                self.u[iq] += t;
                if t2 <= t1 {
                    // Full step: p becomes active.
                    if !self.add_constraint(iq) {
                        return Ok(QpOutcome {
                            status: QpStatus::NumericalError,
                            iterations,
                        });
                    }
                    self.is_active[p] = true;
                    iq += 1;
                    break;
                }
                // Partial step: drop and retry with p.
                self.delete_constraint(drop, &mut iq);
                sp = self
                    .np
                    .iter()
                    .zip(x.iter())
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    - bp;
            }
        }
    }

    fn name(&self) -> &'static str {
        "dual-active-set"
    }
}

impl SizedQpSolver for DualActiveSetSolver {
    fn for_dimensions(n_vars: usize, n_rows: usize) -> Self {
        DualActiveSetSolver::new(n_vars, n_rows)
    }
}
