//! Tree-sparse factorisation of the mass matrix, A = Lᵀ D L (Featherstone's LTDL), and the
//! factor B of Sec. 2.4 with A⁻¹ = B Bᵀ, B = L⁻¹ D^{-1/2}.
//!
//! L is unit lower triangular with non-zeros only between a dof and its ancestors, so every
//! product below costs O(nv · depth). Call [`crba`](super::crba()) (or `compute_all_terms`)
//! first, then [`decompose`].

use nalgebra::DMatrix;

use crate::Data;
use crate::error::DynamicsError;
use crate::model::Model;

/// Factorises `data.mass_matrix` in place of the factor buffers.
pub fn decompose(model: &Model, data: &mut Data) -> Result<(), DynamicsError> {
    let nv = model.nv;
    // U = Lᵀ row-major: u[i * nv + k] = U(i, k). A = U D Uᵀ, so for i ≤ j
    // A(i, j) = U(i, j) D(j) + Σ_{k in subtree(j), k > j} U(i, k) D(k) U(j, k): the sums run
    // over contiguous ranges (depth-first numbering), as in Pinocchio's cholesky::decompose.
    let u = &mut data.chol_l;
    u.copy_from_slice(data.mass_matrix.as_slice()); // A symmetric: column- = row-major
    let d = data.chol_d.as_mut_slice();
    let tmp = &mut data.chol_tmp;
    for j in (0..nv).rev() {
        let end = j + model.nv_subtree[j];
        // Slices over the contiguous subtree j+1..end, so the inner loops carry no bounds checks.
        let tmp_seg = &mut tmp[j + 1..end];
        let row_j = &u[j * nv + j + 1..j * nv + end];
        let mut djj = u[j * nv + j];
        for ((t, &r), &dk) in tmp_seg.iter_mut().zip(row_j).zip(&d[j + 1..end]) {
            *t = r * dk;
            djj -= r * *t;
        }
        if !(djj > 0.0 && djj.is_finite()) {
            data.chol_ready = false;
            return Err(DynamicsError::NonFinite {
                what: "mass matrix pivot (not positive definite)",
                index: j,
            });
        }
        d[j] = djj;
        let mut i = model.dof_parent[j];
        while let Some(ii) = i {
            let row_i = &u[ii * nv + j + 1..ii * nv + end];
            let dot: f64 = row_i.iter().zip(tmp_seg.iter()).map(|(a, b)| a * b).sum();
            u[ii * nv + j] = (u[ii * nv + j] - dot) / djj;
            i = model.dof_parent[ii];
        }
    }
    for (sq, dk) in data.chol_sqrt_d.iter_mut().zip(d.iter()) {
        *sq = dk.sqrt();
    }
    data.chol_ready = true;
    Ok(())
}

fn ready(model: &Model, data: &Data, x: &[f64]) -> Result<(), DynamicsError> {
    if !data.chol_ready {
        return Err(DynamicsError::NonFinite {
            what: "cholesky factor (call decompose first)",
            index: 0,
        });
    }
    if x.len() != model.nv {
        return Err(DynamicsError::DimensionMismatch {
            what: "x",
            expected: model.nv,
            got: x.len(),
        });
    }
    Ok(())
}

/// x ← L⁻¹ x.
fn l_inv(model: &Model, l: &[f64], x: &mut [f64]) {
    for k in 0..model.nv {
        let mut s = x[k];
        let mut i = model.dof_parent[k];
        while let Some(ii) = i {
            s -= l[ii * model.nv + k] * x[ii];
            i = model.dof_parent[ii];
        }
        x[k] = s;
    }
}

/// x ← L⁻ᵀ x.
fn lt_inv(model: &Model, l: &[f64], x: &mut [f64]) {
    for k in (0..model.nv).rev() {
        let xk = x[k];
        let mut i = model.dof_parent[k];
        while let Some(ii) = i {
            x[ii] -= l[ii * model.nv + k] * xk;
            i = model.dof_parent[ii];
        }
    }
}

