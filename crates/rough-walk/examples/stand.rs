//! HRP-2 standing in double support on a terrain for a few seconds under the full controller
//! (estimator, stack of tasks), printing how far the CoM and the base moved.
//!
//! `cargo run --release -p rough-walk --example stand -- [TERRAIN] [SECONDS] [SEED]`

use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkSettings};
use walk_sim::terrain::TerrainSpec;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let terrain = args.next().unwrap_or_else(|| "flat".into());
    let seconds: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3.0);
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name(&terrain, seed)?);
    s.goal = Goal::Duration(0.0);
    s.stand_before = 0.0;
    s.stand_after = seconds;
    s.vision = false;
    let mut walk = Walk::new(s)?;
    let q0 = walk.sim().q().clone();
    while walk.step()?.is_none() {}
    let q = walk.sim().q();
    let moved = ((q[0] - q0[0]).powi(2) + (q[1] - q0[1]).powi(2) + (q[2] - q0[2]).powi(2)).sqrt();
    let outcome = walk.outcome().cloned();
    let report = walk.finish()?;
    println!(
        "{terrain}: {:?} after {:.2} s; base moved {:.4} m; estimator drift {:.4} m; controller median {:?}, real-time factor {:.2}",
        outcome.unwrap_or(WalkOutcome::Completed),
        report.sim_time,
        moved,
        report.estimator_drift,
        report.controller.median,
        report.real_time_factor
    );
    Ok(())
}
