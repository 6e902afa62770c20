//! A guess of the active inequality rows for a cold start: the dual active-set method of
//! Goldfarb & Idnani (1983) on the least-distance problem of one level's inequality rows under
//! the next level's objective.
//!
//! When the next level's rows are of full column rank over the free dimensions `Z` (`F = A Z`,
//! `RᵀR = FᵀF`), its objective over `x = x_0 + Z z` is `‖w‖²` plus a constant in the
//! coordinates `w = R z − t` (`x = x* + Z R⁻¹ w`, `x*` its minimiser), and inequality row `c`
//! reads `l ≤ c·x* + g·w ≤ u` with `g = R⁻ᵀ Zᵀ cᵀ`: the least-distance problem `min ½‖w‖²`
//! subject to `l − c·x* ≤ g·w ≤ u − c·x*` (built by `Workspace::guess_active_rows`). Its dual
//! active-set method (as DAQP's) starts at the unconstrained minimum `w = 0`, adds the most
//! violated row and drops rows whose multiplier would change sign, in O(k m) per step for `k`
//! active of `m` rows on the rows' Gram matrix, instead of one HCOD update per row. The active
//! set it ends with is only a guess for the HQP active set (the solver goes on from it with its
//! own primal steps and lexicographic dual check, so the solution stays the exact one): `None`
//! when the rows look infeasible or the method runs past its step limit.

use super::kernels::{
    add_combination, add_gathered4, axpy, combination4, combination4_indexed, dot,
};

/// Scratch of [`Ldp::solve`], sized once.
#[derive(Debug, Clone)]
pub(super) struct Ldp {
    /// Active rows (indices into the problem's rows), their side (+1 upper, −1 lower) and
    /// multipliers.
    pub act: Vec<usize>,
    pub side: Vec<f64>,
    pub lambda: Vec<f64>,
    k: usize,
    /// Cholesky factor `L` of `M = A_A A_Aᵀ` (row-major, stride `cap`), `A_A` the active rows
    /// times their sides.
    l: Vec<f64>,
    /// `1 / L_jj` (the triangular solves multiply: no division on their dependent chains).
    dinv: Vec<f64>,
    cap: usize,
    q: Vec<f64>,
    r: Vec<f64>,
    /// `g_i·w` of every row, and `g_i·z` of the step direction `z`.
    gw: Vec<f64>,
    gz: Vec<f64>,
    /// Rows of the Gram matrix `g_i·g_j` (stride `rows`), formed when row `i` is first chosen
    /// to enter (`have[i]`): only the rows that enter are ever needed.
    gram: Vec<f64>,
    have: Vec<bool>,
    rows: usize,
}

impl Ldp {
    /// Scratch for `rows` rows of length at most `n` (at most `n` of them active).
    pub fn new(n: usize, rows: usize) -> Self {
        let cap = n.max(1);
        Self {
            act: vec![0; cap],
            side: vec![0.0; cap],
            lambda: vec![0.0; cap],
            k: 0,
            l: vec![0.0; cap * cap],
            dinv: vec![0.0; cap],
            cap,
            q: vec![0.0; cap],
            r: vec![0.0; cap],
            gw: vec![0.0; rows],
            gz: vec![0.0; rows],
            gram: vec![0.0; rows * rows],
            have: vec![false; rows],
            rows,
        }
    }

