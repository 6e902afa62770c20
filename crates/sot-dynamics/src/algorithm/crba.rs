//! Composite rigid-body algorithm: the joint-space inertia matrix A(q) (Eq. 1), world-frame
//! variant (composite inertias summed in the world frame, no per-joint transforms).

use nalgebra::DMatrix;

use super::jacobian::fill_world_jacobian;
use super::kinematics::forward_kinematics_placements;
use crate::Data;
use crate::error::DynamicsError;
use crate::model::Model;

/// Composite inertias of every subtree in the world frame (`data.o_ycrb`; index 0 holds the
/// whole robot).
pub(crate) fn composite_inertias(model: &Model, data: &mut Data) {
    data.o_ycrb[0] = Default::default();
    for j in 1..model.njoints() {
        data.o_ycrb[j] = data.o_m_i[j].act_inertia(&model.inertias[j]);
    }
    for j in (1..model.njoints()).rev() {
        let y = data.o_ycrb[j];
        data.o_ycrb[model.parents[j]] += y;
    }
}

/// CRBA once placements and `data.j` are up to date.
pub(crate) fn crba_from_placements(model: &Model, data: &mut Data) {
    composite_inertias(model, data);
    let nv = model.nv;
    for j in 1..model.njoints() {
        let kind = model.kinds[j].as_ref().expect("moving joint");
        let iv = model.idx_v[j];
        let y = data.o_ycrb[j];
        for c in iv..iv + kind.nv() {
            let f = y.mul_motion(&data.o_s[c]);
            for &s in &model.supports[j] {
                let sk = model.kinds[s].as_ref().expect("moving joint");
                let sv = model.idx_v[s];
                for r in sv..(sv + sk.nv()).min(c + 1) {
                    let m = data.o_s[r].dot(&f);
                    data.mass_matrix[(r, c)] = m;
                    data.mass_matrix[(c, r)] = m;
                }
            }
        }
    }
    for d in 0..nv {
        data.mass_matrix[(d, d)] += model.armature[d];
    }
    // Entries between dofs on different branches are structurally zero: they are never
    // written, and `Data::new` zeroes them.
}

/// The joint-space inertia matrix A(q) with armature, in `data.mass_matrix` (full, symmetric).
pub fn crba<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, DynamicsError> {
    forward_kinematics_placements(model, data, q)?;
    fill_world_jacobian(model, data);
    crba_from_placements(model, data);
    data.chol_ready = false;
    Ok(&data.mass_matrix)
}
