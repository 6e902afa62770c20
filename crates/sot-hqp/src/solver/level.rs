//! One priority level: a reusable buffer of equality, inequality and bound rows.

use super::HqpError;

/// What a row of a [`Level`] constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowKind {
    /// `a·x = b` (also an inequality pushed with `lower == upper`).
    Equality,
    /// `lower ≤ a·x ≤ upper`, one side possibly infinite.
    Inequality,
    /// `lower ≤ x[var] ≤ upper`.
    Bound(usize),
}

/// The rows of one priority level. Buffers are sized once by [`Level::with_capacity`]; pushing
/// within capacity and [`Level::clear`] never allocate.
#[derive(Debug, Clone)]
pub struct Level {
    n_vars: usize,
    capacity: usize,
    rows: usize,
    a: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    norm: Vec<f64>,
    /// `[first, end)` of each row's non-zero coefficients (products skip the zeros outside).
    span: Vec<(usize, usize)>,
    kind: Vec<RowKind>,
    /// Taken from [`NEXT_REVISION`] at creation and at every change: two levels with the same
    /// revision hold the same rows (one is a clone of the other, or it is the same level).
    revision: u64,
}

/// Source of [`Level`] revisions, unique within the process.
static NEXT_REVISION: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

fn next_revision() -> u64 {
    NEXT_REVISION.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl Level {
    /// An empty level over `n_vars` variables that can hold `max_rows` rows.
    pub fn with_capacity(n_vars: usize, max_rows: usize) -> Self {
        Self {
            n_vars,
            capacity: max_rows,
            rows: 0,
            a: vec![0.0; n_vars * max_rows],
            lower: vec![0.0; max_rows],
            upper: vec![0.0; max_rows],
            norm: vec![0.0; max_rows],
            span: vec![(0, 0); max_rows],
            kind: vec![RowKind::Equality; max_rows],
            revision: next_revision(),
        }
    }

    /// Removes every row, keeping the capacity.
    pub fn clear(&mut self) {
        self.rows = 0;
        self.revision = next_revision();
    }

    fn check_push(&self, a: &[f64]) -> Result<(), HqpError> {
        if a.len() != self.n_vars {
            return Err(HqpError::RowLength {
                expected: self.n_vars,
                got: a.len(),
            });
        }
        if self.rows == self.capacity {
            return Err(HqpError::LevelFull {
                capacity: self.capacity,
            });
        }
        if let Some(&value) = a.iter().find(|v| !v.is_finite()) {
            return Err(HqpError::NonFinite {
                what: "row coefficient",
                value,
            });
        }
        Ok(())
    }

    fn check_bounds(lower: f64, upper: f64) -> Result<(), HqpError> {
        if lower.is_nan() {
            return Err(HqpError::NonFinite {
                what: "lower bound",
                value: lower,
            });
        }
        if upper.is_nan() {
            return Err(HqpError::NonFinite {
                what: "upper bound",
                value: upper,
            });
        }
        if lower > upper || lower == f64::INFINITY || upper == f64::NEG_INFINITY {
            return Err(HqpError::InvalidBounds { lower, upper });
        }
        Ok(())
    }

    fn store(&mut self, a: Option<&[f64]>, var: usize, lower: f64, upper: f64, kind: RowKind) {
        let i = self.rows;
        let row = &mut self.a[i * self.n_vars..(i + 1) * self.n_vars];
        match a {
            Some(a) => row.copy_from_slice(a),
            None => {
                row.fill(0.0);
                row[var] = 1.0;
            }
        }
        self.norm[i] = super::kernels::dot(row, row).sqrt();
        let first = row.iter().position(|&v| v != 0.0).unwrap_or(0);
        let end = row.iter().rposition(|&v| v != 0.0).map_or(first, |e| e + 1);
        self.span[i] = (first, end);
        self.lower[i] = lower;
        self.upper[i] = upper;
        self.kind[i] = kind;
        self.rows += 1;
        self.revision = next_revision();
    }

    /// Pushes the equality `a·x = b`.
    pub fn push_eq(&mut self, a: &[f64], b: f64) -> Result<(), HqpError> {
        self.check_push(a)?;
        if !b.is_finite() {
            return Err(HqpError::NonFinite {
                what: "right-hand side",
                value: b,
            });
        }
        self.store(Some(a), 0, b, b, RowKind::Equality);
        Ok(())
    }

    /// Pushes `lower ≤ a·x ≤ upper`; either side may be infinite. `lower == upper` is an equality.
    pub fn push_ineq(&mut self, a: &[f64], lower: f64, upper: f64) -> Result<(), HqpError> {
        self.check_push(a)?;
        Self::check_bounds(lower, upper)?;
        let kind = if lower == upper {
            RowKind::Equality
        } else {
            RowKind::Inequality
        };
        self.store(Some(a), 0, lower, upper, kind);
        Ok(())
    }

    /// Pushes the simple bound `lower ≤ x[var] ≤ upper`; either side may be infinite.
    pub fn push_bound(&mut self, var: usize, lower: f64, upper: f64) -> Result<(), HqpError> {
        if var >= self.n_vars {
            return Err(HqpError::VariableOutOfRange {
                var,
                n_vars: self.n_vars,
            });
        }
        if self.rows == self.capacity {
            return Err(HqpError::LevelFull {
                capacity: self.capacity,
            });
        }
        Self::check_bounds(lower, upper)?;
        let kind = if lower == upper {
            RowKind::Equality
        } else {
            RowKind::Bound(var)
        };
        self.store(None, var, lower, upper, kind);
        Ok(())
    }

    /// Number of rows pushed since the last [`Level::clear`].
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of variables.
    pub fn n_vars(&self) -> usize {
        self.n_vars
    }

    /// Maximum number of rows.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Coefficients of row `i` (`i < rows()`).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n_vars..(i + 1) * self.n_vars]
    }

    /// The coefficient buffer, row-major (rows beyond `rows()` are stale).
    pub(crate) fn a_rows(&self) -> &[f64] {
        &self.a
    }

    /// Lower bound of row `i` (`b` for an equality).
    pub fn lower(&self, i: usize) -> f64 {
        self.lower[i]
    }

    /// Upper bound of row `i` (`b` for an equality).
    pub fn upper(&self, i: usize) -> f64 {
        self.upper[i]
    }

    /// What row `i` constrains.
    pub fn kind(&self, i: usize) -> RowKind {
        self.kind[i]
    }

    /// The level's revision: equal revisions mean equal rows (see the field).
    pub(crate) fn revision(&self) -> u64 {
        self.revision
    }

    /// Euclidean norm of row `i`'s coefficients.
    pub(crate) fn norm(&self, i: usize) -> f64 {
        self.norm[i]
    }

    /// Coefficients `lo..hi` of row `i`, the span of its non-zeros.
    #[inline]
    fn nonzero(&self, i: usize) -> (usize, usize, &[f64]) {
        let (lo, hi) = self.span[i];
        (lo, hi, &self.a[i * self.n_vars + lo..i * self.n_vars + hi])
    }

    /// Coefficients `lo..hi` of row `i` for the union `lo..hi` of the spans of some rows.
    #[inline]
    fn within(&self, i: usize, lo: usize, hi: usize) -> &[f64] {
        &self.a[i * self.n_vars + lo..i * self.n_vars + hi]
    }

    /// `a_i·x` over the row's non-zero span (a single load for a bound row).
    #[inline]
    pub(crate) fn dot(&self, i: usize, x: &[f64]) -> f64 {
        match self.kind[i] {
            RowKind::Bound(var) => x[var],
            _ => {
                let (lo, hi, a) = self.nonzero(i);
                super::kernels::dot(a, &x[lo..hi])
            }
        }
    }

    /// The union `lo..hi` of the spans of the four rows of `batch`.
    #[inline]
    fn batch_span(&self, batch: [usize; 4]) -> (usize, usize) {
        let lo = batch.iter().map(|&b| self.span[b].0).min().unwrap_or(0);
        let hi = batch
            .iter()
            .map(|&b| self.span[b].1)
            .max()
            .unwrap_or(0)
            .max(lo);
        (lo, hi)
    }

    /// `[a_b·x for b in batch]` over the union of the four rows' spans.
    #[inline]
    fn dot4(&self, batch: [usize; 4], x: &[f64]) -> [f64; 4] {
        let (lo, hi) = self.batch_span(batch);
        super::kernels::dot4(batch.map(|b| self.within(b, lo, hi)), &x[lo..hi])
    }

    /// `out[i] = a_i·x` for every row `i` with `select(i)` (four general rows at a time).
    pub(crate) fn dot_rows(&self, x: &[f64], out: &mut [f64], select: impl Fn(usize) -> bool) {
        let mut batch = [0usize; 4];
        let mut nb = 0;
        for i in 0..self.rows {
            if !select(i) {
                continue;
            }
            match self.kind[i] {
                RowKind::Bound(var) => out[i] = x[var],
                _ => {
                    batch[nb] = i;
                    nb += 1;
                    if nb == 4 {
                        let s = self.dot4(batch, x);
                        for (b, sb) in batch.into_iter().zip(s) {
                            out[b] = sb;
                        }
                        nb = 0;
                    }
                }
            }
        }
        for &b in &batch[..nb] {
            out[b] = self.dot(b, x);
        }
    }

    /// `out[s] = a_{rows[s]}·x` (four general rows at a time).
    pub(crate) fn dot_list(&self, rows: &[usize], x: &[f64], out: &mut [f64]) {
        let (quads, rest) = rows.split_at(rows.len() / 4 * 4);
        for (q, o) in quads.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
            if q.iter().any(|&i| matches!(self.kind[i], RowKind::Bound(_))) {
                for (&i, oi) in q.iter().zip(o) {
                    *oi = self.dot(i, x);
                }
            } else {
                o.copy_from_slice(&self.dot4([q[0], q[1], q[2], q[3]], x));
            }
        }
        for (&i, oi) in rest.iter().zip(&mut out[quads.len()..]) {
            *oi = self.dot(i, x);
        }
    }

    /// `v += alpha a_i` (a single update for a bound row).
    #[inline]
    pub(crate) fn add_row_to(&self, i: usize, alpha: f64, v: &mut [f64]) {
        match self.kind[i] {
            RowKind::Bound(var) => v[var] += alpha,
            _ => {
                let (lo, hi, a) = self.nonzero(i);
                super::kernels::axpy(alpha, a, &mut v[lo..hi])
            }
        }
    }

    /// `v += Σ_s coef[s] a_{rows[s]}`: one pass over the level's rows (the combination kernel
    /// skips the zero coefficients) when the rows with a coefficient are dense (their spans
    /// cover at least 90 % of their entries), else row by row over their spans; `dense` (at
    /// least `rows()` long) is scratch.
    pub(crate) fn add_rows_to(
        &self,
        rows: &[usize],
        coef: &[f64],
        v: &mut [f64],
        dense: &mut [f64],
    ) {
        let (mut cover, mut count) = (0, 0);
        for (&i, &c) in rows.iter().zip(coef) {
            if c != 0.0 {
                cover += self.span[i].1 - self.span[i].0;
                count += 1;
            }
        }
        if count >= 4 && 10 * cover >= 9 * count * self.n_vars {
            let d = &mut dense[..self.rows];
            d.fill(0.0);
            for (&i, &c) in rows.iter().zip(coef) {
                d[i] += c;
            }
            super::kernels::add_combination(d, &self.a, self.n_vars, self.n_vars, v);
        } else {
            for (&i, &c) in rows.iter().zip(coef) {
                if c != 0.0 {
                    self.add_row_to(i, c, v);
                }
            }
        }
    }

    /// `out[..f] = a_i Z` for a row-major `Z` (`n × f`, row stride `stride`).
    #[inline]
    pub(crate) fn times(&self, i: usize, z: &[f64], stride: usize, f: usize, out: &mut [f64]) {
        let out = &mut out[..f];
        match self.kind[i] {
            RowKind::Bound(var) => out.copy_from_slice(&z[var * stride..var * stride + f]),
            _ => {
                out.fill(0.0);
                let (lo, _, a) = self.nonzero(i);
                super::kernels::add_combination(a, &z[lo * stride..], stride, f, out);
            }
        }
    }

    /// `out[r*ostride ..][..f] = a_{batch[r]} Z` for four rows that are not bounds, over the
    /// union of their spans (row-major `Z`, `n × f`, row stride `stride`).
    #[inline]
    pub(crate) fn times4(
        &self,
        batch: [usize; 4],
        z: &[f64],
        stride: usize,
        f: usize,
        out: &mut [f64],
        ostride: usize,
    ) {
        debug_assert!(
            batch
                .iter()
                .all(|&b| !matches!(self.kind[b], RowKind::Bound(_)))
        );
        let (lo, hi) = self.batch_span(batch);
        super::kernels::combination4(
            batch.map(|b| self.within(b, lo, hi)),
            &z[lo * stride..],
            stride,
            f,
            out,
            ostride,
        );
    }

    /// Squared distance of `a_i·x` to `[lower_i, upper_i]`.
    #[inline]
    pub(crate) fn violation(&self, i: usize, ax: f64) -> f64 {
        if ax > self.upper[i] {
            ax - self.upper[i]
        } else if ax < self.lower[i] {
            self.lower[i] - ax
        } else {
            0.0
        }
    }

    /// Sum over the rows of the squared violation at `x`.
    pub fn violation_sq(&self, x: &[f64]) -> f64 {
        (0..self.rows)
            .map(|i| {
                let v = self.violation(i, self.dot(i, x));
                v * v
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_row_products_match_one_row_at_a_time() {
        let n = 11;
        let val = |i: usize| ((i * 37 % 53) as f64 - 26.0) / 5.0;
        let mut level = Level::with_capacity(n, 12);
        for r in 0..12 {
            // Rows with leading and trailing zeros (spans of every width, one all zero).
            let (lo, hi) = ((r * 3) % 5, n - (r * 7) % 4);
            let a: Vec<f64> = (0..n)
                .map(|j| {
                    if (lo..hi).contains(&j) && r != 6 {
                        val(r * n + j)
                    } else {
                        0.0
                    }
                })
                .collect();
            match r % 5 {
                1 => level.push_bound(r % n, -1.0, 1.0).unwrap(),
                3 => level.push_ineq(&a, -1.0, 2.0).unwrap(),
                _ => level.push_eq(&a, 0.5).unwrap(),
            }
        }
        let x: Vec<f64> = (0..n).map(|j| val(j + 100)).collect();
        let expect: Vec<f64> = (0..12)
            .map(|i| level.row(i).iter().zip(&x).map(|(a, b)| a * b).sum())
            .collect();
        // Rows in factor order, with bounds inside and outside the groups of four.
        let list = [4, 1, 7, 0, 2, 3, 5, 6, 11, 9, 10];
        let mut out = vec![f64::NAN; list.len()];
        level.dot_list(&list, &x, &mut out);
        for (&i, o) in list.iter().zip(&out) {
            assert!(
                (o - expect[i]).abs() < 1e-12,
                "row {i}: {o} vs {}",
                expect[i]
            );
        }
        // Products with a row-major Z and row updates over the spans.
        let f = 5;
        let z: Vec<f64> = (0..n * f).map(|i| val(i + 7)).collect();
        for (i, &ei) in expect.iter().enumerate() {
            let mut out = vec![f64::NAN; f];
            level.times(i, &z, f, f, &mut out);
            let mut v: Vec<f64> = (0..n).map(|j| val(j + 40)).collect();
            let v0 = v.clone();
            level.add_row_to(i, 0.75, &mut v);
            for c in 0..f {
                let e: f64 = (0..n).map(|q| level.row(i)[q] * z[q * f + c]).sum();
                assert!(
                    (out[c] - e).abs() < 1e-12,
                    "row {i} column {c}: {} vs {e}",
                    out[c]
                );
            }
            for q in 0..n {
                assert!((v[q] - v0[q] - 0.75 * level.row(i)[q]).abs() < 1e-12);
            }
            assert!((level.dot(i, &x) - ei).abs() < 1e-12);
        }
        let mut out = vec![f64::NAN; 12];
        level.dot_rows(&x, &mut out, |i| i != 8);
        for (i, o) in out.iter().enumerate() {
            if i == 8 {
                assert!(o.is_nan());
            } else {
                assert!(
                    (o - expect[i]).abs() < 1e-12,
                    "row {i}: {o} vs {}",
                    expect[i]
                );
            }
        }
    }
}
