//! Rank-revealing decomposition of the contact map `G = J_c B` (Sec. 2.4): Householder QR with
//! column pivoting of `Gᵀ`, `Gᵀ Π = Q [R₁; 0]`. The numerical rank `r` is the number of pivots
//! with `|R_kk| > tol · |R_00|`; `V = Q[:, r..]` is an orthonormal basis of ker G
//! (`V Vᵀ = I − G⁺G`) and the least-norm least-squares solution of `G z = y` is
//! `z = Q[:, ..r] w` with `w = argmin ‖R₁ᵀ w − Πᵀ y‖` (a second, unpivoted QR when `r < m`).
//! Eight coplanar corner contacts give `m = 24` rows of rank 12. Allocation-free after `new`.

/// Workspace of the decomposition, sized for `nv` columns and at most `max_rows` rows.
#[derive(Debug, Clone)]
pub(crate) struct KernelDecomposition {
    nv: usize,
    max_rows: usize,
    m: usize,
    rank: usize,
    /// `Gᵀ`, column-major nv × m (column c = row c of G), overwritten by the factorisation.
    a: Vec<f64>,
    perm: Vec<usize>,
    tau: Vec<f64>,
    /// Remaining squared column norms of the pivoting and their last exact values.
    cn: Vec<f64>,
    cn_ref: Vec<f64>,
    /// The reflectors of Q = H_0 ⋯ H_{r−1} in the solver's layout: reflector k at
    /// `hv[k*nv + k ..][.. nv − k]` with a leading 1, factor `hbeta[k]`.
    hv: Vec<f64>,
    hbeta: Vec<f64>,
    /// `R₁ᵀ` (m × r, column-major) and its QR.
    rt: Vec<f64>,
    rt_tau: Vec<f64>,
    work: Vec<f64>,
}

/// `a · b` (the solver's kernel: AVX2 + FMA where the CPU has it).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    crate::solver::kernels::dot(a, b)
}

/// `H x` with `H = I − τ v vᵀ`, `v = [1, tail]`.
#[inline]
fn reflect(tail: &[f64], tau: f64, x: &mut [f64]) {
    let mut s = x[0] + dot(tail, &x[1..]);
    s *= tau;
    x[0] -= s;
    crate::solver::kernels::axpy(-s, tail, &mut x[1..]);
}

/// Householder reflector zeroing `x[1..]` (LAPACK `dlarfg`): returns `(β, τ)` and leaves the
/// tail of `v` in `x[1..]`, `β` in `x[0]`.
#[inline]
fn householder(x: &mut [f64]) -> f64 {
    let alpha = x[0];
    let tail_sq = dot(&x[1..], &x[1..]);
    if tail_sq == 0.0 {
        return 0.0;
    }
    let norm = (alpha * alpha + tail_sq).sqrt();
    let beta = if alpha >= 0.0 { -norm } else { norm };
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    for v in &mut x[1..] {
        *v *= scale;
    }
    x[0] = beta;
    tau
}

impl KernelDecomposition {
    pub(crate) fn new(nv: usize, max_rows: usize) -> Self {
        Self {
            nv,
            max_rows,
            m: 0,
            rank: 0,
            a: vec![0.0; nv * max_rows],
            perm: vec![0; max_rows],
            tau: vec![0.0; max_rows.min(nv)],
            cn: vec![0.0; max_rows],
            cn_ref: vec![0.0; max_rows],
            hv: vec![0.0; nv * max_rows.min(nv)],
            hbeta: vec![0.0; max_rows.min(nv)],
            rt: vec![0.0; max_rows * max_rows],
            rt_tau: vec![0.0; max_rows],
            work: vec![0.0; max_rows.max(nv)],
        }
    }

    /// The buffer for row `c` of G (`c < m` after [`Self::set_rows`]).
    pub(crate) fn row_mut(&mut self, c: usize) -> &mut [f64] {
        &mut self.a[c * self.nv..(c + 1) * self.nv]
    }

    /// Sets the number of rows `m ≤ max_rows` of G.
    pub(crate) fn set_rows(&mut self, m: usize) {
        debug_assert!(m <= self.max_rows);
        self.m = m;
    }

    /// Numerical rank of G.
    pub(crate) fn rank(&self) -> usize {
        self.rank
    }

