//! Physical guarantees of the stack's output on HRP-2: dynamics (1) via RNEA, zero contact
//! acceleration (3) with the classical drift, f⊥ ≥ 0 and friction (4), force ramps, and the
//! agreement of the full and condensed formulations.
#![cfg(feature = "stack")]

mod stack_common;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_dynamics::{Data, ReferenceFrame, RootJoint, algorithm};
use sot_hqp::solver::Status;
use sot_hqp::stack::{ContactFeedback, Formulation, LevelKind, PointContact, StackSettings};
use stack_common::*;

/// The classical (world-aligned) linear accelerations of the frames `points` at `(q, v, ddq)`.
fn classical_accelerations(
    model: &sot_dynamics::Model,
    q: &[f64],
    v: &[f64],
    ddq: &[f64],
    points: &[&str],
) -> Vec<Vector3<f64>> {
    let mut data = Data::new(model);
    algorithm::forward_kinematics(model, &mut data, q, v, ddq).unwrap();
    let lwa = ReferenceFrame::LocalWorldAligned;
    points
        .iter()
        .map(|p| {
            let id = model.frame_id(p).unwrap();
            algorithm::frame_classical_acceleration(model, &data, id, lwa)
                .unwrap()
                .linear
        })
        .collect()
}

fn settings(f: Formulation) -> StackSettings {
    StackSettings::default().formulation(f)
}

#[test]
fn dynamics_hold_to_1e_8_in_both_formulations() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for trial in 0..4 {
        let (q, v) = perturbed(&model, &q0, 0.05, 0.3, &mut rng);
        for f in [Formulation::Full, Formulation::Condensed] {
            let support: &[&str] = if trial % 2 == 0 { &FEET } else { &["l_sole"] };
            let swing = (trial % 2 == 1).then_some("r_sole");
            let mut sot = walking_stack(
                &q,
                settings(f),
                support,
                swing,
                Vector3::new(0.02, -0.01, 0.0),
            );
            let out = sot.compute(0.0, &q, &v).unwrap();
            assert_eq!(out.status, Status::Optimal, "{f:?} trial {trial}");
            let res = dynamics_residual(&sot, &q, &v);
            assert!(res < 1e-8, "{f:?} trial {trial}: residual {res:e}");
        }
    }
}

#[test]
fn contact_points_have_zero_classical_acceleration() {
    // One or two points per foot (Sec. 3.3: X not full column rank) with a moving robot: the
    // constraint is consistent, and with the classical drift the points do not accelerate.
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    // One point per body: two points of a body moving with ω × d ≠ 0 cannot both stop.
    let points = ["r_sole_c1", "l_sole_c2"];
    for _ in 0..3 {
        let (q, v) = perturbed(&model, &q0, 0.05, 0.5, &mut rng);
        for f in [Formulation::Full, Formulation::Condensed] {
            let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::zeros());
            for p in points {
                sot.add_contact(
                    p,
                    PointContact::new(p, Vector3::zeros(), Vector3::z()).unwrap(),
                )
                .unwrap();
            }
            let ddq = sot.compute(0.0, &q, &v).unwrap().ddq.clone();
            let got = classical_accelerations(&model, &q, &v, &ddq, &points);
            for (p, a) in points.iter().zip(got) {
                assert!(a.amax() < 1e-8, "{f:?} {p}: {a:?}");
            }
            let contact = sot
                .output()
                .levels
                .iter()
                .find(|l| l.kind == LevelKind::ContactAcceleration);
            assert!(contact.unwrap().violation_sq < 1e-16);
        }
    }
}

