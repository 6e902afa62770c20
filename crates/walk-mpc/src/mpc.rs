//! The Herdt-2010 walking MPC: QP construction (cost 13, constraints 16 and reachability),
//! the gait state machine (touchdown-driven support switches, start and stop) and the
//! control-rate interpolation.

use crate::config::{TouchdownMode, VelocityCommand, WalkConfig};
use crate::error::WalkError;
use crate::geometry::{
    FootPose, HalfPlane, Side, convex_hull, double_support_edges, drop_least_area_vertices,
    polygon_area, polygon_edges,
};
use crate::lipm::{AxisState, Prediction, dot3};
use crate::qp::{QpOutcome, QpProblem, QpSolver, QpStatus, SizedQpSolver};
use crate::solver::MpcSolver;
use crate::{PatternGenerator, Touchdown};

/// Number of footsteps that are optimisation variables (m of the paper).
pub const STEPS: usize = 2;
/// Rows per ZMP sample (edges of the sole or of the double-support quadrilateral).
pub const ZMP_ROWS: usize = 4;
const EPS: f64 = 1e-9;

/// Support phase as seen by the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SupportKind {
    /// One foot on the ground.
    Single {
        /// The supporting foot (the other one swings).
        support: Side,
    },
    /// Both feet on the ground while walking (after a touchdown, or before the first step).
    Double {
        /// The foot that supports alone after the coming lift-off.
        next_support: Side,
    },
    /// Both feet on the ground, no step planned (start or end of a walk).
    Standing,
}

/// The current phase and how far into it the walk is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportPhase {
    /// Which feet support.
    pub kind: SupportKind,
    /// Time since the phase began (s).
    pub time_in_phase: f64,
    /// Planned duration (s); `None` while standing. A late touchdown makes `time_in_phase`
    /// exceed it.
    pub duration: Option<f64>,
}

/// A footstep the MPC plans: where and when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedStep {
    /// Which foot.
    pub side: Side,
    /// Landing pose (z: height of the current support foot; the MPC is planar).
    pub pose: FootPose,
    /// Planned (or, for the swinging foot, actual) lift-off time (s).
    pub liftoff_time: f64,
    /// Planned touchdown time (s).
    pub touchdown_time: f64,
}

impl Default for PlannedStep {
    /// A placeholder (entries beyond [`WalkReference::n_steps`] are not planned steps).
    fn default() -> Self {
        PlannedStep {
            side: Side::Left,
            pose: FootPose::default(),
            liftoff_time: 0.0,
            touchdown_time: 0.0,
        }
    }
}

/// Whether the command was used as given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CommandStatus {
    /// Within the step limits.
    Accepted,
    /// Beyond the step limits: `applied` is the command used instead.
    Clamped {
        /// What was asked.
        requested: VelocityCommand,
        /// What is tracked.
        applied: VelocityCommand,
    },
}

/// Status of the last MPC iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcStatus {
    /// The command.
    pub command: CommandStatus,
    /// Outcome of the last QP solve.
    pub qp: QpOutcome,
    /// Whether the last solve failed and the previous plan is being followed.
    pub fallback: bool,
    /// MPC iterations so far.
    pub iterations: u64,
}

/// CoM reference along x and y (world frame), constant height.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ComReference {
    /// Position (x, y) (m).
    pub pos: [f64; 2],
    /// Velocity (m/s).
    pub vel: [f64; 2],
    /// Acceleration (m/s²).
    pub acc: [f64; 2],
    /// Height z_c above the ground (m).
    pub height: f64,
}

/// Everything the whole-body controller needs at one control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkReference {
    /// Time (s).
    pub time: f64,
    /// CoM.
    pub com: ComReference,
    /// ZMP (x, y), Eq. (10).
    pub zmp: [f64; 2],
    /// Current support phase.
    pub support: SupportPhase,
    /// Poses of the feet on the ground, `[left, right]`; a swinging foot keeps its lift-off
    /// pose here.
    pub feet: [FootPose; 2],
    /// Next footsteps: `steps[..n_steps]` (0 while standing).
    pub steps: [PlannedStep; STEPS],
    /// How many of `steps` are planned.
    pub n_steps: usize,
    /// Waist yaw reference (rad).
    pub waist_yaw: f64,
    /// Status of the MPC.
    pub status: MpcStatus,
}

impl WalkReference {
    /// The planned footsteps.
    pub fn planned_steps(&self) -> &[PlannedStep] {
        &self.steps[..self.n_steps]
    }
}

/// (F0 side, end of the current fixed-support window, per footstep (side, lift-off,
/// touchdown)), times relative to now.
type Timeline = (Side, f64, [(Side, f64, f64); STEPS]);

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Single {
        support: Side,
        elapsed: f64,
        duration: f64,
    },
    /// `duration: None` = standing.
    Double {
        next_support: Side,
        elapsed: f64,
        duration: Option<f64>,
        starting: bool,
    },
}

/// What one preview sample is constrained to and centred on.
#[derive(Clone, Copy, Debug)]
enum SampleSupport {
    /// The fixed foot F0.
    Fixed,
    /// Footstep variable i.
    Var(usize),
    /// Both feet fixed, walking: inner quadrilateral, ZMP centred on F0.
    DoubleFixed,
    /// Standing: inner quadrilateral, ZMP centred between the feet.
    Standing,
}

impl WalkConfig {
    /// (variables, constraint rows) of the MPC's QP: 2N + 2m and 4(N + 1) + m·(reachability
    /// edges).
    pub fn qp_dimensions(&self) -> (usize, usize) {
        let n = self.horizon;
        (
            2 * n + 2 * STEPS,
            ZMP_ROWS * (n + 1) + self.reachability.edge_count() * STEPS,
        )
    }
}

/// The pattern generator with the default solver: [`MpcSolver`], the dual active set unless
/// an [`HqpSolver`](crate::solver::HqpSolver) is given to [`HerdtMpc::with_feet`].
pub type DefaultMpc = HerdtMpc<MpcSolver>;

