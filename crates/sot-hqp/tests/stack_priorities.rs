//! Strict priorities on random stacks: adding lower-priority tasks never degrades a higher one.
#![cfg(feature = "stack")]

mod stack_common;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sot_dynamics::spatial::{Motion, Se3, exp3};
use sot_dynamics::{Data, RootJoint, algorithm};
use sot_hqp::solver::Status;
use sot_hqp::stack::{
    Capacity, ComTask, Formulation, FrameReference, FrameTask, LevelKind, PostureTask,
    StackOfTasks, StackSettings, VerticalPointTask,
};
use stack_common::*;

const FRAMES: [&str; 6] = [
    "BODY",
    "r_sole",
    "RARM_LINK6",
    "LARM_LINK6",
    "HEAD_LINK1",
    "CHEST_LINK1",
];

/// A random stack of `levels` task priorities on HRP-2 in double support; tasks at priority
/// `> keep` are left out.
fn random_stack(seed: u64, f: Formulation, keep: usize) -> (StackOfTasks, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let (q, v) = perturbed(&model, &q0, 0.05, 0.2, &mut rng);
    let mut data = Data::new(&model);
    algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
    let posture = PostureTask::all_joints(&model, &q0, 5.0, 4.0).unwrap();
    let mut sot = StackOfTasks::new(
        model.clone(),
        Capacity::default(),
        StackSettings::default().formulation(f),
    )
    .unwrap();
    add_foot(&mut sot, "l_sole");
    add_foot(&mut sot, "r_sole");
    for p in 0..4usize {
        for k in 0..2 {
            let name = format!("t{p}_{k}");
            let choice = rng.random_range(0..3);
            let kp = rng.random_range(10.0..200.0);
            let kd = 2.0 * f64::sqrt(kp);
            if p > keep {
                continue;
            }
            match choice {
                0 => {
                    let mut t = ComTask::new([true, true, rng.random_bool(0.5)], kp, kd).unwrap();
                    let d = Vector3::new(
                        rng.random_range(-0.1..0.1),
                        rng.random_range(-0.1..0.1),
                        -0.05,
                    );
                    t.set_reference(data.com + d, Vector3::zeros(), Vector3::zeros())
                        .unwrap();
                    sot.add_task(&name, p, t).unwrap();
                }
                1 => {
                    let frame = FRAMES[rng.random_range(0..FRAMES.len())];
                    let mask: [bool; 6] = std::array::from_fn(|_| rng.random_bool(0.6));
                    let mut t = FrameTask::new(frame, mask, kp, kd).unwrap();
                    let pose = data.o_m_f[model.frame_id(frame).unwrap()];
                    let w = Vector3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                    );
                    let target = Se3::new(
                        exp3(&w) * pose.rotation,
                        pose.translation
                            + Vector3::new(
                                rng.random_range(-0.2..0.2),
                                rng.random_range(-0.2..0.2),
                                rng.random_range(-0.2..0.2),
                            ),
                    );
                    t.set_reference(FrameReference {
                        pose: target,
                        velocity: Motion::zero(),
                        acceleration: Motion::zero(),
                    })
                    .unwrap();
                    sot.add_task(&name, p, t).unwrap();
                }
                _ => {
                    let frame = FRAMES[rng.random_range(2..FRAMES.len())];
                    let point = Vector3::new(
                        rng.random_range(-0.1..0.1),
                        0.0,
                        rng.random_range(-0.1..0.1),
                    );
                    let mut t = VerticalPointTask::new(frame, point, kp, kd).unwrap();
                    t.set_reference(rng.random_range(0.2..1.5), 0.0, 0.0)
                        .unwrap();
                    sot.add_task(&name, p, t).unwrap();
                }
            }
        }
    }
    if keep >= 4 {
        sot.add_task("posture", 4, posture).unwrap();
    }
    (sot, q, v)
}

fn task_violation(sot: &StackOfTasks, p: usize) -> f64 {
    sot.output()
        .levels
        .iter()
        .find(|l| l.kind == LevelKind::Task { priority: p })
        .map_or(0.0, |l| l.violation_sq)
}

#[test]
fn lower_tasks_never_degrade_higher_ones_on_random_stacks() {
    let mut degraded_somewhere = 0;
    for seed in 0..6 {
        for f in [Formulation::Condensed, Formulation::Full] {
            let (mut all, q, v) = random_stack(seed, f, 4);
            assert_eq!(all.compute(0.0, &q, &v).unwrap().status, Status::Optimal);
            for p in 0..4 {
                let (mut upto, _, _) = random_stack(seed, f, p);
                assert_eq!(upto.compute(0.0, &q, &v).unwrap().status, Status::Optimal);
                let alone = task_violation(&upto, p);
                let with_lower = task_violation(&all, p);
                assert!(
                    with_lower <= alone + 1e-9 * (1.0 + alone),
                    "seed {seed} {f:?} level {p}: {with_lower} with lower tasks vs {alone} alone"
                );
                // The higher levels keep their violation exactly.
                if p > 0 {
                    let higher = task_violation(&upto, p - 1);
                    let ref_higher = task_violation(&all, p - 1);
                    assert!((higher - ref_higher).abs() <= 1e-9 * (1.0 + higher));
                }
                if alone > 1e-6 {
                    degraded_somewhere += 1;
                }
            }
        }
    }
    // The random stacks do conflict (otherwise the test proves nothing).
    assert!(
        degraded_somewhere > 5,
        "only {degraded_somewhere} conflicting levels"
    );
}
