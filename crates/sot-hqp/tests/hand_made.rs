//! Small hierarchies with known answers, bad input, and the iteration limit.

use sot_hqp::solver::{HqpError, Level, Settings, Status, Workspace};

const INF: f64 = f64::INFINITY;

fn solve(n: usize, levels: &[Level]) -> sot_hqp::solver::Solution {
    let caps: Vec<usize> = levels.iter().map(|l| l.rows()).collect();
    let mut ws = Workspace::new(n, &caps);
    ws.solve(levels, &Settings::default()).unwrap().clone()
}

fn close(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() < 1e-10, "{a:?} != {b:?}");
    }
}

#[test]
fn conflicting_equalities_in_one_level_meet_halfway() {
    let mut l = Level::with_capacity(2, 2);
    l.push_eq(&[1.0, 0.0], 1.0).unwrap();
    l.push_eq(&[1.0, 0.0], -1.0).unwrap();
    let s = solve(2, &[l]);
    close(&s.x, &[0.0, 0.0]);
    assert!((s.levels[0].violation_sq - 2.0).abs() < 1e-12);
    assert_eq!(s.status, Status::Infeasible { level: 0 });
}

#[test]
fn higher_level_wins_a_conflict() {
    let mut l0 = Level::with_capacity(2, 1);
    l0.push_eq(&[1.0, 0.0], 1.0).unwrap();
    let mut l1 = Level::with_capacity(2, 2);
    l1.push_eq(&[1.0, 0.0], -1.0).unwrap();
    l1.push_eq(&[0.0, 1.0], 3.0).unwrap();
    let s = solve(2, &[l0, l1]);
    assert_eq!(s.status, Status::Optimal);
    close(&s.x, &[1.0, 3.0]);
    assert!(s.levels[0].violation_sq < 1e-20);
    assert!((s.levels[1].violation_sq - 4.0).abs() < 1e-12);
}

#[test]
fn inequality_becomes_active() {
    let mut l0 = Level::with_capacity(2, 1);
    l0.push_ineq(&[1.0, 1.0], -INF, 1.0).unwrap();
    let mut l1 = Level::with_capacity(2, 2);
    l1.push_eq(&[1.0, 0.0], 2.0).unwrap();
    l1.push_eq(&[0.0, 1.0], 2.0).unwrap();
    let s = solve(2, &[l0, l1]);
    close(&s.x, &[0.5, 0.5]);
    assert_eq!(s.levels[0].active_rows, vec![0]);
    assert!((s.levels[1].violation_sq - 4.5).abs() < 1e-12);
}

#[test]
fn inactive_inequality_stays_inactive() {
    let mut l0 = Level::with_capacity(2, 2);
    l0.push_bound(0, -10.0, 10.0).unwrap();
    l0.push_ineq(&[1.0, 1.0], -INF, 5.0).unwrap();
    let mut l1 = Level::with_capacity(2, 1);
    l1.push_eq(&[1.0, 0.0], 1.0).unwrap();
    let s = solve(2, &[l0, l1]);
    close(&s.x, &[1.0, 0.0]);
    assert!(s.levels[0].active_rows.is_empty());
}

#[test]
fn two_sided_bound_clips_a_lower_task() {
    let mut l0 = Level::with_capacity(1, 1);
    l0.push_bound(0, -1.0, 1.0).unwrap();
    let mut l1 = Level::with_capacity(1, 1);
    l1.push_eq(&[1.0], 3.0).unwrap();
    let s = solve(1, &[l0, l1]);
    close(&s.x, &[1.0]);
    assert!((s.levels[1].violation_sq - 4.0).abs() < 1e-12);
    let mut l1 = Level::with_capacity(1, 1);
    l1.push_eq(&[1.0], -3.0).unwrap();
    let mut l0 = Level::with_capacity(1, 1);
    l0.push_bound(0, -1.0, 1.0).unwrap();
    close(&solve(1, &[l0, l1]).x, &[-1.0]);
}

