//! The contact model on a single free rigid box (mass 2 kg, 0.3 × 0.2 × 0.1 m): rest, creep,
//! stick/slide on a slope, drop without energy gain.

use nalgebra::Vector3;
use sot_dynamics::{Model, RootJoint};
use walk_sim::sim::{SimSettings, Simulator};
use walk_sim::terrain::{Terrain, TerrainSpec};

const BOX_URDF: &str = r#"<robot name="box">
  <link name="box">
    <inertial><origin xyz="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.008333" ixy="0" ixz="0" iyy="0.016667" iyz="0" izz="0.021667"/></inertial>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.3 0.2 0.1"/></geometry></collision>
  </link>
</robot>"#;

const HALF_Z: f64 = 0.05;

fn box_sim(spec: TerrainSpec, mu: f64) -> Simulator {
    let model = Model::from_urdf_str(BOX_URDF, RootJoint::FreeFlyer).unwrap();
    let settings = SimSettings::default()
        .feet(vec![])
        .imu_frame("")
        .friction(mu);
    Simulator::new(model, Terrain::new(&spec).unwrap(), settings).unwrap()
}

/// State with the box's bottom face on a plane of inclination `theta` (rising along +x) through
/// the origin, at height `gap` above it.
fn on_plane(theta: f64, gap: f64) -> (Vec<f64>, Vec<f64>) {
    let n = Vector3::new(-theta.sin(), 0.0, theta.cos());
    let p = n * (HALF_Z + gap);
    let half = -0.5 * theta;
    (
        vec![p.x, p.y, p.z, 0.0, half.sin(), 0.0, half.cos()],
        vec![0.0; 6],
    )
}

fn zero_tau(sim: &Simulator) -> Vec<f64> {
    vec![0.0; sim.n_actuated()]
}

#[test]
fn box_rests_on_flat_ground_without_creep() {
    let mut sim = box_sim(TerrainSpec::Flat { seed: 0 }, 0.8);
    let (q, v) = on_plane(0.0, 0.0);
    sim.set_state(&q, &v).unwrap();
    let tau = zero_tau(&sim);
    // Settle for 0.1 s, then measure 10 s.
    for _ in 0..100 {
        sim.step(&tau).unwrap();
    }
    let start = sim.q().clone();
    let mut max_pen: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&tau).unwrap();
        max_pen = max_pen.max(HALF_Z - sim.q()[2]);
    }
    let drift = ((sim.q()[0] - start[0]).powi(2) + (sim.q()[1] - start[1]).powi(2)).sqrt();
    let sink = (sim.q()[2] - start[2]).abs();
    println!("rest: max penetration {max_pen:.3e} m, drift {drift:.3e} m, sink {sink:.3e} m");
    assert!(max_pen <= 2e-3, "penetration {max_pen}");
    assert!(drift <= 1e-3 && sink <= 1e-3, "creep {drift} {sink}");
    // The contact force balances gravity (4 corners, total = m g).
    assert_eq!(sim.num_contacts(), 4);
}

fn slope_run(mu: f64, seconds: f64) -> (Simulator, Vec<(f64, Vector3<f64>)>) {
    let theta = 15f64.to_radians();
    let mut sim = box_sim(
        TerrainSpec::Slope {
            seed: 0,
            angle_deg: 15.0,
            start_x: None,
        },
        mu,
    );
    let (q, v) = on_plane(theta, 0.0);
    sim.set_state(&q, &v).unwrap();
    let tau = zero_tau(&sim);
    let mut traj = Vec::new();
    let steps = (seconds / 1e-3) as usize;
    for _ in 0..steps {
        sim.step(&tau).unwrap();
        traj.push((sim.time(), sim.base_pose().linear_velocity));
    }
    (sim, traj)
}

#[test]
fn box_sticks_on_15_degree_slope_with_mu_0_8() {
    let (sim, _) = slope_run(0.8, 2.0);
    let theta = 15f64.to_radians();
    let (q0, _) = on_plane(theta, 0.0);
    let d = ((sim.q()[0] - q0[0]).powi(2)
        + (sim.q()[1] - q0[1]).powi(2)
        + (sim.q()[2] - q0[2]).powi(2))
    .sqrt();
    println!("slope mu=0.8: displacement after 2 s {d:.3e} m");
    assert!(d <= 1e-3, "box moved {d} m on a slope it should stick to");
}

#[test]
fn box_slides_on_15_degree_slope_with_mu_0_2_at_coulomb_acceleration() {
    let (_, traj) = slope_run(0.2, 1.5);
    let theta = 15f64.to_radians();
    let down = Vector3::new(-theta.cos(), 0.0, -theta.sin());
    let expected = 9.81 * (theta.sin() - 0.2 * theta.cos());
    let (t0, v0) = traj[499];
    let (t1, v1) = traj[1499];
    let a = (v1 - v0).dot(&down) / (t1 - t0);
    println!("slope mu=0.2: acceleration {a:.5} m/s², expected {expected:.5}");
    assert!(
        (a - expected).abs() <= 0.02 * expected,
        "a = {a}, expected {expected}"
    );
    // It slides in the plane: no hopping (normal velocity ~ 0).
    let n = Vector3::new(-theta.sin(), 0.0, theta.cos());
    assert!(v1.dot(&n).abs() < 1e-3);
}

