//! The whole-body walking controller of Fig. 3: pattern generator (walk-mpc) every 0.1 s,
//! foot compliance (foot-compliance) every tick for the swing phases and the landings, and the
//! inverse-dynamics stack of tasks (sot-hqp) that turns it all into torques. It reads only
//! sensors (encoders, IMU, foot contact points and forces) and writes only torques.

use std::time::{Duration, Instant};

use foot_compliance::{
    ContactCase, ContactObservation, FootLanding, Footprint, GroundModel, LandingEvent,
    LandingPhase, LandingSettings, SoleGeometry, SwingCommand, SwingSettings,
};
use nalgebra::{Isometry3, Point3, Vector3};
use sot_dynamics::spatial::{Motion, Se3};
use sot_dynamics::{Data, Model, algorithm};
use sot_hqp::solver::Status;
use sot_hqp::stack::{
    Capacity, ComTask, ContactFeedback, FrameReference, FrameTask, InterpolationTarget,
    InterpolationTask, JointLimitsTask, PointContact, PostureTask, StackOfTasks, StackSettings,
    VerticalPointTask,
};
use walk_mpc::{
    DefaultMpc, FootPose, PatternGenerator, Side, SupportKind, Touchdown, TouchdownMode,
    VelocityCommand, WalkConfig, WalkReference,
};
use walk_sim::sensors::{Encoders, FootContacts, ImuReading};

use crate::error::RoughWalkError;
use crate::estimator::{BaseEstimator, EstimatorSettings, to_iso, to_se3};
use crate::support::{ContactMemory, MemorySettings};

/// Names of the robot frames the controller uses.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotFrames {
    /// Sole frames `[left, right]`.
    pub soles: [String; 2],
    /// Names the simulator gives the feet's contact reports `[left, right]`.
    pub sim_feet: [String; 2],
    /// The waist (base) frame of the partial waist task.
    pub waist: String,
    /// The IMU frame.
    pub imu: String,
}

impl Default for RobotFrames {
    fn default() -> Self {
        Self {
            soles: ["l_sole".into(), "r_sole".into()],
            sim_feet: ["left".into(), "right".into()],
            waist: "BODY".into(),
            imu: "imu".into(),
        }
    }
}

/// Proportional and derivative gains of a task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Stiffness (1/s²).
    pub kp: f64,
    /// Damping (1/s).
    pub kd: f64,
}

impl Gains {
    /// Critically damped gains of natural frequency `omega` (rad/s).
    pub fn critical(omega: f64) -> Self {
        Self {
            kp: omega * omega,
            kd: 2.0 * omega,
        }
    }
}

/// Settings of the controller (builder-style public fields; `Default` walks HRP-2).
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSettings {
    /// Read the base state from the simulator instead of estimating it.
    pub ground_truth_base: bool,
    /// Foot compliance (Sec. 3.2): off follows the pattern generator in open loop, the foot
    /// being declared landed at its planned time.
    pub compliance: bool,
    /// Control period (s): 1 ms (default) or 5 ms like the paper.
    pub control_period: f64,
    /// CoM x-y task.
    pub com: Gains,
    /// Waist z + roll + pitch (+ yaw) task.
    pub waist: Gains,
    /// Extreme z-tasks of foot compliance.
    pub extreme: Gains,
    /// Posture task.
    pub posture: Gains,
    /// Friction coefficient assumed by the contacts.
    pub friction: f64,
    /// Time over which a new contact's maximum normal force ramps up from 0 (s).
    pub contact_ramp: f64,
    /// Stance support from the recent contact reports ([`ContactMemory`]): the stance
    /// contacts of a foot are the hull of the points it was seen to stand on, updated as
    /// points appear and expire (with force ramps). `None`: the contacts the landing
    /// established (or the four corners) stay, seeded once from the sensed support.
    pub stance_memory: Option<MemorySettings>,
    /// Joint position limits as a level of the stack just below the feet: sot-hqp's
    /// `JointLimitsTask` with this time constant (s). walk-sim does not stop a joint at its
    /// limit, so without this level a recovery may bend the chest or swing an arm far beyond
    /// what HRP-2 can (most uneven walks did, by up to 2 rad, before the fourteenth session).
    /// Default 50 ms, with [`ControllerSettings::upper_body_posture`] and walk-mpc's state
    /// feedback (`WalkConfig::com_feedback`): see the crate README, fourteenth session, for
    /// what each of the three does alone. 10 ms holds the joints within millimetres of a
    /// radian but completes fewer walks. `None`: the joints are not bounded.
    pub joint_limit_horizon: Option<f64>,
    /// A posture level on the joints that support neither sole (chest, head, arms), between
    /// the joint limits (if any) and the whole posture, so that the chest and arms return to
    /// their posture before the legs do. It cannot keep them in range on its own: when the
    /// CoM task asks more than the support can give, the levels above it still swing the upper
    /// body (walk-mpc's state feedback is what asks less). Default: the posture's gains.
    /// `None`: the whole posture only.
    pub upper_body_posture: Option<Gains>,
    /// How long a contact report stays in the landing's observations (s); 0 gives the landing
    /// only this tick's reports.
    pub landing_hold: f64,
    /// Pattern generator configuration (the CoM height and control period are set from the
    /// robot and `control_period`).
    pub walk: WalkConfig,
    /// Landing state machine settings.
    pub landing: LandingSettings,
    /// Estimator settings.
    pub estimator: EstimatorSettings,
    /// Frame names.
    pub frames: RobotFrames,
    /// With `short_single_support`: a landed foot whose support polygon holds the sole centre
    /// by less than this (m) is on a small support; walk-mpc gets the polygon (the ZMP of its
    /// single support stays in it) and that single support lasts `short_single_support`.
    /// Default 2 cm.
    pub small_support_margin: f64,
    /// Duration of a single support on a small support (s), so that the next footstep comes
    /// before the CoM has left the small polygon far behind; `None` (the default) keeps the
    /// nominal one. 0.4 s gives more, shorter steps on gravel but no longer walks before a
    /// fall (see the crate README).
    pub short_single_support: Option<f64>,
    /// Announce a landing foot to walk-mpc at its first contact (the ZMP may then move onto
    /// it, instead of the CoM plan running ahead of a ZMP held on the old foot while the foot
    /// complies), hold the double support until foot compliance establishes the support, and
    /// settle the landing on the contacts it has after this long (s). `None` (the default):
    /// walk-mpc hears of the landing only at touchdown, however long it complies. 0.1 s gives
    /// more steps on gravel but no longer walks before a fall (see the crate README).
    pub early_touchdown: Option<f64>,
    /// Stance contacts of a rigid sole: `Some` (the default) makes the stance contacts of a
    /// foot, once its contact memory takes over, the sole's four corners (scaled about the sole
    /// centre) instead of the hull of the sensed points, each held at the point where it
    /// entered by a [`ContactFeedback`]. `None`: the sensed hull, no feedback, and walk-mpc's
    /// single-support ZMP constraints on that hull while the foot rocks. The default walks
    /// further on every uneven terrain measured (see the crate README, ninth session).
    pub rigid_stance: Option<RigidStance>,
    /// A landing that settles before its planned touchdown time is reported to walk-mpc at
    /// that time, not at once: the single support then runs as planned (the landing swing's
    /// approach, `landing.swing.approach_height`, meets the ground up to 0.16 s early). On
    /// flat ground with the blind model 5 mm low, a 5 mm approach without this fell after two
    /// steps (walk-mpc cut the single support short and answered with a step 35 cm wide);
    /// with the default 8 mm approach and no hold the 2 m walk falls at 16.7 s
    /// (`tests/late_landing.rs`). Default true.
    pub hold_early_touchdown: bool,
}

