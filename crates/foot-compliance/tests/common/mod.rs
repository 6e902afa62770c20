//! A kinematic test bench: a rigid sole following the plan (swing targets by the
//! interpolation law of Appendix A, Eq. A.4; compliance by rotating about the contacts so
//! the driven extremes go down at their bounded speed) over a terrain with point obstacles,
//! reporting as contacts the sole sample points that touch it. Allocation-free per tick.
#![allow(dead_code)]

use foot_compliance::geometry::convex_hull_in_place;
use foot_compliance::{
    CompliancePlan, ContactObservation, FootLanding, GroundModel, GroundSample, SwingCommand,
    SwingTarget,
};
use nalgebra::{Isometry3, Point2, Point3, Translation3, Unit, UnitQuaternion, Vector3};

pub const DT: f64 = 0.001;

/// Terrain: piecewise-flat heights plus a point obstacle (a stone's top).
#[derive(Clone, Copy, Debug)]
pub enum Terrain {
    Flat(f64),
    /// z = `near` for x <= `x_edge`, `far` beyond.
    Step {
        x_edge: f64,
        near: f64,
        far: f64,
    },
}

impl Terrain {
    pub fn height(&self, x: f64, _y: f64) -> f64 {
        match *self {
            Terrain::Flat(h) => h,
            Terrain::Step { x_edge, near, far } => {
                if x <= x_edge {
                    near
                } else {
                    far
                }
            }
        }
    }
}

/// The terrain known perfectly (a vision model that got it right).
pub struct KnownTerrain(pub Terrain);

impl GroundModel for KnownTerrain {
    fn sample(&self, x: f64, y: f64) -> Option<GroundSample> {
        Some(GroundSample {
            height: self.0.height(x, y),
            normal: Vector3::z(),
            confidence: 1.0,
        })
    }
}

pub struct Bench {
    pub terrain: Terrain,
    pub stone: Option<Point3<f64>>,
    pub pose: Isometry3<f64>,
    pub velocity: Vector3<f64>,
    pub last_acc: Vector3<f64>,
    /// Orientation error added to the tracked orientation in phase 2 (tracking imperfection).
    pub tilt: UnitQuaternion<f64>,
    pub samples: Vec<Point3<f64>>,
    pub observed: Vec<ContactObservation>,
    pub half: (f64, f64),
}

impl Bench {
    pub fn new(terrain: Terrain, pose: Isometry3<f64>) -> Self {
        let half = (0.12, 0.07);
        let mut samples = Vec::new();
        for i in 0..=12 {
            for j in 0..=7 {
                let x = -half.0 + 2.0 * half.0 * i as f64 / 12.0;
                let y = -half.1 + 2.0 * half.1 * j as f64 / 7.0;
                samples.push(Point3::new(x, y, 0.0));
            }
        }
        let observed = Vec::with_capacity(samples.len() + 1);
        Self {
            terrain,
            stone: None,
            pose,
            velocity: Vector3::zeros(),
            last_acc: Vector3::zeros(),
            tilt: UnitQuaternion::identity(),
            samples,
            observed,
            half,
        }
    }

    /// Contacts touching the terrain or the stone at the current pose.
    pub fn sense(&mut self) -> &[ContactObservation] {
        self.observed.clear();
        let f = Vector3::new(0.0, 0.0, 10.0);
        for s in &self.samples {
            let w = self.pose * s;
            if w.z <= self.terrain.height(w.x, w.y) + 1e-6 {
                self.observed.push(ContactObservation::new(w, f));
            }
        }
        if let Some(st) = self.stone {
            // The sole point above the stone: intersect the vertical through it with the sole.
            let n = self.pose.rotation * Vector3::z();
            let o = self.pose.translation.vector;
            let z_sole = o.z - (n.x * (st.x - o.x) + n.y * (st.y - o.y)) / n.z;
            let local = self
                .pose
                .inverse_transform_point(&Point3::new(st.x, st.y, z_sole));
            if local.x.abs() <= self.half.0 && local.y.abs() <= self.half.1 && z_sole <= st.z + 1e-6
            {
                self.observed
                    .push(ContactObservation::new(Point3::new(st.x, st.y, z_sole), f));
            }
        }
        &self.observed
    }

    /// Moves the sole one tick as the plan asks.
    pub fn step(&mut self, plan: &CompliancePlan, time: f64) {
        match plan.swing {
            SwingCommand::Track(t) => {
                let tilt = plan.phase != foot_compliance::LandingPhase::SwingToMidpoint;
                self.track(&t, time, tilt)
            }
            SwingCommand::Hold(p) => {
                self.pose = p;
                self.velocity = Vector3::zeros();
            }
            SwingCommand::Off => {
                self.velocity = Vector3::zeros();
                self.comply(plan);
            }
        }
    }

