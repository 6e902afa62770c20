//! The swing phases of Sec. 3.3: from the footprint and the lift-off / touchdown times that
//! the pattern generator plans, phase 1 goes to a mid-point at a set height and phase 2 down
//! to the target, whose height comes from the ground model (Sec. 4.2). Each phase is an end
//! pose, end velocity and end time for the interpolation task of Appendix A (Eq. A.4).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::error::ComplianceError;
use crate::geometry::SoleGeometry;
use crate::ground::{FootRect, GroundModel};

/// A footprint as the pattern generator plans it: where and when (plain numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Target sole position x (world, m).
    pub x: f64,
    /// Target sole position y (world, m).
    pub y: f64,
    /// Target sole yaw (rad).
    pub yaw: f64,
    /// Lift-off time (s).
    pub lift_off_time: f64,
    /// Touchdown time (s).
    pub touchdown_time: f64,
}

impl Footprint {
    /// Checks the numbers are finite and lift-off comes before touchdown.
    pub fn validate(&self) -> Result<(), ComplianceError> {
        let all = [
            self.x,
            self.y,
            self.yaw,
            self.lift_off_time,
            self.touchdown_time,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(ComplianceError::NonFinite { what: "footprint" });
        }
        if self.touchdown_time <= self.lift_off_time {
            return Err(ComplianceError::InvalidFootprint {
                why: "touchdown time must come after lift-off time",
            });
        }
        Ok(())
    }
}

/// Target of the swing interpolation task (Appendix A): reach `end_pose` with the given
/// end velocities at `end_time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingTarget {
    /// Sole pose to reach (world).
    pub end_pose: Isometry3<f64>,
    /// Linear velocity of the sole origin at the end (world, m/s).
    pub end_linear_velocity: Vector3<f64>,
    /// Angular velocity of the sole at the end (world, rad/s).
    pub end_angular_velocity: Vector3<f64>,
    /// Time at which the end pose is reached (s).
    pub end_time: f64,
}

/// Where the phase-2 target height came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeightSource {
    /// The ground model's highest point under the foot rectangle.
    GroundModel {
        /// Its confidence.
        confidence: f64,
    },
    /// The ground model was unsure or blind there: flat ground at the lift-off height (the
    /// pattern generator's assumption).
    FlatAssumption {
        /// The model's confidence (0 when it knew nothing).
        confidence: f64,
    },
}

/// Settings of the swing phases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingSettings {
    /// Height of the phase-1 mid-point above the higher of lift-off and target (m).
    pub step_height: f64,
    /// Fraction of the swing time spent in phase 1, in (0, 1). Default 0.5 (halfway).
    pub midpoint_fraction: f64,
    /// Downward speed at the end of phase 2 (m/s): the foot arrives slowly (Sec. 4.2) and
    /// keeps descending if no contact was found.
    pub touchdown_speed: f64,
    /// Height above the target at which phase 2 ends its descent: the last `approach_height`
    /// is covered at `touchdown_speed`, straight down (m). Phase 2's linear-acceleration
    /// profile (Eq. A.4) slows to `touchdown_speed` only in its last millimetres (at 5 cm/s
    /// it still descends at 14 cm/s 3 mm above the target), so a ground met a little early
    /// is hit fast; the approach makes Sec. 4.2's slow arrival hold over a band of heights.
    /// Its duration, `approach_height / touchdown_speed`, is taken from phase 2 and capped at
    /// half of it. Default 0 (none).
    pub approach_height: f64,
    /// Below this confidence the ground model is not trusted for the target height.
    pub min_confidence: f64,
    /// Grid size of the ground query under the foot rectangle.
    pub ground_samples: usize,
}

impl Default for SwingSettings {
    fn default() -> Self {
        Self {
            step_height: 0.05,
            midpoint_fraction: 0.5,
            touchdown_speed: 0.02,
            approach_height: 0.0,
            min_confidence: 0.5,
            ground_samples: 5,
        }
    }
}

impl SwingSettings {
    /// Checks every value is finite and in range.
    pub fn validate(&self) -> Result<(), ComplianceError> {
        let bad = |name, why| Err(ComplianceError::InvalidSetting { name, why });
        if !(self.step_height.is_finite() && self.step_height > 0.0) {
            return bad("step_height", "must be finite and > 0");
        }
        if !(self.midpoint_fraction > 0.0 && self.midpoint_fraction < 1.0) {
            return bad("midpoint_fraction", "must be in (0, 1)");
        }
        if !(self.touchdown_speed.is_finite() && self.touchdown_speed > 0.0) {
            return bad("touchdown_speed", "must be finite and > 0");
        }
        if !(self.approach_height.is_finite() && self.approach_height >= 0.0) {
            return bad("approach_height", "must be finite and >= 0");
        }
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return bad("min_confidence", "must be in [0, 1]");
        }
        if self.ground_samples < 2 || self.ground_samples > 64 {
            return bad("ground_samples", "must be in [2, 64]");
        }
        Ok(())
    }
}

