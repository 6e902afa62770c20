//! Vertical-point task: the height of an arbitrary point of a body (foot compliance, Sec. 3.2).

use nalgebra::{DMatrix, Vector3};
use sot_dynamics::spatial::Se3;
use sot_dynamics::{Model, ReferenceFrame, algorithm};

use crate::stack::task::{Task, TaskContext, TaskRows, frame_id, impl_any};
use crate::stack::{StackError, error::check_finite};

/// `J_z q̈ = z̈* − J̇_z q̇` for the world height of a point rigidly attached to a frame, with
/// `z̈* = z̈_ref − Kp (z − z_ref) − Kd (ż − ż_ref)`. The drift is the classical one of the point.
#[derive(Debug, Clone)]
pub struct VerticalPointTask {
    frame_name: String,
    point: Vector3<f64>,
    joint: usize,
    placement: Se3,
    kp: f64,
    kd: f64,
    reference: [f64; 3],
    jac: DMatrix<f64>,
    height: f64,
}

impl VerticalPointTask {
    /// A task on the point `point` (in the frame named `frame`).
    pub fn new(frame: &str, point: Vector3<f64>, kp: f64, kd: f64) -> Result<Self, StackError> {
        super::check_mask_gains(kp, kd)?;
        check_finite("vertical-point task point", point.as_slice())?;
        Ok(Self {
            frame_name: frame.to_string(),
            point,
            joint: usize::MAX,
            placement: Se3::identity(),
            kp,
            kd,
            reference: [0.0; 3],
            jac: DMatrix::zeros(0, 0),
            height: 0.0,
        })
    }

    /// Sets the reference height, vertical velocity and vertical acceleration.
    pub fn set_reference(&mut self, z: f64, vz: f64, az: f64) -> Result<(), StackError> {
        check_finite("vertical-point reference", &[z, vz, az])?;
        self.reference = [z, vz, az];
        Ok(())
    }

    /// Sets the gains.
    pub fn set_gains(&mut self, kp: f64, kd: f64) -> Result<(), StackError> {
        super::check_mask_gains(kp, kd)?;
        self.kp = kp;
        self.kd = kd;
        Ok(())
    }

    /// The point's height at the last update.
    pub fn height(&self) -> f64 {
        self.height
    }
}

impl Task for VerticalPointTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        let f = &model.frames()[frame_id(model, &self.frame_name)?];
        self.joint = f.parent_joint;
        self.placement = f.placement.mul(&Se3::from_translation(self.point));
        self.jac = DMatrix::zeros(6, model.nv);
        Ok(())
    }
    fn max_rows(&self) -> usize {
        1
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        let (m, d) = (ctx.model, ctx.data);
        let lwa = ReferenceFrame::LocalWorldAligned;
        let (j, p) = (self.joint, &self.placement);
        self.height = d.o_m_i[j].mul(p).translation.z;
        let vz = algorithm::point_velocity(m, d, j, p, lwa)?.linear.z;
        let drift = algorithm::point_classical_acceleration(m, d, j, p, lwa)?
            .linear
            .z;
        algorithm::point_jacobian(m, d, j, p, lwa, &mut self.jac)?;
        let [z_ref, vz_ref, az_ref] = self.reference;
        let acc = az_ref - self.kp * (self.height - z_ref) - self.kd * (vz - vz_ref);
        let row = rows.push_eq(acc - drift)?;
        for (c, r) in row.iter_mut().enumerate() {
            *r = self.jac[(2, c)];
        }
        Ok(())
    }
    impl_any!();
}
