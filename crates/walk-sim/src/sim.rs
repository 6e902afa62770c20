//! The simulator: one call of [`Simulator::step`] advances the robot by `dt` under joint torques.

use std::path::Path;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sot_dynamics::{Model, RootJoint};

use crate::collision::{Candidate, Collider, CollisionWorld};
use crate::contact::{PgsSettings, SolveStatus, solve_pgs};
use crate::error::SimError;
use crate::robot::{Robot, se3_to_iso};
use crate::sensors::{ContactPoint, FootContacts, SensorNoise};
use crate::terrain::Terrain;

/// How velocities and positions are advanced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit (symplectic) Euler with implicit joint damping: v⁺ from the contact solve,
    /// then q⁺ = q ⊕ v⁺ dt. Used for every step with contact.
    SemiImplicitEuler,
    /// Classical Runge–Kutta 4 on the manifold for steps without contact candidates (free flight);
    /// steps with contact fall back to semi-implicit Euler.
    RungeKutta4,
}

/// A foot: the operational frame of its sole (on the bottom face of the foot's collision box).
#[derive(Clone, Debug, PartialEq)]
pub struct FootSpec {
    /// Short name used in reports (e.g. "right").
    pub name: String,
    /// Operational frame of the sole (e.g. "r_sole").
    pub sole_frame: String,
}

/// Settings of a simulation (builder methods on the defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Time step (s); default 1 ms.
    pub dt: f64,
    /// Coulomb friction coefficient robot–terrain; default 0.8.
    pub friction: f64,
    /// Integrator; default [`Integrator::RungeKutta4`] (semi-implicit Euler on contact steps).
    pub integrator: Integrator,
    /// Contact solver settings.
    pub pgs: PgsSettings,
    /// Fraction of the penetration removed per step (velocity-level stabilisation); default 0.2.
    pub erp: f64,
    /// Speculative contact distance (m); default 5 mm.
    pub prediction: f64,
    /// Compliance of the foot soles (a rubber sole layer); default `None`: rigid like every
    /// other contact.
    pub sole_compliance: Option<SoleCompliance>,
    /// Gravity (m/s², world); default (0, 0, −9.81).
    pub gravity: Vector3<f64>,
    /// Apply the model's joint damping; default true.
    pub joint_damping: bool,
    /// Saturate torques at the model's effort limits; default true.
    pub torque_limits: bool,
    /// The feet; default HRP-2's `r_sole`, `l_sole`.
    pub feet: Vec<FootSpec>,
    /// IMU frame; default "imu".
    pub imu_frame: String,
    /// Sensor noise; default none.
    pub noise: SensorNoise,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            friction: 0.8,
            integrator: Integrator::RungeKutta4,
            pgs: PgsSettings::default(),
            erp: 0.2,
            prediction: 0.005,
            sole_compliance: None,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            joint_damping: true,
            torque_limits: true,
            feet: vec![
                FootSpec {
                    name: "right".into(),
                    sole_frame: "r_sole".into(),
                },
                FootSpec {
                    name: "left".into(),
                    sole_frame: "l_sole".into(),
                },
            ],
            imu_frame: "imu".into(),
            noise: SensorNoise::default(),
        }
    }
}

impl SimSettings {
    /// Sets the time step.
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }
    /// Sets the friction coefficient.
    pub fn friction(mut self, mu: f64) -> Self {
        self.friction = mu;
        self
    }
    /// Sets the integrator.
    pub fn integrator(mut self, i: Integrator) -> Self {
        self.integrator = i;
        self
    }
    /// Sets gravity.
    pub fn gravity(mut self, g: Vector3<f64>) -> Self {
        self.gravity = g;
        self
    }
    /// Turns joint damping on or off.
    pub fn joint_damping(mut self, on: bool) -> Self {
        self.joint_damping = on;
        self
    }
    /// Turns torque saturation on or off.
    pub fn torque_limits(mut self, on: bool) -> Self {
        self.torque_limits = on;
        self
    }
    /// Sets the feet (an empty list simulates a robot without feet, e.g. a box).
    pub fn feet(mut self, feet: Vec<FootSpec>) -> Self {
        self.feet = feet;
        self
    }
    /// Sets the IMU frame (an empty name disables the IMU).
    pub fn imu_frame(mut self, name: &str) -> Self {
        self.imu_frame = name.into();
        self
    }
    /// Sets the contact solver settings.
    pub fn pgs(mut self, pgs: PgsSettings) -> Self {
        self.pgs = pgs;
        self
    }
    /// Sets the sole compliance.
    pub fn sole_compliance(mut self, c: Option<SoleCompliance>) -> Self {
        self.sole_compliance = c;
        self
    }

    /// Sets sensor noise.
    pub fn noise(mut self, noise: SensorNoise) -> Self {
        self.noise = noise;
        self
    }

    fn validate(&self) -> Result<(), SimError> {
        let bad = |name, value, reason| {
            Err(SimError::InvalidSetting {
                name,
                value,
                reason,
            })
        };
        if !(self.dt > 0.0 && self.dt <= 0.01) {
            return bad("dt", self.dt, "in (0, 0.01] s");
        }
        if !(self.friction >= 0.0 && self.friction.is_finite()) {
            return bad("friction", self.friction, "finite, ≥ 0");
        }
        if !(0.0..=1.0).contains(&self.erp) {
            return bad("erp", self.erp, "in [0, 1]");
        }
        if !(0.0..=0.1).contains(&self.prediction) {
            return bad("prediction", self.prediction, "in [0, 0.1] m");
        }
        if let Some(c) = self.sole_compliance {
            if !(c.stiffness.is_finite() && c.stiffness > 0.0) {
                return bad("sole_compliance.stiffness", c.stiffness, "finite, > 0 N/m");
            }
            if !(c.damping.is_finite() && c.damping >= 0.0) {
                return bad("sole_compliance.damping", c.damping, "finite, ≥ 0 N·s/m");
            }
        }
        if self.pgs.max_iterations == 0 {
            return bad("pgs.max_iterations", 0.0, "≥ 1");
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return bad("gravity", self.gravity.norm(), "finite");
        }
        Ok(())
    }
}