    /// The reflectors of `Q = H_0 ⋯ H_{r−1}` (`hv`, row stride nv, and their factors): the
    /// row `x Q` is [`crate::solver::kernels::apply_reflectors`] in increasing order; columns
    /// `r..` of Q span ker G.
    pub(crate) fn reflectors(&self) -> (&[f64], &[f64]) {
        (&self.hv, &self.hbeta[..self.rank])
    }

    /// `x ← Q x` (x of length nv).
    #[cfg(test)]
    pub(crate) fn apply_q(&self, x: &mut [f64]) {
        let n = self.nv;
        crate::solver::kernels::apply_reflectors(&self.hv, n, &self.hbeta, self.rank, n, x, true);
    }

    /// Factorises the rows set by [`Self::row_mut`] with relative rank tolerance `tol`.
    pub(crate) fn factor(&mut self, tol: f64) {
        let (n, m) = (self.nv, self.m);
        for (j, p) in self.perm[..m].iter_mut().enumerate() {
            *p = j;
        }
        let steps = m.min(n);
        let mut r00 = 0.0;
        let mut rank = 0;
        // Remaining squared column norms, downdated after each step (LAPACK xLAQP2 style) and
        // recomputed when cancellation would make them inaccurate.
        for j in 0..m {
            let col = &self.a[j * n..(j + 1) * n];
            self.cn[j] = dot(col, col);
            self.cn_ref[j] = self.cn[j];
        }
        for k in 0..steps {
            // Pivot: the remaining column of largest norm (rows k..n); the rank test uses its
            // exact remaining norm.
            let mut best = k;
            for j in k + 1..m {
                if self.cn[j] > self.cn[best] {
                    best = j;
                }
            }
            let col = &self.a[best * n + k..(best + 1) * n];
            let mut norm = dot(col, col).sqrt();
            if k > 0 && norm <= tol * r00 {
                // Before declaring the rank, the exact norms of every remaining column.
                for j in k..m {
                    let col = &self.a[j * n + k..(j + 1) * n];
                    self.cn[j] = dot(col, col);
                    self.cn_ref[j] = self.cn[j];
                    if self.cn[j] > self.cn[best] {
                        best = j;
                    }
                }
                norm = self.cn[best].sqrt();
            }
            if k == 0 {
                r00 = norm;
            }
            if norm <= tol * r00 || norm == 0.0 {
                break;
            }
            if best != k {
                for i in 0..n {
                    self.a.swap(k * n + i, best * n + i);
                }
                self.perm.swap(k, best);
                self.cn.swap(k, best);
                self.cn_ref.swap(k, best);
            }
            let (head, rest) = self.a.split_at_mut((k + 1) * n);
            let colk = &mut head[k * n + k..(k + 1) * n];
            let tau = householder(colk);
            self.tau[k] = tau;
            if tau != 0.0 {
                for j in 0..m - k - 1 {
                    let x = &mut rest[j * n + k..(j + 1) * n];
                    reflect(&colk[1..], tau, x);
                }
            }
            for j in 0..m - k - 1 {
                let x = &rest[j * n + k..(j + 1) * n];
                let c = k + 1 + j;
                let down = self.cn[c] - x[0] * x[0];
                self.cn[c] = if down > 1e-6 * self.cn_ref[c] {
                    down
                } else {
                    self.cn_ref[c] = dot(&x[1..], &x[1..]);
                    self.cn_ref[c]
                };
            }
            rank = k + 1;
        }
        self.rank = rank;
        // The reflectors in the solver's layout (explicit leading 1).
        for k in 0..rank {
            let hv = &mut self.hv[k * n + k..(k + 1) * n];
            hv[0] = 1.0;
            hv[1..].copy_from_slice(&self.a[k * n + k + 1..(k + 1) * n]);
            self.hbeta[k] = self.tau[k];
        }
        // R₁ᵀ (m × r): entry (i, j) = R[j, i] for j ≤ i.
        if rank < m {
            for j in 0..rank {
                for i in 0..m {
                    self.rt[j * m + i] = if i >= j { self.a[i * n + j] } else { 0.0 };
                }
            }
            for k in 0..rank {
                let (head, rest) = self.rt.split_at_mut((k + 1) * m);
                let colk = &mut head[k * m + k..(k + 1) * m];
                let tau = householder(colk);
                self.rt_tau[k] = tau;
                if tau != 0.0 {
                    for j in 0..rank - k - 1 {
                        reflect(&colk[1..], tau, &mut rest[j * m + k..(j + 1) * m]);
                    }
                }
            }
        }
    }

