//! Operations on the configuration manifold (Pinocchio's `integrate`, `difference`,
//! `neutral`, `randomConfiguration`).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::Rng;

use crate::error::{DynamicsError, check_vector};
use crate::model::{JointKind, Model};
use crate::spatial::{Motion, Se3, exp6, log6};

/// The neutral configuration: free-flyer at the origin with identity orientation, revolute and
/// prismatic joints at 0, unbounded joints at angle 0 (cos, sin) = (1, 0).
pub fn neutral(model: &Model) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    for j in 1..model.njoints() {
        let iq = model.idx_q[j];
        match model.kinds[j].expect("moving joint") {
            JointKind::FreeFlyer => q[iq + 6] = 1.0,
            JointKind::RevoluteUnbounded { .. } => q[iq] = 1.0,
            _ => {}
        }
    }
    q
}

fn ff_placement(q: &[f64]) -> Se3 {
    let uq = UnitQuaternion::from_quaternion(Quaternion::new(q[6], q[3], q[4], q[5]));
    Se3::new(
        *uq.to_rotation_matrix().matrix(),
        Vector3::new(q[0], q[1], q[2]),
    )
}

fn write_ff(m: &Se3, out: &mut [f64]) {
    let uq = m.quaternion();
    out[0] = m.translation.x;
    out[1] = m.translation.y;
    out[2] = m.translation.z;
    out[3] = uq.i;
    out[4] = uq.j;
    out[5] = uq.k;
    out[6] = uq.w;
}

/// `out = q ⊕ v`: the configuration reached from `q` after moving with constant velocity `v`
/// for unit time (the free-flyer through the SE(3) exponential in the base frame).
pub fn integrate(
    model: &Model,
    q: &[f64],
    v: &[f64],
    out: &mut [f64],
) -> Result<(), DynamicsError> {
    check_vector("q", q, model.nq)?;
    check_vector("v", v, model.nv)?;
    if out.len() != model.nq {
        return Err(DynamicsError::DimensionMismatch {
            what: "out",
            expected: model.nq,
            got: out.len(),
        });
    }
    for j in 1..model.njoints() {
        let (iq, iv) = (model.idx_q[j], model.idx_v[j]);
        match model.kinds[j].expect("moving joint") {
            JointKind::FreeFlyer => {
                let m0 = ff_placement(&q[iq..iq + 7]);
                let dv = Motion::new(
                    Vector3::new(v[iv], v[iv + 1], v[iv + 2]),
                    Vector3::new(v[iv + 3], v[iv + 4], v[iv + 5]),
                );
                let m1 = m0.mul(&exp6(&dv));
                write_ff(&m1, &mut out[iq..iq + 7]);
                // Keep the quaternion in the hemisphere of the input (w sign continuity).
                let dot: f64 = (3..7).map(|k| out[iq + k] * q[iq + k]).sum();
                if dot < 0.0 {
                    for k in 3..7 {
                        out[iq + k] = -out[iq + k];
                    }
                }
            }
            JointKind::RevoluteUnbounded { .. } => {
                let (c0, s0) = (q[iq], q[iq + 1]);
                let (s, c) = v[iv].sin_cos();
                let (c1, s1) = (c0 * c - s0 * s, s0 * c + c0 * s);
                let n = (c1 * c1 + s1 * s1).sqrt();
                out[iq] = c1 / n;
                out[iq + 1] = s1 / n;
            }
            _ => out[iq] = q[iq] + v[iv],
        }
    }
    Ok(())
}

/// `out = q1 ⊖ q0`: the velocity that [`integrate`]s `q0` into `q1` in unit time.
pub fn difference(
    model: &Model,
    q0: &[f64],
    q1: &[f64],
    out: &mut [f64],
) -> Result<(), DynamicsError> {
    check_vector("q0", q0, model.nq)?;
    check_vector("q1", q1, model.nq)?;
    if out.len() != model.nv {
        return Err(DynamicsError::DimensionMismatch {
            what: "out",
            expected: model.nv,
            got: out.len(),
        });
    }
    for j in 1..model.njoints() {
        let (iq, iv) = (model.idx_q[j], model.idx_v[j]);
        match model.kinds[j].expect("moving joint") {
            JointKind::FreeFlyer => {
                let m0 = ff_placement(&q0[iq..iq + 7]);
                let m1 = ff_placement(&q1[iq..iq + 7]);
                let d = log6(&m0.inv_mul(&m1));
                for k in 0..3 {
                    out[iv + k] = d.linear[k];
                    out[iv + 3 + k] = d.angular[k];
                }
            }
            JointKind::RevoluteUnbounded { .. } => {
                let (c0, s0, c1, s1) = (q0[iq], q0[iq + 1], q1[iq], q1[iq + 1]);
                out[iv] = (c0 * s1 - s0 * c1).atan2(c0 * c1 + s0 * s1);
            }
            _ => out[iv] = q1[iq] - q0[iq],
        }
    }
    Ok(())
}

/// Bounds used where the model has none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomBounds {
    /// Lower corner of the free-flyer translation box.
    pub translation_lower: [f64; 3],
    /// Upper corner of the free-flyer translation box.
    pub translation_upper: [f64; 3],
    /// Angle range of unbounded (continuous) joints.
    pub unbounded_angle: (f64, f64),
    /// Range used for a revolute or prismatic joint without finite limits.
    pub unlimited_joint: (f64, f64),
}

impl Default for RandomBounds {
    fn default() -> Self {
        Self {
            translation_lower: [-1.0; 3],
            translation_upper: [1.0; 3],
            unbounded_angle: (-std::f64::consts::PI, std::f64::consts::PI),
            unlimited_joint: (-std::f64::consts::PI, std::f64::consts::PI),
        }
    }
}

/// A random configuration: uniform within the joint limits (or `bounds` where the model has
/// none), a uniformly random base orientation.
pub fn random_configuration<R: Rng + ?Sized>(
    model: &Model,
    rng: &mut R,
    bounds: &RandomBounds,
) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    let uniform = |rng: &mut R, lo: f64, hi: f64| {
        if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        }
    };
    for j in 1..model.njoints() {
        let iq = model.idx_q[j];
        match model.kinds[j].expect("moving joint") {
            JointKind::FreeFlyer => {
                for k in 0..3 {
                    q[iq + k] = uniform(
                        rng,
                        bounds.translation_lower[k],
                        bounds.translation_upper[k],
                    );
                }
                // Shoemake's uniform random unit quaternion.
                let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
                let tau = std::f64::consts::TAU;
                let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                q[iq + 3] = a * (tau * u2).sin();
                q[iq + 4] = a * (tau * u2).cos();
                q[iq + 5] = b * (tau * u3).sin();
                q[iq + 6] = b * (tau * u3).cos();
            }
            JointKind::RevoluteUnbounded { .. } => {
                let t = uniform(rng, bounds.unbounded_angle.0, bounds.unbounded_angle.1);
                q[iq] = t.cos();
                q[iq + 1] = t.sin();
            }
            _ => {
                let (lo, hi) = (model.lower_position[iq], model.upper_position[iq]);
                let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                    (lo, hi)
                } else {
                    bounds.unlimited_joint
                };
                q[iq] = uniform(rng, lo, hi);
            }
        }
    }
    q
}
