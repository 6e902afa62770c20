//! Sensors of HRP-2 standing on flat ground: contact reports in world and sole frames, IMU at
//! rest, encoders and their noise.

use std::path::PathBuf;

use nalgebra::Vector3;
use walk_sim::sensors::SensorNoise;
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf")
}

#[test]
fn standing_contacts_imu_and_encoders_are_consistent() {
    let (mut sim, pd) = standing_hrp2(
        urdf(),
        Terrain::by_name("flat", 0).unwrap(),
        SimSettings::default(),
    )
    .unwrap();
    let mut tau = vec![0.0; sim.n_actuated()];
    for _ in 0..3000 {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).unwrap();
    }
    let weight = sim.model().total_mass() * 9.81;
    let contacts = sim.foot_contacts();
    assert_eq!(contacts.len(), 2);
    let mut total = Vector3::zeros();
    for foot in contacts {
        assert_eq!(
            foot.points.len(),
            4,
            "{}: 4 sole corners on flat ground",
            foot.foot
        );
        let sole = sim
            .frame_placement(if foot.foot == "right" {
                "r_sole"
            } else {
                "l_sole"
            })
            .unwrap();
        for p in &foot.points {
            // On the sole plane, inside the 24 × 13.6 cm rectangle, on the ground.
            assert!(p.position_sole.z.abs() < 1e-6, "{:?}", p.position_sole);
            assert!(
                p.position_sole.x.abs() <= 0.12 + 1e-9 && p.position_sole.y.abs() <= 0.068 + 1e-9
            );
            assert!(p.position_world.z.abs() < 1e-3);
            assert!(p.force_world.z > 0.0);
            // The sole-frame quantities are the world ones rotated into the (current) sole frame.
            let f = sole.rotation * p.force_sole;
            assert!((f - p.force_world).norm() < 1e-3 * p.force_world.norm());
            assert!((p.normal_world - Vector3::z()).norm() < 1e-12);
        }
        total += foot.total_force_world();
    }
    assert!(
        (total.z - weight).abs() < 2e-3 * weight,
        "{} vs {weight}",
        total.z
    );
    // The upper body still sways slowly under the PD (base speed ~1e-4 m/s), so the net
    // horizontal force m·a_com is small but not zero.
    assert!(total.xy().norm() < 1e-2 * weight, "{total:?}");
    // IMU while standing (the body sways slowly, ~0.2 m/s² at most): close to +g upwards.
    let imu = sim.imu().unwrap();
    let up = imu.orientation.inverse() * Vector3::z();
    assert!(
        (imu.linear_acceleration - up * 9.81).norm() < 0.5,
        "{:?}",
        imu.linear_acceleration
    );
    assert!(imu.angular_velocity.norm() < 0.05);
    // Encoders: exact without noise.
    let enc = sim.encoders();
    assert_eq!(enc.q.len(), sim.n_actuated());
    for k in 0..enc.q.len() {
        assert_eq!(enc.q[k], sim.q()[7 + k]);
    }
    let pose = sim.base_pose();
    assert!((pose.position.z - sim.q()[2]).abs() == 0.0);
}

#[test]
fn sensor_noise_has_the_configured_statistics() {
    let noise = SensorNoise {
        seed: 1,
        encoder_position: 1e-3,
        gyro: 0.01,
        gyro_bias: [0.02, 0.0, 0.0],
        ..SensorNoise::default()
    };
    let (mut sim, _) = standing_hrp2(
        urdf(),
        Terrain::by_name("flat", 0).unwrap(),
        SimSettings::default().noise(noise),
    )
    .unwrap();
    let n = 2000;
    let (mut s_enc, mut m_gyro, mut s_gyro) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let e = sim.encoders();
        s_enc += (e.q[0] - sim.q()[7]).powi(2);
        let w = sim.imu().unwrap().angular_velocity;
        m_gyro += w.x;
        s_gyro += w.y * w.y;
    }
    let enc_std = (s_enc / n as f64).sqrt();
    let gyro_mean = m_gyro / n as f64;
    let gyro_std = (s_gyro / n as f64).sqrt();
    assert!((enc_std - 1e-3).abs() < 1e-4, "{enc_std}");
    assert!((gyro_mean - 0.02).abs() < 1e-3, "{gyro_mean}");
    assert!((gyro_std - 0.01).abs() < 1e-3, "{gyro_std}");
}

#[test]
fn imu_reads_zero_specific_force_in_free_fall() {
    let (mut sim, _) = standing_hrp2(
        urdf(),
        Terrain::by_name("flat", 0).unwrap(),
        SimSettings::default(),
    )
    .unwrap();
    let mut q = sim.q().as_slice().to_vec();
    q[2] = 30.0;
    let mut v = vec![0.0; sim.model().nv];
    v[3] = 0.4;
    v[5] = -0.3;
    sim.set_state(&q, &v).unwrap();
    let tau = vec![0.0; sim.n_actuated()];
    for _ in 0..100 {
        sim.step(&tau).unwrap();
    }
    let imu = sim.imu().unwrap();
    assert!(
        imu.linear_acceleration.norm() < 0.05,
        "{:?}",
        imu.linear_acceleration
    );
    // The IMU is on the base: its angular velocity is the base's, in the IMU frame.
    let w_world = sim.base_pose().angular_velocity;
    assert!((imu.orientation * imu.angular_velocity - w_world).norm() < 1e-9);
}
