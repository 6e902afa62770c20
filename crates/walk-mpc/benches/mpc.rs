//! QP build and solve per MPC iteration (N = 16, m = 2), warm, on the QPs of a steady walk.
//!
//! * `qp_build`: the QP of one iteration (H, g, A, bounds) from the generator's state.
//! * `qp_solve_*`: the 80 consecutive QPs of a walk at (0.2 m/s, 0.1 rad/s), in turn, with one
//!   solver instance (so each solve is warm-started from the previous QP, as in the loop).
//! * `mpc_iteration_closed_loop_*`: build + solve of the MPC iterations of a generator that
//!   keeps walking: only the ticks that run an iteration are timed (they include one
//!   control-rate interpolation, about 0.05 µs).
//! * `mpc_period_100_ticks`: one 0.1 s period at 1 kHz (1 iteration + 100 interpolations).
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use walk_mpc::solver::{ClarabelSolver, DualActiveSetSolver, HqpSolver};
use walk_mpc::*;

const COMMAND: VelocityCommand = VelocityCommand {
    vx: 0.2,
    vy: 0.0,
    omega: 0.1,
};

/// A generator on solver `S` walking for 3 s.
fn walking<S: SizedQpSolver>() -> HerdtMpc<S> {
    let mut pg = HerdtMpc::<S>::standing(WalkConfig::default(), 0.0, 0.0, 0.0).unwrap();
    pg.set_command(COMMAND).unwrap();
    for _ in 0..3050 {
        pg.tick().unwrap();
    }
    pg
}

/// The QPs of the 8 s after the first 3 s of the walk (80 iterations).
fn steady_walk_qps() -> Vec<QpProblem> {
    let mut probe = DefaultMpc::standing(WalkConfig::default(), 0.0, 0.0, 0.0).unwrap();
    probe.set_command(COMMAND).unwrap();
    let mut qps = Vec::new();
    let mut last = 0;
    for _ in 0..11000 {
        let it = probe.tick().unwrap().status.iterations;
        if it != last && probe.reference().time > 3.0 {
            qps.push(probe.last_qp().clone());
        }
        last = it;
    }
    qps
}

/// Total time of `iters` ticks that ran an MPC iteration (the ticks between are not timed).
fn time_iterations<S: QpSolver>(pg: &mut HerdtMpc<S>, iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut done = 0;
    while done < iters {
        let before = pg.reference().status.iterations;
        let t = Instant::now();
        let r = pg.tick().unwrap();
        let elapsed = t.elapsed();
        assert_eq!(r.status.qp.status, QpStatus::Solved);
        if r.status.iterations != before {
            total += elapsed;
            done += 1;
        }
    }
    total
}

fn bench(c: &mut Criterion) {
    let qps = steady_walk_qps();
    let (n, m) = WalkConfig::default().qp_dimensions();
    let mut g = c.benchmark_group("walk_mpc");
    let mut pg = walking::<solver::MpcSolver>();
    g.bench_function("qp_build", |b| b.iter(|| black_box(pg.build_qp().g[0])));
    let mut x = vec![0.0; n];
    let mut i = 0;
    let mut dual = DualActiveSetSolver::new(n, m);
    g.bench_function("qp_solve_dual_active_set", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(dual.solve(&qps[i], &mut x).unwrap())
        })
    });
    let mut cold = DualActiveSetSolver::new(n, m);
    cold.warm_start = false;
    g.bench_function("qp_solve_dual_active_set_cold", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(cold.solve(&qps[i], &mut x).unwrap())
        })
    });
    let mut hqp = HqpSolver::new(n, m);
    g.bench_function("qp_solve_hqp_warm", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(hqp.solve(&qps[i], &mut x).unwrap())
        })
    });
    let mut pd = walking::<DualActiveSetSolver>();
    g.bench_function("mpc_iteration_closed_loop_dual_active_set", |b| {
        b.iter_custom(|iters| time_iterations(&mut pd, iters))
    });
    let mut ph = walking::<HqpSolver>();
    g.bench_function("mpc_iteration_closed_loop_hqp", |b| {
        b.iter_custom(|iters| time_iterations(&mut ph, iters))
    });
    let mut clar = ClarabelSolver::default();
    g.bench_function("qp_solve_clarabel", |b| {
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(clar.solve(&qps[i], &mut x).unwrap())
        })
    });
    // One MPC period while walking with the default generator: 1 build + warm solve and 100
    // control ticks of interpolation.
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
