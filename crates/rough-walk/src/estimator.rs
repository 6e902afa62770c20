//! Base-state estimator: orientation and angular velocity from the IMU, position and linear
//! velocity from the kinematics of the supporting feet fused with the IMU's acceleration by a
//! complementary filter. The controller's world frame is the one this estimator defines.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sot_dynamics::{Data, FrameId, Model, ReferenceFrame, algorithm};
use walk_sim::sensors::{Encoders, ImuReading};

use crate::error::RoughWalkError;

/// Gains of the complementary filter (time constants in seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorSettings {
    /// Time constant pulling the integrated velocity to the leg-kinematics velocity (s).
    pub velocity_time_constant: f64,
    /// Time constant pulling the integrated position to the leg-kinematics position (s).
    pub position_time_constant: f64,
    /// Normal force above which a foot counts as supporting (N).
    pub contact_force: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            velocity_time_constant: 0.01,
            position_time_constant: 0.02,
            contact_force: 40.0,
        }
    }
}

/// The estimated free-flyer state and the full (q, v) the controller uses.
pub struct BaseEstimator {
    model: Model,
    data: Data,
    settings: EstimatorSettings,
    soles: [FrameId; 2],
    imu_in_base: UnitQuaternion<f64>,
    /// Sole placements relative to the base position (world axes), from the last update.
    rel: [Isometry3<f64>; 2],
    anchors: [Option<Vector3<f64>>; 2],
    p: Vector3<f64>,
    vel: Vector3<f64>,
    r: UnitQuaternion<f64>,
    q: Vec<f64>,
    v: Vec<f64>,
    qk: Vec<f64>,
    vk: Vec<f64>,
    zero: Vec<f64>,
}

