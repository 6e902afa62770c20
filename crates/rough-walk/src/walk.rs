//! A whole walk: the simulator at 1 kHz, the controller at its rate, the fall detector, the
//! measurements of the summary and the MCAP log.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use foot_compliance::{ContactCase, FallbackGround, FlatGround, LandingPhase};
use nalgebra::{Point3, Vector3};
use sot_dynamics::{Data, Model, ReferenceFrame, algorithm};
use walk_mpc::{Side, VelocityCommand};
use walk_sim::sensors::Encoders;
use walk_sim::sim::{SimSettings, Simulator, SoleCompliance};
use walk_sim::terrain::{Terrain, TerrainSpec};

use crate::controller::{ControlEvent, Controller, ControllerSettings, Sensors, StepRecord};
use crate::error::RoughWalkError;
use crate::geometry::{convex_hull, signed_margin};
use crate::log::{LogFrame, WalkLog};
use crate::vision::{Vision, VisionSettings};

/// When the walk ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// Walk this far (m, along the commanded direction), then stop and stand.
    Distance(f64),
    /// Walk for this long (s), then stop and stand.
    Duration(f64),
}

/// Everything that defines a walk (same settings and seed → the same walk and log bytes).
#[derive(Clone, Debug)]
pub struct WalkSettings {
    /// Robot description (free-flyer URDF with sole, IMU and camera frames).
    pub urdf: PathBuf,
    /// The terrain.
    pub terrain: TerrainSpec,
    /// When to stop.
    pub goal: Goal,
    /// Walking speed (m/s).
    pub speed: f64,
    /// Walking direction relative to the robot's forward axis (degrees, positive left).
    pub direction_deg: f64,
    /// Stereo reconstruction feeding the landing height (off: the blind case).
    pub vision: bool,
    /// Vision settings.
    pub vision_settings: VisionSettings,
    /// Standing time before the command is given (s).
    pub stand_before: f64,
    /// Standing time after the walk stops (s).
    pub stand_after: f64,
    /// Largest simulated time (s); the walk ends as a failure beyond it.
    pub max_time: f64,
    /// The controller.
    pub controller: ControllerSettings,
    /// Simulator friction coefficient.
    pub friction: f64,
    /// Sensor noise seed (the terrain seed is in its spec).
    pub seed: u64,
    /// Leave wall-clock figures out of the log.
    pub deterministic: bool,
    /// MCAP log path.
    pub log: Option<PathBuf>,
    /// Compliance of the simulated soles (HRP-2's rubber sole layer); `None`: rigid soles.
    pub sole_compliance: Option<SoleCompliance>,
    /// Height error of the blind ground model (m): the landings expect the ground this much
    /// above the [`BlindGround`] (positive: the foot meets the ground late, negative: early).
    /// A robustness test of the landing on flat ground; 0 (the paper's blind case) by default.
    pub blind_ground_error: f64,
    /// The flat ground the landings expect without vision, and with vision where the map is
    /// unsure.
    pub blind_ground: BlindGround,
}

/// The flat ground of the blind case (Sec. 4.2: "the foot initially tries to move until
/// reaching the flat ground"), which the landing aims at without vision.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BlindGround {
    /// Flat at the height of the more loaded standing sole, followed step by step: the
    /// pattern generator's horizontal ground placed at the last foothold.
    #[default]
    StanceSole,
    /// The horizontal plane of the soles where the walk began, as the paper's pattern
    /// generator assumes throughout; in the estimator's frame, so its drift shows.
    WalkStart,
}

impl WalkSettings {
    /// The default walk: 3 m forward at 0.2 m/s on `terrain`, HRP-2, vision and compliance on.
    pub fn new(urdf: impl Into<PathBuf>, terrain: TerrainSpec) -> Self {
        Self {
            urdf: urdf.into(),
            terrain,
            goal: Goal::Distance(3.0),
            speed: 0.2,
            direction_deg: 0.0,
            vision: true,
            vision_settings: VisionSettings::default(),
            stand_before: 1.0,
            stand_after: 1.5,
            max_time: 120.0,
            controller: ControllerSettings::default(),
            friction: 0.8,
            seed: 0,
            deterministic: false,
            log: None,
            sole_compliance: Some(SoleCompliance {
                stiffness: 2e5,
                damping: 2e3,
            }),
            blind_ground_error: 0.0,
            blind_ground: BlindGround::StanceSole,
        }
    }

    fn validate(&self) -> Result<(), RoughWalkError> {
        let bad = |what: String| Err(RoughWalkError::InvalidSetting { what });
        if !(self.speed.is_finite() && self.speed >= 0.0 && self.speed <= 1.0) {
            return bad(format!("speed {} m/s (need 0 ≤ v ≤ 1)", self.speed));
        }
        if !self.direction_deg.is_finite() {
            return bad("direction must be finite".into());
        }
        match self.goal {
            Goal::Distance(d) if !(d.is_finite() && d >= 0.0) => {
                return bad(format!("distance {d} m"));
            }
            Goal::Duration(d) if !(d.is_finite() && d >= 0.0) => {
                return bad(format!("duration {d} s"));
            }
            _ => {}
        }
        if !(self.max_time.is_finite() && self.max_time > 0.0) {
            return bad(format!("max time {} s", self.max_time));
        }
        if !(self.blind_ground_error.is_finite() && self.blind_ground_error.abs() <= 0.1) {
            return bad(format!(
                "blind ground error {} m (need |e| ≤ 0.1 m)",
                self.blind_ground_error
            ));
        }
        Ok(())
    }
}

