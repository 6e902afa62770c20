//! Bad input gives typed errors, never a panic.
#![cfg(feature = "stack")]

mod stack_common;

use nalgebra::Vector3;
use sot_dynamics::spatial::Se3;
use sot_dynamics::{DynamicsError, RootJoint};
use sot_hqp::stack::{
    Capacity, ComTask, FrameReference, FrameTask, InterpolationTask, PointContact, PostureTask,
    StackError, StackOfTasks, StackSettings, VerticalPointTask,
};
use stack_common::*;

fn stack() -> StackOfTasks {
    StackOfTasks::new(
        hrp2(RootJoint::FreeFlyer),
        Capacity::default(),
        StackSettings::default(),
    )
    .unwrap()
}

#[test]
fn unknown_frames_joints_and_bodies_are_named() {
    let mut sot = stack();
    let t = FrameTask::new("no_such_frame", [true; 6], 1.0, 1.0).unwrap();
    assert_eq!(
        sot.add_task("x", 0, t),
        Err(StackError::UnknownFrame("no_such_frame".into()))
    );
    let t = InterpolationTask::new("nope", [true; 6], 0.01).unwrap();
    assert!(matches!(
        sot.add_task("x", 0, t),
        Err(StackError::UnknownFrame(_))
    ));
    let c = PointContact::new("no_body", Vector3::zeros(), Vector3::z()).unwrap();
    assert_eq!(
        sot.add_contact("c", c),
        Err(StackError::UnknownFrame("no_body".into()))
    );
    let p = PostureTask::new(&["RLEG_JOINT0", "NOT_A_JOINT"], &[0.0, 0.0], 1.0, 1.0).unwrap();
    assert_eq!(
        sot.add_task("p", 0, p),
        Err(StackError::UnknownJoint("NOT_A_JOINT".into()))
    );
    let p = PostureTask::new(&["root_joint"], &[0.0], 1.0, 1.0).unwrap();
    assert_eq!(
        sot.add_task("p", 0, p),
        Err(StackError::NotOneDof("root_joint".into()))
    );
    // Nothing was added by the failed calls.
    assert_eq!(sot.task_names().count(), 0);
    assert_eq!(sot.contact_names().count(), 0);
}

#[test]
fn non_finite_references_and_state_are_rejected() {
    let mut com = ComTask::new([true; 3], 1.0, 1.0).unwrap();
    let nan = Vector3::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        com.set_reference(nan, Vector3::zeros(), Vector3::zeros()),
        Err(StackError::NonFinite { .. })
    ));
    let mut ft = FrameTask::new("BODY", [true; 6], 1.0, 1.0).unwrap();
    let mut pose = Se3::identity();
    pose.translation.y = f64::INFINITY;
    assert!(matches!(
        ft.set_reference(FrameReference::at_rest(pose)),
        Err(StackError::NonFinite { .. })
    ));
    let mut vz = VerticalPointTask::new("BODY", Vector3::zeros(), 1.0, 1.0).unwrap();
    assert!(vz.set_reference(f64::NAN, 0.0, 0.0).is_err());
    assert!(ComTask::new([true; 3], f64::NAN, 1.0).is_err());
    assert!(ComTask::new([true; 3], -1.0, 1.0).is_err());
    assert!(PointContact::new("BODY", Vector3::zeros(), Vector3::zeros()).is_err());
    assert!(
        PointContact::new("BODY", Vector3::zeros(), Vector3::z())
            .unwrap()
            .with_friction(-0.1, 4)
            .is_err()
    );
    assert!(InterpolationTask::new("BODY", [true; 6], 0.0).is_err());

    let mut sot = stack();
    let q = half_sitting(sot.model());
    let nv = sot.model().nv;
    let v = vec![0.0; nv];
    assert_eq!(
        sot.compute(0.0, &q[1..], &v).unwrap_err(),
        StackError::Dynamics(DynamicsError::DimensionMismatch {
            what: "q",
            expected: q.len(),
            got: q.len() - 1
        })
    );
    let mut vbad = v.clone();
    vbad[3] = f64::NAN;
    assert_eq!(
        sot.compute(0.0, &q, &vbad).unwrap_err(),
        StackError::Dynamics(DynamicsError::NonFinite {
            what: "v",
            index: 3
        })
    );
    assert!(matches!(
        sot.compute(f64::NAN, &q, &v),
        Err(StackError::NonFinite { .. })
    ));
}

