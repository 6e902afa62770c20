//! Benchmarks of issue 3: (a) the TSID solver-test shape, (b) a 4-level inverse-dynamics-shaped
//! problem, cold and warm, (c) 100 consecutive slowly changing (b) problems warm-started; the
//! clarabel cascade on the same data; and the dense-kernel choice (our HCOD vs nalgebra).

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "shared/problems.rs"]
mod problems;

use criterion::{Criterion, criterion_group, criterion_main};
use sot_hqp::solver::{Level, Settings, Workspace};
use std::hint::black_box;

fn bench_problem(c: &mut Criterion, name: &str, levels: &[Level]) {
    let n = levels[0].n_vars();
    let settings = Settings::default();
    let mut ws = Workspace::new(n, &problems::capacities(levels));
    let mut g = c.benchmark_group(name);
    g.bench_function("sot-hqp cold", |b| {
        b.iter(|| {
            ws.reset_warm_start();
            black_box(ws.solve(black_box(levels), &settings).unwrap().iterations)
        })
    });
    g.bench_function("sot-hqp warm (same data)", |b| {
        b.iter(|| black_box(ws.solve(black_box(levels), &settings).unwrap().iterations))
    });
    g.sample_size(10);
    g.bench_function("clarabel cascade", |b| {
        b.iter(|| black_box(common::clarabel_cascade(black_box(levels), 1e-9)))
    });
    g.finish();
}

/// Median of `reps` single calls of `f`, each timed alone (µs): the statistic of the DAQP
/// side-by-side (its C-side solve time per call), far less disturbed by a loaded machine than
/// criterion's batch means.
fn per_call_median(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let clock = std::time::Instant::now();
            f();
            clock.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[reps / 2]
}

fn per_call_report(a: &[Level], b: &[Level], seq: &[Vec<Level>]) {
    let settings = Settings::default();
    for (name, levels) in [("a_tsid_shape", a), ("b_inverse_dynamics", b)] {
        let mut ws = Workspace::new(levels[0].n_vars(), &problems::capacities(levels));
        let cold = per_call_median(300, || {
            ws.reset_warm_start();
            black_box(ws.solve(levels, &settings).unwrap().iterations);
        });
        let warm = per_call_median(300, || {
            black_box(ws.solve(levels, &settings).unwrap().iterations);
        });
        eprintln!("{name}: per-call median cold {cold:.1} µs, warm (same data) {warm:.1} µs");
    }
    // Three untimed passes first, for both settings alike (first touches of the workspace and
    // of the problems' data, and the machine's warm-up, would otherwise weigh on whichever is
    // timed first).
    let mut ws = Workspace::new(problems::NVAR, &problems::capacities(&seq[0]));
    for levels in seq.iter().cycle().take(3 * seq.len()) {
        black_box(ws.solve(levels, &settings).unwrap().iterations);
    }
    let mut k = 0;
    let warm = per_call_median(300, || {
        black_box(ws.solve(&seq[k % seq.len()], &settings).unwrap().iterations);
        k += 1;
    });
    eprintln!("c_sequence_100: per-call median warm {warm:.1} µs per solve (3 passes)");
    // The same with the data comparison off (every level is refilled with new data).
    let fresh = settings.clone().compare_level_data(false);
    let mut ws = Workspace::new(problems::NVAR, &problems::capacities(&seq[0]));
    for levels in seq.iter().cycle().take(3 * seq.len()) {
        black_box(ws.solve(levels, &fresh).unwrap().iterations);
    }
    let mut k = 0;
    let warm = per_call_median(300, || {
        black_box(ws.solve(&seq[k % seq.len()], &fresh).unwrap().iterations);
        k += 1;
    });
    eprintln!(
        "c_sequence_100: per-call median warm {warm:.1} µs per solve (3 passes), compare_level_data(false)"
    );
}

fn benches(c: &mut Criterion) {
    per_call_report(
        &problems::tsid_shape(1),
        &problems::inverse_dynamics(2, 0.0),
        &(0..100)
            .map(|s| problems::inverse_dynamics(2, 0.01 * s as f64))
            .collect::<Vec<_>>(),
    );
    bench_problem(c, "a_tsid_shape", &problems::tsid_shape(1));
    bench_problem(c, "b_inverse_dynamics", &problems::inverse_dynamics(2, 0.0));

    // (c): 100 consecutive problems (t = 0, 0.01, ...), solved in order with warm start; the
    // figure is per sequence (divide by 100 for one solve).
    let seq: Vec<Vec<Level>> = (0..100)
        .map(|s| problems::inverse_dynamics(2, 0.01 * s as f64))
        .collect();
    let settings = Settings::default();
    let mut ws = Workspace::new(problems::NVAR, &problems::capacities(&seq[0]));
    let mut g = c.benchmark_group("c_sequence_100");
    g.bench_function("sot-hqp warm", |b| {
        b.iter(|| {
            let mut it = 0;
            for levels in &seq {
                it += ws.solve(black_box(levels), &settings).unwrap().iterations;
            }
            black_box(it)
        })
    });
    g.bench_function("sot-hqp cold", |b| {
        let cold = Settings::default().warm_start(false);
        b.iter(|| {
            let mut it = 0;
            for levels in &seq {
                it += ws.solve(black_box(levels), &cold).unwrap().iterations;
            }
            black_box(it)
        })
    });
    g.finish();

    // Dense kernel choice: the 60 hard equalities of (b) alone (one row-pivoted LQ of 60 × 90
    // plus the triangular solve) against nalgebra's column-pivoted QR of the same 90 × 60 matrix.
    let b = problems::inverse_dynamics(2, 0.0);
    let hard = &b[..1];
    let mut ws = Workspace::new(problems::NVAR, &problems::capacities(hard));
    let at = nalgebra::DMatrix::from_fn(problems::NVAR, hard[0].rows(), |i, j| hard[0].row(j)[i]);
    let mut g = c.benchmark_group("kernel_60x90");
    g.bench_function("sot-hqp HCOD solve", |bch| {
        bch.iter(|| {
            ws.reset_warm_start();
            black_box(ws.solve(black_box(hard), &settings).unwrap().iterations)
        })
    });
    g.bench_function("nalgebra col_piv_qr", |bch| {
        bch.iter(|| black_box(black_box(at.clone()).col_piv_qr()))
    });
    g.bench_function("nalgebra qr", |bch| {
        bch.iter(|| black_box(black_box(at.clone()).qr()))
    });
    g.finish();
}

criterion_group!(hqp, benches);
criterion_main!(hqp);
