//! QP build and solve per MPC iteration (N = 16, m = 2), warm, on the QPs of a steady walk.
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use walk_mpc::solver::{ClarabelSolver, DualActiveSetSolver, HqpSolver};
use walk_mpc::*;

/// A generator walking at 0.2 m/s for 3 s, and the QPs of its next 8 s (80 iterations).
fn steady_walk() -> (DefaultMpc, Vec<QpProblem>) {
    let mut pg = DefaultMpc::standing(WalkConfig::default(), 0.0, 0.0, 0.0).unwrap();
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.1)).unwrap();
    for _ in 0..3050 {
        pg.tick().unwrap();
    }
    let mut probe = DefaultMpc::standing(WalkConfig::default(), 0.0, 0.0, 0.0).unwrap();
    probe
        .set_command(VelocityCommand::new(0.2, 0.0, 0.1))
        .unwrap();
    let mut qps = Vec::new();
    let mut last = 0;
    for _ in 0..11000 {
        let it = probe.tick().unwrap().status.iterations;
        if it != last && probe.reference().time > 3.0 {
            qps.push(probe.last_qp().clone());
        }
        last = it;
    }
    (pg, qps)
}

fn bench(c: &mut Criterion) {
    let (mut pg, qps) = steady_walk();
    let (n, m) = WalkConfig::default().qp_dimensions();
    let mut g = c.benchmark_group("walk_mpc");
    g.bench_function("qp_build", |b| b.iter(|| black_box(pg.build_qp().g[0])));
    let mut hqp = HqpSolver::new(n, m);
    let mut x = vec![0.0; n];
    let mut i = 0;
    g.bench_function("qp_solve_hqp_warm", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(hqp.solve(&qps[i], &mut x).unwrap())
        })
    });
    let mut dual = DualActiveSetSolver::new(n, m);
    g.bench_function("qp_solve_dual_active_set", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(dual.solve(&qps[i], &mut x).unwrap())
        })
    });
    // Build + solve of one MPC iteration at a steady-walk state, for each runtime solver.
    let cfg = WalkConfig::default();
    let mut pd = HerdtMpc::new(cfg.clone(), DualActiveSetSolver::new(n, m), 0.0, 0.0, 0.0).unwrap();
    pd.set_command(VelocityCommand::new(0.2, 0.0, 0.1)).unwrap();
    for _ in 0..3050 {
        pd.tick().unwrap();
    }
    g.bench_function("mpc_iteration_dual_active_set", |b| {
        b.iter(|| pd.replan().unwrap())
    });
    g.bench_function("mpc_iteration_hqp", |b| b.iter(|| pg.replan().unwrap()));
    let mut clar = ClarabelSolver::default();
    g.bench_function("qp_solve_clarabel", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(clar.solve(&qps[i], &mut x).unwrap())
        })
    });
    // One MPC period while walking: 1 build + warm solve and 100 control ticks of
    // interpolation (the generator keeps walking across iterations).
    g.bench_function("mpc_period_100_ticks", |b| {
        b.iter(|| {
            for _ in 0..100 {
                black_box(pg.tick().unwrap());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
