//! The per-foot landing state machine of Sec. 3.2-3.3 and its output, the [`CompliancePlan`].
//!
//! Swing (phase 1 to the mid-point, phase 2 to the target) → first contact (the swing task
//! is switched off at once) → complying (the extremes chosen by the heuristic are driven
//! down at a bounded speed to a little below the ground model's height under them; each
//! new contact removes the z-task of the extreme closest to it) → supported (three or more
//! non-collinear contacts: the remaining tasks are removed and the touchdown event goes back
//! to the pattern generator).

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

use crate::contacts::{
    ContactCount, ContactObservation, ContactReducer, MAX_SUPPORT, ReducedContacts,
    ReductionSettings,
};
use crate::error::ComplianceError;
use crate::geometry::{EXTREMES, FixedList, SoleGeometry, cross, inside_margin};
use crate::ground::GroundModel;
use crate::heuristics::{ContactCase, ExtremeSet, decide};
use crate::swing::{Footprint, HeightSource, SwingPlan, SwingSettings, SwingTarget, plan_swing};

/// How close to its touchdown time (s) a swing's time no longer moves with its footprint.
const DUE_TOLERANCE: f64 = 0.01;

/// Identifier of one of a foot's support-contact slots; its stack name is
/// [`CompliancePlan::contact_name`] (e.g. `"left_sole/c0"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct ContactId(pub u8);

/// A point contact for the stack: a point fixed on the sole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedContact {
    /// Slot of the contact.
    pub id: ContactId,
    /// The contact point in the sole frame (on the sole plane, z = 0).
    pub sole_point: Point3<f64>,
    /// The contact point in the world when last observed.
    pub world_point: Point3<f64>,
}

impl Default for PlannedContact {
    fn default() -> Self {
        Self {
            id: ContactId(0),
            sole_point: Point3::origin(),
            world_point: Point3::origin(),
        }
    }
}

/// A vertical z-task on a sole extreme: drive the extreme's world z to `target_z`, moving
/// down no faster than `max_descent_speed`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtremeTask {
    /// Index of the extreme (into [`SoleGeometry::extremes`]); its stack name is
    /// [`CompliancePlan::extreme_task_name`] (e.g. `"left_sole/e2"`).
    pub extreme: usize,
    /// The extreme in the sole frame.
    pub sole_point: Point3<f64>,
    /// Target world z (m): a little below the ground model's height under it.
    pub target_z: f64,
    /// Bound on the downward speed (m/s).
    pub max_descent_speed: f64,
    /// The extreme's world z this tick (m).
    pub current_z: f64,
}

impl Default for ExtremeTask {
    fn default() -> Self {
        Self {
            extreme: 0,
            sole_point: Point3::origin(),
            target_z: 0.0,
            max_descent_speed: 0.0,
            current_z: 0.0,
        }
    }
}

/// What the swing interpolation task (Appendix A) does this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SwingCommand {
    /// Off: the foot is held by its contacts and extreme tasks.
    #[default]
    Off,
    /// Track this phase target with the interpolation task.
    Track(SwingTarget),
    /// Hold this pose (after an abort): interpolation task to it with zero end velocity.
    Hold(Isometry3<f64>),
}

/// The state of the landing state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LandingPhase {
    /// Standing on its support contacts, no step scheduled or not yet lift-off time.
    #[default]
    Stance,
    /// Swing phase 1: to the mid-point at the step height.
    SwingToMidpoint,
    /// Swing phase 2: down to the target.
    SwingToTarget,
    /// Fallback after phase 2 ended without contact: descending slowly, up to a limit.
    SlowDescent,
    /// Contact found, fewer than three contacts: extremes are driven down.
    Complying,
    /// The landing was abandoned (see the fallback); the foot holds its pose until a new
    /// footprint is scheduled.
    Aborted,
}

/// A departure from the nominal landing, with the numbers that caused it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fallback {
    /// The ground model was unsure under the target: the phase-2 height assumes flat ground
    /// at the lift-off height.
    GroundNotTrusted {
        /// The model's confidence there.
        confidence: f64,
    },
    /// No contact by the end of phase 2: the foot keeps descending slowly, up to a limit.
    NoContactAtTouchdown {
        /// The predicted ground height (m).
        predicted_z: f64,
        /// Lowest height the slow descent goes to (m).
        limit_z: f64,
    },
    /// The slow descent reached its limit without contact: landing aborted.
    NoContactWithinLimit {
        /// The limit reached (m).
        limit_z: f64,
    },
    /// A contact above the target by more than the step height (an obstacle taller than
    /// the paper assumes): landing aborted.
    ContactAboveStepHeight {
        /// Height of the highest contact (m).
        contact_z: f64,
        /// Target height plus step height (m).
        limit_z: f64,
    },
    /// An extreme reached its target a little below the model's ground without contact:
    /// its target was lowered to the descent limit.
    ExtremeBelowGroundModel {
        /// The extreme.
        extreme: usize,
        /// The new target (m).
        limit_z: f64,
    },
    /// An extreme reached the descent limit without contact: its task was dropped.
    ExtremeFoundNoGround {
        /// The extreme.
        extreme: usize,
        /// Its height when dropped (m).
        z: f64,
    },
    /// Three or more contacts, but the ZMP reference point is not inside the support polygon
    /// by the margin and no extreme task is left to widen it: supported, and the pattern
    /// generator must use the polygon reported.
    SupportTooSmall {
        /// Signed distance of the ZMP reference to the polygon's boundary (m, < 0 outside).
        margin: f64,
        /// The margin required (m).
        required: f64,
    },
    /// Every extreme that could enlarge the support has been tried: the foot ends on one or
    /// two contacts (a line or a point) only.
    InsufficientSupport {
        /// Effective number of contacts (1 or 2).
        contacts: usize,
    },
    /// The caller ended the complying phase ([`FootLanding::settle`]) before the support
    /// polygon was established.
    Settled {
        /// Time since the first contact (s).
        complying_for: f64,
        /// Contacts of the support at that moment.
        contacts: usize,
    },
}

