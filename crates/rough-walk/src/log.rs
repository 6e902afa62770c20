//! The MCAP log of a walk, in Foxglove's well-known schemas (through the `foxglove` crate), with
//! simulated time as log time. Wall-clock figures go only to `/timing`, which a deterministic
//! log leaves out, so the same walk gives the same bytes.
//!
//! | topic | schema | rate |
//! | --- | --- | --- |
//! | `/tf` | FrameTransforms: the kinematic tree under `world` (every moving joint's link, the soles, cameras, IMU, `base`) | 50 Hz |
//! | `/robot` | SceneUpdate (link boxes locked to their frames) | 1 Hz |
//! | `/terrain` | SceneUpdate (coloured triangle mesh) | once |
//! | `/footsteps` | SceneUpdate (planned footprints, landed soles, contact hull) | 10 Hz |
//! | `/contacts` | SceneUpdate (contact points and force arrows) | 50 Hz |
//! | `/com`, `/zmp` | SceneUpdate (true and reference CoM; planned ZMP and measured CoP) | 50 Hz |
//! | `/events` | Log | on events |
//! | `/plot/com`, `/plot/forces`, `/plot/tasks`, `/plot/solver` | custom protobuf | 100 Hz |
//! | `/timing` | custom protobuf (wall clock, left out with `deterministic`) | 100 Hz |
//! | `/camera/left`, `/camera/right` | RawImage mono8 | vision rate |
//! | `/reconstruction` | PointCloud (TSDF surface near the robot) | vision rate |

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::Arc;

use foxglove::schemas::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log,
    PackedElementField, Point3, PointCloud, Pose, Quaternion, RawImage, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3,
};
use foxglove::{Channel, Context, McapAttachment, McapWriterHandle, PartialMetadata};
use nalgebra::{UnitQuaternion, Vector3 as V3};
use sot_dynamics::spatial::Se3;
use sot_dynamics::{Data, Model};
use walk_sim::sim::Simulator;
use walk_sim::terrain::{Extent, Terrain};

use crate::controller::{ControlEvent, Controller};
use crate::error::RoughWalkError;
use crate::vision::{TsdfGround, VisionFrame};
use crate::walk::{WalkOutcome, WalkSettings};

/// Every topic the log writes (`/timing` only without `deterministic`; cameras and
/// reconstruction only with vision).
pub const TOPICS: [&str; 17] = [
    "/tf",
    "/robot",
    "/terrain",
    "/footsteps",
    "/contacts",
    "/com",
    "/zmp",
    "/events",
    "/plot/com",
    "/plot/forces",
    "/plot/tasks",
    "/plot/solver",
    "/timing",
    "/camera/left",
    "/camera/right",
    "/reconstruction",
    "/estimator",
];

/// CoM, ZMP and their references (m, m/s).
#[derive(foxglove::Encode)]
pub struct ComPlot {
    /// True CoM x.
    pub com_x: f64,
    /// True CoM y.
    pub com_y: f64,
    /// True CoM z.
    pub com_z: f64,
    /// Reference CoM x.
    pub ref_x: f64,
    /// Reference CoM y.
    pub ref_y: f64,
    /// Reference CoM velocity x.
    pub ref_vx: f64,
    /// Reference CoM velocity y.
    pub ref_vy: f64,
    /// Estimated CoM velocity x.
    pub vx: f64,
    /// Estimated CoM velocity y.
    pub vy: f64,
    /// Planned ZMP x.
    pub zmp_x: f64,
    /// Planned ZMP y.
    pub zmp_y: f64,
    /// Measured centre of pressure x.
    pub cop_x: f64,
    /// Measured centre of pressure y.
    pub cop_y: f64,
}

/// Normal forces of the feet: measured (simulator) and planned (stack), N.
#[derive(foxglove::Encode)]
pub struct ForcePlot {
    /// Left foot, measured.
    pub left: f64,
    /// Right foot, measured.
    pub right: f64,
    /// Left foot, planned by the stack.
    pub left_planned: f64,
    /// Right foot, planned by the stack.
    pub right_planned: f64,
    /// Contact points in the simulator.
    pub sim_contacts: u32,
}