/// The rigid-sole stance of [`ControllerSettings::rigid_stance`].
#[derive(Clone, Debug, PartialEq)]
pub struct RigidStance {
    /// Scale of the corners about the sole centre (0, 1]: 1 is the whole sole.
    pub scale: f64,
    /// Gains of the corners' feedback about their anchors (TSID's contact gains).
    pub feedback: Gains,
}

impl Default for RigidStance {
    fn default() -> Self {
        Self {
            scale: 1.0,
            // Stiff and about critically damped (ζ ≈ 1). Blind gravel, seeds 0-9, 3 m: 3 of
            // 10 walks complete, 177 steps, against none and 53 steps at k_p = 100, k_d = 20
            // (rough 36 steps against 50; the crate README, ninth session).
            feedback: Gains {
                kp: 600.0,
                kd: 50.0,
            },
        }
    }
}

impl Default for ControllerSettings {
    fn default() -> Self {
        Self {
            ground_truth_base: false,
            compliance: true,
            control_period: 1e-3,
            com: Gains::critical(12.0),
            waist: Gains::critical(15.0),
            extreme: Gains::critical(30.0),
            posture: Gains::critical(6.0),
            friction: 0.7,
            contact_ramp: 0.02,
            stance_memory: Some(MemorySettings::default()),
            joint_limit_horizon: Some(0.05),
            upper_body_posture: Some(Gains::critical(6.0)),
            landing_hold: 0.05,
            // walk-mpc's state feedback (the crate README, fourteenth session).
            walk: WalkConfig::default()
                .with_touchdown(TouchdownMode::External)
                .with_com_feedback(0.3),
            // Extremes descend at up to 15 cm/s (foot-compliance's 3 cm/s leaves a foot on one
            // stone for most of the next single support on gravel). With the landing approach,
            // 2 m walks with vision over seeds 0-39: rough 25 of 40 complete against 18 at
            // 10 cm/s and 30 at 20 cm/s, gravel 36 against 38 and 33 (the crate README,
            // twelfth session).
            landing: LandingSettings {
                max_descent_speed: 0.15,
                // walk-mpc cannot wait long for a late foot (its CoM falls towards the swing side
                // meanwhile): arrive at 5 cm/s, and search below a ground that is lower than
                // planned at 15 cm/s (foot-compliance's 2 cm/s makes 1 cm half a second). On flat
                // ground with the blind model 2 cm too high the walk then completes; it fell
                // after one step when the search went at 3.3 cm/s (tests/late_landing.rs).
                // The last 8 mm at that speed (0.16 s), so that a ground met up to 8 mm early
                // is met slowly too. 2 m walks, seeds 0-19, with the extremes still at
                // 10 cm/s: with vision gravel 20 of 20 complete against 15 without, rough 8
                // against 6; blind gravel 19 against 16 (the crate README, twelfth session).
                swing: SwingSettings {
                    touchdown_speed: 0.05,
                    approach_height: 0.008,
                    ..SwingSettings::default()
                },
                search_speed: 0.15,
                ..LandingSettings::default()
            },
            estimator: EstimatorSettings::default(),
            frames: RobotFrames::default(),
            small_support_margin: 0.02,
            short_single_support: None,
            early_touchdown: None,
            rigid_stance: Some(RigidStance::default()),
            hold_early_touchdown: true,
        }
    }
}

/// What the controller reads in one cycle.
pub struct Sensors<'a> {
    /// Joint encoders.
    pub encoders: &'a Encoders,
    /// IMU.
    pub imu: &'a ImuReading,
    /// Per-foot contact points and forces (force-sensing soles).
    pub feet: &'a [FootContacts],
    /// Ground-truth (q, v), used only when [`ControllerSettings::ground_truth_base`] is set.
    pub ground_truth: Option<(&'a [f64], &'a [f64])>,
}

/// A landing as the controller saw it (for reports and logs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Which foot.
    pub side: Side,
    /// Lift-off time (s).
    pub lift_off: f64,
    /// First contact time (s), when compliance saw one.
    pub first_contact: Option<f64>,
    /// Time the support was established (s).
    pub touchdown: f64,
    /// The heuristic's case at the first contact.
    pub case: ContactCase,
    /// Number of support contacts at touchdown.
    pub contacts: usize,
    /// Landed sole pose (estimated world frame).
    pub pose: Isometry3<f64>,
    /// The planned footprint.
    pub planned: Option<Footprint>,
    /// ZMP margin of the support polygon at touchdown (m).
    pub zmp_margin: f64,
    /// Whether the landing was aborted.
    pub aborted: bool,
}

/// A task of one foot in the stack: the swing interpolation (App. A) or the z-task of one
/// extreme of the sole (Sec. 3.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FootTask {
    /// The swing interpolation task.
    Swing,
    /// The z-task of extreme `0..4`.
    Extreme(u8),
}

/// Something that happened this cycle (for the event log). Plain data: recording an event
/// allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlEvent {
    /// A foot left the ground.
    LiftOff {
        /// Which foot.
        side: Side,
    },
    /// First contact of a landing foot with the case the heuristic took.
    FirstContact {
        /// Which foot.
        side: Side,
        /// The case.
        case: ContactCase,
    },
    /// A foot is supported again.
    Touchdown(StepRecord),
    /// A task of a foot was added to or removed from the stack.
    Task {
        /// Which foot.
        side: Side,
        /// Which task.
        task: FootTask,
        /// Added (true) or removed.
        added: bool,
    },
    /// A compliance fallback.
    Fallback {
        /// Which foot.
        side: Side,
        /// The fallback.
        fallback: foot_compliance::Fallback,
    },
    /// A landing was aborted.
    LandingAborted {
        /// Which foot.
        side: Side,
        /// When (s).
        time: f64,
        /// Why.
        reason: foot_compliance::Fallback,
    },
}

