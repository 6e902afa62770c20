//! The compliant sole: at rest every loaded point obeys the spring law f = k·d, and the
//! distribution over the points of a sole is unique, so it does not flicker from step to step.

use walk_sim::SoleCompliance;
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

const K: f64 = 2e5;

fn standing(terrain: &str) -> (walk_sim::Simulator, walk_sim::standing::JointPd, Vec<f64>) {
    let urdf =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    let settings = SimSettings::default().sole_compliance(Some(SoleCompliance {
        stiffness: K,
        damping: 2e3,
    }));
    let (mut sim, pd) =
        standing_hrp2(urdf, Terrain::by_name(terrain, 3).unwrap(), settings).unwrap();
    let mut tau = vec![0.0; sim.n_actuated()];
    for _ in 0..1500 {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).unwrap();
    }
    (sim, pd, tau)
}

#[test]
fn resting_sole_points_follow_the_spring_law() {
    let (mut sim, pd, mut tau) = standing("flat");
    let weight = sim.model().total_mass() * 9.81;
    for _ in 0..100 {
        pd.torques(&sim, &mut tau);
        sim.step(&tau).unwrap();
        let mut total = 0.0;
        let mut points = 0;
        for foot in sim.foot_contacts() {
            for p in &foot.points {
                points += 1;
                total += p.force_world.z;
                // f = k d at rest (to the residual motion of the standing robot).
                let spring = K * p.penetration;
                assert!(
                    (p.force_world.z - spring).abs() <= 0.03 * spring + 1.0,
                    "force {} N vs k·d = {spring} N at depth {}",
                    p.force_world.z,
                    p.penetration
                );
            }
        }
        // Every corner of both soles carries load, every step (no flicker).
        assert_eq!(points, 8, "loaded points");
        assert!(
            (total - weight).abs() < 0.02 * weight,
            "total {total} vs weight {weight}"
        );
    }
}

#[test]
fn invalid_compliance_is_rejected() {
    let urdf =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf");
    for (k, c) in [
        (0.0, 1.0),
        (f64::NAN, 1.0),
        (1e5, -1.0),
        (1e5, f64::INFINITY),
    ] {
        let settings = SimSettings::default().sole_compliance(Some(SoleCompliance {
            stiffness: k,
            damping: c,
        }));
        let r = standing_hrp2(&urdf, Terrain::by_name("flat", 0).unwrap(), settings);
        assert!(
            matches!(r, Err(walk_sim::SimError::InvalidSetting { .. })),
            "k = {k}, c = {c} accepted"
        );
    }
}
