//! Identities that must hold whatever the reference: symmetry and definiteness of A,
//! rnea(aba(τ)) = τ, rnea(q, v, 0) = b, Jacobians and drifts against finite differences of
//! forward kinematics through `integrate`, the CoM Jacobian likewise, and B Bᵀ = A⁻¹.

use nalgebra::{DMatrix, DVector, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_dynamics::configuration::{self, RandomBounds};
use sot_dynamics::{Data, Model, ReferenceFrame, RootJoint, algorithm, spatial};

fn models() -> Vec<Model> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    vec![
        Model::from_urdf_file(root.join("models/hrp2/hrp2.urdf"), RootJoint::FreeFlyer).unwrap(),
        Model::from_urdf_file(root.join("models/test/branchy.urdf"), RootJoint::Fixed).unwrap(),
        Model::from_urdf_file(root.join("models/test/branchy.urdf"), RootJoint::FreeFlyer).unwrap(),
    ]
}

fn randn(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    use rand::Rng;
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn integrate(model: &Model, q: &[f64], v: &[f64], h: f64) -> Vec<f64> {
    let dv: Vec<f64> = v.iter().map(|x| x * h).collect();
    let mut out = vec![0.0; model.nq];
    configuration::integrate(model, q, &dv, &mut out).unwrap();
    out
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for model in models() {
        let mut data = Data::new(&model);
        for _ in 0..10 {
            let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
            let a = algorithm::crba(&model, &mut data, &q).unwrap().clone();
            assert!((&a - a.transpose()).amax() < 1e-12);
            let eig = a.symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "A not positive definite: {}", eig.min());
        }
    }
}

#[test]
fn rnea_inverts_aba_and_gives_b_at_zero_acceleration() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for model in models() {
        let mut data = Data::new(&model);
        for _ in 0..10 {
            let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
            let v = randn(&mut rng, model.nv);
            let tau: Vec<f64> = randn(&mut rng, model.nv).iter().map(|x| x * 10.0).collect();
            let qdd = algorithm::aba(&model, &mut data, &q, &v, &tau)
                .unwrap()
                .clone();
            let back = algorithm::rnea(&model, &mut data, &q, &v, qdd.as_slice()).unwrap();
            for (b, t) in back.iter().zip(&tau) {
                assert!(
                    (b - t).abs() < 1e-9 * (1.0 + t.abs()),
                    "rnea(aba(tau)) {b} != {t}"
                );
            }
            let zero = vec![0.0; model.nv];
            let b = algorithm::rnea(&model, &mut data, &q, &v, &zero)
                .unwrap()
                .clone();
            let nle = algorithm::nonlinear_effects(&model, &mut data, &q, &v).unwrap();
            assert!((&b - nle).amax() < 1e-12);
            // And A a + b = rnea(a).
            let a = randn(&mut rng, model.nv);
            let m = algorithm::crba(&model, &mut data, &q).unwrap().clone();
            let t = algorithm::rnea(&model, &mut data, &q, &v, &a)
                .unwrap()
                .clone();
            let lhs = &m * DVector::from_column_slice(&a) + &b;
            assert!((lhs - t).amax() < 1e-9);
        }
    }
}