    /// `min ½‖w‖²` subject to `lo_i ≤ g_i·w ≤ up_i`, `i < m ≤ rows` (`lo_i < up_i`, either
    /// possibly infinite; at most `f` rows independent), for the rows `g_i = g[i*gs ..][..f]`
    /// and their transpose `gt[c*gts ..][..m]`. Every step works on rows of the Gram matrix
    /// `g_i·g_j` alone (`w = −Σ λ_j σ_j g_j` is never formed), each formed when its row first
    /// enters. A row counts as violated beyond `tol_i`. Returns the number of active rows
    /// (listed in `act`, `side`, `lambda`), or `None` when the rows are infeasible (or
    /// degenerate beyond the method) or `max_steps` steps are spent.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        g: &[f64],
        gs: usize,
        gt: &[f64],
        gts: usize,
        f: usize,
        m: usize,
        lo: &[f64],
        up: &[f64],
        tol: &[f64],
        max_steps: usize,
    ) -> Option<usize> {
        self.have[..m].fill(false);
        let mut gram = std::mem::take(&mut self.gram);
        let found = self.solve_on(&mut gram, g, gs, gt, gts, f, m, lo, up, tol, max_steps);
        self.gram = gram;
        found
    }

    #[allow(clippy::too_many_arguments)]
    fn solve_on(
        &mut self,
        gram: &mut [f64],
        g: &[f64],
        gs: usize,
        gt: &[f64],
        gts: usize,
        f: usize,
        m: usize,
        lo: &[f64],
        up: &[f64],
        tol: &[f64],
        max_steps: usize,
    ) -> Option<usize> {
        let cap = self.cap;
        let rs = self.rows;
        self.k = 0;
        self.gw[..m].fill(0.0);
        let mut steps = 0;
        loop {
            // The most violated row (violation over its tolerance).
            let mut best: Option<(f64, usize, f64)> = None;
            for i in 0..m {
                let s = self.gw[i];
                let (v, side) = if s > up[i] + tol[i] {
                    (s - up[i], 1.0)
                } else if s < lo[i] - tol[i] {
                    (lo[i] - s, -1.0)
                } else {
                    continue;
                };
                let v = v / tol[i];
                if best.is_none_or(|(b, _, _)| v > b) {
                    best = Some((v, i, side));
                }
            }
            let Some((_, p, side)) = best else {
                return Some(self.k);
            };
            if self.act[..self.k].contains(&p) {
                // Active yet violated: the factor has lost accuracy.
                return None;
            }
            if !self.have[p] {
                // Row p of the Gram matrix, G g_p (through Gᵀ).
                let out = &mut gram[p * rs..p * rs + m];
                out.fill(0.0);
                add_combination(&g[p * gs..p * gs + f], gt, gts, m, out);
                self.have[p] = true;
            }
            let gram: &[f64] = gram;
            let grow = |i: usize| &gram[i * rs..i * rs + m];
            let bound = if side > 0.0 { up[p] } else { lo[p] };
            let app = gram[p * rs + p];
            // The added row's multiplier, raised by partial steps that drop other rows.
            let mut lp = 0.0;
            loop {
                steps += 1;
                if steps > max_steps {
                    return None;
                }
                let k = self.k;
                // q = A_A a_p, then M r = q through L (forward: l = L⁻¹ q kept in q).
                for j in 0..k {
                    self.q[j] = self.side[j] * side * gram[self.act[j] * rs + p];
                }
                // (Short vectors: plain loops rather than the kernels' calls.)
                for j in 0..k {
                    let lj = &self.l[j * cap..j * cap + j];
                    let s: f64 = lj.iter().zip(&self.q[..j]).map(|(a, b)| a * b).sum();
                    self.q[j] = (self.q[j] - s) * self.dinv[j];
                }
                let ll: f64 = self.q[..k].iter().map(|v| v * v).sum();
                self.r[..k].copy_from_slice(&self.q[..k]);
                // Lᵀ r = l by columns of L (rows of the row-major factor): contiguous updates.
                for j in (0..k).rev() {
                    let rj = self.r[j] * self.dinv[j];
                    self.r[j] = rj;
                    for (ri, &lji) in self.r[..j].iter_mut().zip(&self.l[j * cap..j * cap + j]) {
                        *ri -= lji * rj;
                    }
                }
                // z = a_p − A_Aᵀ r, the primal direction (orthogonal to the active rows),
                // through its products G z with every row.
                let zz = app - ll;
                let independent = zz > 1e-12 * app && k < f;
                let viol = side * (self.gw[p] - bound);
                let t1 = if independent {
                    viol / zz
                } else {
                    f64::INFINITY
                };
                let mut t2 = f64::INFINITY;
                let mut drop = None;
                for j in 0..k {
                    if self.r[j] > 0.0 {
                        let t = self.lambda[j] / self.r[j];
                        if t < t2 {
                            t2 = t;
                            drop = Some(j);
                        }
                    }
                }
                let t = t1.min(t2);
                if !t.is_finite() {
                    return None;
                }
                // w ← w − t z (as G w), λ_A ← λ_A − t r, λ_p ← λ_p + t.
                if independent {
                    let gz = &mut self.gz[..m];
                    for (o, &gp) in gz.iter_mut().zip(grow(p)) {
                        *o = side * gp;
                    }
                    for j in 0..k {
                        axpy(-self.r[j] * self.side[j], grow(self.act[j]), gz);
                    }
                    axpy(-t, gz, &mut self.gw[..m]);
                }
                for j in 0..k {
                    self.lambda[j] = (self.lambda[j] - t * self.r[j]).max(0.0);
                }
                lp += t;
                if t1 <= t2 {
                    // Full step: p joins; L gains the row [l, √(zz)].
                    if k >= cap {
                        return None;
                    }
                    self.l[k * cap..k * cap + k].copy_from_slice(&self.q[..k]);
                    self.l[k * cap + k] = zz.sqrt();
                    self.dinv[k] = 1.0 / self.l[k * cap + k];
                    self.act[k] = p;
                    self.side[k] = side;
                    self.lambda[k] = lp;
                    self.k = k + 1;
                    break;
                }
                // Partial step: row `j` leaves (its multiplier reached zero); refactorise M.
                if let Some(j) = drop {
                    self.act.copy_within(j + 1..k, j);
                    self.side.copy_within(j + 1..k, j);
                    self.lambda.copy_within(j + 1..k, j);
                    self.k = k - 1;
                    if !self.refactor(gram) {
                        return None;
                    }
                }
            }
        }
    }

    /// Cholesky of `M = A_A A_Aᵀ` from scratch (after a row left); false when it is not clearly
    /// positive definite.
    fn refactor(&mut self, gram: &[f64]) -> bool {
        let (cap, k, gs) = (self.cap, self.k, self.rows);
        for a in 0..k {
            let ia = self.act[a];
            for b in 0..=a {
                let ib = self.act[b];
                let mut s = self.side[a] * self.side[b] * gram[ia * gs + ib];
                s -= dot(&self.l[a * cap..a * cap + b], &self.l[b * cap..b * cap + b]);
                if a == b {
                    // NaN-safe: a pivot that is not clearly positive fails.
                    if s.partial_cmp(&(1e-12 * gram[ia * gs + ia]))
                        != Some(std::cmp::Ordering::Greater)
                    {
                        return false;
                    }
                    self.l[a * cap + a] = s.sqrt();
                    self.dinv[a] = 1.0 / self.l[a * cap + a];
                } else {
                    self.l[a * cap + b] = s / self.l[b * cap + b];
                }
            }
        }
        true
    }
}

