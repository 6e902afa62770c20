//! Shared helpers of the `stack_*` tests: the HRP-2 model, a half-sitting standing state and
//! the standard walking stack.
#![allow(dead_code)]

use nalgebra::{DMatrix, Vector3};
use rand::Rng;
use sot_dynamics::{Data, Model, ReferenceFrame, RootJoint, algorithm, configuration};
use sot_hqp::stack::{
    Capacity, ComTask, FrameReference, FrameTask, InterpolationTarget, InterpolationTask,
    PointContact, PostureTask, StackOfTasks, StackSettings,
};

pub const HRP2: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");

pub fn hrp2(root: RootJoint) -> Model {
    Model::from_urdf_file(HRP2, root).expect("HRP-2 URDF loads")
}

/// HRP-2 half-sitting with both soles at z = 0.
pub fn half_sitting(model: &Model) -> Vec<f64> {
    let mut q = configuration::neutral(model);
    let set = |q: &mut Vec<f64>, name: &str, val: f64| {
        let j = model.joint_id(name).expect("joint");
        q[model.idx_q(j)] = val;
    };
    for leg in ["RLEG", "LLEG"] {
        set(&mut q, &format!("{leg}_JOINT2"), -0.453786);
        set(&mut q, &format!("{leg}_JOINT3"), 0.872665);
        set(&mut q, &format!("{leg}_JOINT4"), -0.418879);
    }
    for (arm, s) in [("RARM", -1.0), ("LARM", 1.0)] {
        set(&mut q, &format!("{arm}_JOINT0"), 0.261799);
        set(&mut q, &format!("{arm}_JOINT1"), 0.174533 * s);
        set(
            &mut q,
            &format!("{arm}_JOINT3"),
            -std::f64::consts::FRAC_PI_6,
        );
        set(&mut q, &format!("{arm}_JOINT6"), 0.1);
    }
    if model.has_free_flyer() {
        let mut data = Data::new(model);
        algorithm::forward_kinematics_placements(model, &mut data, &q).unwrap();
        let sole = model.frame_id("r_sole").unwrap();
        let z = algorithm::frame_placement(model, &data, sole)
            .unwrap()
            .translation
            .z;
        q[2] -= z;
    }
    q
}

/// `q ⊕ δ` with `δ` uniform in `[-s, s]` on the joints (not on the free-flyer) and `v` uniform in
/// `[-sv, sv]` on every dof.
pub fn perturbed<R: Rng>(
    model: &Model,
    q: &[f64],
    s: f64,
    sv: f64,
    rng: &mut R,
) -> (Vec<f64>, Vec<f64>) {
    let mut dq = vec![0.0; model.nv];
    let off = model.nv - model.n_actuated();
    for d in dq.iter_mut().skip(off) {
        *d = rng.random_range(-s..=s);
    }
    let mut q1 = vec![0.0; model.nq];
    configuration::integrate(model, q, &dq, &mut q1).unwrap();
    let v = (0..model.nv).map(|_| rng.random_range(-sv..=sv)).collect();
    (q1, v)
}

pub const FEET: [&str; 2] = ["r_sole", "l_sole"];

/// Adds the four sole corners of `foot` as point contacts named `<foot>_c<k>`.
pub fn add_foot(sot: &mut StackOfTasks, foot: &str) {
    for k in 1..=4 {
        let name = format!("{foot}_c{k}");
        let c = PointContact::new(&name, Vector3::zeros(), Vector3::z()).unwrap();
        sot.add_contact(&name, c).unwrap();
    }
}

pub fn remove_foot(sot: &mut StackOfTasks, foot: &str) {
    for k in 1..=4 {
        sot.remove_contact(&format!("{foot}_c{k}")).unwrap();
    }
}

