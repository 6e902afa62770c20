//! The HQP active-set method over the whole hierarchy (Escande, Mansard & Wieber 2014, Alg. 3–4)
//! on a hierarchical complete orthogonal decomposition (HCOD, Sec. 3), with an allocation-free
//! workspace.
//!
//! Notation. Active rows of level k (equalities, and inequalities saturated at or pushed beyond one
//! bound) form `A_k x ≈ b_k`. One orthogonal `Q = H_0 H_1 ⋯ H_{R-1}` (Householder reflectors
//! applied from the right) and per-level left transforms `W_k` give
//! `W_kᵀ A_k Q = [N_k  T_k  0; N⁰_k  0  0]` with `T_k` triangular of full rank `r_k` (Eq. 19–20),
//! so the lexicographic least-squares solution of the equality problem (eHQP) is one triangular
//! solve per level in `y = Qᵀx` (Eq. 23) and the lexicographic multipliers are triangular solves
//! backwards through the levels (Eq. 31–33). A virtual last level `x ≈ 0` makes the solution the
//! least-norm one among the lexicographic optima.

use super::kernels::{apply_householder, apply_householder_tail_norm, axpy, dot, make_householder};
use super::{HqpError, Level, RowKind, Settings};

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Every level holds its lexicographically optimal violation.
    Optimal,
    /// The first (hard) level cannot be satisfied: its violation was minimised, and the lower
    /// levels were optimised among its minimisers. `level` is that level's index (0).
    Infeasible { level: usize },
    /// [`Settings::max_iterations`] eHQP solves were spent; `x` is the last primal iterate, which
    /// keeps every inactive inequality satisfied.
    IterationLimit,
}

/// Per-level result.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelReport {
    /// `Σ_i dist(a_i·x, [l_i, u_i])²` over the rows of the level at the returned `x`.
    pub violation_sq: f64,
    /// Indices (in push order) of the level's rows in the final active set: every equality, and
    /// every inequality held at one of its bounds or violated.
    pub active_rows: Vec<usize>,
}

/// The result of [`Workspace::solve`], owned by the workspace and overwritten by the next solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The lexicographic optimum (least-norm among the optima; damped if damping > 0).
    pub x: Vec<f64>,
    /// Optimal, first level infeasible, or iteration limit.
    pub status: Status,
    /// eHQP solves (active-set iterations), the initial one included.
    pub iterations: usize,
    /// One report per level, in priority order.
    pub levels: Vec<LevelReport>,
}

impl Solution {
    /// The squared violation of every level, in priority order.
    pub fn violations(&self) -> impl Iterator<Item = f64> + '_ {
        self.levels.iter().map(|l| l.violation_sq)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RowState {
    Inactive,
    Lower,
    Upper,
    Equal,
}

impl RowState {
    /// +1 for an upper bound (a correct multiplier is ≥ 0), −1 for a lower bound, 0 otherwise.
    fn sign(self) -> f64 {
        match self {
            RowState::Upper => 1.0,
            RowState::Lower => -1.0,
            _ => 0.0,
        }
    }
}

/// The HCOD block of one level (Eq. 19), stored row-major.
#[derive(Debug, Clone)]
struct Factor {
    cap: usize,
    /// Active rows, rank, first column of the level's block `Y_k` in `y`.
    m: usize,
    rank: usize,
    offset: usize,
    /// Whether `W_k` has reflectors (`m > r > 0`); then `T_k` is upper, else lower triangular.
    left_qr: bool,
    /// Local row index of each active row, in factor order.
    act: Vec<usize>,
    /// `W_kᵀ A_k Q`, `cap × n`.
    t: Vec<f64>,
    /// `W_kᵀ b_k`.
    tgt: Vec<f64>,
    /// Reflector j of `W_k` in `wv[j*cap ..][.. m-j]`.
    wv: Vec<f64>,
    wbeta: Vec<f64>,
    /// Residual `W_kᵀ(A_k x* − b_k)` of the eHQP solution.
    res: Vec<f64>,
    /// Scratch: residuals or multipliers in factor (active) order.
    mult: Vec<f64>,
    /// Remaining squared norms and rank thresholds of the row-pivoted LQ.
    rem: Vec<f64>,
    thr: Vec<f64>,
}

impl Factor {
    fn new(n: usize, cap: usize) -> Self {
        Self {
            cap,
            m: 0,
            rank: 0,
            offset: 0,
            left_qr: false,
            act: vec![0; cap],
            t: vec![0.0; cap * n],
            tgt: vec![0.0; cap],
            wv: vec![0.0; cap * cap.min(n)],
            wbeta: vec![0.0; cap.min(n)],
            res: vec![0.0; cap],
            mult: vec![0.0; cap],
            rem: vec![0.0; cap],
            thr: vec![0.0; cap],
        }
    }