impl<S: SizedQpSolver> HerdtMpc<S> {
    /// A standing robot (as [`HerdtMpc::new`]) with a solver sized for `cfg`'s QP, e.g.
    /// `DefaultMpc::standing(..)` or `HerdtMpc::<DualActiveSetSolver>::standing(..)`.
    pub fn standing(cfg: WalkConfig, x: f64, y: f64, yaw: f64) -> Result<Self, WalkError> {
        let (n, m) = cfg.qp_dimensions();
        HerdtMpc::new(cfg, S::for_dimensions(n, m), x, y, yaw)
    }
}

/// The Herdt-2010 pattern generator over a QP solver `S`.
pub struct HerdtMpc<S> {
    cfg: WalkConfig,
    pred: Prediction,
    solver: S,
    qp: QpProblem,
    x: Vec<f64>,
    plan_x: Vec<f64>,
    qjj: Vec<f64>,
    // Per-solve scratch, sized once.
    support: Vec<SampleSupport>,
    zs: [Vec<f64>; 2],
    vref: [Vec<f64>; 2],
    reach_local: [Vec<HalfPlane>; 2],
    // Sensed support polygons of each foot in its own frame (at most ZMP_ROWS vertices,
    // counter-clockwise); `None` constrains the ZMP to the nominal sole.
    sensed: [Option<([[f64; 2]; ZMP_ROWS], usize)>; 2],
    // Duration of the next single support, when it differs from the configuration's.
    next_single_support: Option<f64>,
    // While set, a double support does not end (see `HerdtMpc::hold_double_support`).
    hold_double: bool,
    // Walk state.
    time: f64,
    com: [AxisState; 2],
    solve_com: [AxisState; 2],
    solve_time: f64,
    plan_time: f64,
    jerk: [f64; 2],
    solve_due: bool,
    /// The last measured CoM (x, y) for [`WalkConfig::com_feedback`]; consumed by the next
    /// MPC iteration.
    measured_com: Option<[AxisState; 2]>,
    phase: Phase,
    feet: [FootPose; 2],
    liftoff: (f64, FootPose),
    heading: f64,
    command: VelocityCommand,
    applied: VelocityCommand,
    command_status: CommandStatus,
    steps: [PlannedStep; STEPS],
    n_steps: usize,
    status: MpcStatus,
    reference: WalkReference,
}