/// Per-cycle timing of the controller's stages.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleTiming {
    /// Estimator.
    pub estimator: Duration,
    /// Pattern generator tick (includes the MPC solve every 0.1 s).
    pub pattern_generator: Duration,
    /// Foot compliance and the stack edits it asks for.
    pub compliance: Duration,
    /// The stack of tasks (dynamics, tasks, HQP).
    pub stack: Duration,
    /// Of which the HQP solve.
    pub hqp: Duration,
}

/// What walk-mpc has heard of a landing before its touchdown (`early_touchdown`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Announced {
    /// Nothing: its touchdown is reported when it comes.
    No,
    /// Its first contact, at this time; walk-mpc holds the double support for it.
    Holding(f64),
    /// Its first contact; the hold ran out with nothing to settle on. Its touchdown, when it
    /// comes, is not reported again.
    Released,
}

struct Foot {
    sole_frame: String,
    /// `"<sole_frame>/"`: the prefix of this foot's contact names.
    contact_prefix: String,
    landing: FootLanding,
    scheduled: Option<Footprint>,
    swing_task: String,
    swing_on: bool,
    extremes_on: [bool; 4],
    extreme_ref: [f64; 4],
    lift_off: f64,
    first_contact: Option<f64>,
    case: ContactCase,
    force_z: f64,
    memory: ContactMemory,
    /// Stance contacts managed from the memory: sole x-y, and the release time when ramping
    /// out.
    slots: [Option<([f64; 2], Option<f64>)>; STANCE_SLOTS],
    slot_names: [String; STANCE_SLOTS],
    /// Whether the stance contacts are the memory's (the landing's or the initial ones
    /// removed).
    owned: bool,
    stance_since: f64,
    /// Whether walk-mpc has heard of this landing at its first contact (`early_touchdown`).
    announced: Announced,
    /// A touchdown that came before its planned time (`hold_early_touchdown`): the planned
    /// time and the landed pose, for walk-mpc then.
    deferred: Option<(f64, walk_mpc::FootPose)>,
    /// Contact reports of the last `landing_hold` seconds (time, sole point, sole force),
    /// given to the landing as if reported now: on gravel the simulator reports a different
    /// one or two loaded points per tick, and the landing needs the set it rests on.
    held: Vec<(f64, Vector3<f64>, Vector3<f64>)>,
}

/// Priority of the swing and extreme tasks (CoM 0 ≺ waist 1 ≺ feet 2 ≺ joint limits ≺ upper
/// body ≺ posture).
const FOOT_TASK_PRIORITY: usize = 2;

/// Most stance contacts per foot from the contact memory: a hull of at most
/// [`STANCE_HULL`] vertices, and as many again ramping out when the hull changes, so that a
/// new hull never waits for free slots.
const STANCE_SLOTS: usize = 2 * STANCE_HULL;

/// Most vertices of the stance hull given to the stack.
const STANCE_HULL: usize = 6;

/// The controller.
pub struct Controller {
    settings: ControllerSettings,
    sot: StackOfTasks,
    pg: DefaultMpc,
    estimator: BaseEstimator,
    feet: [Foot; 2],
    time: f64,
    waist_height: f64,
    com_height: f64,
    /// Largest normal force of one ramped contact: four times the robot's weight (N).
    contact_max_force: f64,
    reference: WalkReference,
    tau: Vec<f64>,
    events: Vec<ControlEvent>,
    observations: Vec<ContactObservation>,
    timing: CycleTiming,
    status: Status,
    command: VelocityCommand,
    com: Vector3<f64>,
    com_vel: Vector3<f64>,
    reducer: foot_compliance::ContactReducer,
    reduced: foot_compliance::ReducedContacts,
    seeded: [bool; 2],
}

fn side_of(i: usize) -> Side {
    if i == 0 { Side::Left } else { Side::Right }
}

fn foot_pose(p: &Isometry3<f64>) -> FootPose {
    let (_, _, yaw) = p.rotation.euler_angles();
    FootPose::new(p.translation.x, p.translation.y, p.translation.z, yaw)
}

