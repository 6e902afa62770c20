//! Per-call timings of the QP build and of each solver on the QPs of a steady walk, the same
//! QPs that `export_qps` writes for DAQP and quadprog, and of whole MPC iterations (build +
//! warm solve) of a generator that keeps walking. Per-call medians (like the Python
//! side-by-side, which times each call) are robust to a loaded machine, where criterion's
//! batch means also count the time the process waits for a CPU.
//!
//! ```sh
//! cargo run --release -p walk-mpc --example qp_timing
//! ```
use std::time::Instant;
use walk_mpc::solver::{ClarabelSolver, DualActiveSetSolver, HqpSolver};
use walk_mpc::*;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    1e6 * v[v.len() / 2]
}

fn time_solver(name: &str, s: &mut impl QpSolver, qps: &[QpProblem], reps: usize) {
    let n = qps[0].n_vars();
    let mut x = vec![0.0; n];
    let mut all = Vec::with_capacity(reps * qps.len());
    for _ in 0..reps {
        for q in qps {
            let t = Instant::now();
            let out = s.solve(q, &mut x).unwrap();
            all.push(t.elapsed().as_secs_f64());
            assert_eq!(out.status, QpStatus::Solved);
        }
    }
    println!("{name:<28} per-call median {:>9.2} us", median(all));
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = WalkConfig::default();
    let (n, m) = cfg.qp_dimensions();
    let mut pg = DefaultMpc::standing(cfg.clone(), 0.0, 0.0, 0.0)?;
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.1))?;
    let mut qps = Vec::new();
    let mut last = 0;
    for _ in 0..11000 {
        let it = pg.tick()?.status.iterations;
        if it != last && pg.reference().time > 3.0 {
            qps.push(pg.last_qp().clone());
        }
        last = it;
    }
    println!(
        "{} QPs ({n} variables, {m} rows) of a walk at (0.2 m/s, 0.1 rad/s)",
        qps.len()
    );
    let mut build = Vec::new();
    for _ in 0..2000 {
        let t = Instant::now();
        std::hint::black_box(pg.build_qp());
        build.push(t.elapsed().as_secs_f64());
    }
    println!(
        "{:<28} per-call median {:>9.2} us",
        "QP build",
        median(build)
    );
    time_solver(
        "dual active set (warm)",
        &mut DualActiveSetSolver::new(n, m),
        &qps,
        200,
    );
    let mut cold = DualActiveSetSolver::new(n, m);
    cold.warm_start = false;
    time_solver("dual active set (cold)", &mut cold, &qps, 200);
    time_solver("sot-hqp (two levels)", &mut HqpSolver::new(n, m), &qps, 20);
    time_solver("clarabel", &mut ClarabelSolver::default(), &qps, 3);
    time_iterations(
        "iteration, dual active set",
        HerdtMpc::<DualActiveSetSolver>::standing(cfg.clone(), 0.0, 0.0, 0.0)?,
        4000,
    )?;
    time_iterations(
        "iteration, sot-hqp",
        HerdtMpc::<HqpSolver>::standing(cfg, 0.0, 0.0, 0.0)?,
        1000,
    )?;
    Ok(())
}

/// Build + solve of each MPC iteration of a generator walking at the same command (the tick
/// that runs the iteration is timed; it includes one interpolation, about 0.05 us).
fn time_iterations<S: QpSolver>(
    name: &str,
    mut pg: HerdtMpc<S>,
    count: usize,
) -> Result<(), WalkError> {
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.1))?;
    for _ in 0..3050 {
        pg.tick()?;
    }
    let mut all = Vec::with_capacity(count);
    while all.len() < count {
        let before = pg.reference().status.iterations;
        let t = Instant::now();
        let r = pg.tick()?;
        let dt = t.elapsed().as_secs_f64();
        assert_eq!(r.status.qp.status, QpStatus::Solved);
        if r.status.iterations != before {
            all.push(dt);
        }
    }
    println!("{name:<28} per-call median {:>9.2} us", median(all));
    Ok(())
}