    /// `z = G⁺ y` (least-norm least-squares), `y` of length m, `z` of length nv.
    #[cfg(test)]
    pub(crate) fn pinv_solve(&mut self, y: &[f64], z: &mut [f64]) {
        let r = self.rank;
        self.pinv_coords(y);
        z.fill(0.0);
        z[..r].copy_from_slice(&self.work[..r]);
        self.apply_q(z);
    }

    /// The coordinates `w` (length r) of `G⁺ y = Q[:, ..r] w`, `y` of length m.
    pub(crate) fn pinv_coords(&mut self, y: &[f64]) -> &[f64] {
        let (n, m, r) = (self.nv, self.m, self.rank);
        let w = &mut self.work;
        for j in 0..m {
            w[j] = y[self.perm[j]];
        }
        if r < m {
            // w ← Q_Mᵀ w, then R_M w = w[..r].
            for k in 0..r {
                let tau = self.rt_tau[k];
                if tau != 0.0 {
                    let tail = &self.rt[k * m + k + 1..(k + 1) * m];
                    reflect(tail, tau, &mut w[k..m]);
                }
            }
            for i in (0..r).rev() {
                let s: f64 = (i + 1..r).map(|j| self.rt[j * m + i] * w[j]).sum();
                w[i] = (w[i] - s) / self.rt[i * m + i];
            }
        } else {
            // R₁ᵀ is square lower triangular: (R₁ᵀ)[i, j] = R[j, i] = a[i*n + j].
            for i in 0..r {
                let row = &self.a[i * n..i * n + i];
                let s: f64 = row.iter().zip(&w[..i]).map(|(a, b)| a * b).sum();
                w[i] = (w[i] - s) / self.a[i * n + i];
            }
        }
        &self.work[..r]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_and_pseudo_inverse_of_a_rank_deficient_map() {
        // G (4 × 5) of rank 2: rows 2, 3 are combinations of rows 0, 1.
        let g0 = [1.0, 2.0, 0.0, -1.0, 0.5];
        let g1 = [0.0, 1.0, 3.0, 1.0, -2.0];
        let rows: Vec<Vec<f64>> = vec![
            g0.to_vec(),
            g1.to_vec(),
            g0.iter().zip(&g1).map(|(a, b)| a + 2.0 * b).collect(),
            g0.iter().zip(&g1).map(|(a, b)| -3.0 * a + b).collect(),
        ];
        let mut d = KernelDecomposition::new(5, 6);
        d.set_rows(4);
        for (c, r) in rows.iter().enumerate() {
            d.row_mut(c).copy_from_slice(r);
        }
        d.factor(1e-10);
        assert_eq!(d.rank(), 2);
        let q_col = |d: &KernelDecomposition, j: usize| {
            let mut e = vec![0.0; 5];
            e[j] = 1.0;
            d.apply_q(&mut e);
            e
        };
        for j in 2..5 {
            let v = &q_col(&d, j);
            for r in &rows {
                let s: f64 = r.iter().zip(v).map(|(a, b)| a * b).sum();
                assert!(s.abs() < 1e-12, "G v = {s}");
            }
        }
        // Inconsistent y: z must satisfy the normal equations Gᵀ(Gz − y) = 0 and lie in range(Gᵀ).
        let y = [1.0, -2.0, 0.3, 4.0];
        let mut z = [0.0; 5];
        d.pinv_solve(&y, &mut z);
        let res: Vec<f64> = rows
            .iter()
            .zip(&y)
            .map(|(r, yi)| r.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>() - yi)
            .collect();
        for k in 0..5 {
            let s: f64 = rows.iter().zip(&res).map(|(r, e)| r[k] * e).sum();
            assert!(s.abs() < 1e-10, "normal equation {k}: {s}");
        }
        for j in 2..5 {
            let s: f64 = q_col(&d, j).iter().zip(&z).map(|(a, b)| a * b).sum();
            assert!(s.abs() < 1e-12, "z not least-norm: {s}");
        }
    }
}
