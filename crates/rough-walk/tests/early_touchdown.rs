//! The `early_touchdown` option: walk-mpc hears of a landing at its first contact. When the
//! held double support runs out with nothing to settle on, the landing goes on, and its later
//! touchdown must not be reported to walk-mpc a second time.

use rough_walk::walk::{Goal, Walk, WalkSettings};
use walk_sim::terrain::TerrainSpec;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");

/// Blind gravel, seed 7, early touchdown at once, and walk-mpc planning on a 6 cm square sole:
/// the first landing is announced at 2.277 s, cannot settle at 2.278 s and touches down in the
/// same tick. Reporting that touchdown again made walk-mpc refuse it
/// (`UnexpectedTouchdown`, the foot being in double support already) and ended the walk in
/// an error. The walk may fall on this gravel, but it must end with an outcome.
#[test]
fn an_announced_landing_that_cannot_settle_is_not_reported_twice() {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("gravel", 7).unwrap());
    s.goal = Goal::Distance(2.0);
    s.seed = 7;
    s.vision = false;
    s.controller.early_touchdown = Some(0.0);
    s.controller.walk.foot.length = 0.06;
    s.controller.walk.foot.width = 0.06;
    s.controller.walk.security_margin = 0.005;
    let mut walk = Walk::new(s).unwrap();
    let mut first_contacts = 0;
    loop {
        match walk.step() {
            Ok(Some(_)) => break,
            Ok(None) => {}
            Err(e) => panic!(
                "the walk ended in an error at {:.3} s: {e}",
                walk.sim().time()
            ),
        }
        first_contacts += walk
            .controller()
            .events()
            .iter()
            .filter(|e| matches!(e, rough_walk::controller::ControlEvent::FirstContact { .. }))
            .count();
    }
    assert!(first_contacts >= 1, "no landing was announced");
}