/// A basis of the null space of equality rows `A x = b` (`m × n`, `m < n`) by the LU
/// factorisation of `Aᵀ` with partial pivoting, `P Aᵀ = L U` (the pivots chosen among the
/// columns of `A`: every multiplier is at most 1 in magnitude), whose null-space basis `Z = Pᵀ
/// [−L_1⁻ᵀ L_2ᵀ; I]` (`L_1` the leading `m × m` block of `L`) is the stable one of Fletcher &
/// Johnson (1997). Row `j` of `A` is column `j` of `Aᵀ`: right-looking in panels of four rows,
/// each row pivoted on its largest remaining entry (the columns swapped in every row) and scaled
/// into its column of `L`, the rows below the panel updated by the panel's four rows at once.
/// `b` rides along as one more column of `A` (a row of `Aᵀ` that is never a pivot), so it ends
/// as `U⁻ᵀ b` and the back substitution that forms `−L_1⁻ᵀ L_2ᵀ` gives `x_0 = Pᵀ [L_1⁻ᵀ U⁻ᵀ b;
/// 0]`, `A x_0 = b`, with it. About `m² (n − m/3) / 2 + m² f / 2` multiply-adds (`f = n − m`;
/// 47 k for 36 rows of 60) against the LQ's `m² (n − m/3)` and the `2 m f (n − m/2)` of
/// forming its orthonormal `Z` (135 k): the cold start's guess needs a basis of `ker A`, not an
/// orthonormal one, and the `f` unit rows of this `Z` cost nothing in products `a Z`.
#[derive(Debug, Clone)]
pub(super) struct Elimination {
    /// The rows being factorised (stride `s`, `n + 1` rounded up to eight: `b` after the `n`
    /// coefficients, then zeros; `U` left of the diagonal, the pivot on it, `L`'s column right
    /// of it).
    w: Vec<f64>,
    /// Column permutation (column `j` of `A Pᵀ` is column `perm[j]` of `A`).
    perm: Vec<usize>,
    /// `[D, y]` in pivot order (stride `s`): `D = −L_1⁻ᵀ L_2ᵀ`, the rows of `Z` at the pivot
    /// columns, and `y = L_1⁻ᵀ U⁻ᵀ b`, `x_0` there; the coefficients of one substitution step.
    d: Vec<f64>,
    coef: Vec<f64>,
    /// The basis `Z` (`n × f`, stride `n`) and the particular solution `x_0`.
    pub z: Vec<f64>,
    pub x0: Vec<f64>,
    /// `f = n − m`.
    pub free: usize,
    /// `‖D‖_F²` (`‖Z‖_F² = f + ‖D‖_F²`).
    pub d_norm2: f64,
    n: usize,
    s: usize,
    m: usize,
}