impl Controller {
    /// A controller for `model` (free-flyer) starting from the robot's state (q0, v0) standing
    /// in double support; `posture` is the posture task's reference (nq).
    pub fn new(
        model: &Model,
        q0: &[f64],
        v0: &[f64],
        posture: &[f64],
        settings: ControllerSettings,
    ) -> Result<Self, RoughWalkError> {
        let short_ok = settings.short_single_support.is_none_or(|d| {
            d.is_finite()
                && d >= 2.0 * settings.walk.sampling_period
                && d <= settings.walk.single_support
        });
        let early_ok = settings
            .early_touchdown
            .is_none_or(|d| d.is_finite() && d >= 0.0);
        if !(short_ok && early_ok && settings.small_support_margin.is_finite()) {
            return Err(RoughWalkError::InvalidSetting {
                what: format!(
                    "short single support {:?} s (need 2 T ≤ d ≤ {} s), early touchdown {:?} s \
                     (need ≥ 0), small-support margin {} m (need finite)",
                    settings.short_single_support,
                    settings.walk.single_support,
                    settings.early_touchdown,
                    settings.small_support_margin
                ),
            });
        }
        if let Some(r) = &settings.rigid_stance {
            if !(r.scale > 0.0 && r.scale <= 1.0) {
                return Err(RoughWalkError::InvalidSetting {
                    what: format!("rigid stance scale {} (need 0 < s ≤ 1)", r.scale),
                });
            }
            // The gains are checked where the stack will check them, but now, not at the
            // first stance.
            ContactFeedback {
                anchor: Vector3::zeros(),
                kp: r.feedback.kp,
                kd: r.feedback.kd,
            }
            .validate()
            .map_err(|e| RoughWalkError::InvalidSetting {
                what: format!("rigid stance: {e}"),
            })?;
        }
        if !(settings.control_period > 0.0 && settings.control_period <= 0.01) {
            return Err(RoughWalkError::InvalidSetting {
                what: format!(
                    "control period {} s (need 0 < T ≤ 0.01)",
                    settings.control_period
                ),
            });
        }
        let fr = &settings.frames;
        let estimator = BaseEstimator::new(
            model,
            [&fr.soles[0], &fr.soles[1]],
            &fr.imu,
            q0,
            v0,
            settings.estimator,
        )?;
        let mut data = Data::new(model);
        algorithm::forward_kinematics_placements(model, &mut data, q0)?;
        algorithm::update_frame_placements(model, &mut data);
        let com = algorithm::center_of_mass(model, &mut data, q0, None)?;
        let frame = |n: &str| {
            model
                .frame_id(n)
                .ok_or_else(|| RoughWalkError::MissingFrame(n.into()))
        };
        let soles = [
            to_iso(&data.o_m_f[frame(&fr.soles[0])?]),
            to_iso(&data.o_m_f[frame(&fr.soles[1])?]),
        ];
        let waist = data.o_m_f[frame(&fr.waist)?];
        let ground = 0.5 * (soles[0].translation.z + soles[1].translation.z);
        let com_height = com.z - ground;
        let waist_height = waist.translation.z - ground;

        let capacity = Capacity {
            max_contacts: 2 * STANCE_SLOTS + foot_compliance::MAX_SUPPORT,
            max_tasks: 24,
            max_task_levels: 6,
            max_rows_per_task_level: 64,
            ..Capacity::default()
        };
        // Converged cycles of the walks take at most about 70 active-set iterations (after a
        // contact change); a degenerate one can cycle to the solver's default limit of 1000
        // (45 ms on the flat walk). 150 bounds such a cycle to a few milliseconds; its iterate
        // keeps the dynamics, the contacts and the inactive inequalities.
        let solver = sot_hqp::solver::Settings::default().max_iterations(150);
        let mut sot = StackOfTasks::new(
            model.clone(),
            capacity,
            StackSettings::default().solver(solver),
        )?;
        let mut com_task = ComTask::new([true, true, false], settings.com.kp, settings.com.kd)?;
        com_task.set_reference(com, Vector3::zeros(), Vector3::zeros())?;
        sot.add_task("com", 0, com_task)?;
        let mut waist_task = FrameTask::new(
            &fr.waist,
            [false, false, true, true, true, true],
            settings.waist.kp,
            settings.waist.kd,
        )?;
        let (_, _, yaw0) = to_iso(&waist).rotation.euler_angles();
        waist_task.set_reference(FrameReference::at_rest(Se3::new(
            *nalgebra::Rotation3::from_euler_angles(0.0, 0.0, yaw0).matrix(),
            waist.translation,
        )))?;
        sot.add_task("waist", 1, waist_task)?;
        // Below the feet: the joint limits, when bounded, then the upper body's posture, then
        // the whole posture last.
        let mut posture_priority = FOOT_TASK_PRIORITY + 1;
        if let Some(h) = settings.joint_limit_horizon {
            let limits = JointLimitsTask::new(h, true, false)?;
            sot.add_task("joint-limits", posture_priority, limits)?;
            posture_priority += 1;
        }
        if let Some(g) = settings.upper_body_posture {
            let legs = [frame(&fr.soles[0])?, frame(&fr.soles[1])?]
                .map(|f| model.frames()[f].parent_joint);
            let upper = |j| legs.iter().all(|&leg| !model.is_ancestor(j, leg));
            let task = PostureTask::joints_where(model, posture, upper, g.kp, g.kd)?;
            sot.add_task("upper-body-posture", posture_priority, task)?;
            posture_priority += 1;
        }
        sot.add_task(
            "posture",
            posture_priority,
            PostureTask::all_joints(model, posture, settings.posture.kp, settings.posture.kd)?,
        )?;

        let mut feet: Vec<Foot> = Vec::with_capacity(2);
        for (i, sole) in soles.iter().enumerate() {
            let name = fr.soles[i].clone();
            let landing = FootLanding::new(&name, SoleGeometry::hrp2(), settings.landing, sole)?;
            feet.push(Foot {
                swing_task: format!("{name}/swing"),
                contact_prefix: format!("{name}/"),
                sole_frame: name,
                landing,
                scheduled: None,
                swing_on: false,
                extremes_on: [false; 4],
                extreme_ref: [0.0; 4],
                lift_off: 0.0,
                first_contact: None,
                case: ContactCase::NoContact,
                force_z: 0.0,
                memory: ContactMemory::new(settings.stance_memory.unwrap_or_default()),
                slots: [None; STANCE_SLOTS],
                slot_names: std::array::from_fn(|k| format!("{}/s{k}", fr.soles[i])),
                owned: false,
                stance_since: 0.0,
                announced: Announced::No,
                deferred: None,
                held: Vec::with_capacity(64),
            });
        }
        let feet: [Foot; 2] = feet
            .try_into()
            .map_err(|_| RoughWalkError::InvalidSetting {
                what: "two feet".into(),
            })?;
        // Every contact and foot task the walk can use, registered once and parked: the
        // control cycles switch them in and out and move the contacts' points, so the loop
        // allocates nothing (but for the stack's first solve of each new problem size).
        for foot in &feet {
            let contact = PointContact::new(&foot.sole_frame, Vector3::zeros(), Vector3::z())?
                .with_friction(settings.friction, 4)?;
            for name in &foot.slot_names {
                sot.add_parked_contact(name, contact.clone())?;
            }
            let plan = foot.landing.plan();
            for k in 0..foot_compliance::MAX_SUPPORT {
                let name = plan.contact_name(foot_compliance::ContactId(k as u8));
                sot.add_parked_contact(name, contact.clone())?;
            }
            sot.add_parked_task(
                &foot.swing_task,
                FOOT_TASK_PRIORITY,
                InterpolationTask::new(&foot.sole_frame, [true; 6], 0.01)?,
            )?;
            let sole = foot.landing.sole();
            for e in 0..foot_compliance::EXTREMES {
                let g = settings.extreme;
                sot.add_parked_task(
                    plan.extreme_task_name(e),
                    FOOT_TASK_PRIORITY,
                    VerticalPointTask::new(
                        &foot.sole_frame,
                        sole.extreme_3d(e).coords,
                        g.kp,
                        g.kd,
                    )?,
                )?;
            }
        }

        let cfg = settings
            .walk
            .clone()
            .with_com_height(com_height)
            .with_control_period(settings.control_period)
            .with_touchdown(TouchdownMode::External);
        let (n, m) = cfg.qp_dimensions();
        let mut pg = DefaultMpc::with_feet(
            cfg,
            walk_mpc::solver::DualActiveSetSolver::new(n, m),
            foot_pose(&soles[0]),
            foot_pose(&soles[1]),
        )?;
        pg.reset_com(
            walk_mpc::lipm::AxisState {
                pos: com.x,
                vel: 0.0,
                acc: 0.0,
            },
            walk_mpc::lipm::AxisState {
                pos: com.y,
                vel: 0.0,
                acc: 0.0,
            },
        )?;
        let reference = *pg.reference();
        let mut me = Self {
            tau: vec![0.0; model.n_actuated()],
            sot,
            pg,
            estimator,
            feet,
            time: 0.0,
            waist_height,
            com_height,
            contact_max_force: 4.0 * model.total_mass() * model.gravity.norm(),
            reference,
            events: Vec::with_capacity(16),
            observations: Vec::with_capacity(64),
            timing: CycleTiming::default(),
            status: Status::Optimal,
            command: VelocityCommand::default(),
            com,
            com_vel: Vector3::zeros(),
            reducer: foot_compliance::ContactReducer::new(settings.landing.reduction)?,
            reduced: foot_compliance::ReducedContacts::default(),
            seeded: [false; 2],
            settings,
        };
        // The four stance contacts of each foot.
        for i in 0..2 {
            me.apply_plan(i, 0.0)?;
        }
        me.events.clear();
        Ok(me)
    }

