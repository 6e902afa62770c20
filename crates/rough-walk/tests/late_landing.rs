//! A landing that meets the ground later than planned: on flat ground with the blind model
//! 2 cm too high, every swing reaches its target height above the ground at its planned
//! touchdown time and must search further down while the single support goes on (the gravel
//! walks' most common failure, in miniature). The search descends at
//! `LandingSettings::search_speed`; at the former 3.3 cm/s the walk fell after one step. And a
//! landing that meets the ground early, during the approach.

mod common;

use common::{URDF, blind_flat_walk};
use rough_walk::walk::{StepReport, Walk, WalkReport, WalkSettings};
use walk_sim::terrain::TerrainSpec;

/// The blind 2 m flat walk with the blind model `blind_ground_error` off; it must complete.
fn flat_walk(blind_ground_error: f64) -> WalkReport {
    let r = blind_flat_walk(2.0, blind_ground_error);
    assert!((r.distance - 2.0).abs() < 0.15, "walked {} m", r.distance);
    r
}

/// Asserts that at least half of the walking steps (not the closing one, planned on the spot)
/// are off their plan by more than 50 ms as `offset` (planned touchdown time, step) measures.
fn mostly_off_plan(r: &WalkReport, what: &str, offset: impl Fn(f64, &StepReport) -> Option<f64>) {
    let off: Vec<f64> = r
        .steps
        .iter()
        .filter_map(|s| offset(s.record.planned?.touchdown_time, s))
        .collect();
    let n = off.iter().filter(|d| **d > 0.05).count();
    assert!(
        n * 2 >= off.len(),
        "only {n} of {} {what} more than 50 ms: {off:?}",
        off.len()
    );
}

#[test]
fn the_flat_walk_completes_when_every_foot_meets_the_ground_two_centimetres_late() {
    let r = flat_walk(0.02);
    // The error really delays the landings: the walking steps touch down after their planned
    // time, by the search below the model.
    mostly_off_plan(&r, "touchdowns late by", |planned, s| {
        Some(s.record.touchdown - planned)
    });
}

#[test]
fn an_unbounded_blind_ground_error_is_refused() {
    let mut s = WalkSettings::new(URDF, TerrainSpec::by_name("flat", 0).unwrap());
    s.blind_ground_error = f64::NAN;
    let e = Walk::new(s).err().expect("NaN accepted").to_string();
    assert!(e.contains("blind ground error"), "{e}");
}

/// The other way: with the blind model 5 mm too low, every swing meets the ground during its
/// approach (`SwingSettings::approach_height`), up to 0.1 s before its planned touchdown, and
/// the landing settles early. walk-mpc hears of it at the planned time
/// (`ControllerSettings::hold_early_touchdown`); told at once, it cuts the single support
/// short, and this walk falls at 16.7 s.
#[test]
fn the_flat_walk_completes_when_every_foot_meets_the_ground_five_millimetres_early() {
    let r = flat_walk(-0.005);
    // The landings really are early: first contact well before the planned touchdown.
    mostly_off_plan(&r, "first contacts early by", |planned, s| {
        Some(planned - s.record.first_contact?)
    });
}
