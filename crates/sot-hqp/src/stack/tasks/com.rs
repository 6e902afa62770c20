//! Centre-of-mass tracking task with an axis mask (the walk tracks x and y only, Sec. 3.3).

use nalgebra::Vector3;
use sot_dynamics::Model;

use crate::stack::task::{RowSpace, Task, TaskContext, TaskRows, impl_any};
use crate::stack::{StackError, error::check_finite};

/// CoM task: `J_com q̈ = c̈* − J̇_com q̇` with the PD law `c̈* = c̈_ref − Kp (c − c_ref) − Kd (ċ − ċ_ref)`
/// on the axes selected by `mask` (world x, y, z).
#[derive(Debug, Clone)]
pub struct ComTask {
    /// Which world axes are controlled.
    pub mask: [bool; 3],
    kp: f64,
    kd: f64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    acceleration: Vector3<f64>,
    error: Vector3<f64>,
}

impl ComTask {
    /// A CoM task on the axes of `mask` with gains `kp`, `kd` (reference: origin, at rest).
    pub fn new(mask: [bool; 3], kp: f64, kd: f64) -> Result<Self, StackError> {
        super::check_mask_gains(kp, kd)?;
        Ok(Self {
            mask,
            kp,
            kd,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            error: Vector3::zeros(),
        })
    }

    /// Sets the reference position, velocity and acceleration (e.g. from the pattern generator).
    pub fn set_reference(
        &mut self,
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        acceleration: Vector3<f64>,
    ) -> Result<(), StackError> {
        for (what, x) in [
            ("CoM reference position", &position),
            ("CoM reference velocity", &velocity),
            ("CoM reference acceleration", &acceleration),
        ] {
            check_finite(what, x.as_slice())?;
        }
        self.position = position;
        self.velocity = velocity;
        self.acceleration = acceleration;
        Ok(())
    }

    /// Sets the gains.
    pub fn set_gains(&mut self, kp: f64, kd: f64) -> Result<(), StackError> {
        super::check_mask_gains(kp, kd)?;
        self.kp = kp;
        self.kd = kd;
        Ok(())
    }

    /// `c − c_ref` at the last update.
    pub fn error(&self) -> Vector3<f64> {
        self.error
    }
}

impl Task for ComTask {
    fn prepare(&mut self, _model: &Model) -> Result<(), StackError> {
        Ok(())
    }
    fn max_rows(&self) -> usize {
        3
    }
    fn space(&self) -> RowSpace {
        RowSpace::Acceleration
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        let d = ctx.data;
        self.error = d.com - self.position;
        let de = d.vcom - self.velocity;
        for k in 0..3 {
            if !self.mask[k] {
                continue;
            }
            let acc = self.acceleration[k] - self.kp * self.error[k] - self.kd * de[k];
            let row = rows.push_eq(acc - d.acom[k])?;
            for (c, r) in row.iter_mut().enumerate() {
                *r = d.jcom[(k, c)];
            }
        }
        Ok(())
    }
    impl_any!();
}
