//! Small dense kernels on contiguous slices (row-major buffers): dot, axpy, Householder reflectors.
//!
//! Hand-written because every operation of the HCOD is an update of contiguous row segments;
//! several accumulators let the compiler vectorise without `-ffast-math`, and AVX2 + FMA builds
//! (AVX-512 for the blocked reflector kernels) are selected at run time where the CPU has them,
//! the portable loops otherwise.

/// `Σ a_i b_i` over the common length.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::dot` is compiled for.
        return unsafe { avx2_fma::dot(a, b) };
    }
    dot_portable(a, b)
}

/// `y += alpha x` over the common length.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::axpy` is compiled for.
        return unsafe { avx2_fma::axpy(alpha, x, y) };
    }
    axpy_portable(alpha, x, y)
}

#[inline(always)]
fn dot_portable(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..8 {
            acc[j] += x[j] * y[j];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

#[inline(always)]
fn axpy_portable(alpha: f64, x: &[f64], y: &mut [f64]) {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &mut y[..n]);
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// The same kernels compiled for AVX2 + FMA (the default x86-64 target is SSE2 only), chosen at
/// run time.
#[cfg(target_arch = "x86_64")]
mod avx2_fma {
    /// `r ← (I − β v vᵀ) r`, dot and axpy fused in one call.
    #[target_feature(enable = "avx2,fma")]
    pub fn reflect(v: &[f64], beta: f64, r: &mut [f64]) {
        let s = beta * dot(r, v);
        axpy(-s, v, r);
    }

    /// See [`super::add_combination`]. Register-blocked: each block of up to 32 output entries
    /// (eight vectors, the last one masked) stays in registers while the rows of `z` stream past
    /// in one pass, so `out` is loaded and stored once per block and the block's vectors are
    /// independent FMA chains (blocks of at most four vectors split the rows into two chains
    /// each, to hide the FMA latency); the non-zero coefficients are listed first
    /// (branch-free), in batches of 64.
    #[target_feature(enable = "avx2,fma")]
    pub fn combination(c: &[f64], z: &[f64], stride: usize, f: usize, out: &mut [f64]) {
        let rows = c.len();
        if rows == 0 || f == 0 {
            return;
        }
        assert!(out.len() >= f && (rows - 1) * stride + f <= z.len());
        let (zp, op) = (z.as_ptr(), out.as_mut_ptr());
        let mut idx = [0usize; 64];
        for (batch, cb) in c.chunks(64).enumerate() {
            let mut nnz = 0;
            for (q, &cq) in cb.iter().enumerate() {
                idx[nnz] = batch * 64 + q;
                nnz += (cq != 0.0) as usize;
            }
            let idx = &idx[..nnz];
            let mut j = 0;
            // SAFETY: every block reads rows q < rows (idx) at columns below f, within
            // (rows − 1)·stride + f ≤ z.len(), and writes out below f (assert).
            unsafe {
                while j + 32 <= f {
                    block::<8, false>(c, idx, zp, stride, op, j, 0);
                    j += 32;
                }
                let w = f - j;
                let full = w.is_multiple_of(4);
                match (w.div_ceil(4), full) {
                    (0, _) => {}
                    (1, true) => block::<1, false>(c, idx, zp, stride, op, j, w),
                    (1, false) => block::<1, true>(c, idx, zp, stride, op, j, w),
                    (2, true) => block::<2, false>(c, idx, zp, stride, op, j, w),
                    (2, false) => block::<2, true>(c, idx, zp, stride, op, j, w),
                    (3, true) => block::<3, false>(c, idx, zp, stride, op, j, w),
                    (3, false) => block::<3, true>(c, idx, zp, stride, op, j, w),
                    (4, true) => block::<4, false>(c, idx, zp, stride, op, j, w),
                    (4, false) => block::<4, true>(c, idx, zp, stride, op, j, w),
                    (5, true) => block::<5, false>(c, idx, zp, stride, op, j, w),
                    (5, false) => block::<5, true>(c, idx, zp, stride, op, j, w),
                    (6, true) => block::<6, false>(c, idx, zp, stride, op, j, w),
                    (6, false) => block::<6, true>(c, idx, zp, stride, op, j, w),
                    (7, true) => block::<7, false>(c, idx, zp, stride, op, j, w),
                    (7, false) => block::<7, true>(c, idx, zp, stride, op, j, w),
                    _ => block::<8, true>(c, idx, zp, stride, op, j, w),
                }
            }
        }
    }

    /// `out[j..j + 4K] += Σ_{q ∈ idx} c_q z[q·stride + j ..]` in `K` vector accumulators (the
    /// last one masked to `w − 4(K − 1)` lanes when `MASKED`), in two chains when `K ≤ 4`.
    ///
    /// # Safety
    /// Rows `q ∈ idx` of `z` must hold the block's columns, and so must `out`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn block<const K: usize, const MASKED: bool>(
        c: &[f64],
        idx: &[usize],
        zp: *const f64,
        stride: usize,
        op: *mut f64,
        j: usize,
        w: usize,
    ) {
        use std::arch::x86_64::*;
        let left = if MASKED { (w + 4 - 4 * K) as i64 } else { 4 };
        let mask = _mm256_setr_epi64x(
            -1,
            if left > 1 { -1 } else { 0 },
            if left > 2 { -1 } else { 0 },
            if left > 3 { -1 } else { 0 },
        );
        // SAFETY: within the block's columns of the rows in idx and of out (caller).
        unsafe {
            let load = |p: *const f64, k: usize| {
                if MASKED && k + 1 == K {
                    _mm256_maskload_pd(p.add(4 * k), mask)
                } else {
                    _mm256_loadu_pd(p.add(4 * k))
                }
            };
            let mut a: [__m256d; K] = std::array::from_fn(|k| load(op.add(j), k));
            if K <= 4 {
                let mut b = [_mm256_setzero_pd(); K];
                let pairs = idx.chunks_exact(2);
                let tail = pairs.remainder();
                for pq in pairs {
                    let (q0, q1) = (pq[0], pq[1]);
                    let c0 = _mm256_set1_pd(*c.get_unchecked(q0));
                    let c1 = _mm256_set1_pd(*c.get_unchecked(q1));
                    let (z0, z1) = (zp.add(q0 * stride + j), zp.add(q1 * stride + j));
                    for (k, (ak, bk)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
                        *ak = _mm256_fmadd_pd(c0, load(z0, k), *ak);
                        *bk = _mm256_fmadd_pd(c1, load(z1, k), *bk);
                    }
                }
                for &q in tail {
                    let cv = _mm256_set1_pd(*c.get_unchecked(q));
                    let zr = zp.add(q * stride + j);
                    for (k, ak) in a.iter_mut().enumerate() {
                        *ak = _mm256_fmadd_pd(cv, load(zr, k), *ak);
                    }
                }
                for (ak, bk) in a.iter_mut().zip(b) {
                    *ak = _mm256_add_pd(*ak, bk);
                }
            } else {
                for &q in idx {
                    let cv = _mm256_set1_pd(*c.get_unchecked(q));
                    let zr = zp.add(q * stride + j);
                    for (k, ak) in a.iter_mut().enumerate() {
                        *ak = _mm256_fmadd_pd(cv, load(zr, k), *ak);
                    }
                }
            }
            for (k, ak) in a.iter().enumerate() {
                if MASKED && k + 1 == K {
                    _mm256_maskstore_pd(op.add(j + 4 * k), mask, *ak);
                } else {
                    _mm256_storeu_pd(op.add(j + 4 * k), *ak);
                }
            }
        }
    }

    /// See [`super::apply_reflectors`].
    #[target_feature(enable = "avx2,fma")]
    pub fn reflectors(
        hv: &[f64],
        stride: usize,
        hbeta: &[f64],
        count: usize,
        len: usize,
        x: &mut [f64],
        reverse: bool,
    ) {
        assert!(count <= len && x.len() >= len && hbeta.len() >= count);
        assert!(count == 0 || (count - 1) * stride + len <= hv.len());
        let mut t = 0;
        while t < count {
            let j = if reverse { count - 1 - t } else { t };
            // Two consecutive reflectors j0 < j1 = j0 + 1 at once (see `reflect_pair`).
            let pair = if reverse { j >= 1 } else { j + 1 < count };
            let j0 = if reverse && pair { j - 1 } else { j };
            if pair && hbeta[j0] != 0.0 && hbeta[j0 + 1] != 0.0 {
                // SAFETY: v_{j0} = hv[j0·stride + j0 ..][.. len − j0] and v_{j0+1} likewise
                // lie within hv, x[j0..len] within x (asserts; stride ≥ len as the layout of
                // reflectors requires, j0 + 1 < count ≤ len).
                unsafe {
                    reflect_pair(
                        hv.as_ptr().add(j0 * stride + j0),
                        hv.as_ptr().add((j0 + 1) * stride + j0 + 1),
                        hbeta[j0],
                        hbeta[j0 + 1],
                        x.as_mut_ptr().add(j0),
                        len - j0,
                        reverse,
                    );
                }
                t += 2;
                continue;
            }
            let beta = hbeta[j];
            if beta != 0.0 {
                let v = &hv[j * stride + j..j * stride + len];
                let r = &mut x[j..len];
                let s = beta * dot(r, v);
                axpy(-s, v, r);
            }
            t += 1;
        }
    }

    /// Two consecutive reflectors on one row `x` (`l` entries): `H₀` (`v0`) on all of them,
    /// `H₁` (`v1`) on entries `1..l`, `H₀` first (or `H₁` first with `reverse`, the orders of
    /// [`super::apply_reflectors`]). One pass forms `x·v₀`, `x·v₁` and `v₀·v₁` (the second
    /// reflector's dot follows from them: `(x − s₀ v₀)·v₁ = x·v₁ − s₀ v₀·v₁`), a second pass
    /// applies both: half the passes and half the dependent reductions of one at a time.
    ///
    /// # Safety
    /// `v0` and `x` valid for `l` entries (`x` writable), `v1` for `l − 1`, `l ≥ 2`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn reflect_pair(
        v0: *const f64,
        v1: *const f64,
        b0: f64,
        b1: f64,
        x: *mut f64,
        l: usize,
        reverse: bool,
    ) {
        use std::arch::x86_64::*;
        // SAFETY: every access is below l for x and v0 and below l − 1 for v1 (offset 1).
        unsafe {
            let (x1, v01) = (x.add(1), v0.add(1));
            let m = l - 1;
            let z = _mm256_setzero_pd();
            let (mut a0, mut a1, mut a2) = (z, z, z);
            let (mut c0, mut c1, mut c2) = (z, z, z);
            let mut i = 0;
            while i + 8 <= m {
                let (xa, xb) = (_mm256_loadu_pd(x1.add(i)), _mm256_loadu_pd(x1.add(i + 4)));
                let (pa, pb) = (_mm256_loadu_pd(v01.add(i)), _mm256_loadu_pd(v01.add(i + 4)));
                let (qa, qb) = (_mm256_loadu_pd(v1.add(i)), _mm256_loadu_pd(v1.add(i + 4)));
                a0 = _mm256_fmadd_pd(xa, pa, a0);
                a1 = _mm256_fmadd_pd(xa, qa, a1);
                a2 = _mm256_fmadd_pd(pa, qa, a2);
                c0 = _mm256_fmadd_pd(xb, pb, c0);
                c1 = _mm256_fmadd_pd(xb, qb, c1);
                c2 = _mm256_fmadd_pd(pb, qb, c2);
                i += 8;
            }
            if i + 4 <= m {
                let (xa, pa, qa) = (
                    _mm256_loadu_pd(x1.add(i)),
                    _mm256_loadu_pd(v01.add(i)),
                    _mm256_loadu_pd(v1.add(i)),
                );
                a0 = _mm256_fmadd_pd(xa, pa, a0);
                a1 = _mm256_fmadd_pd(xa, qa, a1);
                a2 = _mm256_fmadd_pd(pa, qa, a2);
                i += 4;
            }
            let hsum = |t: __m256d| {
                let h = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd(t, 1));
                _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)))
            };
            let (mut d0, mut d1, mut g) = (
                hsum(_mm256_add_pd(a0, c0)),
                hsum(_mm256_add_pd(a1, c1)),
                hsum(_mm256_add_pd(a2, c2)),
            );
            for k in i..m {
                let (xk, pk, qk) = (*x1.add(k), *v01.add(k), *v1.add(k));
                d0 = xk.mul_add(pk, d0);
                d1 = xk.mul_add(qk, d1);
                g = pk.mul_add(qk, g);
            }
            d0 = (*x).mul_add(*v0, d0);
            let (s0, s1) = if reverse {
                let s1 = b1 * d1;
                (b0 * (d0 - s1 * g), s1)
            } else {
                let s0 = b0 * d0;
                (s0, b1 * (d1 - s0 * g))
            };
            *x = (-s0).mul_add(*v0, *x);
            let (n0, n1) = (_mm256_set1_pd(-s0), _mm256_set1_pd(-s1));
            let mut i = 0;
            while i + 4 <= m {
                let r = _mm256_loadu_pd(x1.add(i));
                let r = _mm256_fmadd_pd(n0, _mm256_loadu_pd(v01.add(i)), r);
                let r = _mm256_fmadd_pd(n1, _mm256_loadu_pd(v1.add(i)), r);
                _mm256_storeu_pd(x1.add(i), r);
                i += 4;
            }
            for k in i..m {
                let r = (-s0).mul_add(*v01.add(k), *x1.add(k));
                *x1.add(k) = (-s1).mul_add(*v1.add(k), r);
            }
        }
    }

    /// Applies `(I − β v vᵀ)` to four rows at once (pointers to their first entries, `l`
    /// entries each): the four dot products share the loads of `v` and run as independent
    /// chains, then four axpys.
    ///
    /// # Safety
    /// `v` and every `p[k]` must be valid for `l` reads (and writes for `p`), the rows disjoint.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn reflect4(v: *const f64, l: usize, beta: f64, p: [*mut f64; 4]) {
        use std::arch::x86_64::*;
        // SAFETY: every access below is within `l` entries of `v` or of a row (caller).
        unsafe {
            let mut a = [_mm256_setzero_pd(); 4];
            let mut b = [_mm256_setzero_pd(); 4];
            let mut i = 0;
            while i + 8 <= l {
                let v0 = _mm256_loadu_pd(v.add(i));
                let v1 = _mm256_loadu_pd(v.add(i + 4));
                for k in 0..4 {
                    a[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i)), v0, a[k]);
                    b[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i + 4)), v1, b[k]);
                }
                i += 8;
            }
            if i + 4 <= l {
                let v0 = _mm256_loadu_pd(v.add(i));
                for k in 0..4 {
                    a[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i)), v0, a[k]);
                }
                i += 4;
            }
            let mut s = [0.0f64; 4];
            for k in 0..4 {
                let t = _mm256_add_pd(a[k], b[k]);
                let h = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd(t, 1));
                let mut acc = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
                for j in i..l {
                    acc = (*p[k].add(j)).mul_add(*v.add(j), acc);
                }
                s[k] = -beta * acc;
            }
            let c = [
                _mm256_set1_pd(s[0]),
                _mm256_set1_pd(s[1]),
                _mm256_set1_pd(s[2]),
                _mm256_set1_pd(s[3]),
            ];
            let mut i = 0;
            while i + 4 <= l {
                let vi = _mm256_loadu_pd(v.add(i));
                for k in 0..4 {
                    let r = _mm256_loadu_pd(p[k].add(i));
                    _mm256_storeu_pd(p[k].add(i), _mm256_fmadd_pd(c[k], vi, r));
                }
                i += 4;
            }
            for j in i..l {
                for k in 0..4 {
                    *p[k].add(j) = s[k].mul_add(*v.add(j), *p[k].add(j));
                }
            }
        }
    }

    /// [`reflect_pair`] on four rows at once (pointers to their first entries, `l` entries
    /// each): the loads of `v0` and `v1` are shared, `v0·v1` is formed once.
    ///
    /// # Safety
    /// `v0` and every `p[k]` valid for `l` entries (the rows writable and disjoint), `v1` for
    /// `l − 1`, `l ≥ 2`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn reflect4_pair(
        v0: *const f64,
        v1: *const f64,
        b0: f64,
        b1: f64,
        p: [*mut f64; 4],
        l: usize,
        reverse: bool,
    ) {
        use std::arch::x86_64::*;
        // SAFETY: every access is below l for the rows and v0, below l − 1 for v1 (offset 1).
        unsafe {
            let v01 = v0.add(1);
            let p1 = p.map(|r| r.add(1));
            let m = l - 1;
            let mut d0 = [_mm256_setzero_pd(); 4];
            let mut d1 = [_mm256_setzero_pd(); 4];
            let mut gv = _mm256_setzero_pd();
            let mut i = 0;
            while i + 4 <= m {
                let (a, b) = (_mm256_loadu_pd(v01.add(i)), _mm256_loadu_pd(v1.add(i)));
                gv = _mm256_fmadd_pd(a, b, gv);
                for k in 0..4 {
                    let r = _mm256_loadu_pd(p1[k].add(i));
                    d0[k] = _mm256_fmadd_pd(r, a, d0[k]);
                    d1[k] = _mm256_fmadd_pd(r, b, d1[k]);
                }
                i += 4;
            }
            let hsum = |t: __m256d| {
                let h = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd(t, 1));
                _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)))
            };
            let mut g = hsum(gv);
            for t in i..m {
                g = (*v01.add(t)).mul_add(*v1.add(t), g);
            }
            let mut s0 = [0.0f64; 4];
            let mut s1 = [0.0f64; 4];
            for k in 0..4 {
                let (mut e0, mut e1) = (hsum(d0[k]), hsum(d1[k]));
                for t in i..m {
                    let r = *p1[k].add(t);
                    e0 = r.mul_add(*v01.add(t), e0);
                    e1 = r.mul_add(*v1.add(t), e1);
                }
                e0 = (*p[k]).mul_add(*v0, e0);
                if reverse {
                    s1[k] = b1 * e1;
                    s0[k] = b0 * (e0 - s1[k] * g);
                } else {
                    s0[k] = b0 * e0;
                    s1[k] = b1 * (e1 - s0[k] * g);
                }
                *p[k] = (-s0[k]).mul_add(*v0, *p[k]);
            }
            let mut n0 = [_mm256_setzero_pd(); 4];
            let mut n1 = [_mm256_setzero_pd(); 4];
            for k in 0..4 {
                n0[k] = _mm256_set1_pd(-s0[k]);
                n1[k] = _mm256_set1_pd(-s1[k]);
            }
            let mut i = 0;
            while i + 4 <= m {
                let (a, b) = (_mm256_loadu_pd(v01.add(i)), _mm256_loadu_pd(v1.add(i)));
                for k in 0..4 {
                    let r = _mm256_loadu_pd(p1[k].add(i));
                    let r = _mm256_fmadd_pd(n0[k], a, r);
                    _mm256_storeu_pd(p1[k].add(i), _mm256_fmadd_pd(n1[k], b, r));
                }
                i += 4;
            }
            for t in i..m {
                let (a, b) = (*v01.add(t), *v1.add(t));
                for k in 0..4 {
                    let r = (-s0[k]).mul_add(a, *p1[k].add(t));
                    *p1[k].add(t) = (-s1[k]).mul_add(b, r);
                }
            }
        }
    }

    /// See [`super::apply_reflectors_rows`].
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub fn reflectors_rows(
        hv: &[f64],
        stride: usize,
        hbeta: &[f64],
        count: usize,
        len: usize,
        x: &mut [f64],
        xstride: usize,
        rows: usize,
        reverse: bool,
    ) {
        if rows == 0 || count == 0 {
            return;
        }
        assert!((rows - 1) * xstride + len <= x.len() && (rows == 1 || xstride >= len));
        assert!((count - 1) * stride + len <= hv.len() && count <= len && hbeta.len() >= count);
        let mut q = 0;
        while q + 4 <= rows {
            let mut t = 0;
            while t < count {
                let j = if reverse { count - 1 - t } else { t };
                let pair = if reverse { j >= 1 } else { j + 1 < count };
                let j0 = if reverse && pair { j - 1 } else { j };
                let base = x.as_mut_ptr();
                if pair && hbeta[j0] != 0.0 && hbeta[j0 + 1] != 0.0 {
                    // SAFETY: rows q..q+4 at offset j0 hold len − j0 entries within `x`,
                    // disjoint (xstride ≥ len); v_{j0}, v_{j0+1} hold len − j0, len − j0 − 1
                    // entries within `hv` (asserts, j0 + 1 < count).
                    unsafe {
                        let p = [0, 1, 2, 3].map(|k| base.add((q + k) * xstride + j0));
                        reflect4_pair(
                            hv.as_ptr().add(j0 * stride + j0),
                            hv.as_ptr().add((j0 + 1) * stride + j0 + 1),
                            hbeta[j0],
                            hbeta[j0 + 1],
                            p,
                            len - j0,
                            reverse,
                        );
                    }
                    t += 2;
                    continue;
                }
                let beta = hbeta[j];
                if beta != 0.0 {
                    // SAFETY: rows q..q+4 at offset j hold len − j entries within `x` and are
                    // disjoint (xstride ≥ len); `v` holds len − j entries within `hv` (asserts).
                    unsafe {
                        let p = [0, 1, 2, 3].map(|k| base.add((q + k) * xstride + j));
                        reflect4(hv.as_ptr().add(j * stride + j), len - j, beta, p);
                    }
                }
                t += 1;
            }
            q += 4;
        }
        for q in q..rows {
            reflectors(
                hv,
                stride,
                hbeta,
                count,
                len,
                &mut x[q * xstride..q * xstride + len],
                reverse,
            );
        }
    }

    /// Four consecutive reflectors `j0..j0 + 4` on `R` rows at once (see
    /// [`super::apply_reflector_block4`]): one pass forms the `4 R` dots `x·v_t` (independent
    /// chains sharing the loads of the four vectors), the coefficients of the product follow from
    /// the Gram entries `g = [v₀·v₁, v₀·v₂, v₀·v₃, v₁·v₂, v₁·v₃, v₂·v₃]` by a 4 × 4 triangular
    /// recurrence, and a second pass applies all four (a quarter of the passes of one reflector
    /// at a time). Every pointer is at column `j0`: `v[t]` at the zero entries of reflector
    /// `j0 + t` before its first column (the unused triangle of the layout), so all runs are
    /// rectangular; the last partial group of four columns is masked.
    ///
    /// # Safety
    /// `p[r]` and `v[t]` valid for `l` entries (`p[r]` writable, disjoint rows), `l ≥ 4`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn reflect_quad<const R: usize>(
        v: [*const f64; 4],
        beta: [f64; 4],
        g: [f64; 6],
        p: [*mut f64; R],
        l: usize,
        reverse: bool,
    ) {
        use std::arch::x86_64::*;
        // SAFETY: full groups of four at i + 4 ≤ l, the last group masked to the entries
        // below l (masked-off lanes are neither read nor written).
        unsafe {
            let full = l & !3;
            let left = (l - full) as i64;
            let mask = _mm256_setr_epi64x(
                if left > 0 { -1 } else { 0 },
                if left > 1 { -1 } else { 0 },
                if left > 2 { -1 } else { 0 },
                0,
            );
            let mut acc = [[_mm256_setzero_pd(); 4]; R];
            let mut i = 0;
            while i < full {
                let vv = [
                    _mm256_loadu_pd(v[0].add(i)),
                    _mm256_loadu_pd(v[1].add(i)),
                    _mm256_loadu_pd(v[2].add(i)),
                    _mm256_loadu_pd(v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm256_loadu_pd(p[r].add(i));
                    for t in 0..4 {
                        acc[r][t] = _mm256_fmadd_pd(x, vv[t], acc[r][t]);
                    }
                }
                i += 4;
            }
            if left > 0 {
                let vv = [
                    _mm256_maskload_pd(v[0].add(i), mask),
                    _mm256_maskload_pd(v[1].add(i), mask),
                    _mm256_maskload_pd(v[2].add(i), mask),
                    _mm256_maskload_pd(v[3].add(i), mask),
                ];
                for r in 0..R {
                    let x = _mm256_maskload_pd(p[r].add(i), mask);
                    for t in 0..4 {
                        acc[r][t] = _mm256_fmadd_pd(x, vv[t], acc[r][t]);
                    }
                }
            }
            let [g01, g02, g03, g12, g13, g23] = g;
            let mut ns = [[_mm256_setzero_pd(); 4]; R];
            for r in 0..R {
                // The four sums at once: [Σ acc₀, Σ acc₁, Σ acc₂, Σ acc₃].
                let a = &acc[r];
                let h01 = _mm256_hadd_pd(a[0], a[1]);
                let h23 = _mm256_hadd_pd(a[2], a[3]);
                let sum = _mm256_add_pd(
                    _mm256_permute2f128_pd(h01, h23, 0x20),
                    _mm256_permute2f128_pd(h01, h23, 0x31),
                );
                let mut d = [0.0f64; 4];
                _mm256_storeu_pd(d.as_mut_ptr(), sum);
                let mut sr = [0.0f64; 4];
                if reverse {
                    sr[3] = beta[3] * d[3];
                    sr[2] = beta[2] * (d[2] - sr[3] * g23);
                    sr[1] = beta[1] * (d[1] - sr[2] * g12 - sr[3] * g13);
                    sr[0] = beta[0] * (d[0] - sr[1] * g01 - sr[2] * g02 - sr[3] * g03);
                } else {
                    sr[0] = beta[0] * d[0];
                    sr[1] = beta[1] * (d[1] - sr[0] * g01);
                    sr[2] = beta[2] * (d[2] - sr[0] * g02 - sr[1] * g12);
                    sr[3] = beta[3] * (d[3] - sr[0] * g03 - sr[1] * g13 - sr[2] * g23);
                }
                for t in 0..4 {
                    ns[r][t] = _mm256_set1_pd(-sr[t]);
                }
            }
            let mut i = 0;
            while i < full {
                let vv = [
                    _mm256_loadu_pd(v[0].add(i)),
                    _mm256_loadu_pd(v[1].add(i)),
                    _mm256_loadu_pd(v[2].add(i)),
                    _mm256_loadu_pd(v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm256_loadu_pd(p[r].add(i));
                    let a = _mm256_fmadd_pd(ns[r][1], vv[1], _mm256_fmadd_pd(ns[r][0], vv[0], x));
                    let b = _mm256_fmadd_pd(ns[r][3], vv[3], _mm256_mul_pd(ns[r][2], vv[2]));
                    _mm256_storeu_pd(p[r].add(i), _mm256_add_pd(a, b));
                }
                i += 4;
            }
            if left > 0 {
                let vv = [
                    _mm256_maskload_pd(v[0].add(i), mask),
                    _mm256_maskload_pd(v[1].add(i), mask),
                    _mm256_maskload_pd(v[2].add(i), mask),
                    _mm256_maskload_pd(v[3].add(i), mask),
                ];
                for r in 0..R {
                    let x = _mm256_maskload_pd(p[r].add(i), mask);
                    let a = _mm256_fmadd_pd(ns[r][1], vv[1], _mm256_fmadd_pd(ns[r][0], vv[0], x));
                    let b = _mm256_fmadd_pd(ns[r][3], vv[3], _mm256_mul_pd(ns[r][2], vv[2]));
                    _mm256_maskstore_pd(p[r].add(i), mask, _mm256_add_pd(a, b));
                }
            }
        }
    }

    /// See [`super::apply_reflector_block4`], two rows at a time, or with `wide` (the CPU has
    /// AVX-512F) through [`super::avx512::quad_rows`].
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub fn reflector_block4(
        hv: &[f64],
        stride: usize,
        hbeta: &[f64],
        j0: usize,
        len: usize,
        x: &mut [f64],
        xstride: usize,
        rows: usize,
        reverse: bool,
        wide: bool,
    ) {
        if rows == 0 {
            return;
        }
        assert!(j0 + 4 <= len && hbeta.len() >= j0 + 4 && (j0 + 3) * stride + len <= hv.len());
        assert!((rows - 1) * xstride + len <= x.len() && (rows == 1 || xstride >= len));
        let vs: [&[f64]; 4] =
            std::array::from_fn(|t| &hv[(j0 + t) * stride + j0 + t..(j0 + t) * stride + len]);
        // The kernel reads the reflectors from column j0: the layout's unused triangle.
        assert!((1..4).all(|t| {
            hv[(j0 + t) * stride + j0..(j0 + t) * stride + j0 + t]
                .iter()
                .all(|&e| e == 0.0)
        }));
        let g = [
            dot(&vs[0][1..], vs[1]),
            dot(&vs[0][2..], vs[2]),
            dot(&vs[0][3..], vs[3]),
            dot(&vs[1][1..], vs[2]),
            dot(&vs[1][2..], vs[3]),
            dot(&vs[2][1..], vs[3]),
        ];
        // SAFETY: (j0 + t)·stride + j0 + l ≤ hv.len() (assert above).
        let v: [*const f64; 4] =
            std::array::from_fn(|t| unsafe { hv.as_ptr().add((j0 + t) * stride + j0) });
        let beta = [hbeta[j0], hbeta[j0 + 1], hbeta[j0 + 2], hbeta[j0 + 3]];
        let l = len - j0;
        let base = x.as_mut_ptr();
        if wide {
            // SAFETY: the CPU supports AVX-512F (caller); rows and reflectors as below.
            unsafe { super::avx512::quad_rows(v, beta, g, base, xstride, j0, rows, l, reverse) };
            return;
        }
        let mut q = 0;
        // SAFETY: rows q.. at column j0 hold l entries within x and are disjoint (asserts);
        // v[t] holds l entries from column j0 (asserts), l ≥ 4.
        unsafe {
            while q + 2 <= rows {
                let p = [0, 1].map(|k| base.add((q + k) * xstride + j0));
                reflect_quad::<2>(v, beta, g, p, l, reverse);
                q += 2;
            }
            if q < rows {
                reflect_quad::<1>(v, beta, g, [base.add(q * xstride + j0)], l, reverse);
            }
        }
    }

    /// See [`super::reflect_rows`], four rows at a time.
    #[target_feature(enable = "avx2,fma")]
    pub fn reflect_rows4(
        v: &[f64],
        beta: f64,
        z: &mut [f64],
        stride: usize,
        rows: usize,
        first: &mut [f64],
    ) {
        let len = v.len();
        if rows == 0 {
            return;
        }
        assert!((rows - 1) * stride + len <= z.len() && (rows == 1 || stride >= len));
        let mut q = 0;
        if beta != 0.0 {
            while q + 4 <= rows {
                let base = z.as_mut_ptr();
                // SAFETY: rows q..q+4 hold `len` entries each within `z`, disjoint (assert).
                unsafe {
                    let p = [0, 1, 2, 3].map(|k| base.add((q + k) * stride));
                    reflect4(v.as_ptr(), len, beta, p);
                }
                q += 4;
            }
        }
        for q in q..rows {
            let row = &mut z[q * stride..q * stride + len];
            if beta != 0.0 {
                let s = beta * dot(row, v);
                axpy(-s, v, row);
            }
        }
        for (q, fq) in first[..rows].iter_mut().enumerate() {
            *fq = z[q * stride];
        }
    }

    /// See [`super::shift_left`]: ascending 4-wide copies (each load precedes the store that
    /// overlaps it), no library call.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn shift_left(x: &mut [f64]) {
        use std::arch::x86_64::*;
        let l = x.len();
        let p = x.as_mut_ptr();
        let mut i = 1;
        // SAFETY: loads at i..i+4 ≤ l and stores at i−1..i+3 < l, within x.
        unsafe {
            while i + 4 <= l {
                let t = _mm256_loadu_pd(p.add(i));
                _mm256_storeu_pd(p.add(i - 1), t);
                i += 4;
            }
            while i < l {
                *p.add(i - 1) = *p.add(i);
                i += 1;
            }
        }
    }

    /// See [`super::shift_rows`]: 4-wide moves, ascending within each row (every load precedes
    /// the store that overlaps it), the last group masked, no library call.
    #[target_feature(enable = "avx2,fma")]
    pub fn shift_rows(z: &mut [f64], stride: usize, rows: usize, from: usize, len: usize) {
        use std::arch::x86_64::*;
        if rows == 0 || from >= len {
            return;
        }
        assert!((rows - 1) * stride + len <= z.len());
        let w = len - from;
        let full = w & !3;
        let left = (w - full) as i64;
        let mask = _mm256_setr_epi64x(
            if left > 0 { -1 } else { 0 },
            if left > 1 { -1 } else { 0 },
            if left > 2 { -1 } else { 0 },
            0,
        );
        let p = z.as_mut_ptr();
        // SAFETY: row q's loads at q·stride + from + i < q·stride + len and stores at
        // q·stride + i < q·stride + w, within z (assert); masked lanes are not accessed.
        unsafe {
            for q in 0..rows {
                let (src, dst) = (p.add(q * stride + from), p.add(q * stride));
                let mut i = 0;
                while i < full {
                    _mm256_storeu_pd(dst.add(i), _mm256_loadu_pd(src.add(i)));
                    i += 4;
                }
                if left > 0 {
                    _mm256_maskstore_pd(dst.add(i), mask, _mm256_maskload_pd(src.add(i), mask));
                }
            }
        }
    }

    /// See [`super::copy_rows`].
    #[target_feature(enable = "avx2,fma")]
    pub fn copy_rows(src: &[f64], dst: &mut [f64], stride: usize, rows: usize, len: usize) {
        use std::arch::x86_64::*;
        if rows == 0 || len == 0 {
            return;
        }
        assert!((rows - 1) * stride + len <= src.len().min(dst.len()));
        let full = len & !3;
        let left = (len - full) as i64;
        let mask = _mm256_setr_epi64x(
            if left > 0 { -1 } else { 0 },
            if left > 1 { -1 } else { 0 },
            if left > 2 { -1 } else { 0 },
            0,
        );
        let (s, d) = (src.as_ptr(), dst.as_mut_ptr());
        // SAFETY: row q's entries q·stride + i < q·stride + len of both slices (assert).
        unsafe {
            for q in 0..rows {
                let (a, b) = (s.add(q * stride), d.add(q * stride));
                let mut i = 0;
                while i < full {
                    _mm256_storeu_pd(b.add(i), _mm256_loadu_pd(a.add(i)));
                    i += 4;
                }
                if left > 0 {
                    _mm256_maskstore_pd(b.add(i), mask, _mm256_maskload_pd(a.add(i), mask));
                }
            }
        }
    }

    /// See [`super::rotate`].
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn rotate(x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
        use std::arch::x86_64::*;
        let l = x.len().min(y.len());
        let (xp, yp) = (x.as_mut_ptr(), y.as_mut_ptr());
        let (cv, sv) = (_mm256_set1_pd(c), _mm256_set1_pd(s));
        let mut i = 0;
        // SAFETY: every access is below l, within x and y (distinct slices).
        unsafe {
            while i + 4 <= l {
                let (a, b) = (_mm256_loadu_pd(xp.add(i)), _mm256_loadu_pd(yp.add(i)));
                _mm256_storeu_pd(xp.add(i), _mm256_fmadd_pd(cv, a, _mm256_mul_pd(sv, b)));
                _mm256_storeu_pd(yp.add(i), _mm256_fmsub_pd(cv, b, _mm256_mul_pd(sv, a)));
                i += 4;
            }
            while i < l {
                let (a, b) = (*xp.add(i), *yp.add(i));
                *xp.add(i) = c.mul_add(a, s * b);
                *yp.add(i) = c.mul_add(b, -(s * a));
                i += 1;
            }
        }
    }

    /// See [`super::dot4`]: four rows against one vector, sharing its loads, eight chains.
    #[target_feature(enable = "avx2,fma")]
    pub fn dot4(rows: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
        use std::arch::x86_64::*;
        let l = rows.iter().map(|r| r.len()).fold(x.len(), usize::min);
        let (xp, p) = (x.as_ptr(), rows.map(|r| r.as_ptr()));
        // SAFETY: every access is below l, within x and every row.
        unsafe {
            let mut a = [_mm256_setzero_pd(); 4];
            let mut b = [_mm256_setzero_pd(); 4];
            let mut i = 0;
            while i + 8 <= l {
                let x0 = _mm256_loadu_pd(xp.add(i));
                let x1 = _mm256_loadu_pd(xp.add(i + 4));
                for k in 0..4 {
                    a[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i)), x0, a[k]);
                    b[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i + 4)), x1, b[k]);
                }
                i += 8;
            }
            if i + 4 <= l {
                let x0 = _mm256_loadu_pd(xp.add(i));
                for k in 0..4 {
                    a[k] = _mm256_fmadd_pd(_mm256_loadu_pd(p[k].add(i)), x0, a[k]);
                }
                i += 4;
            }
            let mut s = [0.0f64; 4];
            for k in 0..4 {
                let t = _mm256_add_pd(a[k], b[k]);
                let h = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd(t, 1));
                let mut acc = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
                for j in i..l {
                    acc = (*p[k].add(j)).mul_add(*xp.add(j), acc);
                }
                s[k] = acc;
            }
            s
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn dot(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let mut acc = [0.0f64; 16];
        let (ca, cb) = (a.chunks_exact(16), b.chunks_exact(16));
        let (ra, rb) = (ca.remainder(), cb.remainder());
        for (x, y) in ca.zip(cb) {
            for j in 0..16 {
                acc[j] = x[j].mul_add(y[j], acc[j]);
            }
        }
        // Remainder: four independent chains, then at most three serial terms.
        let mut acc4 = [0.0f64; 4];
        let (qa, qb) = (ra.chunks_exact(4), rb.chunks_exact(4));
        let (ta, tb) = (qa.remainder(), qb.remainder());
        for (x, y) in qa.zip(qb) {
            for j in 0..4 {
                acc4[j] = x[j].mul_add(y[j], acc4[j]);
            }
        }
        let mut s = 0.0;
        for j in 0..4 {
            s += ((acc[j] + acc[j + 4]) + (acc[j + 8] + acc[j + 12])) + acc4[j];
        }
        for (x, y) in ta.iter().zip(tb) {
            s = x.mul_add(*y, s);
        }
        s
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
        let n = x.len().min(y.len());
        let (x, y) = (&x[..n], &mut y[..n]);
        for (yi, xi) in y.iter_mut().zip(x) {
            *yi = alpha.mul_add(*xi, *yi);
        }
    }
}

