//! The flat-ground walk with vision (the plain `cargo xtask sim` loop: 320×240 stereo at 5 Hz,
//! ELAS, TSDF fusion, the fused ground setting the landing heights), 2 m at 0.2 m/s.

use foot_compliance::HeightSource;
use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkSettings};
use walk_sim::terrain::TerrainSpec;

#[test]
fn flat_walk_with_vision_lands_on_time_on_the_fused_ground() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name("flat", 1).unwrap());
    s.goal = Goal::Distance(2.0);
    s.speed = 0.2;
    s.seed = 1;
    s.vision = true;
    let mut walk = Walk::new(s).unwrap();
    // Swings whose target height came from the fused ground (each swing counted once, at its
    // last plan before touchdown).
    let mut from_model = [false; 2];
    let mut swings_on_model = 0;
    let mut swings = 0;
    while walk.step().unwrap().is_none() {
        for (i, seen) in from_model.iter_mut().enumerate() {
            let landing = walk.controller().landing(i);
            match (&landing.plan().swing_plan, landing.plan().touchdown()) {
                (_, Some(_)) => {
                    swings += 1;
                    swings_on_model += usize::from(*seen);
                    *seen = false;
                }
                (Some(p), None) => {
                    *seen = matches!(p.height_source, HeightSource::GroundModel { .. })
                }
                _ => {}
            }
        }
    }
    let r = walk.finish().unwrap();
    eprintln!(
        "{:?}, {:.3} m, {} steps, {swings_on_model} of {swings} swings on the fused ground",
        r.outcome,
        r.distance,
        r.steps.len()
    );
    assert_eq!(r.outcome, WalkOutcome::Completed, "{:?}", r.outcome);
    assert!((r.distance - 2.0).abs() < 0.15, "walked {} m", r.distance);
    // Vision set the landing height of most swings (the first ones see no fused ground yet).
    assert!(
        swings >= 10 && 2 * swings_on_model >= swings,
        "{swings_on_model} of {swings} swings on the fused ground"
    );
    // Every foot landed within 0.1 s of its planned touchdown: a late foot (an overestimated
    // ground) is what made this walk fall before the landing margin and the faster arrival.
    let late: Vec<f64> = r
        .steps
        .iter()
        .filter_map(|s| {
            s.record
                .planned
                .map(|p| s.record.touchdown - p.touchdown_time)
        })
        .collect();
    eprintln!("touchdown minus planned time per step: {late:.3?}");
    assert!(
        late.iter().all(|&d| d < 0.1),
        "touchdown minus planned time per step: {late:?}"
    );
}

#[test]
fn a_vision_latency_beyond_the_frame_period_is_refused() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name("flat", 1).unwrap());
    s.vision = true;
    s.vision_settings.latency = 0.2; // the period at 5 Hz
    let e = Walk::new(s).err().expect("accepted").to_string();
    assert!(e.contains("vision latency"), "{e}");
}
