//! Standing on uneven ground: the legs are bent so each sole lies on the ground under it, and
//! the controller then holds the robot still.

use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkSettings, stand_on_terrain};
use sot_dynamics::{Data, Model, RootJoint, algorithm};
use walk_sim::terrain::{Terrain, TerrainSpec};

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");

#[test]
fn soles_are_put_on_their_own_ground() {
    let model = Model::from_urdf_file(URDF, RootJoint::FreeFlyer).unwrap();
    let terrain = Terrain::by_name("rough", 1).unwrap();
    let soles = [
        model.frame_id("l_sole").unwrap(),
        model.frame_id("r_sole").unwrap(),
    ];
    let q0 = walk_sim::standing::half_sitting(&model);
    let mut q = q0.clone();
    stand_on_terrain(&model, &terrain, &mut q, soles).unwrap();
    let mut data = Data::new(&model);
    let gap = |data: &mut Data, q: &[f64]| {
        algorithm::forward_kinematics_placements(&model, data, q).unwrap();
        algorithm::update_frame_placements(&model, data);
        let top = |i: usize| {
            let s = data.o_m_f[soles[i]];
            let mut m = f64::NEG_INFINITY;
            for a in -4..=4 {
                for b in -4..=4 {
                    let p = s.act_point(&nalgebra::Vector3::new(
                        0.03 * a as f64,
                        0.017 * b as f64,
                        0.0,
                    ));
                    m = m.max(terrain.height(p.x, p.y) - p.z);
                }
            }
            m
        };
        top(0) - top(1)
    };
    // In half-sitting the soles are level, so their clearances differ by the ground's relief.
    let before = gap(&mut data, &q0);
    assert!(
        before.abs() > 5e-3,
        "this seed should put the feet on different heights ({before})"
    );
    let after = gap(&mut data, &q);
    // (the tilt to the fitted plane leaves about a millimetre of the highest-point difference)
    assert!(
        after.abs() < 1.5e-3,
        "clearance difference {after} after fitting ({before} before)"
    );
    algorithm::forward_kinematics_placements(&model, &mut data, &q).unwrap();
    algorithm::update_frame_placements(&model, &mut data);
}

#[test]
fn stands_still_on_rough_ground() {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("rough", 1).unwrap());
    s.goal = Goal::Duration(0.0);
    s.stand_before = 0.0;
    s.stand_after = 3.0;
    s.vision = false;
    let mut walk = Walk::new(s).unwrap();
    let q0 = walk.sim().q().clone();
    while walk.step().unwrap().is_none() {}
    assert_eq!(walk.outcome(), Some(&WalkOutcome::Completed));
    let q = walk.sim().q();
    let moved = ((q[0] - q0[0]).powi(2) + (q[1] - q0[1]).powi(2)).sqrt();
    assert!(moved < 0.01, "the base moved {moved} m while standing");
}

/// Gravel (the seed 0): the soles rest on a few stones each and the simulator reports
/// fewer than three loaded points per foot in most ticks, which ones changing as the sole
/// rocks; the stance support is the hull of the points seen in the last 0.5 s, scaled about its
/// centroid while the foot rocks (`ContactMemory`). Without it HRP-2 tips over within 1.3 s.
#[test]
fn stands_still_on_gravel() {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("gravel", 0).unwrap());
    s.goal = Goal::Duration(0.0);
    s.stand_before = 0.0;
    s.stand_after = 5.0;
    s.vision = false;
    let mut walk = Walk::new(s).unwrap();
    let q0 = walk.sim().q().clone();
    let (mut sparse, mut ticks) = (0usize, 0usize);
    while walk.step().unwrap().is_none() {
        for n in ["left", "right"] {
            let k: usize = walk
                .sim()
                .foot_contacts()
                .iter()
                .filter(|f| f.foot == n)
                .map(|f| f.points.len())
                .sum();
            sparse += usize::from(k < 3);
            ticks += 1;
        }
    }
    assert_eq!(walk.outcome(), Some(&WalkOutcome::Completed));
    // The premise: no foot has a sensed support polygon in most ticks.
    assert!(
        sparse * 2 > ticks,
        "only {sparse} of {ticks} foot-ticks with fewer than three contacts"
    );
    let q = walk.sim().q();
    let moved = ((q[0] - q0[0]).powi(2) + (q[1] - q0[1]).powi(2)).sqrt();
    assert!(moved < 0.01, "the base moved {moved} m while standing");
}
