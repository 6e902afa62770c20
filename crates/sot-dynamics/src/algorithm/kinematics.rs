//! Forward kinematics: placements, spatial velocities and accelerations of joints and frames.

use nalgebra::{Matrix3, Vector3};

use super::ReferenceFrame;
use crate::Data;
use crate::error::{DynamicsError, check_vector};
use crate::model::{FrameId, JointId, JointKind, Model};
use crate::spatial::{Motion, Se3, skew};

/// Rotation by angle (cos, sin) about a unit axis (Rodrigues).
#[inline]
fn axis_rotation(axis: &Vector3<f64>, c: f64, s: f64) -> Matrix3<f64> {
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// The joint transform `M_J(q)` of joint `j`, from its configuration slice.
#[inline]
pub(crate) fn joint_transform(kind: &JointKind, q: &[f64]) -> Se3 {
    match kind {
        JointKind::FreeFlyer => {
            let (x, y, z, w) = (q[3], q[4], q[5], q[6]);
            let r = Matrix3::new(
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            );
            Se3::new(r, Vector3::new(q[0], q[1], q[2]))
        }
        JointKind::Revolute { axis } => {
            let (s, c) = q[0].sin_cos();
            Se3::new(axis_rotation(axis, c, s), Vector3::zeros())
        }
        JointKind::RevoluteUnbounded { axis } => {
            Se3::new(axis_rotation(axis, q[0], q[1]), Vector3::zeros())
        }
        JointKind::Prismatic { axis } => Se3::from_translation(axis.into_inner() * q[0]),
    }
}

/// `placement * M_J(q)`, with the product specialised for revolute joints about a coordinate
/// axis (only two columns of the rotation change).
#[inline]
pub(crate) fn joint_placement(placement: &Se3, kind: &JointKind, q: &[f64]) -> Se3 {
    let (axis, c, s) = match kind {
        JointKind::Revolute { axis } => {
            let (s, c) = q[0].sin_cos();
            (axis, c, s)
        }
        JointKind::RevoluteUnbounded { axis } => (axis, q[0], q[1]),
        _ => return placement.mul(&joint_transform(kind, q)),
    };
    let k = if axis.x == 1.0 {
        0
    } else if axis.y == 1.0 {
        1
    } else if axis.z == 1.0 {
        2
    } else {
        return placement.mul(&joint_transform(kind, q));
    };
    // R_axis(θ) mixes the two columns other than k: (i, j) cyclic after k.
    let (i, jj) = ((k + 1) % 3, (k + 2) % 3);
    let r = &placement.rotation;
    let ci = r.column(i).into_owned();
    let cj = r.column(jj).into_owned();
    let mut rot = *r;
    rot.set_column(i, &(ci * c + cj * s));
    rot.set_column(jj, &(cj * c - ci * s));
    Se3::new(rot, placement.translation)
}

/// The joint velocity `S q̇` (or `S q̈`) of a joint from its velocity slice.
#[inline]
pub(crate) fn joint_motion(kind: &JointKind, v: &[f64]) -> Motion {
    match kind {
        JointKind::FreeFlyer => Motion::new(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        ),
        JointKind::Revolute { axis } | JointKind::RevoluteUnbounded { axis } => {
            Motion::new(Vector3::zeros(), axis.into_inner() * v[0])
        }
        JointKind::Prismatic { axis } => Motion::new(axis.into_inner() * v[0], Vector3::zeros()),
    }
}

/// The shared forward pass: placements always; velocities when `v` is given; accelerations
/// (with `a`, or the drift with `a = 0` when only `v` is given).
pub(crate) fn forward_pass(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: Option<&[f64]>,
    a: Option<&[f64]>,
) -> Result<(), DynamicsError> {
    check_vector("q", q, model.nq)?;
    if let Some(v) = v {
        check_vector("v", v, model.nv)?;
    }
    if let Some(a) = a {
        check_vector("a", a, model.nv)?;
    }
    for j in 1..model.njoints() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let (iq, iv) = (model.idx_q[j], model.idx_v[j]);
        let p = model.parents[j];
        let li = joint_placement(&model.placements[j], kind, &q[iq..iq + kind.nq()]);
        data.o_m_i[j] = data.o_m_i[p].mul(&li);
        data.li_m_i[j] = li;
        if let Some(v) = v {
            let vj = joint_motion(kind, &v[iv..iv + kind.nv()]);
            let vi = li.act_inv_motion(&data.v[p]) + vj;
            data.v[j] = vi;
            data.v_j[j] = vj;
            let mut ai = li.act_inv_motion(&data.a[p]) + vi.cross_motion(&vj);
            if let Some(a) = a {
                ai += joint_motion(kind, &a[iv..iv + kind.nv()]);
            }
            data.a[j] = ai;
        }
    }
    Ok(())
}

