//! The control loop allocates nothing after setup: a counting global allocator around many
//! cycles of both formulations, with references, force ramps and targets changing.
#![cfg(feature = "stack")]

mod counting;
mod stack_common;

use counting::{allocations, counter_works};
use nalgebra::Vector3;
use sot_dynamics::RootJoint;
use sot_hqp::stack::{ComTask, Formulation, StackSettings};
use stack_common::*;

#[test]
fn control_cycles_allocate_nothing() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    assert!(counter_works());
    for f in [Formulation::Condensed, Formulation::Full] {
        for (support, swing) in [(&FEET[..], None), (&["l_sole"][..], Some("r_sole"))] {
            let mut sot = walking_stack(
                &q,
                StackSettings::default().formulation(f),
                support,
                swing,
                Vector3::zeros(),
            );
            sot.compute(0.0, &q, &v).unwrap();
            let c0 = sot.data().com;
            let ((), n) = allocations(|| {
                for i in 1..200 {
                    let t = i as f64 * 1e-3;
                    let com = sot.task_mut::<ComTask>("com").unwrap();
                    com.set_reference(
                        c0 + Vector3::new(0.01 * t, 0.0, 0.0),
                        Vector3::new(0.01, 0.0, 0.0),
                        Vector3::zeros(),
                    )
                    .unwrap();
                    if i == 100 {
                        sot.contact_mut("l_sole_c1")
                            .unwrap()
                            .ramp_max_normal_force(t, 0.05, 0.0)
                            .unwrap();
                    }
                    let out = sot.compute(t, &q, &v).unwrap();
                    assert!(out.tau.iter().all(|x| x.is_finite()));
                }
            });
            assert_eq!(n, 0, "{f:?} {support:?}: {n} allocations in 199 cycles");
            // Contacts change between cycles (may allocate); the cycles after do not.
            remove_foot(&mut sot, "l_sole");
            add_foot(&mut sot, "l_sole");
            let ((), n) = allocations(|| {
                for i in 200..250 {
                    sot.compute(i as f64 * 1e-3, &q, &v).unwrap();
                }
            });
            assert_eq!(
                n, 0,
                "{f:?} {support:?}: {n} allocations after a contact change"
            );
        }
    }
}
