//! Prints the controller's events of a walk as they happen (lift-off, first contact, touchdown,
//! tasks, fallbacks) and the outcome.
//!
//! `cargo run --release -p rough-walk --example trace -- [TERRAIN] [SEED] [DISTANCE]`

use rough_walk::controller::ControlEvent;
use rough_walk::walk::{Goal, Walk, WalkSettings};
use walk_sim::terrain::TerrainSpec;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let terrain = args.next().unwrap_or_else(|| "flat".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let distance: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name(&terrain, seed)?);
    s.goal = Goal::Distance(distance);
    s.vision = false;
    let mut walk = Walk::new(s)?;
    while walk.step()?.is_none() {
        let t = walk.sim().time();
        for e in walk.controller().events() {
            match e {
                ControlEvent::Task { .. } => {}
                ControlEvent::Touchdown(r) => println!(
                    "{t:.3} touchdown {:?}: {} contacts at z {:.3}, case {:?}",
                    r.side, r.contacts, r.pose.translation.z, r.case
                ),
                other => println!("{t:.3} {other:?}"),
            }
        }
    }
    println!("{:?}", walk.outcome());
    Ok(())
}