/// The four-reflector block of [`apply_reflector_block4`] in AVX-512 (eight lanes, 32
/// registers: four rows at once), chosen at run time where the CPU has it.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    /// [`super::avx2_fma`]'s `reflect_quad` on eight lanes: `R` rows, reflectors `v[t]` read
    /// from column `j0` (zero triangle included), the last partial group of eight masked.
    ///
    /// # Safety
    /// `p[r]` and `v[t]` valid for `l` entries (`p[r]` writable, disjoint rows).
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn reflect_quad<const R: usize>(
        v: [*const f64; 4],
        beta: [f64; 4],
        g: [f64; 6],
        p: [*mut f64; R],
        l: usize,
        reverse: bool,
    ) {
        use std::arch::x86_64::*;
        // SAFETY: full groups of eight below l, the last group masked to the entries below l.
        unsafe {
            let full = l & !7;
            let mask: __mmask8 = ((1u32 << (l - full)) - 1) as u8;
            let mut acc = [[_mm512_setzero_pd(); 4]; R];
            let mut i = 0;
            while i < full {
                let vv = [
                    _mm512_loadu_pd(v[0].add(i)),
                    _mm512_loadu_pd(v[1].add(i)),
                    _mm512_loadu_pd(v[2].add(i)),
                    _mm512_loadu_pd(v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm512_loadu_pd(p[r].add(i));
                    for t in 0..4 {
                        acc[r][t] = _mm512_fmadd_pd(x, vv[t], acc[r][t]);
                    }
                }
                i += 8;
            }
            if mask != 0 {
                let vv = [
                    _mm512_maskz_loadu_pd(mask, v[0].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[1].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[2].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm512_maskz_loadu_pd(mask, p[r].add(i));
                    for t in 0..4 {
                        acc[r][t] = _mm512_fmadd_pd(x, vv[t], acc[r][t]);
                    }
                }
            }
            let [g01, g02, g03, g12, g13, g23] = g;
            let mut ns = [[_mm512_setzero_pd(); 4]; R];
            for r in 0..R {
                // The four sums at once: halves added, then pairwise (as in the AVX2 kernel).
                let a = &acc[r];
                let half = |x: __m512d| {
                    _mm256_add_pd(_mm512_castpd512_pd256(x), _mm512_extractf64x4_pd(x, 1))
                };
                let (y0, y1, y2, y3) = (half(a[0]), half(a[1]), half(a[2]), half(a[3]));
                let h01 = _mm256_hadd_pd(y0, y1);
                let h23 = _mm256_hadd_pd(y2, y3);
                let sum = _mm256_add_pd(
                    _mm256_permute2f128_pd(h01, h23, 0x20),
                    _mm256_permute2f128_pd(h01, h23, 0x31),
                );
                let mut d = [0.0f64; 4];
                _mm256_storeu_pd(d.as_mut_ptr(), sum);
                let mut sr = [0.0f64; 4];
                if reverse {
                    sr[3] = beta[3] * d[3];
                    sr[2] = beta[2] * (d[2] - sr[3] * g23);
                    sr[1] = beta[1] * (d[1] - sr[2] * g12 - sr[3] * g13);
                    sr[0] = beta[0] * (d[0] - sr[1] * g01 - sr[2] * g02 - sr[3] * g03);
                } else {
                    sr[0] = beta[0] * d[0];
                    sr[1] = beta[1] * (d[1] - sr[0] * g01);
                    sr[2] = beta[2] * (d[2] - sr[0] * g02 - sr[1] * g12);
                    sr[3] = beta[3] * (d[3] - sr[0] * g03 - sr[1] * g13 - sr[2] * g23);
                }
                for t in 0..4 {
                    ns[r][t] = _mm512_set1_pd(-sr[t]);
                }
            }
            let mut i = 0;
            while i < full {
                let vv = [
                    _mm512_loadu_pd(v[0].add(i)),
                    _mm512_loadu_pd(v[1].add(i)),
                    _mm512_loadu_pd(v[2].add(i)),
                    _mm512_loadu_pd(v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm512_loadu_pd(p[r].add(i));
                    let a = _mm512_fmadd_pd(ns[r][1], vv[1], _mm512_fmadd_pd(ns[r][0], vv[0], x));
                    let b = _mm512_fmadd_pd(ns[r][3], vv[3], _mm512_mul_pd(ns[r][2], vv[2]));
                    _mm512_storeu_pd(p[r].add(i), _mm512_add_pd(a, b));
                }
                i += 8;
            }
            if mask != 0 {
                let vv = [
                    _mm512_maskz_loadu_pd(mask, v[0].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[1].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[2].add(i)),
                    _mm512_maskz_loadu_pd(mask, v[3].add(i)),
                ];
                for r in 0..R {
                    let x = _mm512_maskz_loadu_pd(mask, p[r].add(i));
                    let a = _mm512_fmadd_pd(ns[r][1], vv[1], _mm512_fmadd_pd(ns[r][0], vv[0], x));
                    let b = _mm512_fmadd_pd(ns[r][3], vv[3], _mm512_mul_pd(ns[r][2], vv[2]));
                    _mm512_mask_storeu_pd(p[r].add(i), mask, _mm512_add_pd(a, b));
                }
            }
        }
    }

    /// `Z ← H₀H₁H₂H₃ Z` (`H₃H₂H₁H₀ Z` with `forward`) on columns `c0..c0 + 8K` (the last vector masked by `last`) of the
    /// `l` rows of a row-major block `z` (row stride `zstride`, pointer at column `c0`), for
    /// four reflectors `v[t]` over the same `l` rows (zero triangle included): one pass forms
    /// `W = Vᵀ Z` in `4K` register accumulators (no horizontal sums: the reflectors' entries
    /// are broadcast), the coefficients `S` follow column-wise from the Gram entries `g`
    /// (`H₃` first, or `H₀` with `forward`), a second pass forms `Z − V S`.
    ///
    /// # Safety
    /// `v[t]` valid for `l` entries, `z` for `l` rows of the chunk's columns (writable).
    #[inline]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn left_chunk<const K: usize>(
        v: [*const f64; 4],
        beta: [f64; 4],
        g: [f64; 6],
        z: *mut f64,
        zstride: usize,
        l: usize,
        last: __mmask8,
        forward: bool,
    ) {
        // SAFETY: rows q < l of the chunk, the last vector masked (caller).
        unsafe {
            let mut w = [[_mm512_setzero_pd(); K]; 4];
            for q in 0..l {
                let row = z.add(q * zstride);
                let mut zr = [_mm512_setzero_pd(); K];
                for (k, zk) in zr.iter_mut().enumerate() {
                    *zk = if k + 1 == K {
                        _mm512_maskz_loadu_pd(last, row.add(8 * k))
                    } else {
                        _mm512_loadu_pd(row.add(8 * k))
                    };
                }
                for t in 0..4 {
                    let b = _mm512_set1_pd(*v[t].add(q));
                    for k in 0..K {
                        w[t][k] = _mm512_fmadd_pd(b, zr[k], w[t][k]);
                    }
                }
            }
            let (g01, g02, g03) = (
                _mm512_set1_pd(g[0]),
                _mm512_set1_pd(g[1]),
                _mm512_set1_pd(g[2]),
            );
            let (g12, g13, g23) = (
                _mm512_set1_pd(g[3]),
                _mm512_set1_pd(g[4]),
                _mm512_set1_pd(g[5]),
            );
            let bt = [
                _mm512_set1_pd(beta[0]),
                _mm512_set1_pd(beta[1]),
                _mm512_set1_pd(beta[2]),
                _mm512_set1_pd(beta[3]),
            ];
            let mut sc = [[_mm512_setzero_pd(); K]; 4];
            for k in 0..K {
                let (s0, s1, s2, s3);
                if forward {
                    s0 = _mm512_mul_pd(bt[0], w[0][k]);
                    s1 = _mm512_mul_pd(bt[1], _mm512_fnmadd_pd(s0, g01, w[1][k]));
                    s2 = _mm512_mul_pd(
                        bt[2],
                        _mm512_fnmadd_pd(s1, g12, _mm512_fnmadd_pd(s0, g02, w[2][k])),
                    );
                    s3 = _mm512_mul_pd(
                        bt[3],
                        _mm512_fnmadd_pd(
                            s2,
                            g23,
                            _mm512_fnmadd_pd(s1, g13, _mm512_fnmadd_pd(s0, g03, w[3][k])),
                        ),
                    );
                } else {
                    s3 = _mm512_mul_pd(bt[3], w[3][k]);
                    s2 = _mm512_mul_pd(bt[2], _mm512_fnmadd_pd(s3, g23, w[2][k]));
                    s1 = _mm512_mul_pd(
                        bt[1],
                        _mm512_fnmadd_pd(s3, g13, _mm512_fnmadd_pd(s2, g12, w[1][k])),
                    );
                    s0 = _mm512_mul_pd(
                        bt[0],
                        _mm512_fnmadd_pd(
                            s3,
                            g03,
                            _mm512_fnmadd_pd(s2, g02, _mm512_fnmadd_pd(s1, g01, w[0][k])),
                        ),
                    );
                }
                sc[0][k] = s0;
                sc[1][k] = s1;
                sc[2][k] = s2;
                sc[3][k] = s3;
            }
            for q in 0..l {
                let row = z.add(q * zstride);
                let mut zr = [_mm512_setzero_pd(); K];
                for (k, zk) in zr.iter_mut().enumerate() {
                    *zk = if k + 1 == K {
                        _mm512_maskz_loadu_pd(last, row.add(8 * k))
                    } else {
                        _mm512_loadu_pd(row.add(8 * k))
                    };
                }
                for t in 0..4 {
                    let b = _mm512_set1_pd(*v[t].add(q));
                    for k in 0..K {
                        zr[k] = _mm512_fnmadd_pd(b, sc[t][k], zr[k]);
                    }
                }
                for (k, zk) in zr.iter().enumerate() {
                    if k + 1 == K {
                        _mm512_mask_storeu_pd(row.add(8 * k), last, *zk);
                    } else {
                        _mm512_storeu_pd(row.add(8 * k), *zk);
                    }
                }
            }
        }
    }

    /// [`left_chunk`] over columns `0..cols` in chunks of up to 32.
    ///
    /// # Safety
    /// As [`left_chunk`] for columns `0..cols`.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn left_quad(
        v: [*const f64; 4],
        beta: [f64; 4],
        g: [f64; 6],
        z: *mut f64,
        zstride: usize,
        l: usize,
        cols: usize,
        forward: bool,
    ) {
        let mut c0 = 0;
        // SAFETY: the caller's block, chunk by chunk.
        unsafe {
            while c0 < cols {
                let w = (cols - c0).min(32);
                let k = w.div_ceil(8);
                let last = ((1u32 << (w - 8 * (k - 1))) - 1) as __mmask8;
                let p = z.add(c0);
                match k {
                    1 => left_chunk::<1>(v, beta, g, p, zstride, l, last, forward),
                    2 => left_chunk::<2>(v, beta, g, p, zstride, l, last, forward),
                    3 => left_chunk::<3>(v, beta, g, p, zstride, l, last, forward),
                    _ => left_chunk::<4>(v, beta, g, p, zstride, l, last, forward),
                }
                c0 += w;
            }
        }
    }

    /// `Σ x_i y_i` over `l` entries (eight lanes, two chains, masked tail).
    ///
    /// # Safety
    /// `x` and `y` valid for `l` entries.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn dot8(x: *const f64, y: *const f64, l: usize) -> f64 {
        // SAFETY: accesses below l (caller), the tail masked.
        unsafe {
            let (mut a, mut b) = (_mm512_setzero_pd(), _mm512_setzero_pd());
            let mut i = 0;
            while i + 16 <= l {
                a = _mm512_fmadd_pd(_mm512_loadu_pd(x.add(i)), _mm512_loadu_pd(y.add(i)), a);
                b = _mm512_fmadd_pd(
                    _mm512_loadu_pd(x.add(i + 8)),
                    _mm512_loadu_pd(y.add(i + 8)),
                    b,
                );
                i += 16;
            }
            while i < l {
                let m: __mmask8 = if l - i >= 8 {
                    0xff
                } else {
                    ((1u32 << (l - i)) - 1) as u8
                };
                a = _mm512_fmadd_pd(
                    _mm512_maskz_loadu_pd(m, x.add(i)),
                    _mm512_maskz_loadu_pd(m, y.add(i)),
                    a,
                );
                i += 8;
            }
            _mm512_reduce_add_pd(_mm512_add_pd(a, b))
        }
    }

    /// `y ← y + c x` over `l` entries (masked tail).
    ///
    /// # Safety
    /// `x` valid for `l` entries, `y` writable for `l`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn axpy8(c: f64, x: *const f64, y: *mut f64, l: usize) {
        // SAFETY: accesses below l (caller), the tail masked.
        unsafe {
            let cv = _mm512_set1_pd(c);
            let mut i = 0;
            while i < l {
                let m: __mmask8 = if l - i >= 8 {
                    0xff
                } else {
                    ((1u32 << (l - i)) - 1) as u8
                };
                let r = _mm512_fmadd_pd(
                    cv,
                    _mm512_maskz_loadu_pd(m, x.add(i)),
                    _mm512_maskz_loadu_pd(m, y.add(i)),
                );
                _mm512_mask_storeu_pd(y.add(i), m, r);
                i += 8;
            }
        }
    }

    /// See [`super::householder_panel`].
    ///
    /// # Safety
    /// As the checks of [`super::householder_panel`] (done there).
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn householder_panel(
        t: *mut f64,
        hv: *mut f64,
        stride: usize,
        hbeta: &mut [f64],
        j0: usize,
        k: usize,
        len: usize,
        thr: &[f64],
        factor: f64,
    ) -> Option<usize> {
        // SAFETY: row j of t and hv at j·stride + j hold len − j entries (caller).
        unsafe {
            for j in j0..j0 + k {
                let l = len - j;
                let x = t.add(j * stride + j);
                let v = hv.add(j * stride + j);
                let x0 = *x;
                let sigma = if l > 1 {
                    dot8(x.add(1), x.add(1), l - 1)
                } else {
                    0.0
                };
                let (beta, alpha, inv) = if sigma == 0.0 {
                    (0.0, x0, 1.0)
                } else {
                    let mu = (x0 * x0 + sigma).sqrt();
                    let v0 = if x0 <= 0.0 {
                        x0 - mu
                    } else {
                        -sigma / (x0 + mu)
                    };
                    (2.0 * v0 * v0 / (sigma + v0 * v0), mu, 1.0 / v0)
                };
                // NaN-safe: a row that is not clearly independent stops the panel.
                let clear = alpha * alpha > factor * thr[j];
                if !clear {
                    return Some(j);
                }
                *v = 1.0;
                let (cv, z) = (_mm512_set1_pd(inv), _mm512_setzero_pd());
                let mut i = 1;
                while i < l {
                    let m: __mmask8 = if l - i >= 8 {
                        0xff
                    } else {
                        ((1u32 << (l - i)) - 1) as u8
                    };
                    let xi = _mm512_maskz_loadu_pd(m, x.add(i));
                    _mm512_mask_storeu_pd(v.add(i), m, _mm512_mul_pd(xi, cv));
                    _mm512_mask_storeu_pd(x.add(i), m, z);
                    i += 8;
                }
                *x = alpha;
                hbeta[j] = beta;
                if beta != 0.0 {
                    for s in j + 1..j0 + k {
                        let y = t.add(s * stride + j);
                        let d = dot8(y, v, l);
                        axpy8(-beta * d, v, y, l);
                    }
                }
            }
            None
        }
    }

    /// Rows `0..rows` of the block at `base` (row stride `xstride`, from column `j0`, `l`
    /// entries each) through the four reflectors: four rows at a time, then two, then one.
    ///
    /// # Safety
    /// As [`reflect_quad`] for every row `base + q·xstride + j0`, `q < rows` (disjoint).
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn quad_rows(
        v: [*const f64; 4],
        beta: [f64; 4],
        g: [f64; 6],
        base: *mut f64,
        xstride: usize,
        j0: usize,
        rows: usize,
        l: usize,
        reverse: bool,
    ) {
        let mut q = 0;
        // SAFETY: the caller's rows.
        unsafe {
            let row = |q: usize| base.add(q * xstride + j0);
            while q + 4 <= rows {
                reflect_quad::<4>(
                    v,
                    beta,
                    g,
                    [row(q), row(q + 1), row(q + 2), row(q + 3)],
                    l,
                    reverse,
                );
                q += 4;
            }
            if q + 2 <= rows {
                reflect_quad::<2>(v, beta, g, [row(q), row(q + 1)], l, reverse);
                q += 2;
            }
            if q < rows {
                reflect_quad::<1>(v, beta, g, [row(q)], l, reverse);
            }
        }
    }

    /// See [`super::combination4`]: columns in blocks of up to 32 (four vectors, the last one
    /// masked), `4 K` accumulators for the four rows; each row of `z` is loaded once per block
    /// and serves the four rows (broadcast coefficients).
    ///
    /// # Safety
    /// As [`super::combination4`] checks: rows `q < len` of `z` hold `f` columns, the four
    /// output rows (stride `ostride`) hold `f` entries.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn combination4(
        c: [&[f64]; 4],
        z: &[f64],
        stride: usize,
        f: usize,
        out: &mut [f64],
        ostride: usize,
    ) {
        let len = c[0].len();
        // SAFETY: as the caller checks (coefficients contiguous).
        unsafe {
            blocks4(
                c.map(|r| r.as_ptr()),
                |q| q,
                len,
                z,
                stride,
                f,
                out,
                ostride,
            )
        }
    }

    /// See [`super::add_gathered4`]: eight entries of each row at a time by one gather.
    ///
    /// # Safety
    /// As [`super::add_gathered4`] checks.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn add_gathered4(c: [&[f64]; 4], idx: &[usize], out: &mut [f64], ostride: usize) {
        let (len, op) = (idx.len(), out.as_mut_ptr());
        let mut j = 0;
        // SAFETY: idx[j] within every row of c, out rows hold len entries (caller); lanes at or
        // beyond len are masked.
        unsafe {
            while j < len {
                let l = (len - j).min(8);
                let mask = ((1u32 << l) - 1) as u8;
                let vi = _mm512_maskz_loadu_epi64(mask, idx.as_ptr().add(j) as *const i64);
                for (r, cr) in c.iter().enumerate() {
                    let g =
                        _mm512_mask_i64gather_pd::<8>(_mm512_setzero_pd(), mask, vi, cr.as_ptr());
                    let o = op.add(r * ostride + j);
                    let v = _mm512_maskz_loadu_pd(mask, o);
                    _mm512_mask_storeu_pd(o, mask, _mm512_add_pd(v, g));
                }
                j += l;
            }
        }
    }

    /// See [`super::combination4_indexed`]: [`combination4`] with the coefficient of row `r`
    /// for row `q` of `z` at `c[r][idx[q]]`.
    ///
    /// # Safety
    /// As [`super::combination4_indexed`] checks.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn combination4_indexed(
        c: [&[f64]; 4],
        idx: &[usize],
        z: &[f64],
        stride: usize,
        f: usize,
        out: &mut [f64],
        ostride: usize,
    ) {
        let ip = idx.as_ptr();
        // SAFETY: as the caller checks (every idx[q] within each row of c).
        unsafe {
            blocks4(
                c.map(|r| r.as_ptr()),
                |q| *ip.add(q),
                idx.len(),
                z,
                stride,
                f,
                out,
                ostride,
            )
        }
    }

    /// See [`super::combination4_columns`]: [`combination4`] with the coefficients of row `r`
    /// at `a[q*astride + r]`.
    ///
    /// # Safety
    /// As [`super::combination4_columns`] checks.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn combination4_columns(
        a: &[f64],
        astride: usize,
        len: usize,
        z: &[f64],
        stride: usize,
        f: usize,
        out: &mut [f64],
        ostride: usize,
    ) {
        let ap = a.as_ptr();
        // SAFETY: as the caller checks (coefficients q < len at ap + q·astride + r).
        unsafe {
            let cp = [0, 1, 2, 3].map(|r| ap.add(r));
            blocks4(cp, |q| q * astride, len, z, stride, f, out, ostride)
        }
    }

    /// Column blocks of [`combination4`], coefficient `q` of row `r` at `c[r] + cs(q)`.
    ///
    /// # Safety
    /// As [`combination4`], with `len` coefficients at the offsets `cs(q)` behind each `c[r]`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn blocks4(
        cp: [*const f64; 4],
        cs: impl Fn(usize) -> usize + Copy,
        len: usize,
        z: &[f64],
        stride: usize,
        f: usize,
        out: &mut [f64],
        ostride: usize,
    ) {
        let (zp, op) = (z.as_ptr(), out.as_mut_ptr());
        let mut j = 0;
        // SAFETY: reads rows q < len of z at columns j.. below f, writes the four output rows
        // below f (caller), tails masked.
        unsafe {
            while j < f {
                let w = (f - j).min(32);
                match w.div_ceil(8) {
                    1 => block4::<1>(cp, cs, len, zp, stride, op, ostride, j, w),
                    2 => block4::<2>(cp, cs, len, zp, stride, op, ostride, j, w),
                    3 => block4::<3>(cp, cs, len, zp, stride, op, ostride, j, w),
                    _ => block4::<4>(cp, cs, len, zp, stride, op, ostride, j, w),
                }
                j += w;
            }
        }
    }

    /// One block of [`combination4`]: columns `j..j + w`, `K = ⌈w / 8⌉` vectors per row.
    ///
    /// # Safety
    /// As [`combination4`].
    #[inline]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn block4<const K: usize>(
        c: [*const f64; 4],
        cs: impl Fn(usize) -> usize + Copy,
        len: usize,
        zp: *const f64,
        stride: usize,
        op: *mut f64,
        ostride: usize,
        j: usize,
        w: usize,
    ) {
        // SAFETY: see the caller; lanes at or beyond w are masked.
        unsafe {
            let mask = |k: usize| -> __mmask8 {
                let l = w.saturating_sub(8 * k).min(8);
                ((1u32 << l) - 1) as u8
            };
            let mut acc = [[_mm512_setzero_pd(); K]; 4];
            for q in 0..len {
                let zr = zp.add(q * stride + j);
                let mut zv = [_mm512_setzero_pd(); K];
                for (k, zk) in zv.iter_mut().enumerate() {
                    *zk = _mm512_maskz_loadu_pd(mask(k), zr.add(8 * k));
                }
                for (r, ar) in acc.iter_mut().enumerate() {
                    let b = _mm512_set1_pd(*c[r].add(cs(q)));
                    for (a, &zk) in ar.iter_mut().zip(&zv) {
                        *a = _mm512_fmadd_pd(b, zk, *a);
                    }
                }
            }
            for (r, ar) in acc.iter().enumerate() {
                for (k, &a) in ar.iter().enumerate() {
                    _mm512_mask_storeu_pd(op.add(r * ostride + j + 8 * k), mask(k), a);
                }
            }
        }
    }
}

