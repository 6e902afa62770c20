//! The runtime solvers (dual active set, sot-hqp) against clarabel on the MPC's own QPs, warm
//! and cold, and closed-loop walks with them.
mod common;
use common::*;
use walk_mpc::solver::{ClarabelSolver, DualActiveSetSolver, HqpSolver, MpcSolver};
use walk_mpc::*;

/// QPs of a walk with starts, turns, a reversal and a stop.
fn collect_qps() -> Vec<QpProblem> {
    let mut pg = mpc_clarabel(WalkConfig::default());
    let mut qps = Vec::new();
    let mut last = 0;
    let schedule = [
        (0.0, VelocityCommand::new(0.3, 0.0, 0.0)),
        (3.0, VelocityCommand::new(0.1, 0.06, 0.25)),
        (6.0, VelocityCommand::new(-0.15, 0.0, 0.0)),
        (8.0, VelocityCommand::default()),
    ];
    for _ in 0..11000 {
        let t = pg.reference().time;
        for (ts, c) in schedule {
            if (t - ts).abs() < 1e-6 {
                pg.set_command(c).unwrap();
            }
        }
        let it = pg.tick().unwrap().status.iterations;
        if it != last {
            qps.push(pg.last_qp().clone());
            last = it;
        }
    }
    qps
}

#[test]
fn hqp_matches_clarabel_on_the_mpc_qps() {
    let (n, m) = WalkConfig::default().qp_dimensions();
    matches_clarabel(&mut HqpSolver::new(n, m));
}

#[test]
fn dual_active_set_matches_clarabel_on_the_mpc_qps() {
    let (n, m) = WalkConfig::default().qp_dimensions();
    matches_clarabel(&mut DualActiveSetSolver::new(n, m));
}

