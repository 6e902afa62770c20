//! Building a [`Model`] from URDF (through `urdf-rs`) and its dynamics sidecar file.
//!
//! The joint order is Pinocchio's: depth-first from the root link, the child joints of each
//! link visited in joint-name order (urdfdom keeps a link's children in a map keyed by joint
//! name). Fixed joints are merged: the child link's inertia is added to the moving joint that
//! carries it, and its frames (a `FixedJoint` frame and a `Body` frame) are kept.
//!
//! # Dynamics sidecar
//! URDF has no field for joint armature (rotor inertia reflected through the gear). The loader
//! reads it, with viscous damping, from an optional TOML file next to the URDF named
//! `<name>.dynamics.toml` (for `hrp2.urdf`: `hrp2.dynamics.toml`):
//!
//! ```toml
//! [default]            # applies to every actuated joint
//! armature = 0.1       # kg m² (or kg for prismatic joints)
//! damping = 0.2        # N m s / rad
//! [joints]
//! RLEG_JOINT3 = { armature = 0.45 }
//! ```
//! Without a sidecar, armature and damping are zero. A URDF `<dynamics damping=..>` element
//! sets the damping of its joint unless the sidecar overrides it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SymmetricEigen, Unit, Vector3};

use crate::error::ModelError;
use crate::model::{Frame, JointId};
use crate::model::{FrameKind, Geometry, JointKind, Model, RootJoint, Shape};
use crate::spatial::{Inertia, Se3};

/// Loads a URDF file, and its dynamics sidecar `<stem>.dynamics.toml` if present.
pub fn load_urdf_file(path: impl AsRef<Path>, root: RootJoint) -> Result<Model, ModelError> {
    let path = path.as_ref();
    let xml = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let sidecar = sidecar_path(path);
    let sidecar = if sidecar.exists() {
        let text = std::fs::read_to_string(&sidecar).map_err(|source| ModelError::Io {
            path: sidecar.clone(),
            source,
        })?;
        Some((sidecar, text))
    } else {
        None
    };
    build(
        &xml,
        root,
        sidecar.as_ref().map(|(p, t)| (p.as_path(), t.as_str())),
    )
}

/// The sidecar path the loader looks for next to a URDF.
pub fn sidecar_path(urdf: &Path) -> PathBuf {
    let stem = urdf
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    urdf.with_file_name(format!("{stem}.dynamics.toml"))
}

/// Builds a model from URDF text, with an optional sidecar (its path, for messages, and text).
pub fn load_urdf_str(
    xml: &str,
    root: RootJoint,
    sidecar: Option<(&Path, &str)>,
) -> Result<Model, ModelError> {
    build(xml, root, sidecar)
}

fn finite3(v: [f64; 3], what: impl FnOnce() -> String) -> Result<[f64; 3], ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(ModelError::NonFinite(what()))
    }
}

fn pose(p: &urdf_rs::Pose, what: &str) -> Result<Se3, ModelError> {
    let xyz = finite3(*p.xyz, || format!("{what} origin xyz"))?;
    let rpy = finite3(*p.rpy, || format!("{what} origin rpy"))?;
    Ok(Se3::from_xyz_rpy(xyz, rpy))
}

fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia, ModelError> {
    let i = &link.inertial;
    let m = i.mass.value;
    let bad = |reason: String| ModelError::InvalidInertia {
        link: link.name.clone(),
        reason,
    };
    if !m.is_finite() || m < 0.0 {
        return Err(bad(format!("mass {m} must be finite and non-negative")));
    }
    let t = &i.inertia;
    let ic = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    if ic.iter().any(|x| !x.is_finite()) {
        return Err(bad("inertia tensor has non-finite entries".into()));
    }
    let eig = SymmetricEigen::new(ic).eigenvalues;
    let scale = ic.trace().abs().max(1e-12);
    let tol = 1e-9 * scale;
    if eig.iter().any(|&l| l < -tol) {
        return Err(bad(format!(
            "inertia tensor is not positive semi-definite (eigenvalues {:?})",
            eig.as_slice()
        )));
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a > b + c + tol || b > a + c + tol || c > a + b + tol {
        return Err(bad(format!(
            "principal moments {:?} violate the triangle inequality",
            eig.as_slice()
        )));
    }
    let frame = pose(&i.origin, &format!("link `{}` inertial", link.name))?;
    let ic_link = frame.rotation * ic * frame.rotation.transpose();
    Ok(Inertia::from_com(m, frame.translation, ic_link))
}

fn shape(g: &urdf_rs::Geometry) -> Shape {
    match g {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            half_extents: Vector3::new(size[0], size[1], size[2]) * 0.5,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
        urdf_rs::Geometry::Cylinder { radius, length }
        | urdf_rs::Geometry::Capsule { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => Shape::Mesh {
            filename: filename.clone(),
        },
    }
}

#[derive(Default)]
struct Builder {
    names: Vec<String>,
    kinds: Vec<Option<JointKind>>,
    parents: Vec<JointId>,
    placements: Vec<Se3>,
    inertias: Vec<Inertia>,
    frames: Vec<Frame>,
    limits: Vec<(f64, f64, f64, f64)>,
    urdf_damping: Vec<f64>,
    collisions: Vec<Geometry>,
    visuals: Vec<Geometry>,
}

impl Builder {
    fn add_joint(
        &mut self,
        name: &str,
        kind: Option<JointKind>,
        parent: JointId,
        placement: Se3,
    ) -> JointId {
        self.names.push(name.to_owned());
        self.kinds.push(kind);
        self.parents.push(parent);
        self.placements.push(placement);
        self.inertias.push(Inertia::zero());
        self.limits.push((
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::INFINITY,
            f64::INFINITY,
        ));
        self.urdf_damping.push(0.0);
        self.names.len() - 1
    }
}

struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    links: BTreeMap<&'a str, usize>,
    children: BTreeMap<&'a str, Vec<usize>>,
    materials: BTreeMap<&'a str, [f64; 4]>,
}

fn visit(
    tree: &Tree,
    b: &mut Builder,
    link_idx: usize,
    joint: JointId,
    j_m_l: Se3,
) -> Result<(), ModelError> {
    let link = &tree.robot.links[link_idx];
    b.frames.push(Frame {
        name: link.name.clone(),
        kind: FrameKind::Body,
        parent_joint: joint,
        placement: j_m_l,
    });
    if joint != 0 {
        let y = j_m_l.act_inertia(&link_inertia(link)?);
        b.inertias[joint] += y;
    } else {
        link_inertia(link)?; // validated even when welded to the world
    }
    for c in &link.collision {
        b.collisions.push(Geometry {
            link: link.name.clone(),
            parent_joint: joint,
            placement: j_m_l.mul(&pose(
                &c.origin,
                &format!("link `{}` collision", link.name),
            )?),
            shape: shape(&c.geometry),
            rgba: None,
        });
    }
    for v in &link.visual {
        let rgba = v.material.as_ref().and_then(|m| {
            m.color
                .as_ref()
                .map(|c| *c.rgba)
                .or_else(|| tree.materials.get(m.name.as_str()).copied())
        });
        b.visuals.push(Geometry {
            link: link.name.clone(),
            parent_joint: joint,
            placement: j_m_l.mul(&pose(&v.origin, &format!("link `{}` visual", link.name))?),
            shape: shape(&v.geometry),
            rgba,
        });
    }
    let empty = Vec::new();
    for &ji in tree.children.get(link.name.as_str()).unwrap_or(&empty) {
        let uj = &tree.robot.joints[ji];
        let placement = j_m_l.mul(&pose(&uj.origin, &format!("joint `{}`", uj.name))?);
        let child = tree.links[uj.child.link.as_str()];
        let axis = || -> Result<Unit<Vector3<f64>>, ModelError> {
            let a = *uj.axis.xyz;
            let v = Vector3::new(a[0], a[1], a[2]);
            if !v.iter().all(|x| x.is_finite()) || v.norm() < 1e-12 {
                return Err(ModelError::InvalidAxis {
                    joint: uj.name.clone(),
                    axis: a,
                });
            }
            Ok(Unit::new_normalize(v))
        };
        let kind = match uj.joint_type {
            urdf_rs::JointType::Fixed => None,
            urdf_rs::JointType::Revolute => Some(JointKind::Revolute { axis: axis()? }),
            urdf_rs::JointType::Continuous => Some(JointKind::RevoluteUnbounded { axis: axis()? }),
            urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic { axis: axis()? }),
            ref other => {
                return Err(ModelError::UnsupportedJoint {
                    joint: uj.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                });
            }
        };
        match kind {
            None => {
                b.frames.push(Frame {
                    name: uj.name.clone(),
                    kind: FrameKind::FixedJoint,
                    parent_joint: joint,
                    placement,
                });
                visit(tree, b, child, joint, placement)?;
            }
            Some(kind) => {
                let id = b.add_joint(&uj.name, Some(kind), joint, placement);
                let l = &uj.limit;
                let vals = [l.lower, l.upper, l.effort, l.velocity];
                if vals.iter().any(|x| x.is_nan()) {
                    return Err(ModelError::NonFinite(format!("joint `{}` limits", uj.name)));
                }
                let unset = vals.iter().all(|x| *x == 0.0);
                let inf = f64::INFINITY;
                b.limits[id] = match kind {
                    JointKind::RevoluteUnbounded { .. } => (
                        f64::NEG_INFINITY,
                        inf,
                        if unset { inf } else { l.effort },
                        if unset { inf } else { l.velocity },
                    ),
                    _ if unset => (f64::NEG_INFINITY, inf, inf, inf),
                    _ => (l.lower, l.upper, l.effort, l.velocity),
                };
                if let Some(d) = &uj.dynamics {
                    b.urdf_damping[id] = d.damping;
                }
                b.frames.push(Frame {
                    name: uj.name.clone(),
                    kind: FrameKind::Joint,
                    parent_joint: id,
                    placement: Se3::identity(),
                });
                visit(tree, b, child, id, Se3::identity())?;
            }
        }
    }
    Ok(())
}

