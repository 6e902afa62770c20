//! The HQP active-set method over the whole hierarchy (Escande, Mansard & Wieber 2014, Alg. 3–4)
//! on a hierarchical complete orthogonal decomposition (HCOD, Sec. 3), with an allocation-free
//! workspace.
//!
//! Notation. Active rows of level k (equalities, and inequalities saturated at or pushed beyond one
//! bound) form `A_k x ≈ b_k`. Level k works in an orthonormal basis `Z_{k−1}` of the null space of
//! the active rows above: a row-pivoted LQ with Householder reflectors from the right and a left
//! transform `W_k` give `W_kᵀ A_k Z_{k−1} H_k = [T_k 0; 0 0]` with `T_k` triangular of full rank
//! `r_k` (the HCOD of Eq. 19–20, with `Y_k = Z_{k−1} H_k[:, :r_k]`, `Z_k = Z_{k−1} H_k[:, r_k:]`),
//! so the lexicographic least-squares solution of the equality problem (eHQP) is one triangular
//! solve per level (Eq. 23) and the lexicographic multipliers are triangular solves backwards
//! through the levels, `T_jᵀ λ̃_j = −Y_jᵀ(∇f_k + Σ_{i>j} A_iᵀ λ_i)` (Eq. 31–33). A virtual last
//! level `x ≈ 0` makes the solution the least-norm one among the lexicographic optima.
//!
//! A level no taller than its free dimensions is first factorised without row pivoting, in
//! panels of four reflectors applied together to the rows below (a blocked Householder LQ), as
//! long as each row is clearly independent of the rows before it (`|α| > 10³ · tol · max(‖a‖,
//! 1)`, a thousand times the rank threshold); the row-pivoted LQ takes over at the first one that
//! is not and decides the rank from there.
//!
//! A level with at least as many active rows as free dimensions and clearly full column rank is
//! factorised by a column-pivoted QR, `W_kᵀ A_k Z_{k−1} Π = [R; 0]`, with the permutation stored as
//! swap reflectors in `H_k` (so `T_k = R`, `Z_k` is empty and the rest is unchanged).
//!
//! Cold start. The most violated row of the highest level enters, one at a time with full steps
//! (a dual start). When level 1 is of full column rank over the null space `Z_0` of level 0's
//! equalities, level 0's active inequality rows under level 1's objective are first guessed by
//! the dual active-set method on a least-distance problem ([`super::cold_start`]) and enter in
//! one factorisation; the loop then checks the guess like any other active set. With two levels
//! the guess's point, when it satisfies the KKT conditions of (level 0 hard, level 1's squared
//! violation) checked on the rows themselves, is the unique lexicographic optimum and the solve
//! ends there, without the second factorisation (`Workspace::guess_is_optimal`); there the
//! guess works on a basis of `ker` of level 0's equalities by elimination (the LU of their
//! transpose with partial pivoting, [`super::cold_start::Elimination`]), not on the LQ's
//! orthonormal `Z_0`, and level 0 is factorised only when the loop goes on.
//!
//! HCOD update (Sec. 5). When one row enters level j and raises its rank, `Z_j` becomes
//! `(Z_j P)[:, 1..]` for the new reflector `P`, the next level's rows `a Z_j` follow by the same
//! reflector, and a tall level below keeps its QR through a rank-one update of `R` by plane
//! rotations (the leaving column rotated out; the rotations join `W`), its targets and `x_j` moving
//! by the one new column of `Y_j`: O(n f) per added row instead of refactorising the levels below.

use super::cold_start::{Elimination, Ldp};
use super::kernels::{
    add_combination, add_rows_times, apply_householder, apply_reflector_block4, apply_reflectors,
    apply_reflectors_rows, axpy, combination4, combination4_columns, copy_rows, dot,
    form_null_basis, householder_panel, make_householder, reflect_rows, rotate, shift_left,
    shift_rows,
};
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
    /// keeps every inactive inequality satisfied once the cold start's first phase (adding the
    /// rows violated at the eHQP solution) is over.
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

/// The HCOD block of one level (Eq. 19) in the level's own null-space coordinates, row-major with
/// row stride `n`.
#[derive(Debug, Clone)]
struct Factor {
    cap: usize,
    /// Active rows, rank, free dimension `f = n − Σ_{j<k} r_j` before the level.
    m: usize,
    rank: usize,
    free: usize,
    /// Whether `W_k` has reflectors (`m > r > 0`); then `T_k` is upper, else lower triangular.
    left_qr: bool,
    /// Whether `Z_{k−1}` is the identity (no rank above).
    z_identity: bool,
    /// Local row index of each active row, in factor order.
    act: Vec<usize>,
    /// `W_kᵀ A_k Z_{k−1} H_k = [T_k 0; 0 0]` (`m × f`).
    t: Vec<f64>,
    /// `W_kᵀ (b_k − A_k x_{k−1})`.
    tgt: Vec<f64>,
    /// Right reflectors `H_k` (reflector j on columns `j..f`, stored at `hv[j*n + j..]`).
    hv: Vec<f64>,
    hbeta: Vec<f64>,
    /// Reflector j of `W_k` in `wv[j*cap ..][.. m-j]`, `wn` of them (the rank when `W_k` was
    /// formed; a tall-level update lowers the rank but keeps them).
    wv: Vec<f64>,
    wbeta: Vec<f64>,
    wn: usize,
    /// Plane rotations applied to `W_kᵀ` after its reflectors (tall-level updates): rotation
    /// `g` mixes rows `gi[g]` and `gi[g] + 1` by `(gc[g], gs[g])`; `gn` of at most `gi.len()`.
    gi: Vec<usize>,
    gc: Vec<f64>,
    gs: Vec<f64>,
    gn: usize,
    /// Whether the level was factorised by the column-pivoted QR of a tall level (and updated
    /// since), and its column order: column c of `R` is column `perm[c]` of `A_k Z_{k−1}`.
    tall_qr: bool,
    perm: Vec<usize>,
    /// Set by the level above when this level's factorisation is current for the new
    /// `Z_{k−1}` (updated or unchanged): only the targets are recomputed.
    reuse: bool,
    /// With `reuse`: whether the targets were updated with the factorisation.
    tgt_current: bool,
    /// Whether `raw` holds `a_i Z_{k−1}` of every active row (false after a tall-level update,
    /// which does not form them, and for `Z_{k−1} = I`, whose rows are not kept).
    raw_current: bool,
    /// Scratch of the permutation's swap sequence.
    swap_cur: Vec<usize>,
    swap_at: Vec<usize>,
    /// Orthonormal basis `Z_{k−1}` (`n × f`) of the null space of the active rows above, and
    /// the solution `x_{k−1}` of the levels above.
    z: Vec<f64>,
    x_in: Vec<f64>,
    /// The level's coordinates `y_k` (length r).
    y: Vec<f64>,
    /// Residual `W_kᵀ(A_k x* − b_k)` of the eHQP solution.
    res: Vec<f64>,
    /// Scratch: residuals or multipliers in factor (active) order.
    mult: Vec<f64>,
    /// `a_i Z_{k−1}` of every active row `i` (slot `i*n`, length `free`), kept so that when the
    /// level above gains one pivot `Z_{k−1}` and these rows are updated by that one reflector
    /// instead of being recomputed; `use_raw` says they are current for this factorisation.
    raw: Vec<f64>,
    use_raw: bool,
    /// `(active rows, free dimensions)` of the last factorisation that found this level tall
    /// but rank-deficient: the next one of the same shape skips the QR attempt.
    tall_deficient: Option<(usize, usize)>,
    /// Remaining squared norms and rank thresholds of the row-pivoted LQ.
    rem: Vec<f64>,
    remref: Vec<f64>,
    thr: Vec<f64>,
    /// Cached LQ of the equality rows alone (valid while the levels above are unchanged within
    /// one solve).
    eq_valid: bool,
    eq_m: usize,
    eq_r: usize,
    eq_t: Vec<f64>,
    eq_tgt: Vec<f64>,
    eq_act: Vec<usize>,
    eq_rem: Vec<f64>,
    eq_remref: Vec<f64>,
    eq_thr: Vec<f64>,
    eq_hv: Vec<f64>,
    eq_hbeta: Vec<f64>,
}

impl Factor {
    fn new(n: usize, cap: usize) -> Self {
        let rmax = cap.min(n);
        Self {
            cap,
            m: 0,
            rank: 0,
            free: n,
            left_qr: false,
            z_identity: true,
            act: vec![0; cap],
            t: vec![0.0; cap * n],
            tgt: vec![0.0; cap],
            hv: vec![0.0; rmax * n],
            hbeta: vec![0.0; rmax],
            wv: vec![0.0; cap * rmax],
            wbeta: vec![0.0; rmax],
            wn: 0,
            // At most 3 f rotations per update while f falls from rmax: 3 rmax² / 2, capped at 16 n
            // (when full, the level is refactorised and the list restarts).
            gi: vec![0; (3 * rmax * rmax / 2).min(16 * n)],
            gc: vec![0.0; (3 * rmax * rmax / 2).min(16 * n)],
            gs: vec![0.0; (3 * rmax * rmax / 2).min(16 * n)],
            gn: 0,
            tall_qr: false,
            perm: vec![0; rmax],
            reuse: false,
            tgt_current: false,
            raw_current: false,
            swap_cur: vec![0; rmax],
            swap_at: vec![0; rmax],
            z: vec![0.0; n * n],
            x_in: vec![0.0; n],
            y: vec![0.0; rmax],
            res: vec![0.0; cap],
            mult: vec![0.0; cap],
            raw: vec![0.0; cap * n],
            use_raw: false,
            tall_deficient: None,
            rem: vec![0.0; cap],
            remref: vec![0.0; cap],
            thr: vec![0.0; cap],
            eq_valid: false,
            eq_m: 0,
            eq_r: 0,
            eq_t: vec![0.0; cap * n],
            eq_tgt: vec![0.0; cap],
            eq_act: vec![0; cap],
            eq_rem: vec![0.0; cap],
            eq_remref: vec![0.0; cap],
            eq_thr: vec![0.0; cap],
            eq_hv: vec![0.0; rmax * n],
            eq_hbeta: vec![0.0; rmax],
        }
    }

    fn swap_rows(&mut self, a: usize, b: usize, n: usize) {
        let (lo, hi) = (a.min(b), a.max(b));
        let (first, second) = self.t.split_at_mut(hi * n);
        first[lo * n..(lo + 1) * n].swap_with_slice(&mut second[..n]);
        self.tgt.swap(a, b);
        self.act.swap(a, b);
        self.rem.swap(a, b);
        self.remref.swap(a, b);
        self.thr.swap(a, b);
    }

    /// `v ← W_k v` on `v[..m]` (from the transformed to the active-row order).
    fn apply_w(&self, v: &mut [f64]) {
        if !self.left_qr {
            return;
        }
        for g in (0..self.gn).rev() {
            let (i, c, s) = (self.gi[g], self.gc[g], self.gs[g]);
            let (a, b) = (v[i], v[i + 1]);
            v[i] = c * a - s * b;
            v[i + 1] = s * a + c * b;
        }
        for j in (0..self.wn).rev() {
            let len = self.m - j;
            apply_householder(
                &self.wv[j * self.cap..j * self.cap + len],
                self.wbeta[j],
                &mut v[j..self.m],
            );
        }
    }