/// Why this tick's plan is what it is (for logging).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PlanReason {
    /// Standing on the support contacts.
    #[default]
    Standing,
    /// Lift-off this tick: every contact removed, swing phase 1 on.
    LiftOff,
    /// Tracking swing phase 1.
    SwingToMidpoint,
    /// Tracking swing phase 2.
    SwingToTarget,
    /// Slow descent after phase 2 (fallback).
    SlowDescent,
    /// First contact this tick: swing off, contacts added, extremes chosen.
    FirstContact,
    /// A new contact raised the contact count: the closest extreme task removed.
    NewContact,
    /// Driving the chosen extremes down.
    Complying,
    /// The extreme tasks ran out before support: the heuristic chose again.
    Rechosen,
    /// Every contact was lost while complying: every extreme is driven down.
    ContactsLost,
    /// Three or more contacts that leave the ZMP reference less than the margin inside
    /// their polygon: the sole tilts about the polygon edge nearest the
    /// ZMP reference (the edge it lies beyond). The contacts off that edge are released and
    /// the extremes beyond it are driven down, as the two-contact case of Fig. 2 does about
    /// its line; the foot on an obstacle's edge of Fig. 8 rotates this way until its heel is
    /// down.
    Pivoting,
    /// Support polygon established this tick: touchdown.
    SupportEstablished,
    /// Aborted (see the fallback).
    Aborted,
}

/// The touchdown report that goes back to the pattern generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchdownEvent {
    /// Time the support was established (s).
    pub time: f64,
    /// Time of the first contact (s).
    pub first_contact_time: f64,
    /// Sole pose when supported (world).
    pub landed_pose: Isometry3<f64>,
    /// The footprint that was planned, if any.
    pub footprint: Option<Footprint>,
    /// The heuristic's case at the first contact.
    pub case: ContactCase,
    /// The support polygon's vertices (sole frame, counter-clockwise when three or more).
    pub support_polygon: FixedList<Point2<f64>, MAX_SUPPORT>,
    /// Signed distance of the ZMP reference point to the polygon's boundary (m).
    pub zmp_margin: f64,
    /// The last fallback taken during this landing, if any.
    pub fallback: Option<Fallback>,
}

/// An event for the pattern generator.
// Not boxed on purpose: the event lives inline in the plan so the tick never allocates.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LandingEvent {
    /// The foot is supported.
    Touchdown(TouchdownEvent),
    /// The landing was abandoned.
    Aborted {
        /// When (s).
        time: f64,
        /// The sole pose then (world).
        pose: Isometry3<f64>,
        /// Why.
        reason: Fallback,
    },
}

/// Settings of the landing state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingSettings {
    /// Swing phases.
    pub swing: SwingSettings,
    /// Contact reduction tolerances.
    pub reduction: ReductionSettings,
    /// Bound on the extremes' downward speed while complying (m/s). Default 3 cm/s.
    pub max_descent_speed: f64,
    /// Extremes aim this far below the model's ground (m). Default 5 mm.
    pub press_depth: f64,
    /// How far below the predicted ground the foot or an extreme may search before giving
    /// up (m). Default 4 cm.
    pub max_extra_descent: f64,
    /// Mean downward speed of that search for the foot (m/s): once the planned touchdown
    /// time has passed without a contact, the sole goes on down to `max_extra_descent` below
    /// the predicted ground in `max_extra_descent / search_speed` seconds. Default 2 cm/s,
    /// Sec. 4.2's slow arrival (a ground 1 cm lower than predicted then costs 0.5 s).
    pub search_speed: f64,
    /// An extreme within this of its target has reached it (m). Default 1 mm.
    pub reach_tolerance: f64,
    /// A reduced contact within this of an existing contact (sole plane) is the same one
    /// (m). Default 1 cm.
    pub contact_match_tolerance: f64,
    /// Extremes within this of the line through two contacts are on it (m). Default 3 mm.
    pub on_line_tolerance: f64,
    /// The ZMP reference point in the sole frame (the pattern generator puts the ZMP in the
    /// middle of the foot). Default the origin.
    pub zmp_reference: Point2<f64>,
    /// Margin the support polygon must leave around the ZMP reference (m). Default 1 cm.
    pub zmp_margin: f64,
    /// Contacts in the first `lift_off_grace` seconds after lift-off are the old support
    /// letting go and are ignored (s), and so are those after it while the sole rises to the
    /// mid-point without having once been free of every contact. Default 20 ms.
    pub lift_off_grace: f64,
    /// How many times one landing may tilt about the edge of a support polygon that cannot
    /// hold the ZMP margin (see [`PlanReason::Pivoting`]);
    /// 0 reports [`Fallback::SupportTooSmall`] at once, as Sec. 3.2 prints it. Default 0
    /// (in rough-walk's closed loop on gravel and rough terrain the pivots lengthen the
    /// landings more than they widen the supports; see its README).
    pub max_pivots: u8,
}