#[test]
fn forces_are_unilateral_and_inside_the_friction_pyramids() {
    // Tilted stone normals and a CoM task that pushes sideways hard: friction must bind.
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let mu = 0.3;
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::zeros());
        let mut normals = Vec::new();
        for foot in FEET {
            for k in 1..=4 {
                let name = format!("{foot}_c{k}");
                // One tilt for all: opposite tilts would let internal forces push sideways.
                let n = Vector3::new(0.1, 0.05 + 0.0 * k as f64, 1.0).normalize();
                let c = PointContact::new(&name, Vector3::zeros(), n)
                    .unwrap()
                    .with_friction(mu, 4)
                    .unwrap();
                sot.add_contact(&name, c).unwrap();
                normals.push(n);
            }
        }
        let mut data = Data::new(&model);
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        // |c̈_xy| / g ≈ 0.73 > μ + tilt ≈ 0.41 at c̈_z = 0: not achievable.
        let com = sot.task_mut::<sot_hqp::stack::ComTask>("com").unwrap();
        com.mask = [true; 3];
        com.set_reference(data.com, Vector3::zeros(), Vector3::new(6.0, 4.0, 0.0))
            .unwrap();
        let out = sot.compute(0.0, &q, &v).unwrap();
        assert_eq!(out.status, Status::Optimal);
        let mut tightest: f64 = f64::INFINITY;
        for (fc, n) in out.contact_forces.iter().zip(&normals) {
            let fn_ = fc.dot(n);
            assert!(fn_ >= -1e-9, "{f:?}: normal force {fn_}");
            let ft = fc - n * fn_;
            // 4-face pyramid inscribed in the cone: |f_t| ≤ μ f⊥ (and the faces: |f_ti| ≤ μ/√2 f⊥).
            assert!(
                ft.norm() <= mu * fn_ + 1e-8,
                "{f:?}: |f_t| {} > μ f⊥ {}",
                ft.norm(),
                mu * fn_
            );
            tightest = tightest.min(mu * fn_ - ft.norm());
        }
        // The CoM task is not fully achieved: the friction level limits it.
        let com_level = out
            .levels
            .iter()
            .find(|l| l.kind == LevelKind::Task { priority: 0 })
            .unwrap();
        assert!(
            com_level.violation_sq > 1e-6,
            "{f:?}: friction did not bind"
        );
        let res = dynamics_residual(&sot, &q, &v);
        assert!(res < 1e-8, "{f:?}: residual {res:e}");
    }
}

#[test]
fn minimum_normal_force_keeps_every_contact_loaded() {
    // The CoM pushed 6 cm to the left and forward: without a minimum, the right foot's outer
    // and rear corners carry (almost) nothing.
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let shift = Vector3::new(0.04, 0.06, 0.0);
    let f_min = 15.0;
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &FEET, None, shift);
        let free = sot.compute(0.0, &q, &v).unwrap().contact_forces.clone();
        let least = free.iter().map(|c| c.z).fold(f64::INFINITY, f64::min);
        assert!(
            least < f_min,
            "{f:?}: least normal force {least} without a minimum"
        );
        let names: Vec<String> = sot.contact_names().map(str::to_owned).collect();
        for name in &names {
            let c = sot.contact(name).unwrap().clone();
            sot.remove_contact(name).unwrap();
            sot.add_contact(name, c.with_min_normal_force(f_min).unwrap())
                .unwrap();
        }
        let out = sot.compute(0.0, &q, &v).unwrap().clone();
        assert_eq!(out.status, Status::Optimal);
        for (k, c) in out.contact_forces.iter().enumerate() {
            assert!(c.z >= f_min - 1e-7, "{f:?}: contact {k} pushes {} N", c.z);
        }
        let res = dynamics_residual(&sot, &q, &v);
        assert!(res < 1e-8, "{f:?}: residual {res:e}");
        // During a ramp below the minimum, the ramped maximum bounds the force on both sides.
        let c = sot.contact_mut(&names[0]).unwrap();
        c.ramp_max_normal_force(0.0, 0.1, 0.0).unwrap();
        assert!((c.min_normal_force_at(0.095) - c.max_normal_force_at(0.095)).abs() < 1e-12);
        assert!(c.max_normal_force_at(0.095) < f_min);
    }
}

#[test]
fn maximum_normal_force_ramps_down_before_release() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &FEET, None, Vector3::zeros());
        let free = sot.compute(0.0, &q, &v).unwrap().contact_forces.clone();
        let before: f64 = (0..4).map(|k| free[k].z).sum();
        assert!(before > 50.0, "right foot carries {before} N");
        for k in 1..=4 {
            sot.contact_mut(&format!("r_sole_c{k}"))
                .unwrap()
                .ramp_max_normal_force(0.0, 0.1, 0.0)
                .unwrap();
        }
        for step in 1..=10 {
            let t = 0.01 * step as f64;
            let out = sot.compute(t, &q, &v).unwrap().clone();
            let cap = sot.contact("r_sole_c1").unwrap().max_normal_force_at(t);
            for k in 0..4 {
                assert!(
                    out.contact_forces[k].z <= cap + 1e-9,
                    "t {t}: {} > {cap}",
                    out.contact_forces[k].z
                );
            }
            let res = dynamics_residual(&sot, &q, &v);
            assert!(res < 1e-8);
        }
        let out = sot.output();
        let right: f64 = (0..4).map(|k| out.contact_forces[k].norm()).sum();
        assert!(right < 1e-9, "{f:?}: released foot still carries {right} N");
    }
}

