//! Point contacts (Eq. 3 and 4) with a contact normal, a linearised friction pyramid and a
//! maximum normal force that can be ramped.

use nalgebra::Vector3;
use sot_dynamics::Model;
use sot_dynamics::spatial::Se3;

use super::StackError;
use super::error::check_finite;
use super::task::frame_id;

/// A linear ramp of the maximum normal force from `from` at `t0` to `to` at `t0 + duration`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ramp {
    t0: f64,
    duration: f64,
    from: f64,
    to: f64,
}

/// Feedback that holds a contact point at an anchor, as TSID's contact gains: the point's
/// acceleration row (Eq. 3) becomes `J_c q̈ + J̇_c q̇ = −k_p (p − p_anchor) − k_d ṗ` instead of
/// `= 0`. Without it a point that is already moving (a sole rocking on stones) keeps its
/// velocity in the stack's model; with it the stack brings the point back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactFeedback {
    /// Where the point is held (world frame, m).
    pub anchor: Vector3<f64>,
    /// Stiffness (1/s², ≥ 0).
    pub kp: f64,
    /// Damping (1/s, ≥ 0).
    pub kd: f64,
}

impl ContactFeedback {
    /// Checks that the gains are finite and `≥ 0` and the anchor finite.
    pub fn validate(&self) -> Result<(), StackError> {
        check_finite("contact feedback anchor", self.anchor.as_slice())?;
        if !(self.kp.is_finite() && self.kp >= 0.0 && self.kd.is_finite() && self.kd >= 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!(
                    "contact feedback gains kp = {}, kd = {} (need finite, ≥ 0)",
                    self.kp, self.kd
                ),
            });
        }
        Ok(())
    }
}

/// A point contact: a point of a body that must not accelerate (`J_c q̈ + J̇_c q̇ = 0`, Eq. 3,
/// with the classical drift of the point), with a reaction force `f` (world axes, applied by the
/// environment on the robot) such that `f_min ≤ n·f ≤ f_max` (Eq. 4, with `f_min = 0` by default)
/// and, unless disabled, inside the friction pyramid of `faces` faces inscribed in the cone of
/// coefficient `μ`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointContact {
    frame_name: String,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    tangents: [Vector3<f64>; 2],
    mu: f64,
    faces: usize,
    friction: bool,
    max_normal_force: f64,
    min_normal_force: f64,
    ramp: Option<Ramp>,
    pub(crate) feedback: Option<ContactFeedback>,
    pub(crate) joint: usize,
    /// The frame's placement in its joint (resolved by `prepare`).
    frame_placement: Se3,
    pub(crate) placement: Se3,
}

impl PointContact {
    /// A contact at `point` (coordinates in the frame named `frame`) with the world contact
    /// normal `normal` (pointing out of the environment, normalised here). Friction is on by
    /// default with μ = 0.7 and 4 faces; the maximum normal force is unbounded.
    pub fn new(frame: &str, point: Vector3<f64>, normal: Vector3<f64>) -> Result<Self, StackError> {
        check_finite("contact point", point.as_slice())?;
        check_finite("contact normal", normal.as_slice())?;
        let norm = normal.norm();
        if norm < 1e-12 {
            return Err(StackError::InvalidParameter {
                what: "contact normal is zero".into(),
            });
        }
        let n = normal / norm;
        let [t1, t2] = tangents(&n);
        Ok(Self {
            frame_name: frame.to_string(),
            point,
            normal: n,
            tangents: [t1, t2],
            mu: 0.7,
            faces: 4,
            friction: true,
            max_normal_force: f64::INFINITY,
            min_normal_force: 0.0,
            ramp: None,
            feedback: None,
            joint: usize::MAX,
            frame_placement: Se3::identity(),
            placement: Se3::identity(),
        })
    }

    /// Sets (or, with `None`, clears) the point's [`ContactFeedback`], checked by
    /// [`ContactFeedback::validate`].
    pub fn set_feedback(&mut self, feedback: Option<ContactFeedback>) -> Result<(), StackError> {
        if let Some(f) = &feedback {
            f.validate()?;
        }
        self.feedback = feedback;
        Ok(())
    }

    /// The point's feedback, if any.
    pub fn feedback(&self) -> Option<&ContactFeedback> {
        self.feedback.as_ref()
    }

    /// Sets the friction coefficient `μ > 0` and the number of pyramid faces (3 ≤ faces).
    pub fn with_friction(mut self, mu: f64, faces: usize) -> Result<Self, StackError> {
        if !(mu.is_finite() && mu > 0.0) || faces < 3 {
            return Err(StackError::InvalidParameter {
                what: format!("friction μ = {mu}, faces = {faces} (need μ > 0, faces ≥ 3)"),
            });
        }
        self.mu = mu;
        self.faces = faces;
        self.friction = true;
        Ok(self)
    }

    /// Disables the friction pyramid (only `f_min ≤ n·f ≤ f_max` remains).
    pub fn without_friction(mut self) -> Self {
        self.friction = false;
        self
    }

    /// Sets a constant maximum normal force (`≥ 0`, `+∞` allowed).
    pub fn with_max_normal_force(mut self, f_max: f64) -> Result<Self, StackError> {
        check_max(f_max)?;
        self.max_normal_force = f_max;
        self.ramp = None;
        Ok(self)
    }

