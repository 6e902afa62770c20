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

/// One 16-contact Coulomb solve (W from a random 36-dof system, pressing contacts): the PGS
/// used per step, cold-started, against clarabel's interior-point solve of the convex
/// relaxation (the test reference) — the measurement behind the solver choice.
fn bench_contact_solve(c: &mut Criterion) {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use walk_sim::contact::{PgsSettings, solve_pgs};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (nv, nc) = (36, 16);
    let a = DMatrix::from_fn(nv, nv, |_, _| rng.random_range(-1.0..1.0));
    let m = &a * a.transpose() + DMatrix::identity(nv, nv) * 0.5;
    let j = DMatrix::from_fn(3 * nc, nv, |_, _| rng.random_range(-1.0..1.0));
    let w =
        &j * m.try_inverse().unwrap() * j.transpose() + DMatrix::identity(3 * nc, 3 * nc) * 1e-6;
    let cvec = DVector::from_fn(3 * nc, |r, _| if r % 3 == 0 { -1.0 } else { 0.1 });
    let mu = vec![0.8; nc];
    let mut group = c.benchmark_group("contact_solve_16");
    group.bench_function("pgs_cold", |b| {
        b.iter(|| {
            let mut l = DVector::zeros(3 * nc);
            solve_pgs(&w, &cvec, &mu, &mut l, &PgsSettings::default())
        })
    });
    let n = 3 * nc;
    let p_rows: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            (0..n)
                .map(|k| if k >= r { w[(r, k)] } else { 0.0 })
                .collect()
        })
        .collect();
    let a_rows: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            (0..n)
                .map(|k| {
                    if k == r {
                        if r % 3 == 0 { -0.8 } else { -1.0 }
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
    let am = CscMatrix::from(a_rows.iter().map(|r| r.iter()));
    let cones: Vec<SupportedConeT<f64>> = (0..nc)
        .map(|_| SupportedConeT::SecondOrderConeT(3))
        .collect();
    group.bench_function("clarabel", |b| {
        b.iter(|| {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .build()
                .unwrap();
            let mut solver =
                DefaultSolver::new(&p, cvec.as_slice(), &am, &vec![0.0; n], &cones, settings)
                    .unwrap();
            solver.solve();
            solver.solution.status
        })
    });
    group.finish();
}

criterion_group!(benches, bench_steps, bench_contact_solve, bench_stereo);
criterion_main!(benches);
