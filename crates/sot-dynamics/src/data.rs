//! [`Data`]: every buffer the algorithms need, sized once from a [`Model`].

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6, Vector3};

use crate::model::Model;
use crate::spatial::{Force, Inertia, Motion, Se3};

/// Articulated-body inertia as three 3×3 blocks `[[A, B], [Bᵀ, C]]` (linear first).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArticulatedInertia {
    /// Linear-linear block.
    pub a: Matrix3<f64>,
    /// Linear-angular block.
    pub b: Matrix3<f64>,
    /// Angular-angular block.
    pub c: Matrix3<f64>,
}

impl ArticulatedInertia {
    /// From a rigid-body inertia.
    pub fn from_inertia(y: &Inertia) -> Self {
        let hx = crate::spatial::skew(&y.first_moment);
        Self {
            a: Matrix3::identity() * y.mass,
            b: -hx,
            c: y.rotational,
        }
    }

    /// `I m` as a force.
    #[inline]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force {
            linear: self.a * m.linear + self.b * m.angular,
            angular: self.b.transpose() * m.linear + self.c * m.angular,
        }
    }

    /// As a dense 6×6 matrix.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.a);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&self.b);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&self.b.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.c);
        m
    }

    /// Expresses this inertia (given in frame `b`) in frame `a` through `a_M_b`: `X* I X⁻¹`.
    #[inline]
    pub fn transformed(&self, m: &Se3) -> Self {
        let r = &m.rotation;
        let rt = r.transpose();
        let a = r * self.a * rt;
        let b = r * self.b * rt;
        let c = r * self.c * rt;
        let p = crate::spatial::skew(&m.translation);
        let ap = a * p;
        let b2 = b - ap;
        // C'' = C − P A P − Bᵀ P + P B, written with the already formed products.
        let c2 = c - p * ap - b.transpose() * p + p * b;
        Self { a, b: b2, c: c2 }
    }
}

impl std::ops::AddAssign for ArticulatedInertia {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        self.a += o.a;
        self.b += o.b;
        self.c += o.c;
    }
}

/// Work buffers and results of the algorithms for one [`Model`]. Create it once; the
/// algorithms then allocate nothing.
#[derive(Clone, Debug)]
pub struct Data {
    /// Placement of each joint in its parent joint's frame.
    pub li_m_i: Vec<Se3>,
    /// Placement of each joint in the world.
    pub o_m_i: Vec<Se3>,
    /// Spatial velocity of each joint, in its own frame.
    pub v: Vec<Motion>,
    /// Spatial acceleration of each joint, in its own frame (without gravity).
    pub a: Vec<Motion>,
    /// Spatial acceleration of each joint, in its own frame, with gravity (RNEA).
    pub a_gf: Vec<Motion>,
    /// Spatial force transmitted by each joint, in its own frame (RNEA).
    pub f: Vec<Force>,
    /// Placement of each operational frame in the world.
    pub o_m_f: Vec<Se3>,
    /// Composite rigid-body inertia of each subtree, in the world frame (complete after `crba`
    /// or `compute_all_terms`; `com_jacobian` refreshes only masses and first moments).
    pub o_ycrb: Vec<Inertia>,
    /// World-frame motion subspaces of all joints (6 × nv): column k is the spatial velocity,
    /// at the world origin, that a unit velocity of dof k gives its body.
    pub j: DMatrix<f64>,
    /// The columns of `j` as spatial motions.
    pub o_s: Vec<Motion>,
    /// Joint-space inertia matrix A (symmetric, armature on the diagonal).
    pub mass_matrix: DMatrix<f64>,
    /// Nonlinear effects b (Coriolis, centrifugal, gravity).
    pub nle: DVector<f64>,
    /// Joint torques (RNEA output).
    pub tau: DVector<f64>,
    /// Joint accelerations (ABA output).
    pub ddq: DVector<f64>,
    /// Centre of mass in the world.
    pub com: Vector3<f64>,
    /// Centre-of-mass velocity.
    pub vcom: Vector3<f64>,
    /// Centre-of-mass acceleration (its drift when computed with a = 0).
    pub acom: Vector3<f64>,
    /// Centre-of-mass Jacobian (3 × nv).
    pub jcom: Matrix3xX<f64>,
    /// Total mass.
    pub mass: f64,
    // Articulated-body algorithm.
    pub(crate) ia: Vec<ArticulatedInertia>,
    pub(crate) pa: Vec<Force>,
    pub(crate) c: Vec<Motion>,
    pub(crate) u_dof: Vec<Force>,
    pub(crate) d_inv: Vec<f64>,
    pub(crate) u_tau: Vec<f64>,
    pub(crate) ff_u: Matrix6<f64>,
    pub(crate) ff_dinv: Matrix6<f64>,
    pub(crate) ff_tau: nalgebra::Vector6<f64>,
    pub(crate) v_j: Vec<Motion>,
    // Tree-sparse factor A = Lᵀ D L: `chol_l` holds U = Lᵀ row-major (U(i, k) at i·nv + k,
    // non-zero only for i an ancestor of k), i.e. L column-major.
    pub(crate) chol_l: Vec<f64>,
    pub(crate) chol_d: DVector<f64>,
    pub(crate) chol_tmp: Vec<f64>,
    pub(crate) chol_sqrt_d: DVector<f64>,
    pub(crate) chol_ready: bool,
}

impl Data {
    /// Allocates every buffer for `model`.
    pub fn new(model: &Model) -> Self {
        let nj = model.njoints();
        let nv = model.nv;
        let nf = model.frames().len();
        Self {
            li_m_i: vec![Se3::identity(); nj],
            o_m_i: vec![Se3::identity(); nj],
            v: vec![Motion::zero(); nj],
            a: vec![Motion::zero(); nj],
            a_gf: vec![Motion::zero(); nj],
            f: vec![Force::zero(); nj],
            o_m_f: vec![Se3::identity(); nf],
            o_ycrb: vec![Inertia::zero(); nj],
            j: DMatrix::zeros(6, nv),
            o_s: vec![Motion::zero(); nv],
            mass_matrix: DMatrix::zeros(nv, nv),
            nle: DVector::zeros(nv),
            tau: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            com: Vector3::zeros(),
            vcom: Vector3::zeros(),
            acom: Vector3::zeros(),
            jcom: Matrix3xX::zeros(nv),
            mass: model.total_mass(),
            ia: vec![ArticulatedInertia::default(); nj],
            pa: vec![Force::zero(); nj],
            c: vec![Motion::zero(); nj],
            u_dof: vec![Force::zero(); nv],
            d_inv: vec![0.0; nv],
            u_tau: vec![0.0; nv],
            ff_u: Matrix6::zeros(),
            ff_dinv: Matrix6::zeros(),
            ff_tau: nalgebra::Vector6::zeros(),
            v_j: vec![Motion::zero(); nj],
            chol_l: vec![0.0; nv * nv],
            chol_d: DVector::zeros(nv),
            chol_tmp: vec![0.0; nv],
            chol_sqrt_d: DVector::zeros(nv),
            chol_ready: false,
        }
    }
}
