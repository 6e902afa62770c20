//! A uniform x-y grid over a terrain's upright boxes (stones, obstacles) for ray casts.
//!
//! A gravel terrain is about twelve thousand small boxes. parry's bounding-volume tree answers a
//! camera ray in about 0.3 µs, most of it in box tests of the tree's nodes. Rendering casts
//! one ray per pixel, so this module walks the cells that the ray's x-y projection crosses
//! inside the boxes' height band (Amanatides–Woo traversal) and tests only the boxes listed
//! there. The hits are the same as parry's (tested against it).

use nalgebra::Vector3;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::Shape;

use super::{Part, from_parry};

/// Fewest boxes for which the grid is built (below, parry's tree is as fast).
const MIN_BOXES: usize = 64;

/// One upright box: centre, half extents, and its yaw as (cos, sin).
#[derive(Clone, Copy, Debug)]
struct UprightBox {
    centre: [f64; 3],
    half: [f64; 3],
    cos: f64,
    sin: f64,
}

impl UprightBox {
    /// First intersection (t ≥ 0) of the ray `o + t d` with the box, before `max_t`, and the
    /// outward normal there (world). A ray starting inside hits at t = 0 with a zero normal,
    /// as parry's solid ray casts report.
    fn cast(&self, o: &[f64; 3], d: &[f64; 3], max_t: f64) -> Option<(f64, Vector3<f64>)> {
        let (c, s) = (self.cos, self.sin);
        let px = o[0] - self.centre[0];
        let py = o[1] - self.centre[1];
        // Ray in the box frame: rotate by -yaw.
        let p = [c * px + s * py, -s * px + c * py, o[2] - self.centre[2]];
        let dl = [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]];
        let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut axis = usize::MAX;
        for k in 0..3 {
            let h = self.half[k];
            if dl[k] == 0.0 {
                if p[k].abs() > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dl[k];
            let (a, b) = ((-h - p[k]) * inv, (h - p[k]) * inv);
            let (near, far) = if a < b { (a, b) } else { (b, a) };
            if near > t_in {
                t_in = near;
                axis = k;
            }
            t_out = t_out.min(far);
        }
        if t_in > t_out || t_out < 0.0 {
            return None;
        }
        if t_in <= 0.0 {
            return Some((0.0, Vector3::zeros()));
        }
        if t_in > max_t {
            return None;
        }
        let mut nl = [0.0; 3];
        nl[axis] = -dl[axis].signum();
        // Back to world: rotate by +yaw.
        let n = Vector3::new(c * nl[0] - s * nl[1], s * nl[0] + c * nl[1], nl[2]);
        Some((t_in, n))
    }
}

/// The upright boxes of a terrain, bucketed by the cells their x-y bounds overlap.
#[derive(Clone, Debug)]
pub(crate) struct BoxGrid {
    boxes: Vec<UprightBox>,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Cell `i`'s boxes are `items[starts[i]..starts[i + 1]]` (cells row-major in x).
    starts: Vec<u32>,
    items: Vec<u32>,
    z_lo: f64,
    z_hi: f64,
    /// Per terrain part, whether its solids are among the boxes.
    covered: Vec<bool>,
}

/// The cell, in `0..n`, of coordinate `v` on an axis starting at `lo` (clamped at the ends).
fn cell_index(v: f64, lo: f64, cell: f64, n: usize) -> usize {
    (((v - lo) / cell).floor().max(0.0) as usize).min(n - 1)
}

/// The box of a cuboid placed at `pose`, if the pose is a pure yaw (an upright box).
fn upright(pose: &Pose, shape: &dyn Shape) -> Option<UprightBox> {
    let cuboid = shape.as_cuboid()?;
    let q = pose.rotation;
    if q.x.abs() > 1e-12 || q.y.abs() > 1e-12 {
        return None;
    }
    let yaw = 2.0 * q.z.atan2(q.w);
    let t = from_parry(pose.translation);
    let h = from_parry(cuboid.half_extents);
    Some(UprightBox {
        centre: [t.x, t.y, t.z],
        half: [h.x, h.y, h.z],
        cos: yaw.cos(),
        sin: yaw.sin(),
    })
}