    /// `u[..f] ← H_kᵀ Z_{k−1}ᵀ v`; its first r entries are `Y_kᵀ v`.
    fn project(&self, n: usize, v: &[f64], u: &mut [f64]) {
        let f = self.free;
        if self.z_identity {
            u[..n].copy_from_slice(&v[..n]);
        } else {
            u[..f].fill(0.0);
            add_combination(&v[..n], &self.z, n, f, u);
        }
        apply_reflectors(&self.hv, n, &self.hbeta, self.rank, f, u, false);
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
    /// Rows the dual check may not remove in this solve (damped solves only): twice removed and
    /// blocking the very next primal step at once, the two-step cycle of a damped level whose
    /// active row sits just inside its bound (the damping pulls it in) while the step without
    /// it crosses the bound. Undamped solves leave such rows to the method (they do resolve).
    pinned: Vec<bool>,
    ax: Vec<f64>,
    ax_star: Vec<f64>,
    unlocked: Vec<usize>,
    factors: Vec<Factor>,

    x: Vec<f64>,
    xs: Vec<f64>,
    v: Vec<f64>,
    u: Vec<f64>,
    colmajor: Vec<f64>,
    gram: Vec<f64>,
    rhs: Vec<f64>,
    warm_rows: Vec<usize>,
    warm_levels: usize,
    warm_valid: bool,
    /// The previous solve's level data (rows, bounds, kinds), so levels that did not change keep
    /// their factorisation, and whether the factors match the previous final active set.
    prev_a: Vec<f64>,
    prev_lower: Vec<f64>,
    prev_upper: Vec<f64>,
    prev_kind: Vec<RowKind>,
    /// The revision of each level at the previous solve, so a level passed again unmodified is
    /// neither compared nor copied, and the revision whose rows `prev_*` hold (0: none; the copy
    /// is skipped with [`Settings::compare_level_data`] off).
    prev_revision: Vec<u64>,
    copy_revision: Vec<u64>,
    prev_settings: (f64, f64),
    factors_current: bool,
    /// Whether the last solve ended at the cold-start guess's point without refactorising
    /// ([`Self::guess_is_optimal`]): the factors do not match the final active set.
    factors_stale: bool,
    /// Whether factorisations are updated (tall levels, targets) when one row enters a level;
    /// `false` only in tests, which compare against refactorising.
    updates: bool,
    /// Tall-level updates done (for the tests).
    tall_updates: usize,
    solution: Solution,
    spare: Vec<LevelReport>,
    /// Scratch: one coefficient per row of a level (`Level::add_rows_to`).
    coef: Vec<f64>,
    /// The cold start's guess of level 0's active inequality rows ([`Ldp`]): its rows `g_i`,
    /// bounds, tolerances and level-0 row of each.
    ldp: Ldp,
    /// `FᵀF` and its factor `R` (`ldp_b`), `R⁻¹` (`ldp_zb`), `f × f` with stride `n`; the
    /// rows' transpose `Gᵀ` (stride `caps[0]`; first `Fᵀ`, stride `m_1`, then `C Z_0`, stride
    /// `n`).
    ldp_b: Vec<f64>,
    ldp_zb: Vec<f64>,
    ldp_gt: Vec<f64>,
    ldp_g: Vec<f64>,
    /// Level 1's active rows `F = A_1 Z_0` (stride `n`) and targets.
    ldp_f: Vec<f64>,
    ldp_t: Vec<f64>,
    ldp_lo: Vec<f64>,
    ldp_up: Vec<f64>,
    ldp_tol: Vec<f64>,
    ldp_row: Vec<usize>,
    /// Number of rows the last guess made active (`ldp.act[..guess_rows]`).
    guess_rows: usize,
    /// The cold start's basis of level 0's equalities by elimination (two levels), in place of
    /// the LQ's orthonormal `Z_0` while only the guess needs it; whether it may (`false` only in
    /// tests, which compare against the LQ's basis) and whether the last solve used it.
    elim: Elimination,
    eliminate: bool,
    eliminated: bool,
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
        let cap0 = caps.first().copied().unwrap_or(0);
        let cap1 = caps.get(1).copied().unwrap_or(0);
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
            pinned: vec![false; total],
            ax: vec![0.0; total],
            ax_star: vec![0.0; total],

            x: vec![0.0; n],
            xs: vec![0.0; n],
            v: vec![0.0; n],
            u: vec![0.0; n],
            colmajor: vec![0.0; max_cap * n],
            gram: vec![0.0; n * n],
            rhs: vec![0.0; n],
            warm_levels: 0,
            warm_valid: false,
            prev_a: vec![0.0; total * n],
            prev_lower: vec![0.0; total],
            prev_upper: vec![0.0; total],
            prev_kind: vec![RowKind::Equality; total],
            prev_revision: vec![0; max_rows_per_level.len()],
            copy_revision: vec![0; max_rows_per_level.len()],
            prev_settings: (0.0, 0.0),
            factors_current: false,
            factors_stale: false,
            guess_rows: 0,
            updates: true,
            tall_updates: 0,
            spare,
            coef: vec![0.0; max_cap],
            ldp: Ldp::new(n, cap0),
            ldp_b: vec![0.0; n * n],
            ldp_zb: vec![0.0; n * n],
            ldp_gt: vec![0.0; n * cap0.max(cap1)],
            ldp_f: vec![0.0; cap1 * n],
            ldp_t: vec![0.0; cap0.max(cap1)],
            ldp_g: vec![0.0; cap0 * n],
            ldp_lo: vec![0.0; cap0],
            ldp_up: vec![0.0; cap0],
            ldp_tol: vec![0.0; cap0],
            ldp_row: vec![0; cap0.max(cap1)],
            elim: Elimination::new(n, cap0),
            eliminate: true,
            eliminated: false,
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
    /// of rows per level match and [`Settings::warm_start`] is on; then the leading levels whose
    /// rows did not change keep their factorisation (a level passed again unmodified, or a
    /// clone of it, is recognised without comparing its data).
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

        let unchanged = self.unchanged_levels(levels, settings, warm);
        let (status, iterations) = self.run(levels, settings, warm, unchanged);
        self.factors_current = status != Status::IterationLimit && !self.factors_stale;

        for (k, level) in levels.iter().enumerate() {
            self.warm_rows[k] = level.rows();
        }
        self.warm_levels = p;
        self.warm_valid = true;
        self.report(levels, settings, status, iterations, self.factors_stale);
        Ok(&self.solution)
    }