/// Both swing phases of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingPlan {
    /// Sole pose at lift-off.
    pub lift_off_pose: Isometry3<f64>,
    /// The footprint planned.
    pub footprint: Footprint,
    /// Phase 1: to the mid-point at the step height.
    pub phase1: SwingTarget,
    /// Phase 2: down to the target, or to [`SwingSettings::approach_height`] above it when
    /// `approach` follows.
    pub phase2: SwingTarget,
    /// The end of phase 2 at constant touchdown speed from `phase2`'s end, above the target,
    /// down to the target ([`SwingSettings::approach_height`]); `None` without one.
    pub approach: Option<SwingTarget>,
    /// Target sole height (world z, m).
    pub target_height: f64,
    /// Where the target height came from.
    pub height_source: HeightSource,
}

impl SwingPlan {
    /// Phase 2's target at `time`: `phase2` until its end time, then the approach if any.
    pub fn phase2_target_at(&self, time: f64) -> SwingTarget {
        match self.approach {
            Some(a) if time >= self.phase2.end_time => a,
            _ => self.phase2,
        }
    }

    /// The target that ends phase 2 (the approach when there is one): where the sole is at the
    /// planned touchdown time.
    pub fn phase2_end(&self) -> SwingTarget {
        self.approach.unwrap_or(self.phase2)
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let r = a.rem_euclid(two_pi);
    if r > core::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}

/// Yaw of a sole pose (rotation about world z of its x axis).
pub fn yaw_of(pose: &Isometry3<f64>) -> f64 {
    let x = pose.rotation * Vector3::x();
    x.y.atan2(x.x)
}

/// Plans both swing phases (Sec. 3.3, Sec. 4.2). The sole stays flat (yaw only), as in the
/// paper, whose method is limited to horizontal ground; the ground normal is not used for
/// the target orientation. Phase 1 ends halfway (in x, y and yaw) at
/// `step_height` above the higher of the lift-off and target heights, moving horizontally
/// at the step's mean velocity; phase 2 ends on the target footprint, flat, at the ground
/// model's highest point under the sole, moving down at `touchdown_speed`.
pub fn plan_swing<G: GroundModel + ?Sized>(
    lift_off_pose: &Isometry3<f64>,
    footprint: &Footprint,
    sole: &SoleGeometry,
    ground: &G,
    settings: &SwingSettings,
) -> Result<SwingPlan, ComplianceError> {
    footprint.validate()?;
    let p0 = lift_off_pose.translation.vector;
    if p0.iter().any(|v| !v.is_finite())
        || lift_off_pose.rotation.coords.iter().any(|v| !v.is_finite())
    {
        return Err(ComplianceError::NonFinite {
            what: "lift-off pose",
        });
    }
    let rect = FootRect::from_sole(sole);
    let sample = ground.max_height_under(
        &rect,
        footprint.x,
        footprint.y,
        footprint.yaw,
        settings.ground_samples,
    );
    let (target_height, height_source) = match sample {
        Some(g) if g.confidence >= settings.min_confidence => (
            g.height,
            HeightSource::GroundModel {
                confidence: g.confidence,
            },
        ),
        other => (
            p0.z,
            HeightSource::FlatAssumption {
                confidence: other.map_or(0.0, |g| g.confidence),
            },
        ),
    };
    let duration = footprint.touchdown_time - footprint.lift_off_time;
    let t_mid = footprint.lift_off_time + settings.midpoint_fraction * duration;
    let yaw0 = yaw_of(lift_off_pose);
    let dyaw = wrap_angle(footprint.yaw - yaw0);
    let target = Vector3::new(footprint.x, footprint.y, target_height);
    let mid = Vector3::new(
        0.5 * (p0.x + target.x),
        0.5 * (p0.y + target.y),
        p0.z.max(target_height) + settings.step_height,
    );
    let mean_velocity = Vector3::new(
        (target.x - p0.x) / duration,
        (target.y - p0.y) / duration,
        0.0,
    );
    let phase1 = SwingTarget {
        end_pose: Isometry3::from_parts(
            Translation3::from(mid),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw0 + 0.5 * dyaw),
        ),
        end_linear_velocity: mean_velocity,
        end_angular_velocity: Vector3::new(0.0, 0.0, dyaw / duration),
        end_time: t_mid,
    };
    let end_pose = Isometry3::from_parts(
        Translation3::from(target),
        UnitQuaternion::from_euler_angles(0.0, 0.0, footprint.yaw),
    );
    let final_target = SwingTarget {
        end_pose,
        end_linear_velocity: Vector3::new(0.0, 0.0, -settings.touchdown_speed),
        end_angular_velocity: Vector3::zeros(),
        end_time: footprint.touchdown_time,
    };
    let approach_time = (settings.approach_height / settings.touchdown_speed)
        .min(0.5 * (footprint.touchdown_time - t_mid));
    let (phase2, approach) = if approach_time > 0.0 {
        let mut above = end_pose;
        above.translation.vector.z += approach_time * settings.touchdown_speed;
        (
            SwingTarget {
                end_pose: above,
                end_time: footprint.touchdown_time - approach_time,
                ..final_target
            },
            Some(final_target),
        )
    } else {
        (final_target, None)
    };
    Ok(SwingPlan {
        lift_off_pose: *lift_off_pose,
        footprint: *footprint,
        phase1,
        phase2,
        approach,
        target_height,
        height_source,
    })
}