/// The plane rotation `[x; y] ← [c s; −s c] [x; y]` over the common length.
#[inline]
pub fn rotate(x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::rotate` is compiled for.
        return unsafe { avx2_fma::rotate(x, y, c, s) };
    }
    for (a, b) in x.iter_mut().zip(y.iter_mut()) {
        let (p, q) = (*a, *b);
        *a = c * p + s * q;
        *b = c * q - s * p;
    }
}

/// Entries `from..len` of each row `z[q*stride ..]`, `q < rows`, moved to `0..len − from`
/// (drops the first `from` columns of a row-major block; the rest of each row keeps its values).
#[inline]
pub fn shift_rows(z: &mut [f64], stride: usize, rows: usize, from: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::shift_rows` is compiled for.
        return unsafe { avx2_fma::shift_rows(z, stride, rows, from, len) };
    }
    for q in 0..rows {
        z.copy_within(q * stride + from..q * stride + len, q * stride);
    }
}

/// Entries `0..len` of each row `q < rows` (row stride `stride`) copied from `src` to `dst`.
#[inline]
pub fn copy_rows(src: &[f64], dst: &mut [f64], stride: usize, rows: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::copy_rows` is compiled for.
        return unsafe { avx2_fma::copy_rows(src, dst, stride, rows, len) };
    }
    for q in 0..rows {
        dst[q * stride..q * stride + len].copy_from_slice(&src[q * stride..q * stride + len]);
    }
}

/// `x[i − 1] ← x[i]` for `i ∈ 1..len` (drops the first entry; the last one keeps its value).
#[inline]
pub fn shift_left(x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::shift_left` is compiled for.
        return unsafe { avx2_fma::shift_left(x) };
    }
    if !x.is_empty() {
        x.copy_within(1.., 0);
    }
}

