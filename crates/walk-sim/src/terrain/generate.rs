//! The seeded generators: a spec becomes parry shapes.

use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::{Extent, TerrainSpec};

/// One solid piece of a terrain: a shape at a pose in the z-up world.
#[derive(Clone)]
pub(crate) struct Part {
    pub pose: Pose,
    pub shape: SharedShape,
}

/// Grid size (nx, ny) of a `rough` heightfield.
pub(crate) fn rough_grid(extent: &Extent, resolution: f64) -> (usize, usize) {
    let nx = ((extent.x[1] - extent.x[0]) / resolution).round() as usize + 1;
    let ny = ((extent.y[1] - extent.y[0]) / resolution).round() as usize + 1;
    (nx.max(2), ny.max(2))
}

/// The generated heights of a `rough` spec: (nx, ny, row-major rows of constant y).
///
/// A sum of 32 plane waves with random directions, phases and wavelengths in
/// [0.5, 1.5] × `wavelength`, scaled so that max |h| = `amplitude`.
pub(crate) fn rough_heights(spec: &TerrainSpec) -> (usize, usize, Vec<f64>) {
    let TerrainSpec::Rough {
        seed,
        extent,
        amplitude,
        wavelength,
        resolution,
        ..
    } = spec
    else {
        return (0, 0, Vec::new());
    };
    let (nx, ny) = rough_grid(extent, *resolution);
    let mut rng = ChaCha8Rng::seed_from_u64(*seed);
    let waves: Vec<(f64, f64, f64, f64)> = (0..32)
        .map(|_| {
            let dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let lambda = wavelength * rng.random_range(0.5..1.5);
            let k = std::f64::consts::TAU / lambda;
            let phase: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let amp: f64 = rng.random_range(0.5..1.0);
            (k * dir.cos(), k * dir.sin(), phase, amp)
        })
        .collect();
    let dx = (extent.x[1] - extent.x[0]) / (nx - 1) as f64;
    let dy = (extent.y[1] - extent.y[0]) / (ny - 1) as f64;
    let mut h: Vec<f64> = Vec::with_capacity(nx * ny);
    for iy in 0..ny {
        let y = extent.y[0] + iy as f64 * dy;
        for ix in 0..nx {
            let x = extent.x[0] + ix as f64 * dx;
            h.push(
                waves
                    .iter()
                    .map(|&(kx, ky, ph, a)| a * (kx * x + ky * y + ph).sin())
                    .sum(),
            );
        }
    }
    let peak = h.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if peak > 0.0 {
        let s = amplitude / peak;
        h.iter_mut().for_each(|v| *v *= s);
    }
    (nx, ny, h)
}

fn halfspace_at(point: Vector, normal: Vector) -> Part {
    Part {
        pose: Pose::from_translation(point),
        shape: SharedShape::halfspace(normal.normalize()),
    }
}

fn cuboid(center: Vector, half: Vector, yaw: f64) -> (Pose, SharedShape) {
    (
        Pose::from_parts(center, Rotation::from_rotation_z(yaw)),
        SharedShape::cuboid(half.x, half.y, half.z),
    )
}