#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SidecarEntry {
    armature: Option<f64>,
    damping: Option<f64>,
}

#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Sidecar {
    #[serde(default)]
    default: SidecarEntry,
    #[serde(default)]
    joints: BTreeMap<String, SidecarEntry>,
}

fn build(
    xml: &str,
    root_joint: RootJoint,
    sidecar: Option<(&Path, &str)>,
) -> Result<Model, ModelError> {
    let robot =
        urdf_rs::read_from_string(xml).map_err(|e| ModelError::MalformedUrdf(e.to_string()))?;
    if robot.links.is_empty() {
        return Err(ModelError::MalformedUrdf("the robot has no link".into()));
    }
    let mut links = BTreeMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if links.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::NotATree(format!(
                "link `{}` is defined twice",
                l.name
            )));
        }
    }
    let mut children: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    let mut has_parent = vec![false; robot.links.len()];
    let mut joint_names = std::collections::BTreeSet::new();
    for (ji, j) in robot.joints.iter().enumerate() {
        if !joint_names.insert(j.name.as_str()) {
            return Err(ModelError::NotATree(format!(
                "joint `{}` is defined twice",
                j.name
            )));
        }
        if j.mimic.is_some() {
            return Err(ModelError::MimicJoint {
                joint: j.name.clone(),
            });
        }
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(ModelError::UnknownLink {
                    joint: j.name.clone(),
                    link: l.clone(),
                });
            }
        }
        let c = links[j.child.link.as_str()];
        if has_parent[c] {
            return Err(ModelError::NotATree(format!(
                "link `{}` has two parent joints",
                j.child.link
            )));
        }
        has_parent[c] = true;
        children.entry(j.parent.link.as_str()).or_default().push(ji);
    }
    for v in children.values_mut() {
        v.sort_by(|a, b| robot.joints[*a].name.cmp(&robot.joints[*b].name));
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&i| !has_parent[i]).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(ModelError::NotATree(
                "no root link (the joints form a cycle)".into(),
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&i| robot.links[i].name.as_str()).collect();
            return Err(ModelError::NotATree(format!(
                "several root links: {names:?}"
            )));
        }
    };
    let mut materials = BTreeMap::new();
    for m in &robot.materials {
        if let Some(c) = &m.color {
            materials.insert(m.name.as_str(), *c.rgba);
        }
    }
    let tree = Tree {
        robot: &robot,
        links,
        children,
        materials,
    };
    let mut b = Builder::default();
    b.add_joint("universe", None, 0, Se3::identity());
    let start = match root_joint {
        RootJoint::Fixed => 0,
        RootJoint::FreeFlyer => {
            let id = b.add_joint("root_joint", Some(JointKind::FreeFlyer), 0, Se3::identity());
            b.frames.push(Frame {
                name: "root_joint".into(),
                kind: FrameKind::Joint,
                parent_joint: id,
                placement: Se3::identity(),
            });
            id
        }
    };
    visit(&tree, &mut b, root, start, Se3::identity())?;
    let visited = b
        .frames
        .iter()
        .filter(|f| f.kind == FrameKind::Body)
        .count();
    if visited != robot.links.len() {
        return Err(ModelError::NotATree(
            "some links are not connected to the root".into(),
        ));
    }
    finish(b, robot.name.clone(), sidecar)
}