/// Placements of every joint (`data.o_m_i`, `data.li_m_i`).
pub fn forward_kinematics_placements(
    model: &Model,
    data: &mut Data,
    q: &[f64],
) -> Result<(), DynamicsError> {
    forward_pass(model, data, q, None, None)
}

/// Placements, spatial velocities `data.v` and spatial accelerations `data.a` of every joint
/// (local frames). With `a = 0` the accelerations are the drifts used by tasks (J̇q̇).
pub fn forward_kinematics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<(), DynamicsError> {
    check_vector("v", v, model.nv)?;
    check_vector("a", a, model.nv)?;
    forward_pass(model, data, q, Some(v), Some(a))
}

/// Updates `data.o_m_f` from the joint placements.
pub fn update_frame_placements(model: &Model, data: &mut Data) {
    for (k, f) in model.frames.iter().enumerate() {
        data.o_m_f[k] = data.o_m_i[f.parent_joint].mul(&f.placement);
    }
}

fn frame(model: &Model, id: FrameId) -> Result<(JointId, &Se3), DynamicsError> {
    model
        .frames
        .get(id)
        .map(|f| (f.parent_joint, &f.placement))
        .ok_or(DynamicsError::UnknownFrame(id))
}

fn check_joint(model: &Model, joint: JointId) -> Result<(), DynamicsError> {
    if joint < model.njoints() {
        Ok(())
    } else {
        Err(DynamicsError::UnknownJoint(joint))
    }
}

/// World placement of a frame (after forward kinematics).
pub fn frame_placement(model: &Model, data: &Data, id: FrameId) -> Result<Se3, DynamicsError> {
    let (j, p) = frame(model, id)?;
    Ok(data.o_m_i[j].mul(p))
}

fn express(o_m_p: &Se3, local: Motion, rf: ReferenceFrame) -> Motion {
    match rf {
        ReferenceFrame::Local => local,
        ReferenceFrame::LocalWorldAligned => Motion::new(
            o_m_p.rotation * local.linear,
            o_m_p.rotation * local.angular,
        ),
        ReferenceFrame::World => o_m_p.act_motion(&local),
    }
}

/// A joint motion (velocity or acceleration) seen at a frame `placement` attached to `joint`.
fn point_motion(
    model: &Model,
    data: &Data,
    motions: &[Motion],
    joint: JointId,
    placement: &Se3,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    check_joint(model, joint)?;
    let local = placement.act_inv_motion(&motions[joint]);
    Ok(express(&data.o_m_i[joint].mul(placement), local, rf))
}

/// Spatial velocity of a point frame `placement` attached to `joint` (after forward kinematics
/// with velocities).
pub fn point_velocity(
    model: &Model,
    data: &Data,
    joint: JointId,
    placement: &Se3,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    point_motion(model, data, &data.v, joint, placement, rf)
}

/// Spatial acceleration of a point frame attached to `joint`.
pub fn point_acceleration(
    model: &Model,
    data: &Data,
    joint: JointId,
    placement: &Se3,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    point_motion(model, data, &data.a, joint, placement, rf)
}

/// Classical acceleration of a point frame attached to `joint`: the linear part is the true
/// acceleration of the frame origin (spatial linear part + ω × v). `World` is not meaningful
/// for classical accelerations and is treated as `LocalWorldAligned`.
pub fn point_classical_acceleration(
    model: &Model,
    data: &Data,
    joint: JointId,
    placement: &Se3,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    check_joint(model, joint)?;
    let v = placement.act_inv_motion(&data.v[joint]);
    let mut a = placement.act_inv_motion(&data.a[joint]);
    a.linear += v.angular.cross(&v.linear);
    let rf = if rf == ReferenceFrame::World {
        ReferenceFrame::LocalWorldAligned
    } else {
        rf
    };
    Ok(express(&data.o_m_i[joint].mul(placement), a, rf))
}

/// Spatial velocity of an operational frame.
pub fn frame_velocity(
    model: &Model,
    data: &Data,
    id: FrameId,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    let (j, p) = frame(model, id)?;
    point_velocity(model, data, j, p, rf)
}

/// Spatial acceleration of an operational frame (with `a = 0`: the spatial drift).
pub fn frame_acceleration(
    model: &Model,
    data: &Data,
    id: FrameId,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    let (j, p) = frame(model, id)?;
    point_acceleration(model, data, j, p, rf)
}

/// Classical acceleration of an operational frame (with `a = 0`: the classical drift J̇q̇ that
/// point tasks and point contacts need).
pub fn frame_classical_acceleration(
    model: &Model,
    data: &Data,
    id: FrameId,
    rf: ReferenceFrame,
) -> Result<Motion, DynamicsError> {
    let (j, p) = frame(model, id)?;
    point_classical_acceleration(model, data, j, p, rf)
}
