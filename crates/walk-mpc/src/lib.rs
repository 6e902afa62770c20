//! # walk-mpc
//!
//! The walking pattern generator of Ramos et al. 2014, Sec. 3.1: the linear MPC of
//! Herdt et al. 2010 ("Online walking motion generation with automatic footstep placement")
//! after Wieber 2006, on the cart-table (LIPM) model with a constant CoM height.
//!
//! * [`lipm`]: the model of Eq. (9)-(10) and the prediction matrices of Eq. (11)-(12).
//! * [`geometry`]: feet, support polygons as half-planes (Eq. 16), the double-support inner
//!   approximation, footstep reachability.
//! * [`qp`]: the dense QP ([`QpProblem`]) the MPC builds, and the narrow [`QpSolver`] trait.
//! * [`solver`]: the solvers: a dense dual active set (Goldfarb-Idnani, warm-started; the
//!   default), sot-hqp's hierarchical active set, clarabel (the reference).
//! * [`mpc`]: [`HerdtMpc`], the pattern generator (cost 13 with Eq. 14-15, touchdown-driven
//!   support switches, start and stop, control-rate interpolation).
//!
//! The integration crate talks to it through [`PatternGenerator`]: a velocity command and
//! touchdown events in, a [`WalkReference`] per control tick out.
//!
//! ```
//! use walk_mpc::{DefaultMpc, PatternGenerator, VelocityCommand, WalkConfig};
//!
//! // Standing at the origin, heading along x; the QP solver is the dual active set.
//! let mut pg = DefaultMpc::standing(WalkConfig::default(), 0.0, 0.0, 0.0)?;
//! pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0))?;
//! for _ in 0..3000 {
//!     pg.tick()?; // 1 kHz: the MPC itself runs every 0.1 s
//! }
//! let r = pg.reference();
//! assert!(r.com.pos[0] > 0.3); // walked forward
//! assert_eq!(r.n_steps, 2);    // the next two footsteps are planned
//! # Ok::<(), walk_mpc::WalkError>(())
//! ```

#![warn(missing_docs)]
// Dense matrix assembly reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod error;
pub mod geometry;
pub mod lipm;
pub mod mpc;
pub mod qp;
pub mod solver;

pub use config::{TouchdownMode, VelocityCommand, WalkConfig, Weights};
pub use error::{QpError, WalkError};
pub use geometry::{FootGeometry, FootPose, Reachability, Side};
pub use mpc::{
    ComReference, CommandStatus, DefaultMpc, HerdtMpc, MpcStatus, PlannedStep, SupportKind,
    SupportPhase, WalkReference,
};
pub use qp::{QpOutcome, QpProblem, QpSolver, QpStatus, SizedQpSolver};

/// A foot landed: which one and where it really is (early, late, higher or rotated landings
/// are all reported the same way, at the tick they happen).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touchdown {
    /// The foot that landed.
    pub side: Side,
    /// Its pose on the ground.
    pub pose: FootPose,
}

/// A walking pattern generator driven at the control rate.
pub trait PatternGenerator {
    /// Sets the velocity command (robot frame); returns whether it had to be clamped.
    fn set_command(&mut self, command: VelocityCommand) -> Result<CommandStatus, WalkError>;
    /// Reports a touchdown of the swing foot now; the next tick replans from it.
    fn touchdown(&mut self, event: Touchdown) -> Result<(), WalkError>;
    /// Advances one control period and returns the reference at the new time.
    fn tick(&mut self) -> Result<&WalkReference, WalkError>;
    /// The reference at the current time.
    fn reference(&self) -> &WalkReference;
    /// The control period (s).
    fn control_period(&self) -> f64;
}