    /// Fills the solution from `x` and the active set; `at_x`: `ax` already holds every row's
    /// `a·x` (the cold start that ended at the guess's point checked them all).
    fn report(
        &mut self,
        levels: &[Level],
        settings: &Settings,
        status: Status,
        iterations: usize,
        at_x: bool,
    ) {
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
            // `ax_star` as scratch (the next primal step recomputes it before reading it).
            let b = self.base[k];
            let ax = if at_x {
                &self.ax[b..b + level.rows()]
            } else {
                let ax = &mut self.ax_star[b..b + level.rows()];
                level.dot_rows(&self.x, ax, |_| true);
                ax
            };
            for (i, &ai) in ax.iter().enumerate() {
                let v = level.violation(i, ai);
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
    fn run(
        &mut self,
        levels: &[Level],
        settings: &Settings,
        warm: bool,
        unchanged: usize,
    ) -> (Status, usize) {
        let p = levels.len();
        let ptol = settings.primal_tolerance;
        let mut iterations = 1;
        // Levels above `unchanged` keep their factors (and equality caches) from the last solve.
        let from = unchanged.min(p.saturating_sub(1));
        for f in &mut self.factors[from..] {
            f.eq_valid = false;
        }
        self.factors_stale = false;
        self.eliminated = false;
        let guess = !warm
            && settings.cold_start_guess
            && settings.damping == 0.0
            && iterations < settings.max_iterations
            && from == 0
            && p >= 2;
        if !guess {
            self.factorize(levels, from, None, settings);
        } else {
            // Cold start: level 0 and Z_0 first; level 0's inequality rows that the guess makes
            // active then enter in one factorisation instead of one update per row. With two
            // levels, where the guess's point may be the optimum, Z_0 comes from elimination
            // (any basis serves the guess) and level 0 is factorised only if the loop runs.
            let elim = p == 2 && self.eliminate && self.eliminate_level0(levels, settings);
            self.eliminated = elim;
            if !elim {
                self.factorize_levels(levels, 0, 1, None, settings);
            }
            if self.guess_active_rows(levels, settings, elim) {
                iterations += 1;
                if p == 2 && self.guess_is_optimal(levels, settings, elim) {
                    // The guess's point is the optimum: the factors are left as they are (level
                    // 0 without the guessed rows, or not formed); the next warm start
                    // refactorises.
                    self.factors_stale = true;
                    return (Status::Optimal, iterations);
                }
                self.factorize(levels, 0, None, settings);
            } else {
                self.factorize(levels, if elim { 0 } else { 1 }, None, settings);
            }
        }
        self.x.copy_from_slice(&self.xs);
        // Warm start: every row violated at x joins the active set at its violated bound (the
        // previous active set is close). Cold start (phase 1): full steps to the eHQP solution;
        // while rows are violated there, the most violated row of the highest level joins, one
        // at a time like a dual active-set method, so rows the others make feasible never enter.
        // Then the usual primal steps, which never push a violated inactive row further out.
        let mut dirty = p;
        // The one row added since the last factorisation, when nothing else changed.
        let mut appended: Option<(usize, usize)> = None;
        let mut infeasible = !warm;
        // The row the last dual check removed, until the next primal step, and the last row
        // that blocked the step right after its removal.
        let mut removed: Option<usize> = None;
        let mut reblocked: Option<usize> = None;
        for (k, level) in levels.iter().enumerate() {
            self.pinned[self.base[k]..self.base[k] + level.rows()].fill(false);
        }
        for (k, level) in levels.iter().enumerate() {
            for i in 0..level.rows() {
                let g = self.base[k] + i;
                if self.state[g] != RowState::Inactive {
                    continue;
                }
                let s = level.dot(i, &self.x);
                self.ax[g] = s;
                if !warm {
                    continue;
                }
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
                self.factorize(levels, dirty, appended.take(), settings);
                iterations += 1;
            }
            // Primal step x → x*, stopped by the first inactive row it would violate.
            let mut tau = 1.0;
            let mut block = None;
            for (k, level) in levels.iter().enumerate() {
                let b = self.base[k];
                let state = &self.state[b..b + level.rows()];
                level.dot_rows(&self.xs, &mut self.ax_star[b..], |i| {
                    state[i] == RowState::Inactive
                        && (level.lower(i).is_finite() || level.upper(i).is_finite())
                });
            }
            // Phase 1 (cold start): full steps while rows are violated.
            for (k, level) in levels.iter().enumerate().filter(|_| !infeasible) {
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
                    let s1 = self.ax_star[g];
                    let tol = ptol * level.norm(i).max(1.0);
                    let (t, st) = if s > up + tol {
                        // Already violated above: only crossing the whole interval blocks.
                        if s1 < lo - tol {
                            (((lo - s) / (s1 - s)).max(0.0), RowState::Lower)
                        } else {
                            continue;
                        }
                    } else if s < lo - tol {
                        if s1 > up + tol {
                            (((up - s) / (s1 - s)).max(0.0), RowState::Upper)
                        } else {
                            continue;
                        }
                    } else if s1 > up + tol && s1 > s {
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
                if removed == Some(g) && settings.damping > 0.0 {
                    if reblocked == Some(g) {
                        // The second time round the same two-step cycle: keep the row.
                        self.pinned[g] = true;
                    }
                    reblocked = Some(g);
                }
                removed = None;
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
                appended = Some((k, g - self.base[k]));
                continue;
            }
            removed = None;
            self.x.copy_from_slice(&self.xs);
            for (q, state) in self.state.iter().enumerate() {
                if *state == RowState::Inactive {
                    self.ax[q] = self.ax_star[q];
                }
            }
            // Rows still violated at the full step (cold start): the most violated (row-norm
            // scaled) of the highest-priority level enters at its violated bound.
            infeasible = false;
            if let Some((k, g, st)) = self.most_violated(levels, ptol) {
                infeasible = true;
                self.state[g] = st;
                dirty = k;
                appended = Some((k, g - self.base[k]));
                continue;
            }
            match self.dual_check(levels, settings) {
                Some((k, i)) => {
                    let g = self.base[k] + i;
                    removed = Some(g);
                    self.state[g] = RowState::Inactive;
                    self.ax[g] = levels[k].dot(i, &self.x);
                    self.ax_star[g] = self.ax[g];
                    dirty = k;
                }
                None => return (Status::Optimal, iterations),
            }
        }
    }

    /// Number of leading levels whose factorisation from the previous solve is still exact: same
    /// rows, bounds and kinds, same factorisation settings, warm start from a solve that ended
    /// with its factors matching its active set (so the warm active set of those levels is the
    /// one they were factorised with). Stores the new data for the next call; a level passed
    /// again unmodified (same [`Level`] revision) is neither compared nor copied.
    fn unchanged_levels(&mut self, levels: &[Level], settings: &Settings, warm: bool) -> usize {
        let n = self.n;
        let key = (settings.damping, settings.rank_tolerance);
        let mut same = warm && self.factors_current && self.prev_settings == key;
        self.prev_settings = key;
        let mut unchanged = 0;
        let compare = settings.compare_level_data;
        // Whether a level above was compared with its copy and found refilled with other rows.
        let mut differed = false;
        for (k, level) in levels.iter().enumerate() {
            let revision = level.revision();
            let last = std::mem::replace(&mut self.prev_revision[k], revision);
            let (b, m) = (self.base[k], level.rows());
            let a = &level.a_rows()[..m * n];
            let (pa, plo, pup, pkind) = (
                &mut self.prev_a[b * n..(b + m) * n],
                &mut self.prev_lower[b..b + m],
                &mut self.prev_upper[b..b + m],
                &mut self.prev_kind[b..b + m],
            );
            if last == revision {
                // The rows of the previous solve.
                unchanged += same as usize;
                if !compare || self.copy_revision[k] == revision {
                    continue;
                }
            } else {
                // Compared only with a copy of the previous solve's rows.
                let compared = same && compare && self.copy_revision[k] == last;
                same = compared && {
                    (0..m).all(|i| {
                        level.lower(i) == plo[i]
                            && level.upper(i) == pup[i]
                            && level.kind(i) == pkind[i]
                    }) && a == &pa[..]
                };
                if same {
                    unchanged += 1;
                    self.copy_revision[k] = revision;
                    continue;
                }
                if !compare || (!compared && differed) {
                    // Not copied: without the comparison, or below a level refilled with other
                    // rows (that level likely changes again, and this one can only keep its
                    // factorisation when every level above does; a solve in which the levels
                    // above compare equal copies it again).
                    self.copy_revision[k] = 0;
                    continue;
                }
                differed |= compared;
            }
            pa.copy_from_slice(a);
            for i in 0..m {
                plo[i] = level.lower(i);
                pup[i] = level.upper(i);
                pkind[i] = level.kind(i);
            }
            self.copy_revision[k] = revision;
        }
        unchanged
    }

    /// Cold start, after the factorisation of level 0 (with its equalities only) and `Z_0`:
    /// when level 1's rows `F = A_1 Z_0` are of full column rank, its objective over `x = x_0 +
    /// Z_0 z` is `‖R z − t‖²` plus a constant, `RᵀR = FᵀF` (Cholesky; the accuracy of a guess
    /// suffices), so the active set of level 0's inequality rows under level 1's objective is
    /// the one of a least-distance problem in `w = R z − t` ([`Ldp`]): rows `g = R⁻ᵀ Z_0ᵀ c`,
    /// bounds `[l − c·x*, u − c·x*]` at level 1's minimiser `x*`. Marks the rows the guess
    /// makes active and returns whether it marked any (false when the shape does not fit, no
    /// row is violated, or the method gave up). Only a guess: the active-set loop goes on from
    /// it and checks it like any other active set.
    fn guess_active_rows(&mut self, levels: &[Level], settings: &Settings, elim: bool) -> bool {
        let n = self.n;
        // Level 0's null-space basis and particular solution: elimination's or the LQ's.
        let (z, x_in, nf, z_identity) = if elim {
            let e = &self.elim;
            (&e.z[..], &e.x0[..], e.free, false)
        } else {
            let f1 = &self.factors[1];
            (&f1.z[..], &f1.x_in[..], f1.free, f1.z_identity)
        };
        let (l1, b1) = (&levels[1], self.base[1]);
        let m1 = (0..l1.rows())
            .filter(|&i| self.state[b1 + i] == RowState::Equal)
            .count();
        if nf == 0 || m1 < nf || levels[0].rows() == 0 {
            return false;
        }
        // F = A_1 Z_0 (rows with stride n, in ldp_f), targets t = b − A_1 x_0.
        let mut scale = 1.0f64;
        let mut j = 0;
        for i in 0..l1.rows() {
            if self.state[b1 + i] == RowState::Equal {
                self.ldp_row[j] = i;
                scale = scale.max(l1.norm(i));
                j += 1;
            }
        }
        l1.dot_list(&self.ldp_row[..m1], x_in, &mut self.ldp_t[..m1]);
        for (t, &i) in self.ldp_t[..m1].iter_mut().zip(&self.ldp_row[..m1]) {
            *t = l1.lower(i) - *t;
        }
        let fmat = &mut self.ldp_f;
        let mut j = 0;
        while j < m1 {
            let row = |r: usize| self.ldp_row[j + r];
            let general =
                (0..4).all(|r| j + r < m1 && !matches!(l1.kind(row(r)), RowKind::Bound(_)));
            if z_identity {
                fmat[j * n..j * n + n].fill(0.0);
                l1.add_row_to(row(0), 1.0, &mut fmat[j * n..j * n + n]);
                j += 1;
            } else if general && elim {
                let batch = [0, 1, 2, 3].map(|r| l1.row(row(r)));
                self.elim.times4(batch, &mut fmat[j * n..], n);
                j += 4;
            } else if general {
                l1.times4([0, 1, 2, 3].map(row), z, n, nf, &mut fmat[j * n..], n);
                j += 4;
            } else {
                l1.times(row(0), z, n, nf, &mut fmat[j * n..]);
                j += 1;
            }
        }
        // Q = FᵀF, four rows at a time from four columns of F (no Fᵀ formed), and Fᵀt.
        let q = &mut self.ldp_b;
        let mut c = 0;
        while c + 4 <= nf {
            combination4_columns(&fmat[c..], n, m1, fmat, n, nf, &mut q[c * n..], n);
            c += 4;
        }
        for c in c..nf {
            let out = &mut q[c * n..c * n + nf];
            out.fill(0.0);
            for j in 0..m1 {
                axpy(fmat[j * n + c], &fmat[j * n..j * n + nf], out);
            }
        }
        let rhs = &mut self.rhs;
        rhs[..nf].fill(0.0);
        add_combination(&self.ldp_t[..m1], fmat, n, nf, &mut rhs[..nf]);
        // Q = RᵀR in place (R upper, rows of q), every pivot clearly non-zero (the tall QR's
        // acceptance, |R_jj| > 10³ · tol · max ‖a_i‖).
        let accept = 1e3 * settings.rank_tolerance * scale;
        // Right-looking, by rows: row s is final once the rows above have been taken off it.
        for s in 0..nf {
            let (top, below) = q.split_at_mut((s + 1) * n);
            let rs = &mut top[s * n + s..s * n + nf];
            let d = rs[0];
            // NaN-safe: a pivot that is not clearly positive sends the shape away.
            if d.partial_cmp(&(accept * accept)) != Some(std::cmp::Ordering::Greater) {
                return false;
            }
            let inv = 1.0 / d.sqrt();
            for v in rs.iter_mut() {
                *v *= inv;
            }
            for i in s + 1..nf {
                let a = rs[i - s];
                let ri = &mut below[(i - s - 1) * n + i..(i - s - 1) * n + nf];
                for (x, &y) in ri.iter_mut().zip(&rs[i - s..]) {
                    *x -= a * y;
                }
            }
        }
        // y = R⁻¹ R⁻ᵀ Fᵀt, x* = x_0 + Z_0 y (in xs: the factorisation that follows sets it).
        for s in 0..nf {
            rhs[s] /= q[s * n + s];
            let v = rhs[s];
            for c in s + 1..nf {
                rhs[c] -= q[s * n + c] * v;
            }
        }
        for s in (0..nf).rev() {
            let v = dot(&q[s * n + s + 1..s * n + nf], &rhs[s + 1..nf]);
            rhs[s] = (rhs[s] - v) / q[s * n + s];
        }
        self.xs.copy_from_slice(x_in);
        if z_identity {
            axpy(1.0, &rhs[..n], &mut self.xs);
        } else {
            add_rows_times(z, n, n, nf, &rhs[..nf], &mut self.xs);
        }
        let level = &levels[0];
        let ptol = settings.primal_tolerance;
        let mut m = 0;
        for i in 0..level.rows() {
            let (lo, up) = (level.lower(i), level.upper(i));
            if self.state[i] != RowState::Inactive || !(lo.is_finite() || up.is_finite()) {
                continue;
            }
            self.ldp_tol[m] = ptol * level.norm(i).max(1.0);
            self.ldp_row[m] = i;
            m += 1;
        }
        if m == 0 {
            return false;
        }
        // Bounds less c·x*, four rows at a time.
        level.dot_list(&self.ldp_row[..m], &self.xs, &mut self.ldp_t[..m]);
        for j in 0..m {
            let (i, sx) = (self.ldp_row[j], self.ldp_t[j]);
            self.ldp_lo[j] = level.lower(i) - sx;
            self.ldp_up[j] = level.upper(i) - sx;
        }
        // X = R⁻¹ (upper triangular) by rows from the last (in ldp_zb).
        let x = &mut self.ldp_zb;
        for s in (0..nf).rev() {
            let (head, below) = x.split_at_mut((s + 1) * n);
            let row = &mut head[s * n..s * n + nf];
            row.fill(0.0);
            add_combination(&q[s * n + s + 1..s * n + nf], below, n, nf, row);
            let dinv = 1.0 / q[s * n + s];
            for v in row.iter_mut() {
                *v *= -dinv;
            }
            row[s] += dinv;
        }
        // G = (C Z_0) R⁻¹: C Z_0 four rows at a time where they are not bounds (in ldp_gt,
        // stride n; with Z_0 = I, C itself), then times R⁻¹ four rows at a time; Gᵀ below.
        let general = |j: usize| !matches!(level.kind(self.ldp_row[j]), RowKind::Bound(_));
        let cz = &mut self.ldp_gt;
        let mut j = 0;
        while j < m {
            if z_identity {
                cz[j * n..j * n + n].fill(0.0);
                level.add_row_to(self.ldp_row[j], 1.0, &mut cz[j * n..j * n + n]);
                j += 1;
            } else if j + 4 <= m && (j..j + 4).all(general) {
                let batch = [0, 1, 2, 3].map(|r| self.ldp_row[j + r]);
                if elim {
                    self.elim
                        .times4(batch.map(|i| level.row(i)), &mut cz[j * n..], n);
                } else {
                    level.times4(batch, z, n, nf, &mut cz[j * n..], n);
                }
                j += 4;
            } else {
                level.times(self.ldp_row[j], z, n, nf, &mut cz[j * n..]);
                j += 1;
            }
        }
        let mut j = 0;
        while j + 4 <= m {
            let h = |r: usize| &cz[(j + r) * n..(j + r) * n + nf];
            combination4(
                [h(0), h(1), h(2), h(3)],
                x,
                n,
                nf,
                &mut self.ldp_g[j * n..],
                n,
            );
            j += 4;
        }
        for j in j..m {
            let out = &mut self.ldp_g[j * n..j * n + nf];
            out.fill(0.0);
            add_combination(&cz[j * n..j * n + nf], x, n, nf, out);
        }
        let cap0 = self.caps[0];
        transpose(&self.ldp_g, n, m, nf, &mut self.ldp_gt, cap0);
        let steps = 3 * (m + nf) + 10;
        let found = self.ldp.solve(
            &self.ldp_g,
            n,
            &self.ldp_gt,
            cap0,
            nf,
            m,
            &self.ldp_lo,
            &self.ldp_up,
            &self.ldp_tol,
            steps,
        );
        let Some(k) = found.filter(|&k| k > 0) else {
            return false;
        };
        self.guess_rows = k;
        for j in 0..k {
            let i = self.ldp_row[self.ldp.act[j]];
            self.state[i] = if self.ldp.side[j] > 0.0 {
                RowState::Upper
            } else {
                RowState::Lower
            };
        }
        true
    }

    /// After [`Self::guess_active_rows`] marked rows, with two levels: whether the guess's point
    /// `x = x* + Z_0 R⁻¹ w`, `w = −Σ_j λ_j σ_j g_j`, is the lexicographic optimum, left in `x`.
    /// Level 1 is of full column rank over `Z_0`, so (level 0 hard, level 1's squared violation)
    /// is a strictly convex QP whose unique minimiser is the lexicographic optimum of both levels
    /// (and the least-norm one). Its KKT conditions are checked on the rows themselves, not on
    /// the guess's Cholesky factor: every row of level 0 holds within the primal tolerance
    /// (equalities and guessed rows at their bound, the others inside their bounds), level 1's
    /// inequality rows hold (so its violation is its equality rows' residual alone), the
    /// multipliers `λ_j ≥ 0` (the dual method keeps them so), and the stationarity residual
    /// `r = Z_0ᵀ (A_1ᵀ(A_1 x − b_1) + Σ_j λ_j σ_j c_j)` moves `x` by at most `‖R⁻¹‖_F² ‖r‖ ≤
    /// tol · max(‖x‖_∞, 1)` (`tol` the primal tolerance; `‖R⁻¹‖_F² ≥ 1 / σ_min(A_1 Z_0)²`), or,
    /// on elimination's `Z_0` (`elim`, not orthonormal), by at most `‖Z_0 R⁻¹‖_F ‖R⁻¹‖_F ‖r‖`.
    fn guess_is_optimal(&mut self, levels: &[Level], settings: &Settings, elim: bool) -> bool {
        let n = self.n;
        let ptol = settings.primal_tolerance;
        let (z, nf, z_identity) = if elim {
            (&self.elim.z[..], self.elim.free, false)
        } else {
            let f1 = &self.factors[1];
            (&f1.z[..], f1.free, f1.z_identity)
        };
        let (l0, l1) = (&levels[0], &levels[1]);
        let (b0, b1) = (self.base[0], self.base[1]);
        let k = self.guess_rows;
        // w = −Σ λ_j σ_j g_j, then x = x* + Z_0 (R⁻¹ w).
        let w = &mut self.u[..nf];
        w.fill(0.0);
        for j in 0..k {
            let (lam, side) = (self.ldp.lambda[j], self.ldp.side[j]);
            if lam.is_nan() || lam < 0.0 {
                return false;
            }
            let r = self.ldp.act[j];
            axpy(-lam * side, &self.ldp_g[r * n..r * n + nf], w);
        }
        // R⁻¹ w (in v, free until below).
        let rw = &mut self.v[..nf];
        rw.fill(0.0);
        add_rows_times(&self.ldp_zb, n, nf, nf, w, rw);
        self.x.copy_from_slice(&self.xs);
        if z_identity {
            axpy(1.0, rw, &mut self.x);
        } else {
            add_rows_times(z, n, n, nf, rw, &mut self.x);
        }
        // Every row of level 0 at x.
        let ax = &mut self.ax[b0..b0 + l0.rows()];
        l0.dot_rows(&self.x, ax, |_| true);
        for (i, &s) in ax.iter().enumerate() {
            let tol = ptol * l0.norm(i).max(1.0);
            let (lo, up) = (l0.lower(i), l0.upper(i));
            let ok = match self.state[b0 + i] {
                RowState::Inactive => s >= lo - tol && s <= up + tol,
                RowState::Lower | RowState::Equal => (s - lo).abs() <= tol,
                RowState::Upper => (s - up).abs() <= tol,
            };
            if !ok {
                return false;
            }
        }
        // r = Z_0ᵀ Σ λ_j σ_j c_j over the guessed rows, plus Fᵀ e, F = A_1 Z_0 (the guess's,
        // its rows in order) and e = A_1 x − b_1 the residuals of level 1's equality rows (its
        // inequality rows must hold).
        let v = &mut self.v;
        v.fill(0.0);
        for j in 0..k {
            let i = self.ldp_row[self.ldp.act[j]];
            l0.add_row_to(i, self.ldp.lambda[j] * self.ldp.side[j], v);
        }
        let r = &mut self.rhs[..nf];
        if z_identity {
            r.copy_from_slice(&v[..nf]);
        } else {
            r.fill(0.0);
            add_combination(v, z, n, nf, r);
        }
        let ax = &mut self.ax[b1..b1 + l1.rows()];
        l1.dot_rows(&self.x, ax, |_| true);
        let mut m1 = 0;
        for (i, &s) in ax.iter().enumerate() {
            let (lo, up) = (l1.lower(i), l1.upper(i));
            if self.state[b1 + i] == RowState::Equal {
                self.coef[m1] = s - lo;
                m1 += 1;
            } else {
                let tol = ptol * l1.norm(i).max(1.0);
                // NaN-safe: a row that does not clearly hold sends the guess to the loop.
                if !(s >= lo - tol && s <= up + tol) {
                    return false;
                }
            }
        }
        add_combination(&self.coef[..m1], &self.ldp_f, n, nf, r);
        let r2 = dot(r, r);
        let inv2: f64 = (0..nf)
            .map(|s| {
                let row = &self.ldp_zb[s * n + s..s * n + nf];
                dot(row, row)
            })
            .sum();
        let xmax = self.x.iter().fold(1.0f64, |a, &b| a.max(b.abs()));
        let limit = ptol * xmax;
        // NaN-safe: only a clearly small bound accepts.
        if !elim {
            return inv2 * r2.sqrt() <= limit;
        }
        // Elimination's Z_0 is not orthonormal: x moves by Z_0 R⁻¹ R⁻ᵀ r, at most ‖Z_0 R⁻¹‖_F
        // ‖R⁻¹‖_F ‖r‖, and ‖Z_0 R⁻¹‖_F² = ‖R⁻¹‖_F² + ‖D R⁻¹‖_F² (D its pivot rows) ≤ ‖R⁻¹‖_F²
        // (1 + ‖D‖_F²): the cheap bound first, then ‖D R⁻¹‖_F itself.
        let (cheap, zf) = (inv2 * r2.sqrt(), (1.0 + self.elim.d_norm2).sqrt());
        if cheap * zf <= limit {
            return true;
        }
        if !matches!(
            cheap.partial_cmp(&limit),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        ) {
            return false;
        }
        let (d, ds, m) = self.elim.pivot_rows();
        let x = &self.ldp_zb;
        let out = &mut self.gram;
        let mut dr2 = 0.0;
        let mut j = 0;
        while j < m {
            let rows = (m - j).min(4);
            if rows == 4 {
                let h = |r: usize| &d[(j + r) * ds..(j + r) * ds + nf];
                combination4([h(0), h(1), h(2), h(3)], x, n, nf, out, n);
            } else {
                for r in 0..rows {
                    let o = &mut out[r * n..r * n + nf];
                    o.fill(0.0);
                    add_combination(&d[(j + r) * ds..(j + r) * ds + nf], x, n, nf, o);
                }
            }
            for r in 0..rows {
                dr2 += dot(&out[r * n..r * n + nf], &out[r * n..r * n + nf]);
            }
            j += rows;
        }
        ((inv2 + dr2) * inv2).sqrt() * r2.sqrt() <= limit
    }

    /// Cold start with two levels: `Z_0` and `x_0` of level 0's equality rows by elimination
    /// ([`Elimination`]); false (the LQ's instead) without equality rows, with as many as
    /// variables, or with rows that elimination finds dependent.
    fn eliminate_level0(&mut self, levels: &[Level], settings: &Settings) -> bool {
        let (l0, n) = (&levels[0], self.n);
        let mut m = 0;
        let mut scale = 1.0f64;
        for i in 0..l0.rows() {
            if self.state[self.base[0] + i] != RowState::Equal {
                continue;
            }
            if m == self.elim.capacity() {
                return false;
            }
            let (row, b) = self.elim.row_mut(m);
            row.copy_from_slice(l0.row(i));
            *b = l0.lower(i);
            scale = scale.max(l0.norm(i));
            m += 1;
        }
        if m == 0 || m >= n {
            return false;
        }
        // Pivots clearly non-zero (the guess's Cholesky's acceptance), and ‖Z_0‖_F below 10⁴.
        self.elim
            .eliminate(m, 1e3 * settings.rank_tolerance * scale, 1e8)
    }

    /// The inactive row most violated (scaled by its norm) at `x`, in the highest-priority level
    /// that has one: `(level, global row, bound it violates)`.
    fn most_violated(&self, levels: &[Level], ptol: f64) -> Option<(usize, usize, RowState)> {
        for (k, level) in levels.iter().enumerate() {
            let mut best: Option<(f64, usize, RowState)> = None;
            for i in 0..level.rows() {
                let g = self.base[k] + i;
                if self.state[g] != RowState::Inactive {
                    continue;
                }
                let s = self.ax[g];
                let scale = level.norm(i).max(1.0);
                let (v, st) = if s > level.upper(i) + ptol * scale {
                    ((s - level.upper(i)) / scale, RowState::Upper)
                } else if s < level.lower(i) - ptol * scale {
                    ((level.lower(i) - s) / scale, RowState::Lower)
                } else {
                    continue;
                };
                if best.is_none_or(|(b, _, _)| v > b) {
                    best = Some((v, g, st));
                }
            }
            if let Some((_, g, st)) = best {
                return Some((k, g, st));
            }
        }
        None
    }

    /// Recomputes the HCOD and the eHQP solution of levels `from..` (the blocks of the levels above
    /// `from` do not depend on the rows below and are kept). Level k works in the coordinates of
    /// `Z_{k−1}`: `F = A_k Z_{k−1}`, a row-pivoted LQ `F H_k` (reflectors from the right) reveals
    /// the rank, `W_k` (left QR) separates the dependent rows, one triangular solve gives `y_k`,
    /// then `x_k = x_{k−1} + Z_{k−1} H_k [y_k; 0]` and `Z_k = (Z_{k−1} H_k)[:, r_k..]`.
    fn factorize(
        &mut self,
        levels: &[Level],
        from: usize,
        appended: Option<(usize, usize)>,
        settings: &Settings,
    ) {
        self.factorize_levels(levels, from, levels.len(), appended, settings);
    }

    /// [`Self::factorize`] of levels `from..until` only (`until < p` leaves `x*` unset; `Z` and
    /// `x` of level `until` are formed).
    fn factorize_levels(
        &mut self,
        levels: &[Level],
        from: usize,
        until: usize,
        appended: Option<(usize, usize)>,
        settings: &Settings,
    ) {
        let n = self.n;
        let p = levels.len();
        let Workspace {
            factors,
            state,
            base,
            colmajor,
            gram,
            rhs,
            xs,
            u,
            updates,
            tall_updates,
            ..
        } = self;
        if p == 0 {
            xs.fill(0.0);
            return;
        }
        if from == 0 {
            factors[0].z_identity = true;
            factors[0].free = n;
            factors[0].x_in.fill(0.0);
        }
        let rtol2 = settings.rank_tolerance * settings.rank_tolerance;
        for (k, level) in levels.iter().enumerate().take(until).skip(from) {
            let (cur, rest) = factors.split_at_mut(k + 1);
            let f = &mut cur[k];
            let nf = f.free;
            if k > from {
                f.eq_valid = false;
            }
            let mut appended_at_rank = None;
            // Whether the level had no dependent rows before the append.
            let mut clean_append = false;
            if f.reuse {
                // The level's factorisation is current for the new `Z_{k−1}` (a tall-level
                // update, or `Z_{k−1}` unchanged): only `x_{k−1}` moved.
                f.reuse = false;
                if !f.tgt_current {
                    refresh_targets(f, level, &state[base[k]..]);
                }
                f.tgt_current = false;
            } else {
                // Equality rows first: their LQ does not change during a solve while the levels above
                // stay, so it is cached and only the inequality rows are redone.
                let mut m;
                let mut r;
                let append = match appended {
                    Some((ka, i)) if ka == k && k == from && f.eq_valid && !f.left_qr => Some(i),
                    _ => None,
                };
                let mut tall = false;
                if let Some(i) = append {
                    // One more row in an otherwise unchanged level: project it through the level's
                    // reflectors and continue the LQ (Escande et al., Sec. 5: HCOD update).
                    m = f.m;
                    r = f.rank;
                    appended_at_rank = Some(r);
                    clean_append = m == r;
                    let st = state[base[k] + i];
                    gather_row(f, level, i, st, m, n, rtol2);
                    let row = &mut f.t[m * n..m * n + nf];
                    apply_reflectors(&f.hv, n, &f.hbeta, r, nf, row, false);
                    let tail = &row[r..];
                    f.rem[m] = dot(tail, tail);
                    f.remref[m] = f.rem[m];
                    m += 1;
                    f.m = m;
                    r = pivoted_lq(f, n, r, m);
                } else {
                    let shape =
                        tall_level(f, level, &state[base[k]..], n, rtol2, settings, colmajor);
                    if let Tall::Done(mq) = shape {
                        // A tall level of full column rank: one column-pivoted QR (below).
                        m = mq;
                        r = nf;
                        tall = true;
                    } else {
                        if f.eq_valid {
                            m = f.eq_m;
                            r = f.eq_r;
                            f.t[..m * n].copy_from_slice(&f.eq_t[..m * n]);
                            f.tgt[..m].copy_from_slice(&f.eq_tgt[..m]);
                            f.act[..m].copy_from_slice(&f.eq_act[..m]);
                            f.rem[..m].copy_from_slice(&f.eq_rem[..m]);
                            f.remref[..m].copy_from_slice(&f.eq_remref[..m]);
                            f.thr[..m].copy_from_slice(&f.eq_thr[..m]);
                            f.hv[..r * n].copy_from_slice(&f.eq_hv[..r * n]);
                            f.hbeta[..r].copy_from_slice(&f.eq_hbeta[..r]);
                        } else {
                            m = 0;
                            if let Tall::Gathered(mg) = shape {
                                // Already gathered by `tall_level` (all its active rows are these).
                                m = mg;
                            } else {
                                for i in 0..level.rows() {
                                    if state[base[k] + i] == RowState::Equal {
                                        gather_target(f, level, i, RowState::Equal, m, rtol2);
                                        m += 1;
                                    }
                                }
                                gather_products(f, level, n, 0, m);
                            }
                            r = lq(f, n, 0, m);
                            // The cache only serves later changes of this level's inequality rows.
                            if (0..level.rows()).any(|i| level.kind(i) != RowKind::Equality) {
                                f.eq_m = m;
                                f.eq_r = r;
                                f.eq_t[..m * n].copy_from_slice(&f.t[..m * n]);
                                f.eq_tgt[..m].copy_from_slice(&f.tgt[..m]);
                                f.eq_act[..m].copy_from_slice(&f.act[..m]);
                                f.eq_rem[..m].copy_from_slice(&f.rem[..m]);
                                f.eq_remref[..m].copy_from_slice(&f.remref[..m]);
                                f.eq_thr[..m].copy_from_slice(&f.thr[..m]);
                                f.eq_hv[..r * n].copy_from_slice(&f.hv[..r * n]);
                                f.eq_hbeta[..r].copy_from_slice(&f.hbeta[..r]);
                                f.eq_valid = true;
                            }
                        }
                        let m_eq = m;
                        for i in 0..level.rows() {
                            let st = state[base[k] + i];
                            if matches!(st, RowState::Upper | RowState::Lower) {
                                gather_target(f, level, i, st, m, rtol2);
                                m += 1;
                            }
                        }
                        gather_products(f, level, n, m_eq, m);
                        if m > m_eq {
                            let block = &mut f.t[m_eq * n..];
                            apply_reflectors_rows(
                                &f.hv,
                                n,
                                &f.hbeta,
                                r,
                                nf,
                                block,
                                n,
                                m - m_eq,
                                false,
                            );
                        }
                        f.m = m;
                        r = lq(f, n, r, m);
                        f.tall_deficient = (m >= nf && r < nf).then_some((m, nf));
                    }
                }
                f.use_raw = false;
                f.rank = r;
                for s in r..m {
                    f.t[s * n + r..s * n + nf].fill(0.0);
                }
                if tall {
                    // T = R is upper triangular with W from the QR: the left-QR layout.
                    f.left_qr = true;
                } else {
                    f.left_qr = m > r && r > 0;
                    if f.left_qr {
                        left_qr(f, n, colmajor);
                    }
                }
                f.gn = 0;
                f.tall_qr = tall;
                f.raw_current = !f.z_identity;
                if !f.left_qr {
                    f.wn = 0;
                }
            }
            let r = f.rank;
            // After a clean append (no dependent rows, undamped) the first r − 1 coordinates
            // keep their values: the forward substitution resumes at the new row.
            let first = match appended_at_rank {
                Some(r_old)
                    if *updates && clean_append && !f.left_qr && settings.damping == 0.0 =>
                {
                    r_old.min(r)
                }
                _ => 0,
            };
            solve_level(f, n, settings.damping, first, gram, rhs);
            let last = k + 1 == p;
            // One independent row appended to a level without dependent rows (undamped): `y_k`
            // gains one entry and keeps the others, `H_k` keeps its first `r − 1` columns, so
            // `x_k` moves by `y_k[r−1]` times the new column of `Y_k`, the first column of
            // `Z_k P` that the `Z_k` update below forms anyway (O(n) instead of O(n f)).
            let incremental = match appended_at_rank {
                Some(r_old) if *updates && !last && clean_append && settings.damping == 0.0 => {
                    let next = &rest[0];
                    r == r_old + 1 && f.m == r && !next.z_identity && next.free == nf - r_old
                }
                _ => false,
            };
            // x_k = x_{k−1} + Z_{k−1} H_k [y_k; 0].
            let du = &mut u[..nf];
            if incremental {
                // Below.
            } else if f.tall_qr {
                // H_k is the column permutation of the tall QR.
                du.fill(0.0);
                for (c, &pc) in f.perm[..r].iter().enumerate() {
                    du[pc] = f.y[c];
                }
            } else {
                du[..r].copy_from_slice(&f.y[..r]);
                du[r..].fill(0.0);
                apply_reflectors(&f.hv, n, &f.hbeta, r, nf, du, true);
            }
            let x_out: &mut [f64] = if last { xs } else { &mut rest[0].x_in };
            if !incremental {
                x_out.copy_from_slice(&f.x_in);
            }
            if r == 0 || incremental {
                // No step at this level.
            } else if f.z_identity {
                axpy(1.0, du, x_out);
            } else {
                add_rows_times(&f.z, n, n, nf, du, x_out);
            }
            if last {
                break;
            }
            // Z_k = (Z_{k−1} H_k)[:, r..].
            let next = &mut rest[0];
            let (old_free, old_identity) = (next.free, next.z_identity);
            next.free = nf - r;
            next.z_identity = f.z_identity && r == 0;
            next.use_raw = false;
            if next.z_identity {
                continue;
            }
            if let Some(r_old) = appended_at_rank
                && !old_identity
                && old_free == nf - r_old
                && r <= r_old + 1
            {
                // One row appended to this level and nothing else changed: `Z_k` and the
                // next level's rows `a Z_k` gain the new reflector and lose their first
                // column (Escande et al. 2014, Sec. 5) — O(n f) instead of forming `Z_k`.
                // A tall next level of full column rank keeps it (its columns span a subspace of
                // the old ones) and is updated by plane rotations instead of refactorised.
                let tall_next = *updates
                    && next.tall_qr
                    && next.left_qr
                    && next.rank == old_free
                    && old_free >= 2
                    && next.gn + 3 * old_free <= next.gi.len();
                if r == r_old + 1 {
                    let v = &f.hv[r_old * n + r_old..r_old * n + nf];
                    let beta = f.hbeta[r_old];
                    let dx = incremental.then(|| f.y[r_old]);
                    // Rows of Z_k P (four at a time); their first entries are Z_k P e₀.
                    reflect_rows(v, beta, &mut next.z, n, n, u);
                    if let Some(d) = dx {
                        axpy(d, &u[..n], &mut next.x_in);
                    }
                    for q in 0..n {
                        shift_left(&mut next.z[q * n..q * n + old_free]);
                    }
                    if tall_next {
                        tall_update(next, v, beta, old_free, n, dx);
                        *tall_updates += 1;
                        next.reuse = true;
                        next.raw_current = false;
                    } else if next.raw_current {
                        let below = &levels[k + 1];
                        for i in 0..below.rows() {
                            if state[base[k + 1] + i] != RowState::Inactive {
                                let row = &mut next.raw[i * n..i * n + old_free];
                                apply_householder(v, beta, row);
                                shift_left(row);
                            }
                        }
                        next.use_raw = true;
                    }
                } else if *updates {
                    // The new row depends on this level's others: `Z_k` is unchanged, and so is
                    // the next level's factorisation (`use_raw` stays false: a later
                    // factorisation may gather rows that were inactive when `raw` was formed).
                    next.reuse = true;
                } else {
                    next.use_raw = next.raw_current;
                }
                continue;
            }
            if f.z_identity && form_null_basis(&f.hv, n, &f.hbeta, r, nf, &mut next.z, n) {
                // Columns r.. of H_k, formed in place by blocks of reflectors from the left.
            } else if f.z_identity {
                // Columns r.. of H_k: reflectors applied to unit vectors, in reverse order (rows
                // of the scratch `gram`), then transposed into Z_k.
                let cols = nf - r;
                let e = &mut gram[..cols * n];
                e.fill(0.0);
                for i in 0..cols {
                    e[i * n + r + i] = 1.0;
                }
                apply_reflectors_rows(&f.hv, n, &f.hbeta, r, nf, e, n, cols, true);
                for i in 0..cols {
                    for q in 0..nf {
                        next.z[q * n + i] = e[i * n + q];
                    }
                }
            } else if (nf - r) * r * (2 * nf - r) + 2 * n * nf * (nf - r) < n * r * (2 * nf - r) {
                // Few columns left (f − r ≪ n): the columns of H_k[:, r..] first (reflectors on
                // unit vectors, rows of `gram`), then Z_k = Z_{k−1} H_k[:, r..] by dots.
                let cols = nf - r;
                let e = &mut gram[..cols * n];
                e.fill(0.0);
                for i in 0..cols {
                    e[i * n + r + i] = 1.0;
                }
                apply_reflectors_rows(&f.hv, n, &f.hbeta, r, nf, e, n, cols, true);
                for q in 0..n {
                    let zq = &f.z[q * n..q * n + nf];
                    for i in 0..cols {
                        next.z[q * n + i] = dot(zq, &e[i * n..i * n + nf]);
                    }
                }
            } else {
                // Rows of Z_{k−1} H_k, then drop the first r columns.
                copy_rows(&f.z, &mut next.z, n, n, nf);
                apply_reflectors_rows(&f.hv, n, &f.hbeta, r, nf, &mut next.z, n, n, false);
                shift_rows(&mut next.z, n, n, r, nf);
            }
        }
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
                self.locked[g] = self.pinned[g];
                if !self.pinned[g] && matches!(self.state[g], RowState::Upper | RowState::Lower) {
                    self.unlocked[k] += 1;
                }
            }
        }
        for k in 0..=p {
            let mut cand: Option<(f64, usize, usize)> = None;
            if k < p {
                let (cur, rest) = self.factors.split_at_mut(k + 1);
                let f = &mut cur[k];
                let m = f.m;
                if f.gn > 0 {
                    // `W_k res = A_k x_k − b_k` (active rows, factor order): formed directly
                    // rather than through the long chain of plane rotations of tall updates.
                    let xk = if k + 1 < p { &rest[0].x_in } else { &self.x };
                    levels[k].dot_list(&f.act[..m], xk, &mut f.mult);
                    for s in 0..m {
                        let i = f.act[s];
                        let g = self.base[k] + i;
                        f.mult[s] -= if self.state[g] == RowState::Upper {
                            levels[k].upper(i)
                        } else {
                            levels[k].lower(i)
                        };
                    }
                } else {
                    let mut mult = std::mem::take(&mut f.mult);
                    mult[..m].copy_from_slice(&f.res[..m]);
                    f.apply_w(&mut mult);
                    f.mult = mult;
                }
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
            if let Some(jmin) = (0..k).find(|&j| self.unlocked[j] > 0) {
                // Gradient of level k's objective in x coordinates.
                if k < p {
                    let f = &self.factors[k];
                    self.v.fill(0.0);
                    levels[k].add_rows_to(
                        &f.act[..f.m],
                        &f.mult[..f.m],
                        &mut self.v,
                        &mut self.coef,
                    );
                } else {
                    self.v.copy_from_slice(&self.x);
                }
                for j in (jmin..k).rev() {
                    let f = &mut self.factors[j];
                    back_substitute(f, &levels[j], n, &mut self.v, &mut self.u, &mut self.coef);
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

/// Left QR of the level's `m × r` block: `W_kᵀ [L; B] = [R; 0]`, applied to the targets too, so
/// the dependent rows are zero in the level's own coordinates. Works on a column-major copy
/// (`cm`, at least `m r` long): the rows are short (`r`), the columns long (`m`).
fn left_qr(f: &mut Factor, n: usize, cm: &mut [f64]) {
    let (m, r, cap) = (f.m, f.rank, f.cap);
    f.wn = r;
    let cm = &mut cm[..m * r];
    for i in 0..m {
        for (c, &tic) in f.t[i * n..i * n + r].iter().enumerate() {
            cm[c * m + i] = tic;
        }
    }
    for j in 0..r {
        let len = m - j;
        let v = &mut f.wv[j * cap..j * cap + len];
        v.copy_from_slice(&cm[j * m + j..(j + 1) * m]);
        let (beta, alpha) = make_householder(v);
        f.wbeta[j] = beta;
        if beta != 0.0 {
            let v = &f.wv[j * cap..j * cap + len];
            // Columns j+1.. (as rows of the column-major copy, four at a time).
            if j + 1 < r {
                let cols = r - j - 1;
                reflect_rows(
                    v,
                    beta,
                    &mut cm[(j + 1) * m + j..],
                    m,
                    cols,
                    &mut f.mult[..cols],
                );
            }
            apply_householder(v, beta, &mut f.tgt[j..m]);
        }
        let col = &mut cm[j * m + j..(j + 1) * m];
        col[0] = alpha;
        col[1..].fill(0.0);
    }
    for i in 0..m {
        for (c, tic) in f.t[i * n..i * n + r].iter_mut().enumerate() {
            *tic = cm[c * m + i];
        }
    }
}

/// What [`tall_level`] did.
enum Tall {
    /// Not a tall level (or it has a cached equality LQ): nothing was gathered.
    No,
    /// Factorised by the QR: `m` active rows.
    Done(usize),
    /// Rank-deficient: its `m` active rows, all equalities, are gathered in push order, as the
    /// general path's first step would leave them.
    Gathered(usize),
    /// Rank-deficient with active inequality rows: the general path starts over.
    Rejected,
}

/// A level with at least as many active rows as free dimensions (`m ≥ f`, e.g. a cost over
/// the remaining freedom) and no cached equality LQ: gathers its active rows and factorises
/// `F = A_k Z_{k−1}` directly by a column-pivoted Householder QR, `Wᵀ F Π = [R; 0]`, instead of
/// a row-pivoted LQ followed by a left QR (half the work). `Π` is stored as the level's right
/// reflectors: the swap of columns j and p is the reflector `v = e_j − e_p`, `β = 1`.
/// Accepted only when every pivot is clearly non-zero (`|R_jj| > 10³ · tol · max ‖a_i‖`), so the
/// rank is the full `f` the row-pivoted LQ would also find; otherwise the level takes the
/// general path (and the next factorisation of the same shape goes there directly, the data of
/// consecutive solves being close). Scratch: the equality-cache buffers (unused while the cache
/// is invalid).
#[allow(clippy::too_many_arguments)]
fn tall_level(
    f: &mut Factor,
    level: &Level,
    state: &[RowState],
    n: usize,
    rtol2: f64,
    settings: &Settings,
    cm: &mut [f64],
) -> Tall {
    let nf = f.free;
    if f.eq_valid || nf == 0 {
        return Tall::No;
    }
    let rows = level.rows();
    let mut m = 0;
    let mut scale = 1.0f64;
    let mut all_equal = true;
    for (i, st) in state[..rows].iter().enumerate() {
        if *st != RowState::Inactive {
            m += 1;
            scale = scale.max(level.norm(i));
            all_equal &= *st == RowState::Equal;
        }
    }
    if m < nf || f.tall_deficient == Some((m, nf)) {
        return Tall::No;
    }
    m = 0;
    for (i, &st) in state[..rows].iter().enumerate() {
        if st != RowState::Inactive {
            gather_target(f, level, i, st, m, rtol2);
            m += 1;
        }
    }
    gather_products(f, level, n, 0, m);
    let accept = 1e3 * settings.rank_tolerance * scale;
    let cap = f.cap;
    let cm = &mut cm[..m * nf];
    for i in 0..m {
        for (c, &tic) in f.t[i * n..i * n + nf].iter().enumerate() {
            cm[c * m + i] = tic;
        }
    }
    let tgt = &mut f.mult[..m];
    tgt.copy_from_slice(&f.tgt[..m]);
    // Remaining squared column norms (downdated, recomputed on cancellation) and references.
    let (norms, refs) = (&mut f.eq_rem[..nf], &mut f.eq_remref[..nf]);
    for (c, pc) in f.perm[..nf].iter_mut().enumerate() {
        *pc = c;
    }
    for c in 0..nf {
        let col = &cm[c * m..(c + 1) * m];
        norms[c] = dot(col, col);
        refs[c] = norms[c];
    }
    for j in 0..nf {
        let mut p = j;
        for c in j + 1..nf {
            if norms[c] > norms[p] {
                p = c;
            }
        }
        let hv = &mut f.hv[j * n + j..j * n + nf];
        hv.fill(0.0);
        hv[0] = 1.0;
        if p != j {
            let (a, b) = cm.split_at_mut(p * m);
            a[j * m..(j + 1) * m].swap_with_slice(&mut b[..m]);
            norms.swap(j, p);
            refs.swap(j, p);
            f.perm.swap(j, p);
            hv[p - j] = -1.0;
            f.hbeta[j] = 1.0;
        } else {
            f.hbeta[j] = 0.0;
        }
        let len = m - j;
        let v = &mut f.wv[j * cap..j * cap + len];
        v.copy_from_slice(&cm[j * m + j..(j + 1) * m]);
        let (beta, alpha) = make_householder(v);
        // NaN-safe: a pivot that is not clearly non-zero sends the level to the general path.
        if alpha.abs().is_nan() || alpha.abs() <= accept {
            return if all_equal {
                Tall::Gathered(m)
            } else {
                Tall::Rejected
            };
        }
        f.wbeta[j] = beta;
        if beta != 0.0 {
            let v = &f.wv[j * cap..j * cap + len];
            if j + 1 < nf {
                let cols = nf - j - 1;
                reflect_rows(
                    v,
                    beta,
                    &mut cm[(j + 1) * m + j..],
                    m,
                    cols,
                    &mut f.eq_thr[..cols],
                );
            }
            apply_householder(v, beta, &mut tgt[j..m]);
        }
        let col = &mut cm[j * m + j..(j + 1) * m];
        col[0] = alpha;
        col[1..].fill(0.0);
        for c in j + 1..nf {
            let e = cm[c * m + j];
            let down = norms[c] - e * e;
            norms[c] = if down > 1e-6 * refs[c] {
                down
            } else {
                let t = &cm[c * m + j + 1..(c + 1) * m];
                refs[c] = dot(t, t);
                refs[c]
            };
        }
    }
    for i in 0..m {
        for (c, tic) in f.t[i * n..i * n + nf].iter_mut().enumerate() {
            *tic = cm[c * m + i];
        }
    }
    f.tgt[..m].copy_from_slice(&f.mult[..m]);
    f.m = m;
    f.wn = nf;
    Tall::Done(m)
}

/// `dst[c*ds + j] = src[j*ss + c]` for `j < rows`, `c < cols` (by source rows, the slices
/// bound once).
fn transpose(src: &[f64], ss: usize, rows: usize, cols: usize, dst: &mut [f64], ds: usize) {
    let dst = &mut dst[..(cols.max(1) - 1) * ds + rows];
    for j in 0..rows {
        let row = &src[j * ss..j * ss + cols];
        for (c, &v) in row.iter().enumerate() {
            dst[c * ds + j] = v;
        }
    }
}

/// Plane rotation `(c, s)` with `[c s; −s c] [a; b] = [ρ; 0]`; returns `(c, s, ρ)`.
#[inline]
fn givens(a: f64, b: f64) -> (f64, f64, f64) {
    if b == 0.0 {
        return (1.0, 0.0, a);
    }
    let mut rho = (a * a + b * b).sqrt();
    if !(rho.is_finite() && rho > 0.0) {
        // Overflow or underflow of the squares.
        rho = a.hypot(b);
    }
    let inv = 1.0 / rho;
    (a * inv, b * inv, rho)
}

/// Rows `i` and `i + 1` of the row-major `t` (stride `n`), columns `c0..c1`, rotated by `(c, s)`,
/// and the rotation recorded as the next one of `W_kᵀ`.
fn rotate_rows(f: &mut Factor, n: usize, i: usize, c0: usize, c1: usize, c: f64, s: f64) {
    let (top, bottom) = f.t.split_at_mut((i + 1) * n);
    rotate(&mut top[i * n + c0..i * n + c1], &mut bottom[c0..c1], c, s);
    let g = f.gn;
    f.gi[g] = i;
    f.gc[g] = c;
    f.gs[g] = s;
    f.gn += 1;
}

/// Tall-level update (Escande et al. 2014, Sec. 5, with the QR of a tall level): the level
/// above gained one pivot, so `Z_{k−1}` became `(Z_{k−1} P)[:, 1..]` with `P = I − β v vᵀ`
/// (`v` in the old `Z_{k−1}` coordinates, `nf` of them). With `Wᵀ A_k Z_{k−1} Π = [R; 0]`,
/// `Wᵀ A_k Z_{k−1} P Π = [R − β (R ṽ) ṽᵀ; 0]` (`ṽ = Πᵀ v`): a rank-one update of the triangle,
/// restored by `2 (nf − 1)` plane rotations of its rows (Golub & Van Loan, Sec. 12.5.1); then
/// column `Π⁻¹(0)` leaves and the Hessenberg part it leaves behind is rotated back. The rotations
/// join `Wᵀ`; the rank falls by one, O(nf²) instead of the O(m nf²) QR of the `m` projected rows.
///
/// With `dx = Some(d)`, `x_{k−1}` moved by `d` times the column `Π⁻¹(0)` leaves,
/// `Z_{k−1} P e₀`, whose image `Wᵀ A_k Z_{k−1} P e₀ = [R P̃ e_{c0}; 0] = [R e_{c0} − β R ṽ; 0]`
/// (`ṽ_{c0} = v₀ = 1`) updates the targets in O(nf) instead of forming `A_k x_{k−1}`.
fn tall_update(f: &mut Factor, v: &[f64], beta: f64, nf: usize, n: usize, dx: Option<f64>) {
    let mut vt = std::mem::take(&mut f.rem);
    let mut u = std::mem::take(&mut f.remref);
    for c in 0..nf {
        vt[c] = v[f.perm[c]];
    }
    for s in 0..nf {
        u[s] = dot(&f.t[s * n + s..s * n + nf], &vt[s..nf]);
    }
    let c0 = f.perm[..nf].iter().position(|&p| p == 0).unwrap_or(0);
    if let Some(d) = dx {
        for (s, (ts, us)) in f.tgt[..nf].iter_mut().zip(&u[..nf]).enumerate() {
            let rc = if s <= c0 { f.t[s * n + c0] } else { 0.0 };
            *ts -= d * (rc - beta * us);
        }
    }
    let g0 = f.gn;
    // u → ρ e₀ from the bottom up; R becomes upper Hessenberg.
    for s in (0..nf - 1).rev() {
        let (c, sn, rho) = givens(u[s], u[s + 1]);
        u[s] = rho;
        if sn != 0.0 {
            rotate_rows(f, n, s, s, nf, c, sn);
        }
    }
    // The rank-one term now lives in row 0.
    axpy(-beta * u[0], &vt[..nf], &mut f.t[..nf]);
    // Hessenberg → triangular.
    for s in 0..nf - 1 {
        let (c, sn, rho) = givens(f.t[s * n + s], f.t[(s + 1) * n + s]);
        if sn != 0.0 {
            rotate_rows(f, n, s, s + 1, nf, c, sn);
        }
        f.t[s * n + s] = rho;
        f.t[(s + 1) * n + s] = 0.0;
    }
    // Natural column 0 of the old Z_{k−1} joined the level above: remove it.
    for s in 0..nf {
        let row = &mut f.t[s * n..s * n + nf];
        shift_left(&mut row[c0..]);
        row[nf - 1] = 0.0;
    }
    f.perm.copy_within(c0 + 1..nf, c0);
    for p in &mut f.perm[..nf - 1] {
        *p -= 1;
    }
    for s in c0..nf - 1 {
        let (c, sn, rho) = givens(f.t[s * n + s], f.t[(s + 1) * n + s]);
        if sn != 0.0 {
            rotate_rows(f, n, s, s + 1, nf - 1, c, sn);
        }
        f.t[s * n + s] = rho;
        f.t[(s + 1) * n + s] = 0.0;
    }
    f.t[(nf - 1) * n..(nf - 1) * n + nf].fill(0.0);
    // The new Π as swap reflectors (`v = e_j − e_p`), as `tall_level` stores it.
    let nf = nf - 1;
    for c in 0..nf {
        f.swap_cur[c] = c;
        f.swap_at[c] = c;
    }
    for j in 0..nf {
        let p = f.swap_at[f.perm[j]];
        let hv = &mut f.hv[j * n + j..j * n + nf];
        hv.fill(0.0);
        hv[0] = 1.0;
        if p != j {
            hv[p - j] = -1.0;
            f.hbeta[j] = 1.0;
            let (a, b) = (f.swap_cur[j], f.swap_cur[p]);
            f.swap_cur.swap(j, p);
            f.swap_at[a] = p;
            f.swap_at[b] = j;
        } else {
            f.hbeta[j] = 0.0;
        }
    }
    f.rank = nf;
    f.free = nf;
    f.rem = vt;
    f.remref = u;
    f.tgt_current = dx.is_some();
    if f.tgt_current {
        for g in g0..f.gn {
            let (i, c, s) = (f.gi[g], f.gc[g], f.gs[g]);
            let (a, b) = (f.tgt[i], f.tgt[i + 1]);
            f.tgt[i] = c * a + s * b;
            f.tgt[i + 1] = c * b - s * a;
        }
    }
}

/// Targets `W_kᵀ (b_k − A_k x_{k−1})` of a level whose factorisation is kept (active rows in
/// factor order): `W_k`'s reflectors, then its rotations.
fn refresh_targets(f: &mut Factor, level: &Level, state: &[RowState]) {
    for s in 0..f.m {
        let i = f.act[s];
        let target = if state[i] == RowState::Upper {
            level.upper(i)
        } else {
            level.lower(i)
        };
        f.tgt[s] = target - level.dot(i, &f.x_in);
    }
    if !f.left_qr {
        return;
    }
    let m = f.m;
    for j in 0..f.wn {
        let len = m - j;
        apply_householder(
            &f.wv[j * f.cap..j * f.cap + len],
            f.wbeta[j],
            &mut f.tgt[j..m],
        );
    }
    for g in 0..f.gn {
        let (i, c, s) = (f.gi[g], f.gc[g], f.gs[g]);
        let (a, b) = (f.tgt[i], f.tgt[i + 1]);
        f.tgt[i] = c * a + s * b;
        f.tgt[i + 1] = c * b - s * a;
    }
}

/// The level's coordinates `y_k` (Eq. 23) and its residual `W_kᵀ(A x − b)`: zero on the `r`
/// pivot rows (undamped), fixed by the higher levels on the dependent rows.
/// `first > 0` (lower-triangular layout, undamped): `y_k[..first]` is already current.
fn solve_level(
    f: &mut Factor,
    n: usize,
    damping: f64,
    first: usize,
    gram: &mut [f64],
    rhs: &mut [f64],
) {
    let (m, r) = (f.m, f.rank);
    if damping > 0.0 && r > 0 {
        // min ‖T y − s‖² + μ²‖y‖² by Cholesky of TᵀT + μ²I (r × r).
        rhs[..r].copy_from_slice(&f.tgt[..r]);
        let mu2 = damping * damping;
        for a in 0..r {
            for b in 0..=a {
                let mut acc = if a == b { mu2 } else { 0.0 };
                for s in 0..r {
                    acc += f.t[s * n + a] * f.t[s * n + b];
                }
                gram[a * r + b] = acc;
            }
        }
        for a in 0..r {
            f.y[a] = rhs[..r]
                .iter()
                .enumerate()
                .map(|(s, rs)| f.t[s * n + a] * rs)
                .sum();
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
            let mut acc = f.y[a];
            for q in 0..a {
                acc -= gram[a * r + q] * f.y[q];
            }
            f.y[a] = acc / gram[a * r + a];
        }
        for a in (0..r).rev() {
            let mut acc = f.y[a];
            for q in a + 1..r {
                acc -= gram[q * r + a] * f.y[q];
            }
            f.y[a] = acc / gram[a * r + a];
        }
        for (s, rs) in rhs[..r].iter().enumerate() {
            f.res[s] = dot(&f.t[s * n..s * n + r], &f.y[..r]) - rs;
        }
    } else if f.left_qr {
        for s in (0..r).rev() {
            let acc = dot(&f.t[s * n + s + 1..s * n + r], &f.y[s + 1..r]);
            f.y[s] = (f.tgt[s] - acc) / f.t[s * n + s];
            f.res[s] = 0.0;
        }
    } else {
        for s in first..r {
            let acc = dot(&f.t[s * n..s * n + s], &f.y[..s]);
            f.y[s] = (f.tgt[s] - acc) / f.t[s * n + s];
            f.res[s] = 0.0;
        }
    }
    for s in r..m {
        f.res[s] = -f.tgt[s];
    }
}

/// Multipliers of level j's active rows cancelling the level-j block of the gradient `v`
/// (`T_jᵀ λ̃ = −Y_jᵀ v`, dependent rows get 0); `f.mult = W_j λ̃`, then `v ← v + A_jᵀ λ`.
fn back_substitute(
    f: &mut Factor,
    level: &Level,
    n: usize,
    v: &mut [f64],
    u: &mut [f64],
    coef: &mut [f64],
) {
    let (m, r) = (f.m, f.rank);
    f.project(n, v, u);
    f.mult[r..m].fill(0.0);
    if f.left_qr {
        for s in 0..r {
            let lt = -u[s] / f.t[s * n + s];
            f.mult[s] = lt;
            axpy(lt, &f.t[s * n + s + 1..s * n + r], &mut u[s + 1..r]);
        }
    } else {
        for s in (0..r).rev() {
            let lt = -u[s] / f.t[s * n + s];
            f.mult[s] = lt;
            axpy(lt, &f.t[s * n..s * n + s], &mut u[..s]);
        }
    }
    let mut mult = std::mem::take(&mut f.mult);
    f.apply_w(&mut mult);
    level.add_rows_to(&f.act[..m], &mult[..m], v, coef);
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

/// Appends active row `i` of `level` as row `m` of the factor: `F = a Z_{k−1}`, target
/// `b − a·x_{k−1}`, rank threshold (the remaining norm is formed by [`lq`] where the pivoted LQ
/// needs it).
#[allow(clippy::too_many_arguments)]
fn gather_row(
    f: &mut Factor,
    level: &Level,
    i: usize,
    st: RowState,
    m: usize,
    n: usize,
    rtol2: f64,
) {
    gather_target(f, level, i, st, m, rtol2);
    gather_products(f, level, n, m, m + 1);
}

/// The rows `F = a Z_{k−1}` of the factor's slots `m0..m` (rows `act[m0..m]`), four rows at a
/// time where four consecutive slots hold rows that are not bounds.
fn gather_products(f: &mut Factor, level: &Level, n: usize, m0: usize, m: usize) {
    let nf = f.free;
    if !f.z_identity && m > m0 {
        // Targets b − a·x_{k−1} (`mult` as scratch).
        level.dot_list(&f.act[m0..m], &f.x_in, &mut f.mult[m0..m]);
        for (t, d) in f.tgt[m0..m].iter_mut().zip(&f.mult[m0..m]) {
            *t -= d;
        }
    }
    let mut s = m0;
    while s < m {
        let i = f.act[s];
        if f.use_raw {
            f.t[s * n..s * n + nf].copy_from_slice(&f.raw[i * n..i * n + nf]);
        } else if f.z_identity {
            // `raw` serves updates of `Z_{k−1}`, which is then formed afresh: not kept.
            f.t[s * n..(s + 1) * n].copy_from_slice(level.row(i));
        } else {
            let general = |q: usize| !matches!(level.kind(f.act[q]), RowKind::Bound(_));
            if s + 4 <= m && (s..s + 4).all(general) {
                let batch = [f.act[s], f.act[s + 1], f.act[s + 2], f.act[s + 3]];
                level.times4(batch, &f.z, n, nf, &mut f.t[s * n..], n);
                for q in s..s + 4 {
                    let i = f.act[q];
                    f.raw[i * n..i * n + nf].copy_from_slice(&f.t[q * n..q * n + nf]);
                }
                s += 4;
                continue;
            }
            let row = &mut f.t[s * n..(s + 1) * n];
            level.times(i, &f.z, n, nf, row);
            f.raw[i * n..i * n + nf].copy_from_slice(&row[..nf]);
        }
        s += 1;
    }
}

/// Slot `m` of the factor for active row `i`: its index, target `b` and rank threshold (its
/// row `a Z_{k−1}` and the target's `− a·x_{k−1}` by [`gather_products`]).
fn gather_target(f: &mut Factor, level: &Level, i: usize, st: RowState, m: usize, rtol2: f64) {
    f.act[m] = i;
    let target = if st == RowState::Upper {
        level.upper(i)
    } else {
        level.lower(i)
    };
    // With `Z_{k−1} = I` no level above has rank, so `x_{k−1} = 0`.
    debug_assert!(!f.z_identity || f.x_in.iter().all(|&v| v == 0.0));
    // `− a·x_{k−1}` follows in `gather_products` (four rows at a time).
    f.tgt[m] = target;
    let s = level.norm(i).max(1.0);
    f.thr[m] = rtol2 * s * s;
}

/// The LQ of rows `r0..m` (columns `r0..f`, the first `r0` reflectors already applied), as
/// [`pivoted_lq`] but in blocks of four reflectors while the rows come clearly independent in
/// their given order: a level that is not taller than its free dimensions (`m ≤ f`) is first
/// factorised without pivoting, [`blocked_lq`], which stops at the first row whose remaining
/// norm is not clearly above its rank threshold (`|α| ≤ 10³ · tol · max(‖a‖, 1)`, the
/// acceptance test of [`tall_level`]); the pivoted LQ takes over from there. Returns the rank.
fn lq(f: &mut Factor, n: usize, r0: usize, m: usize) -> usize {
    let r = if m <= f.free && m >= r0 + 8 {
        blocked_lq(f, n, r0, m)
    } else {
        // The remaining norms of rows r0..m (after reflectors 0..r0) for the pivoted LQ.
        for s in r0..m {
            let tail = &f.t[s * n + r0..s * n + f.free];
            f.rem[s] = dot(tail, tail);
            f.remref[s] = f.rem[s];
        }
        r0
    };
    if r == m {
        return r;
    }
    pivoted_lq(f, n, r, m)
}

/// Unpivoted LQ of rows `r0..m` (`m ≤ f`) in panels of four: each panel's reflectors are formed
/// one row at a time (applied to the panel's later rows), then applied together to the rows
/// below it ([`apply_reflector_block4`]). Stops at the first row `r` that is not clearly
/// independent of the rows before it, with rows `r..m` carrying reflectors `0..r` and their
/// exact remaining norms, as [`pivoted_lq`] expects to continue from `r`; returns `r`.
fn blocked_lq(f: &mut Factor, n: usize, r0: usize, m: usize) -> usize {
    let nf = f.free;
    debug_assert!(m <= nf);
    let mut p0 = r0;
    while p0 < m {
        let pe = (p0 + 4).min(m);
        // NaN-safe: a row that is not clearly independent goes to the pivoted LQ.
        let stop = householder_panel(
            &mut f.t,
            &mut f.hv,
            n,
            &mut f.hbeta,
            p0,
            pe - p0,
            nf,
            &f.thr,
            1e6,
        );
        if let Some(j) = stop {
            // Rows below the panel still lack the panel's reflectors p0..j.
            if j > p0 && pe < m {
                let off = p0 * n + p0;
                let rows = m - pe;
                apply_reflectors_rows(
                    &f.hv[off..],
                    n,
                    &f.hbeta[p0..],
                    j - p0,
                    nf - p0,
                    &mut f.t[pe * n + p0..],
                    n,
                    rows,
                    false,
                );
            }
            for s in j..m {
                let tail = &f.t[s * n + j..s * n + nf];
                f.rem[s] = dot(tail, tail);
                f.remref[s] = f.rem[s];
            }
            return j;
        }
        if pe < m {
            let rows = m - pe;
            if pe == p0 + 4 {
                apply_reflector_block4(
                    &f.hv,
                    n,
                    &f.hbeta,
                    p0,
                    nf,
                    &mut f.t[pe * n..],
                    n,
                    rows,
                    false,
                );
            } else {
                let off = p0 * n + p0;
                apply_reflectors_rows(
                    &f.hv[off..],
                    n,
                    &f.hbeta[p0..],
                    pe - p0,
                    nf - p0,
                    &mut f.t[pe * n + p0..],
                    n,
                    rows,
                    false,
                );
            }
        }
        p0 = pe;
    }
    m
}

/// Row-pivoted LQ of rows `r0..m` (columns `r0..f`, the first `r0` reflectors already applied):
/// the row of largest remaining norm above its rank threshold becomes the next pivot, its
/// Householder reflector (from the right) is applied to the rows below. Returns the rank.
fn pivoted_lq(f: &mut Factor, n: usize, r0: usize, m: usize) -> usize {
    let nf = f.free;
    let mut r = r0;
    while r < m && r < nf {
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
        let v = &mut f.hv[r * n + r..r * n + nf];
        v.copy_from_slice(&f.t[r * n + r..r * n + nf]);
        let (beta, alpha) = make_householder(v);
        f.hbeta[r] = beta;
        f.t[r * n + r] = alpha;
        f.t[r * n + r + 1..r * n + nf].fill(0.0);
        let v = &f.hv[r * n + r..r * n + nf];
        if m > r + 1 {
            let rows = m - r - 1;
            reflect_rows(
                v,
                beta,
                &mut f.t[(r + 1) * n + r..],
                n,
                rows,
                &mut f.mult[..rows],
            );
        }
        for s in r + 1..m {
            let row = &f.t[s * n + r..s * n + nf];
            let lead = f.mult[s - r - 1];
            // Downdate the remaining norm (LAPACK xLAQP2 style); recompute when cancellation
            // would make it inaccurate.
            let down = f.rem[s] - lead * lead;
            f.rem[s] = if down > 1e-6 * f.remref[s] {
                down
            } else {
                let exact = dot(&row[1..], &row[1..]);
                f.remref[s] = exact;
                exact
            };
        }
        r += 1;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn uniform(rng: &mut impl Rng) -> f64 {
        2.0 * rng.random::<f64>() - 1.0
    }

    /// An orthonormal `n × f` basis (row-major, stride `n`) by twice-iterated Gram–Schmidt.
    fn orthonormal(rng: &mut impl Rng, n: usize, f: usize, z: &mut [f64]) {
        let mut cols: Vec<Vec<f64>> = Vec::new();
        while cols.len() < f {
            let mut c: Vec<f64> = (0..n).map(|_| uniform(rng)).collect();
            for _ in 0..2 {
                for q in &cols {
                    let d = dot(&c, q);
                    axpy(-d, q, &mut c);
                }
            }
            let norm = dot(&c, &c).sqrt();
            if norm > 1e-3 {
                c.iter_mut().for_each(|x| *x /= norm);
                cols.push(c);
            }
        }
        for (j, c) in cols.iter().enumerate() {
            for q in 0..n {
                z[q * n + j] = c[q];
            }
        }
    }

    /// Largest entry-wise error of an updated tall factor against its definition for the
    /// current `Z` and `x_in`: `W [R; 0] Πᵀ = A_k Z`, `W tgt = b − A_k x_in`, `R` triangular, the
    /// swap reflectors equal to `Π`, and the step `Π R⁻¹ tgt` equal to a fresh factorisation's.
    fn factor_error(
        f: &Factor,
        level: &Level,
        state: &[RowState],
        n: usize,
        settings: &Settings,
    ) -> f64 {
        let (m, nf) = (f.m, f.free);
        assert_eq!(f.rank, nf);
        let mut err = 0.0f64;
        let mut fz = vec![0.0; n];
        for c in 0..nf {
            let mut col = vec![0.0; m];
            for (s, cs) in col.iter_mut().enumerate().take(nf) {
                *cs = f.t[s * n + c];
                if s > c {
                    err = err.max(cs.abs());
                }
            }
            f.apply_w(&mut col);
            for (s, cs) in col.iter().enumerate() {
                level.times(f.act[s], &f.z, n, nf, &mut fz);
                err = err.max((cs - fz[f.perm[c]]).abs());
            }
        }
        for s in nf..m {
            for c in 0..nf {
                err = err.max(f.t[s * n + c].abs());
            }
        }
        let mut w = f.tgt[..m].to_vec();
        f.apply_w(&mut w);
        for (s, ws) in w.iter().enumerate() {
            let i = f.act[s];
            let target = if state[i] == RowState::Upper {
                level.upper(i)
            } else {
                level.lower(i)
            };
            err = err.max((ws - (target - level.dot(i, &f.x_in))).abs());
        }
        // The swap reflectors are Π.
        let y: Vec<f64> = (0..nf).map(|c| 1.0 + c as f64).collect();
        let mut du = y.clone();
        apply_reflectors(&f.hv, n, &f.hbeta, nf, nf, &mut du, true);
        for c in 0..nf {
            err = err.max((du[f.perm[c]] - y[c]).abs());
        }
        // Same least-squares step as a fresh column-pivoted QR of the same rows.
        let step = |f: &mut Factor| {
            let (mut gram, mut rhs) = (vec![0.0; n * n], vec![0.0; n]);
            solve_level(f, n, 0.0, 0, &mut gram, &mut rhs);
            let mut du = vec![0.0; nf];
            for c in 0..nf {
                du[f.perm[c]] = f.y[c];
            }
            du
        };
        let mut upd = f.clone();
        let mut fresh = Factor::new(n, f.cap);
        fresh.free = nf;
        fresh.z_identity = false;
        fresh.z.copy_from_slice(&f.z);
        fresh.x_in.copy_from_slice(&f.x_in);
        let mut cm = vec![0.0; f.cap * n];
        let rtol2 = settings.rank_tolerance * settings.rank_tolerance;
        assert!(matches!(
            tall_level(&mut fresh, level, state, n, rtol2, settings, &mut cm),
            Tall::Done(_)
        ));
        fresh.rank = nf;
        fresh.left_qr = true;
        for (a, b) in step(&mut upd).iter().zip(&step(&mut fresh)) {
            err = err.max((a - b).abs() / (1.0 + b.abs()));
        }
        err
    }

    /// The LQ in blocks of four ([`lq`]: unpivoted while rows are clearly independent, pivoted
    /// from the first that is not) against the row-pivoted LQ alone: same rank, and both
    /// factorisations reproduce the rows (`a_s = t_s H_{r−1}…H_0`), with `t_s` lower triangular
    /// for pivots and a negligible remainder for dependent rows. Dependent rows (combinations of
    /// earlier ones, exact repeats, zero rows) sit inside and at the edges of the panels of four,
    /// and the factorisation continues from `r0 > 0` as when inequality rows follow a level's
    /// equality rows.
    #[test]
    fn blocked_lq_matches_the_pivoted_lq() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let rtol2 = 1e-18;
        let mut blocked_rows = 0;
        for case in 0..120 {
            let n = 12 + case % 37;
            let m = 8 + (case * 7) % (n - 7);
            let split = if case % 3 == 0 { m / 3 } else { 0 };
            let mut level = Level::with_capacity(n, m);
            let mut rows: Vec<Vec<f64>> = Vec::new();
            for i in 0..m {
                let kind = (case + i * 5) % 11;
                let row: Vec<f64> = if i > 1 && kind == 3 {
                    // A combination of two earlier rows.
                    let (a, b) = (uniform(&mut rng), uniform(&mut rng));
                    (0..n)
                        .map(|c| a * rows[i - 1][c] + b * rows[i / 2][c])
                        .collect()
                } else if i > 0 && kind == 7 {
                    rows[i - 1].clone()
                } else if case % 10 == 9 && i == m / 2 {
                    vec![0.0; n]
                } else {
                    (0..n).map(|_| uniform(&mut rng)).collect()
                };
                level.push_eq(&row, uniform(&mut rng)).unwrap();
                rows.push(row);
            }
            let mut fresh = Factor::new(n, m);
            fresh.free = n;
            for i in 0..m {
                gather_row(&mut fresh, &level, i, RowState::Equal, i, n, rtol2);
                let row = &fresh.t[i * n..(i + 1) * n];
                fresh.rem[i] = dot(row, row);
                fresh.remref[i] = fresh.rem[i];
            }
            let run = |f: &mut Factor, blocked: bool| {
                let first = if blocked {
                    lq(f, n, 0, split)
                } else {
                    pivoted_lq(f, n, 0, split)
                };
                if split > 0 && m > split {
                    let block = &mut f.t[split * n..];
                    apply_reflectors_rows(&f.hv, n, &f.hbeta, first, n, block, n, m - split, false);
                    for s in split..m {
                        let tail = &f.t[s * n + first..s * n + n];
                        f.rem[s] = dot(tail, tail);
                        f.remref[s] = f.rem[s];
                    }
                }
                if blocked {
                    lq(f, n, first, m)
                } else {
                    pivoted_lq(f, n, first, m)
                }
            };
            let (mut a, mut b) = (fresh.clone(), fresh);
            let ra = run(&mut a, true);
            let rb = run(&mut b, false);
            assert_eq!(ra, rb, "case {case}: rank {ra} vs {rb} ({m} x {n})");
            for f in [&a, &b] {
                for s in 0..m {
                    let mut y = f.t[s * n..(s + 1) * n].to_vec();
                    if s < ra {
                        assert!(y[s + 1..].iter().all(|&v| v == 0.0), "case {case}: row {s}");
                    } else {
                        let tail = dot(&y[ra..], &y[ra..]).sqrt();
                        assert!(tail < 1e-9, "case {case}: dependent row {s} keeps {tail}");
                    }
                    apply_reflectors(&f.hv, n, &f.hbeta, ra, n, &mut y, true);
                    let orig = &rows[f.act[s]];
                    for (c, (u, w)) in y.iter().zip(orig).enumerate() {
                        assert!(
                            (u - w).abs() < 1e-12,
                            "case {case}: row {s} col {c}: {u} vs {w}"
                        );
                    }
                }
            }
            // Cases where the blocked path factorised rows beyond the pivoted one's order.
            blocked_rows += (0..ra).filter(|&s| a.act[s] != b.act[s]).count();
        }
        assert!(
            blocked_rows > 100,
            "the blocked path ran on {blocked_rows} rows only"
        );
    }

    /// Levels below a level refilled with other rows are not copied (their factorisation cannot
    /// be kept while a level above changes); once the levels above repeat, the next solve copies
    /// them and the one after keeps them. Fresh `Level` objects each call (no revision match).
    #[test]
    fn levels_below_a_refilled_level_are_copied_once_it_repeats() {
        let build = |t: f64| {
            let mut top = Level::with_capacity(4, 1);
            top.push_eq(&[1.0, t, 0.0, 0.0], 1.0).unwrap();
            let mut low = Level::with_capacity(4, 2);
            low.push_eq(&[0.0, 0.0, 1.0, 1.0], 2.0).unwrap();
            low.push_ineq(&[0.0, 1.0, 0.0, 1.0], -1.0, 1.0).unwrap();
            vec![top, low]
        };
        let mut ws = Workspace::new(4, &[1, 2]);
        ws.factors_current = true;
        let s = Settings::default();
        let mut kept = |t: f64, warm: bool| ws.unchanged_levels(&build(t), &s, warm);
        assert_eq!(kept(0.0, false), 0);
        assert_eq!(kept(0.0, true), 2);
        assert_eq!(kept(1.0, true), 0);
        assert_eq!(kept(1.0, true), 1);
        assert_eq!(kept(1.0, true), 2);
        assert_eq!(kept(2.0, true), 0);
        assert_eq!(kept(3.0, true), 0);
        assert_eq!(kept(3.0, true), 1);
        assert_eq!(kept(3.0, true), 2);
    }

    /// A two-level TSID-like hierarchy in `n` variables: `neq` hard equalities and `nin` hard
    /// inequalities around a point (feasible), then `m1` cost rows whose columns are scaled by
    /// `1, s, s², …` up to `cond` (so `cond` is about the cost's condition number).
    fn tsid_pair(rng: &mut impl Rng, n: usize, neq: usize, nin: usize, cond: f64) -> Vec<Level> {
        let x0: Vec<f64> = (0..n).map(|_| uniform(rng)).collect();
        let mut hard = Level::with_capacity(n, neq + nin + 2);
        let mut a = vec![0.0; n];
        for _ in 0..neq {
            a.iter_mut().for_each(|v| *v = uniform(rng));
            hard.push_eq(&a, dot(&a, &x0)).unwrap();
        }
        for _ in 0..nin {
            a.iter_mut().for_each(|v| *v = uniform(rng));
            let s = dot(&a, &x0);
            hard.push_ineq(
                &a,
                s - 0.5 - rng.random::<f64>(),
                s + 0.1 * rng.random::<f64>(),
            )
            .unwrap();
        }
        let m1 = n + n / 2;
        let mut cost = Level::with_capacity(n, m1);
        let step = cond.powf(1.0 / (n.max(2) - 1) as f64);
        for _ in 0..m1 {
            let mut scale = 1.0;
            for v in &mut a {
                *v = scale * uniform(rng);
                scale /= step;
            }
            cost.push_eq(&a, dot(&a, &x0) + 3.0 * uniform(rng)).unwrap();
        }
        vec![hard, cost]
    }

    /// Same status, `x` within 1e-8 (1 + |x|), violations within 1e-9 (1 + w) and, with
    /// `rows`, the same active rows at every level.
    fn assert_same_solution(a: &Solution, b: &Solution, what: &str, rows: bool) {
        assert_eq!(a.status, b.status, "{what}");
        for (x, y) in a.x.iter().zip(&b.x) {
            assert!(
                (x - y).abs() <= 1e-8 * (1.0 + y.abs()),
                "{what}: x {x} vs {y}"
            );
        }
        for (x, y) in a.violations().zip(b.violations()) {
            assert!((x - y).abs() <= 1e-9 * (1.0 + y), "{what}: {x:e} vs {y:e}");
        }
        if rows {
            for (ra, rb) in a.levels.iter().zip(&b.levels) {
                assert_eq!(ra.active_rows, rb.active_rows, "{what}");
            }
        }
    }

    /// The cold start that ends at the guess's point (no second factorisation) gives the
    /// solution and active rows of the loop without the guess, leaves its factors marked stale,
    /// and the warm start after it (which refactorises) gives the same again; an ill-conditioned
    /// cost or a contradictory hard level goes through the loop instead.
    #[test]
    fn cold_start_at_the_guess_matches_the_loop_and_warm_starts() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x05ee_d00a);
        let on = Settings::default();
        let off = Settings::default().cold_start_guess(false);
        let mut at_guess = 0;
        for case in 0..60 {
            let n = rng.random_range(6..=30);
            // Ill-conditioned costs: beyond the guess's Cholesky (1e7), or within it but
            // beyond the check of the point (3e4).
            let cond = match case % 8 {
                3 => 3e4,
                7 => 1e7,
                _ => 3.0,
            };
            let mut levels = tsid_pair(&mut rng, n, n / 3, n, cond);
            let contradictory = case % 10 == 9;
            if contradictory {
                let a: Vec<f64> = (0..n).map(|_| uniform(&mut rng)).collect();
                levels[0].push_eq(&a, 1.0).unwrap();
                levels[0].push_eq(&a, -1.0).unwrap();
            }
            let caps: Vec<usize> = levels.iter().map(|l| l.rows()).collect();
            let mut ws = Workspace::new(n, &caps);
            let with = ws.solve(&levels, &on).unwrap().clone();
            let stale = ws.factors_stale;
            assert_eq!(ws.factors_current, !stale);
            let warm = ws.solve(&levels, &on).unwrap().clone();
            assert!(ws.factors_current && !ws.factors_stale);
            // From the optimal active set, one eHQP solve (stale factors kept as if current
            // would still converge, in many more iterations).
            assert_eq!(warm.iterations, 1, "case {case}: warm start");
            ws.reset_warm_start();
            let without = ws.solve(&levels, &off).unwrap().clone();
            let what = format!("case {case} (n = {n}, cond {cond:e})");
            assert_same_solution(&with, &without, &what, false);
            assert_same_solution(&warm, &without, &what, false);
            if stale {
                at_guess += 1;
                assert!(cond < 1e3 && !contradictory, "{what}: ended at the guess");
                assert_eq!(with.status, Status::Optimal);
                for (a, b) in with.levels.iter().zip(&without.levels) {
                    assert_eq!(a.active_rows, b.active_rows, "{what}");
                }
            }
        }
        assert!(
            at_guess >= 25,
            "only {at_guess} cold starts ended at the guess"
        );
    }

    /// The two-level cold start on elimination's basis gives the solution and active rows of
    /// the cold start on the LQ's orthonormal basis and of the loop without the guess: random
    /// pairs with well-conditioned, badly scaled (columns over six orders of magnitude) and
    /// nearly dependent equality rows (one a combination of two others to 1e-3), ill-conditioned
    /// costs, and redundant equality rows, which elimination refuses (the LQ decides the rank).
    #[test]
    fn cold_start_by_elimination_matches_the_lq_basis_and_the_loop() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x0e11_4a7e);
        let on = Settings::default();
        let off = Settings::default().cold_start_guess(false);
        let (mut eliminated, mut at_guess) = (0, 0);
        for case in 0..120 {
            let n = rng.random_range(4..=40);
            let neq = rng.random_range(1..n.min(25));
            let kind = case % 6;
            let cond = if kind == 5 { 3e4 } else { 3.0 };
            let mut levels = tsid_pair(&mut rng, n, neq, n, cond);
            // Level 0 again around a point x0 it holds at: columns scaled (kind 4), then a
            // combination of the first two equality rows, exact (2) or off by 1e-3 (3).
            let x0: Vec<f64> = (0..n).map(|_| uniform(&mut rng)).collect();
            let col_scale: Vec<f64> = (0..n)
                .map(|_| {
                    if kind == 4 {
                        10f64.powf(3.0 * uniform(&mut rng))
                    } else {
                        1.0
                    }
                })
                .collect();
            let mut hard = Level::with_capacity(n, neq + n + 1);
            let mut rows = Vec::new();
            for i in 0..neq + n {
                let a: Vec<f64> = (0..n).map(|c| uniform(&mut rng) * col_scale[c]).collect();
                let s = dot(&a, &x0);
                if i < neq {
                    hard.push_eq(&a, s).unwrap();
                    rows.push(a);
                } else {
                    hard.push_ineq(
                        &a,
                        s - 0.5 - rng.random::<f64>(),
                        s + 0.1 * rng.random::<f64>(),
                    )
                    .unwrap();
                }
            }
            if (kind == 2 || kind == 3) && neq >= 2 {
                let noise = if kind == 3 { 1e-3 } else { 0.0 };
                let a: Vec<f64> = (0..n)
                    .map(|c| 0.5 * rows[0][c] - 2.0 * rows[1][c] + noise * uniform(&mut rng))
                    .collect();
                hard.push_eq(&a, dot(&a, &x0)).unwrap();
            }
            levels[0] = hard;
            let caps: Vec<usize> = levels.iter().map(|l| l.rows()).collect();
            let what = format!("case {case} (n = {n}, {neq} equalities, kind {kind})");
            let mut ws = Workspace::new(n, &caps);
            let with = ws.solve(&levels, &on).unwrap().clone();
            let used = ws.eliminated;
            if kind == 2 && neq >= 2 {
                assert!(!used, "{what}: dependent rows eliminated");
            }
            eliminated += used as usize;
            at_guess += (used && ws.factors_stale) as usize;
            let warm = ws.solve(&levels, &on).unwrap().clone();
            assert_eq!(warm.iterations, 1, "{what}: warm start");
            ws.reset_warm_start();
            ws.eliminate = false;
            let lq = ws.solve(&levels, &on).unwrap().clone();
            assert!(!ws.eliminated);
            ws.reset_warm_start();
            let without = ws.solve(&levels, &off).unwrap().clone();
            assert_same_solution(&with, &without, &what, true);
            assert_same_solution(&lq, &without, &what, true);
            assert_same_solution(&warm, &without, &what, true);
        }
        assert!(
            eliminated >= 90 && at_guess >= 70,
            "{eliminated} cold starts eliminated, {at_guess} ended at the guess"
        );
    }

    /// A tall level updated by rotations, one column of `Z_{k−1}` leaving at a time (random
    /// reflectors, as the level above gains pivots), against its definition and a fresh
    /// factorisation after every update, down to one free dimension.
    #[test]
    fn tall_update_matches_a_fresh_factorisation() {
        let mut rng = ChaCha8Rng::seed_from_u64(2014);
        let settings = Settings::default();
        let rtol2 = settings.rank_tolerance * settings.rank_tolerance;
        let (mut worst, mut updates) = (0.0f64, 0);
        for trial in 0..40 {
            let n = rng.random_range(4..40);
            let mut nf = rng.random_range(2..=n);
            let m = nf + rng.random_range(0..12);
            let mut level = Level::with_capacity(n, m);
            let mut state = vec![RowState::Equal; m];
            let mut a = vec![0.0; n];
            for (i, st) in state.iter_mut().enumerate() {
                a.iter_mut().for_each(|x| *x = 3.0 * uniform(&mut rng));
                let b = uniform(&mut rng);
                if i % 3 == 0 {
                    level.push_ineq(&a, b - 1.0, b + 1.0).unwrap();
                    *st = if i % 2 == 0 {
                        RowState::Upper
                    } else {
                        RowState::Lower
                    };
                } else {
                    level.push_eq(&a, b).unwrap();
                }
            }
            let mut f = Factor::new(n, m);
            f.free = nf;
            f.z_identity = false;
            orthonormal(&mut rng, n, nf, &mut f.z);
            f.x_in.iter_mut().for_each(|x| *x = uniform(&mut rng));
            let mut cm = vec![0.0; m * n];
            assert!(matches!(
                tall_level(&mut f, &level, &state, n, rtol2, &settings, &mut cm),
                Tall::Done(_)
            ));
            f.rank = nf;
            f.left_qr = true;
            f.tall_qr = true;
            f.gn = 0;
            while nf >= 2 && f.gn + 3 * nf <= f.gi.len() {
                let mut v: Vec<f64> = (0..nf).map(|_| uniform(&mut rng)).collect();
                let (beta, _) = make_householder(&mut v);
                let d = uniform(&mut rng);
                let moved = (trial + nf) % 2 == 0;
                for q in 0..n {
                    let row = &mut f.z[q * n..q * n + nf];
                    apply_householder(&v, beta, row);
                    if moved {
                        f.x_in[q] += d * row[0];
                    }
                    row.copy_within(1.., 0);
                }
                tall_update(&mut f, &v, beta, nf, n, moved.then_some(d));
                if !moved {
                    refresh_targets(&mut f, &level, &state);
                }
                nf -= 1;
                updates += 1;
                let err = factor_error(&f, &level, &state, n, &settings);
                assert!(err < 1e-10, "trial {trial}, {nf} free: error {err:e}");
                worst = worst.max(err);
            }
        }
        eprintln!("{updates} tall updates, worst error {worst:e}");
        assert!(updates > 200);
    }

    /// Levels shaped like benchmark (a) (equalities and inequalities, then a tall cost), with
    /// extra levels, bounds and infeasible variants, solved cold and then warm-started along
    /// perturbed data (rows entering and leaving, levels kept from the previous solve, repeated
    /// data), some damped: with the updates and with every level refactorised, the same solution.
    #[test]
    fn updated_solves_match_refactorised_solves() {
        let mut rng = ChaCha8Rng::seed_from_u64(44);
        let (mut worst, mut updates, mut solves) = (0.0f64, 0, 0);
        for case in 0..60 {
            let n = rng.random_range(8..50);
            let neq = rng.random_range(0..n / 2);
            let nin = rng.random_range(1..n);
            let ncost = n + rng.random_range(0..10);
            let third = case % 3 == 0;
            let infeasible = case % 5 == 0;
            let x0: Vec<f64> = (0..n).map(|_| uniform(&mut rng)).collect();
            let rows: Vec<Vec<f64>> = (0..neq + nin + ncost + 6)
                .map(|_| (0..n).map(|_| uniform(&mut rng)).collect())
                .collect();
            let noise: Vec<f64> = (0..rows.len()).map(|_| uniform(&mut rng)).collect();
            // `t` moves the hard level (and the third), `tc` the cost only.
            let build = |t: f64, tc: f64| {
                let mut hard = Level::with_capacity(n, neq + nin + 3);
                for i in 0..neq {
                    hard.push_eq(&rows[i], dot(&rows[i], &x0) + 0.1 * t * noise[i])
                        .unwrap();
                }
                for i in neq..neq + nin {
                    let s = dot(&rows[i], &x0) + t * noise[i];
                    let (lo, up) = (s - 1.0 - noise[i].abs(), s + 0.2 * noise[i].abs());
                    let (lo, up) = match i % 4 {
                        0 => (f64::NEG_INFINITY, up),
                        1 => (lo, f64::INFINITY),
                        _ => (lo, up),
                    };
                    hard.push_ineq(&rows[i], lo, up).unwrap();
                }
                hard.push_bound(0, -0.5, 0.5).unwrap();
                if infeasible {
                    // The same row as equality 0 with another target.
                    let r = &rows[neq + nin + ncost];
                    hard.push_eq(r, dot(r, &x0) + 0.5).unwrap();
                    hard.push_ineq(r, dot(r, &x0) - 1.0, dot(r, &x0) - 0.5)
                        .unwrap();
                } else {
                    hard.push_bound(1, -0.8, 0.9).unwrap();
                }
                let mut cost = Level::with_capacity(n, ncost);
                for i in neq + nin..neq + nin + ncost {
                    cost.push_eq(&rows[i], dot(&rows[i], &x0) + 3.0 * noise[i] + tc)
                        .unwrap();
                }
                let mut levels = vec![hard, cost];
                if third {
                    let mut last = Level::with_capacity(n, 3);
                    for i in 0..3 {
                        let r = &rows[neq + nin + ncost + 3 + i];
                        last.push_ineq(r, -0.1, 0.1 + t).unwrap();
                    }
                    levels.insert(1, last);
                }
                levels
            };
            let caps: Vec<usize> = build(0.0, 0.0).iter().map(|l| l.capacity()).collect();
            let mut upd = Workspace::new(n, &caps);
            let mut refac = Workspace::new(n, &caps);
            refac.updates = false;
            for step in 0..9 {
                // Every third step keeps the data above the cost (those levels keep their
                // factors, rows still enter them), every third repeats the last data.
                let t = 0.05 * (step / 3) as f64;
                let tc = 0.05 * (step - step % 3 / 2) as f64;
                let levels = build(t, tc);
                let damped = case % 4 == 1;
                let settings = Settings::default()
                    .warm_start(step % 4 != 0)
                    .damping(if damped { 1e-3 } else { 0.0 });
                let a = upd.solve(&levels, &settings).unwrap().clone();
                let b = refac.solve(&levels, &settings).unwrap();
                assert_eq!(a.status, b.status, "case {case} step {step}");
                assert_ne!(a.status, Status::IterationLimit, "case {case} step {step}");
                for (k, (va, vb)) in a.violations().zip(b.violations()).enumerate() {
                    let err = (va - vb).abs() / (1.0 + vb);
                    assert!(
                        err < 1e-10,
                        "case {case} step {step} level {k}: {va} vs {vb}"
                    );
                }
                for (xa, xb) in a.x.iter().zip(&b.x) {
                    let err = (xa - xb).abs() / (1.0 + xb.abs());
                    worst = worst.max(err);
                    assert!(err < 1e-10, "case {case} step {step}: x {xa} vs {xb}");
                }
                solves += 1;
            }
            updates += upd.tall_updates;
            assert_eq!(refac.tall_updates, 0);
        }
        eprintln!("{solves} solves, {updates} tall updates, worst x difference {worst:e}");
        assert!(updates > 200, "only {updates} tall updates");
    }
}
