//! Spatial algebra: rigid transforms, spatial motions and forces, rigid-body inertias.
//!
//! Conventions follow Pinocchio: a 6D vector stacks the linear part first, then the angular
//! part; a transform `a_M_b` maps coordinates in frame `b` to coordinates in frame `a`. All
//! types are small and `Copy`.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3, Vector6};

/// Skew-symmetric matrix `[v]x` with `[v]x w = v × w`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `a b` for 3×3 matrices, written out (nalgebra's generic product is slower at this size).
#[inline(always)]
fn mat3_mul(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    let a = a.as_slice(); // column-major
    let b = b.as_slice();
    let mut out = [0.0; 9];
    for c in 0..3 {
        let (b0, b1, b2) = (b[3 * c], b[3 * c + 1], b[3 * c + 2]);
        for r in 0..3 {
            out[3 * c + r] = a[r] * b0 + a[3 + r] * b1 + a[6 + r] * b2;
        }
    }
    Matrix3::from_column_slice(&out)
}

/// `a v` for a 3×3 matrix, written out.
#[inline(always)]
fn mat3_vec(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let a = a.as_slice();
    Vector3::new(
        a[0] * v.x + a[3] * v.y + a[6] * v.z,
        a[1] * v.x + a[4] * v.y + a[7] * v.z,
        a[2] * v.x + a[5] * v.y + a[8] * v.z,
    )
}

/// A rigid transform (element of SE(3)): `x_a = rotation * x_b + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation matrix (orthonormal, det +1).
    pub rotation: Matrix3<f64>,
    /// Translation of the origin of `b` expressed in `a`.
    pub translation: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// Builds a transform from a rotation matrix and a translation.
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: Vector3<f64>) -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation,
        }
    }

    /// From a URDF-style origin: translation and roll-pitch-yaw (`R = Rz(y) Ry(p) Rx(r)`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self::new(*r.matrix(), Vector3::new(xyz[0], xyz[1], xyz[2]))
    }

    /// The rotation as a unit quaternion.
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation))
    }

    /// Composition `self * other`.
    #[inline]
    pub fn mul(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: mat3_mul(&self.rotation, &other.rotation),
            translation: mat3_vec(&self.rotation, &other.translation) + self.translation,
        }
    }

    /// `self⁻¹ * other`, without forming the inverse.
    #[inline]
    pub fn inv_mul(&self, other: &Se3) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt * other.rotation,
            translation: rt * (other.translation - self.translation),
        }
    }

    /// The inverse transform.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Maps a point from `b` to `a` coordinates.
    #[inline]
    pub fn act_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Maps a point from `a` to `b` coordinates.
    #[inline]
    pub fn act_inv_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * (p - self.translation)
    }

    /// Maps a spatial motion expressed in `b` to `a`.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let w = self.rotation * m.angular;
        Motion {
            linear: self.rotation * m.linear + self.translation.cross(&w),
            angular: w,
        }
    }

    /// Maps a spatial motion expressed in `a` to `b`.
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
            angular: rt * m.angular,
        }
    }

    /// Maps a spatial force expressed in `b` to `a`.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rotation * f.linear;
        Force {
            linear: lin,
            angular: self.rotation * f.angular + self.translation.cross(&lin),
        }
    }

    /// Maps a spatial force expressed in `a` to `b`.
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force {
            linear: rt * f.linear,
            angular: rt * (f.angular - self.translation.cross(&f.linear)),
        }
    }

    /// Maps an inertia expressed in `b` to `a`.
    #[inline]
    pub fn act_inertia(&self, y: &Inertia) -> Inertia {
        let r = &self.rotation;
        let p = &self.translation;
        let h = r * y.first_moment;
        let px = skew(p);
        let hx = skew(&h);
        Inertia {
            mass: y.mass,
            first_moment: h + p * y.mass,
            rotational: r * y.rotational * r.transpose() - hx * px - px * hx - px * px * y.mass,
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.iter().all(|x| x.is_finite())
            && self.translation.iter().all(|x| x.is_finite())
    }
}

