//! Operational-point tracking task: 6D with a mask over the axes (Sec. 3.3's partial waist task).

use nalgebra::{DMatrix, Matrix3};
use sot_dynamics::spatial::{Motion, Se3, log3};
use sot_dynamics::{Model, ReferenceFrame, algorithm};

use crate::stack::task::{Task, TaskContext, TaskRows, frame_id, impl_any};
use crate::stack::{StackError, error::check_finite};

/// Orientation error on SO(3), in world axes: `log(R R_refᵀ)` (so `R = exp(e) R_ref`).
pub fn rotation_error(r: &Matrix3<f64>, r_ref: &Matrix3<f64>) -> nalgebra::Vector3<f64> {
    log3(&(r * r_ref.transpose()))
}

/// The rows of a 6D task on an operational frame: `J q̈ = ë* − J̇ q̇` on the masked axes, with
/// the LOCAL_WORLD_ALIGNED Jacobian and the classical drift of the frame origin. Shared by the
/// tracking and the interpolation tasks, which differ only in `ë*`.
#[derive(Debug, Clone)]
pub(crate) struct FrameRows {
    name: String,
    pub(crate) id: usize,
    jac: DMatrix<f64>,
}

impl FrameRows {
    pub(crate) fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            id: usize::MAX,
            jac: DMatrix::zeros(0, 0),
        }
    }

    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    pub(crate) fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        self.id = frame_id(model, &self.name)?;
        self.jac = DMatrix::zeros(6, model.nv);
        Ok(())
    }

    /// Pushes `J q̈ = acc − J̇ q̇` (linear then angular) on the axes of `mask`.
    pub(crate) fn push(
        &mut self,
        ctx: &TaskContext<'_>,
        mask: &[bool; 6],
        acc: &[f64; 6],
        rows: &mut TaskRows,
    ) -> Result<(), StackError> {
        let (m, d) = (ctx.model, ctx.data);
        let lwa = ReferenceFrame::LocalWorldAligned;
        let drift = algorithm::frame_classical_acceleration(m, d, self.id, lwa)?;
        algorithm::frame_jacobian(m, d, self.id, lwa, &mut self.jac)?;
        let mut rhs = *acc;
        for k in 0..3 {
            rhs[k] -= drift.linear[k];
            rhs[k + 3] -= drift.angular[k];
        }
        rows.push_masked(&self.jac, mask, &rhs)
    }
}

/// Desired pose, velocity and acceleration of a frame. Velocities and accelerations are in
/// world axes at the frame origin (LOCAL_WORLD_ALIGNED), linear part first; the acceleration's
/// linear part is the classical acceleration of the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameReference {
    /// Desired placement in the world.
    pub pose: Se3,
    /// Desired velocity (LOCAL_WORLD_ALIGNED).
    pub velocity: Motion,
    /// Desired acceleration (LOCAL_WORLD_ALIGNED).
    pub acceleration: Motion,
}

impl FrameReference {
    /// A pose at rest.
    pub fn at_rest(pose: Se3) -> Self {
        Self {
            pose,
            velocity: Motion::zero(),
            acceleration: Motion::zero(),
        }
    }

    pub(crate) fn check(&self) -> Result<(), StackError> {
        if !self.pose.is_finite() {
            return Err(StackError::NonFinite {
                what: "frame reference pose".into(),
            });
        }
        check_finite(
            "frame reference velocity",
            self.velocity.to_vector().as_slice(),
        )?;
        check_finite(
            "frame reference acceleration",
            self.acceleration.to_vector().as_slice(),
        )
    }
}

/// Tracking task on an operational frame, `J q̈ = ë* − J̇ q̇` on the axes of `mask`
/// (`[x, y, z, roll, pitch, yaw]` in world axes), with the PD law
/// `ë* = ë_ref − Kp e − Kd ė`, `e = (p − p_ref, log(R R_refᵀ))`. The Jacobian is
/// LOCAL_WORLD_ALIGNED and the drift is the classical one of the frame origin.
#[derive(Debug, Clone)]
pub struct FrameTask {
    frame: FrameRows,
    /// Controlled axes: linear x, y, z then angular x, y, z (world axes).
    pub mask: [bool; 6],
    kp: f64,
    kd: f64,
    reference: FrameReference,
    error: [f64; 6],
}

impl FrameTask {
    /// A task on the frame named `frame` (resolved when added to a stack).
    pub fn new(frame: &str, mask: [bool; 6], kp: f64, kd: f64) -> Result<Self, StackError> {
        super::check_mask_gains(kp, kd)?;
        Ok(Self {
            frame: FrameRows::new(frame),
            mask,
            kp,
            kd,
            reference: FrameReference::at_rest(Se3::identity()),
            error: [0.0; 6],
        })
    }

    /// Sets the reference.
    pub fn set_reference(&mut self, reference: FrameReference) -> Result<(), StackError> {
        reference.check()?;
        self.reference = reference;
        Ok(())
    }

    /// The reference.
    pub fn reference(&self) -> &FrameReference {
        &self.reference
    }

    /// Sets the gains.
    pub fn set_gains(&mut self, kp: f64, kd: f64) -> Result<(), StackError> {
        super::check_mask_gains(kp, kd)?;
        self.kp = kp;
        self.kd = kd;
        Ok(())
    }

    /// The frame name.
    pub fn frame(&self) -> &str {
        self.frame.name()
    }

    /// The error `e` (position, then rotation vector) at the last update.
    pub fn error(&self) -> [f64; 6] {
        self.error
    }
}

impl Task for FrameTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        self.frame.prepare(model)
    }
    fn max_rows(&self) -> usize {
        6
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        let (m, d) = (ctx.model, ctx.data);
        let id = self.frame.id;
        let pose = d.o_m_f[id];
        let vel = algorithm::frame_velocity(m, d, id, ReferenceFrame::LocalWorldAligned)?;
        let r = &self.reference;
        let ep = pose.translation - r.pose.translation;
        let er = rotation_error(&pose.rotation, &r.pose.rotation);
        let dv = vel.linear - r.velocity.linear;
        let dw = vel.angular - r.velocity.angular;
        let mut acc = [0.0; 6];
        for k in 0..3 {
            self.error[k] = ep[k];
            self.error[k + 3] = er[k];
            acc[k] = r.acceleration.linear[k] - self.kp * ep[k] - self.kd * dv[k];
            acc[k + 3] = r.acceleration.angular[k] - self.kp * er[k] - self.kd * dw[k];
        }
        self.frame.push(ctx, &self.mask, &acc, rows)
    }
    impl_any!();
}