/// Why the walk counts as a fall.
#[derive(Clone, Debug, PartialEq)]
pub enum FallReason {
    /// The base came too close to the ground.
    BaseTooLow {
        /// Base height above the ground below it (m).
        height: f64,
    },
    /// The base tilted beyond the limit.
    Tilt {
        /// Tilt angle (degrees).
        degrees: f64,
    },
    /// A link other than a foot touched the ground.
    LinkContact {
        /// The link.
        link: String,
    },
    /// The walk did not reach its goal in the allowed time.
    Timeout,
}

impl std::fmt::Display for FallReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BaseTooLow { height } => write!(f, "base {height:.3} m above the ground"),
            Self::Tilt { degrees } => write!(f, "base tilted {degrees:.1}°"),
            Self::LinkContact { link } => write!(f, "link {link} touched the ground"),
            Self::Timeout => write!(f, "goal not reached in time"),
        }
    }
}

/// How the walk ended.
#[derive(Clone, Debug, PartialEq)]
pub enum WalkOutcome {
    /// Reached the goal and stood still.
    Completed,
    /// Fell (or timed out).
    Fell {
        /// Simulated time (s).
        time: f64,
        /// Why.
        reason: FallReason,
    },
}

/// A step with the measurements made on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The controller's record.
    pub record: StepRecord,
    /// Peak normal force on the landing foot from lift-off to 0.3 s after touchdown (N): the
    /// collision and the weight the foot then takes on.
    pub peak_impact: f64,
    /// Downward speed of the sole at its first simulated contact after lift-off while it
    /// descends (m/s, ground truth; a rising sole brushing a stone is skipped): what Sec.
    /// 4.2's use of the map lowers.
    pub contact_speed: f64,
    /// Peak normal force on the foot over the [`COLLISION_WINDOW`] after that first contact
    /// (N): the collision itself, before the pattern generator shifts weight onto the foot.
    pub collision_peak: f64,
    /// Tilt of the sole from the horizontal at touchdown (degrees, ground truth): how far the
    /// foot rotated to its support (Fig. 8 (c)).
    pub tilt: f64,
}

/// How long after a foot's first contact its force counts as the collision (s). The soles'
/// compliance (2·10⁵ N/m, 2·10³ N·s/m) passes its transient within a few milliseconds; the
/// weight comes onto the foot only after the touchdown the landing announces (at least
/// `landing_hold`, 50 ms by default, after the first contact).
pub const COLLISION_WINDOW: f64 = 0.03;

/// A swinging foot on its way to its first contact, as ground truth measures it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Collision {
    /// Not lifted off since the walk began.
    None,
    /// Lifted off but still touching the ground.
    Lifting,
    /// Clear of the ground; the sole's last height and its time.
    Airborne { z: f64, t: f64 },
    /// First contact at `start`; `peak` grows until the window has passed.
    Landed { start: f64, speed: f64, peak: f64 },
}

impl StepReport {
    /// 1, 2 or 3 (three or more) contacts at the first contact; 0 without compliance.
    pub fn case_contacts(&self) -> usize {
        match self.record.case {
            ContactCase::NoContact => 0,
            ContactCase::OneContact { .. } => 1,
            ContactCase::TwoContactsThreeDown { .. }
            | ContactCase::TwoContactsTwoDown { .. }
            | ContactCase::TwoContactsOnLine { .. } => 2,
            ContactCase::Supported { .. } => 3,
        }
    }
}

/// Order statistics of a duration sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimeStats {
    /// Median.
    pub median: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// Maximum.
    pub max: Duration,
    /// Sum.
    pub total: Duration,
}

impl TimeStats {
    fn of(samples: &mut [Duration]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        samples.sort_unstable();
        let n = samples.len();
        Self {
            median: samples[n / 2],
            p99: samples[((n as f64 * 0.99) as usize).min(n - 1)],
            max: samples[n - 1],
            total: samples.iter().sum(),
        }
    }
}

/// The summary of a walk.
#[derive(Clone, Debug, PartialEq)]
pub struct WalkReport {
    /// How it ended.
    pub outcome: WalkOutcome,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Distance walked by the base along the commanded direction (m).
    pub distance: f64,
    /// Mean speed while walking (m/s): distance over the time between the command and the stop.
    pub mean_speed: f64,
    /// Steps with their measurements.
    pub steps: Vec<StepReport>,
    /// RMS of the CoM x-y tracking error (true CoM against the pattern generator, m).
    pub com_rms: f64,
    /// Smallest signed distance of the planned ZMP to the actual contact hull (m).
    pub min_zmp_margin: f64,
    /// When it happened (s).
    pub min_zmp_margin_time: f64,
    /// Fraction of control ticks with the planned ZMP at least 1 cm inside the contact hull.
    pub zmp_inside_fraction: f64,
    /// Fraction of control ticks with the measured centre of pressure at least 5 mm inside
    /// the contact hull (ticks with contact).
    pub cop_inside_fraction: f64,
    /// Largest horizontal slip of a supporting foot (m).
    pub max_slip: f64,
    /// Largest distance between the estimated and the true base position (m).
    pub estimator_drift: f64,
    /// How far the joints went beyond the model's position limits, which the simulator does
    /// not enforce and the controller bounds with `ControllerSettings::joint_limit_horizon`.
    pub joint_limit_excess: JointLimitExcess,
    /// Controller time per cycle.
    pub controller: TimeStats,
    /// Per-stage totals: estimator, pattern generator, compliance, stack, HQP, simulator,
    /// vision, logging.
    pub stages: StageTotals,
    /// Wall-clock time of the whole loop (s).
    pub wall_time: f64,
    /// Simulated over wall-clock time.
    pub real_time_factor: f64,
    /// The MCAP log, if written.
    pub log: Option<PathBuf>,
}