/// A spring–damper normal law for the contact points of the feet (the rubber layer of a
/// real sole), in the velocity-level solve: with stiffness k and damping c per point and step
/// h, a penetration d < 0 is removed at the rate k h / (k h + c) per step and the normal row
/// is regularised by 1 / (h (k h + c)) (the ERP/CFM form of a spring–damper). Besides being
/// closer to a real foot, the regularisation makes the force distribution over the points of a
/// sole resting on several stones unique (a rigid sole on four or more points is statically
/// indeterminate, and the solver's choice among the solutions then flickers from step to step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoleCompliance {
    /// Normal stiffness per contact point (N/m).
    pub stiffness: f64,
    /// Normal damping per contact point (N·s/m).
    pub damping: f64,
}

/// A foot resolved on the model.
#[derive(Clone, Debug)]
pub(crate) struct Foot {
    pub name: String,
    pub joint: usize,
    /// Sole frame in the joint frame.
    pub sole: Isometry3<f64>,
}

/// One active contact of the last step (internal form).
#[derive(Clone, Copy, Debug)]
struct Active {
    cand: Candidate,
    /// Rows: normal, tangent 1, tangent 2 (world).
    frame: Matrix3<f64>,
    /// Contact point in the body (joint) frame, to match contacts across steps.
    local: Vector3<f64>,
    joint: usize,
}

/// The full-dynamics simulator of a robot on a terrain.
pub struct Simulator {
    robot: Robot,
    terrain: Arc<Terrain>,
    collision: CollisionWorld,
    settings: SimSettings,
    feet: Vec<Foot>,
    imu_frame: Option<usize>,
    q: DVector<f64>,
    v: DVector<f64>,
    tau: DVector<f64>,
    time: f64,
    steps: u64,
    diverged: Option<String>,
    status: SolveStatus,
    // Workspaces, sized once.
    candidates: Vec<Candidate>,
    active: Vec<Active>,
    prev_active: Vec<(usize, Vector3<f64>, [f64; 3])>,
    bodies: Vec<usize>,
    body_of: Vec<usize>,
    arows: Vec<[[f64; 6]; 3]>,
    z6: DMatrix<f64>,
    gram: DMatrix<f64>,
    twist: Vec<[f64; 6]>,
    wrench: Vec<[f64; 6]>,
    pblocks: Vec<[[f64; 6]; 3]>,
    w: DMatrix<f64>,
    c: DVector<f64>,
    lambda: DVector<f64>,
    mu: Vec<f64>,
    damping: Vec<f64>,
    rhs: DVector<f64>,
    v_next: DVector<f64>,
    q_next: DVector<f64>,
    scratch: DVector<f64>,
    rk_q: DVector<f64>,
    rk_v: [DVector<f64>; 4],
    rk_a: [DVector<f64>; 4],
    reports: Vec<FootContacts>,
    imu_prev_velocity: Option<Vector3<f64>>,
    imu_accel_world: Vector3<f64>,
    rng: ChaCha8Rng,
}

/// Most contacts handed to the solver per step.
pub const MAX_CONTACTS: usize = 256;