impl Elimination {
    /// Scratch for at most `rows` rows of `n` entries.
    pub fn new(n: usize, rows: usize) -> Self {
        let rows = rows.min(n);
        let s = (n + 1).next_multiple_of(8);
        Self {
            w: vec![0.0; rows * s],
            perm: vec![0; n],
            d: vec![0.0; rows * s],
            coef: vec![0.0; rows],
            z: vec![0.0; n * n],
            x0: vec![0.0; n],
            free: n,
            d_norm2: 0.0,
            n,
            s,
            m: 0,
        }
    }

    /// Most rows [`Self::row_mut`] takes.
    pub fn capacity(&self) -> usize {
        self.coef.len()
    }

    /// Row `j`'s coefficients and right-hand side, to be filled before [`Self::eliminate`].
    pub fn row_mut(&mut self, j: usize) -> (&mut [f64], &mut f64) {
        let s = self.s;
        let (a, b) = self.w[j * s..(j + 1) * s].split_at_mut(self.n);
        b[1..].fill(0.0);
        (a, &mut b[0])
    }

    /// The rows `D_k` of `Z` at the pivot columns, in pivot order (`f` entries each), their
    /// stride and their number `m`.
    pub fn pivot_rows(&self) -> (&[f64], usize, usize) {
        (&self.d, self.s, self.m)
    }

    /// The pivot columns in pivot order (the variables of the rows of [`Self::pivot_rows`])
    /// and the free columns in order (the variables of `Z`'s unit rows, column `j` the `j`-th).
    pub fn columns(&self) -> (&[usize], &[usize]) {
        self.perm[..self.n].split_at(self.m)
    }

    /// `out[r*ostride ..][..f] = a_r Z` for four rows `a_r` of `n` coefficients: the pivot
    /// rows `D` by their variables' coefficients, then the unit rows' coefficients added (the
    /// `f` rows of the identity cost nothing).
    pub fn times4(&self, a: [&[f64]; 4], out: &mut [f64], ostride: usize) {
        let s = self.s;
        let (piv, free) = self.columns();
        combination4_indexed(a, piv, &self.d, s, self.free, out, ostride);
        add_gathered4(a, free, out, ostride);
    }

