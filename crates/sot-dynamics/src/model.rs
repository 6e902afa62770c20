//! The immutable robot model: kinematic tree, inertias, limits, frames and geometry.

use nalgebra::{Unit, Vector3};

use crate::spatial::{Inertia, Motion, Se3};

/// Index of a joint in [`Model`]; joint 0 is the universe (the fixed world).
pub type JointId = usize;
/// Index of an operational frame in [`Model::frames`].
pub type FrameId = usize;

/// How the root link is attached to the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RootJoint {
    /// The root link is welded to the world.
    Fixed,
    /// The root link floats freely: a 6-DoF free-flyer joint named `root_joint`
    /// (configuration: position, quaternion x y z w; velocity in the base frame).
    FreeFlyer,
}

/// The type of a joint, with its axis in the joint frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// 6-DoF free-flyer: nq = 7, nv = 6.
    FreeFlyer,
    /// Bounded revolute joint about `axis`: nq = nv = 1.
    Revolute {
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
    },
    /// Unbounded (URDF `continuous`) revolute joint: nq = 2 as (cos θ, sin θ), nv = 1.
    RevoluteUnbounded {
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
    },
    /// Prismatic joint along `axis`: nq = nv = 1.
    Prismatic {
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
    },
}

impl JointKind {
    /// Configuration dimension.
    pub fn nq(&self) -> usize {
        match self {
            JointKind::FreeFlyer => 7,
            JointKind::RevoluteUnbounded { .. } => 2,
            _ => 1,
        }
    }

    /// Velocity dimension.
    pub fn nv(&self) -> usize {
        match self {
            JointKind::FreeFlyer => 6,
            _ => 1,
        }
    }

    /// The motion subspace of a 1-DoF joint in its own frame (`None` for the free-flyer).
    pub fn axis_motion(&self) -> Option<Motion> {
        match self {
            JointKind::FreeFlyer => None,
            JointKind::Revolute { axis } | JointKind::RevoluteUnbounded { axis } => {
                Some(Motion::new(Vector3::zeros(), axis.into_inner()))
            }
            JointKind::Prismatic { axis } => Some(Motion::new(axis.into_inner(), Vector3::zeros())),
        }
    }
}

/// What an operational frame marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A moving joint's frame.
    Joint,
    /// A URDF fixed joint (merged into its parent body; its frame kept).
    FixedJoint,
    /// A URDF link.
    Body,
}

/// An operational frame rigidly attached to a joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Name (link or joint name).
    pub name: String,
    /// What it marks.
    pub kind: FrameKind,
    /// The joint that carries it.
    pub parent_joint: JointId,
    /// Its placement in the parent joint's frame.
    pub placement: Se3,
}

/// A geometric primitive of a link (URDF `<visual>` or `<collision>`).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box with these half extents.
    Box {
        /// Half side lengths along x, y, z.
        half_extents: Vector3<f64>,
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length.
        length: f64,
    },
    /// A mesh file (kept by name; this crate does not load meshes).
    Mesh {
        /// The file name as written in the URDF.
        filename: String,
    },
}

/// A shape attached to a joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// The URDF link it belongs to.
    pub link: String,
    /// The joint that carries it.
    pub parent_joint: JointId,
    /// Its placement in the joint frame.
    pub placement: Se3,
    /// The shape.
    pub shape: Shape,
    /// RGBA colour, if the URDF gives one.
    pub rgba: Option<[f64; 4]>,
}

/// An immutable kinematic tree with its inertias, limits, frames and geometry.
///
/// Joints are numbered in Pinocchio's order: depth-first from the root, siblings sorted by joint
/// name. Joint 0 is the universe. Every per-joint vector has `njoints()` entries.
#[derive(Clone, Debug)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// Configuration dimension.
    pub nq: usize,
    /// Velocity dimension.
    pub nv: usize,
    /// Gravity as a linear acceleration in the world frame (default (0, 0, -9.81)).
    pub gravity: Vector3<f64>,
    pub(crate) joint_names: Vec<String>,
    pub(crate) kinds: Vec<Option<JointKind>>,
    pub(crate) parents: Vec<JointId>,
    pub(crate) placements: Vec<Se3>,
    pub(crate) inertias: Vec<Inertia>,
    pub(crate) idx_q: Vec<usize>,
    pub(crate) idx_v: Vec<usize>,
    pub(crate) supports: Vec<Vec<JointId>>,
    pub(crate) subtree_end: Vec<JointId>,
    pub(crate) dof_parent: Vec<Option<usize>>,
    /// Number of dofs in the subtree of each dof, itself included (contiguous in depth-first order).
    pub(crate) nv_subtree: Vec<usize>,
    pub(crate) dof_joint: Vec<JointId>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) lower_position: Vec<f64>,
    pub(crate) upper_position: Vec<f64>,
    pub(crate) velocity_limit: Vec<f64>,
    pub(crate) effort_limit: Vec<f64>,
    pub(crate) armature: Vec<f64>,
    pub(crate) damping: Vec<f64>,
    pub(crate) collisions: Vec<Geometry>,
    pub(crate) visuals: Vec<Geometry>,
}

