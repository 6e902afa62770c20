//! Feet, support polygons as half-planes (Eq. 16), the double-support inner approximation and
//! footstep reachability regions.

/// Which foot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The left foot.
    Left,
    /// The right foot.
    Right,
}

impl Side {
    /// The other foot.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
    /// +1 for the left foot, −1 for the right foot (the lateral direction it lies in).
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
    /// 0 for left, 1 for right (index into `[T; 2]` arrays).
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}

/// Pose of a foot on the ground: centre of the sole (x, y, z) and yaw.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FootPose {
    /// x of the sole centre (m).
    pub x: f64,
    /// y of the sole centre (m).
    pub y: f64,
    /// Height of the sole (m); the MPC itself is planar.
    pub z: f64,
    /// Yaw (rad).
    pub yaw: f64,
}

impl FootPose {
    /// A pose from its components.
    pub fn new(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        FootPose { x, y, z, yaw }
    }
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite() && self.yaw.is_finite()
    }
    /// The point `(lx, ly)` of the foot frame in the world.
    pub fn to_world(&self, lx: f64, ly: f64) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [self.x + c * lx - s * ly, self.y + s * lx + c * ly]
    }
    /// The world point `p` in the foot frame.
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// The half-plane `nx x + ny y ≤ b`, (nx, ny) a unit outward normal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HalfPlane {
    /// Normal x.
    pub nx: f64,
    /// Normal y.
    pub ny: f64,
    /// Offset.
    pub b: f64,
}

impl HalfPlane {
    /// Signed distance of `p` outside the half-plane (≤ 0 inside).
    pub fn violation(&self, p: [f64; 2]) -> f64 {
        self.nx * p[0] + self.ny * p[1] - self.b
    }
}

/// Rectangular sole: length along the foot x axis, width along y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootGeometry {
    /// Sole length (m).
    pub length: f64,
    /// Sole width (m).
    pub width: f64,
}

impl FootGeometry {
    /// The four edges of the sole of a foot at `pose`, shrunk by `margin`, as half-planes
    /// *relative to the foot centre*: `n·(z − c) ≤ b` (Eq. 16, d_x(θ), d_y(θ), b(θ)).
    pub fn relative_edges(&self, yaw: f64, margin: f64) -> [HalfPlane; 4] {
        let (s, c) = yaw.sin_cos();
        let hl = self.length / 2.0 - margin;
        let hw = self.width / 2.0 - margin;
        [
            HalfPlane {
                nx: c,
                ny: s,
                b: hl,
            },
            HalfPlane {
                nx: -c,
                ny: -s,
                b: hl,
            },
            HalfPlane {
                nx: -s,
                ny: c,
                b: hw,
            },
            HalfPlane {
                nx: s,
                ny: -c,
                b: hw,
            },
        ]
    }

    /// The same edges in absolute coordinates for a fixed foot.
    pub fn absolute_edges(&self, pose: &FootPose, margin: f64) -> [HalfPlane; 4] {
        let mut e = self.relative_edges(pose.yaw, margin);
        for h in &mut e {
            h.b += h.nx * pose.x + h.ny * pose.y;
        }
        e
    }

    /// The four sole corners of a foot at `pose`, counter-clockwise.
    pub fn corners(&self, pose: &FootPose) -> [[f64; 2]; 4] {
        let (hl, hw) = (self.length / 2.0, self.width / 2.0);
        [
            pose.to_world(hl, hw),
            pose.to_world(-hl, hw),
            pose.to_world(-hl, -hw),
            pose.to_world(hl, -hw),
        ]
    }
}

/// Convex hull (counter-clockwise) of up to 16 points, Andrew's monotone chain. Points closer
/// than 1e-9 m to an earlier one are merged first, and turns are tested exactly (a tolerance
/// on the turn test breaks the chain when points are nearly aligned, e.g. two feet at the same
/// x up to rounding). Returns the number of hull vertices written to `out`.
pub fn convex_hull(points: &[[f64; 2]], out: &mut [[f64; 2]; 16]) -> usize {
    let mut p = [[0.0f64; 2]; 16];
    let mut n = 0;
    for q in points.iter().take(16) {
        if !p[..n]
            .iter()
            .any(|r| (r[0] - q[0]).abs() < 1e-9 && (r[1] - q[1]).abs() < 1e-9)
        {
            p[n] = *q;
            n += 1;
        }
    }
    if n < 3 {
        out[..n].copy_from_slice(&p[..n]);
        return n;
    }
    p[..n].sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // The chain closes on its first point: it needs n + 1 entries when every point is a vertex.
    let mut h = [[0.0f64; 2]; 17];
    let mut k = 0usize;
    for i in 0..n {
        while k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0.0 {
            k -= 1;
        }
        h[k] = p[i];
        k += 1;
    }
    let lower = k + 1;
    for i in (0..n - 1).rev() {
        while k >= lower && cross(h[k - 2], h[k - 1], p[i]) <= 0.0 {
            k -= 1;
        }
        h[k] = p[i];
        k += 1;
    }
    let k = (k - 1).min(16);
    out[..k].copy_from_slice(&h[..k]);
    k
}

