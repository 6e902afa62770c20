//! A dense dual active-set QP solver (Goldfarb & Idnani 1983), specialised to the small,
//! strictly convex QPs of the walking MPC and free of allocations after construction.
//!
//! It starts from the unconstrained minimum `x = −H⁻¹g` (or, warm, from the minimum on the
//! previous solve's active set) and adds the most violated constraint at each step, keeping
//! the multipliers of the active set nonnegative (dropping a constraint when one would become
//! negative). With H = L Lᵀ it works in the range space of L⁻¹: the active normals N are kept
//! as a thin QR factorisation `L⁻¹ N = Q R` (Q: n × q with orthonormal columns, R: q × q upper
//! triangular), so that a step costs O(n q) plus one product with L⁻¹ and one with L⁻ᵀ, instead
//! of updating the full n × n basis `J = L⁻ᵀ [Q Q⊥]` of the textbook version.
//!
//! * Factorisation: H = L Lᵀ and L⁻¹ are cached with the H they factor; only the rows from the
//!   first one whose lower triangle changed are refactored (for the walking MPC the jerk block
//!   is constant and only the footstep rows change).
//! * Warm start: the active set of the previous solve is re-imposed first (constraints that are
//!   dependent are skipped, those with a negative multiplier dropped), which is a dual-feasible
//!   start for Goldfarb-Idnani; the iteration then continues as from a cold start, so the
//!   optimum is the same, only reached in fewer steps.
//! * Kernels: dot products with independent accumulators, `L⁻¹ a` over the nonzeros of a
//!   (the constraint normals are sparse), row norms only for rows found violated; on x86-64 the
//!   whole solve is also compiled for AVX2 and that build is chosen at run time (same
//!   operations in the same order, no FMA contraction: the results do not depend on it).

use crate::error::QpError;
use crate::qp::{QpOutcome, QpProblem, QpSolver, QpStatus, SizedQpSolver};

/// A new normal counts as dependent on the active ones when the part of `L⁻¹ n` outside their
/// span is below this fraction of `|L⁻¹ n|`.
const DEPENDENT: f64 = 1e-10;

/// `aᵀb` with eight independent accumulators (so that the sum vectorises and does not wait on
/// one addition chain).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Whether `a` and `b` hold the same bit patterns (a branch-free, vectorisable comparison).
#[inline(always)]
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .fold(0u64, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits()))
            == 0
}

/// `y += alpha x`.
#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Where the rows of L⁻¹ before `split` (unchanged since this was computed) are zero: row i
/// starts at `row_start[i]`, column k ends (within those rows) at `col_end[k]`. For the walking
/// MPC this skips the zero coupling between the x and y jerk blocks.
#[derive(Clone, Debug)]
struct Profile {
    split: usize,
    row_start: Vec<usize>,
    col_end: Vec<usize>,
}

