//! The control loop allocates nothing after setup: a counting global allocator around many
//! cycles of both formulations, with references, force ramps and targets changing.
#![cfg(feature = "stack")]

mod stack_common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use nalgebra::Vector3;
use sot_dynamics::RootJoint;
use sot_hqp::stack::{ComTask, Formulation, StackSettings};
use stack_common::*;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_cycles_allocate_nothing() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    // The counter counts.
    ARMED.store(true, Ordering::Relaxed);
    let probe = std::hint::black_box(vec![1u8; 16]);
    ARMED.store(false, Ordering::Relaxed);
    assert!(ALLOCS.load(Ordering::Relaxed) > 0 && probe.len() == 16);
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
            ALLOCS.store(0, Ordering::Relaxed);
            ARMED.store(true, Ordering::Relaxed);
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
            ARMED.store(false, Ordering::Relaxed);
            let n = ALLOCS.load(Ordering::Relaxed);
            assert_eq!(n, 0, "{f:?} {support:?}: {n} allocations in 199 cycles");
            // Contacts change between cycles (may allocate); the cycles after do not.
            remove_foot(&mut sot, "l_sole");
            add_foot(&mut sot, "l_sole");
            ARMED.store(true, Ordering::Relaxed);
            for i in 200..250 {
                sot.compute(i as f64 * 1e-3, &q, &v).unwrap();
            }
            ARMED.store(false, Ordering::Relaxed);
            let n = ALLOCS.load(Ordering::Relaxed);
            assert_eq!(
                n, 0,
                "{f:?} {support:?}: {n} allocations after a contact change"
            );
        }
    }
}
