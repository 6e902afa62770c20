//! Closed loop on a fixed-base HRP-2 (30 dof, no contacts) integrated with ABA: the PD law of
//! each task is realised exactly (the error follows ë + Kd ė + Kp e = 0), and the interpolation
//! task of Appendix A reaches its end pose at its end time.
#![cfg(feature = "stack")]

mod stack_common;

use nalgebra::Vector3;
use sot_dynamics::spatial::{Motion, Se3, exp3};
use sot_dynamics::{Data, Model, RootJoint, algorithm};
use sot_hqp::stack::{
    Capacity, Formulation, FrameReference, FrameTask, InterpolationTarget, InterpolationTask,
    PostureTask, StackOfTasks, StackSettings, VerticalPointTask,
};
use stack_common::*;

const DT: f64 = 1e-3;

/// One semi-implicit Euler step with the stack's torques through ABA; returns max |q̈_aba − q̈|.
fn step(sot: &mut StackOfTasks, data: &mut Data, t: f64, q: &mut Vec<f64>, v: &mut [f64]) -> f64 {
    let model: Model = sot.model().clone();
    let out = sot.compute(t, q, v).unwrap();
    let ddq = algorithm::aba(&model, data, q, v, &out.tau)
        .unwrap()
        .clone();
    let gap = max_diff(ddq.as_slice(), &out.ddq);
    for (vi, a) in v.iter_mut().zip(ddq.iter()) {
        *vi += DT * a;
    }
    let dq: Vec<f64> = v.iter().map(|x| x * DT).collect();
    let mut q1 = vec![0.0; model.nq];
    sot_dynamics::configuration::integrate(&model, q, &dq, &mut q1).unwrap();
    *q = q1;
    gap
}

#[test]
fn pd_tasks_converge_as_the_closed_form_response() {
    for f in [Formulation::Condensed, Formulation::Full] {
        let model = hrp2(RootJoint::Fixed);
        let mut q = half_sitting(&model);
        let mut v = vec![0.0; model.nv];
        let mut data = Data::new(&model);
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        let hand = data.o_m_f[model.frame_id("RARM_LINK6").unwrap()];
        let target = Se3::new(
            exp3(&Vector3::new(0.1, -0.15, 0.05)) * hand.rotation,
            hand.translation + Vector3::new(0.04, -0.03, 0.05),
        );
        let (kp, kd) = (100.0, 20.0);
        let mut rhand = FrameTask::new("RARM_LINK6", [true; 6], kp, kd).unwrap();
        rhand
            .set_reference(FrameReference::at_rest(target))
            .unwrap();
        let lpoint = Vector3::new(0.0, 0.0, -0.1);
        let mut lz = VerticalPointTask::new("LARM_LINK6", lpoint, kp, kd).unwrap();
        algorithm::forward_kinematics_placements(&model, &mut data, &q).unwrap();
        let l = model.frames()[model.frame_id("LARM_LINK6").unwrap()].clone();
        let z0 = data.o_m_i[l.parent_joint]
            .mul(&l.placement)
            .act_point(&lpoint)
            .z;
        lz.set_reference(z0 + 0.06, 0.0, 0.0).unwrap();
        let posture = PostureTask::all_joints(&model, &q, 1.0, 2.0).unwrap();
        let mut sot = StackOfTasks::new(
            model,
            Capacity::default(),
            StackSettings::default().formulation(f),
        )
        .unwrap();
        sot.add_task("rhand", 0, rhand).unwrap();
        sot.add_task("lz", 0, lz).unwrap();
        sot.add_task("posture", 1, posture).unwrap();
        let w = kp.sqrt();
        let e0 = hand.translation - target.translation;
        let mut worst_gap: f64 = 0.0;
        let mut worst_track: f64 = 0.0;
        for i in 0..1000 {
            let t = i as f64 * DT;
            worst_gap = worst_gap.max(step(&mut sot, &mut data, t, &mut q, &mut v));
            // Error of the state *before* this step, against (1 + ωt) e^{−ωt} e₀ (critical damping).
            let e = Vector3::from(
                sot.task::<FrameTask>("rhand").unwrap().error()[..3]
                    .try_into()
                    .map(|a: [f64; 3]| a)
                    .unwrap(),
            );
            let analytic = e0 * (1.0 + w * t) * (-w * t).exp();
            worst_track = worst_track.max((e - analytic).norm() / e0.norm());
            let h = sot.task::<VerticalPointTask>("lz").unwrap().height();
            let ez = -0.06 * (1.0 + w * t) * (-w * t).exp();
            worst_track = worst_track.max(((h - z0 - 0.06) - ez).abs() / 0.06);
        }
        assert!(
            worst_gap < 1e-6,
            "{f:?}: ABA and stack accelerations differ by {worst_gap:e}"
        );
        assert!(
            worst_track < 0.01,
            "{f:?}: PD response off the closed form by {worst_track:.4}"
        );
        let e = sot.task::<FrameTask>("rhand").unwrap().error();
        let norm: f64 = e.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(norm < 1e-3, "{f:?}: final 6D error {norm}");
    }
}

