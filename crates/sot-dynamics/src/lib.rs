#![doc = include_str!("../README.md")]
//!
//! ---
//!
//! Rigid-body dynamics for humanoid robots, loaded from URDF: the role Pinocchio plays in
//! the rough-walk stack, with Pinocchio's conventions so results compare number for number.
//!
//! * A [`Model`] is immutable after loading; a [`Data`] holds every buffer, sized once, so the
//!   algorithms allocate nothing in a control loop.
//! * Configuration `q` (nq) and velocity `v` (nv) follow Pinocchio: a free-flyer root comes
//!   first as position + quaternion (x, y, z, w), its velocity expressed in the base frame;
//!   joints are ordered depth-first with siblings by joint name.
//! * Algorithms are free functions in [`algorithm`]: forward kinematics, frame Jacobians and
//!   drifts, RNEA, CRBA, ABA, centre of mass, and the tree-sparse Cholesky factor of Sec. 2.4.
//!
//! The joint-space dynamics are Eq. (1) of Ramos et al. 2014, `A q̈ + b + J_cᵀ f = Sᵀ τ`.
//!
//! # Example
//! ```
//! use sot_dynamics::{algorithm, configuration, Data, Model, RootJoint};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
//! let model = Model::from_urdf_file(path, RootJoint::FreeFlyer)?;
//! let mut data = Data::new(&model);
//! let q = configuration::neutral(&model);
//! let v = vec![0.0; model.nv];
//! // Gravity torques and the mass matrix at the neutral configuration.
//! let g = algorithm::nonlinear_effects(&model, &mut data, &q, &v)?.clone();
//! let a = algorithm::crba(&model, &mut data, &q)?;
//! assert_eq!(a.nrows(), model.nv);
//! // The base must carry the robot's weight: the vertical force equals m g.
//! assert!((g[2] - model.total_mass() * 9.81).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod algorithm;
pub mod configuration;
mod data;
mod error;
mod model;
pub mod spatial;
mod urdf;

pub use algorithm::ReferenceFrame;
pub use data::{ArticulatedInertia, Data};
pub use error::{DynamicsError, ModelError};
pub use model::{Frame, FrameId, FrameKind, Geometry, JointId, JointKind, Model, RootJoint, Shape};
pub use urdf::{load_urdf_file, load_urdf_str, sidecar_path};