#[test]
fn names_types_and_capacities_are_checked() {
    let cap = Capacity {
        max_contacts: 2,
        max_tasks: 2,
        max_task_levels: 1,
        ..Capacity::default()
    };
    let mut sot =
        StackOfTasks::new(hrp2(RootJoint::FreeFlyer), cap, StackSettings::default()).unwrap();
    let c = || PointContact::new("r_sole", Vector3::zeros(), Vector3::z()).unwrap();
    sot.add_contact("a", c()).unwrap();
    assert!(matches!(
        sot.add_contact("a", c()),
        Err(StackError::DuplicateName { .. })
    ));
    sot.add_contact("b", c()).unwrap();
    assert!(matches!(
        sot.add_contact("c", c()),
        Err(StackError::CapacityExceeded {
            what: "contacts",
            ..
        })
    ));
    let com = || ComTask::new([true; 3], 1.0, 1.0).unwrap();
    sot.add_task("com", 0, com()).unwrap();
    assert!(matches!(
        sot.add_task("com2", 1, com()),
        Err(StackError::CapacityExceeded {
            what: "task levels",
            ..
        })
    ));
    sot.add_task("com2", 0, com()).unwrap();
    assert!(matches!(
        sot.add_task("com3", 0, com()),
        Err(StackError::CapacityExceeded { what: "tasks", .. })
    ));
    assert!(matches!(
        sot.task_mut::<FrameTask>("com"),
        Err(StackError::WrongTaskType(_))
    ));
    assert!(matches!(
        sot.remove_task("none"),
        Err(StackError::UnknownName { what: "task", .. })
    ));
    assert!(matches!(
        sot.remove_contact("none"),
        Err(StackError::UnknownName {
            what: "contact",
            ..
        })
    ));
    assert!(
        StackOfTasks::new(
            hrp2(RootJoint::FreeFlyer),
            Capacity::default(),
            StackSettings::default().rank_tolerance(0.0)
        )
        .is_err()
    );
    // A task too large for its level.
    let small = Capacity {
        max_rows_per_task_level: 10,
        ..Capacity::default()
    };
    let mut sot =
        StackOfTasks::new(hrp2(RootJoint::FreeFlyer), small, StackSettings::default()).unwrap();
    let q = half_sitting(sot.model());
    let posture = PostureTask::all_joints(sot.model(), &q, 1.0, 1.0).unwrap();
    assert!(matches!(
        sot.add_task("posture", 0, posture),
        Err(StackError::CapacityExceeded { .. })
    ));
}

#[test]
fn contacts_are_removed_by_name_prefix() {
    let mut sot = stack();
    let c = |x: f64| PointContact::new("l_sole", Vector3::new(x, 0.0, 0.0), Vector3::z()).unwrap();
    sot.add_contact("l_sole/0", c(0.1)).unwrap();
    sot.add_contact("l_sole/1", c(-0.1)).unwrap();
    sot.add_contact("l_sole_x", c(0.0)).unwrap();
    sot.add_contact(
        "r/0",
        PointContact::new("r_sole", Vector3::zeros(), Vector3::z()).unwrap(),
    )
    .unwrap();
    assert_eq!(sot.remove_contacts_with_prefix("l_sole/"), 2);
    assert_eq!(sot.contact_names().collect::<Vec<_>>(), ["l_sole_x", "r/0"]);
    assert_eq!(sot.remove_contacts_with_prefix("l_sole/"), 0);
    // the names are free again
    sot.add_contact("l_sole/0", c(0.1)).unwrap();
}