impl Model {
    /// Number of joints, the universe included.
    pub fn njoints(&self) -> usize {
        self.parents.len()
    }

    /// Joint names in configuration order, the universe first (Pinocchio's `model.names`).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The joint with this name.
    pub fn joint_id(&self, name: &str) -> Option<JointId> {
        self.joint_names.iter().position(|n| n == name)
    }

    /// A joint's type (`None` for the universe).
    pub fn joint_kind(&self, j: JointId) -> Option<JointKind> {
        self.kinds.get(j).copied().flatten()
    }

    /// A joint's parent joint (the universe is its own parent).
    pub fn parent(&self, j: JointId) -> JointId {
        self.parents[j]
    }

    /// A joint's placement in its parent joint's frame at the zero configuration.
    pub fn joint_placement(&self, j: JointId) -> &Se3 {
        &self.placements[j]
    }

    /// The spatial inertia carried by a joint (its body and merged fixed children), in its frame.
    pub fn inertia(&self, j: JointId) -> &Inertia {
        &self.inertias[j]
    }

    /// First index of a joint in the configuration vector.
    pub fn idx_q(&self, j: JointId) -> usize {
        self.idx_q[j]
    }

    /// First index of a joint in the velocity vector.
    pub fn idx_v(&self, j: JointId) -> usize {
        self.idx_v[j]
    }

    /// The joint owning a velocity index.
    pub fn joint_of_dof(&self, dof: usize) -> JointId {
        self.dof_joint[dof]
    }

    /// The joints from the root down to `j`, `j` included (the universe excluded).
    pub fn supports(&self, j: JointId) -> &[JointId] {
        &self.supports[j]
    }

    /// True when `ancestor` supports `j` (is `j` or one of its ancestors).
    pub fn is_ancestor(&self, ancestor: JointId, j: JointId) -> bool {
        ancestor <= j && j < self.subtree_end[ancestor]
    }

    /// All operational frames.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The first frame with this name (links and joints both have frames).
    pub fn frame_id(&self, name: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// The frame with this name and kind.
    pub fn frame_id_of_kind(&self, name: &str, kind: FrameKind) -> Option<FrameId> {
        self.frames
            .iter()
            .position(|f| f.name == name && f.kind == kind)
    }

    /// Lower position limits (nq entries; -inf where unbounded).
    pub fn lower_position_limit(&self) -> &[f64] {
        &self.lower_position
    }

    /// Upper position limits (nq entries; +inf where unbounded).
    pub fn upper_position_limit(&self) -> &[f64] {
        &self.upper_position
    }

    /// The position limits (lower, upper) of joint `j` if it is a revolute or prismatic one
    /// (-inf / +inf where unbounded); `None` for the other kinds, whose configuration has no
    /// such bounds (continuous, free-flyer, fixed base).
    pub fn position_limits(&self, j: JointId) -> Option<(f64, f64)> {
        match self.joint_kind(j)? {
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                let iq = self.idx_q(j);
                Some((self.lower_position[iq], self.upper_position[iq]))
            }
            _ => None,
        }
    }

    /// Velocity limits (nv entries; +inf where unknown).
    pub fn velocity_limit(&self) -> &[f64] {
        &self.velocity_limit
    }

    /// Effort limits (nv entries; +inf where unknown or unactuated).
    pub fn effort_limit(&self) -> &[f64] {
        &self.effort_limit
    }

    /// Joint armature added to the diagonal of the mass matrix (nv entries).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// Viscous joint damping (nv entries); not used by the algorithms, read by simulators.
    pub fn damping(&self) -> &[f64] {
        &self.damping
    }

    /// Collision geometry from the URDF `<collision>` elements.
    pub fn collisions(&self) -> &[Geometry] {
        &self.collisions
    }

    /// Visual geometry from the URDF `<visual>` elements.
    pub fn visuals(&self) -> &[Geometry] {
        &self.visuals
    }

    /// Total mass.
    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().skip(1).map(|y| y.mass).sum()
    }

    /// True when joint 1 is a free-flyer.
    pub fn has_free_flyer(&self) -> bool {
        matches!(self.kinds.get(1), Some(Some(JointKind::FreeFlyer)))
    }

    /// Number of actuated degrees of freedom (nv minus the free-flyer's 6).
    pub fn n_actuated(&self) -> usize {
        if self.has_free_flyer() {
            self.nv - 6
        } else {
            self.nv
        }
    }

    /// Returns a copy with other armature values (nv entries, finite, non-negative).
    pub fn with_armature(mut self, armature: &[f64]) -> Result<Self, crate::ModelError> {
        if armature.len() != self.nv || armature.iter().any(|a| !a.is_finite() || *a < 0.0) {
            return Err(crate::ModelError::NonFinite(format!(
                "armature: need {} finite non-negative values",
                self.nv
            )));
        }
        self.armature.copy_from_slice(armature);
        Ok(self)
    }
}