fn finish(b: Builder, name: String, sidecar: Option<(&Path, &str)>) -> Result<Model, ModelError> {
    let nj = b.names.len();
    let mut idx_q = vec![0; nj];
    let mut idx_v = vec![0; nj];
    let (mut nq, mut nv) = (0, 0);
    for j in 1..nj {
        let k = b.kinds[j].expect("moving joint");
        idx_q[j] = nq;
        idx_v[j] = nv;
        nq += k.nq();
        nv += k.nv();
    }
    let mut supports = vec![Vec::new(); nj];
    for j in 1..nj {
        let mut s = supports[b.parents[j]].clone();
        s.push(j);
        supports[j] = s;
    }
    // Depth-first numbering: the subtree of j is the contiguous range j..subtree_end[j].
    let mut subtree_end: Vec<JointId> = (0..nj).map(|j| j + 1).collect();
    subtree_end[0] = nj;
    for j in (1..nj).rev() {
        let p = b.parents[j];
        if p != 0 {
            subtree_end[p] = subtree_end[p].max(subtree_end[j]);
        }
    }
    let mut dof_parent = vec![None; nv];
    let mut dof_joint = vec![0; nv];
    for j in 1..nj {
        let k = b.kinds[j].expect("moving joint");
        let p = b.parents[j];
        for d in 0..k.nv() {
            let dof = idx_v[j] + d;
            dof_joint[dof] = j;
            dof_parent[dof] = if d > 0 {
                Some(dof - 1)
            } else if p == 0 {
                None
            } else {
                Some(idx_v[p] + b.kinds[p].expect("moving joint").nv() - 1)
            };
        }
    }
    let nv_subtree: Vec<usize> = (0..nv)
        .map(|d| {
            let end = subtree_end[dof_joint[d]];
            let end_dof = if end < nj { idx_v[end] } else { nv };
            end_dof - d
        })
        .collect();
    let mut lower = vec![f64::NEG_INFINITY; nq];
    let mut upper = vec![f64::INFINITY; nq];
    let mut vel = vec![f64::INFINITY; nv];
    let mut eff = vec![f64::INFINITY; nv];
    let mut damping = vec![0.0; nv];
    let mut armature = vec![0.0; nv];
    for j in 1..nj {
        let k = b.kinds[j].expect("moving joint");
        let (lo, up, e, v) = b.limits[j];
        match k {
            JointKind::FreeFlyer => {
                for i in 3..7 {
                    lower[idx_q[j] + i] = -1.0;
                    upper[idx_q[j] + i] = 1.0;
                }
            }
            JointKind::RevoluteUnbounded { .. } => {
                lower[idx_q[j]] = -1.0;
                lower[idx_q[j] + 1] = -1.0;
                upper[idx_q[j]] = 1.0;
                upper[idx_q[j] + 1] = 1.0;
                vel[idx_v[j]] = v;
                eff[idx_v[j]] = e;
            }
            _ => {
                lower[idx_q[j]] = lo;
                upper[idx_q[j]] = up;
                vel[idx_v[j]] = v;
                eff[idx_v[j]] = e;
            }
        }
        if k != JointKind::FreeFlyer {
            damping[idx_v[j]] = b.urdf_damping[j];
        }
    }
    if let Some((path, text)) = sidecar {
        let err = |message: String| ModelError::Sidecar {
            path: path.to_path_buf(),
            message,
        };
        let s: Sidecar =
            toml::from_str(text).map_err(|e| err(e.to_string().trim().replace('\n', " ")))?;
        let check = |what: &str, x: Option<f64>| -> Result<Option<f64>, ModelError> {
            match x {
                Some(v) if !v.is_finite() || v < 0.0 => {
                    Err(err(format!("{what} = {v} must be finite and non-negative")))
                }
                _ => Ok(x),
            }
        };
        let da = check("default.armature", s.default.armature)?;
        let dd = check("default.damping", s.default.damping)?;
        for j in 1..nj {
            if b.kinds[j] == Some(JointKind::FreeFlyer) {
                continue;
            }
            if let Some(a) = da {
                armature[idx_v[j]] = a;
            }
            if let Some(d) = dd {
                damping[idx_v[j]] = d;
            }
        }
        for (jn, e) in &s.joints {
            let j = b.names.iter().position(|n| n == jn).filter(|&j| j > 0);
            let j = match j {
                Some(j) if b.kinds[j] != Some(JointKind::FreeFlyer) => j,
                _ => return Err(err(format!("unknown actuated joint `{jn}`"))),
            };
            if let Some(a) = check(&format!("{jn}.armature"), e.armature)? {
                armature[idx_v[j]] = a;
            }
            if let Some(d) = check(&format!("{jn}.damping"), e.damping)? {
                damping[idx_v[j]] = d;
            }
        }
    }
    Ok(Model {
        name,
        nq,
        nv,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        joint_names: b.names,
        kinds: b.kinds,
        parents: b.parents,
        placements: b.placements,
        inertias: b.inertias,
        idx_q,
        idx_v,
        supports,
        subtree_end,
        dof_parent,
        nv_subtree,
        dof_joint,
        frames: b.frames,
        lower_position: lower,
        upper_position: upper,
        velocity_limit: vel,
        effort_limit: eff,
        armature,
        damping,
        collisions: b.collisions,
        visuals: b.visuals,
    })
}

impl Model {
    /// Loads a URDF file (and its `<stem>.dynamics.toml` sidecar if present).
    pub fn from_urdf_file(path: impl AsRef<Path>, root: RootJoint) -> Result<Model, ModelError> {
        load_urdf_file(path, root)
    }

    /// Builds a model from URDF text (no sidecar: zero armature and damping).
    pub fn from_urdf_str(xml: &str, root: RootJoint) -> Result<Model, ModelError> {
        load_urdf_str(xml, root, None)
    }
}