/// Thins the convex polygon `poly[..n]` to at most `max` vertices by dropping, one at a time,
/// the vertex whose triangle with its neighbours has the least area (an inner approximation).
/// Returns the new vertex count.
pub fn drop_least_area_vertices(poly: &mut [[f64; 2]], mut n: usize, max: usize) -> usize {
    n = n.min(poly.len());
    while n > max.max(3) {
        let mut best = (f64::INFINITY, 0);
        for k in 0..n {
            let (a, b, c) = (poly[(k + n - 1) % n], poly[k], poly[(k + 1) % n]);
            let area = ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs();
            if area < best.0 {
                best = (area, k);
            }
        }
        poly.copy_within(best.1 + 1..n, best.1);
        n -= 1;
    }
    n
}

/// Outward half-planes of a counter-clockwise convex polygon, each shrunk by `margin`.
pub fn polygon_edges(vertices: &[[f64; 2]], margin: f64, out: &mut [HalfPlane]) {
    let n = vertices.len();
    for i in 0..n {
        let a = vertices[i];
        let b = vertices[(i + 1) % n];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt().max(1e-15);
        let (nx, ny) = (dy / len, -dx / len);
        out[i] = HalfPlane {
            nx,
            ny,
            b: nx * a[0] + ny * a[1] - margin,
        };
    }
}

/// Area of a counter-clockwise polygon (for the crate's checks of sensed supports).
pub(crate) fn polygon_area(v: &[[f64; 2]]) -> f64 {
    area(v)
}

/// Area of a counter-clockwise polygon.
fn area(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        / 2.0
}

/// Double-support constraint with both feet fixed: the largest quadrilateral whose vertices are
/// vertices of the convex hull of both soles, shrunk by `margin`. It is a linear inner
/// approximation of the double-support polygon with the same row count (4) as one foot, so the
/// QP keeps a fixed size; for parallel feet side by side it is the hull itself.
pub fn double_support_edges(
    foot: &FootGeometry,
    a: &FootPose,
    b: &FootPose,
    margin: f64,
) -> [HalfPlane; 4] {
    let mut pts = [[0.0; 2]; 8];
    pts[..4].copy_from_slice(&foot.corners(a));
    pts[4..].copy_from_slice(&foot.corners(b));
    let mut hull = [[0.0; 2]; 16];
    let h = convex_hull(&pts, &mut hull);
    let mut best = [
        hull[0],
        hull[1 % h.max(1)],
        hull[2 % h.max(1)],
        hull[3 % h.max(1)],
    ];
    let mut best_area = f64::NEG_INFINITY;
    if h >= 4 {
        for i in 0..h {
            for j in i + 1..h {
                for k in j + 1..h {
                    for l in k + 1..h {
                        let q = [hull[i], hull[j], hull[k], hull[l]];
                        let ar = area(&q);
                        if ar > best_area {
                            best_area = ar;
                            best = q;
                        }
                    }
                }
            }
        }
    }
    let mut e = [HalfPlane::default(); 4];
    polygon_edges(&best, margin, &mut e);
    e
}

/// Edges of the true double-support polygon (convex hull of both soles) shrunk by `margin`;
/// used to check trajectories, not in the QP. Returns the number of edges written.
pub fn hull_edges(
    foot: &FootGeometry,
    a: &FootPose,
    b: &FootPose,
    margin: f64,
    out: &mut [HalfPlane; 16],
) -> usize {
    let mut pts = [[0.0; 2]; 8];
    pts[..4].copy_from_slice(&foot.corners(a));
    pts[4..].copy_from_slice(&foot.corners(b));
    let mut hull = [[0.0; 2]; 16];
    let h = convex_hull(&pts, &mut hull);
    polygon_edges(&hull[..h], margin, &mut out[..h]);
    h
}

/// Where the next foot may land relative to the support foot: a convex polygon given for the
/// *left* foot in the frame of the right support foot (counter-clockwise), mirrored (y → −y)
/// for the right foot, plus a bound on the relative yaw.
#[derive(Clone, Debug, PartialEq)]
pub struct Reachability {
    /// Counter-clockwise vertices for the left foot relative to the right foot (m).
    pub left_vertices: Vec<[f64; 2]>,
    /// Largest |yaw(next) − yaw(support)| (rad).
    pub max_relative_yaw: f64,
}

impl Default for Reachability {
    /// A pentagon suited to HRP-2 (0.8 s steps, up to 0.3 m long, 0.17-0.35 m wide).
    fn default() -> Self {
        Reachability {
            left_vertices: vec![
                [-0.20, 0.17],
                [0.30, 0.17],
                [0.30, 0.25],
                [0.10, 0.35],
                [-0.20, 0.35],
            ],
            max_relative_yaw: 0.3,
        }
    }
}

