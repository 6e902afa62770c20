//! Interpolation task of Appendix A: reach an end pose and velocity at a fixed end time.

use sot_dynamics::spatial::{Motion, Se3};
use sot_dynamics::{Model, ReferenceFrame, algorithm};

use super::frame::{FrameRows, rotation_error};
use crate::stack::task::{Task, TaskContext, TaskRows, impl_any};
use crate::stack::{StackError, error::check_finite};

/// Eq. (A.4): the initial acceleration of the linear-acceleration profile that reaches
/// `x_f, ẋ_f` from `x_0, ẋ_0` in time `T`, with `dx = x_f − x_0`:
/// `ẍ_0 = 6/T² dx − 2/T (ẋ_f + 2 ẋ_0)`.
pub fn interpolation_acceleration(dx: f64, v0: f64, vf: f64, remaining: f64) -> f64 {
    6.0 / (remaining * remaining) * dx - 2.0 / remaining * (vf + 2.0 * v0)
}

/// The end state of an interpolation: pose and velocity (LOCAL_WORLD_ALIGNED) at `end_time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterpolationTarget {
    /// End placement.
    pub pose: Se3,
    /// End velocity (world axes at the frame origin, linear first).
    pub velocity: Motion,
    /// End time, on the controller clock passed to `compute`.
    pub end_time: f64,
}

/// Appendix A: `J q̈ = ë* − J̇ q̇` on the axes of `mask` with `ë*` from (A.4) per axis (the
/// orientation through the SO(3) log `log(R_f R_0ᵀ)`), recomputed every cycle from the current
/// pose and velocity and the remaining time `T = end_time − t`. When `T < t_h` the previous `ë*`
/// is kept. The caller decides the phases and targets; without a target the task emits no row.
#[derive(Debug, Clone)]
pub struct InterpolationTask {
    frame: FrameRows,
    /// Controlled axes: linear x, y, z then angular x, y, z (world axes).
    pub mask: [bool; 6],
    threshold: f64,
    target: Option<InterpolationTarget>,
    previous: [f64; 6],
}

impl InterpolationTask {
    /// A task on the frame named `frame` with the time threshold `t_h > 0` (seconds).
    pub fn new(frame: &str, mask: [bool; 6], threshold: f64) -> Result<Self, StackError> {
        if !(threshold.is_finite() && threshold > 0.0) {
            return Err(StackError::InvalidParameter {
                what: format!("interpolation threshold t_h = {threshold} (must be > 0)"),
            });
        }
        Ok(Self {
            frame: FrameRows::new(frame),
            mask,
            threshold,
            target: None,
            previous: [0.0; 6],
        })
    }

    /// Sets the end pose, end velocity and end time.
    pub fn set_target(&mut self, target: InterpolationTarget) -> Result<(), StackError> {
        if !target.pose.is_finite() || !target.end_time.is_finite() {
            return Err(StackError::NonFinite {
                what: "interpolation target pose or end time".into(),
            });
        }
        check_finite(
            "interpolation target velocity",
            target.velocity.to_vector().as_slice(),
        )?;
        self.target = Some(target);
        Ok(())
    }

    /// Removes the target: the task emits no rows until the next [`InterpolationTask::set_target`].
    pub fn clear_target(&mut self) {
        self.target = None;
        self.previous = [0.0; 6];
    }

    /// The current target.
    pub fn target(&self) -> Option<&InterpolationTarget> {
        self.target.as_ref()
    }

    /// The reference acceleration ë* of the last update (linear then angular).
    pub fn reference_acceleration(&self) -> [f64; 6] {
        self.previous
    }
}

impl Task for InterpolationTask {
    fn prepare(&mut self, model: &Model) -> Result<(), StackError> {
        self.frame.prepare(model)
    }
    fn max_rows(&self) -> usize {
        6
    }
    fn update(&mut self, ctx: &TaskContext<'_>, rows: &mut TaskRows) -> Result<(), StackError> {
        let Some(target) = self.target else {
            return Ok(());
        };
        let (m, d) = (ctx.model, ctx.data);
        let lwa = ReferenceFrame::LocalWorldAligned;
        let remaining = target.end_time - ctx.t;
        if remaining >= self.threshold {
            let pose = d.o_m_f[self.frame.id];
            let vel = algorithm::frame_velocity(m, d, self.frame.id, lwa)?;
            let dp = target.pose.translation - pose.translation;
            let dr = rotation_error(&target.pose.rotation, &pose.rotation);
            for k in 0..3 {
                self.previous[k] = interpolation_acceleration(
                    dp[k],
                    vel.linear[k],
                    target.velocity.linear[k],
                    remaining,
                );
                self.previous[k + 3] = interpolation_acceleration(
                    dr[k],
                    vel.angular[k],
                    target.velocity.angular[k],
                    remaining,
                );
            }
        }
        self.frame.push(ctx, &self.mask, &self.previous, rows)
    }
    impl_any!();
}
