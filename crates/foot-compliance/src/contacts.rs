//! Observed contact points p_c and their reduction to the vertices of their convex hull on
//! the sole plane (Fig. 1: 5, 4, 3 or 2 contact points are the hull's vertices).

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::error::ComplianceError;
use crate::geometry::{FixedList, convex_hull_by, cross};

/// Most support contacts a foot hands to the stack (hull vertices beyond this are thinned
/// by dropping the vertex whose removal loses the least area).
pub const MAX_SUPPORT: usize = 8;

/// Capacity of the buffer of distinct observed points (after merging near-duplicates). When
/// it fills, it is compacted to its convex hull, which leaves the final hull unchanged.
pub const MAX_OBSERVED: usize = 256;

/// One observed contact: a point in the world and the force the ground applies there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactObservation {
    /// Contact point p_c (world).
    pub point: Point3<f64>,
    /// Contact force at p_c (world), applied by the ground on the foot.
    pub force: Vector3<f64>,
}

impl ContactObservation {
    /// An observation from a point and a force.
    pub fn new(point: Point3<f64>, force: Vector3<f64>) -> Self {
        Self { point, force }
    }
}

/// One reduced contact: a hull vertex on the sole plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Position in the sole frame, projected on the sole plane (z = 0).
    pub sole: Point2<f64>,
    /// Position in the world (the first observation merged into this point).
    pub world: Point3<f64>,
    /// Sum of the normal forces (along the sole normal) merged into this point.
    pub normal_force: f64,
}

impl Default for ContactPoint {
    fn default() -> Self {
        Self {
            sole: Point2::origin(),
            world: Point3::origin(),
            normal_force: 0.0,
        }
    }
}

/// How many contacts count for the heuristics of Sec. 3.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ContactCount {
    /// No contact.
    None,
    /// One contact point (or all within the merge tolerance of each other).
    One,
    /// Two contact points, or any number of collinear ones (they count as two).
    Two,
    /// Three or more non-collinear contact points: a support polygon.
    ThreeOrMore,
}

impl ContactCount {
    /// As a number (3 for `ThreeOrMore`).
    pub fn as_usize(self) -> usize {
        match self {
            ContactCount::None => 0,
            ContactCount::One => 1,
            ContactCount::Two => 2,
            ContactCount::ThreeOrMore => 3,
        }
    }
}

/// Tolerances of the contact reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReductionSettings {
    /// Points closer than this on the sole plane are one point (m). Default 5 mm: the
    /// scale of a simulator's contact-manifold jitter, well below the sole's 14 cm width.
    pub merge_tolerance: f64,
    /// Hull vertices all within this distance of the line through the farthest pair are
    /// collinear and count as two contacts (m). Default 3 mm.
    pub collinear_tolerance: f64,
    /// Points farther than this from the sole plane are not sole contacts and are ignored
    /// (m). Default 2 cm.
    pub plane_tolerance: f64,
    /// Observations whose normal force (along the sole normal) is below this are ignored
    /// (N). Default 0: any non-pulling contact counts.
    pub min_normal_force: f64,
}

impl Default for ReductionSettings {
    fn default() -> Self {
        Self {
            merge_tolerance: 0.005,
            collinear_tolerance: 0.003,
            plane_tolerance: 0.02,
            min_normal_force: 0.0,
        }
    }
}

impl ReductionSettings {
    /// Checks every value is finite and in range.
    pub fn validate(&self) -> Result<(), ComplianceError> {
        let pos = |name, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ComplianceError::InvalidSetting {
                    name,
                    why: "must be finite and > 0",
                })
            }
        };
        pos("merge_tolerance", self.merge_tolerance)?;
        pos("collinear_tolerance", self.collinear_tolerance)?;
        pos("plane_tolerance", self.plane_tolerance)?;
        if !self.min_normal_force.is_finite() {
            return Err(ComplianceError::InvalidSetting {
                name: "min_normal_force",
                why: "must be finite",
            });
        }
        Ok(())
    }
}

/// The reduced contacts of one tick: hull vertices (counter-clockwise when three or more)
/// and how many they count for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReducedContacts {
    /// The hull vertices (at most [`MAX_SUPPORT`]); for `Two` the two ends of the segment.
    pub vertices: FixedList<ContactPoint, MAX_SUPPORT>,
    /// Observations accepted (before merging).
    pub accepted: usize,
    /// Observations ignored (below the force threshold or off the sole plane).
    pub ignored: usize,
    /// Sum of accepted normal forces (N).
    pub total_normal_force: f64,
}

impl ReducedContacts {
    /// How many contacts these vertices count for.
    pub fn count(&self) -> ContactCount {
        match self.vertices.len() {
            0 => ContactCount::None,
            1 => ContactCount::One,
            2 => ContactCount::Two,
            _ => ContactCount::ThreeOrMore,
        }
    }

    /// The vertices' sole-plane positions into a fixed array (first `len` entries valid).
    pub fn sole_points(&self) -> ([Point2<f64>; MAX_SUPPORT], usize) {
        let mut out = [Point2::origin(); MAX_SUPPORT];
        for (o, v) in out.iter_mut().zip(self.vertices.iter()) {
            *o = v.sole;
        }
        (out, self.vertices.len())
    }

