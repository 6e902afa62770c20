//! One full control cycle of the stack on HRP-2 (nv = 36): dynamics update, contact and task
//! terms, assembly, HQP solve and torque. Levels [dynamics (+contacts), f⊥ ≥ 0 & friction,
//! CoM xy, waist z + roll + pitch, (swing foot), posture, regularisation].
//!
//! Every iteration is the next cycle of a recorded 1 kHz closed-loop motion (new q, v and CoM
//! reference each cycle, `stack_common::benchmark_motions`), so the solver sees changing data as
//! in a control loop; the sequence restarts at its end.

#[path = "../tests/stack_common/mod.rs"]
mod stack_common;

use criterion::{Criterion, criterion_group, criterion_main};
use sot_hqp::stack::{Formulation, StackSettings};
use stack_common::*;

fn cycle(c: &mut Criterion) {
    let (double, single) = benchmark_motions();
    let mut group = c.benchmark_group("stack_cycle");
    for (case, motion) in [
        ("double_support_8_contacts", &double),
        ("single_support_swing", &single),
    ] {
        for f in [Formulation::Condensed, Formulation::Full] {
            let mut sot = motion.stack(StackSettings::default().formulation(f));
            let n = motion.states.len();
            for k in 0..n {
                motion.cycle(&mut sot, k).unwrap();
            }
            let name = format!(
                "{case}/{}",
                if f == Formulation::Full {
                    "full"
                } else {
                    "condensed"
                }
            );
            let mut k = 0;
            group.bench_function(&name, |b| {
                b.iter(|| {
                    k = (k + 1) % n;
                    motion.cycle(&mut sot, k).unwrap().tau[0]
                })
            });
            // Per-cycle times measured inside `compute` over two passes of the motion: on a
            // loaded machine the median and minimum are less disturbed than criterion's batches.
            let (mut total, mut solve, mut iters) = (vec![], vec![], vec![]);
            for _ in 0..2 {
                for k in 0..n {
                    let out = motion.cycle(&mut sot, k).unwrap();
                    total.push(out.total_time.as_secs_f64() * 1e6);
                    solve.push(out.solve_time.as_secs_f64() * 1e6);
                    iters.push(out.iterations);
                }
            }
            for x in [&mut total, &mut solve] {
                x.sort_by(f64::total_cmp);
            }
            iters.sort();
            let m = total.len() / 2;
            eprintln!(
                "{name}: {n} states; cycle min {:.1} µs, median {:.1} µs, p90 {:.1} µs; \
                 solve min {:.1} µs, median {:.1} µs; iterations median {}, max {}",
                total[0],
                total[m],
                total[total.len() * 9 / 10],
                solve[0],
                solve[m],
                iters[m],
                iters[iters.len() - 1]
            );
        }
    }
    group.finish();
}

criterion_group!(benches, cycle);
criterion_main!(benches);