    /// Factorises the first `m` rows (`0 < m < n`, `m ≤` [`Self::capacity`]) and forms `Z`
    /// and `x_0`. False (nothing formed) when a pivot is not clearly above `accept` (dependent
    /// rows, left to the rank-revealing LQ) or `‖D‖_F²` is not below `max_norm2` (NaN-safe: a
    /// non-finite entry fails too).
    pub fn eliminate(&mut self, m: usize, accept: f64, max_norm2: f64) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the features `eliminate_avx512` is compiled for.
            return unsafe { self.eliminate_avx512(m, accept, max_norm2) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features `eliminate_fma` is compiled for.
            return unsafe { self.eliminate_fma(m, accept, max_norm2) };
        }
        self.eliminate_in::<false>(m, accept, max_norm2)
    }

    /// [`Self::eliminate`] compiled for AVX2 + FMA (the panel updates fused and four wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn eliminate_fma(&mut self, m: usize, accept: f64, max_norm2: f64) -> bool {
        self.eliminate_in::<true>(m, accept, max_norm2)
    }

    /// [`Self::eliminate`] compiled for AVX-512F (eight wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn eliminate_avx512(&mut self, m: usize, accept: f64, max_norm2: f64) -> bool {
        self.eliminate_in::<true>(m, accept, max_norm2)
    }

    #[inline(always)]
    fn eliminate_in<const FMA: bool>(&mut self, m: usize, accept: f64, max_norm2: f64) -> bool {
        let (n, s) = (self.n, self.s);
        debug_assert!(m > 0 && m < n && m <= self.capacity());
        self.m = m;
        for (c, p) in self.perm.iter_mut().enumerate() {
            *p = c;
        }
        let w = &mut self.w[..m * s];
        let mut j0 = 0;
        while j0 < m {
            let je = (j0 + 4).min(m);
            // The panel: rows j0..je one at a time.
            for j in j0..je {
                let (c, size) = argmax_abs(&w[j * s + j..j * s + n]);
                // NaN-safe: a pivot that is not clearly non-zero fails.
                if size.partial_cmp(&accept) != Some(std::cmp::Ordering::Greater) {
                    return false;
                }
                let c = j + c;
                if c != j {
                    for row in w.chunks_exact_mut(s) {
                        row.swap(j, c);
                    }
                    self.perm.swap(j, c);
                }
                let (top, below) = w.split_at_mut((j + 1) * s);
                let lj = &mut top[j * s + j..j * s + s];
                let inv = 1.0 / lj[0];
                for v in &mut lj[1..] {
                    *v *= inv;
                }
                let lj = &lj[1..];
                for ri in below[..(je - j - 1) * s].chunks_exact_mut(s) {
                    let a = ri[j];
                    for (x, &l) in ri[j + 1..].iter_mut().zip(lj) {
                        *x = if FMA { (-a).mul_add(l, *x) } else { *x - a * l };
                    }
                }
            }
            // The rows below: the panel's updates in one pass, with the multipliers of its
            // rows' unit lower triangle (U entries, kept in place).
            let (panel, trail) = w.split_at_mut(je * s);
            let b = je - j0;
            let p = |r: usize| &panel[(j0 + r.min(b - 1)) * s + je..(j0 + r.min(b - 1) + 1) * s];
            let (p0, p1, p2, p3) = (p(0), p(1), p(2), p(3));
            // T = (the panel's unit lower triangle)⁻¹: the multipliers α = a T of a row's
            // entries a at the panel's columns (independent products, no chain per row).
            let mut t = [[0.0f64; 4]; 4];
            for r in 0..b {
                t[r][r] = 1.0;
                for q in (0..r).rev() {
                    // Row q of T times column r: −Σ_{q ≤ k < r} T[q][k] L[j0 + r][j0 + k].
                    let mut v = 0.0;
                    for k in q..r {
                        v -= t[q][k] * panel[(j0 + k) * s + j0 + r];
                    }
                    t[q][r] = v;
                }
            }
            for ri in trail.chunks_exact_mut(s) {
                // (Fixed-size copies for full panels: a loop of variable length becomes a call.)
                let head = &mut ri[j0..je];
                let raw: [f64; 4] = match <&mut [f64; 4]>::try_from(&mut *head) {
                    Ok(full) => *full,
                    Err(_) => std::array::from_fn(|r| if r < b { head[r] } else { 0.0 }),
                };
                let al: [f64; 4] = std::array::from_fn(|r| {
                    raw[0] * t[0][r] + raw[1] * t[1][r] + raw[2] * t[2][r] + raw[3] * t[3][r]
                });
                match <&mut [f64; 4]>::try_from(&mut *head) {
                    Ok(full) => *full = al,
                    // (An indexed loop, not `copy_from_slice`: the call would change how the
                    // whole update compiles, ~0.3 µs slower measured.)
                    #[allow(clippy::manual_memcpy)]
                    Err(_) => {
                        for r in 0..b {
                            head[r] = al[r];
                        }
                    }
                }
                let [a0, a1, a2, a3] = al.map(|v| -v);
                for ((((x, &v0), &v1), &v2), &v3) in
                    ri[je..].iter_mut().zip(p0).zip(p1).zip(p2).zip(p3)
                {
                    *x = if FMA {
                        a3.mul_add(v3, a2.mul_add(v2, a1.mul_add(v1, a0.mul_add(v0, *x))))
                    } else {
                        *x + a0 * v0 + a1 * v1 + a2 * v2 + a3 * v3
                    };
                }
            }
            j0 = je;
        }
        let f = n - m;
        self.free = f;
        // From the last row up: [D_k, y_k] = [−L_2[.., k], (U⁻ᵀ b)_k] − Σ_{l>k} L_1[l, k]
        // [D_l, y_l] (row k right of its diagonal holds L's column k, then U⁻ᵀ b).
        // In blocks of four rows from the bottom: the rows below the block in one product
        // (out_k = Σ_{l below} L_1[l, k] [D_l, y_l]), then the block's own triangle.
        let mut norm2 = 0.0;
        let mut ke = m;
        while ke > 0 {
            let k0 = ke.saturating_sub(4);
            let (head, below) = self.d.split_at_mut(ke * s);
            let blk = &mut head[k0 * s..];
            let rows = ke - k0;
            if rows == 4 && ke < m {
                let c = |r: usize| &w[(k0 + r) * s + ke..(k0 + r) * s + m];
                combination4([c(0), c(1), c(2), c(3)], below, s, f + 1, blk, s);
            } else {
                for r in 0..rows {
                    let o = &mut blk[r * s..r * s + f + 1];
                    o.fill(0.0);
                    add_combination(&w[(k0 + r) * s + ke..(k0 + r) * s + m], below, s, f + 1, o);
                }
            }
            for r in (0..rows).rev() {
                let k = k0 + r;
                let wk = &w[k * s..(k + 1) * s];
                let (mine, later) = blk[r * s..].split_at_mut(s);
                let dk = &mut mine[..f + 1];
                for (o, &v) in dk.iter_mut().zip(&wk[m..n]) {
                    *o = -v - *o;
                }
                dk[f] = wk[n] - dk[f];
                for (q, &l) in wk[k + 1..ke].iter().enumerate() {
                    axpy(-l, &later[q * s..q * s + f + 1], dk);
                }
                norm2 += dot(&dk[..f], &dk[..f]);
            }
            ke = k0;
        }
        // NaN-safe: only a clearly bounded basis is kept.
        if norm2.partial_cmp(&max_norm2) != Some(std::cmp::Ordering::Less) {
            return false;
        }
        self.d_norm2 = norm2;
        self.x0.fill(0.0);
        for k in 0..m {
            let c = self.perm[k];
            self.x0[c] = self.d[k * s + f];
            self.z[c * n..c * n + f].copy_from_slice(&self.d[k * s..k * s + f]);
        }
        for j in 0..f {
            let c = self.perm[m + j];
            let row = &mut self.z[c * n..c * n + f];
            row.fill(0.0);
            row[j] = 1.0;
        }
        true
    }
}