/// `[r_0·x, r_1·x, r_2·x, r_3·x]` over the common length (four rows sharing the loads of `x`).
#[inline]
pub fn dot4(rows: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::dot4` is compiled for.
        return unsafe { avx2_fma::dot4(rows, x) };
    }
    rows.map(|r| dot_portable(r, x))
}

/// `out[q] += z[q*stride ..][..len] · x` for `q < rows` (a row-major matrix times a vector, four
/// rows at a time).
#[inline]
pub fn add_rows_times(
    z: &[f64],
    stride: usize,
    rows: usize,
    len: usize,
    x: &[f64],
    out: &mut [f64],
) {
    let x = &x[..len];
    let row = |q: usize| &z[q * stride..q * stride + len];
    let mut q = 0;
    while q + 4 <= rows {
        let s = dot4([row(q), row(q + 1), row(q + 2), row(q + 3)], x);
        for (o, sk) in out[q..q + 4].iter_mut().zip(s) {
            *o += sk;
        }
        q += 4;
    }
    for (q, o) in out[..rows].iter_mut().enumerate().skip(q) {
        *o += dot(row(q), x);
    }
}

/// Turns `x` into a Householder vector `v` (`v[0] = 1`) with `(I − β v vᵀ) x_old = α e₁`;
/// returns `(β, α)` (Golub & Van Loan, Alg. 5.1.1).
#[inline]
pub fn make_householder(x: &mut [f64]) -> (f64, f64) {
    let x0 = x[0];
    let sigma = dot(&x[1..], &x[1..]);
    if sigma == 0.0 {
        x[0] = 1.0;
        return (0.0, x0);
    }
    let mu = (x0 * x0 + sigma).sqrt();
    let v0 = if x0 <= 0.0 {
        x0 - mu
    } else {
        -sigma / (x0 + mu)
    };
    let beta = 2.0 * v0 * v0 / (sigma + v0 * v0);
    let inv = 1.0 / v0;
    for xi in &mut x[1..] {
        *xi *= inv;
    }
    x[0] = 1.0;
    (beta, mu)
}

/// `r ← (I − β v vᵀ) r` for a vector (or a row times the symmetric reflector).
#[inline]
pub fn apply_householder(v: &[f64], beta: f64, r: &mut [f64]) {
    if beta == 0.0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::reflect` is compiled for.
        return unsafe { avx2_fma::reflect(v, beta, r) };
    }
    let s = beta * dot_portable(r, v);
    axpy_portable(-s, v, r);
}