#[test]
fn interpolation_reaches_the_end_pose_at_the_end_time() {
    let model = hrp2(RootJoint::Fixed);
    let mut q = half_sitting(&model);
    let mut v = vec![0.0; model.nv];
    let mut data = Data::new(&model);
    algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
    let id = model.frame_id("RARM_LINK6").unwrap();
    let hand = data.o_m_f[id];
    let end = Se3::new(
        exp3(&Vector3::new(0.0, 0.2, 0.0)) * hand.rotation,
        hand.translation + Vector3::new(0.06, 0.02, 0.08),
    );
    let end_velocity = Motion::new(Vector3::new(0.0, 0.0, -0.05), Vector3::zeros());
    let mut task = InterpolationTask::new("RARM_LINK6", [true; 6], 0.005).unwrap();
    task.set_target(InterpolationTarget {
        pose: end,
        velocity: end_velocity,
        end_time: 0.5,
    })
    .unwrap();
    let posture = PostureTask::all_joints(&model, &q, 1.0, 2.0).unwrap();
    let mut sot =
        StackOfTasks::new(model.clone(), Capacity::default(), StackSettings::default()).unwrap();
    sot.add_task("swing", 0, task).unwrap();
    sot.add_task("posture", 1, posture).unwrap();
    let mut held = None;
    for i in 0..=500 {
        let t = i as f64 * DT;
        step(&mut sot, &mut data, t, &mut q, &mut v);
        let acc = sot
            .task::<InterpolationTask>("swing")
            .unwrap()
            .reference_acceleration();
        if 0.5 - t < 0.005 {
            // Below the threshold the previous ë* is kept.
            match held {
                None => held = Some(acc),
                Some(h) => assert_eq!(h, acc, "t = {t}"),
            }
        }
    }
    algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
    let pose = data.o_m_f[id];
    let vel = algorithm::frame_velocity(
        &model,
        &data,
        id,
        sot_dynamics::ReferenceFrame::LocalWorldAligned,
    )
    .unwrap();
    let dp = (pose.translation - end.translation).norm();
    let dr = sot_hqp::stack::tasks::rotation_error(&pose.rotation, &end.rotation).norm();
    let dv = (vel.linear - end_velocity.linear).norm();
    assert!(dp < 1e-3, "end position off by {dp}");
    assert!(dr < 5e-3, "end orientation off by {dr}");
    assert!(dv < 1e-2, "end velocity off by {dv}");
}

