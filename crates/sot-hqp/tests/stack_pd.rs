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