/// Builds the parts of a terrain. `heights` overrides the generated `rough` heights.
pub(crate) fn build_parts(spec: &TerrainSpec, heights: Option<&[f64]>) -> Vec<Part> {
    let up = Vector::new(0.0, 0.0, 1.0);
    match spec {
        TerrainSpec::Flat { .. } => vec![halfspace_at(Vector::ZERO, up)],
        TerrainSpec::Gravel {
            seed,
            extent,
            stone_min,
            stone_max,
            coverage,
        } => {
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            let area = (extent.x[1] - extent.x[0]) * (extent.y[1] - extent.y[0]);
            // E[s²]·E[aspect] for s ~ U[min, max], aspect ~ U[0.6, 1].
            let mean_s2 = (stone_max.powi(3) - stone_min.powi(3))
                / (3.0 * (stone_max - stone_min).max(1e-12));
            let mean_s2 = if stone_max > stone_min {
                mean_s2
            } else {
                stone_min * stone_min
            };
            let count = (coverage * area / (mean_s2 * 0.8)).round() as usize;
            const EMBED: f64 = 0.01;
            let stones: Vec<(Pose, SharedShape)> = (0..count)
                .map(|_| {
                    let x = rng.random_range(extent.x[0]..extent.x[1]);
                    let y = rng.random_range(extent.y[0]..extent.y[1]);
                    let s = if stone_max > stone_min {
                        rng.random_range(*stone_min..*stone_max)
                    } else {
                        *stone_min
                    };
                    let aspect = rng.random_range(0.6..1.0);
                    let top = s * rng.random_range(0.25..0.5);
                    let yaw = rng.random_range(0.0..std::f64::consts::PI);
                    let half = Vector::new(0.5 * s, 0.5 * s * aspect, 0.5 * (top + EMBED));
                    cuboid(Vector::new(x, y, 0.5 * (top - EMBED)), half, yaw)
                })
                .collect();
            let mut parts = vec![halfspace_at(Vector::ZERO, up)];
            if !stones.is_empty() {
                parts.push(Part {
                    pose: Pose::IDENTITY,
                    shape: SharedShape::compound(stones),
                });
            }
            parts
        }
        TerrainSpec::Rough { extent, .. } => {
            let (nx, ny, generated) = rough_heights(spec);
            let h = heights.unwrap_or(&generated);
            let lowest = h.iter().cloned().fold(f64::INFINITY, f64::min);
            let sx = extent.x[1] - extent.x[0];
            let sy = extent.y[1] - extent.y[0];
            // parry's heightfield is y-up: rows advance along its local z, columns along local x.
            // Rotating +90° about x maps local (x, y, z) to world (x, -z, y): local z = -(world y - cy).
            let heights_zx =
                parry3d_f64::utils::Array2::from_fn(ny, nx, |i, j| h[(ny - 1 - i) * nx + j]);
            let hf = SharedShape::new(parry3d_f64::shape::HeightField::new(
                heights_zx,
                Vector::new(sx, 1.0, sy),
            ));
            let center = Vector::new(
                0.5 * (extent.x[0] + extent.x[1]),
                0.5 * (extent.y[0] + extent.y[1]),
                0.0,
            );
            vec![
                halfspace_at(Vector::new(0.0, 0.0, lowest - 1e-3), up),
                Part {
                    pose: Pose::from_parts(
                        center,
                        Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2),
                    ),
                    shape: hf,
                },
            ]
        }
        TerrainSpec::Obstacles {
            seed,
            count,
            x_range,
            lane,
            height_min,
            height_max,
        } => {
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            let slot = (x_range[1] - x_range[0]) / (*count).max(1) as f64;
            let mut parts = vec![halfspace_at(Vector::ZERO, up)];
            for i in 0..*count {
                let x = x_range[0] + (i as f64 + 0.5) * slot + rng.random_range(-0.2..0.2) * slot;
                let y = if *lane > 0.0 {
                    rng.random_range(-lane..*lane)
                } else {
                    0.0
                };
                let h = if height_max > height_min {
                    rng.random_range(*height_min..*height_max)
                } else {
                    *height_min
                };
                let yaw = rng.random_range(-0.3..0.3);
                let length = rng.random_range(0.06..0.16_f64).min(0.8 * slot);
                let width = rng.random_range(0.08..0.25);
                if rng.random_bool(0.5) {
                    let (pose, shape) = cuboid(
                        Vector::new(x, y, 0.5 * (h - 0.01)),
                        Vector::new(0.5 * length, 0.5 * width, 0.5 * (h + 0.01)),
                        yaw,
                    );
                    parts.push(Part { pose, shape });
                } else {
                    // A wedge (triangular prism) rising along +x or -x to height h.
                    let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    let (l, w) = (0.5 * length, 0.5 * width);
                    let pts = [
                        Vector::new(-l, -w, 0.0),
                        Vector::new(l, -w, 0.0),
                        Vector::new(-l, w, 0.0),
                        Vector::new(l, w, 0.0),
                        Vector::new(s * l, -w, h),
                        Vector::new(s * l, w, h),
                    ];
                    if let Some(shape) = SharedShape::convex_hull(&pts) {
                        parts.push(Part {
                            pose: Pose::from_parts(
                                Vector::new(x, y, 0.0),
                                Rotation::from_rotation_z(yaw),
                            ),
                            shape,
                        });
                    }
                }
            }
            parts
        }
        TerrainSpec::Slope {
            angle_deg, start_x, ..
        } => {
            let t = angle_deg.to_radians();
            let normal = Vector::new(-t.sin(), 0.0, t.cos());
            match start_x {
                None => vec![halfspace_at(Vector::ZERO, normal)],
                Some(x0) => vec![
                    halfspace_at(Vector::ZERO, up),
                    halfspace_at(Vector::new(*x0, 0.0, 0.0), normal),
                ],
            }
        }
        TerrainSpec::Stairs {
            start_x,
            step_height,
            step_depth,
            steps,
            width,
            ..
        } => {
            let mut parts = vec![halfspace_at(Vector::ZERO, up)];
            for k in 0..*steps {
                let x0 = start_x + k as f64 * step_depth;
                let x1 = if k + 1 == *steps {
                    x0 + 2.0
                } else {
                    x0 + step_depth
                };
                let top = (k + 1) as f64 * step_height;
                let (pose, shape) = cuboid(
                    Vector::new(0.5 * (x0 + x1), 0.0, 0.5 * (top - 0.05)),
                    Vector::new(0.5 * (x1 - x0), 0.5 * width, 0.5 * (top + 0.05)),
                    0.0,
                );
                parts.push(Part { pose, shape });
            }
            parts
        }
    }
}