fn rot(yaw: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

impl<S: QpSolver> HerdtMpc<S> {
    /// A standing robot: feet side by side about `(x, y)` with heading `yaw`, the CoM above
    /// their midpoint at rest.
    pub fn new(cfg: WalkConfig, solver: S, x: f64, y: f64, yaw: f64) -> Result<Self, WalkError> {
        if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
            return Err(WalkError::NonFinite {
                what: "initial pose",
            });
        }
        let half = rot(yaw, [0.0, cfg.feet_distance / 2.0]);
        let left = FootPose::new(x + half[0], y + half[1], 0.0, yaw);
        let right = FootPose::new(x - half[0], y - half[1], 0.0, yaw);
        Self::with_feet(cfg, solver, left, right)
    }

    /// A standing robot on the given feet, the CoM at rest above their midpoint. The solver
    /// is anything that converts into `S`: `S` itself, or for [`DefaultMpc`] a
    /// [`DualActiveSetSolver`](crate::solver::DualActiveSetSolver) or an
    /// [`HqpSolver`](crate::solver::HqpSolver) (which is then the one used).
    pub fn with_feet(
        cfg: WalkConfig,
        solver: impl Into<S>,
        left: FootPose,
        right: FootPose,
    ) -> Result<Self, WalkError> {
        let solver = solver.into();
        cfg.validate()?;
        if !(left.is_finite() && right.is_finite()) {
            return Err(WalkError::NonFinite { what: "feet poses" });
        }
        let n = cfg.horizon;
        let pred = Prediction::new(n, cfg.sampling_period, cfg.com_height, cfg.gravity)?;
        let (nv, rows) = cfg.qp_dimensions();
        let ne = cfg.reachability.edge_count();
        let w = cfg.weights;
        let mut qjj = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let mut s = 0.0;
                for i in 0..n {
                    s += w.velocity * pred.pvu(i)[a] * pred.pvu(i)[b]
                        + w.zmp * pred.pzu(i)[a] * pred.pzu(i)[b];
                }
                let c = 1.0 / (n as f64 * pred.period());
                s += w.mean_velocity * c * c * pred.ppu(n - 1)[a] * pred.ppu(n - 1)[b];
                let w0 = (cfg.gravity / cfg.com_height).sqrt();
                let ca = pred.ppu(n - 1)[a] + pred.pvu(n - 1)[a] / w0;
                let cb = pred.ppu(n - 1)[b] + pred.pvu(n - 1)[b] / w0;
                s += w.terminal_capture * ca * cb;
                qjj[a * n + b] = s + if a == b { w.jerk } else { 0.0 };
            }
        }
        let mut reach_local = [
            vec![HalfPlane::default(); ne],
            vec![HalfPlane::default(); ne],
        ];
        for side in [Side::Left, Side::Right] {
            cfg.reachability
                .local_edges(side, &mut reach_local[side.index()]);
        }
        let mid = [(left.x + right.x) / 2.0, (left.y + right.y) / 2.0];
        let com = [
            AxisState {
                pos: mid[0],
                ..Default::default()
            },
            AxisState {
                pos: mid[1],
                ..Default::default()
            },
        ];
        let outcome = QpOutcome {
            status: QpStatus::Solved,
            iterations: 0,
        };
        let status = MpcStatus {
            command: CommandStatus::Accepted,
            qp: outcome,
            fallback: false,
            iterations: 0,
        };
        let mut mpc = HerdtMpc {
            pred,
            solver,
            qp: QpProblem::new(nv, rows),
            x: vec![0.0; nv],
            plan_x: vec![0.0; nv],
            qjj,
            support: vec![SampleSupport::Standing; n + 1],
            zs: [vec![0.0; n], vec![0.0; n]],
            vref: [vec![0.0; n], vec![0.0; n]],
            reach_local,
            sensed: [None; 2],
            next_single_support: None,
            hold_double: false,
            time: 0.0,
            com,
            solve_com: com,
            solve_time: 0.0,
            plan_time: 0.0,
            jerk: [0.0; 2],
            solve_due: true,
            measured_com: None,
            phase: Phase::Double {
                next_support: Side::Right,
                elapsed: 0.0,
                duration: None,
                starting: false,
            },
            feet: [left, right],
            liftoff: (0.0, left),
            heading: (left.yaw + right.yaw) / 2.0,
            command: VelocityCommand::default(),
            applied: VelocityCommand::default(),
            command_status: CommandStatus::Accepted,
            steps: [PlannedStep::default(); STEPS],
            n_steps: 0,
            status,
            reference: WalkReference {
                time: 0.0,
                com: ComReference::default(),
                zmp: mid,
                support: SupportPhase {
                    kind: SupportKind::Standing,
                    time_in_phase: 0.0,
                    duration: None,
                },
                feet: [left, right],
                steps: [PlannedStep::default(); STEPS],
                n_steps: 0,
                waist_yaw: 0.0,
                status,
            },
            cfg,
        };
        mpc.fill_reference();
        Ok(mpc)
    }

    /// Sets the support polygon that foot `side` really stands on, as vertices in the foot's
    /// own frame (x forward, y left, about its [`FootPose`]): e.g. the hull of the sensed
    /// contact points on uneven ground. While this foot is the support foot of a single
    /// support (the `Fixed` samples of Eq. 16), the ZMP is constrained to the convex hull of
    /// these points shrunk by the security margin instead of the nominal sole. The hull is
    /// reduced to at most four vertices by dropping the vertex that spans the least area (an
    /// inner approximation); if the margin would leave it empty, the margin is reduced to
    /// half the distance from the hull's centroid to its nearest edge. It takes effect at
    /// the next MPC iteration and stays until [`HerdtMpc::clear_support_polygon`] (or a new
    /// call). Fewer than three distinct points, or a degenerate hull, are an error.
    pub fn set_support_polygon(
        &mut self,
        side: Side,
        vertices_local: &[[f64; 2]],
    ) -> Result<(), WalkError> {
        if vertices_local
            .iter()
            .any(|v| !(v[0].is_finite() && v[1].is_finite()))
        {
            return Err(WalkError::NonFinite {
                what: "support polygon",
            });
        }
        let mut hull = [[0.0; 2]; 16];
        let mut n = convex_hull(vertices_local, &mut hull);
        if n < 3 || polygon_area(&hull[..n]) < 1e-8 {
            return Err(WalkError::InvalidConfig {
                what: "support polygon needs three points spanning an area".into(),
            });
        }
        n = drop_least_area_vertices(&mut hull, n, ZMP_ROWS);
        let mut v = [[0.0; 2]; ZMP_ROWS];
        v[..n].copy_from_slice(&hull[..n]);
        self.sensed[side.index()] = Some((v, n));
        Ok(())
    }

    /// Sets the duration (s) of the next single support, the one that begins when the
    /// current (or next) double support ends; later ones keep
    /// [`WalkConfig::single_support`]. `None` goes back to the configured duration. A short
    /// single support on a support polygon smaller than the sole (uneven ground) brings the
    /// next footstep, which the MPC places to catch the CoM (Eq. 16), before the CoM has left
    /// the small polygon far behind. It takes effect at the next MPC iteration. The duration
    /// must be finite and between two sampling periods and the configured one.
    pub fn set_next_single_support(&mut self, duration: Option<f64>) -> Result<(), WalkError> {
        if let Some(d) = duration {
            let lo = 2.0 * self.cfg.sampling_period;
            if !(d.is_finite() && d >= lo - EPS && d <= self.cfg.single_support + EPS) {
                return Err(WalkError::InvalidConfig {
                    what: format!(
                        "next single support {d} s (need {lo} ≤ d ≤ {} s)",
                        self.cfg.single_support
                    ),
                });
            }
        }
        if self.next_single_support != duration {
            self.next_single_support = duration;
            self.solve_due = true;
        }
        Ok(())
    }

    /// The duration of the next single support (see [`HerdtMpc::set_next_single_support`]).
    pub fn next_single_support(&self) -> f64 {
        self.next_single_support.unwrap_or(self.cfg.single_support)
    }

    /// Holds the current double support (`true`) until released (`false`): while held, a
    /// double support does not end at its nominal duration, and the preview assumes it ends
    /// one sample from now (like a late foot in single support). For a landing foot whose
    /// support is still being established (foot compliance, Sec. 3.2), announced with
    /// [`PatternGenerator::touchdown`] at its first contact, so that the ZMP may move onto
    /// it instead of staying on the old support while the CoM runs ahead. Takes effect at
    /// the next tick.
    pub fn hold_double_support(&mut self, hold: bool) {
        if self.hold_double != hold {
            self.hold_double = hold;
            self.solve_due = true;
        }
    }

    /// Whether the double support is held ([`HerdtMpc::hold_double_support`]).
    pub fn double_support_held(&self) -> bool {
        self.hold_double
    }

    /// Goes back to the nominal sole as the support polygon of foot `side`.
    pub fn clear_support_polygon(&mut self, side: Side) {
        self.sensed[side.index()] = None;
    }

    /// The ZMP edges of the single support on `foot_pose` of foot `side`: its sensed polygon
    /// (see [`HerdtMpc::set_support_polygon`]) if it has one, else the nominal sole.
    fn support_edges(&self, side: Side, pose: &FootPose, margin: f64) -> [HalfPlane; ZMP_ROWS] {
        let Some((local, n)) = self.sensed[side.index()] else {
            return self.cfg.foot.absolute_edges(pose, margin);
        };
        let mut w = [[0.0; 2]; ZMP_ROWS];
        let mut c = [0.0; 2];
        for k in 0..n {
            w[k] = pose.to_world(local[k][0], local[k][1]);
            c[0] += w[k][0] / n as f64;
            c[1] += w[k][1] / n as f64;
        }
        let mut e = [HalfPlane::default(); ZMP_ROWS];
        polygon_edges(&w[..n], 0.0, &mut e[..n]);
        let depth = e[..n]
            .iter()
            .map(|h| -h.violation(c))
            .fold(f64::INFINITY, f64::min);
        let m = margin.min(0.5 * depth.max(0.0));
        for h in &mut e[..n] {
            h.b -= m;
        }
        // Unused rows: a copy of the first edge 1 m further out (never active).
        for k in n..ZMP_ROWS {
            e[k] = e[0];
            e[k].b += 1.0;
        }
        e
    }

    /// The centroid (world x-y) of foot `side`'s sensed support polygon, if it has one.
    fn sensed_centroid(&self, side: Side, pose: &FootPose) -> Option<[f64; 2]> {
        let (local, n) = self.sensed[side.index()]?;
        let mut c = [0.0; 2];
        for v in &local[..n] {
            let w = pose.to_world(v[0], v[1]);
            c[0] += w[0] / n as f64;
            c[1] += w[1] / n as f64;
        }
        Some(c)
    }

    /// The configuration.
    pub fn config(&self) -> &WalkConfig {
        &self.cfg
    }
    /// The prediction matrices.
    pub fn prediction(&self) -> &Prediction {
        &self.pred
    }
    /// The QP of the last MPC iteration.
    pub fn last_qp(&self) -> &QpProblem {
        &self.qp
    }
    /// The last QP solution (jerks x, jerks y, footsteps x, footsteps y).
    pub fn last_solution(&self) -> &[f64] {
        &self.plan_x
    }
    /// The solver.
    pub fn solver_mut(&mut self) -> &mut S {
        &mut self.solver
    }

    /// Replaces the CoM state (x and y axes), e.g. from an estimator; the next tick replans.
    pub fn reset_com(&mut self, x: AxisState, y: AxisState) -> Result<(), WalkError> {
        let ok = |s: &AxisState| s.pos.is_finite() && s.vel.is_finite() && s.acc.is_finite();
        if !(ok(&x) && ok(&y)) {
            return Err(WalkError::NonFinite { what: "CoM state" });
        }
        self.com = [x, y];
        self.solve_due = true;
        Ok(())
    }

    /// The measured CoM position and velocity (x, y), e.g. from an estimator, for the next
    /// MPC iteration to move its initial state towards by [`WalkConfig::com_feedback`]
    /// (nothing changes when that is 0). Unlike [`HerdtMpc::reset_com`] it does not replan at
    /// once, and a newer measurement replaces an older one.
    pub fn observe_com(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(), WalkError> {
        if !pos.iter().chain(&vel).all(|v| v.is_finite()) {
            return Err(WalkError::NonFinite {
                what: "measured CoM",
            });
        }
        self.measured_com = Some([0, 1].map(|k| AxisState {
            pos: pos[k],
            vel: vel[k],
            acc: 0.0,
        }));
        Ok(())
    }

    /// Largest command the step limits allow (times `velocity_safety`).
    pub fn velocity_limits(&self) -> (VelocityCommand, VelocityCommand) {
        let c = &self.cfg;
        let tp = c.step_period();
        let f = c.velocity_safety;
        let (xlo, xhi) = c
            .reachability
            .x_range_at(c.feet_distance)
            .unwrap_or((0.0, 0.0));
        let (ylo, yhi) = c.reachability.y_range();
        let vy = f * (yhi - ylo) / (2.0 * tp);
        let w = f * c.reachability.max_relative_yaw / tp;
        (
            VelocityCommand::new(f * xlo / tp, -vy, -w),
            VelocityCommand::new(f * xhi / tp, vy, w),
        )
    }

    fn clamp_command(&self, cmd: VelocityCommand) -> VelocityCommand {
        let (lo, hi) = self.velocity_limits();
        let mut a = VelocityCommand::new(
            cmd.vx.clamp(lo.vx, hi.vx),
            cmd.vy.clamp(lo.vy, hi.vy),
            cmd.omega.clamp(lo.omega, hi.omega),
        );
        // With a lateral component the stance alternates between wide and narrow: the
        // forward step must fit the polygon at both widths.
        let r = &self.cfg.reachability;
        let tp = self.cfg.step_period();
        let f = self.cfg.velocity_safety;
        let (ylo, yhi) = r.y_range();
        let ymid = if a.vy.abs() < EPS {
            self.cfg.feet_distance
        } else {
            (ylo + yhi) / 2.0
        };
        for y in [ymid + a.vy.abs() * tp, ymid - a.vy.abs() * tp] {
            if let Some((xlo, xhi)) = r.x_range_at(y.clamp(ylo, yhi)) {
                a.vx = a.vx.clamp(f * xlo / tp, f * xhi / tp);
            }
        }
        a
    }

    /// The heading reference: ω integrated over time, kept within the relative-yaw bound of
    /// the feet so that it cannot run away when the footsteps are clamped.
    fn waist_yaw_now(&self) -> f64 {
        self.heading
    }

    fn advance_heading(&mut self, dt: f64) {
        let mean = (self.feet[0].yaw + self.feet[1].yaw) / 2.0;
        let d = self.cfg.reachability.max_relative_yaw;
        self.heading = (self.heading + self.applied.omega * dt).clamp(mean - d, mean + d);
    }

    /// Footstep timing relative to now: (side, liftoff, touchdown) for each variable, the end
    /// of the current fixed-support window, and the F0 / other foot.
    fn timeline(&self) -> Option<Timeline> {
        let c = &self.cfg;
        let (ss, ds) = (c.single_support, c.double_support);
        match self.phase {
            Phase::Single {
                support,
                elapsed,
                duration,
            } => {
                // A late foot (no touchdown yet) is assumed to land one sample from now, so
                // the ZMP stays on the support foot until the next MPC iteration.
                let rem = if elapsed >= duration - EPS {
                    c.sampling_period
                } else {
                    duration - elapsed
                };
                let lo1 = self.liftoff.0 - self.time;
                let td1 = rem;
                let lo2 = td1 + ds;
                Some((
                    support,
                    rem,
                    [(support.other(), lo1, td1), (support, lo2, lo2 + ss)],
                ))
            }
            Phase::Double {
                next_support,
                elapsed,
                duration: Some(d),
                ..
            } => {
                let rem = if self.hold_double {
                    (d - elapsed).max(c.sampling_period)
                } else {
                    (d - elapsed).max(0.0)
                };
                let td1 = rem + self.next_single_support();
                let lo2 = td1 + ds;
                Some((
                    next_support,
                    rem,
                    [
                        (next_support.other(), rem, td1),
                        (next_support, lo2, lo2 + ss),
                    ],
                ))
            }
            Phase::Double { duration: None, .. } => None,
        }
    }

    /// Builds the QP of one MPC iteration from the current state (Eq. 11-16).
    fn build(&mut self) {
        let n = self.cfg.horizon;
        let t = self.cfg.sampling_period;
        let w = self.cfg.weights;
        // Constraints hold at the samples and mid-interval; the allowance covers the ZMP's
        // cubic bulge between them so that the margin holds at every control tick.
        let margin = self.cfg.security_margin + self.cfg.interpolation_allowance;
        let foot = self.cfg.foot;
        let tp = self.cfg.step_period();
        let nv = 2 * n + 2 * STEPS;
        let fx = |i: usize| 2 * n + i;
        let fy = |i: usize| 2 * n + STEPS + i;

        // Phase schedule of the preview samples and footsteps.
        let timeline = self.timeline();
        let (f0_side, _standing) = match (timeline, self.phase) {
            (Some((s, _, _)), _) => (s, false),
            (None, Phase::Double { next_support, .. }) => (next_support, true),
            (None, Phase::Single { support, .. }) => (support, true),
        };
        let f0 = self.feet[f0_side.index()];
        let fp = self.feet[f0_side.other().index()];
        let f0_edges = self.support_edges(f0_side, &f0, margin);
        let f0_sensed = self.sensed_centroid(f0_side, &f0);
        let f0_ref = f0_sensed.unwrap_or([f0.x, f0.y]);
        let heading = self.waist_yaw_now();
        let cmd = self.applied;

        // Orientation pre-QP (Herdt 2010, Sec. 3.4): each footstep's yaw follows the heading
        // integrated from ω at its touchdown, bounded relative to the previous foot. This
        // fixes the rotations so that the position QP stays linear.
        let dmax = self.cfg.reachability.max_relative_yaw;
        let mut sides = [f0_side.other(), f0_side];
        let mut yaws = [f0.yaw; STEPS];
        let mut times = [(0.0, 0.0); STEPS];
        if let Some((_, _, steps)) = timeline {
            let mut prev_yaw = f0.yaw;
            for (i, &(side, lo, td)) in steps.iter().enumerate() {
                let want = heading + cmd.omega * td;
                yaws[i] = want.clamp(prev_yaw - dmax, prev_yaw + dmax);
                prev_yaw = yaws[i];
                sides[i] = side;
                times[i] = (lo, td);
            }
        }
        // Nominal footsteps (regularisation target, and the plan beyond the horizon): the
        // commanded displacement per step with the stance width widened or narrowed by vy.
        let mut nominal = [[0.0; 2]; STEPS];
        {
            let mut prev = [f0.x, f0.y];
            let mut prev_yaw = f0.yaw;
            let (ylo, yhi) = self.cfg.reachability.y_range();
            // Lateral walking alternates a wide step (the leading foot) and a narrow one.
            let dy = cmd.vy * tp;
            let base = self
                .cfg
                .feet_distance
                .max(ylo + dy.abs())
                .min(yhi - dy.abs());
            for i in 0..STEPS {
                let sgn = sides[i].sign();
                let lat = (base + sgn * dy).clamp(ylo, yhi);
                let d = rot((prev_yaw + yaws[i]) / 2.0, [cmd.vx * tp, sgn * lat]);
                nominal[i] = [prev[0] + d[0], prev[1] + d[1]];
                prev = nominal[i];
                prev_yaw = yaws[i];
            }
        }

        // Which support each sample j (time (j+1) T) belongs to; a sample on a boundary
        // belongs to the later phase. During double support with the new foot still a
        // variable, the old support foot constrains the ZMP until lift-off.
        let (ss, ds) = (self.cfg.single_support, self.cfg.double_support);
        for j in 0..=n {
            let tj = if j == n { t / 2.0 } else { (j + 1) as f64 * t };
            self.support[j] = match (timeline, self.phase) {
                (None, _) => SampleSupport::Standing,
                (Some((_, rem, steps)), Phase::Single { .. }) => {
                    let td1 = rem;
                    let td2 = steps[1].2;
                    if tj < td1 + ds - EPS {
                        SampleSupport::Fixed
                    } else if tj < td2 + ds - EPS {
                        SampleSupport::Var(0)
                    } else {
                        SampleSupport::Var(1)
                    }
                }
                (Some((_, rem, steps)), Phase::Double { .. }) => {
                    let _ = ss;
                    if tj < rem - EPS {
                        SampleSupport::DoubleFixed
                    } else if tj < steps[0].2 + ds - EPS {
                        SampleSupport::Fixed
                    } else if tj < steps[1].2 + ds - EPS {
                        SampleSupport::Var(0)
                    } else {
                        SampleSupport::Var(1)
                    }
                }
            };
        }

        // Free responses and velocity references.
        let hs = [self.com[0], self.com[1]];
        let mut vmean = [0.0; 2];
        // The command rotated by the heading at each sample, heading + ω (j + 1) T: one
        // rotation by ω T per sample.
        let mut v = rot(heading + cmd.omega * t, [cmd.vx, cmd.vy]);
        let (sw, cw) = (cmd.omega * t).sin_cos();
        for j in 0..n {
            if j > 0 {
                v = [cw * v[0] - sw * v[1], sw * v[0] + cw * v[1]];
            }
            for ax in 0..2 {
                vmean[ax] += v[ax] / n as f64;
                self.zs[ax][j] = dot3(self.pred.pzs(j), &hs[ax]);
                self.vref[ax][j] = v[ax] - dot3(self.pred.pvs(j), &hs[ax]);
            }
        }
        let mid = [(f0.x + fp.x) / 2.0, (f0.y + fp.y) / 2.0];
        let fixed_ref = |s: SampleSupport| -> Option<[f64; 2]> {
            match s {
                SampleSupport::Fixed | SampleSupport::DoubleFixed => Some(f0_ref),
                SampleSupport::Standing => Some(mid),
                SampleSupport::Var(_) => None,
            }
        };

        // Cost (13) with Eq. (14)-(15): H and g.
        let qp = &mut self.qp;
        qp.h.fill(0.0);
        for a in 0..n {
            for b in 0..n {
                let v = self.qjj[a * n + b];
                qp.h[a * nv + b] = v;
                qp.h[(n + a) * nv + n + b] = v;
            }
        }
        let mut counts = [0.0; STEPS];
        for k in 0..n {
            let mut gx = [0.0; 2];
            let mut cpl = [0.0; STEPS];
            for j in k..n {
                let pz = self.pred.pzu(j)[k];
                let pv = self.pred.pvu(j)[k];
                let r = fixed_ref(self.support[j]).unwrap_or([0.0; 2]);
                for ax in 0..2 {
                    gx[ax] +=
                        -w.velocity * pv * self.vref[ax][j] + w.zmp * pz * (self.zs[ax][j] - r[ax]);
                }
                if let SampleSupport::Var(i) = self.support[j] {
                    cpl[i] -= w.zmp * pz;
                }
            }
            // Mean-velocity term: ((x_N − x_0)/(N T) − v̄_ref)².
            let c = 1.0 / (n as f64 * t);
            for ax in 0..2 {
                let d = c * (dot3(self.pred.pps(n - 1), &hs[ax]) - hs[ax].pos) - vmean[ax];
                gx[ax] += w.mean_velocity * c * self.pred.ppu(n - 1)[k] * d;
            }
            qp.g[k] = gx[0];
            qp.g[n + k] = gx[1];
            for i in 0..STEPS {
                qp.h[k * nv + fx(i)] = cpl[i];
                qp.h[fx(i) * nv + k] = cpl[i];
                qp.h[(n + k) * nv + fy(i)] = cpl[i];
                qp.h[fy(i) * nv + n + k] = cpl[i];
            }
        }
        let mut gf = [[0.0; STEPS]; 2];
        for j in 0..n {
            if let SampleSupport::Var(i) = self.support[j] {
                counts[i] += 1.0;
                for ax in 0..2 {
                    gf[ax][i] -= w.zmp * self.zs[ax][j];
                }
            }
        }
        for i in 0..STEPS {
            let d = w.zmp * counts[i] + w.footstep;
            qp.h[fx(i) * nv + fx(i)] = d;
            qp.h[fy(i) * nv + fy(i)] = d;
            qp.g[fx(i)] = gf[0][i] - w.footstep * nominal[i][0];
            qp.g[fy(i)] = gf[1][i] - w.footstep * nominal[i][1];
        }

        // Terminal capture point: ½ w (x_N + ẋ_N/ω₀ − z_ref,N)².
        {
            let w0 = (self.cfg.gravity / self.cfg.com_height).sqrt();
            let last = self.support[n - 1];
            let r = fixed_ref(last).unwrap_or([0.0; 2]);
            let var = if let SampleSupport::Var(i) = last {
                Some(i)
            } else {
                None
            };
            let mut d = [0.0; 2];
            for ax in 0..2 {
                d[ax] = dot3(self.pred.pps(n - 1), &hs[ax])
                    + dot3(self.pred.pvs(n - 1), &hs[ax]) / w0
                    - r[ax];
            }
            let wc = w.terminal_capture;
            for k in 0..n {
                let c = self.pred.ppu(n - 1)[k] + self.pred.pvu(n - 1)[k] / w0;
                qp.g[k] += wc * c * d[0];
                qp.g[n + k] += wc * c * d[1];
                if let Some(i) = var {
                    qp.h[k * nv + fx(i)] -= wc * c;
                    qp.h[fx(i) * nv + k] -= wc * c;
                    qp.h[(n + k) * nv + fy(i)] -= wc * c;
                    qp.h[fy(i) * nv + n + k] -= wc * c;
                }
            }
            if let Some(i) = var {
                qp.h[fx(i) * nv + fx(i)] += wc;
                qp.h[fy(i) * nv + fy(i)] += wc;
                qp.g[fx(i)] -= wc * d[0];
                qp.g[fy(i)] -= wc * d[1];
            }
        }

        // On a sensed support: ½ w Σ (x_j + ẋ_j/ω₀ − c)² over its single-support samples.
        if let Some(c) = f0_sensed {
            let w0 = (self.cfg.gravity / self.cfg.com_height).sqrt();
            let wc = w.support_capture;
            for j in 0..n {
                if !matches!(self.support[j], SampleSupport::Fixed) {
                    continue;
                }
                let mut d = [0.0; 2];
                for ax in 0..2 {
                    d[ax] = dot3(self.pred.pps(j), &hs[ax]) + dot3(self.pred.pvs(j), &hs[ax]) / w0
                        - c[ax];
                }
                for k in 0..=j {
                    let ck = self.pred.ppu(j)[k] + self.pred.pvu(j)[k] / w0;
                    qp.g[k] += wc * ck * d[0];
                    qp.g[n + k] += wc * ck * d[1];
                    for l in 0..=j {
                        let cl = self.pred.ppu(j)[l] + self.pred.pvu(j)[l] / w0;
                        qp.h[k * nv + l] += wc * ck * cl;
                        qp.h[(n + k) * nv + n + l] += wc * ck * cl;
                    }
                }
            }
        }

        // ZMP constraints (16) at every sample (every entry of A is written below).
        // The inner quadrilateral of both feet (a hull) only when a sample needs it.
        let ds_edges = if self.support[..=n]
            .iter()
            .any(|s| matches!(s, SampleSupport::DoubleFixed | SampleSupport::Standing))
        {
            double_support_edges(&foot, &f0, &fp, margin)
        } else {
            [HalfPlane::default(); ZMP_ROWS]
        };
        let var_edges = [
            foot.relative_edges(yaws[0], margin),
            foot.relative_edges(yaws[1], margin),
        ];
        // Row block j < N: sample k+1+j. Row block N: the middle of the first interval, the
        // only stretch of the preview that is executed before the next solve, so that the
        // ZMP between samples (a cubic in time) cannot bulge out of the support.
        let tm = t / 2.0;
        let mid_u = tm * tm * tm / 6.0 - self.pred.height_over_gravity() * tm;
        let mid_free = [
            self.com[0]
                .integrate(0.0, tm)
                .zmp(self.pred.height_over_gravity()),
            self.com[1]
                .integrate(0.0, tm)
                .zmp(self.pred.height_over_gravity()),
        ];
        for j in 0..=n {
            let (edges, var) = match self.support[j] {
                SampleSupport::Fixed => (&f0_edges, None),
                SampleSupport::DoubleFixed | SampleSupport::Standing => (&ds_edges, None),
                SampleSupport::Var(i) => (&var_edges[i], Some(i)),
            };
            let (pzu, zfree): (&[f64], [f64; 2]) = if j < n {
                (self.pred.pzu(j), [self.zs[0][j], self.zs[1][j]])
            } else {
                (std::slice::from_ref(&mid_u), mid_free)
            };
            let kmax = if j < n { j } else { 0 };
            for (e, h) in edges.iter().enumerate() {
                let r = ZMP_ROWS * j + e;
                let row = &mut qp.a[r * nv..(r + 1) * nv];
                let (rx, rest) = row.split_at_mut(n);
                let (ry, rf) = rest.split_at_mut(n);
                for ((ax, ay), p) in rx.iter_mut().zip(ry.iter_mut()).zip(&pzu[..=kmax]) {
                    *ax = h.nx * p;
                    *ay = h.ny * p;
                }
                rx[kmax + 1..].fill(0.0);
                ry[kmax + 1..].fill(0.0);
                rf.fill(0.0);
                if let Some(i) = var {
                    rf[i] = -h.nx;
                    rf[STEPS + i] = -h.ny;
                }
                qp.lower[r] = f64::NEG_INFINITY;
                qp.upper[r] = h.b - h.nx * zfree[0] - h.ny * zfree[1];
            }
        }
        // Reachability of each footstep relative to the previous one (fixed for the first).
        let ne = self.cfg.reachability.edge_count();
        let base = ZMP_ROWS * (n + 1);
        for i in 0..STEPS {
            let prev_yaw = if i == 0 { f0.yaw } else { yaws[i - 1] };
            for (e, hl) in self.reach_local[sides[i].index()].iter().enumerate() {
                let nw = rot(prev_yaw, [hl.nx, hl.ny]);
                let r = base + ne * i + e;
                let row = &mut qp.a[r * nv..(r + 1) * nv];
                row.fill(0.0);
                row[fx(i)] = nw[0];
                row[fy(i)] = nw[1];
                let mut ub = hl.b;
                if i == 0 {
                    ub += nw[0] * f0.x + nw[1] * f0.y;
                } else {
                    row[fx(i - 1)] = -nw[0];
                    row[fy(i - 1)] = -nw[1];
                }
                qp.lower[r] = f64::NEG_INFINITY;
                qp.upper[r] = ub;
            }
        }

        // Plan metadata for the output.
        self.n_steps = if timeline.is_some() { STEPS } else { 0 };
        for i in 0..STEPS {
            self.steps[i] = PlannedStep {
                side: sides[i],
                pose: FootPose::new(nominal[i][0], nominal[i][1], f0.z, yaws[i]),
                liftoff_time: self.time + times[i].0,
                touchdown_time: self.time + times[i].1,
            };
        }
    }

    /// Builds the QP of an MPC iteration at the current state without solving it (for
    /// benchmarks and for exporting problems to other solvers).
    pub fn build_qp(&mut self) -> &QpProblem {
        self.build();
        &self.qp
    }

    /// Runs one MPC iteration now (build, solve, adopt the first jerk), as `tick` does every
    /// T seconds and after a touchdown.
    pub fn replan(&mut self) -> Result<(), WalkError> {
        self.iterate()
    }

    /// One MPC iteration at the current time: build, solve, adopt the first jerk.
    fn iterate(&mut self) -> Result<(), WalkError> {
        self.build();
        let n = self.cfg.horizon;
        let outcome = self.solver.solve(&self.qp, &mut self.x)?;
        self.status.iterations += 1;
        self.status.qp = outcome;
        self.solve_com = self.com;
        self.solve_time = self.time;
        let finite = self.x.iter().all(|v| v.is_finite());
        if outcome.status.is_usable() && finite {
            self.plan_x.copy_from_slice(&self.x);
            self.plan_time = self.time;
            self.status.fallback = false;
            self.jerk = [self.x[0], self.x[n]];
        } else {
            // Follow the previous plan (shifted to now) until a solve succeeds again.
            let k = ((self.time - self.plan_time) / self.cfg.sampling_period).round() as usize;
            let k = k.min(n - 1);
            self.jerk = [self.plan_x[k], self.plan_x[n + k]];
            self.x.copy_from_slice(&self.plan_x);
            self.status.fallback = true;
        }
        for i in 0..STEPS {
            self.steps[i].pose.x = self.plan_x[2 * n + i];
            self.steps[i].pose.y = self.plan_x[2 * n + STEPS + i];
        }
        self.solve_due = false;
        Ok(())
    }

    fn capture_point_inside(&self) -> bool {
        let w0 = (self.cfg.gravity / self.cfg.com_height).sqrt();
        let cp = [
            self.com[0].pos + self.com[0].vel / w0,
            self.com[1].pos + self.com[1].vel / w0,
        ];
        let e = double_support_edges(
            &self.cfg.foot,
            &self.feet[0],
            &self.feet[1],
            self.cfg.security_margin,
        );
        e.iter().all(|h| h.violation(cp) <= 0.0)
    }

    fn apply_touchdown(&mut self, side: Side, pose: FootPose) {
        // Keep yaws continuous (no 2π jumps) relative to the plan.
        let planned = if self.n_steps > 0 {
            self.steps[0].pose.yaw
        } else {
            self.feet[side.index()].yaw
        };
        let mut p = pose;
        p.yaw = planned + wrap(pose.yaw - planned);
        self.feet[side.index()] = p;
        let other = self.feet[side.other().index()];
        let local = other.to_local([p.x, p.y]);
        let (tx, tyaw) = self.cfg.stop_tolerance;
        let stop = self.applied.is_zero()
            && local[0].abs() <= tx
            && (p.yaw - other.yaw).abs() <= tyaw
            && self.capture_point_inside();
        self.phase = Phase::Double {
            next_support: side,
            elapsed: 0.0,
            duration: if stop {
                None
            } else {
                Some(self.cfg.double_support)
            },
            starting: false,
        };
        self.solve_due = true;
    }

    fn fill_reference(&mut self) {
        let hg = self.pred.height_over_gravity();
        let (kind, t_in, dur) = match self.phase {
            Phase::Single {
                support,
                elapsed,
                duration,
            } => (SupportKind::Single { support }, elapsed, Some(duration)),
            Phase::Double {
                next_support,
                elapsed,
                duration: Some(d),
                ..
            } => (SupportKind::Double { next_support }, elapsed, Some(d)),
            Phase::Double {
                elapsed,
                duration: None,
                ..
            } => (SupportKind::Standing, elapsed, None),
        };
        let mut feet = self.feet;
        if let Phase::Single { support, .. } = self.phase {
            feet[support.other().index()] = self.liftoff.1;
        }
        self.reference = WalkReference {
            time: self.time,
            com: ComReference {
                pos: [self.com[0].pos, self.com[1].pos],
                vel: [self.com[0].vel, self.com[1].vel],
                acc: [self.com[0].acc, self.com[1].acc],
                height: self.cfg.com_height,
            },
            zmp: [self.com[0].zmp(hg), self.com[1].zmp(hg)],
            support: SupportPhase {
                kind,
                time_in_phase: t_in,
                duration: dur,
            },
            feet,
            steps: self.steps,
            n_steps: self.n_steps,
            waist_yaw: self.waist_yaw_now(),
            status: MpcStatus {
                command: self.command_status,
                ..self.status
            },
        };
    }
}

