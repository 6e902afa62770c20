//! Small dense kernels on contiguous slices (row-major buffers): dot, axpy, Householder reflectors.
//!
//! Hand-written because every operation of the HCOD is a level-2 update of one contiguous row
//! segment; several accumulators let the compiler vectorise without `-ffast-math`, and an
//! AVX2 + FMA build of `dot` and `axpy` is selected at run time where the CPU has it.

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

    /// See [`super::add_combination`]. Register-blocked: each block of 16 (then 4, then a
    /// masked tail) output entries stays in registers while the rows of `z` stream past, so
    /// `out` is loaded and stored once per block instead of once per row; the non-zero
    /// coefficients are listed first (branch-free), in batches of 64.
    #[target_feature(enable = "avx2,fma")]
    pub fn combination(c: &[f64], z: &[f64], stride: usize, f: usize, out: &mut [f64]) {
        use std::arch::x86_64::*;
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
            // SAFETY: every load of z reads a row q < rows at columns j..j+16 (or the masked
            // lanes below f) within (rows − 1)·stride + f ≤ z.len(); out is accessed below f
            // (assert); every q in idx is < rows.
            unsafe {
                while j + 16 <= f {
                    let mut a = [0, 4, 8, 12].map(|o| _mm256_loadu_pd(op.add(j + o)));
                    for &q in idx {
                        let cv = _mm256_set1_pd(*c.get_unchecked(q));
                        let zr = zp.add(q * stride + j);
                        for (k, ak) in a.iter_mut().enumerate() {
                            *ak = _mm256_fmadd_pd(cv, _mm256_loadu_pd(zr.add(4 * k)), *ak);
                        }
                    }
                    for (k, ak) in a.iter().enumerate() {
                        _mm256_storeu_pd(op.add(j + 4 * k), *ak);
                    }
                    j += 16;
                }
                while j + 4 <= f {
                    let mut a = _mm256_loadu_pd(op.add(j));
                    for &q in idx {
                        let cv = _mm256_set1_pd(*c.get_unchecked(q));
                        a = _mm256_fmadd_pd(cv, _mm256_loadu_pd(zp.add(q * stride + j)), a);
                    }
                    _mm256_storeu_pd(op.add(j), a);
                    j += 4;
                }
                if j < f {
                    let left = (f - j) as i64;
                    let mask = _mm256_setr_epi64x(
                        -1,
                        if left > 1 { -1 } else { 0 },
                        if left > 2 { -1 } else { 0 },
                        0,
                    );
                    let mut a = _mm256_maskload_pd(op.add(j), mask);
                    for &q in idx {
                        let cv = _mm256_set1_pd(*c.get_unchecked(q));
                        let zr = _mm256_maskload_pd(zp.add(q * stride + j), mask);
                        a = _mm256_fmadd_pd(cv, zr, a);
                    }
                    _mm256_maskstore_pd(op.add(j), mask, a);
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
        for t in 0..count {
            let j = if reverse { count - 1 - t } else { t };
            let beta = hbeta[j];
            if beta != 0.0 {
                let v = &hv[j * stride + j..j * stride + len];
                let r = &mut x[j..len];
                let s = beta * dot(r, v);
                axpy(-s, v, r);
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
            for t in 0..count {
                let j = if reverse { count - 1 - t } else { t };
                let beta = hbeta[j];
                if beta != 0.0 {
                    let base = x.as_mut_ptr();
                    // SAFETY: rows q..q+4 at offset j hold len − j entries within `x` and are
                    // disjoint (xstride ≥ len); `v` holds len − j entries within `hv` (asserts).
                    unsafe {
                        let p = [0, 1, 2, 3].map(|k| base.add((q + k) * xstride + j));
                        reflect4(hv.as_ptr().add(j * stride + j), len - j, beta, p);
                    }
                }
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