#[test]
fn frame_jacobians_match_finite_differences_of_kinematics() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let h = 1e-6;
    for model in models() {
        let mut data = Data::new(&model);
        let mut j = DMatrix::zeros(6, model.nv);
        for _ in 0..3 {
            let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
            algorithm::compute_joint_jacobians(&model, &mut data, &q).unwrap();
            algorithm::update_frame_placements(&model, &mut data);
            let frames: Vec<usize> = (0..model.frames().len()).step_by(3).collect();
            let base: Vec<_> = frames.iter().map(|&f| data.o_m_f[f]).collect();
            for (fi, &f) in frames.iter().enumerate() {
                algorithm::frame_jacobian(
                    &model,
                    &data,
                    f,
                    ReferenceFrame::LocalWorldAligned,
                    &mut j,
                )
                .unwrap();
                let mut jl = DMatrix::zeros(6, model.nv);
                algorithm::frame_jacobian(&model, &data, f, ReferenceFrame::Local, &mut jl)
                    .unwrap();
                let mut jw = DMatrix::zeros(6, model.nv);
                algorithm::frame_jacobian(&model, &data, f, ReferenceFrame::World, &mut jw)
                    .unwrap();
                for k in 0..model.nv {
                    let mut e = vec![0.0; model.nv];
                    e[k] = 1.0;
                    let qp = integrate(&model, &q, &e, h);
                    let qm = integrate(&model, &q, &e, -h);
                    let mut d2 = Data::new(&model);
                    algorithm::forward_kinematics_placements(&model, &mut d2, &qp).unwrap();
                    let mp = algorithm::frame_placement(&model, &d2, f).unwrap();
                    algorithm::forward_kinematics_placements(&model, &mut d2, &qm).unwrap();
                    let mm = algorithm::frame_placement(&model, &d2, f).unwrap();
                    let dp = (mp.translation - mm.translation) / (2.0 * h);
                    let w = spatial::log3(&(mp.rotation * mm.rotation.transpose())) / (2.0 * h);
                    for r in 0..3 {
                        assert!(
                            (j[(r, k)] - dp[r]).abs() < 1e-6,
                            "LWA linear col {k}: {} vs {}",
                            j[(r, k)],
                            dp[r]
                        );
                        assert!((j[(r + 3, k)] - w[r]).abs() < 1e-6, "LWA angular col {k}");
                    }
                    // LOCAL is LWA rotated into the frame; WORLD's linear part is the velocity of
                    // the body point at the world origin.
                    let rt = base[fi].rotation.transpose();
                    let lin = rt * Vector3::new(j[(0, k)], j[(1, k)], j[(2, k)]);
                    let wl = rt * w;
                    let p = base[fi].translation;
                    let world_lin = dp - w.cross(&p);
                    for r in 0..3 {
                        assert!((jl[(r, k)] - lin[r]).abs() < 1e-9);
                        assert!((jl[(r + 3, k)] - wl[r]).abs() < 1e-6);
                        assert!((jw[(r, k)] - world_lin[r]).abs() < 1e-6);
                    }
                }
            }
        }
    }
}

#[test]
fn classical_drift_matches_second_difference_along_a_trajectory() {
    // Along q(t) = q ⊕ (v t) (constant v in the tangent space, a = 0 for every joint but the
    // free-flyer, whose exponential keeps its body velocity constant), the frame origin's
    // acceleration is the classical drift J̇ q̇.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let h = 1e-4;
    for model in models() {
        let mut data = Data::new(&model);
        let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
        let v = randn(&mut rng, model.nv);
        let zero = vec![0.0; model.nv];
        algorithm::forward_kinematics(&model, &mut data, &q, &v, &zero).unwrap();
        let mut d2 = Data::new(&model);
        for f in (0..model.frames().len()).step_by(4) {
            let acc = algorithm::frame_classical_acceleration(
                &model,
                &data,
                f,
                ReferenceFrame::LocalWorldAligned,
            )
            .unwrap();
            let mut pos = [Vector3::zeros(); 3];
            for (i, t) in [-h, 0.0, h].iter().enumerate() {
                let qt = integrate(&model, &q, &v, *t);
                algorithm::forward_kinematics_placements(&model, &mut d2, &qt).unwrap();
                pos[i] = algorithm::frame_placement(&model, &d2, f)
                    .unwrap()
                    .translation;
            }
            let fd = (pos[0] - 2.0 * pos[1] + pos[2]) / (h * h);
            assert!(
                (acc.linear - fd).norm() < 1e-4 * (1.0 + fd.norm()),
                "frame {f}: {:?} vs {:?}",
                acc.linear,
                fd
            );
            // The spatial drift differs from it by ω × v.
            let sp =
                algorithm::frame_acceleration(&model, &data, f, ReferenceFrame::LocalWorldAligned)
                    .unwrap();
            let vel =
                algorithm::frame_velocity(&model, &data, f, ReferenceFrame::LocalWorldAligned)
                    .unwrap();
            assert!((sp.linear + vel.angular.cross(&vel.linear) - acc.linear).norm() < 1e-9);
        }
    }
}

