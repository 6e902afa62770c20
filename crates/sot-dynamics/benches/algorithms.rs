//! criterion benchmarks of the rigid-body algorithms on the HRP-2 model (nv = 36).
//! Pinocchio's C++ figures for the same URDF come from scripts/reference/sot-dynamics/bench.cpp.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_dynamics::configuration::{self, RandomBounds};
use sot_dynamics::{Data, Model, ReferenceFrame, RootJoint, algorithm};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model =
        Model::from_urdf_file(root.join("models/hrp2/hrp2.urdf"), RootJoint::FreeFlyer).unwrap();
    let mut data = Data::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
    let v: Vec<f64> = (0..model.nv)
        .map(|i| ((i * 7) % 11) as f64 * 0.1 - 0.5)
        .collect();
    let a: Vec<f64> = (0..model.nv)
        .map(|i| ((i * 5) % 13) as f64 * 0.1 - 0.6)
        .collect();
    let mut g = c.benchmark_group("hrp2");
    g.bench_function("forward_kinematics_q_v_a", |b| {
        b.iter(|| algorithm::forward_kinematics(&model, &mut data, black_box(&q), &v, &a).unwrap())
    });
    g.bench_function("forward_kinematics_q", |b| {
        b.iter(|| {
            algorithm::forward_kinematics_placements(&model, &mut data, black_box(&q)).unwrap()
        })
    });
    g.bench_function("rnea", |b| {
        b.iter(|| {
            algorithm::rnea(&model, &mut data, black_box(&q), &v, &a).unwrap();
        })
    });
    g.bench_function("crba", |b| {
        b.iter(|| {
            algorithm::crba(&model, &mut data, black_box(&q)).unwrap();
        })
    });
    g.bench_function("aba", |b| {
        b.iter(|| {
            algorithm::aba(&model, &mut data, black_box(&q), &v, &a).unwrap();
        })
    });
    g.bench_function("compute_joint_jacobians", |b| {
        b.iter(|| algorithm::compute_joint_jacobians(&model, &mut data, black_box(&q)).unwrap())
    });
    let mut j = DMatrix::zeros(6, model.nv);
    algorithm::compute_joint_jacobians(&model, &mut data, &q).unwrap();
    let sole = model.frame_id("r_sole").unwrap();
    // 89 frame Jacobians (HRP-2 has 89 frames in Pinocchio, the universe included).
    g.bench_function("frame_jacobian_lwa_x89", |b| {
        b.iter(|| {
            for _ in 0..89 {
                algorithm::frame_jacobian(
                    &model,
                    &data,
                    sole,
                    ReferenceFrame::LocalWorldAligned,
                    &mut j,
                )
                .unwrap();
            }
        })
    });
    g.bench_function("frame_jacobian_lwa", |b| {
        b.iter(|| {
            algorithm::frame_jacobian(
                &model,
                &data,
                black_box(sole),
                ReferenceFrame::LocalWorldAligned,
                &mut j,
            )
            .unwrap()
        })
    });
    g.bench_function("com_jacobian", |b| {
        b.iter(|| {
            algorithm::com_jacobian(&model, &mut data, black_box(&q)).unwrap();
        })
    });
    algorithm::crba(&model, &mut data, &q).unwrap();
    g.bench_function("cholesky_decompose", |b| {
        b.iter(|| algorithm::cholesky::decompose(&model, black_box(&mut data)).unwrap())
    });
    g.bench_function("compute_all_terms", |b| {
        b.iter(|| algorithm::compute_all_terms(&model, &mut data, black_box(&q), &v).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