impl BaseEstimator {
    /// An estimator for `model` (free-flyer) whose feet are the sole frames `soles`
    /// (`[left, right]`), starting from the known initial state (q, v).
    pub fn new(
        model: &Model,
        soles: [&str; 2],
        imu_frame: &str,
        q0: &[f64],
        v0: &[f64],
        settings: EstimatorSettings,
    ) -> Result<Self, RoughWalkError> {
        let frame = |n: &str| {
            model
                .frame_id(n)
                .ok_or_else(|| RoughWalkError::MissingFrame(n.into()))
        };
        let soles = [frame(soles[0])?, frame(soles[1])?];
        let imu = frame(imu_frame)?;
        let imu_in_base = model.frames()[imu].placement.quaternion();
        let r =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q0[6], q0[3], q0[4], q0[5]));
        let mut me = Self {
            data: Data::new(model),
            model: model.clone(),
            settings,
            soles,
            imu_in_base,
            rel: [Isometry3::identity(); 2],
            anchors: [None; 2],
            p: Vector3::new(q0[0], q0[1], q0[2]),
            vel: r * Vector3::new(v0[0], v0[1], v0[2]),
            r,
            q: q0.to_vec(),
            v: v0.to_vec(),
            qk: q0.to_vec(),
            vk: v0.to_vec(),
            zero: vec![0.0; model.nv],
        };
        me.kinematics()?;
        Ok(me)
    }

    /// Forward kinematics with the base at the origin (estimated orientation, joint encoders).
    fn kinematics(&mut self) -> Result<(), RoughWalkError> {
        self.qk.copy_from_slice(&self.q);
        self.qk[0] = 0.0;
        self.qk[1] = 0.0;
        self.qk[2] = 0.0;
        self.vk.copy_from_slice(&self.v);
        self.vk[0] = 0.0;
        self.vk[1] = 0.0;
        self.vk[2] = 0.0;
        algorithm::forward_kinematics(&self.model, &mut self.data, &self.qk, &self.vk, &self.zero)?;
        for i in 0..2 {
            let m = algorithm::frame_placement(&self.model, &self.data, self.soles[i])?;
            self.rel[i] = to_iso(&m);
        }
        Ok(())
    }

    /// Sole velocity (world axes) relative to a base with zero linear velocity.
    fn rel_velocity(&self, i: usize) -> Result<Vector3<f64>, RoughWalkError> {
        Ok(algorithm::frame_velocity(
            &self.model,
            &self.data,
            self.soles[i],
            ReferenceFrame::LocalWorldAligned,
        )?
        .linear)
    }

    /// One update at period `dt` from the encoders, the IMU and the feet's normal forces
    /// (`[left, right]`, N).
    pub fn update(
        &mut self,
        enc: &Encoders,
        imu: &ImuReading,
        normal_force: [f64; 2],
        g: Vector3<f64>,
        dt: f64,
    ) -> Result<(), RoughWalkError> {
        // Orientation and angular velocity (base frame) from the IMU.
        self.r = imu.orientation * self.imu_in_base.inverse();
        let w_base = self.imu_in_base * imu.angular_velocity;
        let qr = self.r.into_inner();
        self.q[3] = qr.i;
        self.q[4] = qr.j;
        self.q[5] = qr.k;
        self.q[6] = qr.w;
        self.q[7..].copy_from_slice(enc.q.as_slice());
        self.v[3] = w_base.x;
        self.v[4] = w_base.y;
        self.v[5] = w_base.z;
        self.v[6..].copy_from_slice(enc.v.as_slice());
        self.kinematics()?;
        // Leg kinematics of the supporting feet, weighted by their load. A loaded sole sinks
        // into the ground by its compliance, so a foot anchored the moment it touches sits
        // that sinkage above the loaded foot it is placed from; chained over the steps, the
        // height rose by about 2.5 mm a step (4.7 cm over a 2 m gravel walk, the crate
        // README's eleventh session). A foot that comes into contact while the other, already
        // anchored, carries more of the weight is therefore anchored only once it carries at
        // least as much, where the two sinkages cancel; until then it is not counted.
        let mut wsum = 0.0;
        let mut p_kin = Vector3::zeros();
        let mut v_kin = Vector3::zeros();
        for (i, &force) in normal_force.iter().enumerate() {
            let loaded = force > self.settings.contact_force;
            if !loaded {
                self.anchors[i] = None;
                continue;
            }
            let other = 1 - i;
            if self.anchors[i].is_none()
                && self.anchors[other].is_some()
                && normal_force[other] > force
            {
                continue;
            }
            let anchor = *self.anchors[i].get_or_insert(self.p + self.rel[i].translation.vector);
            let w = force;
            p_kin += w * (anchor - self.rel[i].translation.vector);
            v_kin += w * (-self.rel_velocity(i)?);
            wsum += w;
        }
        // IMU acceleration (specific force + gravity), lever arm neglected.
        let acc = imu.orientation * imu.linear_acceleration + g;
        let v_pred = self.vel + acc * dt;
        let p_pred = self.p + self.vel * dt;
        if wsum > 0.0 {
            let kv = (dt / self.settings.velocity_time_constant).min(1.0);
            let kp = (dt / self.settings.position_time_constant).min(1.0);
            self.vel = v_pred + kv * (v_kin / wsum - v_pred);
            self.p = p_pred + kp * (p_kin / wsum - p_pred);
        } else {
            self.vel = v_pred;
            self.p = p_pred;
        }
        self.q[0] = self.p.x;
        self.q[1] = self.p.y;
        self.q[2] = self.p.z;
        let vb = self.r.inverse() * self.vel;
        self.v[0] = vb.x;
        self.v[1] = vb.y;
        self.v[2] = vb.z;
        Ok(())
    }

    /// Overwrites the estimate with a known state (the ground-truth mode).
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) -> Result<(), RoughWalkError> {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        self.p = Vector3::new(q[0], q[1], q[2]);
        self.r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]));
        self.vel = self.r * Vector3::new(v[0], v[1], v[2]);
        self.kinematics()
    }

    /// Estimated configuration (nq).
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Estimated velocity (nv, free-flyer part in the base frame).
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Estimated base position (world).
    pub fn position(&self) -> Vector3<f64> {
        self.p
    }
    /// Estimated world placement of sole `i` (`0` left, `1` right).
    pub fn sole_pose(&self, i: usize) -> Isometry3<f64> {
        Translation3::from(self.p) * self.rel[i]
    }
}

/// A sot-dynamics placement as an isometry.
pub fn to_iso(m: &sot_dynamics::spatial::Se3) -> Isometry3<f64> {
    let r = nalgebra::Rotation3::from_matrix_unchecked(m.rotation);
    Isometry3::from_parts(
        Translation3::from(m.translation),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// An isometry as a sot-dynamics placement.
pub fn to_se3(p: &Isometry3<f64>) -> sot_dynamics::spatial::Se3 {
    sot_dynamics::spatial::Se3::new(
        p.rotation.to_rotation_matrix().into_inner(),
        p.translation.vector,
    )
}