fn assert_agree(q: &[f64], v: &[f64], support: &[&str], swing: Option<&str>, shift: Vector3<f64>) {
    let mut full = walking_stack(q, settings(Formulation::Full), support, swing, shift);
    let mut cond = walking_stack(q, settings(Formulation::Condensed), support, swing, shift);
    for t in [0.0, 0.001] {
        let a = full.compute(t, q, v).unwrap().clone();
        let b = cond.compute(t, q, v).unwrap().clone();
        assert_eq!(a.status, Status::Optimal);
        assert_eq!(b.status, Status::Optimal);
        let dt = max_diff(&a.tau, &b.tau);
        let da = max_diff(&a.ddq, &b.ddq);
        let df = a
            .contact_forces
            .iter()
            .zip(&b.contact_forces)
            .map(|(x, y)| (x - y).amax())
            .fold(0.0, f64::max);
        assert!(
            dt < 1e-6 && da < 1e-6 && df < 1e-6,
            "τ {dt:e}, q̈ {da:e}, f {df:e}"
        );
        assert_eq!(a.levels.len(), b.levels.len());
        for (la, lb) in a.levels.iter().zip(&b.levels) {
            assert_eq!(la.kind, lb.kind);
            if la.kind != LevelKind::Regularisation {
                let gap = (la.violation_sq - lb.violation_sq).abs();
                assert!(
                    gap < 1e-8 * (1.0 + la.violation_sq),
                    "{:?}: {} vs {}",
                    la.kind,
                    la.violation_sq,
                    lb.violation_sq
                );
            }
        }
    }
}

#[test]
fn full_and_condensed_agree_in_double_support() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let v = vec![0.0; model.nv];
    assert_agree(&q0, &v, &FEET, None, Vector3::new(0.03, 0.02, 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (q, v) = perturbed(&model, &q0, 0.03, 0.2, &mut rng);
    assert_agree(&q, &v, &FEET, None, Vector3::new(-0.02, 0.04, 0.0));
}

#[test]
fn full_and_condensed_agree_in_single_support_with_a_swing_foot() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (q, v) = perturbed(&model, &q0, 0.03, 0.2, &mut rng);
    assert_agree(
        &q,
        &v,
        &["l_sole"],
        Some("r_sole"),
        Vector3::new(0.0, 0.05, 0.0),
    );
}

#[test]
fn contacts_and_tasks_change_by_name_between_cycles() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let mut sot = walking_stack(
        &q,
        settings(Formulation::Condensed),
        &FEET,
        None,
        Vector3::zeros(),
    );
    sot.compute(0.0, &q, &v).unwrap();
    remove_foot(&mut sot, "r_sole");
    assert_eq!(sot.contact_names().count(), 4);
    sot.remove_task("waist").unwrap();
    let out = sot.compute(0.001, &q, &v).unwrap();
    assert_eq!(out.contact_forces.len(), 4);
    assert!(
        out.levels
            .iter()
            .all(|l| l.kind != LevelKind::Task { priority: 1 })
    );
    add_foot(&mut sot, "r_sole");
    sot.compute(0.002, &q, &v).unwrap();
    assert!(dynamics_residual(&sot, &q, &v) < 1e-8);
    assert_eq!(sot.contact_names().last(), Some("r_sole_c4"));
}

