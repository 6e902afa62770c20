//! Shared test helpers: the clarabel cascade reference and a random hierarchy generator.
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use rand::Rng;
use sot_hqp::solver::{Level, RowKind};

/// Lexicographic violations by a cascade of convex QPs solved with clarabel: level k minimises
/// `‖v_k‖²` over `(x, v_0..v_k)` with `l ≤ A x − v ≤ u` for the rows of levels ≤ k and
/// every higher level's slacks kept at their optimum `v_j*` (unique, as `‖v‖²` is strictly convex
/// in v) within `±margin`.
/// Returns the squared violation of each level, or `None` if clarabel did not converge.
pub fn clarabel_cascade(levels: &[Level], margin: f64) -> Option<Vec<f64>> {
    clarabel_cascade_with(levels, margin, false)
}

/// [`clarabel_cascade`], optionally accepting clarabel's "almost solved" (reduced accuracy).
pub fn clarabel_cascade_with(levels: &[Level], margin: f64, almost: bool) -> Option<Vec<f64>> {
    let n = levels.first().map_or(0, |l| l.n_vars());
    let mut w: Vec<f64> = Vec::with_capacity(levels.len());
    let mut vstar: Vec<Vec<f64>> = vec![Vec::new(); levels.len()];
    for k in 0..levels.len() {
        if levels[k].rows() == 0 {
            w.push(0.0);
            continue;
        }
        let mut voff = Vec::new();
        let mut nz = n;
        for l in &levels[..=k] {
            voff.push(nz);
            nz += l.rows();
        }
        let (mut ti, mut tj, mut tv) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut row = 0;
        let mut push_row =
            |a: &[f64], vcol: usize, sign: f64, rhs: f64, b: &mut Vec<f64>, row: &mut usize| {
                for (j, &aj) in a.iter().enumerate() {
                    if aj != 0.0 {
                        ti.push(*row);
                        tj.push(j);
                        tv.push(sign * aj);
                    }
                }
                ti.push(*row);
                tj.push(vcol);
                tv.push(-sign);
                b.push(rhs);
                *row += 1;
            };
        // Equalities (zero cone) first, then the inequalities (non-negative cone).
        for (j, l) in levels[..=k].iter().enumerate() {
            for i in 0..l.rows() {
                if l.kind(i) == RowKind::Equality {
                    push_row(l.row(i), voff[j] + i, 1.0, l.lower(i), &mut b, &mut row);
                }
            }
        }
        let n_eq = row;
        for (j, l) in levels[..=k].iter().enumerate() {
            for i in 0..l.rows() {
                if l.kind(i) == RowKind::Equality {
                    continue;
                }
                if l.upper(i).is_finite() {
                    push_row(l.row(i), voff[j] + i, 1.0, l.upper(i), &mut b, &mut row);
                }
                if l.lower(i).is_finite() {
                    push_row(l.row(i), voff[j] + i, -1.0, -l.lower(i), &mut b, &mut row);
                }
            }
        }
        let n_ineq = row - n_eq;
        let mut cones = vec![
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(n_ineq),
        ];
        for (j, l) in levels[..k].iter().enumerate() {
            // v_j* − margin ≤ v_j ≤ v_j* + margin.
            for (i, &vi) in vstar[j].iter().enumerate() {
                for (sign, rhs) in [(1.0, vi + margin), (-1.0, margin - vi)] {
                    ti.push(row);
                    tj.push(voff[j] + i);
                    tv.push(sign);
                    b.push(rhs);
                    row += 1;
                }
            }
            cones.push(SupportedConeT::NonnegativeConeT(2 * l.rows()));
        }
        let a = CscMatrix::new_from_triplets(row, nz, ti, tj, tv);
        let diag: Vec<usize> = (voff[k]..nz).collect();
        let p = CscMatrix::new_from_triplets(nz, nz, diag.clone(), diag, vec![1.0; nz - voff[k]]);
        let q = vec![0.0; nz];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-9)
            .tol_gap_rel(1e-9)
            .tol_feas(1e-9)
            .tol_ktratio(1e-7)
            .max_iter(300)
            .build()
            .ok()?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        let st = solver.solution.status;
        if st != SolverStatus::Solved && !(almost && st == SolverStatus::AlmostSolved) {
            return None;
        }
        let z = &solver.solution.x;
        w.push(z[voff[k]..nz].iter().map(|v| v * v).sum());
        vstar[k] = z[voff[k]..nz].to_vec();
    }
    Some(w)
}