#[test]
fn infeasible_first_level_is_minimised_and_reported() {
    let mut l0 = Level::with_capacity(2, 2);
    l0.push_bound(0, 1.0, INF).unwrap();
    l0.push_bound(0, -INF, -1.0).unwrap();
    let mut l1 = Level::with_capacity(2, 2);
    l1.push_eq(&[1.0, 0.0], 5.0).unwrap();
    l1.push_eq(&[0.0, 1.0], 2.0).unwrap();
    let s = solve(2, &[l0, l1]);
    assert_eq!(s.status, Status::Infeasible { level: 0 });
    close(&s.x, &[0.0, 2.0]);
    assert!((s.levels[0].violation_sq - 2.0).abs() < 1e-12);
    assert!((s.levels[1].violation_sq - 25.0).abs() < 1e-12);
    assert_eq!(s.levels[0].active_rows, vec![0, 1]);
}

#[test]
fn empty_and_rank_deficient_levels() {
    let empty = Level::with_capacity(2, 0);
    let mut l1 = Level::with_capacity(2, 2);
    l1.push_eq(&[1.0, 1.0], 2.0).unwrap();
    l1.push_eq(&[2.0, 2.0], 4.0).unwrap();
    let mut l3 = Level::with_capacity(2, 1);
    l3.push_eq(&[1.0, -1.0], 0.0).unwrap();
    let s = solve(2, &[empty.clone(), l1, empty, l3]);
    assert_eq!(s.status, Status::Optimal);
    close(&s.x, &[1.0, 1.0]);
    assert_eq!(s.levels.len(), 4);
}

#[test]
fn remaining_freedom_gives_least_norm() {
    let mut l = Level::with_capacity(3, 1);
    l.push_eq(&[1.0, 1.0, 0.0], 2.0).unwrap();
    close(&solve(3, &[l]).x, &[1.0, 1.0, 0.0]);
    // With an inequality that the least-norm point satisfies strictly: it must not be active.
    let mut l = Level::with_capacity(3, 2);
    l.push_eq(&[1.0, 1.0, 0.0], 2.0).unwrap();
    l.push_ineq(&[1.0, -1.0, 0.0], -3.0, 3.0).unwrap();
    let s = solve(3, &[l]);
    close(&s.x, &[1.0, 1.0, 0.0]);
    assert_eq!(s.levels[0].active_rows, vec![0]);
}

#[test]
fn damping_shrinks_the_step() {
    let mut l = Level::with_capacity(1, 1);
    l.push_eq(&[1.0], 1.0).unwrap();
    let mut ws = Workspace::new(1, &[1]);
    let mu = 0.5;
    let s = ws.solve(&[l], &Settings::default().damping(mu)).unwrap();
    assert!((s.x[0] - 1.0 / (1.0 + mu * mu)).abs() < 1e-14);
}

#[test]
fn iteration_limit_is_a_status() {
    // Ten bounds that all become active one at a time.
    let n = 10;
    let mut l0 = Level::with_capacity(n, n);
    for j in 0..n {
        l0.push_bound(j, -INF, 0.1 * j as f64).unwrap();
    }
    let mut l1 = Level::with_capacity(n, n);
    for j in 0..n {
        let mut a = vec![0.0; n];
        a[j] = 1.0;
        l1.push_eq(&a, 5.0).unwrap();
    }
    let mut ws = Workspace::new(n, &[n, n]);
    let s = ws
        .solve(
            &[l0.clone(), l1.clone()],
            &Settings::default().max_iterations(1),
        )
        .unwrap();
    assert_eq!(s.status, Status::IterationLimit);
    assert_eq!(s.iterations, 1);
    ws.reset_warm_start();
    let s = ws.solve(&[l0, l1], &Settings::default()).unwrap();
    assert_eq!(s.status, Status::Optimal);
    for j in 0..n {
        assert!((s.x[j] - 0.1 * j as f64).abs() < 1e-12);
    }
}