/// A spatial velocity or acceleration (twist): linear part of the point at the frame origin,
/// then angular part.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Linear velocity (acceleration) of the point at the frame's origin.
    pub linear: Vector3<f64>,
    /// Angular velocity (acceleration).
    pub angular: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub fn zero() -> Self {
        Self::default()
    }

    /// Builds a motion from its linear and angular parts.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// The motion as a 6-vector (linear first).
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    /// Motion cross product `self × m` (the derivative of a motion carried by `self`).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Force cross product `self ×* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// The power `selfᵀ f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }

    /// `self * s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::AddAssign for Motion {
    #[inline]
    fn add_assign(&mut self, o: Motion) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Motion {
    type Output = Motion;
    #[inline]
    fn sub(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

/// A spatial force (wrench): force, then moment about the frame origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Linear force.
    pub linear: Vector3<f64>,
    /// Moment about the frame's origin.
    pub angular: Vector3<f64>,
}

impl Force {
    /// The zero force.
    pub fn zero() -> Self {
        Self::default()
    }

    /// Builds a wrench from its force and moment.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    #[inline]
    fn sub(self, o: Force) -> Force {
        Force {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

/// A rigid-body spatial inertia, stored about the frame origin as (mass `m`, first moment
/// `h = m c`, rotational inertia `I_o` about the origin). Sums of inertias in one frame are
/// entry-wise, which composite-inertia algorithms exploit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inertia {
    /// Mass.
    pub mass: f64,
    /// First moment of mass `m c` (c: centre of mass in this frame).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin.
    pub rotational: Matrix3<f64>,
}

impl Inertia {
    /// The zero inertia.
    pub fn zero() -> Self {
        Self::default()
    }

    /// From mass, centre of mass and rotational inertia about the centre of mass.
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_at_com: Matrix3<f64>) -> Self {
        let cx = skew(&com);
        Self {
            mass,
            first_moment: com * mass,
            rotational: inertia_at_com - cx * cx * mass,
        }
    }

    /// Centre of mass in this frame (the origin for a massless body).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// The spatial momentum `I v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            linear: v.linear * self.mass - self.first_moment.cross(&v.angular),
            angular: self.first_moment.cross(&v.linear) + self.rotational * v.angular,
        }
    }
}

