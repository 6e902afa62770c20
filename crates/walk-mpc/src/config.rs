//! Configuration of the pattern generator (defaults suited to HRP-2) and the velocity command.

use crate::error::WalkError;
use crate::geometry::{FootGeometry, Reachability};

/// Velocity command in the robot (waist) frame: forward, lateral (m/s) and turning (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VelocityCommand {
    /// Forward velocity (m/s).
    pub vx: f64,
    /// Lateral velocity, positive to the left (m/s).
    pub vy: f64,
    /// Yaw rate, positive counter-clockwise (rad/s).
    pub omega: f64,
}

impl VelocityCommand {
    /// A command from its components.
    pub fn new(vx: f64, vy: f64, omega: f64) -> Self {
        VelocityCommand { vx, vy, omega }
    }
    /// Whether all components are (numerically) zero.
    pub fn is_zero(&self) -> bool {
        self.vx.abs() < 1e-9 && self.vy.abs() < 1e-9 && self.omega.abs() < 1e-9
    }
    pub(crate) fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.omega.is_finite()
    }
}

/// Who decides when the swing foot touches down.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TouchdownMode {
    /// The foot lands at the planned time and pose (stand-alone use, the `walk` example).
    Nominal,
    /// The foot lands when [`PatternGenerator::touchdown`](crate::PatternGenerator::touchdown)
    /// is called (closed loop: early, late, higher or rotated landings).
    External,
}

/// Weights of the cost (13) plus a small footstep regularisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// α: CoM velocity tracking at every sample, as printed in Eq. (13).
    pub velocity: f64,
    /// Tracking of the CoM velocity averaged over the horizon, `(x_{k+N} − x_k)/(N T)`,
    /// against the averaged reference (Herdt et al.'s later "mean velocity" variant). Over a
    /// horizon of one gait cycle (N T = two steps) the lateral sway averages out, so the mean
    /// walking speed is tracked without flattening the sway the ZMP centring asks for.
    pub mean_velocity: f64,
    /// Pull of the capture point `x + ẋ/ω₀` at the end of the horizon toward the last ZMP
    /// reference: stops the preview from "falling" cheaply at its end, which otherwise lets
    /// each plan promise a speed that the next plan postpones again.
    pub terminal_capture: f64,
    /// β: ZMP centring on the feet (Eq. 14-15).
    pub zmp: f64,
    /// γ: CoM jerk.
    pub jerk: f64,
    /// Pull of the capture point `x + ẋ/ω₀` toward the centroid of a sensed support polygon
    /// (see `HerdtMpc::set_support_polygon`) at each sample of that foot's single support:
    /// on a support smaller than the sole the CoM must come over it before the lift-off.
    /// Only acts while a sensed polygon is set.
    pub support_capture: f64,
    /// Pull of each footstep toward its nominal place (keeps H positive definite when a
    /// footstep is beyond the horizon, e.g. while standing).
    pub footstep: f64,
}

impl Default for Weights {
    /// Tuned on the default HRP-2 gait: mean speed within 4% of the command forward,
    /// sideways and turning, with the ZMP about 2 cm from the sole centres.
    fn default() -> Self {
        Weights {
            velocity: 0.1,
            mean_velocity: 10.0,
            terminal_capture: 2.0,
            zmp: 1.0,
            jerk: 1e-6,
            footstep: 1e-3,
            support_capture: 1.0,
        }
    }
}

/// Parameters of the pattern generator. Build with `WalkConfig::default()` and the `with_*`
/// methods; [`WalkConfig::validate`] is called by the constructor.
#[derive(Clone, Debug, PartialEq)]
pub struct WalkConfig {
    /// T, MPC sampling period (s).
    pub sampling_period: f64,
    /// N, horizon length (samples).
    pub horizon: usize,
    /// z_c, constant CoM height above the ground (m).
    pub com_height: f64,
    /// g (m/s²).
    pub gravity: f64,
    /// Control tick (s) at which [`PatternGenerator::tick`](crate::PatternGenerator::tick)
    /// advances.
    pub control_period: f64,
    /// Single-support duration (s).
    pub single_support: f64,
    /// Double-support duration between steps (s).
    pub double_support: f64,
    /// Double support before the first lift-off when starting from standstill (s).
    pub start_double_support: f64,
    /// Sole size.
    pub foot: FootGeometry,
    /// ZMP security margin inside each sole edge (m).
    pub security_margin: f64,
    /// Extra margin (m) on the sampled ZMP constraints for the motion between the constrained
    /// instants (the samples and the middle of the first interval): there the ZMP is a cubic
    /// whose bulge beyond its values at those instants is at most (T/2)²/8 · |ẍ| (about
    /// 0.6 mm for |ẍ| ≤ 2 m/s²), so `security_margin` holds at every control tick.
    pub interpolation_allowance: f64,
    /// Lateral distance between the feet centres when standing (m).
    pub feet_distance: f64,
    /// Footstep reachability region.
    pub reachability: Reachability,
    /// Cost weights.
    pub weights: Weights,
    /// Who decides touchdown.
    pub touchdown: TouchdownMode,
    /// Fraction of the step-limit velocity a command may use before it is clamped.
    pub velocity_safety: f64,
    /// Largest forward offset between the feet (m) and yaw difference (rad) accepted as a
    /// final stance when stopping.
    pub stop_tolerance: (f64, f64),
    /// State feedback in [0, 1]: at each MPC iteration the CoM state the plan starts from
    /// (position and velocity) moves this share of the way to the last one given to
    /// `HerdtMpc::observe_com` (Wieber 2006's closed loop). 0, the default, plans from the
    /// previous plan's state alone (open loop, as in Herdt et al. 2010).
    pub com_feedback: f64,
}

