//! Parked contacts and tasks: out of the problem exactly as if removed, back exactly as if
//! added, moved to another point in place, and switched on and off without allocating.
#![cfg(feature = "stack")]

mod counting;
mod stack_common;

use counting::allocations;
use nalgebra::Vector3;
use sot_dynamics::RootJoint;
use sot_hqp::stack::{Formulation, PointContact, StackOfTasks, StackSettings};
use stack_common::*;

fn tau(sot: &mut StackOfTasks, q: &[f64], v: &[f64]) -> Vec<f64> {
    sot.compute(0.0, q, v).unwrap().tau.clone()
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= tol * (1.0 + x.abs()))
}

#[test]
fn parking_is_removing_without_allocating() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let shift = Vector3::new(0.02, 0.03, 0.0);
    for f in [Formulation::Condensed, Formulation::Full] {
        let settings = StackSettings::default().formulation(f);
        let both = tau(
            &mut walking_stack(&q, settings.clone(), &FEET, None, shift),
            &q,
            &v,
        );
        let left = tau(
            &mut walking_stack(&q, settings.clone(), &["l_sole"], None, shift),
            &q,
            &v,
        );
        assert!(!close(&both, &left, 1e-6), "{f:?}: the right foot matters");

        // The right foot's contacts registered parked: the left-foot problem.
        let mut sot = walking_stack(&q, settings.clone(), &["l_sole"], None, shift);
        for k in 1..=4 {
            let name = format!("r_sole_c{k}");
            let c = PointContact::new(&name, Vector3::zeros(), Vector3::z()).unwrap();
            sot.add_parked_contact(&name, c).unwrap();
            assert!(sot.is_contact_parked(&name) && !sot.has_contact(&name));
        }
        assert!(close(&tau(&mut sot, &q, &v), &left, 1e-9), "{f:?}: parked");
        // Unparked: the two-foot problem.
        for k in 1..=4 {
            sot.unpark_contact(&format!("r_sole_c{k}")).unwrap();
        }
        assert!(
            close(&tau(&mut sot, &q, &v), &both, 1e-8),
            "{f:?}: unparked"
        );
        // Parked again by prefix.
        assert_eq!(sot.park_contacts_with_prefix("r_sole_"), 4);
        assert!(
            close(&tau(&mut sot, &q, &v), &left, 1e-9),
            "{f:?}: parked again"
        );
        // A parked task is a removed task.
        let mut no_waist = walking_stack(&q, settings.clone(), &FEET, None, shift);
        no_waist.remove_task("waist").unwrap();
        let no_waist = tau(&mut no_waist, &q, &v);
        for k in 1..=4 {
            sot.unpark_contact(&format!("r_sole_c{k}")).unwrap();
        }
        sot.park_task("waist").unwrap();
        assert!(sot.is_task_parked("waist") && !sot.has_task("waist"));
        assert!(
            close(&tau(&mut sot, &q, &v), &no_waist, 1e-8),
            "{f:?}: task"
        );
        sot.unpark_task("waist").unwrap();
        assert!(
            close(&tau(&mut sot, &q, &v), &both, 1e-8),
            "{f:?}: task back"
        );

        // A contact moved in place is the contact created at that point.
        let p = Vector3::new(0.1, -0.05, 0.0);
        let mut created = walking_stack(&q, settings.clone(), &["l_sole"], None, shift);
        created
            .add_contact("r", PointContact::new("r_sole", p, Vector3::z()).unwrap())
            .unwrap();
        let created = tau(&mut created, &q, &v);
        let mut moved = walking_stack(&q, settings.clone(), &["l_sole"], None, shift);
        moved
            .add_parked_contact(
                "r",
                PointContact::new("r_sole", Vector3::zeros(), Vector3::z()).unwrap(),
            )
            .unwrap();
        moved.contact_mut("r").unwrap().set_point(p).unwrap();
        moved.unpark_contact("r").unwrap();
        assert!(
            close(&tau(&mut moved, &q, &v), &created, 1e-10),
            "{f:?}: set_point"
        );

        // Switching them on and off, once every size exists, allocates nothing.
        let ((), n) = allocations(|| {
            for round in 0..10 {
                sot.park_contacts_with_prefix("r_sole_");
                sot.park_task("waist").unwrap();
                sot.compute(1e-3 * round as f64, &q, &v).unwrap();
                for k in 1..=4 {
                    let name = ["r_sole_c1", "r_sole_c2", "r_sole_c3", "r_sole_c4"][k - 1];
                    let c = sot.contact_mut(name).unwrap();
                    c.set_point(Vector3::zeros()).unwrap();
                    c.set_max_normal_force(500.0).unwrap();
                    sot.unpark_contact(name).unwrap();
                }
                sot.unpark_task("waist").unwrap();
                sot.compute(1e-3 * round as f64 + 5e-4, &q, &v).unwrap();
            }
        });
        assert_eq!(n, 0, "{f:?}: {n} allocations switching contacts and tasks");
        // Unknown names are errors.
        assert!(sot.park_contact("nope").is_err() && sot.unpark_task("nope").is_err());
    }
}