    /// Highest world z among the vertices (−∞ when empty).
    pub fn highest_world_z(&self) -> f64 {
        self.vertices
            .iter()
            .map(|v| v.world.z)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Reduces contact observations to hull vertices on the sole plane, over buffers sized once.
#[derive(Debug)]
pub struct ContactReducer {
    settings: ReductionSettings,
    buf: Vec<ContactPoint>,
    scratch: Vec<ContactPoint>,
}

impl Clone for ContactReducer {
    /// A clone with its own buffers at full capacity (a derived clone would shrink the
    /// working buffer to its length and allocate on the next ticks).
    fn clone(&self) -> Self {
        Self {
            settings: self.settings,
            buf: Vec::with_capacity(MAX_OBSERVED),
            scratch: self.scratch.clone(),
        }
    }
}

impl ContactReducer {
    /// A reducer with its buffers allocated once.
    pub fn new(settings: ReductionSettings) -> Result<Self, ComplianceError> {
        settings.validate()?;
        Ok(Self {
            settings,
            buf: Vec::with_capacity(MAX_OBSERVED),
            scratch: vec![ContactPoint::default(); 2 * MAX_OBSERVED],
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &ReductionSettings {
        &self.settings
    }

    /// Projects the observations on the sole plane of `sole_pose`, merges points closer than
    /// the merge tolerance, takes the convex hull, counts collinear hulls as two and thins
    /// hulls with more than [`MAX_SUPPORT`] vertices. Allocation-free.
    pub fn reduce(
        &mut self,
        sole_pose: &Isometry3<f64>,
        observations: &[ContactObservation],
        out: &mut ReducedContacts,
    ) -> Result<(), ComplianceError> {
        *out = ReducedContacts::default();
        self.buf.clear();
        let normal = sole_pose.rotation * Vector3::z();
        let s = self.settings;
        for obs in observations {
            if !(obs.point.iter().all(|v| v.is_finite()) && obs.force.iter().all(|v| v.is_finite()))
            {
                return Err(ComplianceError::NonFinite {
                    what: "contact observation",
                });
            }
            let local = sole_pose.inverse_transform_point(&obs.point);
            let fn_ = obs.force.dot(&normal);
            if fn_ < s.min_normal_force || local.z.abs() > s.plane_tolerance {
                out.ignored += 1;
                continue;
            }
            out.accepted += 1;
            out.total_normal_force += fn_;
            let p = Point2::new(local.x, local.y);
            let tol2 = s.merge_tolerance * s.merge_tolerance;
            if let Some(q) = self
                .buf
                .iter_mut()
                .find(|q| (q.sole - p).norm_squared() <= tol2)
            {
                q.normal_force += fn_;
                continue;
            }
            if self.buf.len() == MAX_OBSERVED {
                let k = convex_hull_by(&mut self.buf, &mut self.scratch, |c| c.sole);
                self.buf.truncate(k);
                if self.buf.len() == MAX_OBSERVED {
                    return Err(ComplianceError::TooManyContactPoints {
                        capacity: MAX_OBSERVED,
                    });
                }
            }
            self.buf.push(ContactPoint {
                sole: p,
                world: obs.point,
                normal_force: fn_,
            });
        }
        let k = convex_hull_by(&mut self.buf, &mut self.scratch, |c| c.sole);
        self.buf.truncate(k);
        drop_flat_vertices(&mut self.buf);
        if self.buf.len() >= 3 {
            reduce_collinear(&mut self.buf, s.collinear_tolerance);
        }
        while self.buf.len() > MAX_SUPPORT {
            drop_least_area_vertex(&mut self.buf);
        }
        for v in &self.buf {
            out.vertices.push(*v);
        }
        Ok(())
    }
}

/// If every vertex lies within `tol` of the line through the farthest pair, keeps only that
/// pair (collinear contacts count as two).
fn reduce_collinear(hull: &mut Vec<ContactPoint>, tol: f64) {
    let n = hull.len();
    let (mut bi, mut bj, mut best) = (0, 1, -1.0);
    for i in 0..n {
        for j in i + 1..n {
            let d = (hull[i].sole - hull[j].sole).norm_squared();
            if d > best {
                (bi, bj, best) = (i, j, d);
            }
        }
    }
    let a = hull[bi].sole;
    let e = hull[bj].sole - a;
    let len = e.norm();
    if len <= 0.0 {
        hull.truncate(1);
        return;
    }
    let collinear = hull
        .iter()
        .all(|c| (cross(e, c.sole - a) / len).abs() <= tol);
    if collinear {
        let (pi, pj) = (hull[bi], hull[bj]);
        hull.clear();
        hull.push(pi);
        hull.push(pj);
    }
}

/// Drops hull vertices that lie on the segment of their neighbours up to rounding (1e-9 m):
/// a contact in the middle of an edge adds nothing to the support polygon.
fn drop_flat_vertices(hull: &mut Vec<ContactPoint>) {
    let mut i = 0;
    while hull.len() > 3 && i < hull.len() {
        let n = hull.len();
        let a = hull[(i + n - 1) % n].sole;
        let b = hull[i].sole;
        let c = hull[(i + 1) % n].sole;
        let e = c - a;
        let len = e.norm();
        let t = if len > 0.0 {
            e.dot(&(b - a)) / (len * len)
        } else {
            -1.0
        };
        if len > 0.0 && t > 0.0 && t < 1.0 && (cross(e, b - a) / len).abs() < 1e-9 {
            hull.remove(i);
        } else {
            i += 1;
        }
    }
}

/// Removes the hull vertex whose triangle with its neighbours has the smallest area.
fn drop_least_area_vertex(hull: &mut Vec<ContactPoint>) {
    let n = hull.len();
    let mut best = (0, f64::INFINITY);
    for i in 0..n {
        let a = hull[(i + n - 1) % n].sole;
        let b = hull[i].sole;
        let c = hull[(i + 1) % n].sole;
        let area = 0.5 * cross(b - a, c - a).abs();
        if area < best.1 {
            best = (i, area);
        }
    }
    hull.remove(best.0);
}
