//! Posture task on any subset of the one-degree-of-freedom joints.

use sot_dynamics::{JointId, JointKind, Model};

use crate::stack::task::{Task, TaskContext, TaskRows, impl_any};
use crate::stack::{StackError, error::check_finite};

#[derive(Debug, Clone, Copy)]
struct Dof {
    iq: usize,
    iv: usize,
    unbounded: bool,
}

/// `q̈_j = −Kp (q_j − q_ref,j) − Kd q̇_j` for every joint `j` of the subset (one row each).
#[derive(Debug, Clone)]
pub struct PostureTask {
    joints: Vec<String>,
    dofs: Vec<Dof>,
    reference: Vec<f64>,
    kp: f64,
    kd: f64,
}

impl PostureTask {
    /// A posture task on the named joints, with one reference angle (or position) per joint.
    pub fn new(joints: &[&str], reference: &[f64], kp: f64, kd: f64) -> Result<Self, StackError> {
        super::check_mask_gains(kp, kd)?;
        if reference.len() != joints.len() {
            return Err(StackError::DimensionMismatch {
                what: "posture reference",
                expected: joints.len(),
                got: reference.len(),
            });
        }
        check_finite("posture reference", reference)?;
        Ok(Self {
            joints: joints.iter().map(|s| s.to_string()).collect(),
            dofs: Vec::new(),
            reference: reference.to_vec(),
            kp,
            kd,
        })
    }

    /// A posture task on every one-dof joint of `model`, the reference read from the
    /// configuration `q_ref` (nq entries).
    pub fn all_joints(model: &Model, q_ref: &[f64], kp: f64, kd: f64) -> Result<Self, StackError> {
        Self::joints_where(model, q_ref, |_| true, kp, kd)
    }

    /// A posture task on the one-dof joints of `model` that `keep` selects (e.g. those that
    /// do not support the feet, with [`Model::is_ancestor`]), the reference read from the
    /// configuration `q_ref` (nq entries).
    pub fn joints_where(
        model: &Model,
        q_ref: &[f64],
        keep: impl Fn(JointId) -> bool,
        kp: f64,
        kd: f64,
    ) -> Result<Self, StackError> {
        if q_ref.len() != model.nq {
            return Err(StackError::DimensionMismatch {
                what: "posture configuration",
                expected: model.nq,
                got: q_ref.len(),
            });
        }
        let mut names = Vec::new();
        let mut reference = Vec::new();
        for j in (1..model.njoints()).filter(|&j| keep(j)) {
            let iq = model.idx_q(j);
            match model.joint_kind(j) {
                Some(JointKind::FreeFlyer) | None => continue,
                Some(JointKind::RevoluteUnbounded { .. }) => {
                    reference.push(q_ref[iq + 1].atan2(q_ref[iq]))
                }
                Some(_) => reference.push(q_ref[iq]),
            }
            names.push(model.joint_names()[j].as_str());
        }
        Self::new(&names, &reference, kp, kd)
    }

    /// Sets the reference (one entry per joint of the subset, in construction order).
    pub fn set_reference(&mut self, reference: &[f64]) -> Result<(), StackError> {
        if reference.len() != self.reference.len() {
            return Err(StackError::DimensionMismatch {
                what: "posture reference",
                expected: self.reference.len(),
                got: reference.len(),
            });
        }
        check_finite("posture reference", reference)?;
        self.reference.copy_from_slice(reference);
        Ok(())
    }

    /// Sets the gains.
    pub fn set_gains(&mut self, kp: f64, kd: f64) -> Result<(), StackError> {
        super::check_mask_gains(kp, kd)?;
        self.kp = kp;
        self.kd = kd;
        Ok(())
    }

    /// The joint names of the subset.
    pub fn joints(&self) -> &[String] {
        &self.joints
    }
}

impl Task for PostureTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        self.dofs.clear();
        for name in &self.joints {
            let j = model
                .joint_id(name)
                .ok_or_else(|| StackError::UnknownJoint(name.clone()))?;
            let unbounded = match model.joint_kind(j) {
                Some(JointKind::FreeFlyer) | None => {
                    return Err(StackError::NotOneDof(name.clone()));
                }
                Some(JointKind::RevoluteUnbounded { .. }) => true,
                Some(_) => false,
            };
            self.dofs.push(Dof {
                iq: model.idx_q(j),
                iv: model.idx_v(j),
                unbounded,
            });
        }
        Ok(())
    }
    fn max_rows(&self) -> usize {
        self.joints.len()
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        for (dof, &r) in self.dofs.iter().zip(&self.reference) {
            let e = if dof.unbounded {
                let a = ctx.q[dof.iq + 1].atan2(ctx.q[dof.iq]) - r;
                a.sin().atan2(a.cos())
            } else {
                ctx.q[dof.iq] - r
            };
            let acc = -self.kp * e - self.kd * ctx.v[dof.iv];
            rows.push_unit(dof.iv, acc, acc)?;
        }
        Ok(())
    }
    impl_any!();
}