    /// Interpolation task of Appendix A on the position (Eq. A.4), orientation set to the
    /// target's (plus the tilt error).
    fn track(&mut self, t: &SwingTarget, time: f64, tilt: bool) {
        let remaining = t.end_time - time;
        let x0 = self.pose.translation.vector;
        let xf = t.end_pose.translation.vector;
        let acc = if remaining > 0.01 {
            6.0 / remaining.powi(2) * (xf - x0)
                - 2.0 / remaining * (t.end_linear_velocity + 2.0 * self.velocity)
        } else if remaining > 0.0 {
            self.last_acc
        } else {
            // Past the end: move with the end velocity.
            self.velocity = t.end_linear_velocity;
            Vector3::zeros()
        };
        self.last_acc = acc;
        self.velocity += acc * DT;
        let p = x0 + self.velocity * DT;
        let q = if tilt {
            t.end_pose.rotation * self.tilt
        } else {
            t.end_pose.rotation
        };
        self.pose = Isometry3::from_parts(Translation3::from(p), q);
    }

    /// Rotate about the contact point(s) so the driven extremes go down at their speed.
    fn comply(&mut self, plan: &CompliancePlan) {
        let tasks = plan.extreme_tasks.as_slice();
        if tasks.is_empty() || plan.contacts.is_empty() {
            return;
        }
        if tasks.iter().all(|t| t.current_z <= t.target_z) {
            return;
        }
        let speed = tasks[0].max_descent_speed;
        let mut m = Vector3::zeros();
        let mut ms = Point2::origin();
        for t in tasks {
            m += (self.pose * t.sole_point).coords;
            ms += t.sole_point.xy().coords;
        }
        m /= tasks.len() as f64;
        ms /= tasks.len() as f64;
        let c: Vec3Buf = Vec3Buf::from_contacts(plan, &self.pose, ms);
        let (pivot, axis) = if c.n == 1 {
            let d = m - c.p[0];
            let h = Vector3::new(d.x, d.y, 0.0);
            (c.p[0], Vector3::z().cross(&h))
        } else {
            (c.p[0], c.p[1] - c.p[0])
        };
        let Some(axis) = Unit::try_new(axis, 1e-9) else {
            return;
        };
        // Pick the sign that lowers m; the angle that lowers it by speed*dt.
        let r = m - pivot;
        let dz = axis.cross(&r).z; // d(m.z)/dθ for a positive rotation
        if dz.abs() < 1e-9 {
            return;
        }
        let mut angle = -speed * DT / dz;
        // Continuous collision: stop the rotation where the first sample meets the terrain.
        for s in &self.samples {
            let w = self.pose * s;
            let h = w.z - self.terrain.height(w.x, w.y);
            let dzs = axis.cross(&(w.coords - pivot)).z * angle;
            if h > 1e-9 && dzs < -h {
                angle *= h / -dzs;
            }
        }
        let rot = UnitQuaternion::from_axis_angle(&axis, angle);
        let o = self.pose.translation.vector - pivot;
        let new_o = pivot + rot * o;
        self.pose = Isometry3::from_parts(Translation3::from(new_o), rot * self.pose.rotation);
    }
}

struct Vec3Buf {
    p: [Vector3<f64>; 2],
    n: usize,
}

impl Vec3Buf {
    /// The pivot (one contact) or the axis (two points) the foot rotates about: with one
    /// contact that point; with collinear contacts their farthest pair; with a polygon the
    /// hull edge beyond which the driven extremes' midpoint `m` lies farthest.
    fn from_contacts(plan: &CompliancePlan, pose: &Isometry3<f64>, m: Point2<f64>) -> Self {
        let cs = plan.contacts.as_slice();
        let mut pts = [Point2::origin(); 8];
        let mut scratch = [Point2::origin(); 16];
        for (p, c) in pts.iter_mut().zip(cs) {
            *p = Point2::new(c.sole_point.x, c.sole_point.y);
        }
        let k = convex_hull_in_place(&mut pts[..cs.len()], &mut scratch);
        let to_world = |p: Point2<f64>| (pose * Point3::new(p.x, p.y, 0.0)).coords;
        let mut out = Self {
            p: [Vector3::zeros(); 2],
            n: 1,
        };
        out.p[0] = to_world(pts[0]);
        if k == 2 {
            out.p[1] = to_world(pts[1]);
            out.n = 2;
        } else if k >= 3 {
            let mut best = (0, f64::INFINITY);
            for i in 0..k {
                let a = pts[i];
                let b = pts[(i + 1) % k];
                let e = b - a;
                let d = (e.x * (m - a).y - e.y * (m - a).x) / e.norm();
                if d < best.1 {
                    best = (i, d);
                }
            }
            out.p[0] = to_world(pts[best.0]);
            out.p[1] = to_world(pts[(best.0 + 1) % k]);
            out.n = 2;
        }
        out
    }
}

/// One tick record for sequence checks.
#[derive(Clone, Copy, Debug)]
pub struct Tick {
    pub time: f64,
    pub reason: foot_compliance::PlanReason,
    pub phase: foot_compliance::LandingPhase,
}

/// Runs `foot` on the bench from `t0` for `ticks`, calling `each` with every plan.
pub fn run<G: GroundModel>(
    foot: &mut FootLanding,
    bench: &mut Bench,
    ground: &G,
    t0: f64,
    ticks: usize,
    mut each: impl FnMut(f64, &CompliancePlan, &Bench),
) {
    for k in 0..ticks {
        let time = t0 + k as f64 * DT;
        let pose = bench.pose;
        bench.sense();
        let plan = foot
            .update(time, &pose, &bench.observed, ground)
            .expect("update");
        each(time, plan, bench);
        bench.step(plan, time);
    }
}
