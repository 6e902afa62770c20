//! A standing scenario shared by tests, benchmarks and examples: HRP-2's half-sitting posture
//! held by a joint PD controller.

use sot_dynamics::{Data, Model, algorithm};

use crate::error::SimError;
use crate::sim::Simulator;

/// HRP-2's half-sitting posture (legs bent with flat feet, arms slightly open); joints the model
/// lacks are skipped.
pub fn half_sitting(model: &Model) -> Vec<f64> {
    let mut q = sot_dynamics::configuration::neutral(model);
    let mut set = |name: &str, value: f64| {
        if let Some(j) = model.joint_id(name) {
            q[model.idx_q(j)] = value;
        }
    };
    for side in ["R", "L"] {
        set(&format!("{side}LEG_JOINT2"), -0.4538);
        set(&format!("{side}LEG_JOINT3"), 0.8727);
        set(&format!("{side}LEG_JOINT4"), -0.4189);
        set(&format!("{side}ARM_JOINT0"), 0.2618);
        set(&format!("{side}ARM_JOINT3"), -std::f64::consts::FRAC_PI_6);
    }
    set("RARM_JOINT1", -0.1745);
    set("LARM_JOINT1", 0.1745);
    q
}

/// A joint PD posture controller τ = Kp (q_ref − q) − Kd v on the actuated joints, with gains
/// scaled by the mass-matrix diagonal at the reference: Kp = ω² Mᵢᵢ, Kd = 2ζω Mᵢᵢ.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPd {
    /// Reference configuration (nq entries).
    pub q_ref: Vec<f64>,
    /// Proportional gains (actuated joints).
    pub kp: Vec<f64>,
    /// Derivative gains (actuated joints).
    pub kd: Vec<f64>,
}

impl JointPd {
    /// Gains for natural frequency `omega` (rad/s) and damping ratio `zeta`.
    pub fn new(model: &Model, q_ref: Vec<f64>, omega: f64, zeta: f64) -> Result<Self, SimError> {
        let mut data = Data::new(model);
        algorithm::crba(model, &mut data, &q_ref)?;
        let off = if model.has_free_flyer() { 6 } else { 0 };
        let (kp, kd) = (off..model.nv)
            .map(|k| {
                let m = data.mass_matrix[(k, k)];
                (omega * omega * m, 2.0 * zeta * omega * m)
            })
            .unzip();
        Ok(Self { q_ref, kp, kd })
    }

    /// Torques for the simulator's current state into `tau` (actuated joints).
    pub fn torques(&self, sim: &Simulator, tau: &mut [f64]) {
        let (q, v) = (sim.q(), sim.v());
        let (oq, ov) = if sim.model().has_free_flyer() {
            (7, 6)
        } else {
            (0, 0)
        };
        for (k, t) in tau.iter_mut().enumerate() {
            *t = self.kp[k] * (self.q_ref[oq + k] - q[oq + k]) - self.kd[k] * v[ov + k];
        }
    }
}

/// Builds HRP-2 standing in half-sitting on `terrain`, placed on the ground, with its PD.
pub fn standing_hrp2(
    urdf: impl AsRef<std::path::Path>,
    terrain: crate::terrain::Terrain,
    settings: crate::sim::SimSettings,
) -> Result<(Simulator, JointPd), SimError> {
    let mut sim = Simulator::from_urdf(urdf, terrain, settings)?;
    let q_ref = half_sitting(sim.model());
    let nv = sim.model().nv;
    sim.set_state(&q_ref, &vec![0.0; nv])?;
    sim.place_on_ground()?;
    let pd = JointPd::new(sim.model(), q_ref, 40.0, 1.0)?;
    Ok((sim, pd))
}
