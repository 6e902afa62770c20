//! One full control cycle of the stack on HRP-2 (nv = 36): dynamics update, contact and task
//! terms, assembly, HQP solve and torque. Levels [dynamics (+contacts), f⊥ ≥ 0 & friction,
//! CoM xy, waist z + roll + pitch, (swing foot), posture, regularisation].

#[path = "../tests/stack_common/mod.rs"]
mod stack_common;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_dynamics::RootJoint;
use sot_hqp::stack::{Formulation, StackSettings};
use stack_common::*;

fn cycle(c: &mut Criterion) {
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (q, mut v) = perturbed(&model, &q0, 0.01, 0.05, &mut rng);
    // The support feet do not move: keep the free-flyer at rest so the corner contacts are
    // consistent, as in a real double support.
    v[..6].fill(0.0);
    let mut group = c.benchmark_group("stack_cycle");
    for (case, support, swing) in [
        ("double_support_8_contacts", &FEET[..], None),
        ("single_support_swing", &["l_sole"][..], Some("r_sole")),
    ] {
        for f in [Formulation::Condensed, Formulation::Full] {
            let mut sot = walking_stack(
                &q,
                StackSettings::default().formulation(f),
                support,
                swing,
                Vector3::new(0.01, 0.01, 0.0),
            );
            sot.compute(0.0, &q, &v).unwrap();
            let name = format!(
                "{case}/{}",
                if f == Formulation::Full {
                    "full"
                } else {
                    "condensed"
                }
            );
            let mut t = 0.0;
            group.bench_function(&name, |b| {
                b.iter(|| {
                    t += 1e-6;
                    sot.compute(t, &q, &v).unwrap().tau[0]
                })
            });
            // Per-cycle times measured inside `compute` (min and median over 2000 cycles): on a
            // loaded machine the minimum is the least disturbed figure.
            let (mut total, mut solve) = (Vec::with_capacity(2000), Vec::with_capacity(2000));
            let mut last = None;
            for _ in 0..2000 {
                t += 1e-6;
                let out = sot.compute(t, &q, &v).unwrap();
                total.push(out.total_time.as_secs_f64() * 1e6);
                solve.push(out.solve_time.as_secs_f64() * 1e6);
                last = Some((out.status, out.iterations));
            }
            total.sort_by(f64::total_cmp);
            solve.sort_by(f64::total_cmp);
            eprintln!(
                "{name}: {:?}; cycle min {:.1} µs, median {:.1} µs; solve min {:.1} µs, median {:.1} µs",
                last.unwrap(),
                total[0],
                total[1000],
                solve[0],
                solve[1000]
            );
        }
    }
    group.finish();
}

criterion_group!(benches, cycle);
criterion_main!(benches);
