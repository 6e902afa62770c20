//! The recorded closed-loop motions of the `stack_cycle` benchmark: they are plausible (feet
//! stay on the ground, forces stay unilateral, the CoM and the swing foot track their
//! references), and both formulations give the same cycle on every state of the sequence as the
//! benchmark replays it (warm starts across changing data).
#![cfg(feature = "stack")]

mod stack_common;

use sot_dynamics::{Data, algorithm};
use sot_hqp::solver::Status;
use sot_hqp::stack::{Formulation, StackSettings};
use stack_common::*;

#[test]
fn benchmark_motions_are_plausible_and_formulations_agree() {
    let (double, single) = benchmark_motions();
    for (name, m) in [("double", &double), ("single", &single)] {
        let mut cond = m.stack(StackSettings::default());
        let mut full = m.stack(StackSettings::default().formulation(Formulation::Full));
        let model = cond.model().clone();
        let mut data = Data::new(&model);
        let mut gap = 0.0f64;
        for (k, s) in m.states.iter().enumerate() {
            let tau = {
                let out = m.cycle(&mut cond, k).unwrap();
                assert_eq!(out.status, Status::Optimal, "{name} state {k}");
                for f in &out.contact_forces {
                    assert!(f.z >= -1e-9, "{name} state {k}: normal force {}", f.z);
                }
                out.tau.clone()
            };
            let out = m.cycle(&mut full, k).unwrap();
            assert_eq!(out.status, Status::Optimal, "{name} state {k} (full)");
            gap = gap.max(max_diff(&out.tau, &tau));
            // Support soles stay on the ground (integration drift only).
            algorithm::forward_kinematics_placements(&model, &mut data, &s.q).unwrap();
            for foot in m.support {
                for c in 1..=4 {
                    let id = model.frame_id(&format!("{foot}_c{c}")).unwrap();
                    let z = algorithm::frame_placement(&model, &data, id)
                        .unwrap()
                        .translation
                        .z;
                    assert!(z.abs() < 1e-4, "{name} state {k}: {foot}_c{c} at z = {z}");
                }
            }
        }
        assert!(gap < 1e-6, "{name}: full and condensed τ differ by {gap:e}");
    }
    // The CoM follows the sway (PD lag only): at the end of the hold it is over the left sole.
    let last = single.states.last().unwrap();
    let model = hrp2(sot_dynamics::RootJoint::FreeFlyer);
    let mut data = Data::new(&model);
    algorithm::compute_all_terms(&model, &mut data, &last.q, &last.v).unwrap();
    let e = (data.com - last.com[0]).xy().norm();
    assert!(e < 5e-3, "CoM xy error {e} m at the end of single support");
    // The swing foot is near its target at the end of the 0.4 s swing.
    let sot = single.stack(StackSettings::default());
    let target = sot
        .task::<sot_hqp::stack::InterpolationTask>("swing")
        .unwrap()
        .target()
        .unwrap()
        .pose
        .translation;
    let foot = data.o_m_f[model.frame_id("r_sole").unwrap()].translation;
    assert!(
        (foot - target).norm() < 1e-2,
        "swing foot {foot:?}, target {target:?}"
    );
}
