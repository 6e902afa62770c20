//! Joint and frame Jacobians.

use nalgebra::DMatrix;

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
            Some(s) => {
                let w = m.act_motion(&s);
                data.o_s[iv] = w;
                set_col(&mut data.j, iv, &w);
            }
            None => {
                debug_assert!(matches!(kind, JointKind::FreeFlyer));
                for k in 0..6 {
                    let mut e = Motion::zero();
                    if k < 3 {
                        e.linear[k] = 1.0;
                    } else {
                        e.angular[k - 3] = 1.0;
                    }
                    let w = m.act_motion(&e);
                    data.o_s[iv + k] = w;
                    set_col(&mut data.j, iv + k, &w);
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
    let out = out.as_mut_slice(); // column-major: column c is out[6c..6c + 6]
    out.fill(0.0);
    let o_m_f = data.o_m_i[joint].mul(placement);
    let p = o_m_f.translation;
    let rt = o_m_f.rotation.transpose();
    for &s in &model.supports[joint] {
        let kind = model.kinds[s].as_ref().expect("moving joint");
        let iv = model.idx_v[s];
        for c in iv..iv + kind.nv() {
            let (lin, ang) = (data.o_s[c].linear, data.o_s[c].angular);
            let (l, a) = match rf {
                ReferenceFrame::World => (lin, ang),
                ReferenceFrame::LocalWorldAligned => (lin + ang.cross(&p), ang),
                ReferenceFrame::Local => (rt * (lin + ang.cross(&p)), rt * ang),
            };
            let col = &mut out[6 * c..6 * c + 6];
            col[..3].copy_from_slice(l.as_slice());
            col[3..].copy_from_slice(a.as_slice());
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