impl<S: QpSolver> PatternGenerator for HerdtMpc<S> {
    fn set_command(&mut self, command: VelocityCommand) -> Result<CommandStatus, WalkError> {
        if !command.is_finite() {
            return Err(WalkError::NonFinite {
                what: "velocity command",
            });
        }
        self.command = command;
        self.applied = self.clamp_command(command);
        let d = (self.applied.vx - command.vx).abs()
            + (self.applied.vy - command.vy).abs()
            + (self.applied.omega - command.omega).abs();
        self.command_status = if d > 1e-12 {
            CommandStatus::Clamped {
                requested: command,
                applied: self.applied,
            }
        } else {
            CommandStatus::Accepted
        };
        self.reference.status.command = self.command_status;
        Ok(self.command_status)
    }

    fn touchdown(&mut self, event: Touchdown) -> Result<(), WalkError> {
        if !event.pose.is_finite() {
            return Err(WalkError::NonFinite {
                what: "touchdown pose",
            });
        }
        match self.phase {
            Phase::Single { support, .. } if support.other() == event.side => {
                self.apply_touchdown(event.side, event.pose);
                self.fill_reference();
                Ok(())
            }
            Phase::Single { .. } => Err(WalkError::UnexpectedTouchdown {
                side: event.side,
                phase: "single support on that foot",
            }),
            Phase::Double { .. } => Err(WalkError::UnexpectedTouchdown {
                side: event.side,
                phase: "double support",
            }),
        }
    }

