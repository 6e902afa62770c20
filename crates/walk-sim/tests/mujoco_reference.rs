//! walk-sim's contact-free dynamics against MuJoCo 4.0.1 on the HRP-2 URDF (fixtures from
//! scripts/reference/walk-sim/make_fixtures.py; no Python needed here).

use std::path::PathBuf;

use nalgebra::{DMatrix, UnitQuaternion};
use serde_json::Value;
use sot_dynamics::{Data, Model, RootJoint, algorithm};
use walk_sim::sim::{Integrator, SimSettings, Simulator};
use walk_sim::terrain::Terrain;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(root().join("datasets/fixtures/walk-sim/mujoco_hrp2.json"))
        .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Maps MuJoCo-ordered (q, v) to the model's order: (q index, v index) per fixture joint.
fn permutation(model: &Model, names: &[String]) -> Vec<(usize, usize)> {
    names
        .iter()
        .map(|n| {
            let j = model.joint_id(n).unwrap_or_else(|| panic!("joint {n}"));
            (model.idx_q(j), model.idx_v(j))
        })
        .collect()
}

fn to_model(
    perm: &[(usize, usize)],
    q: &[f64],
    v: &[f64],
    nq: usize,
    nv: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut qm = vec![0.0; nq];
    let mut vm = vec![0.0; nv];
    qm[..7].copy_from_slice(&q[..7]);
    vm[..6].copy_from_slice(&v[..6]);
    for (k, &(iq, iv)) in perm.iter().enumerate() {
        qm[iq] = q[7 + k];
        vm[iv] = v[6 + k];
    }
    (qm, vm)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + b.abs())
}

#[test]
fn mass_matrix_and_forward_dynamics_match_mujoco() {
    let fx = fixture();
    let names: Vec<String> = fx["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect();
    let model =
        Model::from_urdf_file(root().join("models/hrp2/hrp2.urdf"), RootJoint::FreeFlyer).unwrap();
    let perm = permutation(&model, &names);
    let (nq, nv) = (model.nq, model.nv);
    // MuJoCo dof index -> model dof index.
    let mut dof = (0..6).collect::<Vec<_>>();
    dof.extend(perm.iter().map(|p| p.1));
    let mut data = Data::new(&model);
    let (mut worst_m, mut worst_a) = (0.0_f64, 0.0_f64);
    for s in fx["states"].as_array().unwrap() {
        let (q, v) = to_model(&perm, &vec_of(&s["q"]), &vec_of(&s["v"]), nq, nv);
        let tau_mj = vec_of(&s["tau"]);
        let mut tau = vec![0.0; nv];
        for (k, &(_, iv)) in perm.iter().enumerate() {
            tau[iv] = tau_mj[k];
        }
        let m_ref = DMatrix::from_row_slice(nv, nv, &vec_of(&s["mass_matrix"]));
        algorithm::crba(&model, &mut data, &q).unwrap();
        for r in 0..nv {
            for c in 0..nv {
                worst_m = worst_m.max(rel(data.mass_matrix[(dof[r], dof[c])], m_ref[(r, c)]));
            }
        }
        let a_ref = vec_of(&s["a"]);
        let a = algorithm::aba(&model, &mut data, &q, &v, &tau)
            .unwrap()
            .clone();
        for r in 0..nv {
            worst_a = worst_a.max(rel(a[dof[r]], a_ref[r]));
        }
    }
    println!("vs MuJoCo: mass matrix {worst_m:.2e}, forward dynamics {worst_a:.2e} (relative)");
    assert!(worst_m < 1e-9, "mass matrix differs by {worst_m}");
    assert!(worst_a < 1e-8, "accelerations differ by {worst_a}");
}

#[test]
#[allow(clippy::needless_range_loop)]
fn contact_free_trajectory_matches_mujoco_rk4() {
    let fx = fixture();
    let names: Vec<String> = fx["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect();
    let settings = SimSettings::default()
        .joint_damping(false)
        .torque_limits(false)
        .integrator(Integrator::RungeKutta4);
    let mut sim = Simulator::from_urdf(
        root().join("models/hrp2/hrp2.urdf"),
        Terrain::by_name("flat", 0).unwrap(),
        settings,
    )
    .unwrap();
    let model = sim.model().clone();
    let perm = permutation(&model, &names);
    let traj = &fx["trajectory"];
    let (q0, v0) = to_model(
        &perm,
        &vec_of(&traj["q0"]),
        &vec_of(&traj["v0"]),
        model.nq,
        model.nv,
    );
    sim.set_state(&q0, &v0).unwrap();
    let tau_mj = vec_of(&traj["tau"]);
    let mut tau = vec![0.0; sim.n_actuated()];
    for (k, &(_, iv)) in perm.iter().enumerate() {
        tau[iv - 6] = tau_mj[k];
    }
    // The same trajectory at dt/4: an estimate of our own RK4 error at dt.
    let fine_settings = SimSettings::default()
        .joint_damping(false)
        .torque_limits(false)
        .integrator(Integrator::RungeKutta4)
        .dt(2.5e-4);
    let mut fine = Simulator::from_urdf(
        root().join("models/hrp2/hrp2.urdf"),
        Terrain::by_name("flat", 0).unwrap(),
        fine_settings,
    )
    .unwrap();
    fine.set_state(&q0, &v0).unwrap();
    let mut worst = 0.0_f64;
    for sample in traj["samples"].as_array().unwrap() {
        let step = sample["step"].as_u64().unwrap();
        while sim.steps() < step {
            sim.step(&tau).unwrap();
            assert_eq!(sim.num_contacts(), 0);
        }
        let (q, v) = to_model(
            &perm,
            &vec_of(&sample["q"]),
            &vec_of(&sample["v"]),
            model.nq,
            model.nv,
        );
        let mut err = 0.0_f64;
        for k in (0..3).chain(7..model.nq) {
            err = err.max((sim.q()[k] - q[k]).abs());
        }
        let qa = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            sim.q()[6],
            sim.q()[3],
            sim.q()[4],
            sim.q()[5],
        ));
        let qb = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]));
        err = err.max(qa.angle_to(&qb));
        for k in 0..model.nv {
            err = err.max(rel(sim.v()[k], v[k]));
        }
        while fine.steps() < 4 * step {
            fine.step(&tau).unwrap();
        }
        let mut own = 0.0_f64;
        for k in 0..model.nv {
            own = own.max(rel(sim.v()[k], fine.v()[k]));
        }
        for k in (0..3).chain(7..model.nq) {
            own = own.max((sim.q()[k] - fine.q()[k]).abs());
        }
        println!(
            "trajectory step {step}: max difference to MuJoCo RK4 {err:.2e}; own RK4 error estimate (vs dt/4) {own:.2e}"
        );
        // Two different RK4 schemes on the manifold (MuJoCo integrates the free joint with a
        // world-frame linear velocity): they agree to within their integration error.
        assert!(
            err <= 3.0 * own + 1e-9,
            "step {step}: {err} vs own error {own}"
        );
        worst = worst.max(err);
    }
    assert!(worst < 1e-5, "trajectory differs by {worst}");
}
