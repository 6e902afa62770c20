//! Robot collision boxes against the terrain, through parry, with manifold reduction.
//!
//! parry returns one manifold per terrain triangle or stone (a foot pressed into a heightfield
//! gives dozens of points). Per robot box we keep the convex hull of the points projected on the
//! plane orthogonal to their mean normal, capped at [`MAX_POINTS_PER_BOX`] by dropping the hull
//! vertex that subtends the least area, and always the deepest point.

use nalgebra::{Isometry3, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::{
    ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, PersistentQueryDispatcher,
};
use parry3d_f64::shape::Cuboid;

use crate::terrain::{Terrain, from_parry, pose_to_parry, to_parry};

/// Most contact points kept per robot box after reduction.
pub const MAX_POINTS_PER_BOX: usize = 8;

/// One collision box of the robot.
#[derive(Clone, Debug)]
pub(crate) struct Collider {
    /// Joint (body) carrying the box.
    pub joint: usize,
    /// Box placement in the joint frame.
    pub local: Isometry3<f64>,
    /// The parry shape.
    pub cuboid: Cuboid,
    /// Index in the simulator's foot list, if this box is a foot.
    pub foot: Option<usize>,
    /// Radius of the bounding sphere about the box centre.
    pub radius: f64,
}

/// A contact candidate between a robot box and the terrain.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    pub collider: usize,
    /// Point on the robot box surface (world).
    pub point: Vector3<f64>,
    /// Terrain outward normal (world), pointing towards the robot.
    pub normal: Vector3<f64>,
    /// Signed distance (negative: penetration).
    pub dist: f64,
}

type Manifold = ContactManifold<(), ()>;

/// Persistent collision state: parry workspaces and manifolds per (box, terrain part).
pub(crate) struct CollisionWorld {
    pub colliders: Vec<Collider>,
    manifolds: Vec<Vec<Manifold>>,
    workspaces: Vec<Option<ContactManifoldsWorkspace>>,
    nparts: usize,
    raw: Vec<Candidate>,
    hull: Vec<(f64, f64, usize)>,
    hull_out: Vec<(f64, f64, usize)>,
    /// Speculative distance: points closer than this are handed to the solver.
    pub prediction: f64,
}

impl CollisionWorld {
    pub fn new(colliders: Vec<Collider>, terrain: &Terrain, prediction: f64) -> Self {
        let nparts = terrain.parts().len();
        let n = colliders.len() * nparts;
        Self {
            colliders,
            manifolds: (0..n).map(|_| Vec::new()).collect(),
            workspaces: (0..n).map(|_| None).collect(),
            nparts,
            raw: Vec::with_capacity(256),
            hull: Vec::with_capacity(256),
            hull_out: Vec::with_capacity(512),
            prediction,
        }
    }

    /// Appends the reduced contact candidates of all boxes to `out`.
    /// `placement(joint)` gives the world placement of a joint frame.
    pub fn detect(
        &mut self,
        terrain: &Terrain,
        placement: impl Fn(usize) -> Isometry3<f64>,
        out: &mut Vec<Candidate>,
    ) {
        let dispatcher = DefaultQueryDispatcher;
        let top = terrain.z_max();
        for (ci, col) in self.colliders.iter().enumerate() {
            let pose_world = placement(col.joint) * col.local;
            let centre = pose_world.translation.vector;
            let pose2: Pose = pose_to_parry(&pose_world);
            self.raw.clear();
            for (pi, part) in terrain.parts().iter().enumerate() {
                let slot = ci * self.nparts + pi;
                let is_plane = part.shape.as_halfspace().is_some();
                // Cheap culling: bounded parts cannot touch a box entirely above them.
                if !is_plane && centre.z - col.radius > top + self.prediction {
                    self.manifolds[slot].clear();
                    continue;
                }
                if let Some(hs) = part.shape.as_halfspace() {
                    // A box far above an (inclined) plane: skip.
                    let n = part.pose.rotation * hs.normal;
                    let d = (to_parry(centre) - part.pose.translation).dot(n);
                    if d - col.radius > self.prediction {
                        self.manifolds[slot].clear();
                        continue;
                    }
                }
                let pos12 = part.pose.inv_mul(&pose2);
                let manifolds = &mut self.manifolds[slot];
                if dispatcher
                    .contact_manifolds(
                        &pos12,
                        &*part.shape,
                        &col.cuboid,
                        self.prediction,
                        manifolds,
                        &mut self.workspaces[slot],
                    )
                    .is_err()
                {
                    continue;
                }
                for m in manifolds.iter() {
                    let sub1 = m.subshape_pos1().copied().unwrap_or(Pose::IDENTITY);
                    let frame1 = part.pose * sub1;
                    let sub2 = m.subshape_pos2().copied().unwrap_or(Pose::IDENTITY);
                    let frame2 = pose2 * sub2;
                    let n = from_parry(frame1.rotation * m.local_n1);
                    for c in &m.points {
                        if c.dist > self.prediction {
                            continue;
                        }
                        let p = from_parry(frame2.transform_point(c.local_p2));
                        self.raw.push(Candidate {
                            collider: ci,
                            point: p,
                            normal: n,
                            dist: c.dist,
                        });
                    }
                }
            }
            reduce(&mut self.raw, &mut self.hull, &mut self.hull_out, out);
        }
    }
}

