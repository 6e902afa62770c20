//! Bad input is a typed error; a non-finite state stops the simulation with a report.

use std::path::PathBuf;

use sot_dynamics::{Model, RootJoint};
use walk_sim::error::SimError;
use walk_sim::sim::{SimSettings, Simulator};
use walk_sim::terrain::Terrain;

fn urdf_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf")
}

fn hrp2() -> Simulator {
    Simulator::from_urdf(
        urdf_path(),
        Terrain::by_name("flat", 0).unwrap(),
        SimSettings::default(),
    )
    .unwrap()
}

#[test]
fn nan_torque_and_wrong_length_are_rejected() {
    let mut sim = hrp2();
    let mut tau = vec![0.0; sim.n_actuated()];
    tau[4] = f64::NAN;
    assert!(matches!(
        sim.step(&tau),
        Err(SimError::NonFiniteInput {
            what: "tau",
            index: 4,
            ..
        })
    ));
    assert!(matches!(
        sim.step(&[0.0; 3]),
        Err(SimError::DimensionMismatch {
            what: "tau",
            got: 3,
            ..
        })
    ));
    let q = vec![f64::INFINITY; sim.model().nq];
    let v = vec![0.0; sim.model().nv];
    assert!(matches!(
        sim.set_state(&q, &v),
        Err(SimError::NonFiniteInput { what: "q", .. })
    ));
    // Nothing was stepped.
    assert_eq!(sim.steps(), 0);
}

#[test]
fn model_without_foot_collision_is_rejected() {
    let xml = std::fs::read_to_string(urdf_path()).unwrap();
    // Drop the collision element of the right foot link.
    let start = xml.find("<link name=\"RLEG_LINK5\">").unwrap();
    let c0 = start + xml[start..].find("<collision>").unwrap();
    let c1 = c0 + xml[c0..].find("</collision>").unwrap() + "</collision>".len();
    let stripped = format!("{}{}", &xml[..c0], &xml[c1..]);
    let model = Model::from_urdf_str(&stripped, RootJoint::FreeFlyer).unwrap();
    let err = Simulator::new(
        model,
        Terrain::by_name("flat", 0).unwrap(),
        SimSettings::default(),
    )
    .err()
    .unwrap();
    assert!(
        matches!(&err, SimError::MissingFootCollision(f) if f == "r_sole"),
        "{err}"
    );
}

#[test]
fn unknown_foot_frame_and_bad_settings_are_rejected() {
    let model = Model::from_urdf_file(urdf_path(), RootJoint::FreeFlyer).unwrap();
    let flat = || Terrain::by_name("flat", 0).unwrap();
    let feet = vec![walk_sim::sim::FootSpec {
        name: "x".into(),
        sole_frame: "no_such_sole".into(),
    }];
    assert!(matches!(
        Simulator::new(model.clone(), flat(), SimSettings::default().feet(feet)),
        Err(SimError::UnknownFoot(_))
    ));
    assert!(matches!(
        Simulator::new(model.clone(), flat(), SimSettings::default().dt(-1.0)),
        Err(SimError::InvalidSetting { name: "dt", .. })
    ));
    assert!(matches!(
        Simulator::new(model, flat(), SimSettings::default().friction(f64::NAN)),
        Err(SimError::InvalidSetting {
            name: "friction",
            ..
        })
    ));
    assert!(matches!(
        Simulator::from_urdf("/nonexistent.urdf", flat(), SimSettings::default()),
        Err(SimError::Model(_))
    ));
}

#[test]
fn non_finite_state_stops_the_simulation_with_a_report() {
    let mut sim = hrp2();
    let mut q = sot_dynamics::configuration::neutral(sim.model());
    q[2] = 10.0;
    let mut v = vec![0.0; sim.model().nv];
    // A finite but absurd spin: the gyroscopic terms overflow within a step.
    v[3] = 1e200;
    v[4] = -1e200;
    sim.set_state(&q, &v).unwrap();
    let tau = vec![0.0; sim.n_actuated()];
    let err = sim.step(&tau).expect_err("must diverge");
    let SimError::Diverged { step, report, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!(*step, 0);
    assert!(
        report.contains("not finite") || report.contains("non-finite"),
        "{report}"
    );
    println!("{err}");
    // The state is the last finite one, and the simulator stays stopped.
    assert!(sim.q().iter().all(|x| x.is_finite()));
    assert!(matches!(sim.step(&tau), Err(SimError::Diverged { .. })));
    // set_state restarts it.
    let q0 = sot_dynamics::configuration::neutral(sim.model());
    sim.set_state(&q0, &vec![0.0; sim.model().nv]).unwrap();
    sim.step(&tau).unwrap();
}

#[test]
fn simulator_and_terrain_can_move_between_threads() {
    fn is_send<T: Send>() {}
    fn is_sync<T: Sync>() {}
    is_send::<Simulator>();
    is_send::<Terrain>();
    is_sync::<Terrain>();
}