    fn tick(&mut self) -> Result<&WalkReference, WalkError> {
        let dt = self.cfg.control_period;
        // Start from standstill, or fall back to standing before the first lift-off.
        match self.phase {
            Phase::Double {
                duration: None,
                next_support,
                ..
            } if !self.applied.is_zero() => {
                let c = self.applied;
                let swing = if c.vy > EPS || (c.vy.abs() <= EPS && c.omega > EPS) {
                    Side::Left
                } else if c.vy < -EPS || c.omega < -EPS {
                    Side::Right
                } else {
                    next_support.other()
                };
                self.phase = Phase::Double {
                    next_support: swing.other(),
                    elapsed: 0.0,
                    duration: Some(self.cfg.start_double_support),
                    starting: true,
                };
                self.solve_due = true;
            }
            Phase::Double {
                starting: true,
                next_support,
                ..
            } if self.applied.is_zero() => {
                self.phase = Phase::Double {
                    next_support,
                    elapsed: 0.0,
                    duration: None,
                    starting: false,
                };
                self.solve_due = true;
            }
            _ => {}
        }
        if self.solve_due || self.time >= self.solve_time + self.cfg.sampling_period - EPS {
            // Closed loop: start the plan part of the way from the planned state to the
            // measured one (the planned acceleration is kept).
            let g = self.cfg.com_feedback;
            if let Some(m) = self.measured_com.take()
                && g > 0.0
            {
                for (c, m) in self.com.iter_mut().zip(m) {
                    c.pos += g * (m.pos - c.pos);
                    c.vel += g * (m.vel - c.vel);
                }
            }
            self.iterate()?;
        }
        self.time += dt;
        self.advance_heading(dt);
        let tau = self.time - self.solve_time;
        self.com = [
            self.solve_com[0].integrate(self.jerk[0], tau),
            self.solve_com[1].integrate(self.jerk[1], tau),
        ];
        match &mut self.phase {
            Phase::Single { elapsed, .. } | Phase::Double { elapsed, .. } => *elapsed += dt,
        }
        match self.phase {
            Phase::Double {
                next_support,
                elapsed,
                duration: Some(d),
                ..
            } if elapsed >= d - EPS && !self.hold_double => {
                self.liftoff = (self.time, self.feet[next_support.other().index()]);
                self.phase = Phase::Single {
                    support: next_support,
                    elapsed: 0.0,
                    duration: self.next_single_support(),
                };
                self.next_single_support = None;
            }
            Phase::Single {
                support,
                elapsed,
                duration,
            } if self.cfg.touchdown == TouchdownMode::Nominal && elapsed >= duration - EPS => {
                let pose = self.steps[0].pose;
                self.apply_touchdown(support.other(), pose);
            }
            _ => {}
        }
        self.fill_reference();
        Ok(&self.reference)
    }

    fn reference(&self) -> &WalkReference {
        &self.reference
    }

    fn control_period(&self) -> f64 {
        self.cfg.control_period
    }
}
