//! Warm start from the previous active set gives the cold-start solution, in fewer iterations.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sot_hqp::solver::{Level, RowKind, Settings, Solution, Workspace};

/// Appends row `i` of `from` to `to`, of the same kind, with the bounds `lo`, `up`.
fn push_row_like(to: &mut Level, from: &Level, i: usize, lo: f64, up: f64) {
    match from.kind(i) {
        RowKind::Equality => to.push_eq(from.row(i), lo).unwrap(),
        RowKind::Inequality => to.push_ineq(from.row(i), lo, up).unwrap(),
        RowKind::Bound(var) => to.push_bound(var, lo, up).unwrap(),
    }
}

/// The same rows with every right-hand side and bound moved by up to `eps`.
fn perturbed(levels: &[Level], rng: &mut impl Rng, eps: f64) -> Vec<Level> {
    levels
        .iter()
        .map(|l| {
            let mut out = Level::with_capacity(l.n_vars(), l.capacity());
            for i in 0..l.rows() {
                let d = eps * (2.0 * rng.random::<f64>() - 1.0);
                push_row_like(&mut out, l, i, l.lower(i) + d, l.upper(i) + d);
            }
            out
        })
        .collect()
}

/// Refills `level` in place with the rows of `from` (same count).
fn refill(level: &mut Level, from: &Level) {
    level.clear();
    for i in 0..from.rows() {
        push_row_like(level, from, i, from.lower(i), from.upper(i));
    }
}

/// The warm-started solve `w` agrees with the cold one `c`: same status, each level's
/// violation within 1e-8 (1 + w), x within 1e-6 (1 + |x|). `at` names the solve in messages.
fn assert_warm_equals_cold(w: &Solution, c: &Solution, at: &str) {
    assert_eq!(w.status, c.status, "{at}");
    for (k, (a, b)) in w.violations().zip(c.violations()).enumerate() {
        assert!(
            (a - b).abs() <= 1e-8 * (1.0 + b),
            "{at} level {k}: warm {a:e} cold {b:e}"
        );
    }
    for (a, b) in w.x.iter().zip(&c.x) {
        assert!(
            (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
            "{at}: warm x {a} cold x {b}"
        );
    }
}

#[test]
fn warm_start_equals_cold_start() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut warm_iters, mut cold_iters, mut compared) = (0, 0, 0);
    for _ in 0..40 {
        let mut levels = common::random_hierarchy(&mut rng, 40, 20);
        let n = levels[0].n_vars();
        let caps: Vec<usize> = levels.iter().map(|l| l.capacity()).collect();
        let mut warm = Workspace::new(n, &caps);
        let mut cold = Workspace::new(n, &caps);
        let cold_settings = Settings::default().warm_start(false);
        for step in 0..10 {
            let w = warm.solve(&levels, &Settings::default()).unwrap();
            let c = cold.solve(&levels, &cold_settings).unwrap();
            assert_warm_equals_cold(w, c, &format!("step {step}"));
            if step > 0 {
                warm_iters += w.iterations;
                cold_iters += c.iterations;
                compared += 1;
            }
            levels = perturbed(&levels, &mut rng, 1e-3);
        }
    }
    eprintln!("{compared} warm solves: {warm_iters} iterations warm, {cold_iters} cold");
    assert!(
        2 * warm_iters < cold_iters,
        "warm {warm_iters} vs cold {cold_iters} iterations"
    );
}

/// Levels whose data did not change keep their factorisation from the previous solve: the result
/// must be the cold-start one when only the lower levels (or nothing) change.
#[test]
fn unchanged_upper_levels_give_the_cold_start_solution() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut compared = 0;
    for _ in 0..40 {
        let mut levels = common::random_hierarchy(&mut rng, 40, 20);
        let n = levels[0].n_vars();
        let caps: Vec<usize> = levels.iter().map(|l| l.capacity()).collect();
        let mut warm = Workspace::new(n, &caps);
        let mut cold = Workspace::new(n, &caps);
        let cold_settings = Settings::default().warm_start(false);
        for step in 0..6 {
            let w = warm.solve(&levels, &Settings::default()).unwrap();
            let c = cold.solve(&levels, &cold_settings).unwrap();
            assert_warm_equals_cold(w, c, &format!("step {step}"));
            compared += 1;
            // Change only the levels from `keep` down (`keep == len`: nothing changes).
            let keep = rng.random_range(0..=levels.len());
            let lower = perturbed(&levels[keep..], &mut rng, 1e-3);
            levels.truncate(keep);
            levels.extend(lower);
        }
    }
    assert!(compared >= 200);
}