    /// Sets the walking velocity command (robot frame).
    pub fn set_command(&mut self, c: VelocityCommand) -> Result<(), RoughWalkError> {
        self.command = c;
        self.pg.set_command(c)?;
        Ok(())
    }

    /// One control cycle at time `t`: returns the actuated-joint torques.
    pub fn step(
        &mut self,
        t: f64,
        sensors: &Sensors<'_>,
        ground: &dyn GroundModel,
    ) -> Result<&[f64], RoughWalkError> {
        self.events.clear();
        self.time = t;
        let dt = self.settings.control_period;
        // 1. Base state.
        let t0 = Instant::now();
        let mut normal = [0.0; 2];
        for (i, f) in self.feet.iter_mut().enumerate() {
            let name = &self.settings.frames.sim_feet[i];
            f.force_z = sensors
                .feet
                .iter()
                .filter(|c| &c.foot == name)
                .map(|c| c.total_force_world().z)
                .sum();
            normal[i] = f.force_z;
        }
        match (self.settings.ground_truth_base, sensors.ground_truth) {
            (true, Some((q, v))) => self.estimator.set_state(q, v)?,
            _ => self.estimator.update(
                sensors.encoders,
                sensors.imu,
                normal,
                self.sot.model().gravity,
                dt,
            )?,
        }
        let t1 = Instant::now();
        // 2. Pattern generator, told of the early touchdowns that are due.
        for i in 0..2 {
            if let Some((due, pose)) = self.feet[i].deferred
                && t >= due
            {
                self.feet[i].deferred = None;
                self.pg.touchdown(Touchdown {
                    side: side_of(i),
                    pose,
                })?;
            }
        }
        // The CoM of the last stack cycle, for walk-mpc's state feedback.
        self.pg
            .observe_com([self.com.x, self.com.y], [self.com_vel.x, self.com_vel.y])?;
        self.reference = *self.pg.tick()?;
        let t2 = Instant::now();
        // 3. Foot compliance.
        let swing = match self.reference.support.kind {
            SupportKind::Single { support } => Some(support.other()),
            SupportKind::Double { next_support } => Some(next_support.other()),
            SupportKind::Standing => None,
        };
        for i in 0..2 {
            let side = side_of(i);
            if swing == Some(side)
                && let Some(step) = self
                    .reference
                    .planned_steps()
                    .iter()
                    .find(|s| s.side == side)
            {
                let fp = Footprint {
                    x: step.pose.x,
                    y: step.pose.y,
                    yaw: step.pose.yaw,
                    lift_off_time: step.liftoff_time,
                    touchdown_time: step.touchdown_time,
                };
                let phase = self.feet[i].landing.phase();
                let movable = matches!(
                    phase,
                    LandingPhase::Stance
                        | LandingPhase::Aborted
                        | LandingPhase::SwingToMidpoint
                        | LandingPhase::SwingToTarget
                );
                // A foot landed early is still walk-mpc's swing foot: its step is done.
                if movable
                    && self.feet[i].deferred.is_none()
                    && self.feet[i].scheduled != Some(fp)
                    && fp.touchdown_time > fp.lift_off_time
                {
                    self.feet[i].landing.schedule_step(fp)?;
                    self.feet[i].scheduled = Some(fp);
                }
            }
            // Observed contacts of this foot, in the estimated world frame.
            let sole = self.estimator.sole_pose(i);
            self.observations.clear();
            let name = &self.settings.frames.sim_feet[i];
            // Held only while landing (the stance's reports must not outlive the lift-off).
            let landing = matches!(
                self.feet[i].landing.phase(),
                LandingPhase::SwingToTarget | LandingPhase::SlowDescent | LandingPhase::Complying
            );
            let hold = if landing {
                self.settings.landing_hold
            } else {
                0.0
            };
            let held = &mut self.feet[i].held;
            held.retain(|h| t - h.0 < hold);
            for fc in sensors.feet.iter().filter(|c| &c.foot == name) {
                for p in &fc.points {
                    let near = |h: &(f64, Vector3<f64>, Vector3<f64>)| {
                        (h.1 - p.position_sole).xy().norm() < 0.005
                    };
                    held.retain(|h| !near(h));
                    if held.len() < held.capacity() {
                        held.push((t, p.position_sole, p.force_sole));
                    }
                }
            }
            for h in held.iter() {
                let pt = sole * Point3::from(h.1);
                let f = sole.rotation * h.2;
                self.observations.push(ContactObservation::new(pt, f));
            }
            if !self.seeded[i]
                && self.settings.stance_memory.is_none()
                && matches!(self.reference.support.kind, SupportKind::Standing)
                && self.feet[i].landing.phase() == LandingPhase::Stance
            {
                self.seed_stance(i, &sole)?;
            }
            let compliance = self.settings.compliance;
            let foot = &mut self.feet[i];
            let prev = foot.landing.phase();
            if compliance {
                foot.landing.update(t, &sole, &self.observations, ground)?;
                // A landing announced to walk-mpc at its first contact that is still
                // complying when the held double support runs out ends on what it has (its
                // touchdown releases the hold); with nothing to settle on, the hold ends.
                if let (Announced::Holding(t0), Some(max)) =
                    (foot.announced, self.settings.early_touchdown)
                    && t - t0 > max
                    && !foot.landing.settle(t, &sole)?
                {
                    foot.announced = Announced::Released;
                    self.pg.hold_double_support(false);
                }
            } else {
                // Open loop: no contact is looked at; the foot lands at its planned time.
                foot.landing.update(t, &sole, &[], ground)?;
                let due = foot.scheduled.is_some_and(|fp| t >= fp.touchdown_time);
                if due
                    && matches!(
                        foot.landing.phase(),
                        LandingPhase::SwingToTarget | LandingPhase::SlowDescent
                    )
                {
                    self.land_open_loop(i, t, &sole)?;
                    continue;
                }
            }
            let now = self.feet[i].landing.phase();
            if prev == LandingPhase::Stance && now == LandingPhase::SwingToMidpoint {
                // Stance contacts beyond the landing's own slots (seeded from the sensors).
                self.park_foot_contacts(i);
                let f = &mut self.feet[i];
                f.memory.clear();
                f.slots = [None; STANCE_SLOTS];
                f.owned = false;
                f.announced = Announced::No;
                f.deferred = None;
                f.lift_off = t;
                self.feet[i].first_contact = None;
                self.events.push(ControlEvent::LiftOff { side });
            }
            if now != LandingPhase::Stance {
                self.feet[i].stance_since = f64::INFINITY;
            } else if self.feet[i].stance_since > t {
                self.feet[i].stance_since = t;
            }
            self.apply_plan(i, t)?;
            if self.settings.stance_memory.is_some()
                && self.feet[i].landing.phase() == LandingPhase::Stance
            {
                self.update_stance_support(i, t, sensors)?;
            }
        }
        // The pattern generator's single-support ZMP constraints are on the support that the
        // stack's stance contacts span. Under the rigid stance (the default) that is the
        // whole sole, its four corners; under the sensed stance, the hull of the contact
        // memory of a standing foot that rocks on uneven ground (a steady sole on flat ground
        // is the whole sole). With `short_single_support`, a small landed support's hull too.
        // The rocking hull given to walk-mpc under the rigid stance planned the CoM over a
        // polygon the stack did not hold, and walk-mpc answered with steps up to 40 cm wide:
        // gravel with vision, 2 m, seeds 0-19, 4 walks complete with it against 15 without;
        // rough, seeds 0-9, 1 against 3 (the crate README, eleventh session, measured before
        // the estimator's anchoring changed).
        let rocking_support = self.settings.rigid_stance.is_none();
        for i in 0..2 {
            let side = side_of(i);
            let f = &self.feet[i];
            let hull = f.memory.hull();
            let small = self.settings.short_single_support.is_some()
                && hull.len() >= 3
                && crate::geometry::signed_margin(hull, [0.0, 0.0])
                    < self.settings.small_support_margin;
            let sensed = f.owned
                && f.landing.phase() == LandingPhase::Stance
                && ((rocking_support && f.memory.is_rocking()) || small)
                && hull.len() >= 3;
            if !(sensed && self.pg.set_support_polygon(side, f.memory.hull()).is_ok()) {
                self.pg.clear_support_polygon(side);
            }
        }
        let t3 = Instant::now();
        // 4. Task references.
        let r = &self.reference;
        let c = &r.com;
        self.sot.task_mut::<ComTask>("com")?.set_reference(
            Vector3::new(c.pos[0], c.pos[1], 0.0),
            Vector3::new(c.vel[0], c.vel[1], 0.0),
            Vector3::new(c.acc[0], c.acc[1], 0.0),
        )?;
        let ground_z = 0.5 * (r.feet[0].z + r.feet[1].z);
        let waist = self.sot.task_mut::<FrameTask>("waist")?;
        let mut wr = *waist.reference();
        wr.pose = Se3::new(
            *nalgebra::Rotation3::from_euler_angles(0.0, 0.0, r.waist_yaw).matrix(),
            Vector3::new(c.pos[0], c.pos[1], ground_z + self.waist_height),
        );
        waist.set_reference(wr)?;
        // 5. Stack of tasks.
        let (q, v) = (self.estimator.q(), self.estimator.v());
        let out = self.sot.compute(t, q, v)?;
        self.tau.copy_from_slice(&out.tau);
        self.status = out.status;
        let hqp = out.solve_time;
        self.com = self.sot.data().com;
        self.com_vel = self.sot.data().vcom;
        let t4 = Instant::now();
        self.timing = CycleTiming {
            estimator: t1 - t0,
            pattern_generator: t2 - t1,
            compliance: t3 - t2,
            stack: t4 - t3,
            hqp,
        };
        Ok(&self.tau)
    }