impl Default for WalkConfig {
    fn default() -> Self {
        WalkConfig {
            sampling_period: 0.1,
            horizon: 16,
            com_height: 0.814,
            gravity: 9.81,
            control_period: 0.001,
            single_support: 0.7,
            double_support: 0.1,
            start_double_support: 0.6,
            foot: FootGeometry {
                length: 0.24,
                width: 0.14,
            },
            security_margin: 0.02,
            interpolation_allowance: 1e-3,
            feet_distance: 0.19,
            reachability: Reachability::default(),
            weights: Weights::default(),
            touchdown: TouchdownMode::Nominal,
            velocity_safety: 0.9,
            stop_tolerance: (0.04, 0.05),
            com_feedback: 0.0,
        }
    }
}

macro_rules! with {
    ($name:ident, $field:ident, $ty:ty) => {
        #[doc = concat!("Sets `", stringify!($field), "`.")]
        pub fn $name(mut self, v: $ty) -> Self {
            self.$field = v;
            self
        }
    };
}

impl WalkConfig {
    with!(with_sampling_period, sampling_period, f64);
    with!(with_horizon, horizon, usize);
    with!(with_com_height, com_height, f64);
    with!(with_control_period, control_period, f64);
    with!(with_single_support, single_support, f64);
    with!(with_double_support, double_support, f64);
    with!(with_start_double_support, start_double_support, f64);
    with!(with_foot, foot, FootGeometry);
    with!(with_security_margin, security_margin, f64);
    with!(with_interpolation_allowance, interpolation_allowance, f64);
    with!(with_feet_distance, feet_distance, f64);
    with!(with_reachability, reachability, Reachability);
    with!(with_weights, weights, Weights);
    with!(with_com_feedback, com_feedback, f64);
    with!(with_touchdown, touchdown, TouchdownMode);

    /// Step period: single plus double support (s).
    pub fn step_period(&self) -> f64 {
        self.single_support + self.double_support
    }

    /// Checks every value; names the first one out of range.
    pub fn validate(&self) -> Result<(), WalkError> {
        let bad = |what: String| Err(WalkError::InvalidConfig { what });
        let pos = [
            (self.sampling_period, "sampling_period"),
            (self.com_height, "com_height"),
            (self.gravity, "gravity"),
            (self.control_period, "control_period"),
            (self.single_support, "single_support"),
            (self.double_support, "double_support"),
            (self.start_double_support, "start_double_support"),
            (self.foot.length, "foot.length"),
            (self.foot.width, "foot.width"),
            (self.feet_distance, "feet_distance"),
            (self.velocity_safety, "velocity_safety"),
            (self.weights.zmp, "weights.zmp"),
            (self.weights.jerk, "weights.jerk"),
            (self.weights.footstep, "weights.footstep"),
        ];
        for (v, name) in pos {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and positive, got {v}"));
            }
        }
        let w = &self.weights;
        if ![w.velocity, w.mean_velocity, w.terminal_capture]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return bad("velocity weights must be finite and ≥ 0".into());
        }
        if !(0.0..=1.0).contains(&self.com_feedback) {
            return bad(format!(
                "com_feedback must be in [0, 1], got {}",
                self.com_feedback
            ));
        }
        if self.horizon < 2 {
            return bad(format!("horizon must be at least 2, got {}", self.horizon));
        }
        if self.control_period > self.sampling_period {
            return bad("control_period must not exceed sampling_period".into());
        }
        let m = self.security_margin + self.interpolation_allowance;
        if !(self.security_margin >= 0.0
            && self.interpolation_allowance >= 0.0
            && m.is_finite()
            && 2.0 * m < self.foot.width.min(self.foot.length))
        {
            return bad(format!(
                "security_margin {m} must be ≥ 0 and leave a non-empty sole"
            ));
        }
        let r = &self.reachability;
        if r.left_vertices.len() < 3 || r.left_vertices.len() > 16 {
            return bad("reachability polygon needs 3 to 16 vertices".into());
        }
        if !(r.max_relative_yaw.is_finite() && r.max_relative_yaw >= 0.0) {
            return bad("reachability.max_relative_yaw must be finite and ≥ 0".into());
        }
        let v = &r.left_vertices;
        for i in 0..v.len() {
            let (a, b, c) = (v[i], v[(i + 1) % v.len()], v[(i + 2) % v.len()]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            if cross.is_nan() || cross <= 0.0 {
                return bad("reachability polygon must be convex and counter-clockwise".into());
            }
        }
        let (ylo, yhi) = r.y_range();
        if !(ylo <= self.feet_distance && self.feet_distance <= yhi)
            || r.x_range_at(self.feet_distance)
                .is_none_or(|(lo, hi)| !(lo <= 0.0 && 0.0 <= hi))
        {
            return bad("the standing stance must lie inside the reachability polygon".into());
        }
        Ok(())
    }
}