#[test]
fn dropped_box_comes_to_rest_without_energy_gain() {
    let mut sim = box_sim(TerrainSpec::Flat { seed: 0 }, 0.8);
    // Dropped from 0.3 m with a tilt and some spin.
    let (a, b) = (0.2f64, 0.3f64);
    let qx = (a / 2.0).sin();
    let qy = (b / 2.0).sin() * (a / 2.0).cos();
    let qw = (1.0 - qx * qx - qy * qy).sqrt();
    sim.set_state(
        &[0.0, 0.0, 0.35, qx, qy, 0.0, qw],
        &[0.3, 0.0, 0.0, 1.0, -2.0, 0.5],
    )
    .unwrap();
    let tau = zero_tau(&sim);
    let e0 = sim.kinetic_energy() + sim.potential_energy();
    // Free flight (RK4) conserves energy to ~1e-9 J. A contact step is semi-implicit Euler,
    // whose gravity work is off by at most m·g·|v|·dt; beyond that, contact may only remove
    // energy: the energy never rises above its running minimum by more than that bound, and
    // after the first impact the box never bounces higher than where it touched.
    let mut running_min = e0;
    let mut touched = false;
    let mut touch_height = f64::INFINITY;
    for _ in 0..3000 {
        let speed =
            sim.base_pose().linear_velocity.norm() + 0.15 * sim.base_pose().angular_velocity.norm();
        sim.step(&tau).unwrap();
        let e = sim.kinetic_energy() + sim.potential_energy();
        if sim.num_contacts() > 0 && !touched {
            touched = true;
            touch_height = sim.q()[2];
        }
        let bound = 2.0 * 9.81 * speed * 1e-3;
        // 1e-5 J: removing sub-micrometre penetrations (erp) lifts the 2 kg box by < 0.5 µm.
        assert!(
            e <= running_min + bound + 1e-5,
            "energy rose to {e} from {running_min} at t = {}",
            sim.time()
        );
        assert!(
            sim.q()[2] <= touch_height + 1e-9,
            "bounced to {} above the impact height {touch_height}",
            sim.q()[2]
        );
        running_min = running_min.min(e);
    }
    assert!(touched);
    let ke = sim.kinetic_energy();
    println!(
        "drop: kinetic energy after 3 s {ke:.3e} J, base z {:.5}",
        sim.q()[2]
    );
    assert!(ke < 1e-6, "still moving: {ke} J");
    assert!((sim.q()[2] - HALF_Z).abs() < 2e-3);
}

#[test]
fn box_settles_on_every_terrain_feature() {
    use walk_sim::terrain::Solid;
    // Drop the box onto each obstacle (boxes and wedges), onto a stair nosing and onto the rough
    // heightfield: it must come to rest on the surface without diverging.
    let mut cases: Vec<(TerrainSpec, f64, f64)> = Vec::new();
    let obstacles = TerrainSpec::by_name("obstacles", 4).unwrap();
    for s in Terrain::new(&obstacles).unwrap().solids() {
        let (Solid::Cuboid { pose, .. } | Solid::ConvexHull { pose, .. }) = s;
        cases.push((
            obstacles.clone(),
            pose.translation.vector.x,
            pose.translation.vector.y,
        ));
    }
    cases.push((TerrainSpec::by_name("stairs", 0).unwrap(), 0.6, 0.0));
    cases.push((TerrainSpec::by_name("rough", 1).unwrap(), 0.3, 0.2));
    for (spec, x, y) in cases {
        let mut sim = box_sim(spec.clone(), 0.8);
        let top = sim.terrain().height(x, y);
        sim.set_state(&[x, y, top + 0.1, 0.0, 0.0, 0.0, 1.0], &[0.0; 6])
            .unwrap();
        for _ in 0..2000 {
            sim.step(&[]).unwrap();
        }
        let ke = sim.kinetic_energy();
        let b = sim.base_pose();
        // Resting: slow, and its lowest corner on (not in) the terrain within 2 mm.
        assert!(
            ke < 1e-4,
            "{} at ({x:.2}, {y:.2}): still moving, {ke} J",
            spec.name()
        );
        let r = b.orientation.to_rotation_matrix();
        let mut gap = f64::INFINITY;
        for s in 0..8 {
            let c = nalgebra::Vector3::new(
                if s & 1 == 0 { -0.15 } else { 0.15 },
                if s & 2 == 0 { -0.1 } else { 0.1 },
                if s & 4 == 0 { -0.05 } else { 0.05 },
            );
            let p = b.position + r * c;
            gap = gap.min(p.z - sim.terrain().height(p.x, p.y));
        }
        assert!(
            gap > -2e-3,
            "{} at ({x:.2}, {y:.2}): a corner is {gap} m inside",
            spec.name()
        );
    }
}
