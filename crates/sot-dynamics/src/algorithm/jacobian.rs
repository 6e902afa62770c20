//! Joint and frame Jacobians.

use nalgebra::{DMatrix, Vector3};

use super::ReferenceFrame;
use super::kinematics::forward_kinematics_placements;
use crate::Data;
use crate::error::DynamicsError;
use crate::model::{FrameId, JointId, JointKind, Model};
use crate::spatial::{Motion, Se3};

/// Fills `data.j` (6 × nv, world frame) from the joint placements.
pub(crate) fn fill_world_jacobian(model: &Model, data: &mut Data) {
    for j in 1..model.njoints() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let m = &data.o_m_i[j];
        match kind.axis_motion() {
            Some(s) => set_col(&mut data.j, iv, &m.act_motion(&s)),
            None => {
                debug_assert!(matches!(kind, JointKind::FreeFlyer));
                for k in 0..6 {
                    let mut e = Motion::zero();
                    if k < 3 {
                        e.linear[k] = 1.0;
                    } else {
                        e.angular[k - 3] = 1.0;
                    }
                    set_col(&mut data.j, iv + k, &m.act_motion(&e));
                }
            }
        }
    }
}

#[inline]
fn set_col(jm: &mut DMatrix<f64>, c: usize, m: &Motion) {
    for r in 0..3 {
        jm[(r, c)] = m.linear[r];
        jm[(r + 3, c)] = m.angular[r];
    }
}

/// Placements and world joint Jacobians (`data.j`) for configuration `q`.
pub fn compute_joint_jacobians(
    model: &Model,
    data: &mut Data,
    q: &[f64],
) -> Result<(), DynamicsError> {
    forward_kinematics_placements(model, data, q)?;
    fill_world_jacobian(model, data);
    Ok(())
}

/// Jacobian (6 × nv, linear rows first) of a frame `placement` rigidly attached to `joint`,
/// from `data.j` (call [`compute_joint_jacobians`] or `compute_all_terms` first). Columns of
/// joints that do not support `joint` are zero.
pub fn point_jacobian(
    model: &Model,
    data: &Data,
    joint: JointId,
    placement: &Se3,
    rf: ReferenceFrame,
    out: &mut DMatrix<f64>,
) -> Result<(), DynamicsError> {
    if joint >= model.njoints() {
        return Err(DynamicsError::UnknownJoint(joint));
    }
    if out.shape() != (6, model.nv) {
        return Err(DynamicsError::ShapeMismatch {
            what: "jacobian",
            expected: (6, model.nv),
            got: out.shape(),
        });
    }
    out.fill(0.0);
    let o_m_f = data.o_m_i[joint].mul(placement);
    let p = o_m_f.translation;
    let rt = o_m_f.rotation.transpose();
    for &s in &model.supports[joint] {
        let kind = model.kinds[s].as_ref().expect("moving joint");
        let iv = model.idx_v[s];
        for c in iv..iv + kind.nv() {
            let lin = Vector3::new(data.j[(0, c)], data.j[(1, c)], data.j[(2, c)]);
            let ang = Vector3::new(data.j[(3, c)], data.j[(4, c)], data.j[(5, c)]);
            let (l, a) = match rf {
                ReferenceFrame::World => (lin, ang),
                ReferenceFrame::LocalWorldAligned => (lin + ang.cross(&p), ang),
                ReferenceFrame::Local => (rt * (lin + ang.cross(&p)), rt * ang),
            };
            for r in 0..3 {
                out[(r, c)] = l[r];
                out[(r + 3, c)] = a[r];
            }
        }
    }
    Ok(())
}

/// Jacobian (6 × nv) of an operational frame. See [`point_jacobian`].
pub fn frame_jacobian(
    model: &Model,
    data: &Data,
    id: FrameId,
    rf: ReferenceFrame,
    out: &mut DMatrix<f64>,
) -> Result<(), DynamicsError> {
    let f = model
        .frames
        .get(id)
        .ok_or(DynamicsError::UnknownFrame(id))?;
    point_jacobian(model, data, f.parent_joint, &f.placement, rf, out)
}