#[test]
fn rank_deficient_contact_sets_use_a_padded_problem_and_still_agree() {
    // Two contacts at one point (rank 3, predicted 5) and three collinear points on the other
    // foot (rank 5, predicted 6): the problem size differs from the prediction.
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let mut outs = Vec::new();
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::new(0.01, 0.0, 0.0));
        let n = Vector3::z();
        for (name, frame, p) in [
            ("a", "r_sole_c1", Vector3::zeros()),
            ("b", "r_sole_c1", Vector3::zeros()),
            ("c", "l_sole_c1", Vector3::zeros()),
            ("d", "l_sole_c4", Vector3::zeros()),
            ("e", "l_sole_c1", Vector3::new(-0.05, 0.0, 0.0)),
        ] {
            sot.add_contact(name, PointContact::new(frame, p, n).unwrap())
                .unwrap();
        }
        let out = sot.compute(0.0, &q, &v).unwrap().clone();
        assert_eq!(out.status, Status::Optimal);
        // The helper assumes contacts at frame origins; check (1) by hand here.
        let mut data = Data::new(&model);
        let mut r = algorithm::rnea(&model, &mut data, &q, &v, &out.ddq)
            .unwrap()
            .clone();
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        for name in ["a", "b", "c", "d", "e"] {
            let c = sot.contact(name).unwrap();
            let fr = &model.frames()[model.frame_id(c.frame()).unwrap()];
            let placement = fr
                .placement
                .mul(&sot_dynamics::spatial::Se3::from_translation(c.point()));
            let mut j = nalgebra::DMatrix::zeros(6, model.nv);
            algorithm::point_jacobian(
                &model,
                &data,
                fr.parent_joint,
                &placement,
                ReferenceFrame::LocalWorldAligned,
                &mut j,
            )
            .unwrap();
            r -= j.rows(0, 3).transpose() * sot.contact_force(name).unwrap();
        }
        for (k, t) in out.tau.iter().enumerate() {
            r[6 + k] -= t;
        }
        assert!(r.amax() < 1e-8, "{f:?}: residual {:e}", r.amax());
        // The regularisation splits the shared point's force evenly.
        assert!((out.contact_forces[0] - out.contact_forces[1]).amax() < 1e-8);
        outs.push(out);
    }
    assert!(max_diff(&outs[0].tau, &outs[1].tau) < 1e-6);
    assert!(max_diff(&outs[0].ddq, &outs[1].ddq) < 1e-6);
}

#[test]
fn full_and_condensed_agree_with_active_friction_and_torque_limits() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let mut outs = Vec::new();
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::zeros());
        for foot in FEET {
            for k in 1..=4 {
                let name = format!("{foot}_c{k}");
                let c = PointContact::new(&name, Vector3::zeros(), Vector3::z())
                    .unwrap()
                    .with_friction(0.2, 6)
                    .unwrap();
                sot.add_contact(&name, c).unwrap();
            }
        }
        let mut data = Data::new(&model);
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        let com = sot.task_mut::<sot_hqp::stack::ComTask>("com").unwrap();
        com.mask = [true; 3];
        com.set_reference(data.com, Vector3::zeros(), Vector3::new(3.0, -2.0, 0.0))
            .unwrap();
        // Torque limits at 20 % of the effort limits, above the posture task.
        sot.add_task(
            "torque",
            2,
            sot_hqp::stack::TorqueLimitsTask::new(0.2).unwrap(),
        )
        .unwrap();
        let out = sot.compute(0.0, &q, &v).unwrap().clone();
        assert_eq!(out.status, Status::Optimal);
        assert!(dynamics_residual(&sot, &q, &v) < 1e-8);
        let lim = model.effort_limit();
        let saturated = out
            .tau
            .iter()
            .enumerate()
            .filter(|(k, t)| t.abs() > 0.2 * lim[6 + k] - 1e-6)
            .count();
        let torque_level = out
            .levels
            .iter()
            .find(|l| l.kind == LevelKind::Task { priority: 2 });
        assert!(torque_level.unwrap().violation_sq < 1e-12);
        assert!(saturated > 0, "{f:?}: no torque limit active");
        outs.push(out);
    }
    let (a, b) = (&outs[0], &outs[1]);
    assert!(
        max_diff(&a.tau, &b.tau) < 1e-6,
        "τ {:e}",
        max_diff(&a.tau, &b.tau)
    );
    assert!(max_diff(&a.ddq, &b.ddq) < 1e-6);
    for (x, y) in a.contact_forces.iter().zip(&b.contact_forces) {
        assert!((x - y).amax() < 1e-6);
    }
}

#[test]
fn contact_map_rank_is_revealed() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let v = vec![0.0; model.nv];
    let settings = settings(Formulation::Condensed);
    let mut sot = walking_stack(&q, settings.clone(), &FEET, None, Vector3::zeros());
    // Eight coplanar corners: 24 rows of rank 12.
    assert_eq!(sot.compute(0.0, &q, &v).unwrap().contact_rank, Some(12));
    remove_foot(&mut sot, "r_sole");
    assert_eq!(sot.compute(0.0, &q, &v).unwrap().contact_rank, Some(6));
    for k in [1, 2, 3] {
        sot.remove_contact(&format!("l_sole_c{k}")).unwrap();
    }
    assert_eq!(sot.compute(0.0, &q, &v).unwrap().contact_rank, Some(3));
    let c = PointContact::new("l_sole_c1", Vector3::zeros(), Vector3::z()).unwrap();
    sot.add_contact("l_sole_c1", c).unwrap();
    assert_eq!(sot.compute(0.0, &q, &v).unwrap().contact_rank, Some(5));
}

