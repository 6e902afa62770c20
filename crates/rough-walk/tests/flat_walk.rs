//! The flat-ground walk of the issue: 2 m at 0.2 m/s on flat ground, blind (no vision), with
//! the estimator and with the simulator's base state.

use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkReport, WalkSettings};
use walk_sim::terrain::TerrainSpec;

fn flat_walk(ground_truth: bool) -> WalkReport {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name("flat", 0).unwrap());
    s.goal = Goal::Distance(2.0);
    s.speed = 0.2;
    s.vision = false;
    s.controller.ground_truth_base = ground_truth;
    Walk::new(s).unwrap().run(|_| {}).unwrap()
}

fn check(r: &WalkReport) {
    assert_eq!(r.outcome, WalkOutcome::Completed, "{r:#?}");
    assert!((r.distance - 2.0).abs() < 0.15, "walked {} m", r.distance);
    assert!(
        (r.mean_speed - 0.2).abs() < 0.02,
        "mean speed {} m/s (command 0.2)",
        r.mean_speed
    );
    assert!(
        r.max_slip < 0.01,
        "a supporting foot slipped {} m",
        r.max_slip
    );
    // Every step landed on a support of three or more contacts.
    assert!(r.steps.len() >= 10, "{} steps", r.steps.len());
    assert!(
        r.steps
            .iter()
            .all(|s| s.record.contacts >= 3 && !s.record.aborted)
    );
    // The measured centre of pressure stays 5 mm inside the contact hull in 99% of the ticks,
    // and the planned ZMP 1 cm inside it in every tick (the criteria; the smallest
    // margin was 11.7 mm at 3.75 s, with the estimator and with the true base, in the
    // thirteenth session).
    assert!(
        r.cop_inside_fraction >= 0.99,
        "CoP inside in {} of ticks",
        r.cop_inside_fraction
    );
    assert!(
        r.min_zmp_margin >= 0.01,
        "planned ZMP {:.4} m inside the contact hull at {:.3} s (1 cm in {} of ticks)",
        r.min_zmp_margin,
        r.min_zmp_margin_time,
        r.zmp_inside_fraction
    );
    // Nothing enforces the joints' position limits (the simulator and the stack alike); on
    // flat ground the walk stays within them (worst excess 0.008 rad, the chest pitch, in
    // the thirteenth session).
    assert!(
        r.joint_limit_excess.worst < 0.02,
        "{:?}",
        r.joint_limit_excess
    );
    // The CoM follows the pattern generator to the millimetre.
    assert!(r.com_rms < 0.005, "CoM RMS {}", r.com_rms);
    // The robot's weight is carried: each landing peak stays within the weight plus 50%, and
    // every foot but the last (which ends the walk in double support, sharing the weight)
    // takes at least 80% of it.
    let weight = 58.0 * 9.81;
    let (last, carried) = r.steps.split_last().unwrap();
    assert!(
        carried.iter().all(|s| s.peak_impact > 0.8 * weight),
        "{:?}",
        r.steps.iter().map(|s| s.peak_impact).collect::<Vec<_>>()
    );
    assert!(
        r.steps.iter().all(|s| s.peak_impact < 1.5 * weight) && last.peak_impact > 0.5 * weight,
        "{:?}",
        r.steps.iter().map(|s| s.peak_impact).collect::<Vec<_>>()
    );
}

#[test]
fn flat_walk_with_ground_truth_base() {
    let r = flat_walk(true);
    check(&r);
    // Measured one simulator step after the controller read the state.
    assert!(r.estimator_drift < 1e-3, "drift {}", r.estimator_drift);
}

#[test]
fn flat_walk_with_estimator() {
    let r = flat_walk(false);
    check(&r);
    // The estimator's world frame stays within 6 mm of the simulator's over the walk (4.4 mm
    // measured; 10 mm when each foot was anchored at first contact, before its sole sank
    // under the load: the crate README, eleventh session).
    assert!(r.estimator_drift < 0.006, "drift {}", r.estimator_drift);
}