    fn swap_rows(&mut self, a: usize, b: usize, n: usize) {
        let (lo, hi) = (a.min(b), a.max(b));
        let (first, second) = self.t.split_at_mut(hi * n);
        first[lo * n..(lo + 1) * n].swap_with_slice(&mut second[..n]);
        self.tgt.swap(a, b);
        self.act.swap(a, b);
        self.rem.swap(a, b);
        self.thr.swap(a, b);
    }

    /// `v ← W_k v` on `v[..m]` (from the transformed to the active-row order).
    fn apply_w(&self, v: &mut [f64]) {
        if !self.left_qr {
            return;
        }
        for j in (0..self.rank).rev() {
            let len = self.m - j;
            apply_householder(
                &self.wv[j * self.cap..j * self.cap + len],
                self.wbeta[j],
                &mut v[j..self.m],
            );
        }
    }
}

/// Everything the solver needs, sized once by [`Workspace::new`]; [`Workspace::solve`] on levels
/// within that size allocates nothing.
#[derive(Debug, Clone)]
pub struct Workspace {
    n: usize,
    caps: Vec<usize>,
    base: Vec<usize>,
    state: Vec<RowState>,
    locked: Vec<bool>,
    ax: Vec<f64>,
    ax_star: Vec<f64>,
    unlocked: Vec<usize>,
    factors: Vec<Factor>,
    hv: Vec<f64>,
    hbeta: Vec<f64>,
    total_rank: usize,
    y: Vec<f64>,
    x: Vec<f64>,
    xs: Vec<f64>,
    g: Vec<f64>,
    colbuf: Vec<f64>,
    gram: Vec<f64>,
    rhs: Vec<f64>,
    warm_rows: Vec<usize>,
    warm_levels: usize,
    warm_valid: bool,
    solution: Solution,
    spare: Vec<LevelReport>,
}

impl Workspace {
    /// A workspace for `n_vars` variables and up to `max_rows_per_level.len()` levels, level k
    /// holding at most `max_rows_per_level[k]` rows.
    pub fn new(n_vars: usize, max_rows_per_level: &[usize]) -> Self {
        let n = n_vars;
        let caps = max_rows_per_level.to_vec();
        let mut base = Vec::with_capacity(caps.len());
        let mut total = 0;
        for &c in &caps {
            base.push(total);
            total += c;
        }
        let max_cap = caps.iter().copied().max().unwrap_or(0);
        let spare = (0..caps.len())
            .map(|_| LevelReport {
                violation_sq: 0.0,
                active_rows: Vec::with_capacity(max_cap),
            })
            .collect();
        Self {
            n,
            factors: caps.iter().map(|&c| Factor::new(n, c)).collect(),
            unlocked: vec![0; caps.len()],
            warm_rows: vec![0; caps.len()],
            solution: Solution {
                x: vec![0.0; n],
                status: Status::Optimal,
                iterations: 0,
                levels: Vec::with_capacity(caps.len()),
            },
            caps,
            base,
            state: vec![RowState::Inactive; total],
            locked: vec![false; total],
            ax: vec![0.0; total],
            ax_star: vec![0.0; total],
            hv: vec![0.0; n * n],
            hbeta: vec![0.0; n],
            total_rank: 0,
            y: vec![0.0; n],
            x: vec![0.0; n],
            xs: vec![0.0; n],
            g: vec![0.0; n],
            colbuf: vec![0.0; n],
            gram: vec![0.0; n * n],
            rhs: vec![0.0; n],
            warm_levels: 0,
            warm_valid: false,
            spare,
        }
    }