/// The largest excursion of a walk's joints beyond the URDF's position limits (ground truth).
/// walk-sim does not stop a joint at its limit; the stack of tasks bounds the joints with
/// `ControllerSettings::joint_limit_horizon` (50 ms by default), a soft bound that a fast
/// recovery may still pass.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointLimitExcess {
    /// The largest excess (rad; 0 when every joint stayed within its limits).
    pub worst: f64,
    /// The joint it happened at (empty when `worst` is 0).
    pub joint: String,
    /// When (s).
    pub time: f64,
    /// Fraction of control ticks with some joint more than [`LIMIT_EXCESS_TOLERANCE`] beyond
    /// its limit.
    pub fraction_beyond: f64,
}

/// Excess beyond a joint limit that [`JointLimitExcess::fraction_beyond`] counts (rad).
pub const LIMIT_EXCESS_TOLERANCE: f64 = 0.01;

/// The collisions of a walk's steps (Sec. 4.2): means and the largest peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collisions {
    /// Mean [`StepReport::contact_speed`] (m/s).
    pub mean_contact_speed: f64,
    /// Mean [`StepReport::collision_peak`] (N).
    pub mean_peak: f64,
    /// Largest [`StepReport::collision_peak`] (N).
    pub max_peak: f64,
}

/// Tilt from which a touchdown counts as a rotated support (degrees; Fig. 8 (c)).
pub const TILTED_TOUCHDOWN: f64 = 3.0;

impl WalkReport {
    /// How many steps touched down on a sole tilted by [`TILTED_TOUCHDOWN`] or more.
    pub fn tilted_touchdowns(&self) -> usize {
        self.steps
            .iter()
            .filter(|s| s.tilt >= TILTED_TOUCHDOWN)
            .count()
    }

    /// The collisions of the first `n` steps (all of them when the walk took fewer); `None`
    /// without a step. Two walks of one terrain, one blind and one seeing, compare over the
    /// steps both took: `a.collisions(a.steps.len().min(b.steps.len()))`.
    pub fn collisions(&self, n: usize) -> Option<Collisions> {
        Collisions::of(&self.steps[..n.min(self.steps.len())])
    }
}

impl Collisions {
    /// The collisions of `steps`; `None` without a step.
    pub fn of(steps: &[StepReport]) -> Option<Self> {
        if steps.is_empty() {
            return None;
        }
        let k = steps.len() as f64;
        Some(Self {
            mean_contact_speed: steps.iter().map(|s| s.contact_speed).sum::<f64>() / k,
            mean_peak: steps.iter().map(|s| s.collision_peak).sum::<f64>() / k,
            max_peak: steps.iter().map(|s| s.collision_peak).fold(0.0, f64::max),
        })
    }
}

/// Wall-clock totals per component of the loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTotals {
    /// Base estimator.
    pub estimator: Duration,
    /// Pattern generator.
    pub pattern_generator: Duration,
    /// Foot compliance.
    pub compliance: Duration,
    /// Stack of tasks (including the HQP).
    pub stack: Duration,
    /// HQP solver alone.
    pub hqp: Duration,
    /// Simulator steps.
    pub simulator: Duration,
    /// Vision on the loop's thread: submitting captures, waiting for the worker's frames,
    /// ICP and fusion (all of vision when `VisionSettings::latency` is 0).
    pub vision: Duration,
    /// MCAP logging.
    pub logging: Duration,
    /// Vision's parts: rendering and stereo (ELAS, depth, filter), on the worker thread when
    /// the latency is positive, then ICP and fusion.
    pub vision_parts: [Duration; 3],
    /// Vision frames fused.
    pub vision_frames: u64,
}

/// What the progress callback sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Simulated time (s).
    pub sim_time: f64,
    /// Distance walked (m).
    pub distance: f64,
    /// Simulated over wall-clock time so far.
    pub real_time_factor: f64,
    /// Steps so far.
    pub steps: usize,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Stage {
    Standing,
    Walking,
    Stopping { since: f64 },
}

/// A walk in progress.
pub struct Walk {
    settings: WalkSettings,
    sim: Simulator,
    controller: Controller,
    truth: Data,
    enc: Encoders,
    flat: FlatGround,
    vision: Option<Vision>,
    log: Option<WalkLog>,
    stage: Stage,
    start_xy: Vector3<f64>,
    direction: Vector3<f64>,
    walk_start: f64,
    walk_end: Option<f64>,
    steps: Vec<StepReport>,
    peak: [f64; 2],
    peak_until: [f64; 2],
    pending: [Option<usize>; 2],
    collision: [Collision; 2],
    com_err_sq: f64,
    com_samples: usize,
    min_zmp_margin: f64,
    min_zmp_margin_time: f64,
    zmp_ok: usize,
    cop_ok: usize,
    cop_ticks: usize,
    slip_anchor: [Option<Vector3<f64>>; 2],
    max_slip: f64,
    drift: f64,
    /// Bounded joints: (model joint, q index, lower, upper).
    limited: Vec<(usize, usize, f64, f64)>,
    /// Largest excess beyond a limit: (rad, model joint, time).
    limit_worst: (f64, usize, f64),
    /// Control ticks with some joint more than [`LIMIT_EXCESS_TOLERANCE`] beyond its limit.
    limit_ticks: usize,
    cycle_times: Vec<Duration>,
    stages: StageTotals,
    wall: Instant,
    foot_joints: Vec<usize>,
    /// The torques of the last control cycle (held between cycles).
    tau: Vec<f64>,
    hull_pts: Vec<[f64; 2]>,
    hull: Vec<[f64; 2]>,
    sole_frames: [usize; 2],
    outcome: Option<WalkOutcome>,
}