impl Profile {
    /// Recomputes the profile of the first `split` rows of L⁻¹ (`linv` row-major, `linvt` its
    /// transpose).
    #[inline(always)]
    fn compute(&mut self, linv: &[f64], linvt: &[f64], n: usize, split: usize) {
        self.split = split;
        for i in 0..split {
            self.row_start[i] = linv[i * n..i * n + i]
                .iter()
                .take_while(|v| **v == 0.0)
                .count();
            let col = &linvt[i * n + i..i * n + split];
            self.col_end[i] = i + col.len() - col.iter().rev().take_while(|v| **v == 0.0).count();
        }
    }
}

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
    /// Whether a solve starts from the active set of the previous successful solve (default
    /// true). The optimum does not depend on it, only the work to reach it.
    pub warm_start: bool,
    /// H = L Lᵀ (L lower, row-major) and L⁻¹ (lower, row-major), with the H they factor.
    l: Vec<f64>,
    linv: Vec<f64>,
    /// (L⁻¹)ᵀ, row-major (upper): the columns of L⁻¹ contiguous, so that L⁻¹ a is a sum of
    /// contiguous rows over the nonzeros of a.
    linvt: Vec<f64>,
    profile: Profile,
    h_cache: Vec<f64>,
    cached: bool,
    /// L⁻¹ g (the unconstrained minimum is −L⁻ᵀ L⁻¹ g).
    gl: Vec<f64>,
    /// Thin QR of L⁻¹ N: column k of Q at `q[k n..(k + 1) n]`; R upper, row-major, stride n.
    q: Vec<f64>,
    r: Vec<f64>,
    /// Active constraints (see [`DualActiveSetSolver::constraint`]) and their multipliers.
    active: Vec<usize>,
    u: Vec<f64>,
    is_active: Vec<bool>,
    /// Row norms of A, computed when a row is first found violated (NaN: not yet).
    row_norm: Vec<f64>,
    /// Scratch: a normal n, v = L⁻¹ n, its part w outside span(Q), z = L⁻ᵀ w, Qᵀ v, R⁻¹ Qᵀ v.
    np: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    z: Vec<f64>,
    hq: Vec<f64>,
    rr: Vec<f64>,
    /// The active set of the last successful solve (the warm start of the next).
    warm: Vec<usize>,
    n_warm: usize,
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
            warm_start: true,
            l: vec![0.0; n * n],
            linv: vec![0.0; n * n],
            linvt: vec![0.0; n * n],
            profile: Profile {
                split: 0,
                row_start: vec![0; n],
                col_end: vec![0; n],
            },
            h_cache: vec![0.0; n * n],
            cached: false,
            gl: vec![0.0; n],
            q: vec![0.0; n * n],
            r: vec![0.0; n * n],
            active: vec![0; n],
            u: vec![0.0; n],
            is_active: vec![false; 2 * n_rows],
            row_norm: vec![f64::NAN; n_rows],
            np: vec![0.0; n],
            v: vec![0.0; n],
            w: vec![0.0; n],
            z: vec![0.0; n],
            hq: vec![0.0; n],
            rr: vec![0.0; n],
            warm: vec![0; n],
            n_warm: 0,
        }
    }

    /// Forgets the active set of the previous solve: the next solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.n_warm = 0;
    }

    /// Constraint `c` as `nᵀx ≥ b`: c < m is the upper bound of row c (n = −a, b = −u), c ≥ m
    /// the lower bound of row c − m (n = a, b = l). Writes n into `np`, returns b.
    #[inline(always)]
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

    /// H = L Lᵀ and L⁻¹, refactoring only from the first row whose lower triangle changed;
    /// false when H is not positive definite.
    #[inline(always)]
    fn factor(&mut self, h: &[f64]) -> bool {
        let n = self.n;
        let c0 = if self.cached {
            (0..n)
                .find(|&i| {
                    !same_bits(
                        &h[i * n..i * n + i + 1],
                        &self.h_cache[i * n..i * n + i + 1],
                    )
                })
                .unwrap_or(n)
        } else {
            0
        };
        if c0 < n && c0 != self.profile.split {
            // Rows before c0 stay: their zero profile holds until a refactor starts earlier.
            self.profile.compute(&self.linv, &self.linvt, n, c0);
        }
        for i in c0..n {
            // Columns before c0: L_{i,<c0}ᵀ = L_{<c0}⁻¹ H_{<c0,i}, independent products with the
            // kept rows of L⁻¹ (no substitution chain).
            {
                let row = &mut self.l[i * n..i * n + c0];
                row.fill(0.0);
                for k in 0..c0 {
                    let hik = h[i * n + k];
                    if hik != 0.0 {
                        let end = self.profile.col_end[k];
                        axpy(hik, &self.linvt[k * n + k..k * n + end], &mut row[k..end]);
                    }
                }
            }
            for c in c0..=i {
                let s = h[i * n + c] - dot(&self.l[i * n..i * n + c], &self.l[c * n..c * n + c]);
                if i == c {
                    if !(s > 0.0 && s.is_finite()) {
                        self.cached = false;
                        return false;
                    }
                    self.l[i * n + i] = s.sqrt();
                } else {
                    self.l[i * n + c] = s / self.l[c * n + c];
                }
            }
            // Row i of L⁻¹: (e_i − Σ_{k<i} L_ik (row k of L⁻¹)) / L_ii.
            let (done, row) = self.linv.split_at_mut(i * n);
            let row = &mut row[..n];
            row.fill(0.0);
            row[i] = 1.0;
            for k in 0..i {
                let lik = self.l[i * n + k];
                if lik != 0.0 {
                    axpy(-lik, &done[k * n..k * n + k + 1], &mut row[..k + 1]);
                }
            }
            let d = 1.0 / self.l[i * n + i];
            for e in &mut row[..=i] {
                *e *= d;
            }
            for k in 0..=i {
                self.linvt[k * n + i] = row[k];
            }
            self.h_cache[i * n..i * n + i + 1].copy_from_slice(&h[i * n..i * n + i + 1]);
        }
        self.cached = true;
        true
    }

    /// `out = L⁻¹ a`, skipping the zeros of a (constraint normals are sparse) and of L⁻¹.
    #[inline(always)]
    fn solve_l(linvt: &[f64], p: &Profile, n: usize, a: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let s = p.split;
        for k in 0..s {
            if a[k] != 0.0 {
                let e = p.col_end[k];
                axpy(a[k], &linvt[k * n + k..k * n + e], &mut out[k..e]);
                axpy(a[k], &linvt[k * n + s..(k + 1) * n], &mut out[s..]);
            }
        }
        for k in s..n {
            if a[k] != 0.0 {
                axpy(a[k], &linvt[k * n + k..(k + 1) * n], &mut out[k..]);
            }
        }
    }

    /// `out = L⁻ᵀ a`, skipping the leading zeros of the rows of L⁻¹.
    #[inline(always)]
    fn solve_lt(linv: &[f64], p: &Profile, n: usize, a: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for i in 0..n {
            let b = if i < p.split { p.row_start[i] } else { 0 };
            axpy(a[i], &linv[i * n + b..i * n + i + 1], &mut out[b..i + 1]);
        }
    }

    /// With `v = L⁻¹ n` set: `hq = Qᵀ v` and `w = v − Q hq` over the `nq` active columns
    /// (classical Gram-Schmidt twice, orthogonal to working precision). Returns |w|.
    #[inline(always)]
    fn project(&mut self, nq: usize) -> f64 {
        let n = self.n;
        self.w.copy_from_slice(&self.v);
        for k in 0..nq {
            self.hq[k] = 0.0;
        }
        for _ in 0..2 {
            for k in 0..nq {
                let col = &self.q[k * n..(k + 1) * n];
                let c = dot(col, &self.w);
                self.hq[k] += c;
                axpy(-c, col, &mut self.w);
            }
        }
        dot(&self.w, &self.w).sqrt()
    }

    /// Appends the constraint whose `hq`, `w` (and |w| = `wn`) are set as active column `nq`.
    #[inline(always)]
    fn append(&mut self, nq: usize, wn: f64) {
        let n = self.n;
        for i in 0..nq {
            self.r[i * n + nq] = self.hq[i];
        }
        self.r[nq * n + nq] = wn;
        for i in nq + 1..n {
            self.r[i * n + nq] = 0.0;
        }
        let inv = 1.0 / wn;
        for (qi, wi) in self.q[nq * n..(nq + 1) * n].iter_mut().zip(&self.w) {
            *qi = wi * inv;
        }
    }

    /// `rr = R⁻¹ hq` over the `nq` active columns.
    #[inline(always)]
    fn solve_r(&mut self, nq: usize) {
        let n = self.n;
        for i in (0..nq).rev() {
            let mut s = self.hq[i];
            for k in i + 1..nq {
                s -= self.r[i * n + k] * self.rr[k];
            }
            self.rr[i] = s / self.r[i * n + i];
        }
    }

    /// Drops active constraint `pos` of `nq`: its column leaves R, Givens rotations restore
    /// the triangle (and rotate the columns of Q alike).
    #[inline(always)]
    fn remove(&mut self, pos: usize, nq: usize) {
        let n = self.n;
        self.is_active[self.active[pos]] = false;
        for k in pos..nq - 1 {
            self.active[k] = self.active[k + 1];
            self.u[k] = self.u[k + 1];
            for i in 0..nq {
                self.r[i * n + k] = self.r[i * n + k + 1];
            }
        }
        for j in pos..nq - 1 {
            let (a, b) = (self.r[j * n + j], self.r[(j + 1) * n + j]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (a / h, b / h);
            self.r[j * n + j] = h;
            self.r[(j + 1) * n + j] = 0.0;
            for k in j + 1..nq - 1 {
                let (x, y) = (self.r[j * n + k], self.r[(j + 1) * n + k]);
                self.r[j * n + k] = c * x + s * y;
                self.r[(j + 1) * n + k] = c * y - s * x;
            }
            let (lo, hi) = self.q.split_at_mut((j + 1) * n);
            for (x, y) in lo[j * n..].iter_mut().zip(&mut hi[..n]) {
                let (qx, qy) = (*x, *y);
                *x = c * qx + s * qy;
                *y = c * qy - s * qx;
            }
        }
    }

    /// Re-imposes the previous active set on `qp` (as equalities), dropping dependent
    /// constraints and those with negative multipliers: a dual-feasible start (with none, the
    /// unconstrained minimum). Sets `x` and the multipliers; returns the number active.
    #[inline(always)]
    fn warm_start_from_previous(&mut self, qp: &QpProblem, x: &mut [f64]) -> usize {
        let (n, m) = (self.n, self.m);
        let mut nq = 0;
        for k in 0..self.n_warm {
            let c = self.warm[k];
            let bounded = if c < m {
                qp.upper[c].is_finite()
            } else {
                qp.lower[c - m].is_finite()
            };
            if c >= 2 * m || self.is_active[c] || !bounded || nq == n {
                continue;
            }
            Self::constraint(qp, m, c, &mut self.np);
            Self::solve_l(&self.linvt, &self.profile, n, &self.np, &mut self.v);
            let vn = dot(&self.v, &self.v).sqrt();
            let wn = self.project(nq);
            if wn > DEPENDENT * vn {
                self.append(nq, wn);
                self.active[nq] = c;
                self.is_active[c] = true;
                nq += 1;
            }
        }
        loop {
            // Minimum on the active set. With ĝ = L⁻¹g and L⁻¹N = QR:
            // x = L⁻ᵀ (Q y − ĝ), y = R⁻ᵀ b + Qᵀ ĝ (so that Nᵀx = b), λ = R⁻¹ y.
            for k in 0..nq {
                let c = self.active[k];
                let mut s = if c < m { -qp.upper[c] } else { qp.lower[c - m] };
                for i in 0..k {
                    s -= self.r[i * n + k] * self.rr[i];
                }
                self.rr[k] = s / self.r[k * n + k];
            }
            for k in 0..nq {
                self.hq[k] = self.rr[k] + dot(&self.q[k * n..(k + 1) * n], &self.gl);
            }
            self.solve_r(nq);
            let (mut worst, mut drop) = (0.0, usize::MAX);
            for k in 0..nq {
                if self.rr[k] < worst {
                    worst = self.rr[k];
                    drop = k;
                }
            }
            if drop == usize::MAX {
                for (w, g) in self.w.iter_mut().zip(&self.gl) {
                    *w = -g;
                }
                for k in 0..nq {
                    axpy(self.hq[k], &self.q[k * n..(k + 1) * n], &mut self.w);
                    self.u[k] = self.rr[k];
                }
                Self::solve_lt(&self.linv, &self.profile, n, &self.w, x);
                return nq;
            }
            self.remove(drop, nq);
            nq -= 1;
        }
    }

    #[inline(always)]
    fn row_norm(&mut self, qp: &QpProblem, i: usize) -> f64 {
        if self.row_norm[i].is_nan() {
            let a = qp.a_row(i);
            self.row_norm[i] = dot(a, a).sqrt().max(1e-300);
        }
        self.row_norm[i]
    }

    #[inline(always)]
    fn finish(&mut self, nq: usize, status: QpStatus, iterations: usize) -> QpOutcome {
        if status == QpStatus::Solved {
            self.warm[..nq].copy_from_slice(&self.active[..nq]);
            self.n_warm = nq;
        } else {
            self.n_warm = 0;
        }
        QpOutcome { status, iterations }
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
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, the only feature `solve_avx2` is compiled for.
            return Ok(unsafe { self.solve_avx2(qp, x) });
        }
        Ok(self.solve_body(qp, x))
    }

    fn name(&self) -> &'static str {
        "dual-active-set"
    }
}

