//! Set-ups shared by the integration tests.

use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkReport, WalkSettings};
use walk_sim::terrain::TerrainSpec;

/// The HRP-2 model of the repository.
pub const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");

/// The blind walk of `distance` m on flat ground with the blind model `blind_ground_error`
/// off (`WalkSettings::blind_ground_error`); it must complete.
pub fn blind_flat_walk(distance: f64, blind_ground_error: f64) -> WalkReport {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("flat", 0).unwrap());
    s.goal = Goal::Distance(distance);
    s.vision = false;
    s.blind_ground_error = blind_ground_error;
    let r = Walk::new(s).unwrap().run(|_| {}).unwrap();
    assert_eq!(
        r.outcome,
        WalkOutcome::Completed,
        "blind ground error {blind_ground_error}: {:?}",
        r.outcome
    );
    r
}
