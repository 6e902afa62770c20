//! Small planar geometry on the sole plane: the sole polygon of extremes, convex hulls,
//! areas and a fixed-capacity list used to keep the per-tick path allocation-free.

use nalgebra::{Isometry3, Point2, Point3, Vector2};

use crate::error::ComplianceError;

/// Number of sole extremes p_e (the four corners of HRP-2's sole, Sec. 3.2).
pub const EXTREMES: usize = 4;

/// The foot sole as the polygon of its extremes p_e in the sole frame (Fig. 2).
///
/// The sole frame has its origin on the sole surface, z along the sole normal (up when the
/// foot is flat), x forward. Extremes are counter-clockwise seen from above, so consecutive
/// pairs (p_i, p_{i+1}) are the sole's edges used by Eq. (17).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleGeometry {
    extremes: [Point2<f64>; EXTREMES],
}

impl SoleGeometry {
    /// A rectangle of `length` (x) by `width` (y) centred on the sole-frame origin; extremes
    /// in the order rear-right, front-right, front-left, rear-left (counter-clockwise).
    pub fn rectangle(length: f64, width: f64) -> Result<Self, ComplianceError> {
        if !(length.is_finite() && width.is_finite()) {
            return Err(ComplianceError::NonFinite { what: "sole size" });
        }
        let (hx, hy) = (0.5 * length, 0.5 * width);
        Self::from_extremes([
            Point2::new(-hx, -hy),
            Point2::new(hx, -hy),
            Point2::new(hx, hy),
            Point2::new(-hx, hy),
        ])
    }

    /// The HRP-2-class sole used throughout the project: 24 cm by 14 cm.
    pub fn hrp2() -> Self {
        let (hx, hy) = (0.12, 0.07);
        Self {
            extremes: [
                Point2::new(-hx, -hy),
                Point2::new(hx, -hy),
                Point2::new(hx, hy),
                Point2::new(-hx, hy),
            ],
        }
    }

    /// Any convex counter-clockwise quadrilateral (sole frame).
    pub fn from_extremes(extremes: [Point2<f64>; EXTREMES]) -> Result<Self, ComplianceError> {
        if extremes
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(ComplianceError::NonFinite {
                what: "sole extremes",
            });
        }
        for i in 0..EXTREMES {
            let a = extremes[i];
            let b = extremes[(i + 1) % EXTREMES];
            let c = extremes[(i + 2) % EXTREMES];
            if cross(b - a, c - b) <= 1e-12 {
                return Err(ComplianceError::InvalidSole {
                    why: "a corner turns clockwise or is flat",
                });
            }
        }
        if polygon_area(&extremes) <= 1e-8 {
            return Err(ComplianceError::InvalidSole {
                why: "area is zero",
            });
        }
        Ok(Self { extremes })
    }

    /// The extremes p_e in the sole frame.
    pub fn extremes(&self) -> &[Point2<f64>; EXTREMES] {
        &self.extremes
    }

    /// Extreme `i` as a 3-D point of the sole frame (z = 0).
    pub fn extreme_3d(&self, i: usize) -> Point3<f64> {
        let p = self.extremes[i % EXTREMES];
        Point3::new(p.x, p.y, 0.0)
    }

    /// The extremes in the world for a sole pose.
    pub fn extremes_world(&self, pose: &Isometry3<f64>) -> [Point3<f64>; EXTREMES] {
        core::array::from_fn(|i| pose * self.extreme_3d(i))
    }

    /// Area of the sole polygon.
    pub fn area(&self) -> f64 {
        polygon_area(&self.extremes)
    }

    /// Half-diagonal of the sole's bounding box (used to size ground queries).
    pub fn bounding_half_extents(&self) -> (Point2<f64>, Vector2<f64>) {
        let mut lo = self.extremes[0];
        let mut hi = self.extremes[0];
        for p in &self.extremes[1..] {
            lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (nalgebra::center(&lo, &hi), 0.5 * (hi - lo))
    }
}

/// z of the 2-D cross product a × b.
#[inline]
pub fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Area of a simple polygon given in order (shoelace formula), always non-negative.
pub fn polygon_area(points: &[Point2<f64>]) -> f64 {
    let n = points.len();
    if n < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..n {
        let a = points[i];
        let b = points[(i + 1) % n];
        s += a.x * b.y - a.y * b.x;
    }
    0.5 * s.abs()
}

/// Triangle area of Eq. (17): A = 0.5 ‖(p_c − p_i) × (p_c − p_{i+1})‖.
#[inline]
pub fn triangle_area(c: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    0.5 * cross(c - a, c - b).abs()
}

/// Convex hull of `points` in place (Andrew's monotone chain). On return the first `k`
/// entries are the hull's vertices counter-clockwise with collinear points dropped; `k` is
/// returned. Allocation-free: sorts the slice and uses `scratch` (at least twice its length).
pub fn convex_hull_in_place(points: &mut [Point2<f64>], scratch: &mut [Point2<f64>]) -> usize {
    convex_hull_by(points, scratch, |p| *p)
}