impl Walk {
    /// Sets the walk up: terrain, robot standing in half-sitting on it, controller, vision and log.
    pub fn new(settings: WalkSettings) -> Result<Self, RoughWalkError> {
        settings.validate()?;
        let terrain = Terrain::new(&settings.terrain)?;
        let mut sim_settings = SimSettings::default()
            .friction(settings.friction)
            .sole_compliance(settings.sole_compliance);
        sim_settings.noise.seed = settings.seed;
        let mut sim = Simulator::from_urdf(&settings.urdf, terrain, sim_settings)?;
        let q_ref = walk_sim::standing::half_sitting(sim.model());
        let nv = sim.model().nv;
        let mut q_start = q_ref.clone();
        {
            let m = sim.model();
            let sole = |n: &str| {
                m.frame_id(n)
                    .ok_or_else(|| RoughWalkError::MissingFrame(n.into()))
            };
            let soles = [
                sole(&settings.controller.frames.soles[0])?,
                sole(&settings.controller.frames.soles[1])?,
            ];
            stand_on_terrain(m, sim.terrain(), &mut q_start, soles)?;
        }
        sim.set_state(&q_start, &vec![0.0; nv])?;
        sim.place_on_ground()?;
        let q0 = sim.q().as_slice().to_vec();
        let v0 = sim.v().as_slice().to_vec();
        let controller =
            Controller::new(sim.model(), &q0, &v0, &q_ref, settings.controller.clone())?;
        let model = sim.model().clone();
        let sole_frames = [
            model
                .frame_id(&settings.controller.frames.soles[0])
                .ok_or_else(|| {
                    RoughWalkError::MissingFrame(settings.controller.frames.soles[0].clone())
                })?,
            model
                .frame_id(&settings.controller.frames.soles[1])
                .ok_or_else(|| {
                    RoughWalkError::MissingFrame(settings.controller.frames.soles[1].clone())
                })?,
        ];
        // The feet and the ankle links above them (their boxes come within millimetres of
        // stones under the sole) do not count as a fall.
        let foot_joints = sole_frames
            .iter()
            .flat_map(|&f| {
                let j = model.frames()[f].parent_joint;
                [j, model.parent(j)]
            })
            .collect();
        // The joints with position limits (1-DoF joints with a finite bound).
        let limited = (1..model.njoints())
            .filter_map(|j| {
                let (lower, upper) = model.position_limits(j)?;
                (lower.is_finite() || upper.is_finite()).then(|| (j, model.idx_q(j), lower, upper))
            })
            .collect();
        let dir = settings.direction_deg.to_radians();
        let vision = if settings.vision {
            Some(Vision::new(&settings.vision_settings, &sim)?)
        } else {
            None
        };
        let log = match &settings.log {
            Some(p) => Some(WalkLog::create(p, &settings, &model, sim.terrain())?),
            None => None,
        };
        let enc = sim.encoders();
        Ok(Self {
            truth: Data::new(&model),
            enc,
            flat: FlatGround::new(
                controller
                    .estimator()
                    .sole_pose(0)
                    .translation
                    .z
                    .min(controller.estimator().sole_pose(1).translation.z)
                    + settings.blind_ground_error,
            ),
            vision,
            log,
            stage: Stage::Standing,
            start_xy: Vector3::new(q0[0], q0[1], 0.0),
            direction: Vector3::new(dir.cos(), dir.sin(), 0.0),
            walk_start: settings.stand_before,
            walk_end: None,
            steps: Vec::new(),
            peak: [0.0; 2],
            peak_until: [f64::INFINITY; 2],
            pending: [None; 2],
            collision: [Collision::None; 2],
            com_err_sq: 0.0,
            com_samples: 0,
            min_zmp_margin: f64::INFINITY,
            min_zmp_margin_time: 0.0,
            zmp_ok: 0,
            cop_ok: 0,
            cop_ticks: 0,
            slip_anchor: [None; 2],
            max_slip: 0.0,
            drift: 0.0,
            limited,
            limit_worst: (0.0, 0, 0.0),
            limit_ticks: 0,
            cycle_times: Vec::with_capacity(200_000),
            stages: StageTotals::default(),
            wall: Instant::now(),
            foot_joints,
            tau: vec![0.0; sim.n_actuated()],
            hull_pts: Vec::with_capacity(512),
            hull: Vec::with_capacity(3 * 512), // sort buffer + hull scratch
            sole_frames,
            outcome: None,
            sim,
            controller,
            settings,
        })
    }