fn uniform(rng: &mut impl Rng, scale: f64) -> f64 {
    scale * (2.0 * rng.random::<f64>() - 1.0)
}

/// A random hierarchy: 1–6 levels over 5–`max_n` variables, mixing equalities, one- and two-sided
/// inequalities and bounds, with rank-deficient levels, rows that conflict with higher levels
/// (copies with another right-hand side), and, sometimes, an infeasible first level.
pub fn random_hierarchy(rng: &mut impl Rng, max_n: usize, max_rows: usize) -> Vec<Level> {
    let n = rng.random_range(5..=max_n);
    let p = rng.random_range(1..=6);
    let mut levels: Vec<Level> = Vec::with_capacity(p);
    for k in 0..p {
        let rows = rng.random_range(0..=max_rows.min(n + 5));
        let mut level = Level::with_capacity(n, rows + 2);
        let deficient = rng.random_bool(0.3);
        let basis_rank = rng.random_range(1..=rows.max(1));
        let basis: Vec<Vec<f64>> = (0..basis_rank)
            .map(|_| (0..n).map(|_| uniform(rng, 1.0)).collect())
            .collect();
        let mut a = vec![0.0; n];
        for _ in 0..rows {
            let kind = rng.random_range(0..10);
            if kind < 2 {
                let lo = uniform(rng, 2.0);
                let var = rng.random_range(0..n);
                let hi = lo + rng.random::<f64>();
                let (lo, hi) = match rng.random_range(0..3) {
                    0 => (lo, f64::INFINITY),
                    1 => (f64::NEG_INFINITY, hi),
                    _ => (lo, hi),
                };
                level.push_bound(var, lo, hi).unwrap();
                continue;
            }
            if deficient {
                a.fill(0.0);
                for bvec in &basis {
                    let c = uniform(rng, 1.0);
                    for (ai, bi) in a.iter_mut().zip(bvec) {
                        *ai += c * bi;
                    }
                }
            } else if k > 0 && rng.random_bool(0.15) && levels[k - 1].rows() > 0 {
                // A row of the level above, with another target: a conflict with a higher level.
                let r = rng.random_range(0..levels[k - 1].rows());
                a.copy_from_slice(levels[k - 1].row(r));
            } else {
                for ai in a.iter_mut() {
                    *ai = uniform(rng, 1.0);
                }
            }
            let c = uniform(rng, 2.0);
            match kind {
                2..=4 => level.push_eq(&a, c).unwrap(),
                5..=6 => level
                    .push_ineq(&a, c, c + 2.0 * rng.random::<f64>())
                    .unwrap(),
                7 => level.push_ineq(&a, f64::NEG_INFINITY, c).unwrap(),
                _ => level.push_ineq(&a, c, f64::INFINITY).unwrap(),
            }
        }
        if k == 0 && rng.random_bool(0.2) && n > 0 {
            // Infeasible first level: a·x ≥ 1 and a·x ≤ −1.
            for ai in a.iter_mut() {
                *ai = uniform(rng, 1.0);
            }
            level.push_ineq(&a, 1.0, f64::INFINITY).unwrap();
            level.push_ineq(&a, f64::NEG_INFINITY, -1.0).unwrap();
        }
        levels.push(level);
    }
    levels
}

/// Row capacities of a hierarchy, for [`sot_hqp::solver::Workspace::new`].
pub fn capacities(levels: &[Level]) -> Vec<usize> {
    levels.iter().map(|l| l.rows()).collect()
}