/// The walking stack of Sec. 3.3: CoM xy (0), waist z + roll + pitch (1), [swing foot (2)],
/// posture (3), on the contacts of `support` feet. References: the current CoM and waist
/// pose of `q` shifted by `com_shift`.
pub fn walking_stack(
    q: &[f64],
    settings: StackSettings,
    support: &[&str],
    swing: Option<&str>,
    com_shift: Vector3<f64>,
) -> StackOfTasks {
    let model = hrp2(RootJoint::FreeFlyer);
    let q_ref = half_sitting(&model);
    let posture = PostureTask::all_joints(&model, &q_ref, 10.0, 6.0).unwrap();
    let mut data = Data::new(&model);
    let v0 = vec![0.0; model.nv];
    algorithm::compute_all_terms(&model, &mut data, q, &v0).unwrap();
    let waist_pose = data.o_m_f[model.frame_id("BODY").unwrap()];
    let mut sot = StackOfTasks::new(model, Capacity::default(), settings).unwrap();
    for foot in support {
        add_foot(&mut sot, foot);
    }
    let mut com = ComTask::new([true, true, false], 100.0, 20.0).unwrap();
    com.set_reference(data.com + com_shift, Vector3::zeros(), Vector3::zeros())
        .unwrap();
    sot.add_task("com", 0, com).unwrap();
    let mut waist =
        FrameTask::new("BODY", [false, false, true, true, true, false], 100.0, 20.0).unwrap();
    waist
        .set_reference(FrameReference::at_rest(waist_pose))
        .unwrap();
    sot.add_task("waist", 1, waist).unwrap();
    if let Some(foot) = swing {
        let id = sot.model().frame_id(foot).unwrap();
        let mut pose = data.o_m_f[id];
        pose.translation += Vector3::new(0.1, 0.0, 0.05);
        let mut task = InterpolationTask::new(foot, [true; 6], 0.005).unwrap();
        task.set_target(InterpolationTarget {
            pose,
            velocity: sot_dynamics::spatial::Motion::zero(),
            end_time: 0.4,
        })
        .unwrap();
        sot.add_task("swing", 2, task).unwrap();
    }
    sot.add_task("posture", 3, posture).unwrap();
    sot
}

/// Linear point Jacobian (3 × nv) and classical drift of the origin of frame `name`.
pub fn point_terms(model: &Model, data: &Data, name: &str) -> (DMatrix<f64>, Vector3<f64>) {
    let id = model.frame_id(name).unwrap();
    let mut j = DMatrix::zeros(6, model.nv);
    algorithm::frame_jacobian(model, data, id, ReferenceFrame::LocalWorldAligned, &mut j).unwrap();
    let a =
        algorithm::frame_classical_acceleration(model, data, id, ReferenceFrame::LocalWorldAligned)
            .unwrap();
    (j.rows(0, 3).into_owned(), a.linear)
}

/// `max |x − y|`.
pub fn max_diff(x: &[f64], y: &[f64]) -> f64 {
    x.iter()
        .zip(y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// The dynamics residual `max |rnea(q, v, q̈) − J_cᵀ f − Sᵀ τ|` of the stack's last output,
/// with RNEA and the contact Jacobians recomputed independently.
pub fn dynamics_residual(sot: &StackOfTasks, q: &[f64], v: &[f64]) -> f64 {
    let model = sot.model();
    let out = sot.output();
    let mut data = Data::new(model);
    algorithm::compute_all_terms(model, &mut data, q, v).unwrap();
    let mut r = algorithm::rnea(model, &mut data, q, v, &out.ddq)
        .unwrap()
        .clone();
    algorithm::compute_all_terms(model, &mut data, q, v).unwrap();
    for (name, f) in sot.contact_names().zip(&out.contact_forces) {
        let c = sot.contact(name).unwrap();
        assert_eq!(c.point(), Vector3::zeros());
        let (j, _) = point_terms(model, &data, c.frame());
        r -= j.transpose() * f;
    }
    let off = model.nv - model.n_actuated();
    for (k, t) in out.tau.iter().enumerate() {
        r[off + k] -= t;
    }
    r.amax()
}

/// One recorded control cycle of a [`MotionCase`]: the controller time, the state and the CoM
/// reference (position, velocity, acceleration) of that cycle.
pub struct MotionState {
    pub t: f64,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub com: [Vector3<f64>; 3],
}

/// A sequence of consecutive 1 kHz control states along a motion, with what is needed to build
/// the stack that produced it ([`walking_stack`] at `build_q` on the `support` feet).
pub struct MotionCase {
    pub support: &'static [&'static str],
    pub swing: Option<&'static str>,
    pub build_q: Vec<f64>,
    pub states: Vec<MotionState>,
}

impl MotionCase {
    /// The walking stack of this case, built exactly as the one that recorded it.
    pub fn stack(&self, settings: StackSettings) -> StackOfTasks {
        walking_stack(
            &self.build_q,
            settings,
            self.support,
            self.swing,
            Vector3::zeros(),
        )
    }

    /// Runs the control cycle of state `k` (its CoM reference, then `compute`).
    pub fn cycle<'a>(
        &self,
        sot: &'a mut StackOfTasks,
        k: usize,
    ) -> Result<&'a sot_hqp::stack::Output, sot_hqp::stack::StackError> {
        let s = &self.states[k];
        sot.task_mut::<ComTask>("com")?
            .set_reference(s.com[0], s.com[1], s.com[2])?;
        sot.compute(s.t, &s.q, &s.v)
    }
}