impl Default for LandingSettings {
    fn default() -> Self {
        Self {
            swing: SwingSettings::default(),
            reduction: ReductionSettings::default(),
            max_descent_speed: 0.03,
            press_depth: 0.005,
            max_extra_descent: 0.04,
            search_speed: 0.02,
            reach_tolerance: 0.001,
            contact_match_tolerance: 0.01,
            on_line_tolerance: 0.003,
            zmp_reference: Point2::origin(),
            zmp_margin: 0.01,
            lift_off_grace: 0.02,
            max_pivots: 0,
        }
    }
}

impl LandingSettings {
    /// Checks every value is finite and in range.
    pub fn validate(&self) -> Result<(), ComplianceError> {
        self.swing.validate()?;
        self.reduction.validate()?;
        let positive = [
            ("max_descent_speed", self.max_descent_speed),
            ("max_extra_descent", self.max_extra_descent),
            ("search_speed", self.search_speed),
            ("reach_tolerance", self.reach_tolerance),
            ("contact_match_tolerance", self.contact_match_tolerance),
            ("on_line_tolerance", self.on_line_tolerance),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ComplianceError::InvalidSetting {
                    name,
                    why: "must be finite and > 0",
                });
            }
        }
        let non_negative = [
            ("press_depth", self.press_depth),
            ("zmp_margin", self.zmp_margin),
            ("lift_off_grace", self.lift_off_grace),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ComplianceError::InvalidSetting {
                    name,
                    why: "must be finite and >= 0",
                });
            }
        }
        if self.press_depth >= self.max_extra_descent {
            return Err(ComplianceError::InvalidSetting {
                name: "press_depth",
                why: "must be below max_extra_descent",
            });
        }
        if !(self.zmp_reference.x.is_finite() && self.zmp_reference.y.is_finite()) {
            return Err(ComplianceError::NonFinite {
                what: "zmp_reference",
            });
        }
        Ok(())
    }
}

/// What the integration turns into stack contacts and tasks, rebuilt every tick in place.
#[derive(Debug, Clone)]
pub struct CompliancePlan {
    /// Time of this tick (s).
    pub time: f64,
    /// State after this tick.
    pub phase: LandingPhase,
    /// The swing interpolation task.
    pub swing: SwingCommand,
    /// Every support contact of this foot after this tick.
    pub contacts: FixedList<PlannedContact, MAX_SUPPORT>,
    /// Contacts to add to the stack this tick. A slot freed this tick may be reused by an
    /// added contact: apply `contacts_removed` first.
    pub contacts_added: FixedList<PlannedContact, MAX_SUPPORT>,
    /// Contacts to remove from the stack this tick (apply before `contacts_added`).
    pub contacts_removed: FixedList<ContactId, MAX_SUPPORT>,
    /// Every active extreme z-task after this tick.
    pub extreme_tasks: FixedList<ExtremeTask, EXTREMES>,
    /// Extreme z-tasks to remove this tick (extreme indices).
    pub extreme_tasks_removed: FixedList<usize, EXTREMES>,
    /// The heuristic's case at this landing's first contact (`NoContact` before it).
    pub case: ContactCase,
    /// Why this tick's plan is what it is.
    pub reason: PlanReason,
    /// The last fallback taken in this step, if any.
    pub fallback: Option<Fallback>,
    /// The event of this tick, if any (touchdown or abort).
    pub event: Option<LandingEvent>,
    /// Planned swing of the current step, if any.
    pub swing_plan: Option<SwingPlan>,
    contact_names: Vec<String>,
    extreme_names: Vec<String>,
}

impl CompliancePlan {
    fn new(prefix: &str) -> Self {
        Self {
            time: 0.0,
            phase: LandingPhase::Stance,
            swing: SwingCommand::Off,
            contacts: FixedList::new(),
            contacts_added: FixedList::new(),
            contacts_removed: FixedList::new(),
            extreme_tasks: FixedList::new(),
            extreme_tasks_removed: FixedList::new(),
            case: ContactCase::NoContact,
            reason: PlanReason::Standing,
            fallback: None,
            event: None,
            swing_plan: None,
            contact_names: (0..MAX_SUPPORT).map(|i| format!("{prefix}/c{i}")).collect(),
            extreme_names: (0..EXTREMES).map(|i| format!("{prefix}/e{i}")).collect(),
        }
    }

    /// Stack name of a support contact, e.g. `"left_sole/c0"`.
    pub fn contact_name(&self, id: ContactId) -> &str {
        self.contact_names
            .get(id.0 as usize)
            .map_or("", String::as_str)
    }

    /// Stack name of an extreme's z-task, e.g. `"left_sole/e2"`.
    pub fn extreme_task_name(&self, extreme: usize) -> &str {
        self.extreme_names.get(extreme).map_or("", String::as_str)
    }

