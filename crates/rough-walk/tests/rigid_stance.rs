//! The rigid-sole stance (`ControllerSettings::rigid_stance`, the default): each stance foot
//! stands on its four corners, held where they entered the stack by TSID-style contact
//! feedback; and the sensed stance it replaced (`None`).

use rough_walk::controller::RigidStance;
use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkSettings};
use walk_sim::terrain::TerrainSpec;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");

fn settings() -> WalkSettings {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("flat", 0).unwrap());
    s.goal = Goal::Distance(1.5);
    s.vision = false;
    s.controller.rigid_stance = Some(RigidStance::default());
    s
}

#[test]
fn the_flat_walk_completes_on_held_corners() {
    let mut walk = Walk::new(settings()).unwrap();
    // Every tick, each stance contact of the memory's slots that is in the stack carries the
    // feedback, anchored within 2 cm of where its point is now (the sole does not roll away).
    let (mut held, mut ticks) = (0usize, 0usize);
    while walk.step().unwrap().is_none() {
        let stack = walk.controller().stack();
        for name in stack.contact_names() {
            let c = stack.contact(name).unwrap();
            let Some(f) = c.feedback() else { continue };
            let pose = walk.sim().frame_placement(c.frame()).unwrap();
            let p = pose * nalgebra::Point3::from(c.point());
            let drift = (p.coords - f.anchor).norm();
            assert!(drift < 0.02, "{name} is {drift} m from its anchor");
            held += 1;
        }
        ticks += 1;
    }
    let r = walk.finish().unwrap();
    assert_eq!(r.outcome, WalkOutcome::Completed, "{r:#?}");
    assert!((r.distance - 1.5).abs() < 0.15, "walked {} m", r.distance);
    // Both feet stand on four held corners most of the time (two in single support).
    assert!(held > 4 * ticks, "{held} held contacts over {ticks} ticks");
}

#[test]
fn the_sensed_stance_walks_flat_ground_on_unheld_contacts() {
    let mut s = settings();
    s.controller.rigid_stance = None;
    let mut walk = Walk::new(s).unwrap();
    let mut contacts = 0usize;
    while walk.step().unwrap().is_none() {
        let stack = walk.controller().stack();
        for name in stack.contact_names() {
            let c = stack.contact(name).unwrap();
            assert!(c.feedback().is_none(), "{name} is held");
            contacts += 1;
        }
    }
    let r = walk.finish().unwrap();
    assert_eq!(r.outcome, WalkOutcome::Completed, "{r:#?}");
    assert!((r.distance - 1.5).abs() < 0.15, "walked {} m", r.distance);
    assert!(contacts > 0);
}

#[test]
fn bad_rigid_stance_settings_are_refused() {
    for (scale, kp, kd) in [
        (0.0, 100.0, 20.0),
        (1.5, 100.0, 20.0),
        (1.0, -1.0, 20.0),
        (1.0, 100.0, f64::NAN),
    ] {
        let mut s = settings();
        s.controller.rigid_stance = Some(RigidStance {
            scale,
            feedback: rough_walk::controller::Gains { kp, kd },
        });
        let e = Walk::new(s).err().expect("accepted").to_string();
        assert!(e.contains("rigid stance"), "{e}");
    }
}