/// Task errors.
#[derive(foxglove::Encode)]
pub struct TaskPlot {
    /// CoM task error x (m).
    pub com_x: f64,
    /// CoM task error y (m).
    pub com_y: f64,
    /// Waist height error (m).
    pub waist_z: f64,
    /// Waist roll error (rad).
    pub waist_roll: f64,
    /// Waist pitch error (rad).
    pub waist_pitch: f64,
    /// Left landing phase (0 stance, 1 mid-point, 2 target, 3 slow descent, 4 complying, 5 aborted).
    pub left_phase: u32,
    /// Right landing phase.
    pub right_phase: u32,
    /// Squared violation of each task level, summed.
    pub task_violation: f64,
}

/// HQP status.
#[derive(foxglove::Encode)]
pub struct SolverPlot {
    /// 0 optimal, 1 infeasible, 2 iteration limit.
    pub status: u32,
    /// Active-set iterations.
    pub iterations: u32,
    /// Contacts in the stack.
    pub contacts: u32,
    /// Tasks in the stack.
    pub tasks: u32,
}

/// Wall-clock stage times of the last control cycle (µs).
#[derive(foxglove::Encode)]
pub struct TimingPlot {
    /// Estimator.
    pub estimator_us: f64,
    /// Pattern generator.
    pub pattern_generator_us: f64,
    /// Foot compliance.
    pub compliance_us: f64,
    /// Stack of tasks.
    pub stack_us: f64,
    /// HQP solve.
    pub hqp_us: f64,
    /// Whole-cycle total in the stack.
    pub total_us: f64,
}

/// Estimated against true base position (m).
#[derive(foxglove::Encode)]
pub struct EstimatorPlot {
    /// Estimate x.
    pub x: f64,
    /// Estimate y.
    pub y: f64,
    /// Estimate z.
    pub z: f64,
    /// Error x.
    pub err_x: f64,
    /// Error y.
    pub err_y: f64,
    /// Error z.
    pub err_z: f64,
}

/// What the log reads at one tick.
pub struct LogFrame<'a> {
    /// The simulator (ground truth).
    pub sim: &'a Simulator,
    /// The controller.
    pub controller: &'a Controller,
    /// Kinematics of the true state (placements up to date).
    pub truth: &'a Data,
    /// Convex hull of the true contact points (x, y).
    pub hull: &'a [[f64; 2]],
}

struct Channels {
    tf: Channel<FrameTransforms>,
    robot: Channel<SceneUpdate>,
    terrain: Channel<SceneUpdate>,
    footsteps: Channel<SceneUpdate>,
    contacts: Channel<SceneUpdate>,
    com: Channel<SceneUpdate>,
    zmp: Channel<SceneUpdate>,
    events: Channel<Log>,
    plot_com: Channel<ComPlot>,
    plot_forces: Channel<ForcePlot>,
    plot_tasks: Channel<TaskPlot>,
    plot_solver: Channel<SolverPlot>,
    estimator: Channel<EstimatorPlot>,
    timing: Option<Channel<TimingPlot>>,
    camera_left: Channel<RawImage>,
    camera_right: Channel<RawImage>,
    reconstruction: Channel<PointCloud>,
}

/// One frame of `/tf`: its name, its parent's and where its pose relative to the parent
/// comes from. The frames form the model's kinematic tree under `world`, so Foxglove draws
/// the robot's skeleton between them (with every frame parented to `world`, it drew a line
/// from each link to the world origin).
struct TfFrame {
    child: String,
    parent: String,
    source: TfSource,
}

enum TfSource {
    /// Joint `j`'s frame in its parent joint's (`None`: the world's).
    Joint { j: usize, parent: Option<usize> },
    /// A constant placement in the parent's frame: an operational frame on its joint, or
    /// (identity) a second link on the same joint.
    Fixed(Se3),
}

/// An open MCAP log.
pub struct WalkLog {
    _ctx: Arc<Context>,
    writer: Option<McapWriterHandle<BufWriter<File>>>,
    ch: Channels,
    model: Model,
    tf_frames: Vec<TfFrame>,
    robot_scene: SceneUpdate,
    landed: Vec<[[f64; 3]; 4]>,
    tick: u64,
    /// Sole frame names `[left, right]`, which prefix the feet's task names.
    soles: [String; 2],
}

/// The stack name of a foot's task, e.g. `l_sole/swing` or `l_sole/e2`.
fn task_name(
    soles: &[String; 2],
    side: walk_mpc::Side,
    task: crate::controller::FootTask,
) -> String {
    let sole = &soles[side.index()];
    match task {
        crate::controller::FootTask::Swing => format!("{sole}/swing"),
        crate::controller::FootTask::Extreme(k) => format!("{sole}/e{k}"),
    }
}

