//! Recursive Newton-Euler: inverse dynamics τ = A(q) q̈ + b(q, q̇) (Eq. 1 without contacts).

use super::kinematics::forward_pass;
use crate::Data;
use crate::error::{DynamicsError, check_vector};
use crate::model::Model;
use crate::spatial::Motion;

/// Backward pass after `forward_pass(q, v, a)`: fills `data.tau` (armature · a added when `a`
/// is given).
pub(crate) fn rnea_from_kinematics(model: &Model, data: &mut Data, a: Option<&[f64]>) {
    let g = Motion::new(-model.gravity, nalgebra::Vector3::zeros());
    let nj = model.njoints();
    for j in 1..nj {
        let p = model.parents[j];
        let li = &data.li_m_i[j];
        // a_gf = a + (gravity-free base accelerating upwards), propagated like an acceleration.
        let parent_gf = if p == 0 { g } else { data.a_gf[p] };
        let a_gf = li.act_inv_motion(&parent_gf) + (data.a[j] - li.act_inv_motion(&data.a[p]));
        data.a_gf[j] = a_gf;
        let y = &model.inertias[j];
        let vi = data.v[j];
        data.f[j] = y.mul_motion(&a_gf) + vi.cross_force(&y.mul_motion(&vi));
    }
    for j in (1..nj).rev() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let fj = data.f[j];
        match kind.axis_motion() {
            Some(s) => data.tau[iv] = s.dot(&fj),
            None => {
                for k in 0..3 {
                    data.tau[iv + k] = fj.linear[k];
                    data.tau[iv + 3 + k] = fj.angular[k];
                }
            }
        }
        if let Some(a) = a {
            let dofs = iv..iv + kind.nv();
            for ((t, arm), acc) in data.tau.as_mut_slice()[dofs.clone()]
                .iter_mut()
                .zip(&model.armature[dofs.clone()])
                .zip(&a[dofs])
            {
                *t += arm * acc;
            }
        }
        let p = model.parents[j];
        if p != 0 {
            let fp = data.li_m_i[j].act_force(&fj);
            data.f[p] += fp;
        }
    }
}

/// Inverse dynamics: the torques τ = A(q) a + b(q, v) (armature included), in `data.tau`.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<&'d nalgebra::DVector<f64>, DynamicsError> {
    check_vector("v", v, model.nv)?;
    check_vector("a", a, model.nv)?;
    forward_pass(model, data, q, Some(v), Some(a))?;
    rnea_from_kinematics(model, data, Some(a));
    Ok(&data.tau)
}

/// Nonlinear effects b(q, v) (Coriolis, centrifugal and gravity), in `data.nle`.
pub fn nonlinear_effects<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<&'d nalgebra::DVector<f64>, DynamicsError> {
    check_vector("v", v, model.nv)?;
    forward_pass(model, data, q, Some(v), None)?;
    rnea_from_kinematics(model, data, None);
    data.nle.copy_from(&data.tau);
    Ok(&data.nle)
}