/// The index and magnitude of the entry of largest magnitude (the first of equals; NaN
/// entries are passed over): a vectorisable maximum, then its first index.
#[inline(always)]
fn argmax_abs(x: &[f64]) -> (usize, f64) {
    let mut lanes = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let tail = chunks.remainder();
    for c in chunks {
        for (l, &v) in lanes.iter_mut().zip(c) {
            let a = v.abs();
            *l = if a > *l { a } else { *l };
        }
    }
    for (l, &v) in lanes.iter_mut().zip(tail) {
        let a = v.abs();
        *l = if a > *l { a } else { *l };
    }
    let size = lanes.iter().fold(0.0f64, |a, &b| if b > a { b } else { a });
    // The first block of eight holding it (branch-free within a block), then its place there.
    let mut at = 0;
    for (b, c) in x.chunks(8).enumerate() {
        if c.iter().fold(false, |hit, v| hit | (v.abs() == size)) {
            at = 8 * b + c.iter().position(|v| v.abs() == size).unwrap_or(0);
            break;
        }
    }
    (at, size)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random feasible least-distance problems: the method's active set and multipliers meet the
    /// KKT conditions (stationarity with non-negative multipliers, every row feasible, active
    /// rows at their bound), which make its `w` the optimum of the convex problem.
    #[test]
    fn ldp_meets_its_kkt_conditions() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for trial in 0..200 {
            let f = rng.random_range(1..8);
            let m = rng.random_range(1..16);
            let g: Vec<f64> = (0..m * f).map(|_| rng.random_range(-1.0..1.0)).collect();
            // Feasible: a point w0 inside every interval.
            let w0: Vec<f64> = (0..f).map(|_| rng.random_range(-2.0..2.0)).collect();
            let mut lo = vec![0.0; m];
            let mut up = vec![0.0; m];
            for i in 0..m {
                let s = dot(&g[i * f..(i + 1) * f], &w0);
                lo[i] = if rng.random_bool(0.3) {
                    f64::NEG_INFINITY
                } else {
                    s - rng.random_range(0.0..1.0)
                };
                up[i] = if lo[i].is_infinite() || rng.random_bool(0.7) {
                    s + rng.random_range(0.0..1.0)
                } else {
                    f64::INFINITY
                };
            }
            let tol = vec![1e-9; m];
            let gt: Vec<f64> = (0..f * m).map(|cj| g[cj % m * f + cj / m]).collect();
            let mut ldp = Ldp::new(f, m + 3);
            let k = ldp
                .solve(&g, f, &gt, m, f, m, &lo, &up, &tol, 1000)
                .unwrap_or_else(|| panic!("trial {trial}: feasible problem reported infeasible"));
            // w = −Σ λ_j σ_j g_j with λ ≥ 0: every row feasible, active rows at their bound.
            let mut w = vec![0.0; f];
            for j in 0..k {
                assert!(ldp.lambda[j] >= 0.0);
                axpy(
                    -ldp.lambda[j] * ldp.side[j],
                    &g[ldp.act[j] * f..(ldp.act[j] + 1) * f],
                    &mut w,
                );
            }
            for i in 0..m {
                let s = dot(&g[i * f..(i + 1) * f], &w);
                assert!(
                    s <= up[i] + 1e-7 && s >= lo[i] - 1e-7,
                    "trial {trial}: row {i}"
                );
            }
            for j in 0..k {
                let i = ldp.act[j];
                let s = dot(&g[i * f..(i + 1) * f], &w);
                let b = if ldp.side[j] > 0.0 { up[i] } else { lo[i] };
                assert!(
                    (s - b).abs() < 1e-7,
                    "trial {trial}: active row {i} off its bound"
                );
            }
        }
    }

    /// Random equality rows (well and badly scaled, some with nearly dependent rows): the
    /// eliminated basis spans the null space (`A Z = 0`, `f` independent columns: unit rows at
    /// the free columns) and `A x_0 = b`; dependent rows are refused.
    #[test]
    fn elimination_spans_the_null_space() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut formed = 0;
        for trial in 0..300 {
            let n = rng.random_range(2..70);
            let m = rng.random_range(1..n);
            let mut el = Elimination::new(n, m + rng.random_range(0..3));
            let scale = [1.0, 1e-3, 1e4][trial % 3];
            let dependent = trial % 7 == 0 && m >= 3;
            let mut a = vec![0.0; m * n];
            let mut b = vec![0.0; m];
            for i in 0..m {
                for v in &mut a[i * n..(i + 1) * n] {
                    *v = scale * rng.random_range(-1.0..1.0);
                }
                b[i] = rng.random_range(-3.0..3.0);
            }
            if dependent {
                // The last row a combination of the first two.
                for c in 0..n {
                    a[(m - 1) * n + c] = 0.5 * a[c] - 2.0 * a[n + c];
                }
            }
            for i in 0..m {
                let (row, bi) = el.row_mut(i);
                row.copy_from_slice(&a[i * n..(i + 1) * n]);
                *bi = b[i];
            }
            // The portable build (no FMA) on a copy gives the same basis to rounding.
            let mut portable = el.clone();
            let ok_portable = portable.eliminate_in::<false>(m, 1e-6 * scale, 1e8);
            let ok = el.eliminate(m, 1e-6 * scale, 1e8);
            assert_eq!(ok, ok_portable, "trial {trial}: portable elimination");
            if ok {
                assert_eq!(el.columns(), portable.columns(), "trial {trial}: pivots");
                let (d, ds, _) = el.pivot_rows();
                let (dp, _, _) = portable.pivot_rows();
                for k in 0..m {
                    for j in 0..=n - m {
                        let (x, y) = (d[k * ds + j], dp[k * ds + j]);
                        assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()), "trial {trial}: D");
                    }
                }
            }
            if dependent {
                assert!(!ok, "trial {trial}: dependent rows accepted");
                continue;
            }
            assert!(ok, "trial {trial}: independent rows refused");
            formed += 1;
            let f = n - m;
            assert_eq!(el.free, f);
            for i in 0..m {
                let ai = &a[i * n..(i + 1) * n];
                let norm = dot(ai, ai).sqrt();
                for j in 0..f {
                    let s: f64 = (0..n).map(|q| ai[q] * el.z[q * n + j]).sum();
                    assert!(
                        s.abs() <= 1e-11 * norm * (1.0 + el.d_norm2.sqrt()),
                        "trial {trial}: a_{i} z_{j} = {s}"
                    );
                }
                assert!(
                    (dot(ai, &el.x0) - b[i]).abs()
                        <= 1e-10 * (1.0 + norm * dot(&el.x0, &el.x0).sqrt()),
                    "trial {trial}: row {i} of A x_0 = b"
                );
            }
            // f unit rows at distinct free columns, and ‖D‖_F² the pivot rows' norm.
            let mut units = vec![0usize; f];
            let mut d2 = 0.0;
            for q in 0..n {
                let row = &el.z[q * n..q * n + f];
                let ones: Vec<usize> = (0..f).filter(|&j| row[j] == 1.0).collect();
                if ones.len() == 1
                    && row.iter().filter(|&&v| v != 0.0).count() == 1
                    && el.x0[q] == 0.0
                {
                    units[ones[0]] += 1;
                } else {
                    d2 += dot(row, row);
                }
            }
            assert!(units.iter().all(|&u| u >= 1), "trial {trial}: unit rows");
            assert!((d2 - el.d_norm2).abs() <= 1e-9 * (1.0 + d2) || units.iter().any(|&u| u > 1));
        }
        assert!(formed > 200);
    }

    #[test]
    fn ldp_reports_infeasible_rows() {
        // w ≥ 1 and w ≤ −1 on one coordinate.
        let g = [1.0, 1.0];
        let mut ldp = Ldp::new(1, 2);
        let r = ldp.solve(
            &g,
            1,
            &g,
            2,
            1,
            2,
            &[1.0, f64::NEG_INFINITY],
            &[f64::INFINITY, -1.0],
            &[1e-9, 1e-9],
            100,
        );
        assert_eq!(r, None);
    }
}
