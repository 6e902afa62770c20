//! The solver against a clarabel cascade of convex QPs on 500 seeded random hierarchies.
//!
//! The cascade (tests/common) keeps each higher level's slacks at clarabel's optimum within ±1e-9,
//! so it is a slight relaxation: its violations may be lower than the exact lexicographic ones by
//! about `Σ|λ|·1e-9`, which for ill-conditioned random levels (large multipliers) exceeds 1e-7.
//! Every level must agree within 1e-6 (1 + w), and 95 % of the hierarchies within 1e-7 (1 + w)
//! (measured: 492 of 500, worst 4.2e-7).

mod common;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_hqp::solver::{Settings, Status, Workspace};

#[test]
fn matches_clarabel_cascade_on_random_hierarchies() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x05ee_d4a9);
    let settings = Settings::default();
    let (mut checked, mut skipped, mut infeasible, mut loose) = (0, 0, 0, 0);
    let mut worst = 0.0f64;
    let mut case = 0;
    while checked < 500 && case < 800 {
        case += 1;
        let levels = common::random_hierarchy(&mut rng, 100, 30);
        let n = levels[0].n_vars();
        let mut ws = Workspace::new(n, &common::capacities(&levels));
        let sol = ws.solve(&levels, &settings).unwrap();
        assert_ne!(
            sol.status,
            Status::IterationLimit,
            "case {case}: iteration limit"
        );
        // clarabel sometimes stops at "almost solved" on these degenerate problems: retry with
        // another margin, and use only levels it reports solved.
        let reference = [1e-9, 1e-8, 3e-10]
            .iter()
            .find_map(|&margin| common::clarabel_cascade(&levels, margin));
        if matches!(sol.status, Status::Infeasible { .. }) {
            infeasible += 1;
            // Level 0 is infeasible exactly when clarabel finds a non-zero first-level violation.
            if let Some(r) = &reference {
                assert!(
                    r[0] > 1e-10,
                    "case {case}: status infeasible, clarabel w0 = {:e}",
                    r[0]
                );
            }
        }
        let Some(reference) = reference else {
            skipped += 1;
            continue;
        };
        checked += 1;
        let mut case_worst = 0.0f64;
        for (k, (ours, reference)) in sol.violations().zip(&reference).enumerate() {
            let err = (ours - reference) / (1.0 + reference);
            case_worst = case_worst.max(err.abs());
            assert!(
                err.abs() <= 1e-6,
                "case {case} (n = {n}, {} levels), level {k}: ours {ours:e}, clarabel {reference:e}",
                levels.len()
            );
        }
        if case_worst > 1e-7 {
            loose += 1;
            eprintln!("case {case}: worst relative difference {case_worst:e}");
        }
        worst = worst.max(case_worst);
    }
    eprintln!(
        "checked {checked}, clarabel failed {skipped}, infeasible first level {infeasible}, \
         beyond 1e-7: {loose}, worst relative difference {worst:e}"
    );
    assert!(checked >= 500, "clarabel failed on {skipped} cases");
    assert!(
        loose * 20 <= checked,
        "{loose} of {checked} cases differ by more than 1e-7"
    );
    assert!(
        infeasible > 20,
        "too few infeasible first levels: {infeasible}"
    );
}

#[path = "../benches/shared/problems.rs"]
mod problems;

/// The benchmark problems (a) and (b) against the clarabel cascade.
#[test]
fn benchmark_problems_match_clarabel_cascade() {
    for (name, levels) in [
        ("a", problems::tsid_shape(1)),
        ("b", problems::inverse_dynamics(2, 0.0)),
    ] {
        let mut ws = Workspace::new(levels[0].n_vars(), &problems::capacities(&levels));
        let sol = ws.solve(&levels, &Settings::default()).unwrap();
        assert_eq!(sol.status, Status::Optimal);
        // (b) is degenerate for an interior point method (clarabel stops at "almost solved"):
        // accept that, at a looser tolerance.
        let (reference, tol) = match common::clarabel_cascade(&levels, 1e-9) {
            Some(r) => (r, 1e-7),
            None => (
                common::clarabel_cascade_with(&levels, 1e-9, true).expect("clarabel almost solved"),
                1e-5,
            ),
        };
        for (k, (ours, r)) in sol.violations().zip(&reference).enumerate() {
            eprintln!("({name}) level {k}: ours {ours:e}, clarabel {r:e}");
            assert!((ours - r).abs() <= tol * (1.0 + r), "({name}) level {k}");
        }
    }
}