    /// Replaces the initial corner contacts of foot `i` by the support it really stands on
    /// (the hull of the sensed contact points), once, before the first step.
    fn seed_stance(&mut self, i: usize, sole: &Isometry3<f64>) -> Result<(), RoughWalkError> {
        self.reducer
            .reduce(sole, &self.observations, &mut self.reduced)?;
        if self.reduced.vertices.len() < 3 {
            return Ok(());
        }
        self.seeded[i] = true;
        self.park_foot_contacts(i);
        let foot = &self.feet[i];
        let normal = sole.rotation * Vector3::z();
        for (k, v) in self.reduced.vertices.iter().enumerate() {
            let name = foot
                .landing
                .plan()
                .contact_name(foot_compliance::ContactId(k as u8));
            activate_contact(
                &mut self.sot,
                name,
                Vector3::new(v.sole.x, v.sole.y, 0.0),
                normal,
                MaxForce::Constant(f64::INFINITY),
            )?;
        }
        Ok(())
    }

    /// Feeds this tick's reports of foot `i` to its contact memory and makes the stance
    /// contacts the hull of what it remembers: new hull vertices come in with a force ramp
    /// from 0, vertices that left the hull ramp out and are then removed.
    fn update_stance_support(
        &mut self,
        i: usize,
        t: f64,
        sensors: &Sensors<'_>,
    ) -> Result<(), RoughWalkError> {
        let name = &self.settings.frames.sim_feet[i];
        let foot = &mut self.feet[i];
        for fc in sensors.feet.iter().filter(|c| &c.foot == name) {
            for p in &fc.points {
                let ps = p.position_sole;
                foot.memory.observe(t, [ps.x, ps.y, ps.z], p.force_sole.z);
            }
        }
        foot.memory.update(t);
        let hold = foot.memory.settings().hold;
        let merge = 2.0 * foot.memory.settings().merge_radius;
        let ramp = self.settings.contact_ramp;
        let f_max = self.contact_max_force;
        // Release the ramped-out contacts.
        for k in 0..STANCE_SLOTS {
            if let Some((_, Some(r))) = foot.slots[k]
                && t >= r + ramp
            {
                self.sot.park_contact(&foot.slot_names[k])?;
                foot.slots[k] = None;
            }
        }
        let hull_len = foot.memory.support().len();
        if hull_len == 0 {
            return Ok(());
        }
        if !foot.owned {
            if hull_len < 3 && t - foot.stance_since < hold {
                return Ok(());
            }
            // Take over from the landing's (or the initial) contacts at full force.
            self.sot.park_contacts_with_prefix(&foot.contact_prefix);
            foot.owned = true;
            foot.slots = [None; STANCE_SLOTS];
        }
        let mut hull: [[f64; 2]; 2 * crate::support::MAX_REMEMBERED] =
            [[0.0; 2]; 2 * crate::support::MAX_REMEMBERED];
        let n = if let Some(rigid) = &self.settings.rigid_stance {
            // The rigid sole's corners, whatever the memory holds.
            let corners = foot.landing.sole().extremes();
            for (h, e) in hull.iter_mut().zip(corners) {
                *h = [rigid.scale * e.x, rigid.scale * e.y];
            }
            corners.len()
        } else {
            // The hull, thinned to the slots by dropping the vertex of least area.
            let n = hull_len.min(hull.len());
            hull[..n].copy_from_slice(&foot.memory.support()[..n]);
            walk_mpc::geometry::drop_least_area_vertices(&mut hull, n, STANCE_HULL)
        };
        let hull = &hull[..n];
        let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < merge;
        // Vertices that left the hull ramp out.
        for k in 0..STANCE_SLOTS {
            if let Some((p, None)) = foot.slots[k]
                && !hull.iter().any(|&h| near(h, p))
            {
                let c = self.sot.contact_mut(&foot.slot_names[k])?;
                if ramp > 0.0 {
                    c.ramp_max_normal_force(t, ramp, 0.0)?;
                    foot.slots[k] = Some((p, Some(t)));
                } else {
                    self.sot.park_contact(&foot.slot_names[k])?;
                    foot.slots[k] = None;
                }
            }
        }
        // New vertices ramp in (at once when the memory first takes over).
        let first = foot.slots.iter().all(Option::is_none);
        let sole = self.estimator.sole_pose(i);
        let normal = sole.rotation * Vector3::z();
        for &h in hull {
            if foot
                .slots
                .iter()
                .flatten()
                .any(|&(p, r)| r.is_none() && near(h, p))
            {
                continue;
            }
            let Some(k) = foot.slots.iter().position(Option::is_none) else {
                break;
            };
            // A finite maximum from the start, so that a later release ramps down from it
            // (a ramp from an unbounded maximum starts at its target).
            let max = if !first && ramp > 0.0 {
                MaxForce::Ramp {
                    t0: t,
                    duration: ramp,
                    to: f_max,
                }
            } else {
                MaxForce::Constant(f_max)
            };
            activate_contact(
                &mut self.sot,
                &foot.slot_names[k],
                Vector3::new(h[0], h[1], 0.0),
                normal,
                max,
            )?;
            // A rigid sole's corners are held where they entered (the stack's model of a
            // sole rocking on stones then brings it back instead of letting it roll on).
            let feedback = self
                .settings
                .rigid_stance
                .as_ref()
                .map(|r| ContactFeedback {
                    anchor: (sole * Point3::new(h[0], h[1], 0.0)).coords,
                    kp: r.feedback.kp,
                    kd: r.feedback.kd,
                });
            self.sot
                .contact_mut(&foot.slot_names[k])?
                .set_feedback(feedback)?;
            foot.slots[k] = Some((h, None));
        }
        Ok(())
    }