fn ts(t: f64) -> Timestamp {
    let ns = nanos(t);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn meta(t: f64) -> PartialMetadata {
    PartialMetadata::with_log_time(nanos(t))
}

fn v3(v: &V3<f64>) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose(p: V3<f64>, q: UnitQuaternion<f64>) -> Option<Pose> {
    Some(Pose {
        position: Some(v3(&p)),
        orientation: Some(quat(&q)),
    })
}

/// The `/tf` tree: one frame per moving joint, named after a link with geometry on it (else
/// a link of the model on it, else the joint), under its parent joint's frame or `world`;
/// the other geometry links on a joint as other names of its frame; the named operational
/// frames (`links` and `named_frames` as (name, joint) and (name, frame index)).
fn tf_tree(
    model: &Model,
    links: &[(String, usize)],
    named_frames: &[(String, usize)],
) -> Vec<TfFrame> {
    let frames = model.frames();
    let name_of = |j: usize| -> String {
        links
            .iter()
            .find(|(_, lj)| *lj == j)
            .map(|(n, _)| n.clone())
            .or_else(|| {
                frames
                    .iter()
                    .find(|f| f.parent_joint == j && f.kind == sot_dynamics::FrameKind::Body)
                    .map(|f| f.name.clone())
            })
            .unwrap_or_else(|| model.joint_names()[j].clone())
    };
    let names: Vec<String> = (0..model.njoints()).map(name_of).collect();
    let mut tree = Vec::new();
    for j in 1..model.njoints() {
        let p = model.parent(j);
        tree.push(TfFrame {
            child: names[j].clone(),
            parent: if p == 0 {
                "world".into()
            } else {
                names[p].clone()
            },
            source: TfSource::Joint {
                j,
                parent: (p != 0).then_some(p),
            },
        });
    }
    for (name, j) in links {
        if *name != names[*j] {
            tree.push(TfFrame {
                child: name.clone(),
                parent: names[*j].clone(),
                source: TfSource::Fixed(Se3::identity()),
            });
        }
    }
    for (name, f) in named_frames {
        let frame = &frames[*f];
        tree.push(TfFrame {
            child: name.clone(),
            parent: names[frame.parent_joint].clone(),
            source: TfSource::Fixed(frame.placement),
        });
    }
    tree
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn sphere(p: V3<f64>, d: f64, c: Option<Color>) -> SpherePrimitive {
    SpherePrimitive {
        pose: pose(p, UnitQuaternion::identity()),
        size: Some(Vector3 { x: d, y: d, z: d }),
        color: c,
    }
}

fn entity(t: f64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(ts(t)),
        frame_id: frame.into(),
        id: id.into(),
        ..Default::default()
    }
}

fn rect_loop(c: [[f64; 3]; 4], col: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: foxglove::schemas::line_primitive::Type::LineLoop as i32,
        pose: pose(V3::zeros(), UnitQuaternion::identity()),
        thickness: 0.006,
        scale_invariant: false,
        points: c.iter().map(|p| p3(p[0], p[1], p[2] + 0.002)).collect(),
        color: col,
        ..Default::default()
    }
}

fn sole_corners(x: f64, y: f64, z: f64, yaw: f64) -> [[f64; 3]; 4] {
    let (s, c) = yaw.sin_cos();
    let (hx, hy) = (0.12, 0.07);
    [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
        .map(|[a, b]| [x + c * a - s * b, y + s * a + c * b, z])
}

fn iso_corners(p: &nalgebra::Isometry3<f64>) -> [[f64; 3]; 4] {
    let (hx, hy) = (0.12, 0.07);
    [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]].map(|[a, b]| {
        let w = p * nalgebra::Point3::new(a, b, 0.0);
        [w.x, w.y, w.z]
    })
}

fn err(e: foxglove::FoxgloveError) -> RoughWalkError {
    RoughWalkError::Log(e.to_string())
}