impl BoxGrid {
    /// The grid over the parts that are upright boxes or compounds of them; `None` when there
    /// are too few boxes.
    pub(crate) fn build(parts: &[Part]) -> Option<Self> {
        let mut boxes = Vec::new();
        let mut covered = vec![false; parts.len()];
        for (i, part) in parts.iter().enumerate() {
            if let Some(b) = upright(&part.pose, &*part.shape) {
                boxes.push(b);
                covered[i] = true;
            } else if let Some(compound) = part.shape.as_compound() {
                let mut mine = Vec::with_capacity(compound.shapes().len());
                for (sub, shape) in compound.shapes() {
                    match upright(&(part.pose * *sub), &**shape) {
                        Some(b) => mine.push(b),
                        None => {
                            mine.clear();
                            break;
                        }
                    }
                }
                if !mine.is_empty() {
                    boxes.extend(mine);
                    covered[i] = true;
                }
            }
        }
        if boxes.len() < MIN_BOXES {
            return None;
        }
        // x-y bounds of each box, and the grid's extent and cell (about the mean box size).
        let bounds: Vec<[f64; 4]> = boxes
            .iter()
            .map(|b| {
                let ex = b.half[0] * b.cos.abs() + b.half[1] * b.sin.abs();
                let ey = b.half[0] * b.sin.abs() + b.half[1] * b.cos.abs();
                [
                    b.centre[0] - ex,
                    b.centre[1] - ey,
                    b.centre[0] + ex,
                    b.centre[1] + ey,
                ]
            })
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let (mut z_lo, mut z_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut size = 0.0;
        for (b, r) in boxes.iter().zip(&bounds) {
            lo = [lo[0].min(r[0]), lo[1].min(r[1])];
            hi = [hi[0].max(r[2]), hi[1].max(r[3])];
            z_lo = z_lo.min(b.centre[2] - b.half[2]);
            z_hi = z_hi.max(b.centre[2] + b.half[2]);
            size += (r[2] - r[0]).max(r[3] - r[1]);
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        // Cells about as wide as a box, at most 2^22 of them.
        let cell = (size / boxes.len() as f64)
            .max((area / f64::from(1u32 << 22)).sqrt())
            .max(1e-3);
        let nx = (((hi[0] - lo[0]) / cell).ceil() as usize).max(1);
        let ny = (((hi[1] - lo[1]) / cell).ceil() as usize).max(1);
        let index = |v: f64, lo: f64, n: usize| cell_index(v, lo, cell, n);
        let mut counts = vec![0u32; nx * ny + 1];
        let cells_of = |r: &[f64; 4]| {
            let (x0, x1) = (index(r[0], lo[0], nx), index(r[2], lo[0], nx));
            let (y0, y1) = (index(r[1], lo[1], ny), index(r[3], lo[1], ny));
            (y0..=y1).flat_map(move |y| (x0..=x1).map(move |x| y * nx + x))
        };
        for r in &bounds {
            for c in cells_of(r) {
                counts[c + 1] += 1;
            }
        }
        for i in 0..nx * ny {
            counts[i + 1] += counts[i];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut items = vec![0u32; starts[nx * ny] as usize];
        for (k, r) in bounds.iter().enumerate() {
            for c in cells_of(r) {
                items[fill[c] as usize] = k as u32;
                fill[c] += 1;
            }
        }
        Some(Self {
            boxes,
            origin: lo,
            cell,
            nx,
            ny,
            starts,
            items,
            z_lo,
            z_hi,
            covered,
        })
    }

    /// Whether terrain part `part` is answered by the grid (its solids are among the boxes).
    pub(crate) fn covers(&self, part: usize) -> bool {
        self.covered[part]
    }

    /// First hit of the ray `o + t d` (t in [0, max_t]) with the boxes: (t, outward normal).
    pub(crate) fn cast(
        &self,
        o: Vector3<f64>,
        d: Vector3<f64>,
        max_t: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        // The part of the ray inside the boxes' height band and the grid's x-y extent.
        let (mut t0, mut t1) = (0.0, max_t);
        let band = |t0: &mut f64, t1: &mut f64, p: f64, v: f64, lo: f64, hi: f64| -> bool {
            if v == 0.0 {
                return p >= lo && p <= hi;
            }
            let (a, b) = ((lo - p) / v, (hi - p) / v);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            *t0 = t0.max(a);
            *t1 = t1.min(b);
            *t0 <= *t1
        };
        let ext_x = self.origin[0] + self.nx as f64 * self.cell;
        let ext_y = self.origin[1] + self.ny as f64 * self.cell;
        if !(band(&mut t0, &mut t1, o.z, d.z, self.z_lo, self.z_hi)
            && band(&mut t0, &mut t1, o.x, d.x, self.origin[0], ext_x)
            && band(&mut t0, &mut t1, o.y, d.y, self.origin[1], ext_y))
        {
            return None;
        }
        let (oa, da) = ([o.x, o.y, o.z], [d.x, d.y, d.z]);
        // Amanatides–Woo traversal of the cells from t0 to t1.
        let start = [o.x + t0 * d.x, o.y + t0 * d.y];
        let mut ix = cell_index(start[0], self.origin[0], self.cell, self.nx) as i64;
        let mut iy = cell_index(start[1], self.origin[1], self.cell, self.ny) as i64;
        let step = |v: f64| if v > 0.0 { 1 } else { -1 };
        let (sx, sy) = (step(d.x), step(d.y));
        let next = |i: i64, s: i64, lo: f64, p: f64, v: f64| {
            if v == 0.0 {
                f64::INFINITY
            } else {
                let edge = lo + (i + i64::from(s > 0)) as f64 * self.cell;
                (edge - p) / v
            }
        };
        let mut tx = next(ix, sx, self.origin[0], o.x, d.x);
        let mut ty = next(iy, sy, self.origin[1], o.y, d.y);
        let dtx = if d.x == 0.0 {
            f64::INFINITY
        } else {
            self.cell / d.x.abs()
        };
        let dty = if d.y == 0.0 {
            f64::INFINITY
        } else {
            self.cell / d.y.abs()
        };
        let mut best: Option<(f64, Vector3<f64>)> = None;
        loop {
            let c = iy as usize * self.nx + ix as usize;
            let limit = best.map_or(max_t, |b| b.0);
            for &k in &self.items[self.starts[c] as usize..self.starts[c + 1] as usize] {
                if let Some(hit) = self.boxes[k as usize].cast(&oa, &da, limit)
                    && best.is_none_or(|b| hit.0 < b.0)
                {
                    best = Some(hit);
                }
            }
            let exit = tx.min(ty);
            if best.is_some_and(|b| b.0 <= exit) || exit > t1 {
                return best;
            }
            if tx < ty {
                ix += sx;
                tx += dtx;
            } else {
                iy += sy;
                ty += dty;
            }
            if ix < 0 || iy < 0 || ix >= self.nx as i64 || iy >= self.ny as i64 {
                return best;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::terrain::Terrain;

    /// Camera rays, vertical rays and grazing rays inside the stones' height band: the grid's
    /// first hit is parry's (same distance and normal), and many rays hit stones.
    #[test]
    fn grid_hits_are_parrys_hits() {
        for seed in [0, 1, 7] {
            let terrain = Terrain::by_name("gravel", seed).unwrap();
            let grid = terrain.grid.as_ref().expect("gravel has a box grid");
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (mut stones, mut rays) = (0, 0);
            for k in 0..30_000 {
                let target = Vector3::new(
                    rng.random_range(-1.2..4.2),
                    rng.random_range(-1.2..1.2),
                    0.0,
                );
                let origin = match k % 3 {
                    // A head 0.3–1.6 m up looking at the ground.
                    0 => Vector3::new(
                        rng.random_range(-0.5..3.0),
                        rng.random_range(-0.8..0.8),
                        rng.random_range(0.3..1.6),
                    ),
                    // Straight down, as `ground` casts.
                    1 => target + Vector3::new(0.0, 0.0, 1.0),
                    // Grazing, from inside the band.
                    _ => Vector3::new(
                        rng.random_range(-1.0..4.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0005..0.02),
                    ),
                };
                let dir = if k % 3 == 2 {
                    let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    Vector3::new(a.cos(), a.sin(), -rng.random_range(0.0..0.05)).normalize()
                } else {
                    (target - origin).normalize()
                };
                let ours = terrain.cast_ray(origin, dir, 20.0);
                let parry = terrain.cast_parts(origin, dir, 20.0, |_| true);
                rays += 1;
                match (ours, parry) {
                    (None, None) => {}
                    (Some((t, n)), Some((tp, np))) => {
                        assert!(
                            (t - tp).abs() <= 1e-9 * (1.0 + tp),
                            "seed {seed} ray {k}: t {t} against parry's {tp}"
                        );
                        if tp > 0.0 {
                            assert!(
                                (n - np).norm() <= 1e-9,
                                "seed {seed} ray {k}: normal {n:?} against parry's {np:?}"
                            );
                        }
                    }
                    other => panic!("seed {seed} ray {k}: {other:?}"),
                }
                if grid.cast(origin, dir, 20.0).is_some() {
                    stones += 1;
                }
            }
            assert!(
                stones * 5 > rays,
                "seed {seed}: only {stones} of {rays} rays met a stone"
            );
        }
    }

    /// A box turned by a yaw, cast from each side and from inside.
    #[test]
    fn a_yawed_box_is_hit_on_the_face_the_ray_meets() {
        let (s, c) = (0.5f64.sin(), 0.5f64.cos());
        let b = super::UprightBox {
            centre: [1.0, 2.0, 0.5],
            half: [0.3, 0.1, 0.5],
            cos: c,
            sin: s,
        };
        // Along the box's own x axis towards its centre, from 1 m away.
        let d = [-c, -s, 0.0];
        let o = [1.0 + c, 2.0 + s, 0.5];
        let (t, n) = b.cast(&o, &d, 10.0).unwrap();
        assert!((t - 0.7).abs() < 1e-12, "{t}");
        assert!((n - Vector3::new(c, s, 0.0)).norm() < 1e-12, "{n:?}");
        // From above: the top face.
        let (t, n) = b.cast(&[1.0, 2.0, 3.0], &[0.0, 0.0, -1.0], 10.0).unwrap();
        assert!((t - 2.0).abs() < 1e-12 && (n - Vector3::z()).norm() < 1e-12);
        // Beyond max_t, pointing away, and from inside.
        assert!(b.cast(&o, &d, 0.5).is_none());
        assert!(b.cast(&o, &[c, s, 0.0], 10.0).is_none());
        assert_eq!(b.cast(&[1.0, 2.0, 0.5], &d, 10.0).map(|h| h.0), Some(0.0));
    }
}
