//! Planar convex hulls and margins for the support-polygon measurements.

/// Convex hull of `points` into `out`, counter-clockwise, collinear points dropped (foot
/// compliance's monotone chain, `foot_compliance::geometry::convex_hull_by`). `out` doubles as
/// the sort buffer and the chain's scratch, so once its capacity has grown to `3 × points.len()`
/// the call allocates nothing (it runs in the control loop).
pub fn convex_hull(points: &[[f64; 2]], out: &mut Vec<[f64; 2]>) {
    out.clear();
    out.extend(
        points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite()),
    );
    out.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    out.dedup();
    let n = out.len();
    out.resize(3 * n, [0.0; 2]);
    let (items, scratch) = out.split_at_mut(n);
    let k = foot_compliance::geometry::convex_hull_by(items, scratch, |p| {
        nalgebra::Point2::new(p[0], p[1])
    });
    out.truncate(if n < 3 { n } else { k });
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