/// x ← L x.
fn l_mul(model: &Model, l: &[f64], x: &mut [f64]) {
    for k in (0..model.nv).rev() {
        let mut s = x[k];
        let mut i = model.dof_parent[k];
        while let Some(ii) = i {
            s += l[ii * model.nv + k] * x[ii];
            i = model.dof_parent[ii];
        }
        x[k] = s;
    }
}

/// x ← Lᵀ x.
fn lt_mul(model: &Model, l: &[f64], x: &mut [f64]) {
    for k in 0..model.nv {
        let xk = x[k];
        let mut i = model.dof_parent[k];
        while let Some(ii) = i {
            x[ii] += l[ii * model.nv + k] * xk;
            i = model.dof_parent[ii];
        }
    }
}

/// x ← A⁻¹ x.
pub fn solve(model: &Model, data: &Data, x: &mut [f64]) -> Result<(), DynamicsError> {
    ready(model, data, x)?;
    lt_inv(model, &data.chol_l, x);
    for (xi, d) in x.iter_mut().zip(data.chol_d.iter()) {
        *xi /= d;
    }
    l_inv(model, &data.chol_l, x);
    Ok(())
}

/// x ← B x, with B = L⁻¹ D^{-1/2} (A⁻¹ = B Bᵀ).
pub fn mul_b(model: &Model, data: &Data, x: &mut [f64]) -> Result<(), DynamicsError> {
    ready(model, data, x)?;
    for (xi, d) in x.iter_mut().zip(data.chol_sqrt_d.iter()) {
        *xi /= d;
    }
    l_inv(model, &data.chol_l, x);
    Ok(())
}

/// x ← Bᵀ x.
pub fn mul_bt(model: &Model, data: &Data, x: &mut [f64]) -> Result<(), DynamicsError> {
    ready(model, data, x)?;
    lt_inv(model, &data.chol_l, x);
    for (xi, d) in x.iter_mut().zip(data.chol_sqrt_d.iter()) {
        *xi /= d;
    }
    Ok(())
}

/// x ← B⁻ᵀ x = Lᵀ D^{1/2} x (used by Eq. 6 and 8).
pub fn mul_b_inv_t(model: &Model, data: &Data, x: &mut [f64]) -> Result<(), DynamicsError> {
    ready(model, data, x)?;
    for (xi, d) in x.iter_mut().zip(data.chol_sqrt_d.iter()) {
        *xi *= d;
    }
    lt_mul(model, &data.chol_l, x);
    Ok(())
}

/// x ← B⁻¹ x = D^{1/2} L x.
pub fn mul_b_inv(model: &Model, data: &Data, x: &mut [f64]) -> Result<(), DynamicsError> {
    ready(model, data, x)?;
    l_mul(model, &data.chol_l, x);
    for (xi, d) in x.iter_mut().zip(data.chol_sqrt_d.iter()) {
        *xi *= d;
    }
    Ok(())
}

/// Writes the dense factor B (nv × nv, lower triangular) into `out`.
pub fn compute_b(model: &Model, data: &Data, out: &mut DMatrix<f64>) -> Result<(), DynamicsError> {
    let nv = model.nv;
    if out.shape() != (nv, nv) {
        return Err(DynamicsError::ShapeMismatch {
            what: "B",
            expected: (nv, nv),
            got: out.shape(),
        });
    }
    if !data.chol_ready {
        return Err(DynamicsError::NonFinite {
            what: "cholesky factor (call decompose first)",
            index: 0,
        });
    }
    out.fill(0.0);
    for c in 0..nv {
        // Column c of B = L⁻¹ e_c / sqrt(d_c); non-zero only at c and its descendants.
        out[(c, c)] = 1.0 / data.chol_sqrt_d[c];
        for k in c + 1..nv {
            let mut s = 0.0;
            let mut i = model.dof_parent[k];
            while let Some(ii) = i {
                if ii < c {
                    break;
                }
                s -= data.chol_l[ii * model.nv + k] * out[(ii, c)];
                i = model.dof_parent[ii];
            }
            out[(k, c)] = s;
        }
    }
    Ok(())
}
