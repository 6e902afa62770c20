//! The tasks of Sec. 2.3 and 3.3 and Appendix A.

mod com;
mod frame;
mod interpolation;
mod limits;
mod posture;
mod vertical;

pub use com::ComTask;
pub use frame::{FrameReference, FrameTask, rotation_error};
pub use interpolation::{InterpolationTarget, InterpolationTask, interpolation_acceleration};
pub use limits::{JointLimitsTask, TorqueLimitsTask};
pub use posture::PostureTask;
pub use vertical::VerticalPointTask;

use super::StackError;

pub(crate) fn check_mask_gains(kp: f64, kd: f64) -> Result<(), StackError> {
    super::error::check_gain("kp", kp)?;
    super::error::check_gain("kd", kd)
}