#[test]
fn levels_changed_in_place_are_refactorised() {
    // The same `Level` objects refilled with other data (same row counts) between solves, left
    // untouched, or replaced by clones: the workspace recognises unmodified levels by their
    // revision, so a level refilled in place must not keep its old factorisation.
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut compared = 0;
    for _ in 0..30 {
        let mut levels = common::random_hierarchy(&mut rng, 40, 20);
        let n = levels[0].n_vars();
        let caps: Vec<usize> = levels.iter().map(|l| l.capacity()).collect();
        let mut warm = Workspace::new(n, &caps);
        let mut cold = Workspace::new(n, &caps);
        let cold_settings = Settings::default().warm_start(false);
        for step in 0..6 {
            let w = warm.solve(&levels, &Settings::default()).unwrap();
            let c = cold.solve(&levels, &cold_settings).unwrap();
            assert_warm_equals_cold(w, c, &format!("step {step}"));
            compared += 1;
            match step % 3 {
                // Refill one level in place with moved data.
                0 | 1 => {
                    let k = rng.random_range(0..levels.len());
                    let moved = perturbed(&levels[k..k + 1], &mut rng, 0.3);
                    refill(&mut levels[k], &moved[0]);
                }
                // Clones: the same data under the same revision.
                _ => levels = levels.clone(),
            }
        }
    }
    assert!(compared >= 180);
}

#[test]
fn skipping_the_data_comparison_keeps_warm_equal_to_cold() {
    // Levels refilled in place with moved rows, with their own rows again, or left alone,
    // solved with `compare_level_data` on or off at random. In particular a level refilled with
    // the rows of two solves ago after a solve that skipped the copy must not match the stale
    // copy (the copy's own revision says what it holds).
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let (mut compared, mut stale_cases) = (0, 0);
    for case in 0..30 {
        let mut levels = common::random_hierarchy(&mut rng, 40, 20);
        let n = levels[0].n_vars();
        let caps: Vec<usize> = levels.iter().map(|l| l.capacity()).collect();
        let mut warm = Workspace::new(n, &caps);
        let mut cold = Workspace::new(n, &caps);
        let cold_settings = Settings::default().warm_start(false);
        let original = levels.clone();
        for step in 0..8 {
            // Steps 0..3: the stale-copy sequence on level `case % len` (compare on, moved rows
            // with compare off, the original rows again with compare on); then at random.
            let k = case % levels.len();
            let compare = match step {
                0 | 2 => true,
                1 => false,
                _ => rng.random_bool(0.5),
            };
            let settings = Settings::default().compare_level_data(compare);
            let w = warm.solve(&levels, &settings).unwrap();
            let c = cold.solve(&levels, &cold_settings).unwrap();
            assert_warm_equals_cold(w, c, &format!("case {case} step {step}"));
            compared += 1;
            match step {
                0 => {
                    let moved = perturbed(&levels[k..k + 1], &mut rng, 0.3);
                    refill(&mut levels[k], &moved[0]);
                }
                1 => {
                    refill(&mut levels[k], &original[k]);
                    stale_cases += 1;
                }
                _ => match rng.random_range(0..3) {
                    0 => {
                        let j = rng.random_range(0..levels.len());
                        let moved = perturbed(&levels[j..j + 1], &mut rng, 0.3);
                        refill(&mut levels[j], &moved[0]);
                    }
                    1 => {
                        let j = rng.random_range(0..levels.len());
                        let same = levels[j].clone();
                        refill(&mut levels[j], &same);
                    }
                    _ => {}
                },
            }
        }
    }
    assert!(compared >= 240 && stale_cases == 30);
}