impl std::ops::Add for Inertia {
    type Output = Inertia;
    #[inline]
    fn add(self, o: Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

impl std::ops::AddAssign for Inertia {
    #[inline]
    fn add_assign(&mut self, o: Inertia) {
        self.mass += o.mass;
        self.first_moment += o.first_moment;
        self.rotational += o.rotational;
    }
}

/// The exponential map of SO(3): rotation by angle |w| about w.
pub fn exp3(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let (a, b) = if t < 1e-4 {
        (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
        )
    } else {
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    let wx = skew(w);
    Matrix3::identity() + wx * a + wx * wx * b
}

/// The logarithm of SO(3): the rotation vector of `r` (angle in [0, π]).
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    // s = sin θ · axis from the skew part; cos θ from the trace: accurate for small angles.
    let s = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let c = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let sn = s.norm();
    let theta = sn.atan2(c);
    if c > -0.99 {
        // Away from π: θ / sin θ, by its series for tiny angles.
        let k = if sn < 1e-8 {
            1.0 + theta * theta / 6.0
        } else {
            theta / sn
        };
        return s * k;
    }
    // Near π the skew part vanishes: take the axis from the symmetric part
    // (R + Rᵀ)/2 = c I + (1 − c) a aᵀ, its sign from s.
    let b = (r + r.transpose()) * 0.5;
    let k = (0..3)
        .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
        .unwrap_or(0);
    let mut a: Vector3<f64> = (b.column(k) - Vector3::ith(k, c)) / (1.0 - c);
    let n = a.norm();
    if n > 0.0 {
        a /= n;
    }
    if a.dot(&s) < 0.0 {
        a = -a;
    }
    a * theta
}

/// The exponential map of SE(3) for a twist (v, w), Pinocchio's `exp6`.
pub fn exp6(m: &Motion) -> Se3 {
    let w = &m.angular;
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let (b, c) = if t < 1e-4 {
        (
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
        )
    } else {
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let wx = skew(w);
    let v = Matrix3::identity() + wx * b + wx * wx * c;
    Se3::new(exp3(w), v * m.linear)
}

/// The logarithm of SE(3): the twist whose exponential is `m` (Pinocchio's `log6`).
pub fn log6(m: &Se3) -> Motion {
    let w = log3(&m.rotation);
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let wx = skew(&w);
    // V⁻¹ = I - ½[w]x + (1/t²)(1 - (t/2) cot(t/2)) [w]x²
    let d = if t < 1e-4 {
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        let half = 0.5 * t;
        (1.0 - half * half.cos() / half.sin()) / t2
    };
    let vinv = Matrix3::identity() - wx * 0.5 + wx * wx * d;
    Motion::new(vinv * m.translation, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_round_trip() {
        let m = Motion::new(Vector3::new(0.3, -0.2, 0.5), Vector3::new(0.4, 1.1, -0.7));
        let back = log6(&exp6(&m));
        assert!((back.linear - m.linear).norm() < 1e-12);
        assert!((back.angular - m.angular).norm() < 1e-12);
        let small = Motion::new(
            Vector3::new(1e-3, 0.0, 2e-3),
            Vector3::new(1e-6, -2e-6, 3e-7),
        );
        let back = log6(&exp6(&small));
        assert!((back.linear - small.linear).norm() < 1e-15);
        assert!((back.angular - small.angular).norm() < 1e-18);
        // Near π the axis comes from the symmetric part.
        for w in [
            Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-5),
            Vector3::new(1.8, -1.2, 2.0).normalize() * 3.1,
        ] {
            assert!((log3(&exp3(&w)) - w).norm() < 1e-9, "{w:?}");
        }
    }

    #[test]
    fn inertia_transform_matches_momentum_transform() {
        let y = Inertia::from_com(
            2.0,
            Vector3::new(0.1, -0.2, 0.3),
            Matrix3::new(0.3, 0.01, 0.0, 0.01, 0.2, 0.02, 0.0, 0.02, 0.1),
        );
        let x = Se3::from_xyz_rpy([0.3, 0.1, -0.4], [0.2, -0.5, 1.0]);
        let v = Motion::new(Vector3::new(0.1, 0.7, -0.3), Vector3::new(-0.5, 0.2, 0.9));
        // (X* I X⁻¹)(X v) = X* (I v)
        let lhs = x.act_inertia(&y).mul_motion(&x.act_motion(&v));
        let rhs = x.act_force(&y.mul_motion(&v));
        assert!((lhs.linear - rhs.linear).norm() < 1e-12);
        assert!((lhs.angular - rhs.angular).norm() < 1e-12);
    }

    #[test]
    fn motion_and_force_transforms_preserve_power() {
        let x = Se3::from_xyz_rpy([0.3, 0.1, -0.4], [0.2, -0.5, 1.0]);
        let v = Motion::new(Vector3::new(0.1, 0.7, -0.3), Vector3::new(-0.5, 0.2, 0.9));
        let f = Force::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, 0.3, -0.1));
        assert!((x.act_motion(&v).dot(&x.act_force(&f)) - v.dot(&f)).abs() < 1e-12);
        let back = x.act_inv_motion(&x.act_motion(&v));
        assert!((back.linear - v.linear).norm() < 1e-12);
        let back = x.act_inv_force(&x.act_force(&f));
        assert!((back.angular - f.angular).norm() < 1e-12);
    }
}
