//! The projected Gauss-Seidel contact solver against clarabel (frictionless and sticking
//! problems, where Coulomb's law and its convex relaxation coincide), and Coulomb's conditions
//! checked directly on random sliding problems.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use walk_sim::contact::{PgsSettings, SolveStatus, solve_pgs};

/// A Delassus matrix W = J M⁻¹ Jᵀ of `nc` contacts on a random 12-dof system.
fn delassus(rng: &mut ChaCha8Rng, nc: usize) -> DMatrix<f64> {
    let nv = 12;
    let a = DMatrix::from_fn(nv, nv, |_, _| rng.random_range(-1.0..1.0));
    let m = &a * a.transpose() + DMatrix::identity(nv, nv) * 0.5;
    let j = DMatrix::from_fn(3 * nc, nv, |_, _| rng.random_range(-1.0..1.0));
    let minv = m.try_inverse().unwrap();
    &j * minv * j.transpose()
}

fn clarabel_solve(w: &DMatrix<f64>, c: &DVector<f64>, mu: &[f64]) -> DVector<f64> {
    let n = w.nrows();
    let p_rows: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            (0..n)
                .map(|k| if k >= r { w[(r, k)] } else { 0.0 })
                .collect()
        })
        .collect();
    let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
    // A λ + s = 0 with s = (μ λn, λt1, λt2) in a second-order cone per contact; frictionless
    // contacts: λn ≥ 0 and λt = 0 (zero cone).
    let a_rows: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            (0..n)
                .map(|k| {
                    if k == r {
                        if r % 3 == 0 && mu[r / 3] > 0.0 {
                            -mu[r / 3]
                        } else {
                            -1.0
                        }
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let a = CscMatrix::from(a_rows.iter().map(|r| r.iter()));
    let cones: Vec<SupportedConeT<f64>> = mu
        .iter()
        .flat_map(|&m| {
            if m > 0.0 {
                vec![SupportedConeT::SecondOrderConeT(3)]
            } else {
                vec![
                    SupportedConeT::NonnegativeConeT(1),
                    SupportedConeT::ZeroConeT(2),
                ]
            }
        })
        .collect();
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .unwrap();
    let mut solver =
        DefaultSolver::new(&p, c.as_slice(), &a, &vec![0.0; n], &cones, settings).unwrap();
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "{:?}",
        solver.solution.status
    );
    DVector::from_column_slice(&solver.solution.x)
}

#[test]
fn pgs_matches_clarabel_on_sticking_and_frictionless_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut compared = 0;
    for trial in 0..60 {
        let nc = 1 + trial % 4;
        let w = delassus(&mut rng, nc);
        // Mostly pressing contacts (negative normal velocity) with a small tangential push.
        let c = DVector::from_fn(3 * nc, |r, _| {
            if r % 3 == 0 {
                rng.random_range(-1.0..0.3)
            } else {
                rng.random_range(-0.2..0.2)
            }
        });
        let frictionless = trial % 2 == 0;
        let mu: Vec<f64> = (0..nc)
            .map(|_| if frictionless { 0.0 } else { 2.0 })
            .collect();
        let reference = clarabel_solve(&w, &c, &mu);
        // Only sticking (or separated) reference solutions are Coulomb solutions.
        let sticking = (0..nc).all(|i| {
            let (n, t) = (
                reference[3 * i],
                (reference[3 * i + 1].powi(2) + reference[3 * i + 2].powi(2)).sqrt(),
            );
            frictionless || n < 1e-7 || t < 0.95 * mu[i] * n
        });
        if !sticking {
            continue;
        }
        let mut lambda = DVector::zeros(3 * nc);
        let status = solve_pgs(
            &w,
            &c,
            &mu,
            &mut lambda,
            &PgsSettings::default()
                .max_iterations(20_000)
                .tolerance(1e-13),
        );
        assert!(
            matches!(status, SolveStatus::Converged { .. }),
            "{status:?}"
        );
        let err = (&lambda - &reference).amax() / (1.0 + reference.amax());
        assert!(
            err < 1e-6,
            "trial {trial}: PGS differs from clarabel by {err}"
        );
        compared += 1;
    }
    assert!(compared >= 30, "only {compared} problems compared");
}

#[test]
fn pgs_satisfies_coulomb_conditions_on_sliding_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for trial in 0..50 {
        let nc = 1 + trial % 5;
        let w = delassus(&mut rng, nc);
        let c = DVector::from_fn(3 * nc, |r, _| {
            if r % 3 == 0 {
                rng.random_range(-1.0..0.2)
            } else {
                rng.random_range(-2.0..2.0)
            }
        });
        let mu: Vec<f64> = (0..nc).map(|_| rng.random_range(0.1..0.6)).collect();
        let mut lambda = DVector::zeros(3 * nc);
        let status = solve_pgs(
            &w,
            &c,
            &mu,
            &mut lambda,
            &PgsSettings::default()
                .max_iterations(50_000)
                .tolerance(1e-14),
        );
        if !matches!(status, SolveStatus::Converged { .. }) {
            // Gauss-Seidel need not converge on every Coulomb problem; the cases here do.
            panic!("trial {trial}: {status:?}");
        }
        let u = &w * &lambda + &c;
        let scale = 1.0 + u.amax() + lambda.amax();
        for i in 0..nc {
            let (ln, l1, l2) = (lambda[3 * i], lambda[3 * i + 1], lambda[3 * i + 2]);
            let (un, u1, u2) = (u[3 * i], u[3 * i + 1], u[3 * i + 2]);
            let lt = (l1 * l1 + l2 * l2).sqrt();
            let ut = (u1 * u1 + u2 * u2).sqrt();
            assert!(
                ln >= 0.0 && un >= -1e-8 * scale && (ln * un).abs() <= 1e-8 * scale,
                "Signorini violated"
            );
            assert!(
                lt <= mu[i] * ln * (1.0 + 1e-9) + 1e-12,
                "outside the friction cone"
            );
            if ut > 1e-7 * scale {
                // Sliding: maximal dissipation, λt = −μ λn uₜ/‖uₜ‖.
                assert!((lt - mu[i] * ln).abs() <= 1e-7 * scale);
                assert!(
                    (l1 * u2 - l2 * u1).abs() <= 1e-6 * scale * (lt + 1e-12)
                        && l1 * u1 + l2 * u2 <= 1e-9 * scale
                );
            }
        }
    }
}
