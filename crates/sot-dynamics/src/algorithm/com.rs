//! Centre of mass, its velocity and drift, and its Jacobian.

use nalgebra::Vector3;

use super::jacobian::fill_world_jacobian;
use super::kinematics::forward_pass;
use crate::Data;
use crate::error::DynamicsError;
use crate::model::Model;

/// CoM position, velocity and classical acceleration from the joint kinematics.
pub(crate) fn com_from_kinematics(model: &Model, data: &mut Data) {
    let (mut c, mut v, mut a) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    let mut m = 0.0;
    for j in 1..model.njoints() {
        let y = &model.inertias[j];
        if y.mass <= 0.0 {
            continue;
        }
        let cl = y.com();
        let o = &data.o_m_i[j];
        let vj = &data.v[j];
        let aj = &data.a[j];
        let vc = vj.linear + vj.angular.cross(&cl);
        let ac = aj.linear + aj.angular.cross(&cl) + vj.angular.cross(&vc);
        c += o.act_point(&cl) * y.mass;
        v += o.rotation * vc * y.mass;
        a += o.rotation * ac * y.mass;
        m += y.mass;
    }
    if m > 0.0 {
        data.com = c / m;
        data.vcom = v / m;
        data.acom = a / m;
    }
}

/// CoM Jacobian from `data.o_ycrb` and `data.j`.
pub(crate) fn com_jacobian_from_crba(model: &Model, data: &mut Data) {
    let total = data.o_ycrb[0].mass;
    if total <= 0.0 {
        data.jcom.fill(0.0);
        return;
    }
    for j in 1..model.njoints() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let y = &data.o_ycrb[j];
        for c in iv..iv + kind.nv() {
            let s = &data.o_s[c];
            let col = (s.linear * y.mass + s.angular.cross(&y.first_moment)) / total;
            data.jcom.set_column(c, &col);
        }
    }
    data.com = data.o_ycrb[0].com();
}

/// Centre of mass (`data.com`), and with `v` its velocity (`data.vcom`) and drift (`data.acom`,
/// the CoM acceleration for a = 0).
pub fn center_of_mass(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: Option<&[f64]>,
) -> Result<Vector3<f64>, DynamicsError> {
    match v {
        Some(v) => forward_pass(model, data, q, Some(v), None)?,
        None => {
            forward_pass(model, data, q, None, None)?;
            for x in data.v.iter_mut().chain(data.a.iter_mut()) {
                *x = Default::default();
            }
        }
    }
    com_from_kinematics(model, data);
    Ok(data.com)
}

/// CoM Jacobian (3 × nv) in `data.jcom`; also sets `data.com`.
pub fn com_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d nalgebra::Matrix3xX<f64>, DynamicsError> {
    forward_pass(model, data, q, None, None)?;
    fill_world_jacobian(model, data);
    // Only subtree masses and first moments are needed; the rotational parts of o_ycrb are
    // left as they were.
    for j in 0..model.njoints() {
        let y = &model.inertias[j];
        let o = &data.o_m_i[j];
        data.o_ycrb[j].mass = y.mass;
        data.o_ycrb[j].first_moment = o.rotation * y.first_moment + o.translation * y.mass;
    }
    for j in (1..model.njoints()).rev() {
        let (m, h) = (data.o_ycrb[j].mass, data.o_ycrb[j].first_moment);
        let p = &mut data.o_ycrb[model.parents[j]];
        p.mass += m;
        p.first_moment += h;
    }
    com_jacobian_from_crba(model, data);
    Ok(&data.jcom)
}