#[test]
fn com_jacobian_and_velocity_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let h = 1e-6;
    for model in models() {
        let mut data = Data::new(&model);
        let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
        let jc = algorithm::com_jacobian(&model, &mut data, &q)
            .unwrap()
            .clone();
        let mut d2 = Data::new(&model);
        for k in 0..model.nv {
            let mut e = vec![0.0; model.nv];
            e[k] = 1.0;
            let cp =
                algorithm::center_of_mass(&model, &mut d2, &integrate(&model, &q, &e, h), None)
                    .unwrap();
            let cm =
                algorithm::center_of_mass(&model, &mut d2, &integrate(&model, &q, &e, -h), None)
                    .unwrap();
            let fd = (cp - cm) / (2.0 * h);
            assert!((jc.column(k) - fd).norm() < 1e-7, "Jcom column {k}");
        }
        let v = randn(&mut rng, model.nv);
        algorithm::center_of_mass(&model, &mut data, &q, Some(&v)).unwrap();
        let vc = &jc * DVector::from_column_slice(&v);
        assert!((data.vcom - vc).norm() < 1e-10);
    }
}

#[test]
fn cholesky_factor_gives_the_inverse_mass_matrix() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for model in models() {
        let mut data = Data::new(&model);
        let q = configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
        let a = algorithm::crba(&model, &mut data, &q).unwrap().clone();
        algorithm::cholesky::decompose(&model, &mut data).unwrap();
        let nv = model.nv;
        let mut b = DMatrix::zeros(nv, nv);
        algorithm::cholesky::compute_b(&model, &data, &mut b).unwrap();
        let ainv = a.clone().try_inverse().unwrap();
        assert!((&b * b.transpose() - &ainv).amax() < 1e-9 * ainv.amax());
        let x = randn(&mut rng, nv);
        let xv = DVector::from_column_slice(&x);
        let mut y = x.clone();
        algorithm::cholesky::solve(&model, &data, &mut y).unwrap();
        assert!((&a * DVector::from_column_slice(&y) - &xv).amax() < 1e-9);
        let mut y = x.clone();
        algorithm::cholesky::mul_b(&model, &data, &mut y).unwrap();
        assert!((DVector::from_column_slice(&y) - &b * &xv).amax() < 1e-10);
        let mut y = x.clone();
        algorithm::cholesky::mul_bt(&model, &data, &mut y).unwrap();
        assert!((DVector::from_column_slice(&y) - b.transpose() * &xv).amax() < 1e-10);
        let binv = b.clone().try_inverse().unwrap();
        let mut y = x.clone();
        algorithm::cholesky::mul_b_inv_t(&model, &data, &mut y).unwrap();
        assert!(
            (DVector::from_column_slice(&y) - binv.transpose() * &xv).amax()
                < 1e-8 * (1.0 + binv.amax())
        );
        let mut y = x.clone();
        algorithm::cholesky::mul_b_inv(&model, &data, &mut y).unwrap();
        assert!((DVector::from_column_slice(&y) - &binv * &xv).amax() < 1e-8 * (1.0 + binv.amax()));
    }
}

#[test]
fn integrate_and_difference_are_inverse() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for model in models() {
        for _ in 0..10 {
            let q0 =
                configuration::random_configuration(&model, &mut rng, &RandomBounds::default());
            let v = randn(&mut rng, model.nv);
            let q1 = integrate(&model, &q0, &v, 1.0);
            let mut d = vec![0.0; model.nv];
            configuration::difference(&model, &q0, &q1, &mut d).unwrap();
            for (a, b) in d.iter().zip(&v) {
                assert!((a - b).abs() < 1e-9, "difference(integrate(v)) {a} != {b}");
            }
        }
        let n = configuration::neutral(&model);
        let mut d = vec![1.0; model.nv];
        configuration::difference(&model, &n, &n, &mut d).unwrap();
        assert!(d.iter().all(|x| x.abs() < 1e-15));
    }
}