/// `out[..f] += Σ_q c_q z[q*stride ..][..f]` over the non-zero `c_q` (a row times a row-major
/// matrix).
#[inline]
pub fn add_combination(c: &[f64], z: &[f64], stride: usize, f: usize, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::combination` is compiled for.
        return unsafe { avx2_fma::combination(c, z, stride, f, out) };
    }
    for (q, &cq) in c.iter().enumerate() {
        if cq != 0.0 {
            axpy_portable(cq, &z[q * stride..q * stride + f], &mut out[..f]);
        }
    }
}

/// `out[r*ostride ..][..f] = Σ_{q<len} a[q*astride + r] z[q*stride ..][..f]` for `r < 4`: the
/// four rows of `Aᵀ Z` for four columns of a row-major `A` (`len` rows, row stride `astride`),
/// without forming `Aᵀ` ([`combination4`] with strided coefficients).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn combination4_columns(
    a: &[f64],
    astride: usize,
    len: usize,
    z: &[f64],
    stride: usize,
    f: usize,
    out: &mut [f64],
    ostride: usize,
) {
    if f == 0 {
        return;
    }
    assert!(len == 0 || (len - 1) * astride + 4 <= a.len());
    assert!(out.len() >= 3 * ostride + f && (len == 0 || (len - 1) * stride + f <= z.len()));
    #[cfg(target_arch = "x86_64")]
    if !portable_only() && std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports AVX-512F; the sizes are checked above.
        return unsafe {
            avx512::combination4_columns(a, astride, len, z, stride, f, out, ostride)
        };
    }
    for r in 0..4 {
        let o = &mut out[r * ostride..r * ostride + f];
        o.fill(0.0);
        for q in 0..len {
            let cq = a[q * astride + r];
            if cq != 0.0 {
                axpy_portable(cq, &z[q * stride..q * stride + f], o);
            }
        }
    }
}

/// `out[r*ostride ..][..f] = Σ_q c[r][q] z[q*stride ..][..f]` for the four rows `r < 4` of
/// coefficients (all of one length): four rows times a row-major matrix, each row of `z` read
/// once for the four (AVX-512), or [`add_combination`] row by row.
#[inline]
pub fn combination4(
    c: [&[f64]; 4],
    z: &[f64],
    stride: usize,
    f: usize,
    out: &mut [f64],
    ostride: usize,
) {
    let len = c[0].len();
    assert!(c.iter().all(|r| r.len() == len));
    if f == 0 {
        return;
    }
    assert!(out.len() >= 3 * ostride + f && (len == 0 || (len - 1) * stride + f <= z.len()));
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports AVX-512F; the sizes are checked above.
        return unsafe { avx512::combination4(c, z, stride, f, out, ostride) };
    }
    for (r, cr) in c.iter().enumerate() {
        let o = &mut out[r * ostride..r * ostride + f];
        o.fill(0.0);
        add_combination(cr, z, stride, f, o);
    }
}

#[cfg(test)]
thread_local! {
    /// Tests only: the kernels below take their portable paths on this thread.
    static PORTABLE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether a test asked for the portable paths (always false outside tests).
#[inline(always)]
fn portable_only() -> bool {
    #[cfg(test)]
    return PORTABLE.with(|p| p.get());
    #[cfg(not(test))]
    false
}

/// `out[r*ostride ..][..f] = Σ_{q<len} c[r][idx[q]] z[q*stride ..][..f]` for `r < 4`
/// (`len = idx.len()`): [`combination4`] with the coefficients of row `q` of `z` gathered by
/// `idx` — four rows times the rows of a matrix listed by the variables they belong to.
#[inline]
pub fn combination4_indexed(
    c: [&[f64]; 4],
    idx: &[usize],
    z: &[f64],
    stride: usize,
    f: usize,
    out: &mut [f64],
    ostride: usize,
) {
    let len = idx.len();
    if f == 0 {
        return;
    }
    let lim = c.iter().map(|r| r.len()).min().unwrap_or(0);
    assert!(idx.iter().all(|&i| i < lim));
    assert!(out.len() >= 3 * ostride + f && (len == 0 || (len - 1) * stride + f <= z.len()));
    #[cfg(target_arch = "x86_64")]
    if !portable_only() && std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports AVX-512F; the sizes and indices are checked above.
        return unsafe { avx512::combination4_indexed(c, idx, z, stride, f, out, ostride) };
    }
    for (r, cr) in c.iter().enumerate() {
        let o = &mut out[r * ostride..r * ostride + f];
        o.fill(0.0);
        for (q, &i) in idx.iter().enumerate() {
            if cr[i] != 0.0 {
                axpy_portable(cr[i], &z[q * stride..q * stride + f], o);
            }
        }
    }
}

/// `out[r*ostride + j] += c[r][idx[j]]` for `r < 4`, `j < idx.len()`: four rows' coefficients
/// gathered by `idx` (AVX-512 gathers of eight).
#[inline]
pub fn add_gathered4(c: [&[f64]; 4], idx: &[usize], out: &mut [f64], ostride: usize) {
    let len = idx.len();
    if len == 0 {
        return;
    }
    let lim = c.iter().map(|r| r.len()).min().unwrap_or(0);
    assert!(idx.iter().all(|&i| i < lim) && out.len() >= 3 * ostride + len);
    #[cfg(target_arch = "x86_64")]
    if !portable_only() && std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports AVX-512F; the sizes and indices are checked above.
        return unsafe { avx512::add_gathered4(c, idx, out, ostride) };
    }
    for (r, cr) in c.iter().enumerate() {
        for (o, &i) in out[r * ostride..r * ostride + len].iter_mut().zip(idx) {
            *o += cr[i];
        }
    }
}

/// The reflector `(v, beta)` applied from the right to rows `0..rows` of the row-major block `z`
/// (row `q` is `z[q*stride ..][..v.len()]`); `first[q]` receives row q's new first entry.
#[inline]
pub fn reflect_rows(
    v: &[f64],
    beta: f64,
    z: &mut [f64],
    stride: usize,
    rows: usize,
    first: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::reflect_rows` is compiled for.
        return unsafe { avx2_fma::reflect_rows4(v, beta, z, stride, rows, first) };
    }
    let len = v.len();
    for q in 0..rows {
        let row = &mut z[q * stride..q * stride + len];
        if beta != 0.0 {
            let s = beta * dot_portable(row, v);
            axpy_portable(-s, v, row);
        }
        first[q] = row[0];
    }
}