/// Closed loop at 1 kHz: the stack's q̈ integrated semi-implicitly (`v += q̈ dt`,
/// `q ← q ⊕ v dt`), with the CoM reference of `com_ref(t)` set before each cycle. Returns the
/// recorded states (each before its cycle) and the state after the last one.
fn closed_loop(
    sot: &mut StackOfTasks,
    q: &mut [f64],
    v: &mut [f64],
    t0: f64,
    steps: usize,
    com_ref: impl Fn(f64) -> [Vector3<f64>; 3],
    record: bool,
) -> Vec<MotionState> {
    const DT: f64 = 1e-3;
    let mut states = Vec::new();
    let mut q1 = q.to_vec();
    for k in 0..steps {
        let t = t0 + k as f64 * DT;
        let com = com_ref(t);
        if record {
            states.push(MotionState {
                t,
                q: q.to_vec(),
                v: v.to_vec(),
                com,
            });
        }
        sot.task_mut::<ComTask>("com")
            .unwrap()
            .set_reference(com[0], com[1], com[2])
            .unwrap();
        let out = sot.compute(t, q, v).unwrap();
        for (vi, a) in v.iter_mut().zip(&out.ddq) {
            *vi += a * DT;
        }
        let dq: Vec<f64> = v.iter().map(|x| x * DT).collect();
        configuration::integrate(sot.model(), q, &dq, &mut q1).unwrap();
        q.copy_from_slice(&q1);
    }
    states
}

/// The two benchmark motions of HRP-2 from half-sitting, recorded in closed loop with the
/// condensed stack:
/// * double support: the CoM sways sideways towards the left sole and back,
///   `y(t) = Y (1 − cos 2πt/T)/2` with `Y` 90 % of the way to the left sole and T = 2 s
///   (2000 states, one period);
/// * single support on the left sole: after the sway's first half and 0.5 s holding the CoM
///   over the left sole, the right-sole contacts are released and the swing-foot interpolation
///   task of [`walking_stack`] lifts the right sole 5 cm and moves it 10 cm forwards in 0.4 s
///   (400 states).
pub fn benchmark_motions() -> (MotionCase, MotionCase) {
    use std::f64::consts::PI;
    let model = hrp2(RootJoint::FreeFlyer);
    let q0 = half_sitting(&model);
    let mut data = Data::new(&model);
    let zero = vec![0.0; model.nv];
    algorithm::compute_all_terms(&model, &mut data, &q0, &zero).unwrap();
    let com0 = data.com;
    let left = data.o_m_f[model.frame_id("l_sole").unwrap()].translation;
    let y_amp = 0.9 * (left.y - com0.y);
    let period = 2.0;
    let w = 2.0 * PI / period;
    let sway = move |t: f64| {
        let e = Vector3::y();
        [
            com0 + e * (0.5 * y_amp * (1.0 - (w * t).cos())),
            e * (0.5 * y_amp * w * (w * t).sin()),
            e * (0.5 * y_amp * w * w * (w * t).cos()),
        ]
    };
    let mut sot = walking_stack(&q0, StackSettings::default(), &FEET, None, Vector3::zeros());
    let (mut q, mut v) = (q0.clone(), zero.clone());
    let states = closed_loop(&mut sot, &mut q, &mut v, 0.0, 2000, sway, true);
    let double = MotionCase {
        support: &FEET,
        swing: None,
        build_q: q0.clone(),
        states,
    };
    // Shift over the left sole (first half period) and hold it there for 0.5 s.
    let (mut q, mut v) = (q0.clone(), zero);
    closed_loop(&mut sot, &mut q, &mut v, 0.0, 1000, sway, false);
    let over_left = sway(0.5 * period)[0];
    let hold = move |_t: f64| [over_left, Vector3::zeros(), Vector3::zeros()];
    closed_loop(&mut sot, &mut q, &mut v, 1.0, 500, hold, false);
    let build_q = q.clone();
    let mut sot = walking_stack(
        &build_q,
        StackSettings::default(),
        &["l_sole"],
        Some("r_sole"),
        Vector3::zeros(),
    );
    let states = closed_loop(&mut sot, &mut q, &mut v, 0.0, 400, hold, true);
    let single = MotionCase {
        support: &["l_sole"],
        swing: Some("r_sole"),
        build_q,
        states,
    };
    (double, single)
}