    /// The simulator.
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }
    /// The stereo reconstruction, when the walk has vision.
    pub fn vision(&self) -> Option<&Vision> {
        self.vision.as_ref()
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    /// The outcome, once the walk has ended.
    pub fn outcome(&self) -> Option<&WalkOutcome> {
        self.outcome.as_ref()
    }

    fn distance(&self) -> f64 {
        let q = self.sim.q();
        (Vector3::new(q[0], q[1], 0.0) - self.start_xy).dot(&self.direction)
    }

    /// Progress so far.
    pub fn progress(&self) -> Progress {
        let wall = self.wall.elapsed().as_secs_f64();
        Progress {
            sim_time: self.sim.time(),
            distance: self.distance(),
            real_time_factor: if wall > 0.0 {
                self.sim.time() / wall
            } else {
                0.0
            },
            steps: self.steps.len(),
        }
    }

    /// Advances by one simulator step (1 ms); returns the outcome once the walk has ended.
    pub fn step(&mut self) -> Result<Option<&WalkOutcome>, RoughWalkError> {
        if self.outcome.is_some() {
            return Ok(self.outcome.as_ref());
        }
        let t = self.sim.time();
        let dt_sim = self.sim.settings().dt;
        let period = self.controller.control_period();
        let control_tick = ((t / period) - (t / period).round()).abs() * period < 0.25 * dt_sim;
        self.update_stage(t)?;
        // Vision (its own rate), once the controller has run: the camera pose comes from the
        // stack's kinematics of the estimated state, which do not exist before the first cycle
        // (a frame fused then lands metres off and stays in the map).
        if let Some(v) = &mut self.vision
            && !self.cycle_times.is_empty()
        {
            let tv = Instant::now();
            let frame = v.maybe_capture(&self.sim, &self.controller)?;
            self.stages.vision += tv.elapsed();
            let captured = frame.is_some();
            if let (Some(frame), Some(log)) = (frame, &mut self.log) {
                let tl = Instant::now();
                log.vision(t, &frame)?;
                self.stages.logging += tl.elapsed();
            }
            if captured && let Some(log) = &mut self.log {
                let tl = Instant::now();
                let c = self.controller.com().0;
                log.reconstruction(t, v.ground(), [c.x, c.y])?;
                self.stages.logging += tl.elapsed();
            }
        }
        if control_tick {
            let tc = Instant::now();
            // The blind ground model follows the standing sole, or stays where the walk began.
            if self.settings.blind_ground == BlindGround::StanceSole {
                self.follow_stance_sole();
            }
            self.sim.read_encoders(&mut self.enc);
            let imu = self.sim.imu().ok_or_else(|| {
                RoughWalkError::MissingFrame(self.settings.controller.frames.imu.clone())
            })?;
            let (q, v) = (self.sim.q().as_slice(), self.sim.v().as_slice());
            let sensors = Sensors {
                encoders: &self.enc,
                imu: &imu,
                feet: self.sim.foot_contacts(),
                ground_truth: Some((q, v)),
            };
            // With vision, the map where it is sure and the blind model elsewhere (the
            // ground a foot can reach early is below the camera's view).
            let tau = match &self.vision {
                Some(v) if self.settings.controller.compliance => {
                    let ground = FallbackGround {
                        primary: v.ground(),
                        fallback: &self.flat,
                        min_confidence: self.settings.controller.landing.swing.min_confidence,
                    };
                    self.controller.step(t, &sensors, &ground)?
                }
                _ => self.controller.step(t, &sensors, &self.flat)?,
            };
            self.tau.clear();
            self.tau.extend_from_slice(tau);
            let elapsed = tc.elapsed();
            self.cycle_times.push(elapsed);
            let tm = self.controller.timing();
            self.stages.estimator += tm.estimator;
            self.stages.pattern_generator += tm.pattern_generator;
            self.stages.compliance += tm.compliance;
            self.stages.stack += tm.stack;
            self.stages.hqp += tm.hqp;
            self.handle_events(t);
            let ts = Instant::now();
            self.sim.step(&self.tau)?;
            self.stages.simulator += ts.elapsed();
        } else {
            // Between control ticks the last torques are held.
            let ts = Instant::now();
            self.sim.step(&self.tau)?;
            self.stages.simulator += ts.elapsed();
        }
        self.measure(control_tick)?;
        if let Some(log) = &mut self.log {
            let tl = Instant::now();
            let frame = LogFrame {
                sim: &self.sim,
                controller: &self.controller,
                truth: &self.truth,
                hull: &self.hull,
            };
            log.tick(t + dt_sim, &frame, self.settings.deterministic)?;
            self.stages.logging += tl.elapsed();
        }
        if let Some(reason) = self.detect_fall() {
            self.outcome = Some(WalkOutcome::Fell {
                time: self.sim.time(),
                reason,
            });
        } else if self.sim.time() > self.settings.max_time {
            self.outcome = Some(WalkOutcome::Fell {
                time: self.sim.time(),
                reason: FallReason::Timeout,
            });
        }
        if let (Some(o), Some(log)) = (&self.outcome, &mut self.log) {
            log.outcome(self.sim.time(), o)?;
        }
        Ok(self.outcome.as_ref())
    }

    fn update_stage(&mut self, t: f64) -> Result<(), RoughWalkError> {
        match self.stage {
            Stage::Standing if t >= self.walk_start => {
                let d = self.settings.direction_deg.to_radians();
                let s = self.settings.speed;
                let goal_zero = match self.settings.goal {
                    Goal::Distance(m) => m <= 0.0,
                    Goal::Duration(x) => x <= 0.0,
                };
                if s > 0.0 && !goal_zero {
                    self.controller.set_command(VelocityCommand::new(
                        s * d.cos(),
                        s * d.sin(),
                        0.0,
                    ))?;
                    self.stage = Stage::Walking;
                } else {
                    self.stage = Stage::Stopping { since: t };
                    self.walk_end = Some(t);
                }
            }
            Stage::Walking => {
                let done = match self.settings.goal {
                    Goal::Distance(m) => {
                        // Stop early enough that the stopping steps land near the goal.
                        self.distance()
                            + 0.5
                                * self.settings.speed
                                * self.controller.settings().walk.step_period()
                            >= m
                    }
                    Goal::Duration(s) => t >= self.walk_start + s,
                };
                if done {
                    self.controller.set_command(VelocityCommand::default())?;
                    self.stage = Stage::Stopping { since: t };
                    self.walk_end = Some(t);
                }
            }
            Stage::Stopping { since } => {
                let standing = matches!(
                    self.controller.reference().support.kind,
                    walk_mpc::SupportKind::Standing
                );
                if standing && t >= since + self.settings.stand_after {
                    self.outcome = Some(WalkOutcome::Completed);
                }
            }
            Stage::Standing => {}
        }
        Ok(())
    }

    fn handle_events(&mut self, t: f64) {
        for e in self.controller.events() {
            match e {
                ControlEvent::LiftOff { side } => {
                    let i = side.index();
                    self.peak[i] = 0.0;
                    self.peak_until[i] = f64::INFINITY;
                    self.slip_anchor[i] = None;
                    self.collision[i] = Collision::Lifting;
                    self.pending[i] = None;
                }
                ControlEvent::Touchdown(r) => {
                    let i = r.side.index();
                    let (contact_speed, collision_peak) = match self.collision[i] {
                        Collision::Landed { speed, peak, .. } => (speed, peak),
                        _ => (0.0, 0.0),
                    };
                    // The sole's z axis against the world's (the last measured placement).
                    let up = self.truth.o_m_f[self.sole_frames[i]].rotation[(2, 2)];
                    self.steps.push(StepReport {
                        record: *r,
                        peak_impact: self.peak[i],
                        contact_speed,
                        collision_peak,
                        tilt: up.clamp(-1.0, 1.0).acos().to_degrees(),
                    });
                    self.pending[i] = Some(self.steps.len() - 1);
                    self.peak_until[i] = t + 0.3;
                }
                _ => {}
            }
        }
        if let Some(log) = &mut self.log {
            log.events(t, self.controller.events());
        }
    }

    /// [`BlindGround::StanceSole`]: the blind ground at the height of the more loaded
    /// standing sole, once it carries more than 50 N (plus the error of a robustness test).
    /// A landing foot is not a standing one: the impact on an obstacle loads it more than the
    /// stance foot, and the ground it was complying towards would jump to the obstacle's top.
    fn follow_stance_sole(&mut self) {
        let mut load = [0.0; 2];
        for (i, n) in self.settings.controller.frames.sim_feet.iter().enumerate() {
            if self.controller.landing_phase(i) != LandingPhase::Stance {
                continue;
            }
            load[i] = self
                .sim
                .foot_contacts()
                .iter()
                .filter(|c| &c.foot == n)
                .map(|c| c.total_force_world().z)
                .sum();
        }
        let support = if load[0] >= load[1] { 0 } else { 1 };
        if load[support] > 50.0 {
            self.flat.height = self.controller.estimator().sole_pose(support).translation.z
                + self.settings.blind_ground_error;
        }
    }

    fn measure(&mut self, control_tick: bool) -> Result<(), RoughWalkError> {
        let t = self.sim.time();
        let model: &Model = self.sim.model();
        algorithm::forward_kinematics_placements(model, &mut self.truth, self.sim.q().as_slice())?;
        algorithm::update_frame_placements(model, &mut self.truth);
        let com = algorithm::center_of_mass(model, &mut self.truth, self.sim.q().as_slice(), None)?;
        // Feet forces, impacts, slip.
        let names = &self.settings.controller.frames.sim_feet;
        self.hull_pts.clear();
        let (mut fz_sum, mut cop) = (0.0, Vector3::zeros());
        for (i, name) in names.iter().enumerate() {
            let fc = self.sim.foot_contacts().iter().find(|c| &c.foot == name);
            let fz: f64 = fc.map_or(0.0, |fc| fc.points.iter().map(|p| p.force_world.z).sum());
            let z_now = self.truth.o_m_f[self.sole_frames[i]].translation.z;
            self.collision[i] = match self.collision[i] {
                Collision::Lifting | Collision::Airborne { .. } if fz <= 0.0 => {
                    Collision::Airborne { z: z_now, t }
                }
                Collision::Airborne { z, t: t0 } => {
                    let speed = (z - z_now) / (t - t0).max(f64::EPSILON);
                    if speed > 0.0 {
                        Collision::Landed {
                            start: t,
                            speed,
                            peak: fz,
                        }
                    } else {
                        // A rising sole brushing a stone is not its landing.
                        Collision::Airborne { z: z_now, t }
                    }
                }
                Collision::Landed { start, speed, peak } if t <= start + COLLISION_WINDOW => {
                    if let Some(k) = self.pending[i] {
                        self.steps[k].collision_peak = self.steps[k].collision_peak.max(fz);
                    }
                    Collision::Landed {
                        start,
                        speed,
                        peak: peak.max(fz),
                    }
                }
                c => c,
            };
            let Some(fc) = fc else {
                continue;
            };
            if t <= self.peak_until[i] {
                self.peak[i] = self.peak[i].max(fz);
                if let Some(k) = self.pending[i] {
                    self.steps[k].peak_impact = self.steps[k].peak_impact.max(fz);
                }
            } else {
                self.pending[i] = None;
            }
            for p in &fc.points {
                self.hull_pts.push([p.position_world.x, p.position_world.y]);
                fz_sum += p.force_world.z;
                cop += p.position_world * p.force_world.z;
            }
            let sole = self.truth.o_m_f[self.sole_frames[i]].translation;
            let supported = fz > 50.0
                && self.controller.landing_phase(i) == foot_compliance::LandingPhase::Stance;
            if supported {
                let a = *self.slip_anchor[i].get_or_insert(sole);
                let d = Vector3::new(sole.x - a.x, sole.y - a.y, 0.0).norm();
                self.max_slip = self.max_slip.max(d);
            } else {
                self.slip_anchor[i] = None;
            }
        }
        convex_hull(&self.hull_pts, &mut self.hull);
        if control_tick && self.hull.len() >= 3 && fz_sum > 1.0 {
            let r = self.controller.reference();
            let m = signed_margin(&self.hull, [r.zmp[0], r.zmp[1]]);
            if m < self.min_zmp_margin {
                self.min_zmp_margin = m;
                self.min_zmp_margin_time = t;
            }
            if m >= 0.01 {
                self.zmp_ok += 1;
            }
            let c = cop / fz_sum;
            self.cop_ticks += 1;
            if signed_margin(&self.hull, [c.x, c.y]) >= 0.005 {
                self.cop_ok += 1;
            }
        }
        if control_tick && self.stage != Stage::Standing {
            let r = self.controller.reference();
            let e = (com.x - r.com.pos[0]).powi(2) + (com.y - r.com.pos[1]).powi(2);
            self.com_err_sq += e;
            self.com_samples += 1;
        }
        let est = self.controller.estimator().position();
        let q = self.sim.q();
        self.drift = self
            .drift
            .max((est - Vector3::new(q[0], q[1], q[2])).norm());
        if control_tick {
            let mut beyond = false;
            for &(j, iq, lower, upper) in &self.limited {
                let excess = (lower - q[iq]).max(q[iq] - upper);
                beyond |= excess > LIMIT_EXCESS_TOLERANCE;
                if excess > self.limit_worst.0 {
                    self.limit_worst = (excess, j, t);
                }
            }
            self.limit_ticks += usize::from(beyond);
        }
        Ok(())
    }

    fn detect_fall(&self) -> Option<FallReason> {
        let b = self.sim.base_pose();
        let ground = self.sim.terrain().height(b.position.x, b.position.y);
        let h = b.position.z - ground;
        if h < 0.45 {
            return Some(FallReason::BaseTooLow { height: h });
        }
        let up = b.orientation * Vector3::z();
        let tilt = up.z.clamp(-1.0, 1.0).acos().to_degrees();
        if tilt > 35.0 {
            return Some(FallReason::Tilt { degrees: tilt });
        }
        if self.sim.steps().is_multiple_of(10) {
            let model = self.sim.model();
            for g in model.collisions() {
                if self.foot_joints.contains(&g.parent_joint) {
                    continue;
                }
                if let sot_dynamics::Shape::Box { half_extents } = g.shape {
                    let pose = self.truth.o_m_i[g.parent_joint].mul(&g.placement);
                    for k in 0..8 {
                        let s = |b: usize| if k & (1 << b) != 0 { 1.0 } else { -1.0 };
                        let p = pose.act_point(&Vector3::new(
                            s(0) * half_extents.x,
                            s(1) * half_extents.y,
                            s(2) * half_extents.z,
                        ));
                        if p.z < self.sim.terrain().z_max().max(0.0) + 0.01
                            && p.z - self.sim.terrain().height(p.x, p.y) < 0.002
                        {
                            return Some(FallReason::LinkContact {
                                link: g.link.clone(),
                            });
                        }
                    }
                }
            }
        }
        None
    }

    /// Runs to the end, calling `progress` about every 0.1 s of simulated time.
    pub fn run(
        mut self,
        mut progress: impl FnMut(&Progress),
    ) -> Result<WalkReport, RoughWalkError> {
        self.wall = Instant::now();
        let mut next = 0.0;
        while self.step()?.is_none() {
            if self.sim.time() >= next {
                progress(&self.progress());
                next += 0.1;
            }
        }
        progress(&self.progress());
        self.finish()
    }

    /// Ends the walk (closing the log) and returns its report.
    pub fn finish(mut self) -> Result<WalkReport, RoughWalkError> {
        let wall = self.wall.elapsed().as_secs_f64();
        let outcome = self.outcome.clone().unwrap_or(WalkOutcome::Fell {
            time: self.sim.time(),
            reason: FallReason::Timeout,
        });
        let distance = self.distance();
        let walk_time = self.walk_end.unwrap_or(self.sim.time()) - self.walk_start;
        let log = self.settings.log.clone();
        if let Some(v) = &self.vision {
            self.stages.vision_parts = v.timing;
            self.stages.vision_frames = v.frames();
        }
        if let Some(l) = self.log.take() {
            let tl = Instant::now();
            l.close()?;
            self.stages.logging += tl.elapsed();
        }
        Ok(WalkReport {
            outcome,
            sim_time: self.sim.time(),
            distance,
            mean_speed: if walk_time > 0.0 {
                distance / walk_time
            } else {
                0.0
            },
            steps: self.steps,
            com_rms: if self.com_samples > 0 {
                (self.com_err_sq / self.com_samples as f64).sqrt()
            } else {
                0.0
            },
            min_zmp_margin: self.min_zmp_margin,
            min_zmp_margin_time: self.min_zmp_margin_time,
            zmp_inside_fraction: if self.cop_ticks > 0 {
                self.zmp_ok as f64 / self.cop_ticks as f64
            } else {
                0.0
            },
            cop_inside_fraction: if self.cop_ticks > 0 {
                self.cop_ok as f64 / self.cop_ticks as f64
            } else {
                0.0
            },
            max_slip: self.max_slip,
            estimator_drift: self.drift,
            joint_limit_excess: JointLimitExcess {
                worst: self.limit_worst.0,
                joint: if self.limit_worst.0 > 0.0 {
                    self.sim.model().joint_names()[self.limit_worst.1].clone()
                } else {
                    String::new()
                },
                time: self.limit_worst.2,
                // One cycle time per control tick.
                fraction_beyond: if self.cycle_times.is_empty() {
                    0.0
                } else {
                    self.limit_ticks as f64 / self.cycle_times.len() as f64
                },
            },
            controller: TimeStats::of(&mut self.cycle_times),
            stages: self.stages,
            wall_time: wall,
            real_time_factor: if wall > 0.0 {
                self.sim.time() / wall
            } else {
                0.0
            },
            log,
        })
    }
}

