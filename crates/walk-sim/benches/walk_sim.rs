//! Physics steps of HRP-2 standing (flat, gravel) and stereo rendering per pair.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use walk_sim::camera::StereoHead;
use walk_sim::sim::SimSettings;
use walk_sim::standing::standing_hrp2;
use walk_sim::terrain::Terrain;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2/hrp2.urdf")
}

fn bench_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("step_standing");
    for terrain in ["flat", "gravel"] {
        let (mut sim, pd) = standing_hrp2(
            urdf(),
            Terrain::by_name(terrain, 3).unwrap(),
            SimSettings::default(),
        )
        .unwrap();
        let mut tau = vec![0.0; sim.n_actuated()];
        // Settle 0.5 s so the contact set is the standing one.
        for _ in 0..500 {
            pd.torques(&sim, &mut tau);
            sim.step(&tau).unwrap();
        }
        eprintln!("{terrain}: {} contacts in the solve", sim.num_contacts());
        group.bench_function(terrain, |b| {
            b.iter(|| {
                pd.torques(&sim, &mut tau);
                sim.step(&tau).unwrap();
            })
        });
    }
    group.finish();
}

fn bench_stereo(c: &mut Criterion) {
    let mut group = c.benchmark_group("stereo_pair_640x480");
    group.sample_size(10);
    for terrain in ["flat", "gravel"] {
        let (sim, _) = standing_hrp2(
            urdf(),
            Terrain::by_name(terrain, 3).unwrap(),
            SimSettings::default(),
        )
        .unwrap();
        let head = StereoHead::default();
        group.bench_function(terrain, |b| b.iter(|| sim.render_stereo(&head).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, bench_steps, bench_stereo);
criterion_main!(benches);