fn matches_clarabel(hqp: &mut impl QpSolver) {
    let qps = collect_qps();
    assert!(qps.len() > 100);
    let (n, m) = WalkConfig::default().qp_dimensions();
    assert_eq!((qps[0].n_vars(), qps[0].n_rows()), (n, m));
    let mut clar = ClarabelSolver::default();
    let (mut worst_x, mut worst_f, mut active) = (0.0f64, 0.0f64, 0usize);
    for qp in &qps {
        let mut xh = vec![0.0; n];
        let mut xc = vec![0.0; n];
        assert_eq!(hqp.solve(qp, &mut xh).unwrap().status, QpStatus::Solved);
        assert_eq!(clar.solve(qp, &mut xc).unwrap().status, QpStatus::Solved);
        assert!(qp.max_violation(&xh) < 1e-8, "{}", qp.max_violation(&xh));
        let (fh, fc) = (qp.objective(&xh), qp.objective(&xc));
        worst_f = worst_f.max((fh - fc) / fc.abs().max(1e-3));
        let dx = xh
            .iter()
            .zip(&xc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let scale = xc.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        worst_x = worst_x.max(dx / scale);
        // Count QPs with an active inequality, so that the comparison covers them.
        if (0..m).any(|i| {
            let ax: f64 = qp.a_row(i).iter().zip(&xc).map(|(a, b)| a * b).sum();
            (ax - qp.upper[i]).abs() < 1e-6
        }) {
            active += 1;
        }
    }
    // Strictly convex: one optimum; the active set is exact, the interior point within 1e-9.
    assert!(worst_f < 1e-7, "objective: hqp above clarabel by {worst_f}");
    assert!(worst_x < 1e-4, "solutions differ by {worst_x}");
    assert!(active > 10, "only {active} QPs with an active constraint");
}

#[test]
fn closed_loop_walks_with_hqp_and_dual_equal_the_walk_with_clarabel() {
    let cfg = WalkConfig::default();
    let mut a = mpc_clarabel(cfg.clone());
    let mut b = HerdtMpc::<HqpSolver>::standing(cfg.clone(), 0.0, 0.0, 0.0).unwrap();
    // The default generator runs the (warm-started) dual active set.
    let mut c = DefaultMpc::standing(cfg.clone(), 0.0, 0.0, 0.0).unwrap();
    assert!(matches!(c.solver_mut(), MpcSolver::DualActiveSet(_)));
    let cmd = VelocityCommand::new(0.25, 0.03, 0.15);
    a.set_command(cmd).unwrap();
    b.set_command(cmd).unwrap();
    c.set_command(cmd).unwrap();
    let mut worst = 0.0f64;
    let mut viol = f64::NEG_INFINITY;
    for _ in 0..12000 {
        let ra = *a.tick().unwrap();
        let rb = *b.tick().unwrap();
        let rc = *c.tick().unwrap();
        assert_eq!(rb.status.qp.status, QpStatus::Solved);
        assert_eq!(rc.status.qp.status, QpStatus::Solved);
        worst = worst.max(
            (ra.com.pos[0] - rc.com.pos[0])
                .abs()
                .max((ra.com.pos[1] - rc.com.pos[1]).abs()),
        );
        viol = viol.max(zmp_violation(&cfg, &rc));
        viol = viol.max(zmp_violation(&cfg, &rb));
        worst = worst.max(
            (ra.com.pos[0] - rb.com.pos[0])
                .abs()
                .max((ra.com.pos[1] - rb.com.pos[1]).abs()),
        );
        assert_eq!(ra.support.kind, rb.support.kind);
    }
    assert!(viol <= 1e-9, "{viol}");
    assert!(worst < 1e-5, "CoM paths differ by {worst} m");
}

#[test]
fn dual_active_set_refactors_when_the_hessian_changes_and_reports_infeasibility() {
    let qps = collect_qps();
    let (n, m) = WalkConfig::default().qp_dimensions();
    let mut warm = DualActiveSetSolver::new(n, m);
    let mut x = vec![0.0; n];
    warm.solve(&qps[10], &mut x).unwrap();
    // A QP whose whole Hessian differs (the cached factorisation must not be reused).
    let mut other = qps[20].clone();
    for (k, v) in other.h.iter_mut().enumerate() {
        let (i, j) = (k / n, k % n);
        *v *= 2.0;
        if i == j {
            *v += 1e-3;
        }
    }
    let mut xw = vec![0.0; n];
    let mut xf = vec![0.0; n];
    let mut xc = vec![0.0; n];
    assert_eq!(
        warm.solve(&other, &mut xw).unwrap().status,
        QpStatus::Solved
    );
    DualActiveSetSolver::new(n, m)
        .solve(&other, &mut xf)
        .unwrap();
    ClarabelSolver::default().solve(&other, &mut xc).unwrap();
    for i in 0..n {
        assert!((xw[i] - xf[i]).abs() < 1e-12 && (xw[i] - xc[i]).abs() < 1e-5);
    }
    // Contradictory bounds on one footstep coordinate: infeasible, reported as a status.
    let mut bad = qps[5].clone();
    let f = 2 * WalkConfig::default().horizon;
    let row = bad.n_rows() - 1;
    for v in &mut bad.a[row * n..(row + 1) * n] {
        *v = 0.0;
    }
    bad.a[row * n + f] = 1.0;
    bad.lower[row] = 100.0;
    bad.upper[row] = 100.0;
    let mut r2 = bad.clone();
    let row2 = row - 1;
    for v in &mut r2.a[row2 * n..(row2 + 1) * n] {
        *v = 0.0;
    }
    r2.a[row2 * n + f] = 1.0;
    r2.lower[row2] = f64::NEG_INFINITY;
    r2.upper[row2] = 0.0;
    let out = warm.solve(&r2, &mut xw).unwrap();
    assert_eq!(out.status, QpStatus::Infeasible);
    let out = ClarabelSolver::default().solve(&r2, &mut xc).unwrap();
    assert_eq!(out.status, QpStatus::Infeasible);
}

#[test]
fn warm_started_dual_active_set_equals_the_cold_one_in_any_order() {
    // The warm start re-imposes the previous QP's active set: right after a similar QP it saves
    // iterations, after an unrelated one it must be undone. Consecutive, reversed and strided
    // orders all give the cold solution (one optimum: H is positive definite).
    let qps = collect_qps();
    let (n, m) = WalkConfig::default().qp_dimensions();
    let mut cold = DualActiveSetSolver::new(n, m);
    cold.warm_start = false;
    let k = qps.len();
    let orders: [Vec<usize>; 3] = [
        (0..k).collect(),
        (0..k).rev().collect(),
        (0..k).map(|i| (i * 37) % k).collect(),
    ];
    let (mut warm_iterations, mut cold_iterations) = (0, 0);
    for (o, order) in orders.iter().enumerate() {
        let mut warm = DualActiveSetSolver::new(n, m);
        for &i in order {
            let (mut xw, mut xc) = (vec![0.0; n], vec![0.0; n]);
            let ow = warm.solve(&qps[i], &mut xw).unwrap();
            let oc = cold.solve(&qps[i], &mut xc).unwrap();
            assert_eq!(ow.status, QpStatus::Solved);
            assert_eq!(oc.status, QpStatus::Solved);
            let scale = xc.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            for j in 0..n {
                assert!((xw[j] - xc[j]).abs() < 1e-9 * scale, "order {o}, QP {i}");
            }
            if o == 0 {
                warm_iterations += ow.iterations;
                cold_iterations += oc.iterations;
            }
        }
    }
    // Hessians that change from the first row every fifth QP, with a coupling between the x and
    // y jerks that fills zeros of L⁻¹ (the cached factor and its zero profile are rebuilt, then
    // reused from the footstep rows again), against a fresh solver.
    let mut warm = DualActiveSetSolver::new(n, m);
    for (i, qp) in qps.iter().enumerate() {
        let mut qp = qp.clone();
        if i % 5 == 0 {
            for a in 0..n {
                qp.h[a * n + a] *= 1.0 + 1e-3 * (a + 1) as f64;
            }
            // + ε u uᵀ with u = e_1 + e_{N+1} (positive semidefinite: H stays definite).
            let (a, b) = (1, WalkConfig::default().horizon + 1);
            let e = 0.1 * qp.h[a * n + a];
            for (r, c) in [(a, a), (a, b), (b, a), (b, b)] {
                qp.h[r * n + c] += e;
            }
        }
        let (mut xw, mut xf) = (vec![0.0; n], vec![0.0; n]);
        assert_eq!(warm.solve(&qp, &mut xw).unwrap().status, QpStatus::Solved);
        assert_eq!(
            DualActiveSetSolver::new(n, m)
                .solve(&qp, &mut xf)
                .unwrap()
                .status,
            QpStatus::Solved
        );
        let scale = xf.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        for j in 0..n {
            assert!(
                (xw[j] - xf[j]).abs() < 1e-9 * scale,
                "perturbed sequence, QP {i}"
            );
        }
    }
    // In walking order the warm start does strictly less work.
    assert!(
        2 * warm_iterations < cold_iterations,
        "{warm_iterations} vs {cold_iterations}"
    );
    // And an explicit reset makes the next solve cold.
    let mut s = DualActiveSetSolver::new(n, m);
    let mut x = vec![0.0; n];
    s.solve(&qps[40], &mut x).unwrap();
    s.reset_warm_start();
    let a = s.solve(&qps[41], &mut x).unwrap().iterations;
    let b = cold.solve(&qps[41], &mut x).unwrap().iterations;
    assert_eq!(a, b);
}

#[test]
fn default_mpc_keeps_an_explicit_hqp_solver() {
    let cfg = WalkConfig::default();
    let (n, m) = cfg.qp_dimensions();
    let (l, r) = (
        FootPose::new(0.0, 0.1, 0.0, 0.0),
        FootPose::new(0.0, -0.1, 0.0, 0.0),
    );
    let mut a = DefaultMpc::with_feet(cfg.clone(), HqpSolver::new(n, m), l, r).unwrap();
    let mut b = DefaultMpc::with_feet(cfg.clone(), DualActiveSetSolver::new(n, m), l, r).unwrap();
    assert_eq!(a.solver_mut().name(), "sot-hqp");
    assert_eq!(b.solver_mut().name(), "dual-active-set");
    let cmd = VelocityCommand::new(0.2, 0.0, 0.1);
    a.set_command(cmd).unwrap();
    b.set_command(cmd).unwrap();
    for _ in 0..4000 {
        let (ra, rb) = (*a.tick().unwrap(), *b.tick().unwrap());
        assert!((ra.com.pos[0] - rb.com.pos[0]).abs() < 1e-6);
        assert!((ra.com.pos[1] - rb.com.pos[1]).abs() < 1e-6);
    }
}