/// Applies the reflectors `j ∈ 0..count` stored at `hv[j*stride + j ..]` (reflector j acting on
/// entries `j..len`, factor `hbeta[j]`) to `x[..len]`: in increasing order (`x ← H_{c−1}…H_0 x`,
/// i.e. the row `x` times `H_0…H_{c−1}`) or, with `reverse`, in decreasing order.
#[inline]
pub fn apply_reflectors(
    hv: &[f64],
    stride: usize,
    hbeta: &[f64],
    count: usize,
    len: usize,
    x: &mut [f64],
    reverse: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features `avx2_fma::reflectors` is compiled for.
        return unsafe { avx2_fma::reflectors(hv, stride, hbeta, count, len, x, reverse) };
    }
    let mut one = |j: usize| {
        let beta = hbeta[j];
        if beta != 0.0 {
            let v = &hv[j * stride + j..j * stride + len];
            let r = &mut x[j..len];
            let s = beta * dot_portable(r, v);
            axpy_portable(-s, v, r);
        }
    };
    if reverse {
        (0..count).rev().for_each(&mut one);
    } else {
        (0..count).for_each(&mut one);
    }
}

/// The four reflectors `j0..j0 + 4` stored as for [`apply_reflectors`] (reflector j at
/// `hv[j*stride + j ..]`, acting on entries `j..len`) applied to each of the rows
/// `x[q*xstride ..][..len]`, `q < rows`: in increasing order (the row times
/// `H_{j0}…H_{j0+3}`) or, with `reverse`, in decreasing order. Needs `j0 + 4 ≤ len` and the
/// layout's unused triangle zero (entries `j0..j` of reflector `j`'s row, as every factorisation
/// leaves them). With AVX2 + FMA the four are applied together (a blocked Householder update:
/// the dots of all four in one pass, the coupling through their Gram matrix, one update pass).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn apply_reflector_block4(
    hv: &[f64],
    stride: usize,
    hbeta: &[f64],
    j0: usize,
    len: usize,
    x: &mut [f64],
    xstride: usize,
    rows: usize,
    reverse: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        let wide = std::arch::is_x86_feature_detected!("avx512f");
        // SAFETY: the CPU supports the features `avx2_fma::reflector_block4` is compiled for
        // (and AVX-512F where `wide`).
        return unsafe {
            avx2_fma::reflector_block4(hv, stride, hbeta, j0, len, x, xstride, rows, reverse, wide)
        };
    }
    let off = j0 * stride + j0;
    for q in 0..rows {
        apply_reflectors(
            &hv[off..],
            stride,
            &hbeta[j0..],
            4,
            len - j0,
            &mut x[q * xstride + j0..q * xstride + len],
            reverse,
        );
    }
}

/// Forms the reflectors of rows `j0..j0 + k` of the row-major `t` (row stride `stride`, row j
/// from column j to `len`), each applied to the panel's later rows (an unpivoted LQ panel):
/// reflector j into `hv[j*stride + j ..]` and `hbeta[j]` (as [`make_householder`]), row j of
/// `t` becoming `[α, 0, …]`. Stops at the first row whose `α² ≤ factor · thr[j]` (NaN
/// included), leaving that row and `hbeta[j]` untouched, and returns it.
#[allow(clippy::too_many_arguments)]
pub fn householder_panel(
    t: &mut [f64],
    hv: &mut [f64],
    stride: usize,
    hbeta: &mut [f64],
    j0: usize,
    k: usize,
    len: usize,
    thr: &[f64],
    factor: f64,
) -> Option<usize> {
    if k == 0 {
        return None;
    }
    let last = j0 + k - 1;
    assert!(last < len && last * stride + len <= t.len().min(hv.len()));
    assert!(hbeta.len() > last && thr.len() > last);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    {
        // SAFETY: the CPU has AVX-512F; rows j0..=last of t and hv hold their entries up to
        // `len` (asserts).
        return unsafe {
            avx512::householder_panel(
                t.as_mut_ptr(),
                hv.as_mut_ptr(),
                stride,
                hbeta,
                j0,
                k,
                len,
                thr,
                factor,
            )
        };
    }
    householder_panel_portable(t, hv, stride, hbeta, j0, k, len, thr, factor)
}

/// [`householder_panel`] without SIMD kernels (one reflector at a time).
#[allow(clippy::too_many_arguments)]
fn householder_panel_portable(
    t: &mut [f64],
    hv: &mut [f64],
    stride: usize,
    hbeta: &mut [f64],
    j0: usize,
    k: usize,
    len: usize,
    thr: &[f64],
    factor: f64,
) -> Option<usize> {
    for j in j0..j0 + k {
        let v = &mut hv[j * stride + j..j * stride + len];
        v.copy_from_slice(&t[j * stride + j..j * stride + len]);
        let (beta, alpha) = make_householder(v);
        let clear = alpha * alpha > factor * thr[j];
        if !clear {
            return Some(j);
        }
        hbeta[j] = beta;
        t[j * stride + j] = alpha;
        t[j * stride + j + 1..j * stride + len].fill(0.0);
        let v = &hv[j * stride + j..j * stride + len];
        for s in j + 1..j0 + k {
            apply_householder(v, beta, &mut t[s * stride + j..s * stride + len]);
        }
    }
    None
}

/// The reflectors `j0..j0 + k` (`k ≤ 4`, stored as for [`apply_reflectors`] with the zero
/// triangle) applied from the left to rows `j0..len` of the row-major block `z` (row stride
/// `zstride`, columns `0..cols`): `Z ← H_{j0}…H_{j0+k−1} Z` (the highest acting first), or with
/// `forward` `Z ← H_{j0+k−1}…H_{j0} Z` (the transposed rows times `H_{j0}…`). One pass forms
/// `Vᵀ Z` in register accumulators over up to 32 columns, a second one `Z − V S` ([`avx512`]'s
/// `left_quad`). Returns `false`, leaving `z` untouched, where the CPU lacks AVX-512F.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn apply_reflector_block4_left(
    hv: &[f64],
    stride: usize,
    hbeta: &[f64],
    j0: usize,
    k: usize,
    len: usize,
    z: &mut [f64],
    zstride: usize,
    cols: usize,
    forward: bool,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    {
        if k == 0 || cols == 0 {
            return true;
        }
        assert!(k <= 4 && j0 + k <= len && hbeta.len() >= j0 + k);
        assert!((j0 + k - 1) * stride + len <= hv.len());
        assert!((len - 1) * zstride + cols <= z.len() && zstride >= cols);
        for t in 1..k {
            let tri = &hv[(j0 + t) * stride + j0..(j0 + t) * stride + j0 + t];
            assert!(
                tri.iter().all(|&e| e == 0.0),
                "reflector {} triangle",
                j0 + t
            );
        }
        // The padding repeats reflector j0 with β = 0.
        let vs: [&[f64]; 4] = std::array::from_fn(|t| {
            let j = if t < k { j0 + t } else { j0 };
            &hv[j * stride + j0..j * stride + len]
        });
        let beta: [f64; 4] = std::array::from_fn(|t| if t < k { hbeta[j0 + t] } else { 0.0 });
        let gd = |a: usize, c: usize| if c < k { dot(vs[a], vs[c]) } else { 0.0 };
        let g = [gd(0, 1), gd(0, 2), gd(0, 3), gd(1, 2), gd(1, 3), gd(2, 3)];
        let v = vs.map(|q| q.as_ptr());
        // SAFETY: the CPU has AVX-512F; v[t] holds len − j0 entries, z rows j0..len hold
        // `cols` entries (asserts).
        unsafe {
            avx512::left_quad(
                v,
                beta,
                g,
                z.as_mut_ptr().add(j0 * zstride),
                zstride,
                len - j0,
                cols,
                forward,
            )
        };
        return true;
    }
    let _ = (hv, stride, hbeta, j0, k, len, z, zstride, cols, forward);
    false
}

/// Forms `Z = H₀…H_{r−1}[:, r..len]` (the null-space basis of an LQ with reflectors stored as
/// for [`apply_reflectors`], zero triangle included) into rows `0..len`, columns
/// `0..len − r` of the row-major `z` (row stride `zstride`), by blocks of four reflectors
/// applied from the left ([`apply_reflector_block4_left`]). Returns `false`, leaving `z`
/// untouched, where the CPU lacks AVX-512F (the caller forms `Z` otherwise).
#[inline]
pub fn form_null_basis(
    hv: &[f64],
    stride: usize,
    hbeta: &[f64],
    r: usize,
    len: usize,
    z: &mut [f64],
    zstride: usize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    {
        let cols = len - r;
        assert!(cols == 0 || ((len - 1) * zstride + cols <= z.len() && zstride >= cols));
        for q in 0..len {
            z[q * zstride..q * zstride + cols].fill(0.0);
        }
        for i in 0..cols {
            z[(r + i) * zstride + i] = 1.0;
        }
        // Blocks [4b, 4b + 4) from the top one down (the highest reflector acts first); the
        // top block may hold fewer than four.
        for b in (0..r.div_ceil(4)).rev() {
            let j0 = 4 * b;
            let k = (r - j0).min(4);
            apply_reflector_block4_left(hv, stride, hbeta, j0, k, len, z, zstride, cols, false);
        }
        return true;
    }
    let _ = (hv, stride, hbeta, r, len, z, zstride);
    false
}

