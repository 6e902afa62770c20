//! Sec. 4.2 in miniature: a landing that expects the ground lower than it is meets it before
//! the end of its swing, while it still descends fast, and the collision is harder. On flat
//! ground the blind model is set 1 cm too low (`WalkSettings::blind_ground_error`), the size
//! of the irregularities the gravel and rough walks meet, and compared with the exact model:
//! 0.188 m/s and 1463 N against 0.046 m/s and 318 N (with 1.5 cm, 0.308 m/s and 2297 N,
//! measured with the extremes at 10 cm/s). It measures what `StepReport::contact_speed` and
//! `StepReport::collision_peak` are for, and fails if either misses the first contact.

mod common;

use common::blind_flat_walk;
use rough_walk::walk::{Collisions, StepReport, WalkReport};

/// Mean sole speed at first contact (m/s) and mean collision peak (N) over the walking steps
/// (those with a planned footprint; the closing step is planned on the spot).
fn collisions(r: &WalkReport) -> (f64, f64) {
    let steps: Vec<StepReport> = r
        .steps
        .iter()
        .filter(|s| s.record.planned.is_some())
        .copied()
        .collect();
    assert!(steps.len() >= 4, "{} walking steps", steps.len());
    for s in &steps {
        assert!(
            s.collision_peak > 0.0 && s.collision_peak <= s.peak_impact,
            "collision peak {} N outside (0, step peak {} N]",
            s.collision_peak,
            s.peak_impact
        );
        // The swing arrives at its touchdown speed, 5 cm/s, or faster.
        assert!(
            s.contact_speed > 0.03,
            "contact speed {} m/s",
            s.contact_speed
        );
    }
    let c = Collisions::of(&steps).expect("walking steps");
    (c.mean_contact_speed, c.mean_peak)
}

#[test]
fn a_landing_that_expects_the_ground_lower_meets_it_faster_and_harder() {
    let (speed, peak) = collisions(&blind_flat_walk(1.0, 0.0));
    let (early_speed, early_peak) = collisions(&blind_flat_walk(1.0, -0.01));
    eprintln!(
        "exact model: {speed:.3} m/s, {peak:.0} N; 1 cm low: {early_speed:.3} m/s, {early_peak:.0} N"
    );
    assert!(
        early_speed > 1.5 * speed,
        "contact speed {early_speed:.3} m/s against {speed:.3} m/s"
    );
    assert!(
        early_peak > 1.2 * peak,
        "collision peak {early_peak:.0} N against {peak:.0} N"
    );
}
