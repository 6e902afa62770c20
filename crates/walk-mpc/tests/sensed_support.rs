//! A sensed support polygon (`HerdtMpc::set_support_polygon`) replaces the sole in the
//! single-support ZMP constraints (16).
mod common;
use common::*;
use walk_mpc::geometry::{HalfPlane, polygon_edges};
use walk_mpc::*;

/// A triangle smaller than the sole and off its centre (foot frame), like a foot resting on
/// three stones.
const TRIANGLE: [[f64; 2]; 3] = [[-0.07, -0.045], [0.07, -0.045], [0.0, 0.05]];

/// Smallest distance (m) of the single-support ZMP inside `poly` (foot frame) of its support
/// foot over `seconds` of walking at 0.2 m/s (negative: outside); `sensed` sets `poly` on both
/// feet every tick.
fn worst_depth(cfg: WalkConfig, poly: &[[f64; 2]], sensed: bool, seconds: f64) -> (f64, Log) {
    let mut pg = mpc(cfg);
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    let log = run(&mut pg, seconds, |_, pg| {
        if sensed {
            for side in [Side::Left, Side::Right] {
                pg.set_support_polygon(side, poly).unwrap();
            }
        }
    });
    let mut worst = f64::INFINITY;
    for r in &log.refs {
        if let SupportKind::Single { support } = r.support.kind {
            let foot = r.feet[support.index()];
            let w: Vec<[f64; 2]> = poly.iter().map(|v| foot.to_world(v[0], v[1])).collect();
            let mut e = vec![HalfPlane::default(); w.len()];
            polygon_edges(&w, 0.0, &mut e);
            let d = e
                .iter()
                .map(|h| -h.violation(r.zmp))
                .fold(f64::INFINITY, f64::min);
            worst = worst.min(d);
        }
    }
    (worst, log)
}

#[test]
fn single_support_zmp_stays_in_the_sensed_polygon() {
    let cfg = WalkConfig::default();
    let (nominal, _) = worst_depth(cfg.clone(), &TRIANGLE, false, 3.0);
    assert!(
        nominal < 0.0,
        "the nominal plan leaves the triangle ({nominal} m)"
    );
    // The first steps (a small support under every foot, which the preview's later steps do
    // not know of, is not walkable for long: see the README).
    let (sensed, log) = worst_depth(cfg, &TRIANGLE, true, 3.0);
    // The triangle's centroid is 3.17 cm from its nearest edge, so the constraints keep half
    // of that (1.58 cm, less than the 2.1 cm margin) at the samples; between them the ZMP may
    // bulge by up to the interpolation allowance (1 mm).
    assert!(
        sensed >= 0.0317 / 2.0 - 0.001,
        "ZMP only {sensed} m inside the sensed triangle"
    );
    assert!(log.touchdowns.len() >= 3, "{} steps", log.touchdowns.len());
    assert!(all_solved(&log));
}

#[test]
fn the_sole_as_sensed_polygon_gives_the_nominal_walk() {
    // Without the capture pull, the sole's own rectangle reproduces the nominal plan.
    let mut cfg = WalkConfig::default();
    cfg.weights.support_capture = 0.0;
    let (hl, hw) = (cfg.foot.length / 2.0, cfg.foot.width / 2.0);
    let sole = [[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]];
    let (_, a) = worst_depth(cfg.clone(), &sole, false, 6.0);
    let (_, b) = worst_depth(cfg, &sole, true, 6.0);
    let worst = a
        .refs
        .iter()
        .zip(&b.refs)
        .map(|(x, y)| (x.zmp[0] - y.zmp[0]).hypot(x.zmp[1] - y.zmp[1]))
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "ZMP differs by {worst} m");
    assert_eq!(a.touchdowns.len(), b.touchdowns.len());
}

#[test]
fn clearing_the_polygon_restores_the_nominal_plan() {
    let mut a = mpc(WalkConfig::default());
    let mut b = mpc(WalkConfig::default());
    for pg in [&mut a, &mut b] {
        pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    }
    b.set_support_polygon(Side::Right, &TRIANGLE).unwrap();
    b.clear_support_polygon(Side::Right);
    for _ in 0..2500 {
        let (ra, rb) = (*a.tick().unwrap(), *b.tick().unwrap());
        assert_eq!(ra.zmp, rb.zmp);
    }
}

#[test]
fn bad_polygons_are_errors() {
    let mut pg = mpc(WalkConfig::default());
    let two = [[0.0, 0.0], [0.1, 0.0]];
    assert!(matches!(
        pg.set_support_polygon(Side::Left, &two),
        Err(WalkError::InvalidConfig { .. })
    ));
    let aligned = [[0.0, 0.0], [0.05, 0.0], [0.1, 0.0]];
    assert!(pg.set_support_polygon(Side::Left, &aligned).is_err());
    let nan = [[0.0, 0.0], [0.1, 0.0], [f64::NAN, 0.1]];
    assert!(matches!(
        pg.set_support_polygon(Side::Left, &nan),
        Err(WalkError::NonFinite { .. })
    ));
}