    fn park_foot_contacts(&mut self, i: usize) {
        self.sot
            .park_contacts_with_prefix(&self.feet[i].contact_prefix);
    }

    /// Open-loop landing (`--no-compliance`): the foot is declared supported on its four
    /// corners at the planned time wherever it is.
    fn land_open_loop(
        &mut self,
        i: usize,
        t: f64,
        sole: &Isometry3<f64>,
    ) -> Result<(), RoughWalkError> {
        // Remove whatever the swing had in the stack.
        self.clear_foot_tasks(i)?;
        let name = self.feet[i].sole_frame.clone();
        let landing = FootLanding::new(&name, SoleGeometry::hrp2(), self.settings.landing, sole)?;
        self.feet[i].landing = landing;
        self.apply_plan(i, t)?;
        let record = StepRecord {
            side: side_of(i),
            lift_off: self.feet[i].lift_off,
            first_contact: None,
            touchdown: t,
            case: ContactCase::NoContact,
            contacts: 4,
            pose: *sole,
            planned: self.feet[i].scheduled.take(),
            zmp_margin: f64::NAN,
            aborted: false,
        };
        self.pg.touchdown(Touchdown {
            side: side_of(i),
            pose: foot_pose(sole),
        })?;
        self.events.push(ControlEvent::Touchdown(record));
        Ok(())
    }

    fn clear_foot_tasks(&mut self, i: usize) -> Result<(), RoughWalkError> {
        let foot = &mut self.feet[i];
        if foot.swing_on {
            park_swing(&mut self.sot, &foot.swing_task)?;
            foot.swing_on = false;
        }
        for e in 0..4 {
            if foot.extremes_on[e] {
                self.sot
                    .park_task(foot.landing.plan().extreme_task_name(e))?;
                foot.extremes_on[e] = false;
            }
        }
        self.park_foot_contacts(i);
        Ok(())
    }