impl DualActiveSetSolver {
    /// [`DualActiveSetSolver::solve_body`] compiled for AVX2 (the default x86-64 target is
    /// SSE2 only): the same operations in the same order on 4-wide vectors, chosen at run time.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2(&mut self, qp: &QpProblem, x: &mut [f64]) -> QpOutcome {
        self.solve_body(qp, x)
    }

    /// The solve on a problem of the solver's dimensions.
    #[inline(always)]
    fn solve_body(&mut self, qp: &QpProblem, x: &mut [f64]) -> QpOutcome {
        let (n, m) = (self.n, self.m);
        if !self.factor(&qp.h) {
            return self.finish(0, QpStatus::NumericalError, 0);
        }
        // ĝ = L⁻¹ g; the start is the minimum on the previous active set (warm) or the
        // unconstrained minimum −H⁻¹g = −L⁻ᵀ ĝ (cold).
        Self::solve_l(&self.linvt, &self.profile, n, &qp.g, &mut self.gl);
        self.is_active.fill(false);
        self.row_norm.fill(f64::NAN);
        if !self.warm_start {
            self.n_warm = 0;
        }
        let mut nq = self.warm_start_from_previous(qp, x);
        let mut iterations = 0usize;
        loop {
            // Step 1: the most violated constraint (relative to its row norm).
            let mut p = usize::MAX;
            let mut worst = -self.tolerance;
            for i in 0..m {
                let ax = dot(qp.a_row(i), x);
                if !self.is_active[i] && ax > qp.upper[i] {
                    let s = (qp.upper[i] - ax) / self.row_norm(qp, i);
                    if s < worst {
                        worst = s;
                        p = i;
                    }
                }
                if !self.is_active[m + i] && ax < qp.lower[i] {
                    let s = (ax - qp.lower[i]) / self.row_norm(qp, i);
                    if s < worst {
                        worst = s;
                        p = m + i;
                    }
                }
            }
            if p == usize::MAX {
                return self.finish(nq, QpStatus::Solved, iterations);
            }
            let bp = Self::constraint(qp, m, p, &mut self.np);
            Self::solve_l(&self.linvt, &self.profile, n, &self.np, &mut self.v);
            let vn = dot(&self.v, &self.v).sqrt();
            let mut sp = dot(&self.np, x) - bp;
            let mut up = 0.0;
            // Step 2: move until p is active, dropping constraints whose multiplier hits 0.
            loop {
                iterations += 1;
                if iterations > self.max_iterations {
                    return self.finish(nq, QpStatus::MaxIterations, iterations);
                }
                // Primal direction z = L⁻ᵀ w (w: the part of L⁻¹ n_p outside the active
                // span) and the multipliers' rate rr = R⁻¹ Qᵀ L⁻¹ n_p.
                let wn = self.project(nq);
                self.solve_r(nq);
                // Dual step length t1 (a multiplier reaching zero) and primal t2.
                let (mut t1, mut drop) = (f64::INFINITY, usize::MAX);
                for k in 0..nq {
                    if self.rr[k] > 0.0 {
                        let t = self.u[k] / self.rr[k];
                        if t < t1 {
                            t1 = t;
                            drop = k;
                        }
                    }
                }
                let independent = wn > DEPENDENT * vn;
                let t2 = if independent {
                    -sp / (wn * wn)
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return self.finish(nq, QpStatus::Infeasible, iterations);
                }
                for k in 0..nq {
                    self.u[k] -= t * self.rr[k];
                }
                up += t;
                if t2.is_infinite() {
                    // Dual step only.
                    self.remove(drop, nq);
                    nq -= 1;
                    continue;
                }
                Self::solve_lt(&self.linv, &self.profile, n, &self.w, &mut self.z);
                axpy(t, &self.z, x);
                if t2 <= t1 {
                    // Full step: p becomes active.
                    if nq == n {
                        return self.finish(nq, QpStatus::NumericalError, iterations);
                    }
                    self.append(nq, wn);
                    self.active[nq] = p;
                    self.u[nq] = up;
                    self.is_active[p] = true;
                    nq += 1;
                    break;
                }
                // Partial step: drop and retry with p.
                self.remove(drop, nq);
                nq -= 1;
                sp = dot(&self.np, x) - bp;
            }
        }
    }
}