#[test]
fn flight_phase_without_contacts_agrees_and_falls_freely() {
    let model = hrp2(RootJoint::FreeFlyer);
    let q = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (_, v) = perturbed(&model, &q, 0.0, 0.2, &mut rng);
    let mut outs = Vec::new();
    for f in [Formulation::Full, Formulation::Condensed] {
        let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::zeros());
        let out = sot.compute(0.0, &q, &v).unwrap().clone();
        assert_eq!(out.status, Status::Optimal);
        assert!(dynamics_residual(&sot, &q, &v) < 1e-8);
        // No external force: the CoM falls with gravity whatever the torques.
        let mut data = Data::new(&model);
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        let acc = data.jcom.clone() * nalgebra::DVector::from_column_slice(&out.ddq) + data.acom;
        assert!(
            (acc - Vector3::new(0.0, 0.0, -9.81)).amax() < 1e-8,
            "{f:?}: {acc:?}"
        );
        outs.push(out);
    }
    assert!(max_diff(&outs[0].tau, &outs[1].tau) < 1e-6);
    assert!(max_diff(&outs[0].ddq, &outs[1].ddq) < 1e-6);
}

#[test]
fn contact_feedback_sets_the_points_classical_acceleration() {
    // With feedback, each point accelerates as -kp (p - anchor) - kd v: the anchors are a few
    // millimetres off the points and the robot moves, so both terms are non-zero.
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let points = ["r_sole_c1", "l_sole_c2"];
    let (kp, kd) = (400.0, 30.0);
    for _ in 0..3 {
        let (q, v) = perturbed(&model, &q0, 0.05, 0.5, &mut rng);
        let mut data = Data::new(&model);
        algorithm::forward_kinematics(&model, &mut data, &q, &v, &vec![0.0; model.nv]).unwrap();
        for f in [Formulation::Full, Formulation::Condensed] {
            let mut sot = walking_stack(&q, settings(f), &[], None, Vector3::zeros());
            let mut expected = Vec::new();
            for (k, p) in points.iter().enumerate() {
                let id = model.frame_id(p).unwrap();
                let pos = algorithm::frame_placement(&model, &data, id)
                    .unwrap()
                    .translation;
                let vel =
                    algorithm::frame_velocity(&model, &data, id, ReferenceFrame::LocalWorldAligned)
                        .unwrap()
                        .linear;
                let anchor = pos + Vector3::new(0.004, -0.003, 0.002 * (k as f64 + 1.0));
                let mut c = PointContact::new(p, Vector3::zeros(), Vector3::z()).unwrap();
                c.set_feedback(Some(ContactFeedback { anchor, kp, kd }))
                    .unwrap();
                sot.add_contact(p, c).unwrap();
                expected.push(-kp * (pos - anchor) - kd * vel);
            }
            let ddq = sot.compute(0.0, &q, &v).unwrap().ddq.clone();
            let got = classical_accelerations(&model, &q, &v, &ddq, &points);
            for ((p, want), a) in points.iter().zip(&expected).zip(got) {
                assert!(
                    want.norm() > 1.0,
                    "{p}: feedback too small to test ({want:?})"
                );
                assert!(
                    (a - want).amax() < 1e-8,
                    "{f:?} {p}: {a:?} against {want:?}"
                );
            }
        }
    }
}

#[test]
fn contact_feedback_rejects_bad_gains_and_anchors() {
    let mut c = PointContact::new("l_sole", Vector3::zeros(), Vector3::z()).unwrap();
    let ok = ContactFeedback {
        anchor: Vector3::zeros(),
        kp: 100.0,
        kd: 20.0,
    };
    for bad in [
        ContactFeedback { kp: -1.0, ..ok },
        ContactFeedback { kd: f64::NAN, ..ok },
        ContactFeedback {
            anchor: Vector3::new(0.0, f64::INFINITY, 0.0),
            ..ok
        },
    ] {
        assert!(c.set_feedback(Some(bad)).is_err(), "{bad:?} accepted");
        assert!(c.feedback().is_none());
    }
    c.set_feedback(Some(ok)).unwrap();
    assert_eq!(c.feedback(), Some(&ok));
    c.set_feedback(None).unwrap();
    assert!(c.feedback().is_none());
}