impl Simulator {
    /// Loads a URDF with a free-flyer root (and its sidecar armature/damping file, if present),
    /// and builds a simulator on `terrain`.
    pub fn from_urdf(
        path: impl AsRef<Path>,
        terrain: Terrain,
        settings: SimSettings,
    ) -> Result<Self, SimError> {
        let model = Model::from_urdf_file(path, RootJoint::FreeFlyer)?;
        Self::new(model, terrain, settings)
    }

    /// Builds a simulator for a model (any root joint) on a terrain; the robot starts at the
    /// model's neutral configuration with zero velocity.
    pub fn new(
        mut model: Model,
        terrain: Terrain,
        settings: SimSettings,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        model.gravity = settings.gravity;
        let nv = model.nv;
        let nq = model.nq;
        // Collision boxes.
        let mut colliders = Vec::new();
        for g in model.collisions() {
            if let sot_dynamics::Shape::Box { half_extents } = g.shape {
                colliders.push(Collider {
                    joint: g.parent_joint,
                    local: se3_to_iso(&g.placement),
                    cuboid: parry3d_f64::shape::Cuboid::new(crate::terrain::to_parry(half_extents)),
                    foot: None,
                    radius: half_extents.norm(),
                });
            }
        }
        // Feet: the sole frame must lie on the bottom face of a box of its body.
        let mut feet = Vec::new();
        for (fi, f) in settings.feet.iter().enumerate() {
            let fid = model
                .frame_id(&f.sole_frame)
                .ok_or_else(|| SimError::UnknownFoot(f.sole_frame.clone()))?;
            let frame = &model.frames()[fid];
            let joint = frame.parent_joint;
            let sole = se3_to_iso(&frame.placement);
            let mut found = false;
            for col in colliders.iter_mut().filter(|c| c.joint == joint) {
                let p = col
                    .local
                    .inverse_transform_point(&sole.translation.vector.into());
                let h = col.cuboid.half_extents;
                if (p.z + h.z).abs() < 1e-3 && p.x.abs() <= h.x + 1e-6 && p.y.abs() <= h.y + 1e-6 {
                    col.foot = Some(fi);
                    found = true;
                }
            }
            if !found {
                return Err(SimError::MissingFootCollision(f.sole_frame.clone()));
            }
            feet.push(Foot {
                name: f.name.clone(),
                joint,
                sole,
            });
        }
        let imu_frame = if settings.imu_frame.is_empty() {
            None
        } else {
            Some(
                model
                    .frame_id(&settings.imu_frame)
                    .ok_or_else(|| SimError::UnknownFrame(settings.imu_frame.clone()))?,
            )
        };
        let damping = if settings.joint_damping {
            model.damping().iter().map(|d| d * settings.dt).collect()
        } else {
            vec![0.0; nv]
        };
        let q = DVector::from_vec(sot_dynamics::configuration::neutral(&model));
        let collision = CollisionWorld::new(colliders, &terrain, settings.prediction);
        let reports = feet
            .iter()
            .map(|f| FootContacts {
                foot: f.name.clone(),
                points: Vec::with_capacity(32),
            })
            .collect();
        let seed = settings.noise.seed;
        let nbodies = model.njoints();
        let robot = Robot::new(model);
        let mut sim = Self {
            robot,
            terrain: Arc::new(terrain),
            collision,
            feet,
            imu_frame,
            q,
            v: DVector::zeros(nv),
            tau: DVector::zeros(nv),
            time: 0.0,
            steps: 0,
            diverged: None,
            status: SolveStatus::NoContact,
            candidates: Vec::with_capacity(MAX_CONTACTS * 2),
            active: Vec::with_capacity(MAX_CONTACTS),
            prev_active: Vec::with_capacity(MAX_CONTACTS),
            bodies: Vec::with_capacity(nbodies),
            body_of: Vec::with_capacity(MAX_CONTACTS),
            arows: vec![[[0.0; 6]; 3]; MAX_CONTACTS],
            z6: DMatrix::zeros(nv, 6 * nbodies),
            gram: DMatrix::zeros(6 * nbodies, 6 * nbodies),
            twist: vec![[0.0; 6]; nbodies],
            wrench: vec![[0.0; 6]; nbodies],
            pblocks: vec![[[0.0; 6]; 3]; nbodies],
            w: DMatrix::zeros(3 * MAX_CONTACTS, 3 * MAX_CONTACTS),
            c: DVector::zeros(3 * MAX_CONTACTS),
            lambda: DVector::zeros(3 * MAX_CONTACTS),
            mu: Vec::with_capacity(MAX_CONTACTS),
            damping,
            rhs: DVector::zeros(nv),
            v_next: DVector::zeros(nv),
            q_next: DVector::zeros(nq),
            scratch: DVector::zeros(nv),
            rk_q: DVector::zeros(nq),
            rk_v: std::array::from_fn(|_| DVector::zeros(nv)),
            rk_a: std::array::from_fn(|_| DVector::zeros(nv)),
            reports,
            imu_prev_velocity: None,
            imu_accel_world: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            settings,
        };
        sim.refresh()?;
        Ok(sim)
    }