#[test]
fn bad_input_gives_typed_errors() {
    let mut l = Level::with_capacity(2, 1);
    assert_eq!(
        l.push_eq(&[1.0], 0.0),
        Err(HqpError::RowLength {
            expected: 2,
            got: 1
        })
    );
    assert!(matches!(
        l.push_eq(&[f64::NAN, 0.0], 0.0),
        Err(HqpError::NonFinite { .. })
    ));
    assert!(matches!(
        l.push_eq(&[1.0, 0.0], INF),
        Err(HqpError::NonFinite { .. })
    ));
    assert!(matches!(
        l.push_ineq(&[1.0, 0.0], 1.0, 0.0),
        Err(HqpError::InvalidBounds { .. })
    ));
    assert!(matches!(
        l.push_ineq(&[1.0, 0.0], INF, INF),
        Err(HqpError::InvalidBounds { .. })
    ));
    assert!(matches!(
        l.push_ineq(&[1.0, 0.0], f64::NAN, 1.0),
        Err(HqpError::NonFinite { .. })
    ));
    assert_eq!(
        l.push_bound(2, 0.0, 1.0),
        Err(HqpError::VariableOutOfRange { var: 2, n_vars: 2 })
    );
    l.push_bound(1, 0.0, 1.0).unwrap();
    assert_eq!(
        l.push_eq(&[1.0, 0.0], 0.0),
        Err(HqpError::LevelFull { capacity: 1 })
    );
    assert_eq!(l.rows(), 1);

    let mut ws = Workspace::new(3, &[1]);
    let err = ws
        .solve(std::slice::from_ref(&l), &Settings::default())
        .unwrap_err();
    assert_eq!(
        err,
        HqpError::LevelVariables {
            level: 0,
            expected: 3,
            got: 2
        }
    );
    let mut ws = Workspace::new(2, &[1]);
    let err = ws
        .solve(&[l.clone(), l.clone()], &Settings::default())
        .unwrap_err();
    assert_eq!(
        err,
        HqpError::TooManyLevels {
            capacity: 1,
            got: 2
        }
    );
    let mut big = Level::with_capacity(2, 2);
    big.push_bound(0, 0.0, 1.0).unwrap();
    big.push_bound(1, 0.0, 1.0).unwrap();
    let err = ws.solve(&[big], &Settings::default()).unwrap_err();
    assert_eq!(
        err,
        HqpError::LevelTooLarge {
            level: 0,
            rows: 2,
            capacity: 1
        }
    );
    let err = ws
        .solve(std::slice::from_ref(&l), &Settings::default().damping(-1.0))
        .unwrap_err();
    assert!(matches!(
        err,
        HqpError::InvalidSetting {
            name: "damping",
            ..
        }
    ));
    let err = ws
        .solve(&[l], &Settings::default().max_iterations(0))
        .unwrap_err();
    assert!(matches!(
        err,
        HqpError::InvalidSetting {
            name: "max_iterations",
            ..
        }
    ));
}

#[test]
fn zero_variables_and_zero_rows_are_valid() {
    let mut l = Level::with_capacity(0, 2);
    l.push_eq(&[], 1.0).unwrap();
    l.push_ineq(&[], -1.0, 1.0).unwrap();
    let mut ws = Workspace::new(0, &[2, 0]);
    let s = ws
        .solve(&[l, Level::with_capacity(0, 0)], &Settings::default())
        .unwrap();
    assert!(s.x.is_empty());
    // 0 = 1 cannot hold: violation 1, reported as an infeasible first level.
    assert!((s.levels[0].violation_sq - 1.0).abs() < 1e-15);
    assert_eq!(s.status, Status::Infeasible { level: 0 });
    let s = ws.solve(&[], &Settings::default()).unwrap();
    assert_eq!(s.status, Status::Optimal);
    assert!(s.levels.is_empty());
}