impl WalkLog {
    /// Creates the file (replacing it), writes the run's metadata, the URDF and the parameters
    /// as attachments, and the terrain mesh.
    pub fn create(
        path: &Path,
        settings: &WalkSettings,
        model: &Model,
        terrain: &Terrain,
    ) -> Result<Self, RoughWalkError> {
        let ctx = Context::new();
        let file = File::create(path)
            .map_err(|e| RoughWalkError::Log(format!("cannot create {}: {e}", path.display())))?;
        let writer = ctx
            .mcap_writer()
            .create(BufWriter::new(file))
            .map_err(err)?;
        let b = |topic: &str| ctx.channel_builder(topic);
        let ch = Channels {
            tf: b("/tf").build(),
            robot: b("/robot").build(),
            terrain: b("/terrain").build(),
            footsteps: b("/footsteps").build(),
            contacts: b("/contacts").build(),
            com: b("/com").build(),
            zmp: b("/zmp").build(),
            events: b("/events").build(),
            plot_com: b("/plot/com").build(),
            plot_forces: b("/plot/forces").build(),
            plot_tasks: b("/plot/tasks").build(),
            plot_solver: b("/plot/solver").build(),
            estimator: b("/estimator").build(),
            timing: if settings.deterministic {
                None
            } else {
                Some(b("/timing").build())
            },
            camera_left: b("/camera/left").build(),
            camera_right: b("/camera/right").build(),
            reconstruction: b("/reconstruction").build(),
        };
        // Metadata and attachments, at simulated time 0.
        let params = run_parameters(settings);
        writer
            .write_metadata("rough-walk", params.clone())
            .map_err(err)?;
        let urdf = std::fs::read(&settings.urdf).map_err(|e| {
            RoughWalkError::Log(format!("cannot read {}: {e}", settings.urdf.display()))
        })?;
        writer
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: "robot.urdf".into(),
                media_type: "application/xml".into(),
                data: Cow::Owned(urdf),
            })
            .map_err(err)?;
        let json =
            serde_json::to_vec_pretty(&params).map_err(|e| RoughWalkError::Log(e.to_string()))?;
        writer
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: "parameters.json".into(),
                media_type: "application/json".into(),
                data: Cow::Owned(json),
            })
            .map_err(err)?;
        // Links: one tf frame per link with geometry, at its joint's frame.
        let mut links: Vec<(String, usize)> = Vec::new();
        let geoms = if model.visuals().is_empty() {
            model.collisions()
        } else {
            model.visuals()
        };
        for g in geoms {
            if !links.iter().any(|(n, _)| n == &g.link) {
                links.push((g.link.clone(), g.parent_joint));
            }
        }
        let mut named_frames = Vec::new();
        for n in [
            "BODY",
            "l_sole",
            "r_sole",
            "left_camera_optical",
            "right_camera_optical",
            "imu",
        ] {
            if let Some(f) = model.frame_id(n) {
                named_frames.push((
                    if n == "BODY" {
                        "base".to_string()
                    } else {
                        n.to_string()
                    },
                    f,
                ));
            }
        }
        let mut robot_scene = SceneUpdate::default();
        for g in geoms {
            if let sot_dynamics::Shape::Box { half_extents } = g.shape {
                let rgba = g.rgba.unwrap_or([0.75, 0.75, 0.8, 1.0]);
                let mut e = entity(0.0, &g.link, &format!("robot/{}", g.link));
                e.frame_locked = true;
                let r = nalgebra::Rotation3::from_matrix_unchecked(g.placement.rotation);
                e.cubes.push(CubePrimitive {
                    pose: pose(
                        g.placement.translation,
                        UnitQuaternion::from_rotation_matrix(&r),
                    ),
                    size: Some(v3(&(half_extents * 2.0))),
                    color: color(rgba[0], rgba[1], rgba[2], rgba[3]),
                });
                match robot_scene.entities.iter_mut().find(|x| x.id == e.id) {
                    Some(x) => x.cubes.extend(e.cubes),
                    None => robot_scene.entities.push(e),
                }
            }
        }
        let tf_frames = tf_tree(model, &links, &named_frames);
        let me = Self {
            _ctx: ctx.clone(),
            writer: Some(writer),
            ch,
            model: model.clone(),
            tf_frames,
            robot_scene,
            landed: Vec::new(),
            tick: 0,
            soles: settings.controller.frames.soles.clone(),
        };
        me.terrain(settings, terrain);
        Ok(me)
    }

    fn terrain(&self, settings: &WalkSettings, terrain: &Terrain) {
        let reach = match settings.goal {
            crate::walk::Goal::Distance(d) => d,
            crate::walk::Goal::Duration(s) => s * settings.speed,
        };
        let d = settings.direction_deg.to_radians();
        let (ex, ey) = (reach * d.cos(), reach * d.sin());
        let extent = Extent {
            x: [ex.min(0.0) - 0.8, ex.max(0.0) + 1.5],
            y: [ey.min(0.0) - 0.8, ey.max(0.0) + 0.8],
        };
        let area = (extent.x[1] - extent.x[0]) * (extent.y[1] - extent.y[0]);
        let step = (area / 60_000.0).sqrt().max(0.01);
        let mesh = terrain.mesh(&extent, step);
        let tri = TriangleListPrimitive {
            pose: pose(V3::zeros(), UnitQuaternion::identity()),
            points: mesh.vertices.iter().map(|v| p3(v[0], v[1], v[2])).collect(),
            color: color(0.6, 0.55, 0.45, 1.0),
            colors: mesh
                .albedo
                .iter()
                .map(|&a| {
                    let a = a as f64;
                    Color {
                        r: 0.35 + 0.6 * a,
                        g: 0.32 + 0.55 * a,
                        b: 0.25 + 0.45 * a,
                        a: 1.0,
                    }
                })
                .collect(),
            indices: mesh
                .triangles
                .iter()
                .flat_map(|t| t.iter().copied())
                .collect(),
        };
        let mut e = entity(0.0, "world", "terrain");
        e.triangles.push(tri);
        self.ch.terrain.log_with_meta(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![e],
            },
            meta(0.0),
        );
    }

    /// Logs one simulator tick at simulated time `t` (decimated per topic).
    pub fn tick(
        &mut self,
        t: f64,
        f: &LogFrame<'_>,
        deterministic: bool,
    ) -> Result<(), RoughWalkError> {
        let k = self.tick;
        self.tick += 1;
        if k.is_multiple_of(1000) {
            let mut scene = self.robot_scene.clone();
            for e in &mut scene.entities {
                e.timestamp = Some(ts(t));
            }
            self.ch.robot.log_with_meta(&scene, meta(t));
        }
        if k.is_multiple_of(20) {
            self.visual(t, f);
        }
        if k.is_multiple_of(100) {
            self.footsteps(t, f);
        }
        if k.is_multiple_of(10) {
            self.plots(t, f, deterministic);
        }
        Ok(())
    }

    fn visual(&self, t: f64, f: &LogFrame<'_>) {
        let mut tf = FrameTransforms::default();
        let o_m_i = &f.truth.o_m_i;
        for fr in &self.tf_frames {
            let m = match &fr.source {
                TfSource::Joint { j, parent: None } => o_m_i[*j],
                TfSource::Joint { j, parent: Some(p) } => o_m_i[*p].inverse().mul(&o_m_i[*j]),
                TfSource::Fixed(m) => *m,
            };
            let r = nalgebra::Rotation3::from_matrix_unchecked(m.rotation);
            tf.transforms.push(FrameTransform {
                timestamp: Some(ts(t)),
                parent_frame_id: fr.parent.clone(),
                child_frame_id: fr.child.clone(),
                translation: Some(v3(&m.translation)),
                rotation: Some(quat(&UnitQuaternion::from_rotation_matrix(&r))),
            });
        }
        self.ch.tf.log_with_meta(&tf, meta(t));
        // Contacts: points and force arrows (1 mm per N).
        let mut e = entity(t, "world", "contacts");
        for fc in f.sim.foot_contacts() {
            for p in &fc.points {
                e.spheres
                    .push(sphere(p.position_world, 0.012, color(1.0, 0.85, 0.1, 1.0)));
                let n = p.force_world.norm();
                if n > 1.0 {
                    let dir = p.force_world / n;
                    let q = UnitQuaternion::rotation_between(&V3::x(), &dir).unwrap_or_else(|| {
                        UnitQuaternion::from_axis_angle(&V3::y_axis(), -std::f64::consts::FRAC_PI_2)
                    });
                    let len = (n * 0.001).clamp(0.01, 0.8);
                    e.arrows.push(ArrowPrimitive {
                        pose: pose(p.position_world, q),
                        shaft_length: 0.8 * len,
                        shaft_diameter: 0.006,
                        head_length: 0.2 * len,
                        head_diameter: 0.014,
                        color: color(0.95, 0.3, 0.1, 0.9),
                    });
                }
            }
        }
        self.ch.contacts.log_with_meta(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![e],
            },
            meta(t),
        );
        // CoM: true (red), reference (blue), their ground projections.
        let r = f.controller.reference();
        let com = f.truth.com;
        let feet_z = 0.5 * (r.feet[0].z + r.feet[1].z);
        let mut e = entity(t, "world", "com");
        e.spheres
            .push(sphere(com, 0.06, color(0.9, 0.15, 0.15, 0.9)));
        e.spheres.push(sphere(
            V3::new(r.com.pos[0], r.com.pos[1], feet_z + r.com.height),
            0.05,
            color(0.15, 0.35, 0.95, 0.7),
        ));
        e.spheres.push(sphere(
            V3::new(com.x, com.y, feet_z + 0.003),
            0.025,
            color(0.9, 0.15, 0.15, 0.9),
        ));
        self.ch.com.log_with_meta(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![e],
            },
            meta(t),
        );
        // ZMP: planned (blue), measured centre of pressure (green).
        let mut e = entity(t, "world", "zmp");
        e.spheres.push(sphere(
            V3::new(r.zmp[0], r.zmp[1], feet_z + 0.004),
            0.03,
            color(0.1, 0.3, 1.0, 1.0),
        ));
        if let Some(c) = cop(f.sim) {
            e.spheres.push(sphere(c, 0.03, color(0.1, 0.85, 0.2, 1.0)));
        }
        self.ch.zmp.log_with_meta(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![e],
            },
            meta(t),
        );
    }

    fn footsteps(&self, t: f64, f: &LogFrame<'_>) {
        let r = f.controller.reference();
        let mut planned = entity(t, "world", "planned");
        for s in r.planned_steps() {
            planned.lines.push(rect_loop(
                sole_corners(s.pose.x, s.pose.y, s.pose.z, s.pose.yaw),
                color(0.2, 0.4, 1.0, 1.0),
            ));
        }
        let mut landed = entity(t, "world", "landed");
        for c in &self.landed {
            landed.lines.push(rect_loop(*c, color(1.0, 0.55, 0.1, 1.0)));
        }
        let mut hull = entity(t, "world", "support");
        if f.hull.len() >= 3 {
            let z = f
                .controller
                .reference()
                .feet
                .iter()
                .map(|p| p.z)
                .fold(f64::NEG_INFINITY, f64::max);
            hull.lines.push(LinePrimitive {
                r#type: foxglove::schemas::line_primitive::Type::LineLoop as i32,
                pose: pose(V3::zeros(), UnitQuaternion::identity()),
                thickness: 0.008,
                points: f.hull.iter().map(|p| p3(p[0], p[1], z + 0.004)).collect(),
                color: color(0.1, 0.85, 0.2, 1.0),
                ..Default::default()
            });
        }
        self.ch.footsteps.log_with_meta(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![planned, landed, hull],
            },
            meta(t),
        );
    }

    fn plots(&self, t: f64, f: &LogFrame<'_>, deterministic: bool) {
        let r = f.controller.reference();
        let com = f.truth.com;
        let (_, vcom) = f.controller.com();
        let c = cop(f.sim).unwrap_or(V3::new(f64::NAN, f64::NAN, f64::NAN));
        self.ch.plot_com.log_with_meta(
            &ComPlot {
                com_x: com.x,
                com_y: com.y,
                com_z: com.z,
                ref_x: r.com.pos[0],
                ref_y: r.com.pos[1],
                ref_vx: r.com.vel[0],
                ref_vy: r.com.vel[1],
                vx: vcom.x,
                vy: vcom.y,
                zmp_x: r.zmp[0],
                zmp_y: r.zmp[1],
                cop_x: c.x,
                cop_y: c.y,
            },
            meta(t),
        );
        let sot = f.controller.stack();
        let mut planned = [0.0; 2];
        for (name, force) in sot.contact_names().zip(sot.output().contact_forces.iter()) {
            let i = if name.starts_with(&f.controller.settings().frames.soles[0]) {
                0
            } else {
                1
            };
            planned[i] += force.z;
        }
        let measured = |i: usize| -> f64 {
            let n = &f.controller.settings().frames.sim_feet[i];
            f.sim
                .foot_contacts()
                .iter()
                .filter(|c| &c.foot == n)
                .map(|c| c.total_force_world().z)
                .sum()
        };
        self.ch.plot_forces.log_with_meta(
            &ForcePlot {
                left: measured(0),
                right: measured(1),
                left_planned: planned[0],
                right_planned: planned[1],
                sim_contacts: f.sim.num_contacts() as u32,
            },
            meta(t),
        );
        let ce = sot
            .task::<sot_hqp::stack::ComTask>("com")
            .map(|x| x.error())
            .unwrap_or_default();
        let we = sot
            .task::<sot_hqp::stack::FrameTask>("waist")
            .map(|x| x.error())
            .unwrap_or_default();
        let phase = |i: usize| f.controller.landing_phase(i) as u32;
        let violation: f64 = sot
            .output()
            .levels
            .iter()
            .filter(|l| matches!(l.kind, sot_hqp::stack::LevelKind::Task { .. }))
            .map(|l| l.violation_sq)
            .sum();
        self.ch.plot_tasks.log_with_meta(
            &TaskPlot {
                com_x: ce.x,
                com_y: ce.y,
                waist_z: we[2],
                waist_roll: we[3],
                waist_pitch: we[4],
                left_phase: phase(0),
                right_phase: phase(1),
                task_violation: violation,
            },
            meta(t),
        );
        let status = match sot.output().status {
            sot_hqp::solver::Status::Optimal => 0,
            sot_hqp::solver::Status::Infeasible { .. } => 1,
            sot_hqp::solver::Status::IterationLimit => 2,
        };
        self.ch.plot_solver.log_with_meta(
            &SolverPlot {
                status,
                iterations: sot.output().iterations as u32,
                contacts: sot.contact_names().count() as u32,
                tasks: sot.task_names().count() as u32,
            },
            meta(t),
        );
        let est = f.controller.estimator().position();
        let q = f.sim.q();
        self.ch.estimator.log_with_meta(
            &EstimatorPlot {
                x: est.x,
                y: est.y,
                z: est.z,
                err_x: est.x - q[0],
                err_y: est.y - q[1],
                err_z: est.z - q[2],
            },
            meta(t),
        );
        if !deterministic && let Some(ch) = &self.ch.timing {
            let tm = f.controller.timing();
            let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
            ch.log_with_meta(
                &TimingPlot {
                    estimator_us: us(tm.estimator),
                    pattern_generator_us: us(tm.pattern_generator),
                    compliance_us: us(tm.compliance),
                    stack_us: us(tm.stack),
                    hqp_us: us(tm.hqp),
                    total_us: us(tm.estimator + tm.pattern_generator + tm.compliance + tm.stack),
                },
                meta(t),
            );
        }
    }

    /// Logs the controller's events of this cycle.
    pub fn events(&mut self, t: f64, events: &[ControlEvent]) {
        for e in events {
            let (level, msg) = match e {
                ControlEvent::LiftOff { side } => (2, format!("lift-off {side:?}")),
                ControlEvent::FirstContact { side, case } => {
                    (2, format!("first contact {side:?}: case {case:?}"))
                }
                ControlEvent::Touchdown(r) => {
                    self.landed.push(iso_corners(&r.pose));
                    (
                        2,
                        format!(
                            "touchdown {:?} at ({:.3}, {:.3}, {:.3}), {} contacts, ZMP margin {:.3} m, case {:?}",
                            r.side,
                            r.pose.translation.x,
                            r.pose.translation.y,
                            r.pose.translation.z,
                            r.contacts,
                            r.zmp_margin,
                            r.case
                        ),
                    )
                }
                ControlEvent::Task { side, task, added } => (
                    1,
                    format!(
                        "task {} {}",
                        task_name(&self.soles, *side, *task),
                        if *added { "added" } else { "removed" }
                    ),
                ),
                ControlEvent::Fallback { side, fallback } => {
                    (3, format!("fallback {side:?}: {fallback:?}"))
                }
                ControlEvent::LandingAborted { side, time, reason } => (
                    3,
                    format!("fallback {side:?}: landing aborted at {time:.3} s: {reason:?}"),
                ),
            };
            self.log_event(t, level, &msg);
        }
    }

    fn log_event(&self, t: f64, level: i32, msg: &str) {
        self.ch.events.log_with_meta(
            &Log {
                timestamp: Some(ts(t)),
                level,
                message: msg.into(),
                name: "rough-walk".into(),
                file: String::new(),
                line: 0,
            },
            meta(t),
        );
    }

    /// Logs how the walk ended.
    pub fn outcome(&mut self, t: f64, o: &WalkOutcome) -> Result<(), RoughWalkError> {
        match o {
            WalkOutcome::Completed => self.log_event(t, 2, "walk completed"),
            WalkOutcome::Fell { time, reason } => {
                self.log_event(t, 5, &format!("FALL at {time:.3} s: {reason}"))
            }
        }
        Ok(())
    }

    /// Logs a stereo pair.
    pub fn vision(&self, t: f64, frame: &VisionFrame<'_>) -> Result<(), RoughWalkError> {
        for (view, ch, id) in [
            (
                &frame.pair.left,
                &self.ch.camera_left,
                "left_camera_optical",
            ),
            (
                &frame.pair.right,
                &self.ch.camera_right,
                "right_camera_optical",
            ),
        ] {
            let img = &view.image;
            // Stamped with the capture's instant; logged when the frame is fused.
            ch.log_with_meta(
                &RawImage {
                    timestamp: Some(ts(frame.pair.time)),
                    frame_id: id.into(),
                    width: img.width as u32,
                    height: img.height as u32,
                    encoding: "mono8".into(),
                    step: img.width as u32,
                    data: foxglove::bytes::Bytes::from(img.data.clone()),
                },
                meta(t),
            );
        }
        Ok(())
    }

    /// Logs the fused surface on a 2 cm grid from 0.4 m behind to 1.6 m ahead of `center`.
    pub fn reconstruction(
        &self,
        t: f64,
        ground: &TsdfGround,
        center: [f64; 2],
    ) -> Result<(), RoughWalkError> {
        let mut data = Vec::new();
        let step = 0.02;
        for i in 0..100 {
            for j in 0..60 {
                let x = center[0] - 0.4 + i as f64 * step;
                let y = center[1] - 0.6 + j as f64 * step;
                if let Some((height, confidence)) = ground.height_at(x, y) {
                    for v in [x as f32, y as f32, height as f32, confidence as f32] {
                        data.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
        }
        let field = |name: &str, offset: u32| PackedElementField {
            name: name.into(),
            offset,
            r#type: foxglove::schemas::packed_element_field::NumericType::Float32 as i32,
        };
        self.ch.reconstruction.log_with_meta(
            &PointCloud {
                timestamp: Some(ts(t)),
                frame_id: "world".into(),
                pose: pose(V3::zeros(), UnitQuaternion::identity()),
                point_stride: 16,
                fields: vec![
                    field("x", 0),
                    field("y", 4),
                    field("z", 8),
                    field("confidence", 12),
                ],
                data: foxglove::bytes::Bytes::from(data),
            },
            meta(t),
        );
        Ok(())
    }

    /// Flushes and closes the file.
    pub fn close(mut self) -> Result<(), RoughWalkError> {
        if let Some(w) = self.writer.take() {
            w.close().map_err(err)?;
        }
        let _ = &self.model;
        Ok(())
    }
}

/// Measured centre of pressure of all contacts (world), if any force.
fn cop(sim: &Simulator) -> Option<V3<f64>> {
    let (mut s, mut c) = (0.0, V3::zeros());
    for fc in sim.foot_contacts() {
        for p in &fc.points {
            s += p.force_world.z;
            c += p.position_world * p.force_world.z;
        }
    }
    (s > 1.0).then(|| c / s)
}

/// The run's parameters as metadata (also attached as JSON).
pub fn run_parameters(s: &WalkSettings) -> BTreeMap<String, String> {
    let c = &s.controller;
    let urdf = s
        .urdf
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    [
        ("urdf", urdf),
        ("terrain", s.terrain.to_toml_string()),
        ("goal", format!("{:?}", s.goal)),
        ("speed", format!("{}", s.speed)),
        ("direction_deg", format!("{}", s.direction_deg)),
        ("vision", format!("{}", s.vision)),
        ("compliance", format!("{}", c.compliance)),
        ("ground_truth_base", format!("{}", c.ground_truth_base)),
        ("control_period", format!("{}", c.control_period)),
        (
            "joint_limit_horizon",
            format!("{:?}", c.joint_limit_horizon),
        ),
        ("upper_body_posture", format!("{:?}", c.upper_body_posture)),
        ("com_feedback", format!("{}", c.walk.com_feedback)),
        ("blind_ground", format!("{:?}", s.blind_ground)),
        ("blind_ground_error", format!("{}", s.blind_ground_error)),
        ("seed", format!("{}", s.seed)),
        ("deterministic", format!("{}", s.deterministic)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}