#[test]
fn a_posture_on_the_joints_off_a_chain_leaves_the_chain_to_the_levels_above() {
    // Posture on the joints that do not support the right sole, one level below a right-sole
    // task: the selected joints follow the PD law, and the right leg alone serves the sole.
    let model = hrp2(RootJoint::Fixed);
    let q_ref = half_sitting(&model);
    let mut q = q_ref.clone();
    let sole = model.frames()[model.frame_id("r_sole").unwrap()].parent_joint;
    let off_chain = |j| !model.is_ancestor(j, sole);
    let (kp, kd) = (25.0, 10.0);
    let posture = PostureTask::joints_where(&model, &q_ref, off_chain, kp, kd).unwrap();
    let all = PostureTask::all_joints(&model, &q_ref, kp, kd).unwrap();
    let chain: Vec<&str> = model.supports(sole)[..]
        .iter()
        .map(|&j| model.joint_names()[j].as_str())
        .collect();
    assert_eq!(chain.len(), 6, "{chain:?}");
    assert_eq!(posture.joints().len() + chain.len(), all.joints().len());
    assert!(
        posture
            .joints()
            .iter()
            .all(|n| !chain.contains(&n.as_str()))
    );
    for (k, x) in q.iter_mut().enumerate() {
        *x += 0.02 * ((k % 5) as f64 - 2.0);
    }
    let v: Vec<f64> = (0..model.nv)
        .map(|k| 0.1 * ((k % 3) as f64 - 1.0))
        .collect();
    let mut data = Data::new(&model);
    algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
    let mut sole_task = FrameTask::new("r_sole", [true; 6], 100.0, 20.0).unwrap();
    let lifted = data.o_m_f[model.frame_id("r_sole").unwrap()];
    sole_task
        .set_reference(FrameReference::at_rest(Se3::new(
            lifted.rotation,
            lifted.translation + Vector3::new(0.02, 0.0, 0.03),
        )))
        .unwrap();
    let mut sot =
        StackOfTasks::new(model.clone(), Capacity::default(), StackSettings::default()).unwrap();
    sot.add_task("sole", 0, sole_task).unwrap();
    sot.add_task("upper", 1, posture).unwrap();
    let ddq = sot.compute(0.0, &q, &v).unwrap().ddq.to_vec();
    let mut worst: f64 = 0.0;
    for j in (1..model.njoints()).filter(|&j| off_chain(j)) {
        let (iq, iv) = (model.idx_q(j), model.idx_v(j));
        let want = -kp * (q[iq] - q_ref[iq]) - kd * v[iv];
        worst = worst.max((ddq[iv] - want).abs());
    }
    assert!(worst < 1e-6, "posture joints off their PD law by {worst:e}");
    let err = sot.task::<FrameTask>("sole").unwrap().error();
    assert!(
        err.iter().any(|e| e.abs() > 0.01),
        "the sole task has work to do"
    );
    let leg_moves = model.supports(sole)[..]
        .iter()
        .any(|&j| ddq[model.idx_v(j)].abs() > 1.0);
    assert!(leg_moves, "the right leg serves the sole task");
}

#[test]
fn joint_position_and_velocity_limits_hold_in_closed_loop() {
    for f in [Formulation::Condensed, Formulation::Full] {
        let model = hrp2(RootJoint::Fixed);
        let mut q = half_sitting(&model);
        let mut v = vec![0.0; model.nv];
        let mut data = Data::new(&model);
        let elbow = model.joint_id("RARM_JOINT3").unwrap();
        let (iq, iv) = (model.idx_q(elbow), model.idx_v(elbow));
        let upper = model.upper_position_limit()[iq];
        let vmax = model.velocity_limit()[iv];
        // The posture drives the elbow 0.8 rad beyond its upper limit, fast.
        let mut q_ref = q.clone();
        q_ref[iq] = upper + 0.8;
        let posture = PostureTask::all_joints(&model, &q_ref, 400.0, 10.0).unwrap();
        let mut sot = StackOfTasks::new(
            model.clone(),
            Capacity::default(),
            StackSettings::default().formulation(f),
        )
        .unwrap();
        let limits = sot_hqp::stack::JointLimitsTask::new(0.01, true, true).unwrap();
        sot.add_task("limits", 0, limits).unwrap();
        sot.add_task("posture", 1, posture).unwrap();
        let mut peak_v: f64 = 0.0;
        for i in 0..800 {
            step(&mut sot, &mut data, i as f64 * DT, &mut q, &mut v);
            assert!(
                q[iq] <= upper + 1e-6,
                "{f:?} step {i}: q = {} > {upper}",
                q[iq]
            );
            assert!(
                v[iv].abs() <= vmax + 1e-6,
                "{f:?}: |v| = {} > {vmax}",
                v[iv]
            );
            peak_v = peak_v.max(v[iv].abs());
        }
        // It did move up to the limit (the test binds).
        assert!(q[iq] > upper - 0.02, "{f:?}: elbow stopped at {}", q[iq]);
        assert!(peak_v > 0.1);
    }
}