impl SizedQpSolver for DualActiveSetSolver {
    fn for_dimensions(n_vars: usize, n_rows: usize) -> Self {
        DualActiveSetSolver::new(n_vars, n_rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PatternGenerator, VelocityCommand, WalkConfig, mpc::HerdtMpc};

    /// The portable build and the run-time selected one (AVX2 where the CPU has it) give the
    /// same solutions on the walking QPs.
    #[test]
    fn portable_and_dispatched_builds_agree() {
        let mut pg =
            HerdtMpc::<DualActiveSetSolver>::standing(WalkConfig::default(), 0.0, 0.0, 0.0)
                .unwrap();
        pg.set_command(VelocityCommand::new(0.25, 0.05, 0.2))
            .unwrap();
        let (n, m) = WalkConfig::default().qp_dimensions();
        let (mut a, mut b) = (
            DualActiveSetSolver::new(n, m),
            DualActiveSetSolver::new(n, m),
        );
        let (mut xa, mut xb) = (vec![0.0; n], vec![0.0; n]);
        let mut last = 0;
        let mut compared = 0;
        for _ in 0..6000 {
            let it = pg.tick().unwrap().status.iterations;
            if it == last {
                continue;
            }
            last = it;
            let qp = pg.last_qp();
            let oa = a.solve(qp, &mut xa).unwrap();
            let ob = b.solve_body(qp, &mut xb);
            assert_eq!(oa, ob);
            for (u, v) in xa.iter().zip(&xb) {
                assert!((u - v).abs() <= 1e-12 * (1.0 + u.abs()));
            }
            compared += 1;
        }
        assert!(compared > 50);
    }
}