    /// Sets a minimum normal force `f_min ≥ 0` (finite; default 0): the contact must push at
    /// least this much, as TSID's `min_normal_force`. It keeps every point of a supporting
    /// foot loaded, so the foot's own centre of pressure stays off its edges and the sole
    /// stays pressed flat. While the maximum normal force is below it (a ramp in or out),
    /// the maximum is the bound on both sides.
    pub fn with_min_normal_force(mut self, f_min: f64) -> Result<Self, StackError> {
        if !(f_min.is_finite() && f_min >= 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!("minimum normal force {f_min} (need finite, ≥ 0)"),
            });
        }
        self.min_normal_force = f_min;
        Ok(self)
    }

    /// The minimum normal force at time `t`: `min(f_min, f_max(t))`.
    pub fn min_normal_force_at(&self, t: f64) -> f64 {
        self.min_normal_force.min(self.max_normal_force_at(t))
    }

    /// Ramps the maximum normal force linearly from its value at `t0` to `target` (finite,
    /// `≥ 0`) over `duration` seconds: from 0 when a contact appears, down to 0 before release.
    pub fn ramp_max_normal_force(
        &mut self,
        t0: f64,
        duration: f64,
        target: f64,
    ) -> Result<(), StackError> {
        if !(target.is_finite() && target >= 0.0 && t0.is_finite()) {
            return Err(StackError::InvalidParameter {
                what: format!("ramp target {target} at t0 {t0} (need finite, ≥ 0)"),
            });
        }
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!("ramp duration {duration} (need ≥ 0)"),
            });
        }
        let mut from = self.max_normal_force_at(t0);
        if !from.is_finite() {
            // From "unbounded": start the ramp at the target's scale.
            from = target;
        }
        self.ramp = Some(Ramp {
            t0,
            duration,
            from,
            to: target,
        });
        Ok(())
    }

    /// The maximum normal force at time `t`.
    pub fn max_normal_force_at(&self, t: f64) -> f64 {
        match self.ramp {
            None => self.max_normal_force,
            Some(r) => {
                if r.duration <= 0.0 || t >= r.t0 + r.duration {
                    r.to
                } else if t <= r.t0 {
                    r.from
                } else {
                    r.from + (r.to - r.from) * (t - r.t0) / r.duration
                }
            }
        }
    }

    /// Moves the contact to `point` (coordinates in its frame), e.g. when a parked contact
    /// is reused for another point of the same sole ([`crate::stack::StackOfTasks::park_contact`]).
    pub fn set_point(&mut self, point: Vector3<f64>) -> Result<(), StackError> {
        check_finite("contact point", point.as_slice())?;
        self.point = point;
        self.placement = self.frame_placement.mul(&Se3::from_translation(point));
        Ok(())
    }

    /// Sets a constant maximum normal force (`≥ 0`, `+∞` allowed) in place, ending any ramp.
    pub fn set_max_normal_force(&mut self, f_max: f64) -> Result<(), StackError> {
        check_max(f_max)?;
        self.max_normal_force = f_max;
        self.ramp = None;
        Ok(())
    }

    /// Sets the world contact normal (normalised here). Allocates nothing.
    pub fn set_normal(&mut self, normal: Vector3<f64>) -> Result<(), StackError> {
        check_finite("contact normal", normal.as_slice())?;
        let norm = normal.norm();
        if norm < 1e-12 {
            return Err(StackError::InvalidParameter {
                what: "contact normal is zero".into(),
            });
        }
        self.normal = normal / norm;
        self.tangents = tangents(&self.normal);
        Ok(())
    }

    /// The frame name.
    pub fn frame(&self) -> &str {
        &self.frame_name
    }
    /// The point in the frame.
    pub fn point(&self) -> Vector3<f64> {
        self.point
    }
    /// The unit world normal.
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }
    /// μ.
    pub fn mu(&self) -> f64 {
        self.mu
    }
    /// Number of friction-pyramid faces, 0 when friction is disabled.
    pub fn faces(&self) -> usize {
        if self.friction { self.faces } else { 0 }
    }

    /// Resolves the frame against `model`.
    pub(crate) fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        let f = &model.frames()[frame_id(model, &self.frame_name)?];
        self.joint = f.parent_joint;
        self.frame_placement = f.placement;
        self.placement = f.placement.mul(&Se3::from_translation(self.point));
        Ok(())
    }

    /// Pushes the rows of Eq. (4) and of the friction pyramid into `row_sink`: each call gets
    /// the 3 coefficients on `f` and the bounds. Face `i` has the outward normal
    /// `d_i = cos(2πi/k) t1 + sin(2πi/k) t2` and the row `(d_i − μ cos(π/k) n)·f ≤ 0`.
    pub(crate) fn force_rows(
        &self,
        t: f64,
        mut row_sink: impl FnMut([f64; 3], f64, f64) -> Result<(), StackError>,
    ) -> Result<(), StackError> {
        let n = self.normal;
        row_sink(
            [n.x, n.y, n.z],
            self.min_normal_force_at(t),
            self.max_normal_force_at(t),
        )?;
        let k = self.faces();
        if k > 0 {
            let mu = self.mu * (std::f64::consts::PI / k as f64).cos();
            for i in 0..k {
                let a = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
                let d = self.tangents[0] * a.cos() + self.tangents[1] * a.sin() - n * mu;
                row_sink([d.x, d.y, d.z], f64::NEG_INFINITY, 0.0)?;
            }
        }
        Ok(())
    }
}

/// Two unit tangents completing the unit normal `n` to a right-handed frame.
fn tangents(n: &Vector3<f64>) -> [Vector3<f64>; 2] {
    let e = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&e).normalize();
    [t1, n.cross(&t1)]
}

fn check_max(f_max: f64) -> Result<(), StackError> {
    if f_max.is_nan() || f_max < 0.0 {
        return Err(StackError::InvalidParameter {
            what: format!("maximum normal force {f_max} (need ≥ 0)"),
        });
    }
    Ok(())
}
