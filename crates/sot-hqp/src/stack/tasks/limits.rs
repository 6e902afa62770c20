//! Joint position, velocity and torque limits as inequality rows.

use sot_dynamics::Model;

use crate::stack::StackError;
use crate::stack::task::{RowSpace, Task, TaskContext, TaskRows, impl_any};

#[derive(Debug, Clone, Copy)]
struct Limited {
    iq: usize,
    iv: usize,
    lower: f64,
    upper: f64,
    vmax: f64,
}

/// Joint position and velocity limits as bounds on q̈ with a time constant `h` (several control
/// periods): `q + 2h q̇ + h² q̈ ∈ [q_min, q_max]` — at a saturated bound the distance to the limit
/// obeys the critically damped `ë + (2/h) ė + e/h² = 0`, so the joint reaches its limit without
/// overshoot (the constant-acceleration prediction `q + h q̇ + h²/2 q̈` is under-damped, ζ = 0.71,
/// and overshoots) — and `q̇ + h q̈ ∈ [−v_max, v_max]`, one row per bounded joint (the
/// intersection; where it is empty, the position bound alone).
#[derive(Debug, Clone)]
pub struct JointLimitsTask {
    horizon: f64,
    position: bool,
    velocity: bool,
    joints: Vec<Limited>,
}

impl JointLimitsTask {
    /// Limits with the time constant `h > 0` (seconds, e.g. 10 control periods); `position`,
    /// `velocity` select which apply.
    pub fn new(horizon: f64, position: bool, velocity: bool) -> Result<Self, StackError> {
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!("joint-limit horizon {horizon} (must be > 0)"),
            });
        }
        Ok(Self {
            horizon,
            position,
            velocity,
            joints: Vec::new(),
        })
    }
}

impl Task for JointLimitsTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        self.joints.clear();
        for j in 1..model.njoints() {
            let Some((lower, upper)) = model.position_limits(j) else {
                continue;
            };
            let (iq, iv) = (model.idx_q(j), model.idx_v(j));
            let l = Limited {
                iq,
                iv,
                lower,
                upper,
                vmax: model.velocity_limit()[iv],
            };
            let has_pos = self.position && (l.lower.is_finite() || l.upper.is_finite());
            let has_vel = self.velocity && l.vmax.is_finite();
            if has_pos || has_vel {
                self.joints.push(l);
            }
        }
        Ok(())
    }
    fn max_rows(&self) -> usize {
        self.joints.len()
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        let h = self.horizon;
        for l in &self.joints {
            let (q, v) = (ctx.q[l.iq], ctx.v[l.iv]);
            let (mut lo, mut up) = (f64::NEG_INFINITY, f64::INFINITY);
            if self.position {
                lo = (l.lower - q - 2.0 * h * v) / (h * h);
                up = (l.upper - q - 2.0 * h * v) / (h * h);
            }
            let (plo, pup) = (lo, up);
            if self.velocity && l.vmax.is_finite() {
                lo = lo.max((-l.vmax - v) / h);
                up = up.min((l.vmax - v) / h);
            }
            if lo > up {
                (lo, up) = (plo, pup);
            }
            rows.push_unit(l.iv, lo, up)?;
        }
        Ok(())
    }
    impl_any!();
}

/// Actuator torque limits `−τ_max ≤ τ ≤ τ_max` from the model's effort limits (rows over τ).
#[derive(Debug, Clone, Default)]
pub struct TorqueLimitsTask {
    scale: f64,
    limits: Vec<(usize, f64)>,
}

impl TorqueLimitsTask {
    /// Limits `scale · effort_limit` (`0 < scale`, e.g. 1.0).
    pub fn new(scale: f64) -> Result<Self, StackError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!("torque-limit scale {scale} (must be > 0)"),
            });
        }
        Ok(Self {
            scale,
            limits: Vec::new(),
        })
    }
}

impl Task for TorqueLimitsTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        let off = model.nv - model.n_actuated();
        self.limits = (off..model.nv)
            .map(|iv| (iv - off, model.effort_limit()[iv] * self.scale))
            .filter(|(_, l)| l.is_finite())
            .collect();
        Ok(())
    }
    fn max_rows(&self) -> usize {
        self.limits.len()
    }
    fn space(&self) -> RowSpace {
        RowSpace::Torque
    }
    fn update(&mut self, _ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        for &(a, l) in &self.limits {
            rows.push_unit(a, -l, l)?;
        }
        Ok(())
    }
    impl_any!();
}
