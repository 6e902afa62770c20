//! The inverse-dynamics stack of tasks (Ramos et al. 2014, Sec. 2 and 3.3, Appendix A), on the
//! HQP of [`crate::solver`] and the rigid-body algorithms of `sot-dynamics`.
//!
//! * Tasks ([`tasks`]) implement [`Task`]: they emit rows `J q̈ = ë* − J̇ q̇` (Eq. 5) or bounds
//!   on q̈ or τ, knowing nothing of the solver or of each other. Jacobians are
//!   LOCAL_WORLD_ALIGNED; point tasks and contacts use the classical drift of their point.
//! * [`PointContact`]s give `J_c q̈ + J̇_c q̇ = 0` (3), `f_min ≤ n·f ≤ f_max` (4) and a friction
//!   pyramid. Contact forces are the reactions of the environment on the robot, so the
//!   dynamics read `A q̈ + b − J_cᵀ f = Sᵀ τ` (Eq. 1 with the paper's `f` = −reaction).
//! * [`StackOfTasks`] assembles `dynamics ≺ contacts ≺ forces ≺ tasks by priority ≺
//!   regularisation` in the [`Formulation::Full`] `(q̈, τ, f)` or the
//!   [`Formulation::Condensed`] `(u, f)` variables (Sec. 2.4: `q̈ = B(δ_c + V u)`, `A⁻¹ = BBᵀ`,
//!   `V` an orthonormal basis of ker `J_c B` from a pivoted QR with a relative rank tolerance,
//!   `δ_c = −(J_c B)⁺ J̇_c q̇`, τ by Eq. 8). Both end with the same regularisation level
//!   `w_τ τ = 0, w_f f = 0`, so their optimum is the same unique point.
//!
//! ```
//! use nalgebra::Vector3;
//! use sot_dynamics::{algorithm, configuration, Data, Model, RootJoint};
//! use sot_hqp::stack::{
//!     Capacity, ComTask, Formulation, PointContact, PostureTask, StackOfTasks, StackSettings,
//! };
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
//! let model = Model::from_urdf_file(path, RootJoint::FreeFlyer)?;
//! let mut q = configuration::neutral(&model);
//! // Put the soles on the ground z = 0.
//! let mut data = Data::new(&model);
//! algorithm::forward_kinematics_placements(&model, &mut data, &q)?;
//! let sole = model.frame_id("r_sole").unwrap();
//! q[2] -= algorithm::frame_placement(&model, &data, sole)?.translation.z;
//! let v = vec![0.0; model.nv];
//! let posture = PostureTask::all_joints(&model, &q, 10.0, 2.0 * 10f64.sqrt())?;
//! let mut sot = StackOfTasks::new(model, Capacity::default(), StackSettings::default())?;
//! for foot in ["r_sole", "l_sole"] {
//!     for c in 1..=4 {
//!         let contact = PointContact::new(&format!("{foot}_c{c}"), Vector3::zeros(), Vector3::z())?;
//!         sot.add_contact(&format!("{foot}_c{c}"), contact)?;
//!     }
//! }
//! sot.add_task("com", 0, ComTask::new([true, true, false], 100.0, 20.0)?)?;
//! sot.add_task("posture", 1, posture)?;
//! let com = {
//!     let out = sot.compute(0.0, &q, &v)?;
//!     assert!(out.contact_forces.iter().all(|f| f.z >= -1e-9));
//!     sot.data().com
//! };
//! sot.task_mut::<ComTask>("com")?.set_reference(com, Vector3::zeros(), Vector3::zeros())?;
//! let out = sot.compute(0.001, &q, &v)?;
//! // Standing still: the feet carry the weight.
//! let fz: f64 = out.contact_forces.iter().map(|f| f.z).sum();
//! let weight = sot.model().total_mass() * 9.81;
//! assert!((fz - weight).abs() < 1e-6 * weight);
//! sot.set_formulation(Formulation::Full);
//! let tau_condensed = sot.output().tau.clone();
//! let out = sot.compute(0.001, &q, &v)?;
//! let gap = out.tau.iter().zip(&tau_condensed).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
//! assert!(gap < 1e-6, "full and condensed differ by {gap}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cod;
mod contact;
pub(crate) mod error;
mod settings;
mod stack_of_tasks;
pub mod task;
pub mod tasks;

pub use contact::{ContactFeedback, PointContact};
pub use error::StackError;
pub use settings::{Capacity, Formulation, StackSettings};
pub use stack_of_tasks::{LevelKind, LevelOutcome, Output, StackOfTasks};
pub use task::{RowSpace, Task, TaskContext, TaskRows};
pub use tasks::{
    ComTask, FrameReference, FrameTask, InterpolationTarget, InterpolationTask, JointLimitsTask,
    PostureTask, TorqueLimitsTask, VerticalPointTask,
};