    /// Number of variables the workspace was sized for.
    pub fn n_vars(&self) -> usize {
        self.n
    }

    /// Forgets the previous active set: the next solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.warm_valid = false;
    }

    /// The result of the last solve.
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Solves the lexicographic hierarchy `levels[0] ≺ levels[1] ≺ …` (level 0 has the highest
    /// priority). Warm-starts from the previous call's active set when the number of levels and
    /// of rows per level match and [`Settings::warm_start`] is on.
    pub fn solve(&mut self, levels: &[Level], settings: &Settings) -> Result<&Solution, HqpError> {
        settings.validate()?;
        let p = levels.len();
        if p > self.caps.len() {
            return Err(HqpError::TooManyLevels {
                capacity: self.caps.len(),
                got: p,
            });
        }
        for (k, level) in levels.iter().enumerate() {
            if level.n_vars() != self.n {
                return Err(HqpError::LevelVariables {
                    level: k,
                    expected: self.n,
                    got: level.n_vars(),
                });
            }
            if level.rows() > self.caps[k] {
                return Err(HqpError::LevelTooLarge {
                    level: k,
                    rows: level.rows(),
                    capacity: self.caps[k],
                });
            }
        }
        let warm = settings.warm_start
            && self.warm_valid
            && self.warm_levels == p
            && levels
                .iter()
                .zip(&self.warm_rows)
                .all(|(l, &r)| l.rows() == r);
        for (k, level) in levels.iter().enumerate() {
            for i in 0..level.rows() {
                let g = self.base[k] + i;
                let (lo, up) = (level.lower(i), level.upper(i));
                self.state[g] = match level.kind(i) {
                    RowKind::Equality => RowState::Equal,
                    _ if !warm => RowState::Inactive,
                    _ => match self.state[g] {
                        RowState::Upper if up.is_finite() => RowState::Upper,
                        RowState::Lower if lo.is_finite() => RowState::Lower,
                        _ => RowState::Inactive,
                    },
                };
            }
        }

        let (status, iterations) = self.run(levels, settings);

        for (k, level) in levels.iter().enumerate() {
            self.warm_rows[k] = level.rows();
        }
        self.warm_levels = p;
        self.warm_valid = true;
        self.report(levels, settings, status, iterations);
        Ok(&self.solution)
    }

    fn report(&mut self, levels: &[Level], settings: &Settings, status: Status, iterations: usize) {
        let p = levels.len();
        let sol = &mut self.solution;
        while sol.levels.len() > p {
            if let Some(r) = sol.levels.pop() {
                self.spare.push(r);
            }
        }
        while sol.levels.len() < p {
            match self.spare.pop() {
                Some(r) => sol.levels.push(r),
                None => break,
            }
        }
        sol.x.copy_from_slice(&self.x);
        sol.iterations = iterations;
        let mut first_infeasible = false;
        for (k, (level, rep)) in levels.iter().zip(sol.levels.iter_mut()).enumerate() {
            rep.active_rows.clear();
            let mut v2 = 0.0;
            let mut worst = 0.0f64;
            for i in 0..level.rows() {
                let v = level.violation(i, level.dot(i, &self.x));
                v2 += v * v;
                worst = worst.max(v / level.norm(i).max(1.0));
                if self.state[self.base[k] + i] != RowState::Inactive {
                    rep.active_rows.push(i);
                }
            }
            rep.violation_sq = v2;
            if k == 0 && worst > 1e3 * settings.primal_tolerance {
                first_infeasible = true;
            }
        }
        sol.status = match status {
            Status::Optimal if first_infeasible => Status::Infeasible { level: 0 },
            s => s,
        };
    }

    /// The active-set loop (Alg. 3): primal steps towards the eHQP solution, adding blocking rows,
    /// then the lexicographic dual check, removing one wrongly signed row at a time.
    fn run(&mut self, levels: &[Level], settings: &Settings) -> (Status, usize) {
        let p = levels.len();
        let ptol = settings.primal_tolerance;
        let mut iterations = 1;
        self.factorize(levels, 0, settings);
        self.compose_x();
        self.x.copy_from_slice(&self.xs);
        // Slack-feasible start: every row violated at x joins the active set at its violated bound.
        let mut dirty = p;
        for (k, level) in levels.iter().enumerate() {
            for i in 0..level.rows() {
                let g = self.base[k] + i;
                if self.state[g] != RowState::Inactive {
                    continue;
                }
                let s = level.dot(i, &self.x);
                self.ax[g] = s;
                let tol = ptol * level.norm(i).max(1.0);
                if s > level.upper(i) + tol {
                    self.state[g] = RowState::Upper;
                    dirty = dirty.min(k);
                } else if s < level.lower(i) - tol {
                    self.state[g] = RowState::Lower;
                    dirty = dirty.min(k);
                }
            }
        }
        loop {
            if dirty < p {
                if iterations >= settings.max_iterations {
                    return (Status::IterationLimit, iterations);
                }
                self.factorize(levels, dirty, settings);
                self.compose_x();
                iterations += 1;
            }
            // Primal step x → x*, stopped by the first inactive row it would violate.
            let mut tau = 1.0;
            let mut block = None;
            for (k, level) in levels.iter().enumerate() {
                for i in 0..level.rows() {
                    let g = self.base[k] + i;
                    if self.state[g] != RowState::Inactive {
                        continue;
                    }
                    let (lo, up) = (level.lower(i), level.upper(i));
                    if !(lo.is_finite() || up.is_finite()) {
                        continue;
                    }
                    let s = self.ax[g];
                    let s1 = level.dot(i, &self.xs);
                    self.ax_star[g] = s1;
                    let tol = ptol * level.norm(i).max(1.0);
                    let (t, st) = if s1 > up + tol && s1 > s {
                        (((up - s) / (s1 - s)).max(0.0), RowState::Upper)
                    } else if s1 < lo - tol && s1 < s {
                        (((lo - s) / (s1 - s)).max(0.0), RowState::Lower)
                    } else {
                        continue;
                    };
                    if t < tau {
                        tau = t;
                        block = Some((k, g, st));
                    }
                }
            }
            if let Some((k, g, st)) = block {
                for (xi, xsi) in self.x.iter_mut().zip(&self.xs) {
                    *xi += tau * (xsi - *xi);
                }
                for (q, state) in self.state.iter().enumerate() {
                    if *state == RowState::Inactive {
                        self.ax[q] += tau * (self.ax_star[q] - self.ax[q]);
                    }
                }
                self.state[g] = st;
                dirty = k;
                continue;
            }
            self.x.copy_from_slice(&self.xs);
            for (q, state) in self.state.iter().enumerate() {
                if *state == RowState::Inactive {
                    self.ax[q] = self.ax_star[q];
                }
            }
            match self.dual_check(levels, settings) {
                Some((k, i)) => {
                    let g = self.base[k] + i;
                    self.state[g] = RowState::Inactive;
                    self.ax[g] = levels[k].dot(i, &self.x);
                    self.ax_star[g] = self.ax[g];
                    dirty = k;
                }
                None => return (Status::Optimal, iterations),
            }
        }
    }

    /// `x* = Q y`.
    fn compose_x(&mut self) {
        let n = self.n;
        let r = self.total_rank;
        self.xs[..r].copy_from_slice(&self.y[..r]);
        self.xs[r..].fill(0.0);
        for p in (0..r).rev() {
            apply_householder(
                &self.hv[p * n + p..(p + 1) * n],
                self.hbeta[p],
                &mut self.xs[p..],
            );
        }
    }

    /// Recomputes the HCOD and the eHQP solution `y` of levels `from..` (the blocks of the levels
    /// above `from` do not depend on the rows below and are kept).
    fn factorize(&mut self, levels: &[Level], from: usize, settings: &Settings) {
        let n = self.n;
        let Workspace {
            factors,
            hv,
            hbeta,
            y,
            state,
            base,
            colbuf,
            gram,
            rhs,
            ..
        } = self;
        let mut c = if from == 0 {
            0
        } else {
            factors[from - 1].offset + factors[from - 1].rank
        };
        let rtol2 = settings.rank_tolerance * settings.rank_tolerance;
        for (k, level) in levels.iter().enumerate().skip(from) {
            let f = &mut factors[k];
            f.offset = c;
            let mut m = 0;
            for i in 0..level.rows() {
                let st = state[base[k] + i];
                if st == RowState::Inactive {
                    continue;
                }
                f.act[m] = i;
                f.t[m * n..(m + 1) * n].copy_from_slice(level.row(i));
                f.tgt[m] = if st == RowState::Upper {
                    level.upper(i)
                } else {
                    level.lower(i)
                };
                let s = level.norm(i).max(1.0);
                f.thr[m] = rtol2 * s * s;
                m += 1;
            }
            f.m = m;
            // Project onto the null space of the levels above: rows ← rows·Q_{<k}.
            for p in 0..c {
                let b = hbeta[p];
                if b == 0.0 {
                    continue;
                }
                let v = &hv[p * n + p..(p + 1) * n];
                for s in 0..m {
                    apply_householder(v, b, &mut f.t[s * n + p..(s + 1) * n]);
                }
            }
            for s in 0..m {
                let r = &f.t[s * n + c..(s + 1) * n];
                f.rem[s] = dot(r, r);
            }
            // Row-pivoted LQ of the projected rows: Householders from the right (new columns of Q).
            let mut r = 0;
            while r < m && c + r < n {
                let mut best = None;
                let mut bv = 0.0;
                for s in r..m {
                    if f.rem[s] > f.thr[s] && f.rem[s] > bv {
                        bv = f.rem[s];
                        best = Some(s);
                    }
                }
                let Some(s) = best else { break };
                if s != r {
                    f.swap_rows(r, s, n);
                }
                let col = c + r;
                let v = &mut hv[col * n + col..(col + 1) * n];
                v.copy_from_slice(&f.t[r * n + col..(r + 1) * n]);
                let (beta, alpha) = make_householder(v);
                hbeta[col] = beta;
                f.t[r * n + col] = alpha;
                f.t[r * n + col + 1..(r + 1) * n].fill(0.0);
                let v = &hv[col * n + col..(col + 1) * n];
                for s in r + 1..m {
                    f.rem[s] = if beta == 0.0 {
                        let row = &f.t[s * n + col + 1..(s + 1) * n];
                        dot(row, row)
                    } else {
                        apply_householder_tail_norm(v, beta, &mut f.t[s * n + col..(s + 1) * n])
                    };
                }
                r += 1;
            }
            f.rank = r;
            for s in r..m {
                f.t[s * n + c + r..(s + 1) * n].fill(0.0);
            }
            f.left_qr = m > r && r > 0;
            if f.left_qr {
                left_qr(f, n, c, colbuf);
            }
            solve_level(f, n, y, settings.damping, gram, rhs);
            c += r;
        }
        self.total_rank = c;
    }

    /// Lexicographic multipliers (Eq. 31–33): level by level, the multipliers of every active row
    /// at or above that level for that level's objective (the virtual least-norm level last).
    /// A row's sign is decided by the first level that gives it a non-zero multiplier; the most
    /// wrongly signed row of the first level that finds one is returned, to be removed.
    fn dual_check(&mut self, levels: &[Level], settings: &Settings) -> Option<(usize, usize)> {
        let n = self.n;
        let p = levels.len();
        let dtol = settings.dual_tolerance;
        for (k, level) in levels.iter().enumerate() {
            self.unlocked[k] = 0;
            for i in 0..level.rows() {
                let g = self.base[k] + i;
                self.locked[g] = false;
                if matches!(self.state[g], RowState::Upper | RowState::Lower) {
                    self.unlocked[k] += 1;
                }
            }
        }
        for k in 0..=p {
            let mut cand: Option<(f64, usize, usize)> = None;
            if k < p {
                let f = &mut self.factors[k];
                let m = f.m;
                let mut mult = std::mem::take(&mut f.mult);
                mult[..m].copy_from_slice(&f.res[..m]);
                f.apply_w(&mut mult);
                f.mult = mult;
                judge(
                    f,
                    k,
                    &levels[k],
                    self.base[k],
                    &self.state,
                    &mut self.locked,
                    &mut self.unlocked,
                    dtol,
                    &mut cand,
                );
            }
            if let Some(jmin) = (0..k.min(p)).find(|&j| self.unlocked[j] > 0) {
                // Gradient of level k's objective in y coordinates.
                if k < p {
                    let f = &self.factors[k];
                    let c = f.offset;
                    self.g[..c].fill(0.0);
                    for s in 0..f.m {
                        let w = f.res[s];
                        if w != 0.0 {
                            axpy(w, &f.t[s * n..s * n + c], &mut self.g[..c]);
                        }
                    }
                } else {
                    let c = self.total_rank;
                    self.g[..c].copy_from_slice(&self.y[..c]);
                }
                for j in (jmin..k).rev() {
                    let f = &mut self.factors[j];
                    back_substitute(f, n, &mut self.g);
                    judge(
                        f,
                        j,
                        &levels[j],
                        self.base[j],
                        &self.state,
                        &mut self.locked,
                        &mut self.unlocked,
                        dtol,
                        &mut cand,
                    );
                }
            }
            if let Some((_, j, i)) = cand {
                return Some((j, i));
            }
        }
        None
    }
}

/// Left QR of the level's `m × r` block (columns `c..c+r`): `W_kᵀ [L; B] = [R; 0]`, applied to the
/// whole rows and to the targets, so the dependent rows are zero in the level's own columns.
fn left_qr(f: &mut Factor, n: usize, c: usize, colbuf: &mut [f64]) {
    let (m, r, cap) = (f.m, f.rank, f.cap);
    let w = c + r;
    for j in 0..r {
        let col = c + j;
        let len = m - j;
        let v = &mut f.wv[j * cap..j * cap + len];
        for (i, vi) in v.iter_mut().enumerate() {
            *vi = f.t[(j + i) * n + col];
        }
        let (beta, alpha) = make_householder(v);
        f.wbeta[j] = beta;
        if beta != 0.0 {
            let v = &f.wv[j * cap..j * cap + len];
            let acc = &mut colbuf[..w];
            acc.fill(0.0);
            let mut st = 0.0;
            for (i, &vi) in v.iter().enumerate() {
                axpy(vi, &f.t[(j + i) * n..(j + i) * n + w], acc);
                st += vi * f.tgt[j + i];
            }
            for (i, &vi) in v.iter().enumerate() {
                axpy(-beta * vi, acc, &mut f.t[(j + i) * n..(j + i) * n + w]);
                f.tgt[j + i] -= beta * vi * st;
            }
        }
        f.t[j * n + col] = alpha;
        for i in 1..len {
            f.t[(j + i) * n + col] = 0.0;
        }
    }
}

/// The level's part `y[c..c+r]` of the eHQP solution (Eq. 23) and its residual `W_kᵀ(A x − b)`:
/// zero on the `r` pivot rows (undamped), fixed by the higher levels on the dependent rows.
fn solve_level(
    f: &mut Factor,
    n: usize,
    y: &mut [f64],
    damping: f64,
    gram: &mut [f64],
    rhs: &mut [f64],
) {
    let (m, r, c) = (f.m, f.rank, f.offset);
    if damping > 0.0 && r > 0 {
        // min ‖T z − s‖² + μ²‖z‖², s = b − N y_prev, by Cholesky of TᵀT + μ²I (r × r).
        for s in 0..r {
            rhs[s] = f.tgt[s] - dot(&f.t[s * n..s * n + c], &y[..c]);
        }
        let mu2 = damping * damping;
        for a in 0..r {
            for b in 0..=a {
                let mut acc = if a == b { mu2 } else { 0.0 };
                for s in 0..r {
                    acc += f.t[s * n + c + a] * f.t[s * n + c + b];
                }
                gram[a * r + b] = acc;
            }
        }
        // z_rhs = Tᵀ s
        for a in 0..r {
            let mut acc = 0.0;
            for s in 0..r {
                acc += f.t[s * n + c + a] * rhs[s];
            }
            y[c + a] = acc;
        }
        for a in 0..r {
            for b in 0..=a {
                let mut acc = gram[a * r + b];
                for q in 0..b {
                    acc -= gram[a * r + q] * gram[b * r + q];
                }
                gram[a * r + b] = if a == b {
                    acc.max(f64::MIN_POSITIVE).sqrt()
                } else {
                    acc / gram[b * r + b]
                };
            }
        }
        for a in 0..r {
            let mut acc = y[c + a];
            for q in 0..a {
                acc -= gram[a * r + q] * y[c + q];
            }
            y[c + a] = acc / gram[a * r + a];
        }
        for a in (0..r).rev() {
            let mut acc = y[c + a];
            for q in a + 1..r {
                acc -= gram[q * r + a] * y[c + q];
            }
            y[c + a] = acc / gram[a * r + a];
        }
        for s in 0..r {
            f.res[s] = dot(&f.t[s * n + c..s * n + c + r], &y[c..c + r]) - rhs[s];
        }
    } else if f.left_qr {
        for s in (0..r).rev() {
            let acc = dot(&f.t[s * n..s * n + c], &y[..c])
                + dot(&f.t[s * n + c + s + 1..s * n + c + r], &y[c + s + 1..c + r]);
            y[c + s] = (f.tgt[s] - acc) / f.t[s * n + c + s];
            f.res[s] = 0.0;
        }
    } else {
        for s in 0..r {
            let acc = dot(&f.t[s * n..s * n + c + s], &y[..c + s]);
            y[c + s] = (f.tgt[s] - acc) / f.t[s * n + c + s];
            f.res[s] = 0.0;
        }
    }
    for s in r..m {
        f.res[s] = dot(&f.t[s * n..s * n + c], &y[..c]) - f.tgt[s];
    }
}

/// Multipliers of level j's active rows cancelling the level-j block of the gradient `g`
/// (`T_jᵀ λ̃ = −g_j`, dependent rows get 0), then `g ← g + (W_jᵀA_jQ)ᵀ λ̃`; `f.mult = W_j λ̃`.
fn back_substitute(f: &mut Factor, n: usize, g: &mut [f64]) {
    let (m, r, c) = (f.m, f.rank, f.offset);
    f.mult[r..m].fill(0.0);
    if f.left_qr {
        for s in 0..r {
            let lt = -g[c + s] / f.t[s * n + c + s];
            f.mult[s] = lt;
            axpy(lt, &f.t[s * n..s * n + c], &mut g[..c]);
            axpy(lt, &f.t[s * n + c + s..s * n + c + r], &mut g[c + s..c + r]);
        }
    } else {
        for s in (0..r).rev() {
            let lt = -g[c + s] / f.t[s * n + c + s];
            f.mult[s] = lt;
            axpy(lt, &f.t[s * n..s * n + c + s + 1], &mut g[..c + s + 1]);
        }
    }
    let mut mult = std::mem::take(&mut f.mult);
    f.apply_w(&mut mult);
    f.mult = mult;
}

/// Sign test of the multipliers in `f.mult` for level j's unlocked inequality rows: a clearly
/// positive one locks the row (it now matters to a higher level), a clearly negative one is a
/// candidate for removal (the most negative wins).
#[allow(clippy::too_many_arguments)]
fn judge(
    f: &Factor,
    j: usize,
    level: &Level,
    base: usize,
    state: &[RowState],
    locked: &mut [bool],
    unlocked: &mut [usize],
    dtol: f64,
    cand: &mut Option<(f64, usize, usize)>,
) {
    for s in 0..f.m {
        let i = f.act[s];
        let g = base + i;
        let sign = state[g].sign();
        if sign == 0.0 || locked[g] {
            continue;
        }
        let scale = level.norm(i).max(1.0);
        let v = sign * f.mult[s] / scale;
        if v > dtol {
            locked[g] = true;
            unlocked[j] -= 1;
        } else if v < -dtol && cand.is_none_or(|(best, _, _)| v < best) {
            *cand = Some((v, j, i));
        }
    }
}
