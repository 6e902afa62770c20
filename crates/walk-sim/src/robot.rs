//! The robot side of a step: sot-dynamics terms, sparse point Jacobians, and the
//! tree-sparse factorisation M̃ = Lᵀ L of the damped mass matrix (Featherstone's LTL, no
//! fill-in on a kinematic tree; M̃⁻¹ = L⁻¹ L⁻ᵀ is the B Bᵀ of Sec. 2.4).
//!
//! Every call into sot-dynamics goes through this module.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use sot_dynamics::{Data, Model, algorithm};

/// Converts a sot-dynamics placement to an isometry.
pub(crate) fn se3_to_iso(m: &sot_dynamics::spatial::Se3) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(m.translation),
        // Closed-form (Shepperd) conversion: the rotation is orthonormal to rounding.
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            m.rotation,
        )),
    )
}

/// Model, data, the parent array of the degrees of freedom and the LTL factor.
pub(crate) struct Robot {
    pub model: Model,
    pub data: Data,
    /// `dof_parent[k]`: the previous degree of freedom on the path to the root (`usize::MAX`: none).
    dof_parent: Vec<usize>,
    /// Lower-triangular tree-sparse factor, M̃ = Lᵀ L.
    pub l: DMatrix<f64>,
    /// Supporting degrees of freedom of every joint, root first.
    pub dofs_of_joint: Vec<Vec<usize>>,
}

impl Robot {
    pub fn new(model: Model) -> Self {
        let data = Data::new(&model);
        let nv = model.nv;
        let mut dof_parent = vec![usize::MAX; nv];
        let mut last_dof = vec![usize::MAX; model.njoints()];
        let mut dofs_of_joint = vec![Vec::new(); model.njoints()];
        for j in 1..model.njoints() {
            let parent = model.parent(j);
            let mut prev = last_dof[parent];
            let (iv, nvj) = match model.joint_kind(j) {
                Some(kind) => (model.idx_v(j), kind.nv()),
                None => (0, 0),
            };
            for k in iv..iv + nvj {
                dof_parent[k] = prev;
                prev = k;
            }
            last_dof[j] = prev;
            let mut dofs = dofs_of_joint[parent].clone();
            dofs.extend(iv..iv + nvj);
            dofs_of_joint[j] = dofs;
        }
        Self {
            model,
            data,
            dof_parent,
            l: DMatrix::zeros(nv, nv),
            dofs_of_joint,
        }
    }

    /// Kinematics, world joint Jacobians, mass matrix (with armature) and nonlinear effects.
    pub fn compute_terms(
        &mut self,
        q: &[f64],
        v: &[f64],
    ) -> Result<(), sot_dynamics::DynamicsError> {
        algorithm::compute_all_terms(&self.model, &mut self.data, q, v)
    }

    /// World placement of a joint's body frame.
    pub fn joint_placement(&self, joint: usize) -> Isometry3<f64> {
        se3_to_iso(&self.data.o_m_i[joint])
    }

    /// World rotation and translation of a joint frame.
    pub fn joint_rt(&self, joint: usize) -> (Matrix3<f64>, Vector3<f64>) {
        let m = &self.data.o_m_i[joint];
        (m.rotation, m.translation)
    }

    /// Factorises M as Lᵀ L.
    pub fn factorize_undamped(&mut self) -> bool {
        self.l.copy_from(&self.data.mass_matrix);
        self.factorize_in_place()
    }

    /// Factorises M̃ = M + diag(extra) as Lᵀ L in place of `self.l`. Returns false if M̃ is not
    /// positive definite.
    pub fn factorize(&mut self, extra_diagonal: &[f64]) -> bool {
        self.l.copy_from(&self.data.mass_matrix);
        for (k, e) in extra_diagonal.iter().enumerate() {
            self.l[(k, k)] += e;
        }
        self.factorize_in_place()
    }

    fn factorize_in_place(&mut self) -> bool {
        let nv = self.model.nv;
        let h = &mut self.l;
        let par = &self.dof_parent;
        for k in (0..nv).rev() {
            let d = h[(k, k)];
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let a = d.sqrt();
            h[(k, k)] = a;
            let mut i = par[k];
            while i != usize::MAX {
                h[(k, i)] /= a;
                i = par[i];
            }
            let mut i = par[k];
            while i != usize::MAX {
                let hki = h[(k, i)];
                let mut j = i;
                while j != usize::MAX {
                    h[(i, j)] -= hki * h[(k, j)];
                    j = par[j];
                }
                i = par[i];
            }
        }
        // Clear the strict upper triangle so L is exactly the factor.
        for c in 1..nv {
            for r in 0..c {
                h[(r, c)] = 0.0;
            }
        }
        true
    }

    /// x ← L⁻ᵀ x (solve Lᵀ y = x).
    pub fn solve_lt(&self, x: &mut [f64]) {
        let l = &self.l;
        for k in (0..x.len()).rev() {
            let yk = x[k] / l[(k, k)];
            x[k] = yk;
            if yk != 0.0 {
                let mut i = self.dof_parent[k];
                while i != usize::MAX {
                    x[i] -= l[(k, i)] * yk;
                    i = self.dof_parent[i];
                }
            }
        }
    }

    /// x ← L⁻ᵀ x for an x supported on `dofs` (a root-first chain of supporting dofs, as in
    /// `dofs_of_joint`): only those entries are read and written.
    pub fn solve_lt_on(&self, dofs: &[usize], x: &mut [f64]) {
        let l = &self.l;
        for &k in dofs.iter().rev() {
            let yk = x[k] / l[(k, k)];
            x[k] = yk;
            if yk != 0.0 {
                let mut i = self.dof_parent[k];
                while i != usize::MAX {
                    x[i] -= l[(k, i)] * yk;
                    i = self.dof_parent[i];
                }
            }
        }
    }

    /// x ← L⁻¹ x (solve L y = x).
    pub fn solve_l(&self, x: &mut [f64]) {
        let l = &self.l;
        for k in 0..x.len() {
            let mut s = x[k];
            let mut i = self.dof_parent[k];
            while i != usize::MAX {
                s -= l[(k, i)] * x[i];
                i = self.dof_parent[i];
            }
            x[k] = s / l[(k, k)];
        }
    }

    /// x ← M̃⁻¹ x.
    pub fn solve(&self, x: &mut [f64]) {
        self.solve_lt(x);
        self.solve_l(x);
    }

    /// q_out = q ⊕ v·dt on the configuration manifold.
    pub fn integrate(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        dt: f64,
        scratch: &mut DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        scratch.copy_from(v);
        *scratch *= dt;
        // Sizes are checked by the simulator; the call cannot fail on finite input.
        let _ = sot_dynamics::configuration::integrate(
            &self.model,
            q.as_slice(),
            scratch.as_slice(),
            out.as_mut_slice(),
        );
    }
}
