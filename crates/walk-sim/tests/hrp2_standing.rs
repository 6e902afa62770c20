//! HRP-2 standing for 10 s under a joint PD posture controller, on flat ground and on gravel:
//! it stays up and the feet drift by at most 2 mm.

use std::path::PathBuf;

use nalgebra::Vector3;
use sot_dynamics::{Data, Model, algorithm};
use walk_sim::sim::{SimSettings, Simulator};
use walk_sim::terrain::Terrain;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf")
}

/// HRP-2's half-sitting posture (legs bent, arms slightly open).
fn half_sitting(model: &Model) -> Vec<f64> {
    let mut q = sot_dynamics::configuration::neutral(model);
    let set = |q: &mut Vec<f64>, name: &str, value: f64| {
        let j = model.joint_id(name).expect(name);
        q[model.idx_q(j)] = value;
    };
    for side in ["R", "L"] {
        set(&mut q, &format!("{side}LEG_JOINT2"), -0.4538);
        set(&mut q, &format!("{side}LEG_JOINT3"), 0.8727);
        set(&mut q, &format!("{side}LEG_JOINT4"), -0.4189);
        set(&mut q, &format!("{side}ARM_JOINT0"), 0.2618);
        set(
            &mut q,
            &format!("{side}ARM_JOINT3"),
            -std::f64::consts::FRAC_PI_6,
        );
    }
    set(&mut q, "RARM_JOINT1", -0.1745);
    set(&mut q, "LARM_JOINT1", 0.1745);
    q
}

/// Joint PD gains scaled by the diagonal of the mass matrix (ω = 40 rad/s, ζ = 1).
fn gains(model: &Model, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut data = Data::new(model);
    algorithm::crba(model, &mut data, q).unwrap();
    let (w, z) = (40.0, 1.0);
    (6..model.nv)
        .map(|k| {
            let m = data.mass_matrix[(k, k)];
            (w * w * m, 2.0 * z * w * m)
        })
        .unzip()
}

fn stand(terrain: &str, seconds: f64) -> (f64, f64, f64, usize) {
    let terrain = Terrain::by_name(terrain, 3).unwrap();
    let mut sim = Simulator::from_urdf(urdf(), terrain, SimSettings::default()).unwrap();
    let model = sim.model().clone();
    let q_ref = half_sitting(&model);
    sim.set_state(&q_ref, &vec![0.0; model.nv]).unwrap();
    sim.place_on_ground().unwrap();
    let (kp, kd) = gains(&model, &q_ref);
    let na = sim.n_actuated();
    let mut tau = vec![0.0; na];
    let soles = |sim: &Simulator| -> Vec<Vector3<f64>> {
        ["r_sole", "l_sole"]
            .iter()
            .map(|f| sim.frame_placement(f).unwrap().translation.vector)
            .collect()
    };
    let initial = soles(&sim);
    let mut start = initial.clone();
    let mut max_contacts = 0;
    let steps = (seconds / sim.settings().dt).round() as usize;
    for i in 0..steps {
        let q = sim.q();
        let v = sim.v();
        for k in 0..na {
            tau[k] = kp[k] * (q_ref[7 + k] - q[7 + k]) - kd[k] * v[6 + k];
        }
        sim.step(&tau).unwrap();
        max_contacts = max_contacts.max(sim.num_contacts());
        if i == 199 {
            // Measure drift after the first 0.2 s of settling onto the ground.
            start = soles(&sim);
        }
    }
    let end = soles(&sim);
    let drift = start
        .iter()
        .zip(&end)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let drift0 = initial
        .iter()
        .zip(&end)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    println!("feet displacement from the initial placement (settling included): {drift0:.3e} m");
    let base_z = sim.q()[2];
    let forces: f64 = sim
        .foot_contacts()
        .iter()
        .map(|f| f.total_force_world().z)
        .sum();
    let weight = model.total_mass() * 9.81;
    println!(
        "standing: base z {base_z:.4} m, feet drift {drift:.3e} m, vertical contact force {forces:.1} N (weight {weight:.1} N), up to {max_contacts} contacts"
    );
    // Judge the whole 10 s, settling onto the stones included.
    (drift0.max(drift), base_z, forces / weight, max_contacts)
}

#[test]
fn hrp2_stands_10_s_on_flat_ground() {
    let (drift, base_z, force_ratio, _) = stand("flat", 10.0);
    assert!(drift <= 2e-3, "feet drift {drift}");
    assert!(base_z > 0.5, "fell: base at {base_z}");
    assert!(
        (force_ratio - 1.0).abs() < 0.02,
        "contact forces / weight = {force_ratio}"
    );
}

#[test]
fn hrp2_stands_10_s_on_gravel() {
    let (drift, base_z, force_ratio, contacts) = stand("gravel", 10.0);
    assert!(drift <= 2e-3, "feet drift {drift}");
    assert!(base_z > 0.5, "fell: base at {base_z}");
    assert!(
        (force_ratio - 1.0).abs() < 0.05,
        "contact forces / weight = {force_ratio}"
    );
    assert!(contacts >= 4);
}

#[test]
fn hrp2_stands_1_s_on_every_terrain() {
    for name in walk_sim::terrain::TERRAIN_NAMES {
        let (drift, base_z, ratio, contacts) = stand(name, 1.0);
        println!(
            "{name}: drift {drift:.2e} m, base z {base_z:.3}, force/weight {ratio:.3}, {contacts} contacts"
        );
        assert!(base_z > 0.5, "{name}: fell");
        assert!(contacts >= 4, "{name}: {contacts} contacts");
    }
}
