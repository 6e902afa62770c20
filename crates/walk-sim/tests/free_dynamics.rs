//! Contact-free dynamics of HRP-2: one step agrees with ABA; free tumbling conserves energy.

use std::path::PathBuf;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sot_dynamics::{Data, algorithm, configuration};
use walk_sim::sim::{Integrator, SimSettings, Simulator};
use walk_sim::terrain::Terrain;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf")
}

/// HRP-2 far above flat ground (no contact possible in 1 s) with a random state.
fn tumbling(settings: SimSettings, seed: u64) -> (Simulator, Vec<f64>, Vec<f64>) {
    let mut sim =
        Simulator::from_urdf(urdf(), Terrain::by_name("flat", 0).unwrap(), settings).unwrap();
    let model = sim.model().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut q = configuration::neutral(&model);
    q[2] = 50.0;
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize();
    let quat = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 0.7);
    q[3..7].copy_from_slice(&[quat.i, quat.j, quat.k, quat.w]);
    for qk in q.iter_mut().skip(7) {
        *qk = rng.random_range(-0.3..0.3);
    }
    let v: Vec<f64> = (0..model.nv).map(|_| rng.random_range(-1.0..1.0)).collect();
    sim.set_state(&q, &v).unwrap();
    (sim, q, v)
}

#[test]
fn one_contact_free_step_agrees_with_aba() {
    let settings = SimSettings::default()
        .joint_damping(false)
        .torque_limits(false)
        .integrator(Integrator::SemiImplicitEuler);
    let (mut sim, q, v) = tumbling(settings, 1);
    let model = sim.model().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let tau: Vec<f64> = (0..sim.n_actuated())
        .map(|_| rng.random_range(-20.0..20.0))
        .collect();
    let mut tau_full = vec![0.0; model.nv];
    tau_full[6..].copy_from_slice(&tau);
    let mut data = Data::new(&model);
    let a = algorithm::aba(&model, &mut data, &q, &v, &tau_full)
        .unwrap()
        .clone();
    sim.step(&tau).unwrap();
    let dt = sim.settings().dt;
    let mut err: f64 = 0.0;
    for k in 0..model.nv {
        let expected = v[k] + dt * a[k];
        err = err.max((sim.v()[k] - expected).abs() / (1.0 + expected.abs()));
    }
    let v_next: Vec<f64> = sim.v().iter().map(|x| x * dt).collect();
    let mut q_expected = vec![0.0; model.nq];
    configuration::integrate(&model, &q, &v_next, &mut q_expected).unwrap();
    let qerr = q_expected
        .iter()
        .zip(sim.q().iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("one step vs ABA: velocity error {err:.2e}, configuration error {qerr:.2e}");
    assert!(err < 1e-9, "v⁺ differs from v + dt·aba by {err}");
    assert!(qerr < 1e-12);
}

fn energy_drift(integrator: Integrator, seed: u64) -> f64 {
    let settings = SimSettings::default()
        .gravity(Vector3::zeros())
        .joint_damping(false)
        .torque_limits(false)
        .integrator(integrator);
    let (mut sim, _, _) = tumbling(settings, seed);
    let tau = vec![0.0; sim.n_actuated()];
    let e0 = sim.kinetic_energy();
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        sim.step(&tau).unwrap();
        assert_eq!(sim.num_contacts(), 0);
        worst = worst.max((sim.kinetic_energy() - e0).abs() / e0);
    }
    worst
}

#[test]
fn free_tumbling_conserves_energy_with_rk4() {
    for seed in [3, 4] {
        let rk4 = energy_drift(Integrator::RungeKutta4, seed);
        let euler = energy_drift(Integrator::SemiImplicitEuler, seed);
        println!("free tumbling 1 s, max |ΔE|/E0: RK4 {rk4:.2e}, semi-implicit Euler {euler:.2e}");
        assert!(rk4 <= 1e-4, "RK4 energy drift {rk4}");
    }
}
