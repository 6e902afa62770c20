//! Rigid-body algorithms as free functions over `(model, data, q, v, a)`, one algorithm per
//! module as in Pinocchio. Every function validates input sizes and finiteness and returns a
//! [`crate::DynamicsError`] instead of panicking; none allocates.

pub mod aba;
pub mod cholesky;
pub mod com;
pub mod crba;
pub mod jacobian;
pub mod kinematics;
pub mod rnea;

pub use aba::aba;
pub use com::{center_of_mass, com_jacobian};
pub use crba::crba;
pub use jacobian::{compute_joint_jacobians, frame_jacobian, point_jacobian};
pub use kinematics::{
    forward_kinematics, forward_kinematics_placements, frame_acceleration,
    frame_classical_acceleration, frame_placement, frame_velocity, point_acceleration,
    point_classical_acceleration, point_velocity, update_frame_placements,
};
pub use rnea::{nonlinear_effects, rnea};

use crate::error::{DynamicsError, check_vector};
use crate::{Data, Model};

/// The frame in which a Jacobian, velocity or acceleration is expressed (Pinocchio's
/// `ReferenceFrame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceFrame {
    /// The body's own frame, about its origin.
    Local,
    /// World axes, about the world origin (the linear part is the velocity of the body point
    /// that is at the world origin).
    World,
    /// World axes, about the body frame's origin: what tasks and contacts use.
    LocalWorldAligned,
}

/// Everything a controller needs for one cycle, in one pass (Pinocchio's `computeAllTerms`):
/// placements and velocities, accelerations with `a = 0` (the drifts J̇q̇), world joint
/// Jacobians, the mass matrix A with armature, nonlinear effects b, and the centre of mass with
/// its velocity, drift and Jacobian. Frame placements are updated too.
pub fn compute_all_terms(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<(), DynamicsError> {
    check_vector("v", v, model.nv)?;
    kinematics::forward_pass(model, data, q, Some(v), None)?;
    update_frame_placements(model, data);
    jacobian::fill_world_jacobian(model, data);
    crba::crba_from_placements(model, data);
    rnea::rnea_from_kinematics(model, data, None);
    data.nle.copy_from(&data.tau);
    com::com_from_kinematics(model, data);
    com::com_jacobian_from_crba(model, data);
    data.chol_ready = false;
    Ok(())
}
