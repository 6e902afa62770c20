//! Sensor readings: joint encoders, waist IMU, ground-truth base pose, per-foot contacts.

use nalgebra::{DVector, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr_free::gaussian;

use crate::sim::Simulator;

/// Standard deviations (and constant biases) of the sensor noise; all zero by default.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SensorNoise {
    /// Seed of the noise generator.
    pub seed: u64,
    /// Encoder position noise (rad).
    pub encoder_position: f64,
    /// Encoder velocity noise (rad/s).
    pub encoder_velocity: f64,
    /// Gyroscope white noise (rad/s).
    pub gyro: f64,
    /// Gyroscope constant bias (rad/s, IMU frame).
    pub gyro_bias: [f64; 3],
    /// Accelerometer white noise (m/s²).
    pub accel: f64,
    /// Accelerometer constant bias (m/s², IMU frame).
    pub accel_bias: [f64; 3],
    /// Orientation noise (rad, small random rotation).
    pub orientation: f64,
}

/// Joint encoder reading of the actuated joints, in model order.
#[derive(Clone, Debug, PartialEq)]
pub struct Encoders {
    /// Joint positions (rad or m).
    pub q: DVector<f64>,
    /// Joint velocities.
    pub v: DVector<f64>,
}

/// IMU reading, in the IMU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuReading {
    /// Orientation of the IMU frame in the world.
    pub orientation: UnitQuaternion<f64>,
    /// Angular velocity (IMU frame).
    pub angular_velocity: Vector3<f64>,
    /// Specific force a − g (IMU frame): (0, 0, 9.81) at rest.
    pub linear_acceleration: Vector3<f64>,
}

/// Ground-truth pose and velocity of the base (free-flyer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasePose {
    /// Position (world).
    pub position: Vector3<f64>,
    /// Orientation (world from base).
    pub orientation: UnitQuaternion<f64>,
    /// Linear velocity of the base origin (world).
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity (world).
    pub angular_velocity: Vector3<f64>,
}

/// One contact point of a foot, exactly as applied by the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Point on the sole (world).
    pub position_world: Vector3<f64>,
    /// Terrain normal (world).
    pub normal_world: Vector3<f64>,
    /// Contact force on the foot (N, world): impulse / dt.
    pub force_world: Vector3<f64>,
    /// Point in the sole frame.
    pub position_sole: Vector3<f64>,
    /// Normal in the sole frame.
    pub normal_sole: Vector3<f64>,
    /// Force in the sole frame.
    pub force_sole: Vector3<f64>,
    /// Penetration depth (m, ≥ 0).
    pub penetration: f64,
}

/// The contacts of one foot.
#[derive(Clone, Debug, PartialEq)]
pub struct FootContacts {
    /// Foot name.
    pub foot: String,
    /// Points with a positive normal force.
    pub points: Vec<ContactPoint>,
}

impl FootContacts {
    /// Total force on the foot (world).
    pub fn total_force_world(&self) -> Vector3<f64> {
        self.points.iter().map(|p| p.force_world).sum()
    }
}

mod rand_distr_free {
    use rand::Rng;
    /// Standard normal sample (Box–Muller).
    pub fn gaussian<R: Rng + ?Sized>(rng: &mut R) -> f64 {
        let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

fn noisy<R: Rng + ?Sized>(rng: &mut R, std: f64) -> f64 {
    if std > 0.0 { std * gaussian(rng) } else { 0.0 }
}

impl Simulator {
    /// Reads the encoders (with the configured noise) into `out` (sized on first use).
    pub fn read_encoders(&mut self, out: &mut Encoders) {
        let m = self.model();
        let (oq, ov) = if m.has_free_flyer() { (7, 6) } else { (0, 0) };
        let (nq, nv) = (m.nq - oq, m.nv - ov);
        if out.q.len() != nq {
            out.q = DVector::zeros(nq);
        }
        if out.v.len() != nv {
            out.v = DVector::zeros(nv);
        }
        let noise = self.settings().noise;
        for k in 0..nq {
            let x = self.q()[oq + k];
            out.q[k] = x + noisy(self.rng(), noise.encoder_position);
        }
        for k in 0..nv {
            let x = self.v()[ov + k];
            out.v[k] = x + noisy(self.rng(), noise.encoder_velocity);
        }
    }

    /// Allocating convenience form of [`Self::read_encoders`].
    pub fn encoders(&mut self) -> Encoders {
        let mut e = Encoders {
            q: DVector::zeros(0),
            v: DVector::zeros(0),
        };
        self.read_encoders(&mut e);
        e
    }

    /// Ground-truth base pose and velocity.
    pub fn base_pose(&self) -> BasePose {
        let q = self.q();
        let v = self.v();
        if !self.model().has_free_flyer() {
            return BasePose {
                position: Vector3::zeros(),
                orientation: UnitQuaternion::identity(),
                linear_velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
            };
        }
        let r = self.base_orientation();
        BasePose {
            position: Vector3::new(q[0], q[1], q[2]),
            orientation: r,
            linear_velocity: r * Vector3::new(v[0], v[1], v[2]),
            angular_velocity: r * Vector3::new(v[3], v[4], v[5]),
        }
    }

    /// The IMU reading (with noise), or `None` when the IMU is disabled.
    pub fn imu(&mut self) -> Option<ImuReading> {
        let fid = self.imu_frame_id()?;
        let robot = self.robot();
        let frame = &robot.model.frames()[fid];
        let pose =
            robot.joint_placement(frame.parent_joint) * crate::robot::se3_to_iso(&frame.placement);
        let vel = sot_dynamics::algorithm::frame_velocity(
            &robot.model,
            &robot.data,
            fid,
            sot_dynamics::algorithm::ReferenceFrame::Local,
        )
        .map(|m| m.angular)
        .unwrap_or_else(|_| Vector3::zeros());
        let g = self.settings().gravity;
        let specific = pose.rotation.inverse() * (self.imu_accel_world() - g);
        let n = self.settings().noise;
        let rng = self.rng();
        let w = vel
            + Vector3::from(n.gyro_bias)
            + Vector3::new(noisy(rng, n.gyro), noisy(rng, n.gyro), noisy(rng, n.gyro));
        let a = specific
            + Vector3::from(n.accel_bias)
            + Vector3::new(
                noisy(rng, n.accel),
                noisy(rng, n.accel),
                noisy(rng, n.accel),
            );
        let dr = Vector3::new(
            noisy(rng, n.orientation),
            noisy(rng, n.orientation),
            noisy(rng, n.orientation),
        );
        Some(ImuReading {
            orientation: pose.rotation * UnitQuaternion::from_scaled_axis(dr),
            angular_velocity: w,
            linear_acceleration: a,
        })
    }
}
