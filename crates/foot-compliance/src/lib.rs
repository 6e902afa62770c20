//! Foot compliance for humanoid walking on rough ground: the contact-point heuristics and the
//! compliant landing state machine of Ramos et al. 2014, Sec. 3.2-3.3 (Fig. 1, Fig. 2,
//! Eq. 17-19), with the swing phases and the ground-model prediction of Sec. 4.2.
//!
//! Pure geometry and logic: no robot model, no solver. Each control tick the integration
//! hands a [`FootLanding`] the sole pose, the observed contact points and forces, a
//! [`GroundModel`] and the time; it gets back a [`CompliancePlan`]: point contacts to add or
//! remove (named `"<foot>/c<i>"`), vertical z-tasks on sole extremes (`"<foot>/e<i>"`) with
//! their target z and a bounded descent speed, the swing interpolation target (Appendix A),
//! the heuristic's case with its numbers, fallbacks with their reasons, and the touchdown
//! event for the pattern generator.
//!
//! - [`contacts`]: contact observations → convex hull on the sole plane (Fig. 1).
//! - [`heuristics`]: one contact (Eq. 17), two contacts (Eq. 18-19, Fig. 2b-c), supported.
//! - [`swing`]: the two swing phases from a footprint and its times.
//! - [`ground`]: the [`GroundModel`] trait and the [`FlatGround`] default (blind case).
//! - [`landing`]: the per-foot state machine and its plan.
//!
//! ```
//! use foot_compliance::{
//!     ContactObservation, FlatGround, FootLanding, Footprint, LandingPhase, LandingSettings,
//!     SoleGeometry, flat_pose,
//! };
//! use nalgebra::{Point3, Vector3};
//!
//! # fn main() -> Result<(), foot_compliance::ComplianceError> {
//! let ground = FlatGround::new(0.0);
//! let mut foot = FootLanding::new(
//!     "left_sole",
//!     SoleGeometry::hrp2(),
//!     LandingSettings::default(),
//!     &flat_pose(0.0, 0.1, 0.0, 0.0),
//! )?;
//! foot.schedule_step(Footprint { x: 0.2, y: 0.1, yaw: 0.0, lift_off_time: 0.0, touchdown_time: 0.8 })?;
//! // Lift-off: the four stance contacts are removed and swing phase 1 starts.
//! let plan = foot.update(0.0, &flat_pose(0.0, 0.1, 0.0, 0.0), &[], &ground)?;
//! assert_eq!(plan.contacts_removed.len(), 4);
//! assert_eq!(plan.phase, LandingPhase::SwingToMidpoint);
//!
//! // Later the heel's right corner touches a stone: one contact, Eq. (17).
//! let pose = flat_pose(0.2, 0.1, 0.01, 0.0);
//! let stone = ContactObservation::new(Point3::new(0.09, 0.04, 0.01), Vector3::new(0.0, 0.0, 50.0));
//! let plan = foot.update(0.7, &pose, &[stone], &ground)?;
//! assert_eq!(plan.phase, LandingPhase::Complying);
//! assert_eq!(plan.contact_name(plan.contacts_added.as_slice()[0].id), "left_sole/c0");
//! // The two extremes of the largest triangle, the toe corners, are driven down.
//! let driven: Vec<usize> = plan.extreme_tasks.iter().map(|t| t.extreme).collect();
//! assert_eq!(driven, vec![1, 2]);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod contacts;
pub mod error;
pub mod geometry;
pub mod ground;
pub mod heuristics;
pub mod landing;
pub mod swing;

pub use contacts::{
    ContactCount, ContactObservation, ContactPoint, ContactReducer, MAX_OBSERVED, MAX_SUPPORT,
    ReducedContacts, ReductionSettings,
};
pub use error::ComplianceError;
pub use geometry::{EXTREMES, FixedList, SoleGeometry};
pub use ground::{FallbackGround, FlatGround, FootRect, GroundModel, GroundSample};
pub use heuristics::{ContactCase, Decision, ExtremeSet, decide, one_contact, two_contacts};
pub use landing::{
    CompliancePlan, ContactId, ExtremeTask, Fallback, FootLanding, LandingEvent, LandingPhase,
    LandingSettings, PlanReason, PlannedContact, SwingCommand, TouchdownEvent, flat_pose,
};
pub use swing::{Footprint, HeightSource, SwingPlan, SwingSettings, SwingTarget, plan_swing};

/// The README's example runs as a doctest too.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
mod readme {}
