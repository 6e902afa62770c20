//! Planar convex hulls and margins for the support-polygon measurements.

/// Convex hull of `points` (x, y) into `out`, counter-clockwise, without collinear vertices
/// (Andrew's monotone chain). `out` is cleared first; fewer than three distinct points give
/// them as they are.
pub fn convex_hull(points: &[[f64; 2]], out: &mut Vec<[f64; 2]>) {
    out.clear();
    out.extend_from_slice(points);
    out.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    out.dedup();
    let n = out.len();
    if n < 3 {
        return;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let sorted: Vec<[f64; 2]> = std::mem::take(out);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * n);
    // Lower hull, then upper hull (which may not pop into the lower one).
    for &p in &sorted {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 1e-12 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in sorted.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 1e-12 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    *out = hull;
}

/// Signed distance of `p` to the boundary of the counter-clockwise convex polygon `poly`
/// (positive inside). Fewer than three vertices: −∞.
pub fn signed_margin(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    if poly.len() < 3 {
        return f64::NEG_INFINITY;
    }
    let mut m = f64::INFINITY;
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        if len < 1e-12 {
            continue;
        }
        // Inward normal of a counter-clockwise edge: (−ey, ex).
        let d = (-(ey) * (p[0] - a[0]) + ex * (p[1] - a[1])) / len;
        m = m.min(d);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_hull_and_margins() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.5, 0.0],
        ];
        let mut h = Vec::new();
        convex_hull(&pts, &mut h);
        assert_eq!(h.len(), 4);
        assert!((signed_margin(&h, [0.5, 0.5]) - 0.5).abs() < 1e-12);
        assert!((signed_margin(&h, [0.9, 0.5]) - 0.1).abs() < 1e-12);
        assert!((signed_margin(&h, [1.2, 0.5]) + 0.2).abs() < 1e-12);
    }
}
