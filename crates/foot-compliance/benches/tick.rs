//! Per-tick cost of the landing state machine (called at 1 kHz for each foot).

use criterion::{Criterion, criterion_group, criterion_main};
use foot_compliance::{
    ContactObservation, ContactReducer, FlatGround, FootLanding, Footprint, LandingPhase,
    LandingSettings, ReducedContacts, ReductionSettings, SoleGeometry, decide, flat_pose,
};
use nalgebra::{Point3, Vector3};
use std::hint::black_box;

/// 50 points like a heightfield-vs-box manifold: a 10 × 5 grid with spacing (dx, dy) from
/// (x0, y0) in the sole frame.
fn patch(
    pose: &nalgebra::Isometry3<f64>,
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
) -> Vec<ContactObservation> {
    let mut v = Vec::new();
    for i in 0..10 {
        for j in 0..5 {
            let p = Point3::new(x0 + dx * i as f64, y0 + dy * j as f64, 0.0);
            v.push(ContactObservation::new(
                pose * p,
                Vector3::new(0.0, 0.0, 4.0),
            ));
        }
    }
    v
}

fn bench(c: &mut Criterion) {
    let pose = flat_pose(0.25, 0.0, 0.015, 0.0);
    // A 4 × 3 cm patch under the heel (a polygon: 4 hull vertices).
    let obs = patch(&pose, -0.11, -0.02, 0.004, 0.006);
    let mut reducer = ContactReducer::new(ReductionSettings::default()).unwrap();
    let mut out = ReducedContacts::default();
    c.bench_function("reduce_50_contacts", |b| {
        b.iter(|| {
            reducer
                .reduce(black_box(&pose), black_box(&obs), &mut out)
                .unwrap();
            black_box(out.vertices.len())
        })
    });
    reducer.reduce(&pose, &obs, &mut out).unwrap();
    let sole = SoleGeometry::hrp2();
    c.bench_function("decide_heuristic", |b| {
        b.iter(|| black_box(decide(&sole, black_box(&out), 0.003)))
    });

    let ground = FlatGround::new(0.0);
    let step = Footprint {
        x: 0.25,
        y: 0.0,
        yaw: 0.0,
        lift_off_time: 0.0,
        touchdown_time: 0.8,
    };
    let start = flat_pose(0.0, 0.0, 0.0, 0.0);
    let mut swing =
        FootLanding::new("left_sole", sole, LandingSettings::default(), &start).unwrap();
    swing.schedule_step(step).unwrap();
    swing.update(0.0, &start, &[], &ground).unwrap();
    let mid = flat_pose(0.1, 0.0, 0.04, 0.0);
    c.bench_function("update_swing_tick", |b| {
        b.iter(|| {
            black_box(
                swing
                    .update(0.3, black_box(&mid), &[], &ground)
                    .unwrap()
                    .phase,
            )
        })
    });

    // A stone: 50 points within 3 mm (one contact after merging), so the foot stays complying.
    let obs = patch(&pose, -0.10, -0.02, 0.0003, 0.0006);
    let mut comply =
        FootLanding::new("left_sole", sole, LandingSettings::default(), &start).unwrap();
    comply.schedule_step(step).unwrap();
    comply.update(0.0, &start, &[], &ground).unwrap();
    comply.update(0.7, &pose, &obs, &ground).unwrap();
    assert_eq!(comply.phase(), LandingPhase::Complying);
    c.bench_function("update_complying_tick_50_contacts", |b| {
        b.iter(|| {
            black_box(
                comply
                    .update(0.71, black_box(&pose), black_box(&obs), &ground)
                    .unwrap()
                    .extreme_tasks
                    .len(),
            )
        })
    });
    assert_eq!(comply.phase(), LandingPhase::Complying);
}

criterion_group!(benches, bench);
criterion_main!(benches);