/// [`convex_hull_in_place`] for items that carry a position given by `pos` (so data such as
/// world points and forces travel with the hull vertices). Exact duplicates must have been
/// merged beforehand; `scratch` needs at least `2 * items.len()` entries.
pub fn convex_hull_by<T: Copy>(
    items: &mut [T],
    scratch: &mut [T],
    pos: impl Fn(&T) -> Point2<f64>,
) -> usize {
    let n = items.len();
    if n <= 2 {
        if n == 2 && pos(&items[0]) == pos(&items[1]) {
            return 1;
        }
        return n;
    }
    items.sort_unstable_by(|a, b| {
        let (a, b) = (pos(a), pos(b));
        a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y))
    });
    let h = &mut scratch[..2 * n];
    let turn = |h: &[T], k: usize, p: &T| {
        let (a, b, c) = (pos(&h[k - 2]), pos(&h[k - 1]), pos(p));
        cross(b - a, c - a)
    };
    let mut k = 0;
    for p in items.iter() {
        while k >= 2 && turn(h, k, p) <= 0.0 {
            k -= 1;
        }
        h[k] = *p;
        k += 1;
    }
    let lower = k + 1;
    for p in items.iter().rev().skip(1) {
        while k >= lower && turn(h, k, p) <= 0.0 {
            k -= 1;
        }
        h[k] = *p;
        k += 1;
    }
    // A hull has at most n vertices; non-finite positions (which never turn) could otherwise
    // make the chain longer than the input.
    let k = (k - 1).clamp(1, n);
    items[..k].copy_from_slice(&h[..k]);
    k
}

/// Area of the convex hull of a handful of points (at most 16), without allocation.
pub fn hull_area(points: &[Point2<f64>]) -> f64 {
    let n = points.len().min(16);
    let mut buf = [Point2::origin(); 16];
    let mut scratch = [Point2::origin(); 32];
    buf[..n].copy_from_slice(&points[..n]);
    let k = convex_hull_in_place(&mut buf[..n], &mut scratch);
    polygon_area(&buf[..k])
}

/// Signed distance from `p` to the boundary of the convex counter-clockwise polygon `poly`:
/// positive inside (distance to the nearest edge line), negative outside. A polygon with
/// fewer than 3 vertices has no inside and gives `-inf`.
pub fn inside_margin(poly: &[Point2<f64>], p: Point2<f64>) -> f64 {
    let n = poly.len();
    if n < 3 {
        return f64::NEG_INFINITY;
    }
    let mut m = f64::INFINITY;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let e = b - a;
        let len = e.norm();
        if len <= 0.0 {
            continue;
        }
        m = m.min(cross(e, p - a) / len);
    }
    m
}

/// A fixed-capacity list of `Copy` items: the plan's buffers, sized at compile time so
/// the per-tick path never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedList<T: Copy, const N: usize> {
    items: [T; N],
    len: usize,
}

impl<T: Copy + Default, const N: usize> Default for FixedList<T, N> {
    fn default() -> Self {
        Self {
            items: [T::default(); N],
            len: 0,
        }
    }
}

impl<T: Copy + Default, const N: usize> FixedList<T, N> {
    /// Empty list.
    pub fn new() -> Self {
        Self::default()
    }
    /// Appends an item; returns `false` (and drops it) when full.
    pub fn push(&mut self, item: T) -> bool {
        if self.len == N {
            return false;
        }
        self.items[self.len] = item;
        self.len += 1;
        true
    }
    /// Removes every item.
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Removes item `i`, keeping the order of the others.
    pub fn remove(&mut self, i: usize) -> Option<T> {
        if i >= self.len {
            return None;
        }
        let it = self.items[i];
        self.items.copy_within(i + 1..self.len, i);
        self.len -= 1;
        Some(it)
    }
    /// Number of items.
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The items as a slice.
    pub fn as_slice(&self) -> &[T] {
        &self.items[..self.len]
    }
    /// The items as a mutable slice.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items[..self.len]
    }
    /// Iterator over the items.
    pub fn iter(&self) -> core::slice::Iter<'_, T> {
        self.as_slice().iter()
    }
    /// The capacity N.
    pub const fn capacity(&self) -> usize {
        N
    }
}

impl<'a, T: Copy + Default, const N: usize> IntoIterator for &'a FixedList<T, N> {
    type Item = &'a T;
    type IntoIter = core::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

#[cfg(test)]
mod hull_tests {
    use super::*;

    #[test]
    fn hull_with_non_finite_points_never_exceeds_its_input() {
        // A NaN coordinate never makes a turn, so an unguarded chain would grow past n.
        let inputs = [
            vec![(0.0, 0.0), (1.0, 0.0), (f64::NAN, 0.5)],
            vec![
                (0.0, 0.0),
                (f64::NAN, f64::NAN),
                (1.0, 1.0),
                (f64::INFINITY, 0.0),
            ],
            vec![(f64::NAN, 0.0), (f64::NAN, 1.0), (f64::NAN, 2.0)],
        ];
        for pts in inputs {
            let mut p: Vec<Point2<f64>> = pts.iter().map(|&(x, y)| Point2::new(x, y)).collect();
            let mut scratch = vec![Point2::origin(); 2 * p.len()];
            let n = p.len();
            let k = convex_hull_in_place(&mut p, &mut scratch);
            assert!((1..=n).contains(&k), "{k} hull vertices from {n} points");
        }
    }
}
