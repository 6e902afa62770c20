//! Articulated-body algorithm: forward dynamics q̈ = A⁻¹(τ − b) in O(n), armature included.

use super::kinematics::forward_pass;
use crate::Data;
use crate::data::ArticulatedInertia;
use crate::error::{DynamicsError, check_vector};
use crate::model::{JointKind, Model};
use crate::spatial::{Force, Motion};

/// Forward dynamics: joint accelerations for torques `tau` (nv entries; the free-flyer's six
/// are an external wrench on the base, normally zero), in `data.ddq`.
pub fn aba<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> Result<&'d nalgebra::DVector<f64>, DynamicsError> {
    check_vector("v", v, model.nv)?;
    check_vector("tau", tau, model.nv)?;
    forward_pass(model, data, q, Some(v), None)?;
    let nj = model.njoints();
    for j in 1..nj {
        let y = &model.inertias[j];
        let vi = data.v[j];
        data.c[j] = vi.cross_motion(&data.v_j[j]);
        data.ia[j] = ArticulatedInertia::from_inertia(y);
        data.pa[j] = vi.cross_force(&y.mul_motion(&vi));
    }
    for j in (1..nj).rev() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let p = model.parents[j];
        match kind.axis_motion() {
            Some(s) => {
                let ia = data.ia[j];
                let u = ia.mul_motion(&s);
                let d = s.dot(&u) + model.armature[iv];
                let dinv = 1.0 / d;
                let ut = tau[iv] - s.dot(&data.pa[j]);
                data.u_dof[iv] = u;
                data.d_inv[iv] = dinv;
                data.u_tau[iv] = ut;
                if p != 0 {
                    let mut ia2 = ia;
                    ia2.a -= u.linear * u.linear.transpose() * dinv;
                    ia2.b -= u.linear * u.angular.transpose() * dinv;
                    ia2.c -= u.angular * u.angular.transpose() * dinv;
                    let k = ut * dinv;
                    let pa = data.pa[j]
                        + ia2.mul_motion(&data.c[j])
                        + Force::new(u.linear * k, u.angular * k);
                    let li = data.li_m_i[j];
                    data.ia[p] += ia2.transformed(&li);
                    data.pa[p] += li.act_force(&pa);
                }
            }
            None => {
                debug_assert!(matches!(kind, JointKind::FreeFlyer) && p == 0);
                let m = data.ia[j].to_matrix();
                data.ff_u = m;
                data.ff_dinv = match m.cholesky() {
                    Some(ch) => ch.inverse(),
                    None => m.try_inverse().unwrap_or_else(nalgebra::Matrix6::zeros),
                };
                let pa = &data.pa[j];
                for k in 0..3 {
                    data.ff_tau[k] = tau[iv + k] - pa.linear[k];
                    data.ff_tau[k + 3] = tau[iv + 3 + k] - pa.angular[k];
                }
            }
        }
    }
    let g = Motion::new(-model.gravity, nalgebra::Vector3::zeros());
    for j in 1..nj {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let p = model.parents[j];
        let parent_a = if p == 0 { g } else { data.a_gf[p] };
        let mut a = data.li_m_i[j].act_inv_motion(&parent_a) + data.c[j];
        match kind.axis_motion() {
            Some(s) => {
                let qdd = data.d_inv[iv]
                    * (data.u_tau[iv]
                        - data.u_dof[iv].linear.dot(&a.linear)
                        - data.u_dof[iv].angular.dot(&a.angular));
                data.ddq[iv] = qdd;
                a += s.scale(qdd);
            }
            None => {
                let av = a.to_vector();
                let qdd = data.ff_dinv * (data.ff_tau - data.ff_u.transpose() * av);
                for k in 0..6 {
                    data.ddq[iv + k] = qdd[k];
                }
                a.linear += qdd.fixed_rows::<3>(0);
                a.angular += qdd.fixed_rows::<3>(3);
            }
        }
        data.a_gf[j] = a;
    }
    Ok(&data.ddq)
}