/// [`apply_reflectors`] on each of the rows `x[q*xstride ..][..len]`, `q < rows` (four rows at
/// a time where AVX2 + FMA is available).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn apply_reflectors_rows(
    hv: &[f64],
    stride: usize,
    hbeta: &[f64],
    count: usize,
    len: usize,
    x: &mut [f64],
    xstride: usize,
    rows: usize,
    reverse: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        if count >= 4 && rows >= 2 {
            // Blocks of four reflectors, the remainder (fewer than four) in pairs.
            let rest = count % 4;
            let tail = |x: &mut [f64], j0: usize, c: usize| {
                let off = j0 * stride + j0;
                // SAFETY: as below.
                unsafe {
                    avx2_fma::reflectors_rows(
                        &hv[off..],
                        stride,
                        &hbeta[j0..],
                        c,
                        len - j0,
                        &mut x[j0..],
                        xstride,
                        rows,
                        reverse,
                    )
                };
            };
            if reverse {
                for b in (0..count / 4).rev() {
                    apply_reflector_block4(
                        hv,
                        stride,
                        hbeta,
                        rest + 4 * b,
                        len,
                        x,
                        xstride,
                        rows,
                        true,
                    );
                }
                if rest > 0 {
                    tail(x, 0, rest);
                }
            } else {
                if rest > 0 {
                    tail(x, 0, rest);
                }
                for b in 0..count / 4 {
                    apply_reflector_block4(
                        hv,
                        stride,
                        hbeta,
                        rest + 4 * b,
                        len,
                        x,
                        xstride,
                        rows,
                        false,
                    );
                }
            }
            return;
        }
        // SAFETY: the CPU supports the features `avx2_fma::reflectors_rows` is compiled for.
        return unsafe {
            avx2_fma::reflectors_rows(hv, stride, hbeta, count, len, x, xstride, rows, reverse)
        };
    }
    for q in 0..rows {
        apply_reflectors(
            hv,
            stride,
            hbeta,
            count,
            len,
            &mut x[q * xstride..q * xstride + len],
            reverse,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn register_blocked_combination_matches_the_sum() {
        let val = |i: usize| ((i * 53 % 97) as f64 - 48.0) / 13.0;
        for (rows, f, stride) in [
            (5, 37, 40),
            (48, 7, 48),
            (3, 16, 16),
            (4, 1, 9),
            (6, 21, 21),
        ] {
            let z: Vec<f64> = (0..(rows - 1) * stride + f).map(val).collect();
            let c: Vec<f64> = (0..rows)
                .map(|q| if q % 3 == 1 { 0.0 } else { val(q + 7) })
                .collect();
            let mut out: Vec<f64> = (0..f + 2).map(|i| val(i + 3)).collect();
            let mut expect = out.clone();
            for (q, &cq) in c.iter().enumerate() {
                for j in 0..f {
                    expect[j] += cq * z[q * stride + j];
                }
            }
            add_combination(&c, &z, stride, f, &mut out);
            for (a, b) in out.iter().zip(&expect) {
                assert!((a - b).abs() < 1e-12, "{rows}x{f}: {a} vs {b}");
            }
        }
    }

    /// [`apply_reflector_block4`] through a given path: 0 the dispatch, 1 the AVX2 kernel,
    /// 2 the AVX-512 kernel (each where the CPU has it; else the dispatch again).
    #[allow(clippy::too_many_arguments)]
    fn block4_path(
        path: usize,
        hv: &[f64],
        stride: usize,
        hbeta: &[f64],
        j0: usize,
        len: usize,
        x: &mut [f64],
        xs: usize,
        rows: usize,
        reverse: bool,
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma");
            let wide = std::arch::is_x86_feature_detected!("avx512f");
            if avx2 && (path == 1 || (path == 2 && wide)) {
                // SAFETY: the CPU has AVX2 + FMA, and AVX-512F for path 2.
                unsafe {
                    avx2_fma::reflector_block4(
                        hv,
                        stride,
                        hbeta,
                        j0,
                        len,
                        x,
                        xs,
                        rows,
                        reverse,
                        path == 2,
                    )
                };
                return;
            }
        }
        let _ = path;
        apply_reflector_block4(hv, stride, hbeta, j0, len, x, xs, rows, reverse);
    }

    #[test]
    fn null_basis_matches_reflectors_on_unit_vectors() {
        // r = 0..=13 reflectors (full blocks and a top block of one to three) on 1..=40
        // entries, columns r.. of H₀…H_{r−1} against the reflectors applied to unit vectors
        // one at a time; zero factors inside.
        let val = |i: usize| ((i * 41 % 103) as f64 - 51.0) / 13.0;
        let mut ran = false;
        for len in 1..=40 {
            for r in 0..=len.min(13) {
                let stride = len + 3;
                let mut hv = vec![0.0; r.max(1) * stride];
                let mut hbeta = vec![0.0; r];
                for j in 0..r {
                    let v = &mut hv[j * stride + j..j * stride + len];
                    for (i, vi) in v.iter_mut().enumerate() {
                        *vi = val(j * 17 + i + len);
                    }
                    hbeta[j] = if (j + len) % 7 == 3 {
                        0.0
                    } else {
                        make_householder(v).0
                    };
                }
                let cols = len - r;
                let zs = cols + 2;
                let mut z = vec![7.0; len * zs];
                if !form_null_basis(&hv, stride, &hbeta, r, len, &mut z, zs) {
                    continue;
                }
                ran = true;
                for i in 0..cols {
                    let mut e = vec![0.0; len];
                    e[r + i] = 1.0;
                    for j in (0..r).rev() {
                        apply_householder(
                            &hv[j * stride + j..j * stride + len],
                            hbeta[j],
                            &mut e[j..],
                        );
                    }
                    for q in 0..len {
                        let got = z[q * zs + i];
                        assert!(
                            (got - e[q]).abs() < 1e-12,
                            "len {len} r {r} col {i} row {q}: {got} vs {}",
                            e[q]
                        );
                    }
                }
                for q in 0..len {
                    assert!(z[q * zs + cols..(q + 1) * zs].iter().all(|&x| x == 7.0));
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        assert_eq!(ran, std::arch::is_x86_feature_detected!("avx512f"));
    }

    #[test]
    fn four_reflector_blocks_match_one_at_a_time() {
        // Blocks at offsets 0..3 of rows of 4..=23 entries (every tail length of four and of
        // eight lanes), 1..=5 rows (groups of four, pairs, a single row), both orders, a zero
        // factor inside the block, the AVX2 and AVX-512 kernels; against `apply_householder`
        // one reflector at a time.
        let val = |i: usize| ((i * 43 % 97) as f64 - 48.0) / 11.0;
        for len in 4..=23 {
            for j0 in 0..=(len - 4).min(3) {
                let stride = len + 1;
                let mut hv = vec![0.0; (j0 + 4) * stride];
                let mut hbeta = vec![0.0; j0 + 4];
                for j in 0..j0 + 4 {
                    let v = &mut hv[j * stride + j..j * stride + len];
                    for (i, vi) in v.iter_mut().enumerate() {
                        *vi = val(j * 29 + i + len);
                    }
                    hbeta[j] = make_householder(v).0;
                }
                if len % 3 == 0 {
                    hbeta[j0 + 2] = 0.0;
                }
                for rows in 1..=5 {
                    let xs = len + 2;
                    let x0: Vec<f64> = (0..rows * xs).map(|i| val(i + 3 * len)).collect();
                    for (reverse, path) in [false, true]
                        .into_iter()
                        .flat_map(|r| (0..3).map(move |p| (r, p)))
                    {
                        let mut x = x0.clone();
                        block4_path(
                            path, &hv, stride, &hbeta, j0, len, &mut x, xs, rows, reverse,
                        );
                        for q in 0..rows {
                            let mut y = x0[q * xs..q * xs + len].to_vec();
                            let order: Vec<usize> = if reverse {
                                (j0..j0 + 4).rev().collect()
                            } else {
                                (j0..j0 + 4).collect()
                            };
                            for j in order {
                                let v = &hv[j * stride + j..j * stride + len];
                                apply_householder(v, hbeta[j], &mut y[j..]);
                            }
                            for (c, (a, b)) in x[q * xs..q * xs + len].iter().zip(&y).enumerate() {
                                assert!(
                                    (a - b).abs() < 1e-12,
                                    "len {len} j0 {j0} rows {rows} row {q} col {c}: {a} vs {b}"
                                );
                            }
                            assert_eq!(
                                x[q * xs + len..(q + 1) * xs],
                                x0[q * xs + len..(q + 1) * xs]
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn row_blocked_reflectors_match_one_row_at_a_time() {
        // 7 rows (a block of four and three single rows), 3 reflectors on 11 entries.
        let (len, count, rows, xs) = (11, 3, 7, 13);
        let val = |i: usize| ((i * 37 % 101) as f64 - 50.0) / 17.0;
        let mut hv = vec![0.0; count * len];
        let mut hbeta = vec![0.0; count];
        for j in 0..count {
            let v = &mut hv[j * len + j..(j + 1) * len];
            for (i, vi) in v.iter_mut().enumerate() {
                *vi = val(j * 31 + i);
            }
            hbeta[j] = make_householder(v).0;
        }
        let x0: Vec<f64> = (0..rows * xs).map(|i| val(i + 5)).collect();
        for reverse in [false, true] {
            let mut x = x0.clone();
            apply_reflectors_rows(&hv, len, &hbeta, count, len, &mut x, xs, rows, reverse);
            for q in 0..rows {
                let mut y = x0[q * xs..q * xs + len].to_vec();
                apply_reflectors(&hv, len, &hbeta, count, len, &mut y, reverse);
                for (a, b) in x[q * xs..q * xs + len].iter().zip(&y) {
                    assert!((a - b).abs() < 1e-13, "row {q}: {a} vs {b}");
                }
                assert_eq!(
                    x[q * xs + len..(q + 1) * xs],
                    x0[q * xs + len..(q + 1) * xs]
                );
            }
            // One reflector on many rows, with the new first entries.
            let mut z = x0.clone();
            let mut first = vec![0.0; rows];
            reflect_rows(&hv[..len], hbeta[0], &mut z, xs, rows, &mut first);
            for q in 0..rows {
                let mut y = x0[q * xs..q * xs + len].to_vec();
                apply_householder(&hv[..len], hbeta[0], &mut y);
                assert!((z[q * xs] - y[0]).abs() < 1e-13 && first[q] == z[q * xs]);
                assert!((z[q * xs + len - 1] - y[len - 1]).abs() < 1e-13);
            }
        }
    }

    /// Each of the four output rows (stride `ostride`) holds `want(r, j)` for `j < f` within
    /// 1e-12, and the entries between the rows keep the fill value 7.
    fn assert_four_rows(
        out: &[f64],
        ostride: usize,
        f: usize,
        want: impl Fn(usize, usize) -> f64,
        what: &str,
    ) {
        for r in 0..4 {
            for j in 0..f {
                let w = want(r, j);
                assert!((out[r * ostride + j] - w).abs() < 1e-12, "{what}");
            }
            for j in f..ostride.min(out.len() - r * ostride) {
                assert_eq!(out[r * ostride + j], 7.0, "{what}: between rows");
            }
        }
    }

    #[test]
    fn four_row_combinations_match_the_sum_for_every_width() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
        for len in [0usize, 1, 5, 13, 60] {
            for f in 1..=70 {
                let stride = f + 3;
                let z: Vec<f64> = (0..len.max(1) * stride)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let c: Vec<Vec<f64>> = (0..4)
                    .map(|_| (0..len).map(|_| rng.random_range(-1.0..1.0)).collect())
                    .collect();
                let ostride = f + 2;
                let mut out = vec![7.0; 4 * ostride];
                combination4(
                    [&c[0], &c[1], &c[2], &c[3]],
                    &z,
                    stride,
                    f,
                    &mut out,
                    ostride,
                );
                let want = |r: usize, j: usize| (0..len).map(|q| c[r][q] * z[q * stride + j]).sum();
                assert_four_rows(&out, ostride, f, want, &format!("len {len} f {f}"));
            }
        }
    }

    #[test]
    fn indexed_combinations_match_the_sum_for_every_width() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(47);
        for len in [0usize, 1, 5, 13, 36] {
            for f in 1..=70 {
                let (stride, n) = (f + 3, 61);
                let z: Vec<f64> = (0..len.max(1) * stride)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let a: Vec<Vec<f64>> = (0..4)
                    .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
                    .collect();
                // Distinct indices in a scrambled order.
                let idx: Vec<usize> = (0..len).map(|q| (q * 17 + 5) % n).collect();
                let ostride = f + 2;
                let mut out = vec![7.0; 4 * ostride];
                let c = [&a[0][..], &a[1][..], &a[2][..], &a[3][..]];
                // The portable path first, the dispatched one (AVX-512 here) over it.
                let mut portable = vec![7.0; 4 * ostride];
                PORTABLE.with(|p| p.set(true));
                combination4_indexed(c, &idx, &z, stride, f, &mut portable, ostride);
                PORTABLE.with(|p| p.set(false));
                combination4_indexed(c, &idx, &z, stride, f, &mut out, ostride);
                for (x, y) in out.iter().zip(&portable) {
                    assert!((x - y).abs() < 1e-12, "len {len} f {f}: portable");
                }
                // Gathered coefficients added, the first f (or fewer) of idx cycled.
                let gi: Vec<usize> = (0..f.min(len.max(1))).map(|j| (j * 29 + 3) % n).collect();
                let before = out.clone();
                let mut portable = out.clone();
                PORTABLE.with(|p| p.set(true));
                add_gathered4(c, &gi, &mut portable, ostride);
                PORTABLE.with(|p| p.set(false));
                add_gathered4(c, &gi, &mut out, ostride);
                assert_eq!(out, portable, "gather len {} f {f}: portable", gi.len());
                for r in 0..4 {
                    for (j, &i) in gi.iter().enumerate() {
                        let want = before[r * ostride + j] + a[r][i];
                        assert_eq!(out[r * ostride + j], want, "gather len {} f {f}", gi.len());
                        out[r * ostride + j] = before[r * ostride + j];
                    }
                }
                let want =
                    |r: usize, j: usize| (0..len).map(|q| a[r][idx[q]] * z[q * stride + j]).sum();
                assert_four_rows(&out, ostride, f, want, &format!("len {len} f {f}"));
            }
        }
    }

    #[test]
    fn four_column_combinations_match_the_sum_for_every_width() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
        for len in [0usize, 1, 5, 13, 60] {
            for f in 1..=70 {
                let (stride, astride) = (f + 3, 9);
                let z: Vec<f64> = (0..len.max(1) * stride)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let a: Vec<f64> = (0..len.max(1) * astride)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let ostride = f + 2;
                let want = |r: usize, j: usize| {
                    (0..len)
                        .map(|q| a[q * astride + 2 + r] * z[q * stride + j])
                        .sum()
                };
                // Columns 2..6 of the rows of `a` as the coefficients, by the portable path and
                // by the dispatched one (AVX-512 where the CPU has it).
                for portable in [true, false] {
                    let mut out = vec![7.0; 4 * ostride];
                    PORTABLE.with(|p| p.set(portable));
                    combination4_columns(&a[2..], astride, len, &z, stride, f, &mut out, ostride);
                    PORTABLE.with(|p| p.set(false));
                    let what = format!("len {len} f {f} portable {portable}");
                    assert_four_rows(&out, ostride, f, want, &what);
                }
            }
        }
    }

    #[test]
    fn combination_blocks_match_the_sum_for_every_width() {
        // Every width 1..=70 (full and masked blocks of 1..8 vectors, two of 32), odd and even
        // numbers of rows (the two chains of narrow blocks), more than one batch of 64.
        let val = |i: usize| ((i * 61 % 103) as f64 - 51.0) / 11.0;
        for rows in [1, 2, 5, 48, 67, 130] {
            for f in 1..=70 {
                let stride = f + 3;
                let z: Vec<f64> = (0..(rows - 1) * stride + f).map(val).collect();
                let c: Vec<f64> = (0..rows)
                    .map(|q| if q % 5 == 2 { 0.0 } else { val(q + 11) })
                    .collect();
                let mut out: Vec<f64> = (0..f + 1).map(|i| val(i + 2)).collect();
                let mut expect = out.clone();
                for (q, &cq) in c.iter().enumerate() {
                    for j in 0..f {
                        expect[j] += cq * z[q * stride + j];
                    }
                }
                add_combination(&c, &z, stride, f, &mut out);
                for (j, (a, b)) in out.iter().zip(&expect).enumerate() {
                    assert!((a - b).abs() < 1e-11, "{rows}x{f} entry {j}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn paired_reflectors_match_one_at_a_time() {
        // Sequences of 0..8 reflectors (pairs, an odd one out, zero factors breaking pairs)
        // on one row, both orders, against `apply_householder` one reflector at a time.
        let val = |i: usize| ((i * 43 % 89) as f64 - 44.0) / 9.0;
        for len in [2, 3, 9, 13, 24, 61] {
            for count in 0..=len.min(8) {
                let stride = len + 2;
                let mut hv = vec![0.0; count.max(1) * stride];
                let mut hbeta = vec![0.0; count];
                for j in 0..count {
                    let v = &mut hv[j * stride + j..j * stride + len];
                    for (i, vi) in v.iter_mut().enumerate() {
                        *vi = val(j * 17 + i + len);
                    }
                    // Every fourth reflector is the identity (β = 0).
                    hbeta[j] = if j % 4 == 3 {
                        0.0
                    } else {
                        make_householder(v).0
                    };
                }
                let x0: Vec<f64> = (0..len + 1).map(|i| val(i + 3 * len)).collect();
                for reverse in [false, true] {
                    let mut x = x0.clone();
                    apply_reflectors(&hv, stride, &hbeta, count, len, &mut x, reverse);
                    let mut y = x0.clone();
                    for t in 0..count {
                        let j = if reverse { count - 1 - t } else { t };
                        let v = &hv[j * stride + j..j * stride + len];
                        apply_householder(v, hbeta[j], &mut y[j..len]);
                    }
                    for (i, (a, b)) in x.iter().zip(&y).enumerate() {
                        assert!(
                            (a - b).abs() < 1e-12,
                            "len {len} count {count} reverse {reverse} entry {i}: {a} vs {b}"
                        );
                    }
                    // Five rows (four at once, then one) scaled differently.
                    let xs = len + 1;
                    let rows0: Vec<f64> = (0..5 * xs)
                        .map(|i| x0[i % xs] * (1.0 + (i / xs) as f64))
                        .collect();
                    let mut rows = rows0.clone();
                    apply_reflectors_rows(
                        &hv, stride, &hbeta, count, len, &mut rows, xs, 5, reverse,
                    );
                    for (i, (a, b)) in rows.iter().zip(&rows0).enumerate() {
                        let scale = 1.0 + (i / xs) as f64;
                        let expect = if i % xs < len { y[i % xs] * scale } else { *b };
                        assert!(
                            (a - expect).abs() < 1e-12 * scale,
                            "rows: len {len} count {count} reverse {reverse} entry {i}: {a} vs {expect}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn left_blocks_match_one_reflector_at_a_time() {
        let val = |i: usize| ((i * 37 % 83) as f64 - 41.0) / 9.0;
        // Blocks of one to four reflectors from the left, both orders, on 1..=40 columns
        // (one and two chunks of 32, every masked tail), against one reflector at a time.
        let mut z = vec![0.0; 4];
        if !apply_reflector_block4_left(&[1.0], 1, &[0.0], 0, 1, 1, &mut z, 1, 1, false) {
            return;
        }
        for len in [4, 7, 12, 29] {
            for j0 in [0, 2] {
                for k in 1..=4 {
                    if j0 + k > len {
                        continue;
                    }
                    let stride = len + 2;
                    let mut hv = vec![0.0; (j0 + k) * stride];
                    let mut hbeta = vec![0.0; j0 + k];
                    for j in 0..j0 + k {
                        let v = &mut hv[j * stride + j..j * stride + len];
                        for (i, vi) in v.iter_mut().enumerate() {
                            *vi = val(j * 19 + i + 3 * len);
                        }
                        hbeta[j] = make_householder(v).0;
                    }
                    for cols in [1, 5, 8, 17, 32, 40] {
                        let zs = cols + 1;
                        let z0: Vec<f64> = (0..len * zs).map(|i| val(i + 7)).collect();
                        for forward in [false, true] {
                            let mut z = z0.clone();
                            assert!(apply_reflector_block4_left(
                                &hv, stride, &hbeta, j0, k, len, &mut z, zs, cols, forward,
                            ));
                            for c in 0..zs {
                                let mut col: Vec<f64> = (0..len).map(|q| z0[q * zs + c]).collect();
                                if c < cols {
                                    let order: Vec<usize> = if forward {
                                        (j0..j0 + k).collect()
                                    } else {
                                        (j0..j0 + k).rev().collect()
                                    };
                                    for j in order {
                                        let v = &hv[j * stride + j..j * stride + len];
                                        apply_householder(v, hbeta[j], &mut col[j..]);
                                    }
                                }
                                for q in 0..len {
                                    let got = z[q * zs + c];
                                    assert!(
                                        (got - col[q]).abs() < 1e-12,
                                        "len {len} j0 {j0} k {k} cols {cols} fwd {forward}: ({q}, {c}) {got} vs {}",
                                        col[q]
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn householder_panels_match_one_reflector_at_a_time() {
        // Panels of one to four rows on 1..=30 entries (every tail of eight lanes), a zero
        // remainder (β = 0) and a row stopping the panel, the dispatched and the portable
        // kernel; against `make_householder` and `apply_householder` one row at a time.
        let val = |i: usize| ((i * 29 % 71) as f64 - 35.0) / 6.0;
        for len in 1..=30usize {
            for j0 in [0usize, 1] {
                for k in 1..=4usize.min(len.saturating_sub(j0)) {
                    let stride = len + 1;
                    let rows = j0 + k;
                    let mut t: Vec<f64> = (0..rows * stride).map(|i| val(i + len)).collect();
                    if len % 5 == 0 {
                        // Row j0 with nothing beyond its first entry.
                        t[j0 * stride + j0 + 1..j0 * stride + len].fill(0.0);
                    }
                    let stop_at = (len % 7 == 3 && k > 1).then_some(j0 + 1);
                    let thr: Vec<f64> = (0..rows)
                        .map(|j| {
                            if Some(j) == stop_at {
                                f64::INFINITY
                            } else {
                                1e-30
                            }
                        })
                        .collect();
                    for portable in [false, true] {
                        let (mut ta, mut ha, mut ba) =
                            (t.clone(), vec![0.0; rows * stride], vec![9.0; rows]);
                        let panel = if portable {
                            householder_panel_portable
                        } else {
                            householder_panel
                        };
                        let got = panel(&mut ta, &mut ha, stride, &mut ba, j0, k, len, &thr, 1e6);
                        let (mut tb, mut hb, mut bb) =
                            (t.clone(), vec![0.0; rows * stride], vec![9.0; rows]);
                        let mut want = None;
                        for j in j0..j0 + k {
                            let v = &mut hb[j * stride + j..j * stride + len];
                            v.copy_from_slice(&tb[j * stride + j..j * stride + len]);
                            let (beta, alpha) = make_householder(v);
                            let clear = alpha * alpha > 1e6 * thr[j];
                            if !clear {
                                want = Some(j);
                                break;
                            }
                            bb[j] = beta;
                            tb[j * stride + j] = alpha;
                            tb[j * stride + j + 1..j * stride + len].fill(0.0);
                            let v = hb[j * stride + j..j * stride + len].to_vec();
                            for s in j + 1..j0 + k {
                                apply_householder(
                                    &v,
                                    beta,
                                    &mut tb[s * stride + j..s * stride + len],
                                );
                            }
                        }
                        assert_eq!(got, want, "len {len} j0 {j0} k {k}");
                        let done = want.unwrap_or(j0 + k);
                        for (a, b) in ta.iter().zip(&tb) {
                            assert!(
                                (a - b).abs() < 1e-12,
                                "len {len} j0 {j0} k {k}: t {a} vs {b}"
                            );
                        }
                        for j in j0..done {
                            assert!((ba[j] - bb[j]).abs() < 1e-12);
                            for c in j..len {
                                let (a, b) = (ha[j * stride + c], hb[j * stride + c]);
                                assert!((a - b).abs() < 1e-12, "len {len} k {k}: v {a} vs {b}");
                            }
                        }
                        assert!(ba[done..].iter().all(|&b| b == 9.0));
                    }
                }
            }
        }
    }

    #[test]
    fn row_copies_and_shifts_match_the_definitions() {
        let val = |i: usize| ((i * 31 % 89) as f64 - 44.0) / 7.0;
        for len in 0..=13 {
            for from in 0..=len {
                let (stride, rows) = (len + 2, 5);
                let z0: Vec<f64> = (0..rows * stride).map(val).collect();
                let mut z = z0.clone();
                shift_rows(&mut z, stride, rows, from, len);
                let mut c = vec![0.5; rows * stride];
                copy_rows(&z0, &mut c, stride, rows, len);
                for q in 0..rows {
                    for i in 0..stride {
                        let want = if i < len - from {
                            z0[q * stride + from + i]
                        } else {
                            z0[q * stride + i]
                        };
                        assert_eq!(
                            z[q * stride + i],
                            want,
                            "shift {len} {from} row {q} entry {i}"
                        );
                        let want = if i < len { z0[q * stride + i] } else { 0.5 };
                        assert_eq!(c[q * stride + i], want, "copy {len} row {q} entry {i}");
                    }
                }
            }
        }
    }

    #[test]
    fn four_row_products_and_shift_match_the_definitions() {
        let val = |i: usize| ((i * 29 % 71) as f64 - 35.0) / 7.0;
        for len in [0, 1, 3, 4, 7, 8, 9, 24, 61] {
            let stride = len + 1;
            for rows in [0, 1, 3, 4, 5, 9] {
                let z: Vec<f64> = (0..rows * stride).map(val).collect();
                let x: Vec<f64> = (0..len).map(|i| val(i + 5)).collect();
                let mut out: Vec<f64> = (0..rows).map(|q| val(q + 1)).collect();
                let expect: Vec<f64> = (0..rows)
                    .map(|q| out[q] + (0..len).map(|i| z[q * stride + i] * x[i]).sum::<f64>())
                    .collect();
                add_rows_times(&z, stride, rows, len, &x, &mut out);
                for (a, b) in out.iter().zip(&expect) {
                    assert!((a - b).abs() < 1e-12, "{rows}x{len}: {a} vs {b}");
                }
            }
            let x0: Vec<f64> = (0..len).map(val).collect();
            let y0: Vec<f64> = (0..len).map(|i| val(i + 40)).collect();
            let (c, s) = (0.6, -0.8);
            let (mut x, mut y) = (x0.clone(), y0.clone());
            rotate(&mut x, &mut y, c, s);
            for i in 0..len {
                assert!((x[i] - (c * x0[i] + s * y0[i])).abs() < 1e-13);
                assert!((y[i] - (c * y0[i] - s * x0[i])).abs() < 1e-13);
            }
            let mut x = x0.clone();
            shift_left(&mut x);
            if len > 0 {
                assert_eq!(x[..len - 1], x0[1..]);
                assert_eq!(x[len - 1], x0[len - 1]);
            }
        }
    }

    #[test]
    fn householder_maps_to_multiple_of_e1() {
        let x0 = [3.0, -1.0, 2.0, 0.5, 4.0];
        let mut v = x0;
        let (beta, alpha) = make_householder(&mut v);
        let mut r = x0;
        apply_householder(&v, beta, &mut r);
        assert!((r[0] - alpha).abs() < 1e-14);
        assert!((alpha.abs() - dot(&x0, &x0).sqrt()).abs() < 1e-14);
        for ri in &r[1..] {
            assert!(ri.abs() < 1e-14);
        }
        // Reflectors are involutions.
        apply_householder(&v, beta, &mut r);
        for (a, b) in r.iter().zip(&x0) {
            assert!((a - b).abs() < 1e-13);
        }
    }
}
