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

use super::kernels::{add_combination, axpy, dot};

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