    /// The robot model (with the simulator's gravity).
    pub fn model(&self) -> &Model {
        &self.robot.model
    }
    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }
    /// The terrain, shared (it never changes): for rendering on another thread, see
    /// [`StereoCapture`](crate::camera::StereoCapture).
    pub fn shared_terrain(&self) -> Arc<Terrain> {
        Arc::clone(&self.terrain)
    }
    /// The settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }
    /// Configuration q (Pinocchio convention).
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }
    /// Velocity v (free-flyer part in the base frame).
    pub fn v(&self) -> &DVector<f64> {
        &self.v
    }
    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Status of the last contact solve.
    pub fn solver_status(&self) -> SolveStatus {
        self.status
    }
    /// Number of contact points handed to the solver in the last step.
    pub fn num_contacts(&self) -> usize {
        self.active.len()
    }
    /// Contact candidates beyond [`MAX_CONTACTS`] dropped in the last step (0 in normal use:
    /// a standing HRP-2 has 8–16).
    pub fn dropped_contacts(&self) -> usize {
        self.candidates.len().saturating_sub(MAX_CONTACTS)
    }
    /// Joint torques (nv entries, zeros on the root) applied in the last step, after saturation.
    pub fn applied_torques(&self) -> &DVector<f64> {
        &self.tau
    }
    /// Number of actuated degrees of freedom (the torque vector's length).
    pub fn n_actuated(&self) -> usize {
        self.robot.model.nv - self.root_nv()
    }

    fn root_nv(&self) -> usize {
        if self.robot.model.has_free_flyer() {
            6
        } else {
            0
        }
    }

    /// Sets the state (checked for size and finiteness; the quaternion is normalised) and clears
    /// contact history.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) -> Result<(), SimError> {
        let m = &self.robot.model;
        check("q", q, m.nq)?;
        check("v", v, m.nv)?;
        self.q.copy_from_slice(q);
        if m.has_free_flyer() {
            let n = (self.q[3].powi(2) + self.q[4].powi(2) + self.q[5].powi(2) + self.q[6].powi(2))
                .sqrt();
            if n < 1e-9 {
                return Err(SimError::InvalidSetting {
                    name: "q quaternion",
                    value: n,
                    reason: "non-zero norm",
                });
            }
            for k in 3..7 {
                self.q[k] /= n;
            }
        }
        self.v.copy_from_slice(v);
        self.diverged = None;
        self.prev_active.clear();
        self.imu_prev_velocity = None;
        self.refresh()
    }

    /// Puts the robot on the terrain: shifts the base vertically so that the lowest collision
    /// box corner touches the ground below it (exact with flat soles on flat ground).
    pub fn place_on_ground(&mut self) -> Result<(), SimError> {
        if !self.robot.model.has_free_flyer() {
            return Ok(());
        }
        self.refresh()?;
        // Sample every box face on a 9×9 grid: a stone under the middle of a sole counts.
        let mut lift = f64::NEG_INFINITY;
        for col in &self.collision.colliders {
            let pose = self.robot.joint_placement(col.joint) * col.local;
            let h = col.cuboid.half_extents;
            for axis in 0..3 {
                for sign in [-1.0, 1.0] {
                    for i in 0..9 {
                        for j in 0..9 {
                            let (s, t) = (i as f64 / 4.0 - 1.0, j as f64 / 4.0 - 1.0);
                            let local = match axis {
                                0 => nalgebra::Point3::new(sign * h.x, s * h.y, t * h.z),
                                1 => nalgebra::Point3::new(s * h.x, sign * h.y, t * h.z),
                                _ => nalgebra::Point3::new(s * h.x, t * h.y, sign * h.z),
                            };
                            let p = pose * local;
                            lift = lift.max(self.terrain.height(p.x, p.y) - p.z);
                        }
                    }
                }
            }
        }
        if lift.is_finite() {
            self.q[2] += lift;
        }
        self.prev_active.clear();
        self.refresh()
    }

    fn refresh(&mut self) -> Result<(), SimError> {
        self.robot
            .compute_terms(self.q.as_slice(), self.v.as_slice())?;
        self.update_imu(false);
        Ok(())
    }

    /// Advances by one step with actuated-joint torques `tau` (length [`Self::n_actuated`]).
    pub fn step(&mut self, tau: &[f64]) -> Result<(), SimError> {
        if let Some(report) = &self.diverged {
            return Err(SimError::Diverged {
                step: self.steps,
                time: self.time,
                report: report.clone(),
            });
        }
        let na = self.n_actuated();
        check("tau", tau, na)?;
        let off = self.root_nv();
        let limits = self.robot.model.effort_limit();
        for k in 0..na {
            let lim = limits[off + k];
            self.tau[off + k] = if self.settings.torque_limits {
                tau[k].clamp(-lim, lim)
            } else {
                tau[k]
            };
        }
        let dt = self.settings.dt;
        // Invariant: `robot.data` holds the terms of the current state.
        // Contacts.
        self.candidates.clear();
        {
            let robot = &self.robot;
            self.collision.detect(
                &self.terrain,
                |j| robot.joint_placement(j),
                &mut self.candidates,
            );
        }
        let advanced =
            if self.candidates.is_empty() && self.settings.integrator == Integrator::RungeKutta4 {
                self.active.clear();
                self.status = SolveStatus::NoContact;
                self.rk4_step()
            } else {
                self.contact_step()
            };
        // Divergence check: a non-finite intermediate (rejected by the dynamics) or result.
        let failure = match advanced {
            Err(e @ (SimError::Dynamics(_) | SimError::SingularMassMatrix(_))) => {
                Some(format!("{e} inside the step"))
            }
            Err(e) => return Err(e),
            Ok(()) => None,
        };
        if let Some(report) = failure
            .map(|f| self.state_summary(&f))
            .or_else(|| self.non_finite_report())
        {
            // Restore the terms of the last finite state.
            let _ = self
                .robot
                .compute_terms(self.q.as_slice(), self.v.as_slice());
            self.diverged = Some(report.clone());
            return Err(SimError::Diverged {
                step: self.steps,
                time: self.time,
                report,
            });
        }
        // Contact reports use the start-of-step kinematics (where the contacts were detected).
        self.update_contact_reports();
        std::mem::swap(&mut self.q, &mut self.q_next);
        std::mem::swap(&mut self.v, &mut self.v_next);
        self.steps += 1;
        self.time += dt;
        self.robot
            .compute_terms(self.q.as_slice(), self.v.as_slice())?;
        self.update_imu(true);
        Ok(())
    }

    fn non_finite_report(&self) -> Option<String> {
        let bad_q = self.q_next.iter().position(|x| !x.is_finite());
        let bad_v = self.v_next.iter().position(|x| !x.is_finite());
        if bad_q.is_none() && bad_v.is_none() {
            return None;
        }
        let what = match (bad_q, bad_v) {
            (Some(i), _) => format!("q[{i}] became non-finite"),
            (None, Some(i)) => format!("v[{i}] became non-finite"),
            _ => String::new(),
        };
        Some(self.state_summary(&what))
    }

    fn state_summary(&self, what: &str) -> String {
        format!(
            "{what}; last finite state: q[0..3] = ({:.4}, {:.4}, {:.4}), |v|∞ = {:.3e}, {} contacts, solver {:?}; the simulation is stopped (set_state restarts it)",
            self.q[0],
            self.q.get(1).copied().unwrap_or(0.0),
            self.q.get(2).copied().unwrap_or(0.0),
            self.v.amax(),
            self.active.len(),
            self.status
        )
    }

    /// Semi-implicit Euler with the contact solve (see the `contact` module).
    fn contact_step(&mut self) -> Result<(), SimError> {
        let dt = self.settings.dt;
        let nv = self.robot.model.nv;
        if !self.robot.factorize(&self.damping) {
            return Err(SimError::SingularMassMatrix(self.steps));
        }
        // v_free = v + M̃⁻¹ dt (τ − b − D v).
        for k in 0..nv {
            self.rhs[k] = dt * (self.tau[k] - self.robot.data.nle[k]) - self.damping[k] * self.v[k];
        }
        self.robot.solve(self.rhs.as_mut_slice());
        for k in 0..nv {
            self.v_next[k] = self.v[k] + self.rhs[k];
        }
        // Contact frames, Jacobians, Z = L⁻ᵀ Jᵀ.
        self.active.clear();
        self.mu.clear();
        let nc = self.candidates.len().min(MAX_CONTACTS);
        for i in 0..nc {
            let cand = self.candidates[i];
            let joint = self.collision.colliders[cand.collider].joint;
            let n = cand.normal;
            let t1 = n
                .cross(&if n.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                })
                .normalize();
            let t2 = n.cross(&t1);
            let frame = Matrix3::from_rows(&[n.transpose(), t1.transpose(), t2.transpose()]);
            let (r, t) = self.robot.joint_rt(joint);
            let local = r.transpose() * (cand.point - t);
            self.active.push(Active {
                cand,
                frame,
                local,
                joint,
            });
            self.mu.push(self.settings.friction);
        }
        // Per body (joint) in contact: its 6 × nv Jacobian at the joint origin, world-aligned
        // (J6 = [linear; angular]); a contact point p of that body has the contact-frame rows
        // A = [Rc, Rc·[p − o]×ᵀ] (3 × 6), i.e. row nᵀ ↦ (nᵀ, ((p − o) × n)ᵀ), so J = A J6.
        self.bodies.clear();
        self.body_of.clear();
        for i in 0..nc {
            let joint = self.active[i].joint;
            let bi = match self.bodies.iter().position(|&b| b == joint) {
                Some(bi) => bi,
                None => {
                    self.bodies.push(joint);
                    self.bodies.len() - 1
                }
            };
            self.body_of.push(bi);
            let (_, origin) = self.robot.joint_rt(joint);
            let a = &self.active[i];
            let r = a.cand.point - origin;
            let mut rows = [[0.0; 6]; 3];
            for (row, axis) in rows.iter_mut().zip(a.frame.row_iter()) {
                let n = axis.transpose();
                let m = r.cross(&n);
                *row = [n.x, n.y, n.z, m.x, m.y, m.z];
            }
            self.arows[i] = rows;
        }
        let nb = self.bodies.len();
        // Z6 = L⁻ᵀ J6ᵀ per body (6 columns on the body's supporting dofs), and its free twist.
        for (bi, &joint) in self.bodies.iter().enumerate() {
            let (_, origin) = self.robot.joint_rt(joint);
            let dofs = &self.robot.dofs_of_joint[joint];
            let jw = &self.robot.data.j;
            let mut twist = [0.0; 6];
            for c in 0..6 {
                self.z6.column_mut(6 * bi + c).fill(0.0);
            }
            for &k in dofs {
                let lin = Vector3::new(jw[(0, k)], jw[(1, k)], jw[(2, k)]);
                let ang = Vector3::new(jw[(3, k)], jw[(4, k)], jw[(5, k)]);
                let v = lin + ang.cross(&origin);
                let col = [v.x, v.y, v.z, ang.x, ang.y, ang.z];
                for c in 0..6 {
                    self.z6[(k, 6 * bi + c)] = col[c];
                    twist[c] += col[c] * self.v_next[k];
                }
            }
            self.twist[bi] = twist;
            for c in 0..6 {
                let mut zc = self.z6.column_mut(6 * bi + c);
                self.robot.solve_lt_on(dofs, zc.as_mut_slice());
            }
        }
        // Body Gram blocks G_ab = Z6_aᵀ Z6_b over common supporting dofs (a common prefix of the
        // root-first dof lists): the operational-space inverse inertia between bodies.
        for a in 0..nb {
            for b in a..nb {
                let (da, db) = (
                    &self.robot.dofs_of_joint[self.bodies[a]],
                    &self.robot.dofs_of_joint[self.bodies[b]],
                );
                let common = da.iter().zip(db.iter()).take_while(|(x, y)| x == y).count();
                for r in 0..6 {
                    for c in 0..6 {
                        let mut s = 0.0;
                        for &k in &da[..common] {
                            s += self.z6[(k, 6 * a + r)] * self.z6[(k, 6 * b + c)];
                        }
                        self.gram[(6 * a + r, 6 * b + c)] = s;
                        self.gram[(6 * b + c, 6 * a + r)] = s;
                    }
                }
            }
        }
        // W_ij = A_i G_{b(i) b(j)} A_jᵀ, c_i = A_i twist_b(i) + stabilisation.
        for i in 0..nc {
            let (ai, bi) = (self.arows[i], self.body_of[i]);
            // P_b = A_i G_{b(i) b} for every body b (3 × 6 each).
            for b in 0..nb {
                let mut pb = [[0.0; 6]; 3];
                for (r, row) in ai.iter().enumerate() {
                    for c in 0..6 {
                        let mut s = 0.0;
                        for (k, x) in row.iter().enumerate() {
                            s += x * self.gram[(6 * bi + k, 6 * b + c)];
                        }
                        pb[r][c] = s;
                    }
                }
                self.pblocks[b] = pb;
            }
            for j in i..nc {
                let (aj, pb) = (&self.arows[j], &self.pblocks[self.body_of[j]]);
                for r in 0..3 {
                    for c in 0..3 {
                        let s: f64 = (0..6).map(|k| pb[r][k] * aj[c][k]).sum();
                        self.w[(3 * i + r, 3 * j + c)] = s;
                        self.w[(3 * j + c, 3 * i + r)] = s;
                    }
                }
            }
            let tw = &self.twist[bi];
            for r in 0..3 {
                self.c[3 * i + r] = (0..6).map(|k| ai[r][k] * tw[k]).sum();
            }
            let d = self.active[i].cand.dist;
            let soft = self.settings.sole_compliance.filter(|_| {
                self.collision.colliders[self.active[i].cand.collider]
                    .foot
                    .is_some()
            });
            let erp = match soft {
                Some(s) => {
                    let kh = s.stiffness * dt;
                    self.w[(3 * i, 3 * i)] += 1.0 / (dt * (kh + s.damping));
                    kh / (kh + s.damping)
                }
                None => self.settings.erp,
            };
            self.c[3 * i] += if d >= 0.0 { d / dt } else { erp * d / dt };
        }
        // Warm start from the previous step's matching contacts.
        for i in 0..nc {
            let a = &self.active[i];
            let mut best = (4e-6, [0.0; 3]);
            for (joint, local, l) in &self.prev_active {
                if *joint == a.joint {
                    let d = (local - a.local).norm_squared();
                    if d < best.0 {
                        best = (d, *l);
                    }
                }
            }
            for r in 0..3 {
                self.lambda[3 * i + r] = best.1[r];
            }
        }
        self.status = if nc == 0 {
            SolveStatus::NoContact
        } else {
            // Solve on the leading m×m block without copying: the solver indexes only i, j < m.
            solve_pgs(
                &self.w,
                &self.c,
                &self.mu,
                &mut self.lambda,
                &self.settings.pgs,
            )
        };
        // v⁺ = v_free + L⁻¹ Σ_b Z6_b w_b with the body impulses w_b = Σ_{i∈b} A_iᵀ λ_i.
        if nc > 0 {
            for w in self.wrench.iter_mut().take(nb) {
                *w = [0.0; 6];
            }
            for i in 0..nc {
                let (ai, w) = (&self.arows[i], &mut self.wrench[self.body_of[i]]);
                for r in 0..3 {
                    let l = self.lambda[3 * i + r];
                    for k in 0..6 {
                        w[k] += ai[r][k] * l;
                    }
                }
            }
            self.scratch.fill(0.0);
            for (bi, &joint) in self.bodies.iter().enumerate() {
                let w = self.wrench[bi];
                for &k in &self.robot.dofs_of_joint[joint] {
                    let mut s = 0.0;
                    for c in 0..6 {
                        s += self.z6[(k, 6 * bi + c)] * w[c];
                    }
                    self.scratch[k] += s;
                }
            }
            self.robot.solve_l(self.scratch.as_mut_slice());
            for k in 0..nv {
                self.v_next[k] += self.scratch[k];
            }
        }
        self.prev_active.clear();
        for i in 0..nc {
            let a = &self.active[i];
            self.prev_active.push((
                a.joint,
                a.local,
                [
                    self.lambda[3 * i],
                    self.lambda[3 * i + 1],
                    self.lambda[3 * i + 2],
                ],
            ));
        }
        self.robot.integrate(
            &self.q,
            &self.v_next,
            dt,
            &mut self.scratch,
            &mut self.q_next,
        );
        Ok(())
    }

    /// Accelerations M⁻¹(τ − b − D v) at (`rk_q`, `rk_v[stage]`) into `rk_a[stage]`.
    fn stage_acceleration(&mut self, stage: usize) -> Result<(), SimError> {
        self.robot
            .compute_terms(self.rk_q.as_slice(), self.rk_v[stage].as_slice())?;
        if !self.robot.factorize_undamped() {
            return Err(SimError::SingularMassMatrix(self.steps));
        }
        let dt = self.settings.dt;
        let (v, a) = (&self.rk_v[stage], &mut self.rk_a[stage]);
        for k in 0..a.len() {
            a[k] = self.tau[k] - self.robot.data.nle[k] - self.damping[k] / dt * v[k];
        }
        self.robot.solve(a.as_mut_slice());
        Ok(())
    }

    /// Classical Runge–Kutta 4 on the manifold: stage i at (q ⊕ cᵢ dt vᵢ₋₁, v + cᵢ dt aᵢ₋₁),
    /// then q⁺ = q ⊕ dt Σ bᵢ vᵢ and v⁺ = v + dt Σ bᵢ aᵢ (b = 1/6, 1/3, 1/3, 1/6).
    fn rk4_step(&mut self) -> Result<(), SimError> {
        let dt = self.settings.dt;
        self.rk_q.copy_from(&self.q);
        self.rk_v[0].copy_from(&self.v);
        self.stage_acceleration(0)?;
        for (s, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
            let (head, tail) = self.rk_v.split_at_mut(s);
            tail[0].copy_from(&self.v);
            tail[0].axpy(c * dt, &self.rk_a[s - 1], 1.0);
            self.robot.integrate(
                &self.q,
                &head[s - 1],
                c * dt,
                &mut self.scratch,
                &mut self.rk_q,
            );
            self.stage_acceleration(s)?;
        }
        let w = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
        self.v_next.copy_from(&self.v);
        self.rhs.fill(0.0);
        for s in 0..4 {
            self.v_next.axpy(w[s] * dt, &self.rk_a[s], 1.0);
            self.rhs.axpy(w[s], &self.rk_v[s], 1.0);
        }
        self.robot
            .integrate(&self.q, &self.rhs, dt, &mut self.scratch, &mut self.q_next);
        Ok(())
    }

    /// Refreshes per-foot contact reports from the last solve.
    fn update_contact_reports(&mut self) {
        let dt = self.settings.dt;
        for r in &mut self.reports {
            r.points.clear();
        }
        {
            for (i, a) in self.active.iter().enumerate() {
                let Some(fi) = self.collision.colliders[a.cand.collider].foot else {
                    continue;
                };
                let l = [
                    self.lambda[3 * i],
                    self.lambda[3 * i + 1],
                    self.lambda[3 * i + 2],
                ];
                if l[0] <= 0.0 {
                    continue;
                }
                // Sole frame at the start of the step (where the contact was detected).
                let sole_world = self.sole_pose_before(fi);
                let force_world = a.frame.transpose() * Vector3::new(l[0], l[1], l[2]) / dt;
                let p = a.cand.point;
                self.reports[fi].points.push(ContactPoint {
                    position_world: p,
                    normal_world: a.cand.normal,
                    force_world,
                    position_sole: sole_world.inverse_transform_point(&p.into()).coords,
                    normal_sole: sole_world.inverse_transform_vector(&a.cand.normal),
                    force_sole: sole_world.inverse_transform_vector(&force_world),
                    penetration: (-a.cand.dist).max(0.0),
                });
            }
        }
    }

    /// IMU: classical acceleration of the IMU origin by finite difference of its velocity.
    fn update_imu(&mut self, after_step: bool) {
        let dt = self.settings.dt;
        if let Some(fid) = self.imu_frame {
            let vel = self.frame_linear_velocity_world(fid);
            if let (true, Some(prev)) = (after_step, self.imu_prev_velocity) {
                self.imu_accel_world = (vel - prev) / dt;
            }
            self.imu_prev_velocity = Some(vel);
        }
    }

    fn sole_pose_before(&self, foot: usize) -> Isometry3<f64> {
        // Robot data still holds the kinematics of the start of the step.
        self.robot.joint_placement(self.feet[foot].joint) * self.feet[foot].sole
    }

    fn frame_linear_velocity_world(&self, fid: usize) -> Vector3<f64> {
        sot_dynamics::algorithm::frame_velocity(
            &self.robot.model,
            &self.robot.data,
            fid,
            sot_dynamics::algorithm::ReferenceFrame::LocalWorldAligned,
        )
        .map(|m| m.linear)
        .unwrap_or_else(|_| Vector3::zeros())
    }

    /// World placement of an operational frame at the current state.
    pub fn frame_placement(&self, name: &str) -> Result<Isometry3<f64>, SimError> {
        let m = &self.robot.model;
        let fid = m
            .frame_id(name)
            .ok_or_else(|| SimError::UnknownFrame(name.into()))?;
        let f = &m.frames()[fid];
        Ok(self.robot_placement(f.parent_joint) * se3_to_iso(&f.placement))
    }

    fn robot_placement(&self, joint: usize) -> Isometry3<f64> {
        self.robot.joint_placement(joint)
    }

    /// Ground-truth contact points and forces per foot from the last step.
    pub fn foot_contacts(&self) -> &[FootContacts] {
        &self.reports
    }

    /// Kinetic energy ½ vᵀ M v at the current state (M includes armature).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.v.dot(&(&self.robot.data.mass_matrix * &self.v))
    }

    /// Potential energy −m gᵀ c of the current state.
    pub fn potential_energy(&self) -> f64 {
        -self.robot.data.mass * self.settings.gravity.dot(&self.robot.data.com)
    }

    pub(crate) fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }
    pub(crate) fn imu_frame_id(&self) -> Option<usize> {
        self.imu_frame
    }
    pub(crate) fn imu_accel_world(&self) -> Vector3<f64> {
        self.imu_accel_world
    }
    pub(crate) fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Base orientation quaternion (world from base) of the current state, if free-flying.
    pub fn base_orientation(&self) -> UnitQuaternion<f64> {
        if self.robot.model.has_free_flyer() {
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                self.q[6], self.q[3], self.q[4], self.q[5],
            ))
        } else {
            UnitQuaternion::identity()
        }
    }
}

pub(crate) fn check(what: &'static str, x: &[f64], expected: usize) -> Result<(), SimError> {
    if x.len() != expected {
        return Err(SimError::DimensionMismatch {
            what,
            got: x.len(),
            expected,
        });
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(SimError::NonFiniteInput {
            what,
            index,
            value: x[index],
        });
    }
    Ok(())
}