impl Reachability {
    /// Number of edges (rows per footstep in the QP).
    pub fn edge_count(&self) -> usize {
        self.left_vertices.len()
    }

    /// Half-planes, in the frame of the previous foot, for a foot of side `side`.
    pub fn local_edges(&self, side: Side, out: &mut [HalfPlane]) {
        let n = self.left_vertices.len();
        polygon_edges(&self.left_vertices, 0.0, out);
        if side == Side::Right {
            // Mirror y; mirroring reverses orientation but each edge's outward normal simply
            // has its y flipped, so edge set stays valid.
            for h in out[..n].iter_mut() {
                h.ny = -h.ny;
            }
        }
    }

    /// Whether `next` (of side `side`) lies in the region relative to `prev`, within `tol`.
    pub fn contains(&self, prev: &FootPose, side: Side, next: &FootPose, tol: f64) -> bool {
        let mut e = [HalfPlane::default(); 16];
        let n = self.edge_count().min(16);
        self.local_edges(side, &mut e[..n]);
        let l = prev.to_local([next.x, next.y]);
        e[..n].iter().all(|h| h.violation(l) <= tol)
            && (next.yaw - prev.yaw).abs() <= self.max_relative_yaw + tol
    }

    /// The x range of the region at the lateral offset `y` (for the left foot), if any.
    pub(crate) fn x_range_at(&self, y: f64) -> Option<(f64, f64)> {
        let mut e = [HalfPlane::default(); 16];
        let n = self.edge_count().min(16);
        self.local_edges(Side::Left, &mut e[..n]);
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for h in &e[..n] {
            let rhs = h.b - h.ny * y;
            if h.nx.abs() < 1e-12 {
                if rhs < 0.0 {
                    return None;
                }
            } else if h.nx > 0.0 {
                hi = hi.min(rhs / h.nx);
            } else {
                lo = lo.max(rhs / h.nx);
            }
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The y range of the region (for the left foot).
    pub(crate) fn y_range(&self) -> (f64, f64) {
        let lo = self
            .left_vertices
            .iter()
            .map(|v| v[1])
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .left_vertices
            .iter()
            .map(|v| v[1])
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parallel feet side by side whose x differ by rounding only: the hull is the
    /// rectangle spanning both (a tolerance in the turn test used to drop a corner here).
    #[test]
    fn thinning_drops_the_vertex_of_least_area_first() {
        // A square with a vertex just outside the middle of its right edge.
        let mut p = [
            [0.1, -0.1],
            [0.101, 0.0],
            [0.1, 0.1],
            [-0.1, 0.1],
            [-0.1, -0.1],
        ];
        let n = drop_least_area_vertices(&mut p, 5, 4);
        assert_eq!(n, 4);
        assert_eq!(p[..4], [[0.1, -0.1], [0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1]]);
        // Never below a triangle, never above the input.
        assert_eq!(drop_least_area_vertices(&mut p, 4, 1), 3);
        assert_eq!(drop_least_area_vertices(&mut p, 3, 8), 3);
    }

    #[test]
    fn hull_of_sixteen_points_all_on_it_keeps_them_all() {
        // Every point a vertex: the chain needs one entry more than the points.
        let pts: Vec<[f64; 2]> = (0..16)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 16.0;
                [0.1 * a.cos(), 0.05 * a.sin()]
            })
            .collect();
        let mut out = [[0.0; 2]; 16];
        let n = convex_hull(&pts, &mut out);
        assert_eq!(n, 16);
        for p in &pts {
            assert!(out.iter().any(|q| q == p), "{p:?} missing from the hull");
        }
    }

    #[test]
    fn hull_of_nearly_aligned_feet_is_the_spanning_rectangle() {
        let foot = FootGeometry {
            length: 0.24,
            width: 0.14,
        };
        for dx in [9.2e-12, -4.2e-15, 0.0, 1e-7] {
            let a = FootPose::new(dx, 0.175, 0.0, 0.0);
            let b = FootPose::new(0.0, -0.095, 0.0, 0.0);
            let mut e = [HalfPlane::default(); 16];
            let n = hull_edges(&foot, &a, &b, 0.0, &mut e);
            let inside = |p: [f64; 2]| e[..n].iter().all(|h| h.violation(p) <= 1e-6);
            for p in foot.corners(&a).iter().chain(foot.corners(&b).iter()) {
                assert!(inside(*p), "dx {dx}: corner {p:?} outside");
            }
            assert!(inside([0.0, 0.04]) && inside([0.1, -0.16]) && inside([-0.1, 0.24]));
            assert!(!inside([0.0, 0.26]) && !inside([0.13, 0.0]));
            let q = double_support_edges(&foot, &a, &b, 0.0);
            for p in [[0.119, 0.244], [-0.119, -0.164], [0.0, 0.04]] {
                assert!(q.iter().all(|h| h.violation(p) <= 1e-6), "dx {dx}: {p:?}");
            }
        }
    }
}