    /// Turns foot `i`'s compliance plan into stack contacts and tasks.
    fn apply_plan(&mut self, i: usize, t: f64) -> Result<(), RoughWalkError> {
        let dt = self.settings.control_period;
        let side = side_of(i);
        let foot = &mut self.feet[i];
        let plan = foot.landing.plan();
        for id in plan.contacts_removed.iter() {
            let n = plan.contact_name(*id);
            if self.sot.has_contact(n) {
                self.sot.park_contact(n)?;
            }
        }
        let sole_rot = self.estimator.sole_pose(i).rotation;
        for c in plan.contacts_added.iter() {
            let normal = sole_rot * Vector3::z();
            let max = if t > 0.0 && self.settings.contact_ramp > 0.0 {
                MaxForce::Ramp {
                    t0: t,
                    duration: self.settings.contact_ramp,
                    to: self.contact_max_force,
                }
            } else {
                MaxForce::Constant(f64::INFINITY)
            };
            activate_contact(
                &mut self.sot,
                plan.contact_name(c.id),
                c.sole_point.coords,
                normal,
                max,
            )?;
        }
        // Swing interpolation task (App. A).
        let target = match plan.swing {
            SwingCommand::Off => None,
            SwingCommand::Track(s) => Some(InterpolationTarget {
                pose: to_se3(&s.end_pose),
                velocity: Motion::new(s.end_linear_velocity, s.end_angular_velocity),
                end_time: s.end_time,
            }),
            SwingCommand::Hold(p) => Some(InterpolationTarget {
                pose: to_se3(&p),
                velocity: Motion::zero(),
                end_time: t + 0.2,
            }),
        };
        match target {
            Some(tg) => {
                if !foot.swing_on {
                    self.sot.unpark_task(&foot.swing_task)?;
                    foot.swing_on = true;
                    self.events.push(ControlEvent::Task {
                        side,
                        task: FootTask::Swing,
                        added: true,
                    });
                }
                self.sot
                    .task_mut::<InterpolationTask>(&foot.swing_task)?
                    .set_target(tg)?;
            }
            None => {
                if foot.swing_on {
                    park_swing(&mut self.sot, &foot.swing_task)?;
                    foot.swing_on = false;
                    self.events.push(ControlEvent::Task {
                        side,
                        task: FootTask::Swing,
                        added: false,
                    });
                }
            }
        }
        // Extreme z-tasks (Sec. 3.2).
        for e in plan.extreme_tasks_removed.iter() {
            if foot.extremes_on[*e] {
                let n = plan.extreme_task_name(*e);
                self.sot.park_task(n)?;
                foot.extremes_on[*e] = false;
                self.events.push(ControlEvent::Task {
                    side,
                    task: FootTask::Extreme(*e as u8),
                    added: false,
                });
            }
        }
        for x in plan.extreme_tasks.iter() {
            let n = plan.extreme_task_name(x.extreme);
            if !foot.extremes_on[x.extreme] {
                self.sot.unpark_task(n)?;
                foot.extremes_on[x.extreme] = true;
                foot.extreme_ref[x.extreme] = x.current_z;
                self.events.push(ControlEvent::Task {
                    side,
                    task: FootTask::Extreme(x.extreme as u8),
                    added: true,
                });
            }
            let z = &mut foot.extreme_ref[x.extreme];
            let (zr, vz) = if *z - x.max_descent_speed * dt > x.target_z {
                *z -= x.max_descent_speed * dt;
                (*z, -x.max_descent_speed)
            } else {
                *z = x.target_z;
                (x.target_z, 0.0)
            };
            self.sot
                .task_mut::<VerticalPointTask>(n)?
                .set_reference(zr, vz, 0.0)?;
        }
        // Events.
        if plan.case != ContactCase::NoContact
            && foot.first_contact.is_none()
            && foot.landing.phase() != LandingPhase::Stance
        {
            foot.first_contact = Some(t);
            foot.case = plan.case;
            self.events.push(ControlEvent::FirstContact {
                side,
                case: plan.case,
            });
            let single_on_other = matches!(
                self.reference.support.kind,
                SupportKind::Single { support } if support == side.other()
            );
            if self.settings.early_touchdown.is_some()
                && single_on_other
                && foot.landing.phase() == LandingPhase::Complying
            {
                let sole = self.estimator.sole_pose(i);
                self.pg.touchdown(Touchdown {
                    side,
                    pose: foot_pose(&sole),
                })?;
                self.pg.hold_double_support(true);
                foot.announced = Announced::Holding(t);
            }
        }
        if let Some(f) = plan.fallback
            && plan.reason != foot_compliance::PlanReason::Standing
            && t > 0.0
            && plan.event.is_some()
        {
            self.events
                .push(ControlEvent::Fallback { side, fallback: f });
        }
        match plan.event {
            Some(LandingEvent::Touchdown(ev)) => {
                let record = StepRecord {
                    side,
                    lift_off: foot.lift_off,
                    first_contact: Some(ev.first_contact_time),
                    touchdown: ev.time,
                    case: ev.case,
                    contacts: ev.support_polygon.len(),
                    pose: ev.landed_pose,
                    planned: ev.footprint,
                    zmp_margin: ev.zmp_margin,
                    aborted: false,
                };
                foot.scheduled = None;
                foot.first_contact = None;
                match std::mem::replace(&mut foot.announced, Announced::No) {
                    Announced::Holding(_) => self.pg.hold_double_support(false),
                    Announced::Released => {}
                    Announced::No => match ev.footprint {
                        Some(fp) if self.settings.hold_early_touchdown && fp.touchdown_time > t => {
                            foot.deferred = Some((fp.touchdown_time, foot_pose(&ev.landed_pose)));
                        }
                        _ => self.pg.touchdown(Touchdown {
                            side,
                            pose: foot_pose(&ev.landed_pose),
                        })?,
                    },
                }
                let short = ev.zmp_margin < self.settings.small_support_margin;
                self.pg.set_next_single_support(
                    self.settings.short_single_support.filter(|_| short),
                )?;
                self.events.push(ControlEvent::Touchdown(record));
            }
            Some(LandingEvent::Aborted { time, reason, .. }) => {
                if let Announced::Holding(_) = std::mem::replace(&mut foot.announced, Announced::No)
                {
                    self.pg.hold_double_support(false);
                }
                self.events
                    .push(ControlEvent::LandingAborted { side, time, reason });
            }
            None => {}
        }
        Ok(())
    }

    /// The pattern generator's reference of this cycle.
    pub fn reference(&self) -> &WalkReference {
        &self.reference
    }
    /// Events of the last cycle.
    pub fn events(&self) -> &[ControlEvent] {
        &self.events
    }
    /// Stage timings of the last cycle.
    pub fn timing(&self) -> CycleTiming {
        self.timing
    }
    /// Status of the last HQP solve.
    pub fn status(&self) -> Status {
        self.status
    }
    /// The stack of tasks (tasks, contacts, last output).
    pub fn stack(&self) -> &StackOfTasks {
        &self.sot
    }
    /// The base estimator.
    pub fn estimator(&self) -> &BaseEstimator {
        &self.estimator
    }
    /// Estimated CoM and its velocity of the last cycle.
    pub fn com(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.com, self.com_vel)
    }
    /// CoM height above the feet used by the pattern generator (m).
    pub fn com_height(&self) -> f64 {
        self.com_height
    }
    /// Landing phase of foot `i` (0 left, 1 right).
    pub fn landing_phase(&self, i: usize) -> LandingPhase {
        self.feet[i].landing.phase()
    }
    /// The contact memory of foot `i` (the stance support it remembers).
    pub fn contact_memory(&self, i: usize) -> &ContactMemory {
        &self.feet[i].memory
    }
    /// The compliance plan of foot `i`.
    pub fn landing(&self, i: usize) -> &FootLanding {
        &self.feet[i].landing
    }
    /// The control period (s).
    pub fn control_period(&self) -> f64 {
        self.settings.control_period
    }
    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }
}

/// The maximum normal force a contact comes into the stack with.
#[derive(Clone, Copy, Debug)]
enum MaxForce {
    /// A constant maximum (N; `∞` allowed).
    Constant(f64),
    /// A ramp from 0 at `t0` to `to` over `duration` seconds.
    Ramp { t0: f64, duration: f64, to: f64 },
}

/// Moves the registered contact `name` to `point` (sole frame) with the world `normal` and
/// maximum force `max`, and puts it into the problem. Allocates nothing.
fn activate_contact(
    sot: &mut StackOfTasks,
    name: &str,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    max: MaxForce,
) -> Result<(), RoughWalkError> {
    let c = sot.contact_mut(name)?;
    c.set_point(point)?;
    c.set_normal(normal)?;
    match max {
        MaxForce::Constant(f) => c.set_max_normal_force(f)?,
        MaxForce::Ramp { t0, duration, to } => {
            c.set_max_normal_force(0.0)?;
            c.ramp_max_normal_force(t0, duration, to)?;
        }
    }
    if sot.is_contact_parked(name) {
        sot.unpark_contact(name)?;
    }
    Ok(())
}

/// Takes the swing task out of the problem with its target cleared (as a new task).
fn park_swing(sot: &mut StackOfTasks, name: &str) -> Result<(), RoughWalkError> {
    sot.task_mut::<InterpolationTask>(name)?.clear_target();
    sot.park_task(name)?;
    Ok(())
}