    /// The touchdown event of this tick, if any.
    pub fn touchdown(&self) -> Option<&TouchdownEvent> {
        match &self.event {
            Some(LandingEvent::Touchdown(t)) => Some(t),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct SupportSlot {
    sole: Point2<f64>,
    world: Point3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct TaskState {
    target_z: f64,
    ground_z: f64,
    extended: bool,
}

/// The landing state machine of one foot, over buffers sized once at construction: its
/// [`FootLanding::update`] allocates nothing.
#[derive(Debug, Clone)]
pub struct FootLanding {
    sole: SoleGeometry,
    settings: LandingSettings,
    reducer: ContactReducer,
    reduced: ReducedContacts,
    phase: LandingPhase,
    footprint: Option<Footprint>,
    queued: Option<Footprint>,
    swing: Option<SwingPlan>,
    replan: bool,
    descent: Option<SwingTarget>,
    slots: [Option<SupportSlot>; MAX_SUPPORT],
    tasks: [Option<TaskState>; EXTREMES],
    exhausted: ExtremeSet,
    /// The support edge the sole tilts about (sole plane), while pivoting.
    pivot: Option<[Point2<f64>; 2]>,
    pivots: u8,
    /// The rising sole has been free of every contact once since its lift-off.
    cleared: bool,
    first_contact_time: f64,
    plan: CompliancePlan,
}

impl FootLanding {
    /// A foot standing flat at `initial_pose` on its four extremes (they are the first
    /// plan's added contacts). `name` prefixes the stack names, e.g. `"left_sole"`.
    pub fn new(
        name: &str,
        sole: SoleGeometry,
        settings: LandingSettings,
        initial_pose: &Isometry3<f64>,
    ) -> Result<Self, ComplianceError> {
        if name.is_empty() {
            return Err(ComplianceError::EmptyName);
        }
        settings.validate()?;
        check_pose(initial_pose)?;
        let mut slots = [None; MAX_SUPPORT];
        let mut plan = CompliancePlan::new(name);
        for (i, slot) in slots.iter_mut().take(EXTREMES).enumerate() {
            let e = sole.extremes()[i];
            let s = SupportSlot {
                sole: e,
                world: initial_pose * sole.extreme_3d(i),
            };
            *slot = Some(s);
            plan.contacts_added.push(planned(i, &s));
        }
        let mut me = Self {
            sole,
            settings,
            reducer: ContactReducer::new(settings.reduction)?,
            reduced: ReducedContacts::default(),
            phase: LandingPhase::Stance,
            footprint: None,
            queued: None,
            swing: None,
            replan: false,
            descent: None,
            slots,
            tasks: [None; EXTREMES],
            exhausted: ExtremeSet::EMPTY,
            pivot: None,
            pivots: 0,
            cleared: true,
            first_contact_time: f64::NAN,
            plan,
        };
        me.fill_lists(initial_pose);
        Ok(me)
    }

    /// The sole geometry.
    pub fn sole(&self) -> &SoleGeometry {
        &self.sole
    }

    /// The settings.
    pub fn settings(&self) -> &LandingSettings {
        &self.settings
    }

    /// The current state.
    pub fn phase(&self) -> LandingPhase {
        self.phase
    }

    /// The last plan (also returned by [`FootLanding::update`]).
    pub fn plan(&self) -> &CompliancePlan {
        &self.plan
    }

    /// Schedules (or updates, while swinging) the next step of this foot from the pattern
    /// generator. During the swing the phase targets are re-planned at the next update from
    /// the same lift-off pose (a foot at its touchdown time keeps that time); after the first
    /// contact the footprint no longer moves the foot.
    /// A footprint whose lift-off time is at or after the current step's planned touchdown
    /// is the step after: it is queued and scheduled once this step ends.
    pub fn schedule_step(&mut self, footprint: Footprint) -> Result<(), ComplianceError> {
        footprint.validate()?;
        let in_step = matches!(
            self.phase,
            LandingPhase::SwingToMidpoint
                | LandingPhase::SwingToTarget
                | LandingPhase::SlowDescent
                | LandingPhase::Complying
        );
        match self.swing {
            Some(s) if in_step && footprint.lift_off_time >= s.footprint.touchdown_time => {
                self.queued = Some(footprint);
            }
            _ => {
                self.footprint = Some(footprint);
                if matches!(
                    self.phase,
                    LandingPhase::SwingToMidpoint | LandingPhase::SwingToTarget
                ) {
                    self.replan = true;
                }
            }
        }
        Ok(())
    }

    /// Ends a complying landing now on the contacts it has (e.g. because the walk cannot wait
    /// longer for the support polygon): the foot is supported, its extreme tasks are removed
    /// and this tick's plan carries the touchdown, with [`Fallback::Settled`]. Call it after
    /// this tick's [`FootLanding::update`]. Returns false (and changes nothing) when the foot
    /// is not complying or has no contact.
    pub fn settle(&mut self, time: f64, pose: &Isometry3<f64>) -> Result<bool, ComplianceError> {
        check_pose(pose)?;
        if self.phase != LandingPhase::Complying || self.reduced.vertices.is_empty() {
            return Ok(false);
        }
        self.plan.fallback = Some(Fallback::Settled {
            complying_for: time - self.first_contact_time,
            contacts: self.reduced.vertices.len(),
        });
        self.touchdown(time, pose);
        self.plan.phase = self.phase;
        self.fill_lists(pose);
        Ok(true)
    }

    /// One control tick: the sole pose (world), the contacts observed on this foot (world),
    /// the ground model and the time. Returns this tick's plan. Allocation-free.
    pub fn update<G: GroundModel + ?Sized>(
        &mut self,
        time: f64,
        sole_pose: &Isometry3<f64>,
        contacts: &[ContactObservation],
        ground: &G,
    ) -> Result<&CompliancePlan, ComplianceError> {
        if !time.is_finite() {
            return Err(ComplianceError::NonFinite { what: "time" });
        }
        check_pose(sole_pose)?;
        self.begin_tick(time);
        match self.phase {
            LandingPhase::Stance | LandingPhase::Aborted => match self.footprint {
                Some(fp) if time >= fp.lift_off_time => self.lift_off(sole_pose, ground)?,
                _ => {
                    self.plan.reason = if self.phase == LandingPhase::Aborted {
                        PlanReason::Aborted
                    } else {
                        PlanReason::Standing
                    };
                }
            },
            LandingPhase::SwingToMidpoint
            | LandingPhase::SwingToTarget
            | LandingPhase::SlowDescent => self.swing_tick(time, sole_pose, contacts, ground)?,
            LandingPhase::Complying => self.comply_tick(time, sole_pose, contacts, ground)?,
        }
        self.plan.phase = self.phase;
        self.plan.swing_plan = self.swing;
        self.fill_lists(sole_pose);
        Ok(&self.plan)
    }

    fn begin_tick(&mut self, time: f64) {
        let p = &mut self.plan;
        p.time = time;
        p.contacts_added.clear();
        p.contacts_removed.clear();
        p.extreme_tasks_removed.clear();
        p.event = None;
        if !matches!(p.swing, SwingCommand::Hold(_)) {
            p.swing = SwingCommand::Off;
        }
    }

    fn lift_off<G: GroundModel + ?Sized>(
        &mut self,
        pose: &Isometry3<f64>,
        ground: &G,
    ) -> Result<(), ComplianceError> {
        let Some(fp) = self.footprint else {
            return Ok(());
        };
        let plan = plan_swing(pose, &fp, &self.sole, ground, &self.settings.swing)?;
        for i in 0..MAX_SUPPORT {
            if self.slots[i].take().is_some() {
                self.plan.contacts_removed.push(ContactId(i as u8));
            }
        }
        self.clear_tasks();
        self.exhausted = ExtremeSet::EMPTY;
        self.pivot = None;
        self.pivots = 0;
        self.first_contact_time = f64::NAN;
        self.cleared = false;
        self.descent = None;
        self.replan = false;
        self.plan.case = ContactCase::NoContact;
        self.plan.fallback = match plan.height_source {
            HeightSource::FlatAssumption { confidence } => {
                Some(Fallback::GroundNotTrusted { confidence })
            }
            HeightSource::GroundModel { .. } => None,
        };
        self.swing = Some(plan);
        self.phase = LandingPhase::SwingToMidpoint;
        self.plan.reason = PlanReason::LiftOff;
        self.plan.swing = SwingCommand::Track(plan.phase1);
        Ok(())
    }

    fn swing_tick<G: GroundModel + ?Sized>(
        &mut self,
        time: f64,
        pose: &Isometry3<f64>,
        contacts: &[ContactObservation],
        ground: &G,
    ) -> Result<(), ComplianceError> {
        let Some(mut plan) = self.swing else {
            self.phase = LandingPhase::Stance;
            return Ok(());
        };
        if self.replan {
            if let Some(mut fp) = self.footprint {
                // A foot at (or within a few ticks of) its touchdown time keeps that time: a
                // pattern generator that waits for the touchdown moves a late step's time on
                // by its sampling period at every iteration, and re-planning phase 2 to each
                // new time would hold the foot at its target height above a lower ground,
                // never descending.
                let due = plan.footprint.touchdown_time;
                if time >= due - DUE_TOLERANCE {
                    fp.touchdown_time = due;
                    fp.lift_off_time = plan.footprint.lift_off_time;
                }
                plan = plan_swing(
                    &plan.lift_off_pose,
                    &fp,
                    &self.sole,
                    ground,
                    &self.settings.swing,
                )?;
                self.swing = Some(plan);
            }
            self.replan = false;
        }
        if self.phase == LandingPhase::SwingToMidpoint && time >= plan.phase1.end_time {
            self.phase = LandingPhase::SwingToTarget;
        }
        // Contacts first: a contact stops the downward motion at once, whatever the phase;
        // except that a contact of a sole still rising to the mid-point that has not yet been
        // free of every contact is the old support letting go (a stone under the lifting sole).
        if time - plan.footprint.lift_off_time >= self.settings.lift_off_grace {
            self.reducer.reduce(pose, contacts, &mut self.reduced)?;
            if self.reduced.count() == ContactCount::None {
                self.cleared = true;
            } else if self.cleared || self.phase != LandingPhase::SwingToMidpoint {
                return self.first_contact(time, pose, ground, &plan);
            }
        }
        let last = plan.phase2_end();
        if self.phase == LandingPhase::SwingToTarget && time >= last.end_time {
            let limit_z = plan.target_height - self.settings.max_extra_descent;
            let mut end = last.end_pose;
            end.translation.vector.z = limit_z;
            self.descent = Some(SwingTarget {
                end_pose: end,
                end_linear_velocity: Vector3::zeros(),
                end_angular_velocity: Vector3::zeros(),
                end_time: last.end_time
                    + self.settings.max_extra_descent / self.settings.search_speed,
            });
            self.plan.fallback = Some(Fallback::NoContactAtTouchdown {
                predicted_z: plan.target_height,
                limit_z,
            });
            self.phase = LandingPhase::SlowDescent;
        }
        match self.phase {
            LandingPhase::SwingToMidpoint => {
                self.plan.reason = PlanReason::SwingToMidpoint;
                self.plan.swing = SwingCommand::Track(plan.phase1);
            }
            LandingPhase::SwingToTarget => {
                self.plan.reason = PlanReason::SwingToTarget;
                self.plan.swing = SwingCommand::Track(plan.phase2_target_at(time));
            }
            _ => {
                let Some(d) = self.descent else {
                    return Ok(());
                };
                let reached = pose.translation.vector.z
                    <= d.end_pose.translation.vector.z + self.settings.reach_tolerance;
                if time >= d.end_time || reached {
                    self.abort(
                        time,
                        pose,
                        Fallback::NoContactWithinLimit {
                            limit_z: d.end_pose.translation.vector.z,
                        },
                    );
                } else {
                    self.plan.reason = PlanReason::SlowDescent;
                    self.plan.swing = SwingCommand::Track(d);
                }
            }
        }
        Ok(())
    }

    fn abort(&mut self, time: f64, pose: &Isometry3<f64>, reason: Fallback) {
        self.pivot = None;
        self.phase = LandingPhase::Aborted;
        self.plan.reason = PlanReason::Aborted;
        self.plan.fallback = Some(reason);
        self.plan.swing = SwingCommand::Hold(*pose);
        self.plan.event = Some(LandingEvent::Aborted {
            time,
            pose: *pose,
            reason,
        });
        self.forget_current_step();
        self.clear_tasks();
    }

    fn first_contact<G: GroundModel + ?Sized>(
        &mut self,
        time: f64,
        pose: &Isometry3<f64>,
        ground: &G,
        plan: &SwingPlan,
    ) -> Result<(), ComplianceError> {
        let contact_z = self.reduced.highest_world_z();
        let limit_z = plan.target_height + self.settings.swing.step_height;
        if contact_z > limit_z {
            self.abort(
                time,
                pose,
                Fallback::ContactAboveStepHeight { contact_z, limit_z },
            );
            return Ok(());
        }
        self.first_contact_time = time;
        self.plan.swing = SwingCommand::Off;
        self.sync_contacts();
        let decision = decide(&self.sole, &self.reduced, self.settings.on_line_tolerance);
        self.plan.case = decision.case;
        self.phase = LandingPhase::Complying;
        self.plan.reason = PlanReason::FirstContact;
        if self.reduced.count() == ContactCount::ThreeOrMore {
            self.support_check(time, pose, ground);
            return Ok(());
        }
        self.set_tasks(decision.extremes, pose, ground);
        Ok(())
    }

    fn comply_tick<G: GroundModel + ?Sized>(
        &mut self,
        time: f64,
        pose: &Isometry3<f64>,
        contacts: &[ContactObservation],
        ground: &G,
    ) -> Result<(), ComplianceError> {
        self.reducer.reduce(pose, contacts, &mut self.reduced)?;
        self.drop_contacts_off_pivot();
        let added = self.sync_contacts();
        let count = self.reduced.count();
        self.plan.reason = if self.pivot.is_some() {
            PlanReason::Pivoting
        } else {
            PlanReason::Complying
        };
        // Sec. 3.2: each new contact removes the z-task of the extreme closest to it (a
        // contact nearest an extreme already down removes nothing).
        for c in added.iter() {
            if let Some(i) = self.closest_task(*c) {
                self.remove_task(i);
                self.plan.reason = PlanReason::NewContact;
            }
        }
        // An extreme that is itself in contact is down, whatever came first.
        let tol2 = self.settings.contact_match_tolerance.powi(2);
        for i in 0..EXTREMES {
            let e = self.sole.extremes()[i];
            if self.tasks[i].is_some()
                && self
                    .reduced
                    .vertices
                    .iter()
                    .any(|v| (v.sole - e).norm_squared() <= tol2)
            {
                self.remove_task(i);
                self.plan.reason = PlanReason::NewContact;
            }
        }
        if count == ContactCount::ThreeOrMore
            && !self.pivot_awaits_contact()
            && self.support_check(time, pose, ground)
        {
            return Ok(());
        }
        if count == ContactCount::None {
            self.contacts_lost(pose, ground);
        }
        for i in 0..EXTREMES {
            let Some(mut t) = self.tasks[i] else { continue };
            let z = (pose * self.sole.extreme_3d(i)).z;
            if z <= t.target_z + self.settings.reach_tolerance {
                if !t.extended {
                    t.target_z = t.ground_z - self.settings.max_extra_descent;
                    t.extended = true;
                    self.tasks[i] = Some(t);
                    self.plan.fallback = Some(Fallback::ExtremeBelowGroundModel {
                        extreme: i,
                        limit_z: t.target_z,
                    });
                } else {
                    self.remove_task(i);
                    self.exhausted.insert(i);
                    self.plan.fallback = Some(Fallback::ExtremeFoundNoGround { extreme: i, z });
                }
            }
        }
        if self.tasks.iter().all(Option::is_none) {
            if count == ContactCount::ThreeOrMore {
                self.support_check(time, pose, ground);
                return Ok(());
            }
            let decision = decide(&self.sole, &self.reduced, self.settings.on_line_tolerance);
            let set = decision.extremes.minus(self.exhausted);
            if set.is_empty() {
                self.plan.fallback = Some(Fallback::InsufficientSupport {
                    contacts: count.as_usize(),
                });
                self.touchdown(time, pose);
                return Ok(());
            }
            self.set_tasks(set, pose, ground);
            self.plan.reason = PlanReason::Rechosen;
        }
        Ok(())
    }

    /// Every contact is gone (the sole bounced off the first ones): the rotation about them
    /// that the extreme tasks were driving has no pivot left, and with only some extremes
    /// driven down the sole would tip about its free side. Every extreme not exhausted is
    /// driven down instead, each to the ground model under it, so the sole descends towards
    /// the ground's attitude until contacts come again.
    fn contacts_lost<G: GroundModel + ?Sized>(&mut self, pose: &Isometry3<f64>, ground: &G) {
        self.pivot = None;
        let mut tasked = ExtremeSet::EMPTY;
        for (i, t) in self.tasks.iter().enumerate() {
            if t.is_some() {
                tasked.insert(i);
            }
        }
        let set = ExtremeSet::all().minus(self.exhausted).minus(tasked);
        if !set.is_empty() {
            self.set_tasks(set, pose, ground);
            self.plan.reason = PlanReason::ContactsLost;
        }
    }

    /// Three or more contacts: the support polygon is established when the ZMP reference
    /// is inside it by the margin. When it is not, waiting is futile: three non-collinear
    /// contacts, held still by the stack's contact rows (Eq. 3), leave the sole no motion
    /// for its remaining extreme tasks to drive, so those are removed at once. The sole
    /// then tilts about the edge nearest the ZMP reference ([`PlanReason::Pivoting`], at
    /// most [`LandingSettings::max_pivots`] times), which releases the contacts off that
    /// edge; when it cannot, the foot is supported anyway and the event reports
    /// [`Fallback::SupportTooSmall`]. Returns true on touchdown.
    fn support_check<G: GroundModel + ?Sized>(
        &mut self,
        time: f64,
        pose: &Isometry3<f64>,
        ground: &G,
    ) -> bool {
        let (pts, n) = self.reduced.sole_points();
        let margin = inside_margin(&pts[..n], self.settings.zmp_reference);
        if margin >= self.settings.zmp_margin {
            self.touchdown(time, pose);
            return true;
        }
        self.clear_tasks();
        if self.start_pivot(&pts[..n], pose, ground) {
            return false;
        }
        self.plan.fallback = Some(Fallback::SupportTooSmall {
            margin,
            required: self.settings.zmp_margin,
        });
        self.touchdown(time, pose);
        true
    }

    /// Tilts the sole about the edge of the support polygon `poly` (counter-clockwise, sole
    /// plane) that the ZMP reference lies furthest beyond: the extremes beyond that edge get
    /// z-tasks, the contacts off it are released. False when no pivot is left or no
    /// unexhausted extreme lies beyond the edge.
    fn start_pivot<G: GroundModel + ?Sized>(
        &mut self,
        poly: &[Point2<f64>],
        pose: &Isometry3<f64>,
        ground: &G,
    ) -> bool {
        if self.pivots >= self.settings.max_pivots || poly.len() < 3 {
            return false;
        }
        let z = self.settings.zmp_reference;
        let mut edge = None;
        let mut worst = f64::INFINITY;
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let len = (b - a).norm();
            if len < self.settings.contact_match_tolerance {
                continue;
            }
            let d = cross(b - a, z - a) / len;
            if d < worst {
                worst = d;
                edge = Some([a, b]);
            }
        }
        let Some(edge) = edge else { return false };
        let mut beyond = ExtremeSet::EMPTY;
        for (i, e) in self.sole.extremes().iter().enumerate() {
            if edge_distance(&edge, *e) < -self.settings.on_line_tolerance {
                beyond.insert(i);
            }
        }
        let set = beyond.minus(self.exhausted);
        if set.is_empty() {
            return false;
        }
        self.pivot = Some(edge);
        self.pivots += 1;
        self.drop_contacts_off_pivot();
        self.sync_contacts();
        self.set_tasks(set, pose, ground);
        self.plan.reason = PlanReason::Pivoting;
        true
    }

    /// While pivoting, true until a contact is found beyond the pivot edge (on the side of
    /// the ZMP reference, by more than the contact-match tolerance): the contacts left on
    /// the edge itself may be three or more, and they are the support the sole tilts about,
    /// not a new one. The support is checked again once a new contact (or the end of the
    /// tilt's extreme tasks) says where the sole came to rest.
    fn pivot_awaits_contact(&self) -> bool {
        let Some(edge) = self.pivot else { return false };
        let tol = self.settings.contact_match_tolerance;
        !self
            .reduced
            .vertices
            .iter()
            .any(|v| edge_distance(&edge, v.sole) < -tol)
    }

    /// While pivoting, the contacts on the far side of the pivot edge (more than the
    /// contact-match tolerance inside it) are the ones the sole tilts off: they leave the
    /// reduced set.
    fn drop_contacts_off_pivot(&mut self) {
        let Some(edge) = self.pivot else { return };
        let tol = self.settings.contact_match_tolerance;
        let mut k = 0;
        while k < self.reduced.vertices.len() {
            if edge_distance(&edge, self.reduced.vertices.as_slice()[k].sole) > tol {
                self.reduced.vertices.remove(k);
            } else {
                k += 1;
            }
        }
    }

    fn touchdown(&mut self, time: f64, pose: &Isometry3<f64>) {
        let mut poly = FixedList::<Point2<f64>, MAX_SUPPORT>::new();
        for v in self.reduced.vertices.iter() {
            poly.push(v.sole);
        }
        let margin = inside_margin(poly.as_slice(), self.settings.zmp_reference);
        self.clear_tasks();
        self.pivot = None;
        self.phase = LandingPhase::Stance;
        self.plan.reason = PlanReason::SupportEstablished;
        self.plan.swing = SwingCommand::Off;
        self.plan.event = Some(LandingEvent::Touchdown(TouchdownEvent {
            time,
            first_contact_time: self.first_contact_time,
            landed_pose: *pose,
            footprint: self.swing.map(|s| s.footprint),
            case: self.plan.case,
            support_polygon: poly,
            zmp_margin: margin,
            fallback: self.plan.fallback,
        }));
        self.forget_current_step();
    }

    /// The step that just ended is done: the queued next step, if any, becomes the one
    /// scheduled.
    fn forget_current_step(&mut self) {
        self.footprint = self.queued.take();
    }

    /// Matches the reduced contacts to the support slots; removes slots no longer observed,
    /// adds new ones. Returns the sole points of the added contacts.
    fn sync_contacts(&mut self) -> FixedList<Point2<f64>, MAX_SUPPORT> {
        let tol2 = self.settings.contact_match_tolerance.powi(2);
        let mut matched = [false; MAX_SUPPORT];
        let mut vertex_slot = [usize::MAX; MAX_SUPPORT];
        for (vi, v) in self.reduced.vertices.iter().enumerate() {
            let mut best = (usize::MAX, tol2);
            for (si, s) in self.slots.iter().enumerate() {
                if let Some(s) = s {
                    let d = (s.sole - v.sole).norm_squared();
                    if !matched[si] && d <= best.1 {
                        best = (si, d);
                    }
                }
            }
            if best.0 != usize::MAX {
                matched[best.0] = true;
                vertex_slot[vi] = best.0;
                if let Some(s) = self.slots[best.0].as_mut() {
                    s.world = v.world;
                }
            }
        }
        for (si, slot) in self.slots.iter_mut().enumerate() {
            if slot.is_some() && !matched[si] {
                *slot = None;
                self.plan.contacts_removed.push(ContactId(si as u8));
            }
        }
        let mut added = FixedList::new();
        for (vi, v) in self.reduced.vertices.iter().enumerate() {
            if vertex_slot[vi] != usize::MAX {
                continue;
            }
            if let Some(si) = self.slots.iter().position(Option::is_none) {
                let s = SupportSlot {
                    sole: v.sole,
                    world: v.world,
                };
                self.slots[si] = Some(s);
                self.plan.contacts_added.push(planned(si, &s));
                added.push(v.sole);
            }
        }
        added
    }

    /// The extreme closest to `c` (all four are candidates), if its z-task is active.
    fn closest_task(&self, c: Point2<f64>) -> Option<usize> {
        let mut best = (0, f64::INFINITY);
        for (i, e) in self.sole.extremes().iter().enumerate() {
            let d = (e - c).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
        }
        self.tasks[best.0].map(|_| best.0)
    }

    fn set_tasks<G: GroundModel + ?Sized>(
        &mut self,
        set: ExtremeSet,
        pose: &Isometry3<f64>,
        ground: &G,
    ) {
        let flat = self
            .swing
            .map_or(pose.translation.vector.z, |s| s.target_height);
        for i in set.minus(self.exhausted).iter() {
            let w = pose * self.sole.extreme_3d(i);
            let ground_z = match ground.sample(w.x, w.y) {
                Some(g)
                    if g.confidence >= self.settings.swing.min_confidence
                        && g.height.is_finite() =>
                {
                    g.height
                }
                _ => flat,
            };
            self.tasks[i] = Some(TaskState {
                target_z: ground_z - self.settings.press_depth,
                ground_z,
                extended: false,
            });
        }
    }

    fn remove_task(&mut self, i: usize) {
        if self.tasks[i].take().is_some() {
            self.plan.extreme_tasks_removed.push(i);
        }
    }

    fn clear_tasks(&mut self) {
        for i in 0..EXTREMES {
            self.remove_task(i);
        }
    }

    fn fill_lists(&mut self, pose: &Isometry3<f64>) {
        self.plan.contacts.clear();
        for (i, s) in self.slots.iter().enumerate() {
            if let Some(s) = s {
                self.plan.contacts.push(planned(i, s));
            }
        }
        self.plan.extreme_tasks.clear();
        for (i, t) in self.tasks.iter().enumerate() {
            if let Some(t) = t {
                let sole_point = self.sole.extreme_3d(i);
                self.plan.extreme_tasks.push(ExtremeTask {
                    extreme: i,
                    sole_point,
                    target_z: t.target_z,
                    max_descent_speed: self.settings.max_descent_speed,
                    current_z: (pose * sole_point).z,
                });
            }
        }
    }
}

/// Signed distance of `p` from the line through `edge` (positive on its left, the inside
/// of a counter-clockwise polygon).
fn edge_distance(edge: &[Point2<f64>; 2], p: Point2<f64>) -> f64 {
    let e = edge[1] - edge[0];
    cross(e, p - edge[0]) / e.norm().max(f64::MIN_POSITIVE)
}

fn planned(i: usize, s: &SupportSlot) -> PlannedContact {
    PlannedContact {
        id: ContactId(i as u8),
        sole_point: Point3::new(s.sole.x, s.sole.y, 0.0),
        world_point: s.world,
    }
}

fn check_pose(pose: &Isometry3<f64>) -> Result<(), ComplianceError> {
    let ok = pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite());
    if ok {
        Ok(())
    } else {
        Err(ComplianceError::NonFinite { what: "sole pose" })
    }
}

/// A flat sole pose at (x, y, z) with yaw (helper for callers and tests).
pub fn flat_pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}