/// Least-squares level with more rows than free dimensions (the column-pivoted QR path), full
/// column rank, and the same rows with a rank-deficient copy (the general path): both against a
/// null-space least-squares reference (SVD), solved
/// cold.
#[test]
fn tall_least_squares_level_matches_the_null_space_solution() {
    use nalgebra::{DMatrix, DVector};
    let n = 10;
    let val = |i: usize| ((i * 7919 % 211) as f64 - 105.0) / 37.0;
    let a0 = DMatrix::from_fn(4, n, |i, j| val(i * n + j + 1));
    let b0 = DVector::from_fn(4, |i, _| val(i + 500));
    for rank_deficient in [false, true] {
        let mut a1 = DMatrix::from_fn(15, n, |i, j| val(i * n + j + 1000));
        if rank_deficient {
            // Rows 3.. are combinations of rows 0..3: rank 3 < 6 free dimensions.
            for i in 3..15 {
                let row = a1.row(i % 3) * (1.0 + i as f64 * 0.1) - a1.row((i + 1) % 3) * 0.5;
                a1.set_row(i, &row);
            }
        }
        let b1 = DVector::from_fn(15, |i, _| val(i + 2000));
        let mut l0 = Level::with_capacity(n, 4);
        for i in 0..4 {
            l0.push_eq(a0.row(i).transpose().as_slice(), b0[i]).unwrap();
        }
        let mut l1 = Level::with_capacity(n, 15);
        for i in 0..15 {
            l1.push_eq(a1.row(i).transpose().as_slice(), b1[i]).unwrap();
        }
        let s = solve(n, &[l0, l1]);
        assert_eq!(s.status, Status::Optimal);
        // Reference: x = x0 + N z, N an orthonormal basis of ker A0, z the least-norm
        // least-squares solution of (A1 N) z = b1 − A1 x0.
        let svd = a0.clone().svd(true, true);
        let x0 = svd.solve(&b0, 1e-12).unwrap();
        // ker A0: the eigenvectors of A0ᵀA0 of the n − 4 zero eigenvalues.
        let basis = {
            let m = a0.transpose() * &a0;
            let eig = m.symmetric_eigen();
            let mut idx: Vec<usize> = (0..n).collect();
            idx.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
            DMatrix::from_fn(n, n - 4, |r, c| eig.eigenvectors[(r, idx[c])])
        };
        let p = &a1 * &basis;
        let z = p
            .clone()
            .svd(true, true)
            .solve(&(&b1 - &a1 * &x0), 1e-10)
            .unwrap();
        let x = &x0 + &basis * z;
        for (got, want) in s.x.iter().zip(x.iter()) {
            assert!(
                (got - want).abs() < 1e-9,
                "rank deficient {rank_deficient}: {got} vs {want}"
            );
        }
        let viol: f64 = (&a1 * &x - &b1).norm_squared();
        assert!((s.levels[1].violation_sq - viol).abs() < 1e-9 * (1.0 + viol));
    }
}

#[path = "../benches/shared/problems.rs"]
mod problems;

/// Damped solves of the benchmark shapes terminate (a damped level's active row sits just inside
/// its bound, and removing it made the next step cross it again: a two-step cycle that used to run
/// to the iteration limit) and stay within O(μ) of the undamped optimum.
#[test]
fn damped_benchmark_problems_terminate_near_the_undamped_optimum() {
    for levels in [problems::tsid_shape(1), problems::inverse_dynamics(2, 0.0)] {
        let n = levels[0].n_vars();
        let mut ws = Workspace::new(n, &problems::capacities(&levels));
        let exact: Vec<f64> = ws
            .solve(&levels, &Settings::default())
            .unwrap()
            .violations()
            .collect();
        for mu in [1e-4, 1e-3] {
            ws.reset_warm_start();
            let s = ws.solve(&levels, &Settings::default().damping(mu)).unwrap();
            assert_eq!(s.status, Status::Optimal, "μ = {mu}");
            assert!(s.iterations < 100, "μ = {mu}: {} iterations", s.iterations);
            for (k, (w, e)) in s.violations().zip(&exact).enumerate() {
                assert!(
                    (w - e).abs() <= 1e-3 * (1.0 + e),
                    "μ = {mu}, level {k}: {w} vs undamped {e}"
                );
            }
        }
    }
}