/// Reduces one box's raw points (see the module doc) and appends them to `out`.
fn reduce(
    raw: &mut Vec<Candidate>,
    hull: &mut Vec<(f64, f64, usize)>,
    scratch: &mut Vec<(f64, f64, usize)>,
    out: &mut Vec<Candidate>,
) {
    if raw.len() <= 4 {
        out.extend_from_slice(raw);
        return;
    }
    // Merge duplicates (adjacent triangles report the same box vertex): keep the deepest.
    let mut k = 0;
    while k < raw.len() {
        let mut j = k + 1;
        while j < raw.len() {
            if (raw[j].point - raw[k].point).norm_squared() < 1e-6 {
                if raw[j].dist < raw[k].dist {
                    raw[k] = raw[j];
                }
                raw.swap_remove(j);
            } else {
                j += 1;
            }
        }
        k += 1;
    }
    if raw.len() <= 4 {
        out.extend_from_slice(raw);
        return;
    }
    let mean = raw.iter().fold(Vector3::zeros(), |a, c| a + c.normal);
    let n = if mean.norm() > 1e-9 {
        mean.normalize()
    } else {
        Vector3::z()
    };
    let e1 = n
        .cross(&if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let e2 = n.cross(&e1);
    hull.clear();
    hull.extend(
        raw.iter()
            .enumerate()
            .map(|(i, c)| (c.point.dot(&e1), c.point.dot(&e2), i)),
    );
    convex_hull_2d(hull, scratch);
    while hull.len() > MAX_POINTS_PER_BOX - 1 {
        // Drop the vertex whose triangle with its neighbours has the least area.
        let m = hull.len();
        let mut best = (f64::INFINITY, 0);
        for i in 0..m {
            let (a, b, c) = (hull[(i + m - 1) % m], hull[i], hull[(i + 1) % m]);
            let area = ((b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)).abs();
            if area < best.0 {
                best = (area, i);
            }
        }
        hull.remove(best.1);
    }
    let deepest = (0..raw.len())
        .min_by(|&a, &b| raw[a].dist.total_cmp(&raw[b].dist))
        .unwrap_or(0);
    let mut has_deepest = false;
    for &(_, _, i) in hull.iter() {
        has_deepest |= i == deepest;
        out.push(raw[i]);
    }
    if !has_deepest {
        out.push(raw[deepest]);
    }
}

/// Andrew's monotone chain; keeps strictly convex vertices, counter-clockwise.
fn convex_hull_2d(pts: &mut Vec<(f64, f64, usize)>, h: &mut Vec<(f64, f64, usize)>) {
    pts.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let n = pts.len();
    if n < 3 {
        return;
    }
    let cross = |o: (f64, f64, usize), a: (f64, f64, usize), b: (f64, f64, usize)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    h.clear();
    for &p in pts.iter() {
        while h.len() >= 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 1e-12 {
            h.pop();
        }
        h.push(p);
    }
    let lower = h.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while h.len() >= lower && cross(h[h.len() - 2], h[h.len() - 1], p) <= 1e-12 {
            h.pop();
        }
        h.push(p);
    }
    h.pop();
    pts.clear();
    pts.extend_from_slice(h);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    // Counted per thread: the unit tests of this crate run in parallel in one process, and a
    // global counter would also count the other tests' allocations.
    thread_local! {
        static ALLOCS: Cell<usize> = const { Cell::new(0) };
    }
    fn allocs() -> usize {
        ALLOCS.with(Cell::get)
    }

    struct Counting;
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }
    #[global_allocator]
    static GLOBAL: Counting = Counting;

    /// Allocations per `detect` of one HRP-2-sized foot box pressed 1 mm into the terrain.
    fn allocations_per_detect(terrain: &Terrain) -> (f64, usize) {
        let foot = Collider {
            joint: 0,
            local: Isometry3::identity(),
            cuboid: Cuboid::new(parry3d_f64::math::Vector::new(0.12, 0.068, 0.0175)),
            foot: Some(0),
            radius: 0.14,
        };
        let mut world = CollisionWorld::new(vec![foot], terrain, 0.005);
        let z = terrain.height(0.0, 0.0).max(terrain.z_max()) + 0.0175 - 0.001;
        let pose = Isometry3::translation(0.0, 0.0, z);
        let mut out = Vec::with_capacity(64);
        for _ in 0..3 {
            out.clear();
            world.detect(terrain, |_| pose, &mut out);
        }
        let n = 100;
        let before = allocs();
        for _ in 0..n {
            out.clear();
            world.detect(terrain, |_| pose, &mut out);
        }
        ((allocs() - before) as f64 / n as f64, out.len())
    }

    #[test]
    fn allocations_come_from_parry_manifolds() {
        // One half-space manifold rebuilds its point list once per call; on gravel every
        // touched stone's manifold does. walk-sim's own buffers are reused.
        let (flat, nf) = allocations_per_detect(&Terrain::by_name("flat", 0).unwrap());
        let (gravel, ng) = allocations_per_detect(&Terrain::by_name("gravel", 3).unwrap());
        println!(
            "allocations per detect of one foot: flat {flat} ({nf} points), gravel {gravel} ({ng} points)"
        );
        assert_eq!(flat, 1.0);
        assert!(gravel >= 1.0);
    }

    #[test]
    fn hull_keeps_corners_of_a_grid() {
        let mut pts: Vec<(f64, f64, usize)> = (0..25)
            .map(|i| ((i % 5) as f64, (i / 5) as f64, i))
            .collect();
        convex_hull_2d(&mut pts, &mut Vec::new());
        let mut ids: Vec<usize> = pts.iter().map(|p| p.2).collect();
        ids.sort();
        assert_eq!(ids, vec![0, 4, 20, 24]);
    }
}
