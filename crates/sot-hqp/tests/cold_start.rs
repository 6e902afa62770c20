//! The cold-start guess of level 0's active inequality rows (a least-distance problem under
//! level 1's objective) changes the path, never the solution: on random hierarchies of the TSID
//! shape (hard equalities and inequalities, then a cost of full column rank, sometimes a third
//! level), including rank-deficient costs (the guess does not apply) and infeasible hard levels
//! (the guess gives up), the solve with the guess matches the solve without it and the clarabel
//! cascade.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sot_hqp::solver::{Level, Settings, Status, Workspace};

fn uniform(rng: &mut impl Rng) -> f64 {
    rng.random_range(-1.0..1.0)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Hard level: `neq` equalities and `nin` inequalities (two-sided, one-sided or bounds) around
/// a point `x0` (so feasible), or with two contradictory rows when `conflict`; cost: `m1` rows
/// pulling away from `x0`, of rank at most `rank1`; optionally a third level.
fn tsid_like(rng: &mut impl Rng, n: usize, conflict: bool) -> Vec<Level> {
    let neq = rng.random_range(0..=n / 2);
    let nin = rng.random_range(1..=n);
    let x0: Vec<f64> = (0..n).map(|_| uniform(rng)).collect();
    let mut hard = Level::with_capacity(n, neq + nin + 2);
    let mut a = vec![0.0; n];
    for _ in 0..neq {
        a.iter_mut().for_each(|v| *v = uniform(rng));
        hard.push_eq(&a, dot(&a, &x0)).unwrap();
    }
    for _ in 0..nin {
        match rng.random_range(0..4) {
            0 => {
                let j = rng.random_range(0..n);
                hard.push_bound(
                    j,
                    x0[j] - rng.random::<f64>(),
                    x0[j] + 0.2 * rng.random::<f64>(),
                )
                .unwrap();
            }
            1 => {
                a.iter_mut().for_each(|v| *v = uniform(rng));
                hard.push_ineq(
                    &a,
                    f64::NEG_INFINITY,
                    dot(&a, &x0) + 0.1 * rng.random::<f64>(),
                )
                .unwrap();
            }
            _ => {
                a.iter_mut().for_each(|v| *v = uniform(rng));
                let s = dot(&a, &x0);
                hard.push_ineq(
                    &a,
                    s - 1.0 - rng.random::<f64>(),
                    s + 0.2 * rng.random::<f64>(),
                )
                .unwrap();
            }
        }
    }
    if conflict {
        a.iter_mut().for_each(|v| *v = uniform(rng));
        let s = dot(&a, &x0);
        hard.push_ineq(&a, s + 1.0, f64::INFINITY).unwrap();
        hard.push_ineq(&a, f64::NEG_INFINITY, s - 1.0).unwrap();
    }
    // The cost: rows combining `rank1` random directions (full column rank when rank1 = n).
    let rank1 = if rng.random_bool(0.2) {
        rng.random_range(1..n.max(2))
    } else {
        n
    };
    let basis: Vec<Vec<f64>> = (0..rank1)
        .map(|_| (0..n).map(|_| uniform(rng)).collect())
        .collect();
    let m1 = n + rng.random_range(0..=n / 2);
    let mut cost = Level::with_capacity(n, m1);
    for _ in 0..m1 {
        a.fill(0.0);
        for b in &basis {
            let c = uniform(rng);
            a.iter_mut().zip(b).for_each(|(v, bj)| *v += c * bj);
        }
        cost.push_eq(&a, dot(&a, &x0) + 3.0 * uniform(rng)).unwrap();
    }
    let mut levels = vec![hard, cost];
    if rng.random_bool(0.3) {
        let mut third = Level::with_capacity(n, 4);
        for _ in 0..4 {
            a.iter_mut().for_each(|v| *v = uniform(rng));
            third.push_ineq(&a, -0.5, 0.5).unwrap();
        }
        levels.push(third);
    }
    levels
}

#[test]
fn cold_start_guess_changes_the_path_not_the_solution() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x0c01_d57a);
    let on = Settings::default();
    let off = Settings::default().cold_start_guess(false);
    let (mut fewer, mut feasible, mut infeasible, mut compared) = (0, 0, 0, 0);
    for case in 0..300 {
        let n = rng.random_range(3..=40);
        let conflict = rng.random_bool(0.1);
        let levels = tsid_like(&mut rng, n, conflict);
        let mut ws = Workspace::new(n, &common::capacities(&levels));
        let with = ws.solve(&levels, &on).unwrap().clone();
        ws.reset_warm_start();
        let without = ws.solve(&levels, &off).unwrap().clone();
        assert_eq!(with.status, without.status, "case {case}");
        assert_ne!(with.status, Status::IterationLimit, "case {case}");
        for (k, (a, b)) in with.violations().zip(without.violations()).enumerate() {
            assert!(
                (a - b).abs() <= 1e-8 * (1.0 + b),
                "case {case} (n = {n}) level {k}: with the guess {a:e}, without {b:e}"
            );
        }
        for (a, b) in with.x.iter().zip(&without.x) {
            assert!(
                (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                "case {case} (n = {n}): x {a} with the guess, {b} without"
            );
        }
        if matches!(with.status, Status::Infeasible { .. }) {
            infeasible += 1;
        } else {
            feasible += 1;
            fewer += (with.iterations < without.iterations) as usize;
        }
        // Every fifth case also against the clarabel cascade (as tests/reference.rs).
        if case % 5 == 0
            && let Some(reference) = [1e-9, 1e-8]
                .iter()
                .find_map(|&margin| common::clarabel_cascade(&levels, margin))
        {
            compared += 1;
            for (k, (ours, r)) in with.violations().zip(&reference).enumerate() {
                assert!(
                    (ours - r).abs() <= 1e-6 * (1.0 + r),
                    "case {case} level {k}: ours {ours:e}, clarabel {r:e}"
                );
            }
        }
    }
    eprintln!(
        "feasible {feasible} (guess took fewer iterations in {fewer}), infeasible {infeasible}, \
         against clarabel {compared}"
    );
    // The guess must actually serve: most feasible cases take fewer iterations with it.
    assert!(
        fewer * 2 > feasible,
        "fewer iterations in {fewer} of {feasible}"
    );
    assert!(infeasible >= 10, "only {infeasible} infeasible cases");
    assert!(compared >= 40, "clarabel compared on {compared} cases only");
}