/// Bends the legs of the standing configuration `q` so that each sole lies on the terrain
/// under it: at the highest ground point under the sole (relative to the other foot) and, where
/// the ground is locally planar (plane fit residual below 4 mm), tilted to its plane. Damped
/// Gauss–Newton on each leg's joints with the base fixed; the caller then puts the robot on the
/// ground.
pub fn stand_on_terrain(
    model: &Model,
    terrain: &Terrain,
    q: &mut [f64],
    soles: [usize; 2],
) -> Result<(), RoughWalkError> {
    use nalgebra::{DMatrix, Matrix3, Matrix6, UnitQuaternion, Vector6};
    use sot_dynamics::spatial::log3;
    let mut data = Data::new(model);
    let v = vec![0.0; model.nv];
    algorithm::compute_all_terms(model, &mut data, q, &v)?;
    let mut targets = [(Vector3::zeros(), Matrix3::identity()); 2];
    let mut heights = [0.0; 2];
    for i in 0..2 {
        let s = data.o_m_f[soles[i]];
        // Sample the ground under the sole (24 × 13.6 cm) on a 9 × 9 grid; fit z = a + b x + c y.
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = Vector3::zeros();
        let mut pts = Vec::with_capacity(81);
        let mut zmax = f64::NEG_INFINITY;
        for a in -4..=4 {
            for b in -4..=4 {
                let p = s.act_point(&Vector3::new(
                    0.12 * a as f64 / 4.0,
                    0.068 * b as f64 / 4.0,
                    0.0,
                ));
                let h = terrain.height(p.x, p.y);
                zmax = zmax.max(h);
                let row = Vector3::new(1.0, p.x, p.y);
                ata += row * row.transpose();
                atb += row * h;
                pts.push((row, h));
            }
        }
        heights[i] = zmax;
        let coef = ata.lu().solve(&atb).unwrap_or(Vector3::new(zmax, 0.0, 0.0));
        let rms = (pts
            .iter()
            .map(|(r, h)| (r.dot(&coef) - h).powi(2))
            .sum::<f64>()
            / pts.len() as f64)
            .sqrt();
        let n = if rms < 0.004 {
            Vector3::new(-coef.y, -coef.z, 1.0).normalize()
        } else {
            Vector3::z()
        };
        let tilt = UnitQuaternion::rotation_between(&Vector3::z(), &n)
            .unwrap_or_else(UnitQuaternion::identity);
        targets[i] = (
            s.translation,
            tilt.to_rotation_matrix().into_inner() * s.rotation,
        );
    }
    let top = heights[0].max(heights[1]);
    for i in 0..2 {
        targets[i].0.z += heights[i] - top;
    }
    let mut jac = DMatrix::zeros(6, model.nv);
    for _ in 0..30 {
        algorithm::compute_all_terms(model, &mut data, q, &v)?;
        let mut worst: f64 = 0.0;
        for i in 0..2 {
            let s = data.o_m_f[soles[i]];
            let mut e = Vector6::zeros();
            e.fixed_rows_mut::<3>(0)
                .copy_from(&(s.translation - targets[i].0));
            e.fixed_rows_mut::<3>(3)
                .copy_from(&log3(&(s.rotation * targets[i].1.transpose())));
            worst = worst.max(e.norm());
            algorithm::frame_jacobian(
                model,
                &data,
                soles[i],
                ReferenceFrame::LocalWorldAligned,
                &mut jac,
            )?;
            let joint = model.frames()[soles[i]].parent_joint;
            let dofs: Vec<(usize, usize)> = model
                .supports(joint)
                .iter()
                .map(|&j| (model.idx_v(j), model.idx_q(j)))
                .filter(|&(k, _)| k >= 6)
                .collect();
            if dofs.len() != 6 {
                return Ok(()); // not a six-joint leg: leave the posture as it is
            }
            let mut jl = Matrix6::zeros();
            for (c, &(k, _)) in dofs.iter().enumerate() {
                for r in 0..6 {
                    jl[(r, c)] = jac[(r, k)];
                }
            }
            let damped = jl.transpose() * jl + Matrix6::identity() * 1e-8;
            let dq = damped
                .lu()
                .solve(&(jl.transpose() * (-e)))
                .unwrap_or_else(Vector6::zeros);
            for (c, &(_, iq)) in dofs.iter().enumerate() {
                q[iq] += dq[c];
            }
        }
        if worst < 1e-9 {
            break;
        }
    }
    Ok(())
}

/// The foot a [`Side`] names, as an index (0 left, 1 right).
pub fn foot_index(side: Side) -> usize {
    side.index()
}

#[allow(dead_code)]
fn point(v: Vector3<f64>) -> Point3<f64> {
    Point3::from(v)
}
